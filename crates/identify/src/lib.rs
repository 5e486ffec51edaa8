//! Identification: the physical parameters of a continuum soft robot (stiffness, damping,
//! mass, tendon radius) from recorded trials (docs/identify.md).
//!
//! - [`excitation::design`]: identification trials in tension space: static holds and
//!   band-limited multisines, within the tension limits.
//! - [`smooth::SavitzkyGolay`]: zero-phase `q`, `q̇`, `q̈` from sampled `q`.
//! - [`fit::equation_error`]: weighted least squares on `M q̈ + C q̇ + G + D q̇ + K q = A(q) u`,
//!   linear in the parameters, with standard errors, the condition number and the parameter
//!   directions the data cannot separate.
//! - [`fit_quality`]: fit % and NRMSE of a simulated against a measured signal.
//!
//! **Architecture Invariant:** no files, no simulator: a model is built by the caller's
//! closure from a parameter vector, and trials are arrays.
//!
//! ```
//! use identify::smooth::SavitzkyGolay;
//!
//! // q = t² sampled at 100 Hz: the filter returns q̈ = 2 exactly (a polynomial of its degree).
//! let q: Vec<f64> = (0..30).map(|k| (k as f64 * 0.01).powi(2)).collect();
//! let [_, _, qddot] = SavitzkyGolay::new(5, 4)?.apply(&q, 0.01);
//! assert!(qddot.iter().all(|a| (a - 2.0).abs() < 1e-9));
//! # Ok::<(), String>(())
//! ```

pub mod excitation;
pub mod fit;
pub mod smooth;

pub use excitation::{ExcitationSettings, ExcitationTrial, design};
pub use fit::{
    Fit, FitError, FitOptions, Form, Free, Hold, INPUT_DELAY, Samples, Trial, differentiate,
    equation_error,
};

/// How well `simulated` reproduces `measured` (one coordinate): `(fit %, NRMSE)` with
/// `NRMSE = ‖measured − simulated‖ / ‖measured − mean(measured)‖` and `fit = 100 (1 − NRMSE)`
/// (100 %: exact; 0 %: no better than the mean).
pub fn fit_quality(measured: &[f64], simulated: &[f64]) -> (f64, f64) {
    let n = measured.len().min(simulated.len()).max(1);
    let mean = measured.iter().take(n).sum::<f64>() / n as f64;
    let err: f64 = (measured.iter().zip(simulated))
        .map(|(m, s)| (m - s).powi(2))
        .sum::<f64>()
        .sqrt();
    let spread: f64 = measured
        .iter()
        .take(n)
        .map(|m| (m - mean).powi(2))
        .sum::<f64>()
        .sqrt()
        .max(1e-300);
    let nrmse = err / spread;
    (100.0 * (1.0 - nrmse), nrmse)
}
