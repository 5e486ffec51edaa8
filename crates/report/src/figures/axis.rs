//! Axes: padded ranges, round ticks and their labels, on a linear and on a log10 scale.

use std::ops::Range;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};

/// An axis range around `[lo, hi]` with 5 % room either side; a (nearly) constant range is widened by
/// 5 % of its value (±1 around zero) and no data gives `0..1`.
pub(super) fn padded(range: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = range else {
        return (0.0, 1.0);
    };
    let scale = lo.abs().max(hi.abs());
    let span = hi - lo;
    if span <= 1e-9 * scale || span <= 0.0 {
        let c = 0.5 * (lo + hi);
        let p = 0.05 * c.abs();
        let p = if p > 1e-140 { p } else { 1.0 };
        return (c - p, c + p);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Ticks at multiples of a round step (1, 2 or 5 × 10^k, the one nearest to a `target`-th of the range,
/// at least `min_step`) inside `[lo, hi]`, and the number of decimals that shows them exactly.
fn nice_ticks(lo: f64, hi: f64, target: f64, min_step: f64) -> (Vec<f64>, usize) {
    let raw = ((hi - lo) / target).max(min_step);
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .filter(|s| *s >= min_step)
        .min_by(|a, b| (a / raw).ln().abs().total_cmp(&(b / raw).ln().abs()))
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last.min(first + 100))
        .map(|k| k as f64 * step)
        .map(|v| if v == 0.0 { 0.0 } else { v })
        .collect();
    let decimals = (-(step.log10() + 1e-9).floor()).max(0.0) as usize;
    (ticks, decimals)
}

/// Formats a tick value with `decimals` decimals (scientific for tiny or huge values), with a real minus.
pub(super) fn tick_label(v: f64, decimals: usize, scientific: bool) -> String {
    let s = if scientific {
        format!("{v:.1e}")
    } else {
        format!("{v:.decimals$}")
    };
    let s = if s
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    };
    s.replace('-', "\u{2212}")
}

/// A linear axis: the padded range, with round ticks and their labels.
#[derive(Clone)]
pub(super) struct Axis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    ticks: Vec<f64>,
    decimals: usize,
    scientific: bool,
}

impl Axis {
    pub(super) fn new((lo, hi): (f64, f64), target: f64, min_step: f64) -> Self {
        let (ticks, decimals) = nice_ticks(lo, hi, target, min_step);
        let big = lo.abs().max(hi.abs());
        let scientific = decimals > 5 || big >= 1e6;
        Axis {
            lo,
            hi,
            ticks,
            decimals,
            scientific,
        }
    }

    pub(super) fn label(&self, v: f64) -> String {
        tick_label(v, self.decimals, self.scientific)
    }
}

/// `v` mapped linearly from `lo..hi` to the pixels `limit` (clamped to a few axis lengths around it).
pub(super) fn map_linear(lo: f64, hi: f64, v: f64, limit: (i32, i32)) -> i32 {
    let t = ((v - lo) / (hi - lo)).clamp(-4.0, 5.0);
    let t = if t.is_nan() { 0.0 } else { t };
    limit.0 + (f64::from(limit.1 - limit.0) * t).round() as i32
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        map_linear(self.lo, self.hi, *v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }
    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(v: &f64) -> String {
        v.to_string()
    }
    fn format_ext(&self, v: &f64) -> String {
        self.label(*v)
    }
}

fn superscript(n: i64) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '\u{207B}',
            '0' => '\u{2070}',
            '1' => '\u{00B9}',
            '2' => '\u{00B2}',
            '3' => '\u{00B3}',
            d => char::from_u32(0x2070 + d.to_digit(10).unwrap_or(0)).unwrap_or(d),
        })
        .collect()
}

/// A log10 axis drawn as a linear axis of log10 values: its range (in decades) and ticks.
#[derive(Clone)]
pub(super) struct LogAxis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl LogAxis {
    /// Around positive values `[lo, hi]`, at least half a decade wide.
    pub(super) fn new(range: Option<(f64, f64)>) -> Self {
        let (a, b) = match range {
            Some((lo, hi)) => (lo.log10(), hi.log10()),
            None => (-3.0, 0.0),
        };
        let pad = (0.05 * (b - a)).max(0.05);
        let (mut a, mut b) = (a - pad, b + pad);
        if b - a < 0.5 {
            let c = 0.5 * (a + b);
            (a, b) = (c - 0.25, c + 0.25);
        }
        let (bold, light) = Self::ticks(a, b);
        LogAxis {
            lo: a,
            hi: b,
            bold,
            light,
        }
    }

    fn ticks(a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
        let inside = |v: &f64| *v >= a && *v <= b;
        let at = |mantissas: &[f64]| -> Vec<f64> {
            let (e0, e1) = (a.floor() as i64, b.floor() as i64);
            (e0..=e1)
                .flat_map(|e| mantissas.iter().map(move |m| e as f64 + m.log10()))
                .filter(inside)
                .collect()
        };
        let all = at(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        let (e0, e1) = (a.ceil() as i64, b.floor() as i64);
        if e1 - e0 >= 1 {
            let step = ((e1 - e0 + 1) as f64 / 8.0).ceil().max(1.0) as usize;
            let bold: Vec<f64> = (e0..=e1).step_by(step).map(|e| e as f64).collect();
            let light = if step == 1 {
                all
            } else {
                (e0..=e1).map(|e| e as f64).collect()
            };
            let light = light
                .into_iter()
                .filter(|v| !bold.iter().any(|b| (b - v).abs() < 1e-9))
                .collect();
            (bold, light)
        } else {
            let mut bold = at(&[1.0, 2.0, 5.0]);
            if bold.len() < 2 {
                bold = all.clone();
            }
            let light = all
                .into_iter()
                .filter(|v| !bold.iter().any(|b| (b - v).abs() < 1e-9))
                .collect();
            (bold, light)
        }
    }

    /// "10⁻²", "2×10⁻³", …
    fn label(v: f64) -> String {
        let e = (v + 1e-9).floor();
        let m = 10f64.powf(v - e).round();
        if m <= 1.0 {
            format!("10{}", superscript(e as i64))
        } else {
            format!("{m}×10{}", superscript(e as i64))
        }
    }
}

impl Ranged for LogAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        map_linear(self.lo, self.hi, *v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }
    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for LogAxis {
    fn format(v: &f64) -> String {
        Self::label(*v)
    }
}

#[cfg(test)]
mod tests {
    use super::{LogAxis, nice_ticks, padded, tick_label};

    #[test]
    fn ticks_are_round_and_inside() {
        let (ticks, decimals) = nice_ticks(-0.013, 0.052, 5.0, 0.0);
        assert_eq!(decimals, 2);
        assert!(ticks.iter().all(|t| (-0.013..=0.052).contains(t)));
        let labels: Vec<String> = ticks
            .iter()
            .map(|t| tick_label(*t, decimals, false))
            .collect();
        assert_eq!(
            labels,
            [
                "\u{2212}0.01",
                "0.00",
                "0.01",
                "0.02",
                "0.03",
                "0.04",
                "0.05"
            ]
        );
        let (ticks, decimals) = nice_ticks(-0.3, 20.6, 10.0, 1.0);
        assert_eq!(decimals, 0);
        assert_eq!(
            ticks,
            [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
        );
        // Iterations are whole numbers: never a step below 1.
        let (ticks, _) = nice_ticks(-0.03, 1.03, 10.0, 1.0);
        assert_eq!(ticks, [0.0, 1.0]);
    }

    #[test]
    fn constant_and_empty_ranges_are_padded() {
        assert_eq!(padded(None), (0.0, 1.0));
        assert_eq!(padded(Some((0.0, 0.0))), (-1.0, 1.0));
        let (lo, hi) = padded(Some((2.0, 2.0)));
        assert!(lo < 2.0 && hi > 2.0);
        let axis = LogAxis::new(Some((0.01, 0.01)));
        assert!(axis.lo < -2.0 && axis.hi > -2.0 && !axis.bold.is_empty());
    }

    #[test]
    fn log_labels_use_superscripts() {
        assert_eq!(LogAxis::label(-2.0), "10\u{207B}\u{00B2}");
        assert_eq!(LogAxis::label(2f64.log10() - 3.0), "2×10\u{207B}\u{00B3}");
        assert_eq!(LogAxis::label(0.0), "10\u{2070}");
    }
}
