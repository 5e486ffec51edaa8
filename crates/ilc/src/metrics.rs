//! Tracking metrics of one trial (model-spec §6).

use crate::plant::TrialData;
use crate::reference::Reference;
use nalgebra::DVector;

/// The error measures Algorithm 1 and the paper report. The norms add the output's components
/// whatever their units (rad and m for a robot's coordinates); the per-component measures keep
/// each in its own.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorMetrics {
    /// `sqrt((1/N) Σ_t ‖e(t)‖²)`.
    pub rms: f64,
    /// `max_t ‖e(t)‖`.
    pub max_error: f64,
    /// `‖e(t_f)‖`.
    pub final_error: f64,
    /// `sup_t ‖e(t)‖ e^(−λt)`.
    pub lambda_norm: f64,
    /// `sqrt((1/N) Σ_t e_i(t)²)` per output component `i` (its unit).
    pub rms_component: Vec<f64>,
    /// `|e_i(t_f)|` per output component `i` (its unit).
    pub final_error_component: Vec<f64>,
}

/// `e(t) = y_d(t) − y(t)` at every sample.
pub fn tracking_error(reference: &Reference, trial: &TrialData) -> Vec<DVector<f64>> {
    reference
        .y
        .iter()
        .zip(&trial.y)
        .map(|(yd, y)| yd - y)
        .collect()
}

/// The metrics of `error` sampled at `time`, with the λ of the λ-norm (1/s).
pub fn error_metrics(time: &[f64], error: &[DVector<f64>], lambda: f64) -> ErrorMetrics {
    let n = error.len().max(1) as f64;
    let norms: Vec<f64> = error.iter().map(DVector::norm).collect();
    let components = error.first().map_or(0, DVector::len);
    let rms_component = (0..components)
        .map(|i| (error.iter().map(|e| e[i] * e[i]).sum::<f64>() / n).sqrt())
        .collect();
    let final_error_component = error
        .last()
        .map_or(Vec::new(), |e| e.iter().map(|x| x.abs()).collect());
    ErrorMetrics {
        rms: (norms.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        max_error: norms.iter().copied().fold(0.0, f64::max),
        final_error: norms.last().copied().unwrap_or(0.0),
        lambda_norm: norms
            .iter()
            .zip(time)
            .map(|(e, t)| e * (-lambda * t).exp())
            .fold(0.0, f64::max),
        rms_component,
        final_error_component,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_known_error() {
        let time = [0.0, 1.0, 2.0];
        let e = [
            DVector::from_vec(vec![3.0, 4.0]),
            DVector::from_vec(vec![0.0, 0.0]),
            DVector::from_vec(vec![1.0, 0.0]),
        ];
        let m = error_metrics(&time, &e, 0.5);
        assert!((m.rms - (26.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!((m.max_error, m.final_error), (5.0, 1.0));
        assert!((m.lambda_norm - 5.0).abs() < 1e-15);
        assert!((m.rms_component[0] - (10.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((m.rms_component[1] - (16.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(m.final_error_component, [1.0, 0.0]);
        // The components' RMS make up the aggregate one.
        let sum: f64 = m.rms_component.iter().map(|r| r * r).sum();
        assert!((sum.sqrt() - m.rms).abs() < 1e-15);
    }
}
