//! The Q-filter: a zero-phase low-pass on the learned input (a standard ILC robustness filter;
//! off reproduces the paper). A second-order Butterworth section run forwards then backwards.

use nalgebra::DVector;

/// Zero-phase second-order Butterworth low-pass at `cutoff` Hz for samples every `period` s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QFilter {
    b: [f64; 3],
    a: [f64; 2],
}

impl QFilter {
    /// `None` unless `0 < cutoff < 1/(2 period)` (below Nyquist).
    pub fn new(cutoff: f64, period: f64) -> Option<Self> {
        let nyquist = 0.5 / period;
        if !(cutoff > 0.0 && cutoff < nyquist) {
            return None;
        }
        // Bilinear transform with frequency pre-warping.
        let k = (std::f64::consts::PI * cutoff * period).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Some(Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
        })
    }

    fn pass(&self, x: &[f64]) -> Vec<f64> {
        let Some(&first) = x.first() else {
            return Vec::new();
        };
        // Start in the steady state of the first sample, so a constant passes unchanged.
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        x.iter()
            .map(|&x0| {
                let y0 = self.b[0] * x0 + self.b[1] * x1 + self.b[2] * x2
                    - self.a[0] * y1
                    - self.a[1] * y2;
                (x2, x1, y2, y1) = (x1, x0, y1, y0);
                y0
            })
            .collect()
    }

    /// Filters every channel of `signal` forwards and backwards (no phase lag).
    pub fn apply(&self, signal: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let Some(first) = signal.first() else {
            return Vec::new();
        };
        let mut out = signal.to_vec();
        for c in 0..first.len() {
            let channel: Vec<f64> = signal.iter().map(|v| v[c]).collect();
            let mut backward = self.pass(&channel);
            backward.reverse();
            let mut both = self.pass(&backward);
            both.reverse();
            for (o, v) in out.iter_mut().zip(both) {
                o[c] = v;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_slow_signals_and_removes_fast_ones_without_lag() {
        let f = QFilter::new(3.0, 0.01).expect("below Nyquist");
        let slow: Vec<DVector<f64>> = (0..500)
            .map(|k| DVector::from_vec(vec![(k as f64 * 0.01 * 0.5 * std::f64::consts::TAU).sin()]))
            .collect();
        let fast: Vec<DVector<f64>> = (0..500)
            .map(|k| DVector::from_vec(vec![if k % 2 == 0 { 1.0 } else { -1.0 }]))
            .collect();
        let ys = f.apply(&slow);
        let yf = f.apply(&fast);
        // 0.5 Hz through a 3 Hz zero-phase filter: same phase, amplitude within 0.1 %.
        let mid = 100..400;
        let err = mid
            .clone()
            .map(|k| (ys[k][0] - slow[k][0]).abs())
            .fold(0.0, f64::max);
        assert!(err < 2e-3, "{err}");
        assert!(
            mid.map(|k| yf[k][0].abs()).fold(0.0, f64::max) < 1e-3,
            "Nyquist is removed"
        );
        assert!(QFilter::new(60.0, 0.01).is_none());
    }
}
