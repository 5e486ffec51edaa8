//! Monte Carlo sweeps: fields drawn from distributions (`samples: (n, seed, draw)` in a sweep
//! file), and what the sweep's summary says of them: the fraction converged with its 95 %
//! interval, the quantiles of the trials it took and of the final error.

use crate::field_map::FieldMap;
use serde::{Deserialize, Serialize};

/// `samples: (n: 10000, seed: 1, draw: {"plant.scale.kappa": Uniform(0.7, 1.3)})`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplesSpec {
    /// Samples: cells per scenario (at least 1).
    pub n: usize,
    /// Seed of the draws: sample `k`'s values depend on the seed and `k` only (not on `n`).
    pub seed: u64,
    /// Field → distribution, drawn in this order for each sample.
    pub draw: FieldMap<Distribution>,
}

/// The most samples a sweep may ask for (each is a run and a folder).
pub const MAX_SAMPLES: usize = 10_000_000;

/// A distribution a field is drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Distribution {
    /// Uniform between `low` and `high`.
    Uniform(f64, f64),
    /// Normal with a mean and a standard deviation (> 0).
    Normal(f64, f64),
    /// Log-uniform between `low` and `high`, `0 < low < high` (gains over decades).
    LogUniform(f64, f64),
    /// A whole number, uniform on `low..=high` (a seed, a trial budget).
    Integer(f64, f64),
}

impl Distribution {
    /// Its parameters are usable: finite, ordered, a positive spread.
    pub fn check(&self) -> Result<(), String> {
        let finite = |a: f64, b: f64| a.is_finite() && b.is_finite();
        match *self {
            Distribution::Uniform(a, b) if !(finite(a, b) && a < b && (b - a).is_finite()) => {
                Err(format!(
                    "Uniform(low, high) needs finite low < high (and a finite width), got Uniform({a}, {b})"
                ))
            }
            Distribution::Normal(m, s) if !(finite(m, s) && s > 0.0) => Err(format!(
                "Normal(mean, sd) needs a finite mean and sd > 0, got Normal({m}, {s})"
            )),
            Distribution::LogUniform(a, b) if !(finite(a, b) && a > 0.0 && a < b) => Err(format!(
                "LogUniform(low, high) needs 0 < low < high, got LogUniform({a}, {b})"
            )),
            Distribution::Integer(a, b)
                if !(finite(a, b)
                    && a.fract() == 0.0
                    && b.fract() == 0.0
                    && a <= b
                    && a.abs().max(b.abs()) <= 9_007_199_254_740_992.0) =>
            {
                Err(format!(
                    "Integer(low, high) needs whole numbers low <= high, got Integer({a}, {b})"
                ))
            }
            _ => Ok(()),
        }
    }
}

impl SamplesSpec {
    /// The sample count and each field's distribution (the fields themselves:
    /// [`crate::check_samples`]).
    pub fn check(&self) -> Result<(), String> {
        if !(1..=MAX_SAMPLES).contains(&self.n) {
            return Err(format!(
                "samples.n must be in 1..={MAX_SAMPLES}, got {}",
                self.n
            ));
        }
        if self.draw.0.is_empty() {
            return Err(
                "samples.draw is empty: name at least one field and its distribution".into(),
            );
        }
        for (field, distribution) in &self.draw.0 {
            distribution
                .check()
                .map_err(|e| format!("samples.draw {field:?}: {e}"))?;
        }
        Ok(())
    }

    /// The cell name of sample `k`: `sample-00042`, five digits (more past 99,999), so that a
    /// sweep grown from 1000 to 10,000 samples keeps its first cells' names (and `--resume`
    /// keeps their runs).
    pub fn cell_name(&self, k: usize) -> String {
        let width = self.n.saturating_sub(1).to_string().len().max(5);
        format!("sample-{k:0width$}")
    }
}

/// Quantiles of a sample (the nearest-rank definition: each one a value of the sample).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Smallest.
    pub min: f64,
    /// 5 %.
    pub p05: f64,
    /// 25 %.
    pub p25: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub p75: f64,
    /// 95 %.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Quantiles {
    /// Of `values` (NaN excluded); `None` when none is left.
    pub fn of(values: &[f64]) -> Option<Quantiles> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if sorted.is_empty() {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        // Nearest rank: the smallest value with at least p·n values at or below it.
        let at = |p: f64| sorted[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
        Some(Quantiles {
            min: sorted[0],
            p05: at(0.05),
            p25: at(0.25),
            median: at(0.5),
            p75: at(0.75),
            p95: at(0.95),
            max: sorted[n - 1],
        })
    }
}

/// The two-sided 95 % Wilson score interval of a proportion, `successes` of `trials`
/// (`trials > 0`): unlike `p ± 1.96 σ` it stays in [0, 1] and is not empty at 0 or `trials`.
pub fn wilson_interval(successes: usize, trials: usize) -> (f64, f64) {
    const Z: f64 = 1.959_963_984_540_054; // the normal's 97.5 % quantile
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = Z * Z;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    // At 0 and `trials` the bound is 0 or 1 exactly (the formula gives it to rounding).
    let low = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let high = if successes >= trials {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (low, high)
}

/// A Monte Carlo sweep's result on one scenario (`summary.json`'s `monte_carlo`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloSummary {
    /// Scenario name.
    pub scenario: String,
    /// Samples of this scenario.
    pub samples: usize,
    /// Samples whose run ended (the fraction's denominator).
    pub finished: usize,
    /// Of those, the runs that met the tolerance.
    pub converged: usize,
    /// Of those, the runs that stopped with an error (diverged, a trial failed): not converged.
    pub stopped: usize,
    /// `converged / finished`.
    pub fraction: Option<f64>,
    /// Its 95 % Wilson interval.
    pub interval: Option<(f64, f64)>,
    /// The first iteration `j` below the tolerance, over the converged runs.
    pub iterations: Option<Quantiles>,
    /// The last trial's RMS error, over the finished runs that have one.
    pub final_rms: Option<Quantiles>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_its_closed_form_at_the_ends_and_in_between() {
        // 0 of 10: [0, z²/(n + z²)] = [0, 0.2775]; 10 of 10: its mirror.
        let (lo, hi) = wilson_interval(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_532).abs() < 1e-6, "{hi}");
        let (lo, hi) = wilson_interval(10, 10);
        assert!((lo - 0.722_468).abs() < 1e-6 && hi == 1.0, "{lo} {hi}");
        // 50 of 100: 0.5 ± 0.0962 (the textbook value 0.4038 … 0.5962).
        let (lo, hi) = wilson_interval(50, 100);
        assert!(
            (lo - 0.403_8).abs() < 1e-4 && (hi - 0.596_2).abs() < 1e-4,
            "{lo} {hi}"
        );
        // It narrows as 1/√n: 10,000 samples at 0.9 give ±0.0059.
        let (lo, hi) = wilson_interval(9_000, 10_000);
        assert!((hi - lo - 2.0 * 0.005_88).abs() < 1e-4, "{lo} {hi}");
    }

    #[test]
    fn quantiles_are_values_of_the_sample_by_nearest_rank() {
        let values: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        let q = Quantiles::of(&values).expect("values");
        assert_eq!((q.min, q.p05, q.p25, q.median), (1.0, 1.0, 5.0, 10.0));
        assert_eq!((q.p75, q.p95, q.max), (15.0, 19.0, 20.0));
        let one = Quantiles::of(&[3.0, f64::NAN]).expect("one value");
        assert_eq!((one.min, one.median, one.max), (3.0, 3.0, 3.0));
        assert!(Quantiles::of(&[f64::NAN]).is_none());
    }

    #[test]
    fn distributions_and_fields_are_checked() {
        let spec = |field: &str, d: Distribution| SamplesSpec {
            n: 10,
            seed: 1,
            draw: FieldMap(vec![(field.to_owned(), d)]),
        };
        let check = |s: SamplesSpec| crate::check_samples(&s);
        assert!(check(spec("plant.scale.kappa", Distribution::Uniform(0.7, 1.3))).is_ok());
        for (field, d, says) in [
            (
                "plant.scale.kappa",
                Distribution::Uniform(1.3, 0.7),
                "low < high",
            ),
            ("plant.scale.mass", Distribution::Normal(1.0, 0.0), "sd > 0"),
            (
                "controller.kp",
                Distribution::LogUniform(0.0, 1.0),
                "0 < low",
            ),
            (
                "plant.seed",
                Distribution::Integer(0.0, 1.5),
                "whole numbers",
            ),
            ("law", Distribution::Uniform(0.0, 1.0), "cannot be drawn"),
            (
                "plant.scale.stiffness",
                Distribution::Uniform(0.0, 1.0),
                "unknown field",
            ),
        ] {
            let e = check(spec(field, d)).expect_err(field);
            assert!(e.contains(says), "{e}");
        }
        let mut none = spec("plant.seed", Distribution::Integer(0.0, 9.0));
        none.n = 0;
        assert!(
            check(none.clone())
                .expect_err("n = 0")
                .contains("samples.n")
        );
        assert_eq!(none.cell_name(0), "sample-00000");
        none.n = 10_000;
        assert_eq!(none.cell_name(42), "sample-00042");
        none.n = 200_000;
        assert_eq!(none.cell_name(42), "sample-000042");
        let wide = spec("plant.seed", Distribution::Uniform(-1e308, 1e308));
        assert!(
            check(wide)
                .expect_err("infinite width")
                .contains("finite width")
        );
    }
}
