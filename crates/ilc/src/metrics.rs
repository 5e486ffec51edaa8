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

/// `e(t) = y_d(t) − y(t)` at every sample, a periodic component's to the nearest turn
/// ([`Reference::error`]).
pub fn tracking_error(reference: &Reference, trial: &TrialData) -> Vec<DVector<f64>> {
    (0..reference.len().min(trial.y.len()))
        .map(|k| reference.error(k, &trial.y[k]))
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

    #[test]
    fn a_periodic_component_errs_by_the_nearest_turn() {
        use std::f64::consts::{FRAC_PI_2, PI, TAU};
        let reference = Reference::sample(3, 0.1, |_| {
            let y = DVector::from_vec(vec![-FRAC_PI_2, 0.7]);
            (y.clone(), &y * 0.0, &y * 0.0)
        })
        .with_periods(vec![Some(TAU), None]);
        // φ measured one turn and a little past −π/2 (the same pose), then 3 rad short of it;
        // θ differs by a full turn, which for a bend is a different shape.
        let y: Vec<DVector<f64>> = [
            [-FRAC_PI_2 - TAU + 0.01, 0.7],
            [-FRAC_PI_2 + 3.0, 0.7 - TAU],
            [PI, 0.7],
        ]
        .iter()
        .map(|y| DVector::from_row_slice(y))
        .collect();
        let trial = TrialData {
            time: reference.time.clone(),
            q: y.clone(),
            qdot: y.clone(),
            ydot: y.clone(),
            input: y.clone(),
            y,
            saturated_samples: 0,
            shortfall: Default::default(),
            true_input_gain: None,
            applied: None,
        };
        let e = tracking_error(&reference, &trial);
        assert!((e[0][0] + 0.01).abs() < 1e-12, "{}", e[0][0]);
        assert!((e[1][0] + 3.0).abs() < 1e-12, "{}", e[1][0]);
        assert!(
            (e[1][1] - TAU).abs() < 1e-12,
            "θ keeps its turn: {}",
            e[1][1]
        );
        // −π/2 − π = −3π/2, a quarter turn the other way.
        assert!((e[2][0] - FRAC_PI_2).abs() < 1e-12, "{}", e[2][0]);
        // Without periods the error is the plain difference.
        let plain = tracking_error(&reference.clone().with_periods(Vec::new()), &trial);
        assert!((plain[0][0] - (TAU - 0.01)).abs() < 1e-12);
    }

    #[test]
    fn a_bend_read_through_the_other_side_errs_by_its_pose() {
        use std::f64::consts::{FRAC_PI_2, PI, TAU};
        let flip = kinematics::BendFlip {
            output_phi: 0,
            output_bends: vec![1],
            coordinate_phi: 0,
            coordinate_bends: vec![1],
        };
        let reference = Reference::sample(2, 0.1, |_| {
            let y = DVector::from_vec(vec![-FRAC_PI_2, 0.7, -3e-3]);
            (y.clone(), &y * 0.0, &y * 0.0)
        })
        .with_periods(vec![Some(TAU), None, None])
        .with_flips(vec![flip]);
        // Regulation's arm after passing straight: (−π/2 − π − 0.06, −0.69) is the pose
        // (−π/2 − 0.06, 0.69), 0.06 rad and 0.01 rad off; and a reading already nearest.
        let y = [
            DVector::from_vec(vec![-FRAC_PI_2 - PI - 0.06, -0.69, -1e-2]),
            DVector::from_vec(vec![-FRAC_PI_2 + 0.02, 0.71, -1e-2]),
        ];
        let e = reference.error(0, &y[0]);
        assert!(
            (e[0] - 0.06).abs() < 1e-12 && (e[1] - 0.01).abs() < 1e-12,
            "{e}"
        );
        assert!((e[2] - 7e-3).abs() < 1e-15, "δL is read as it is: {}", e[2]);
        assert_eq!(reference.nearer_readings(0, &y[0]), [true]);
        let e = reference.error(1, &y[1]);
        assert!(
            (e[0] + 0.02).abs() < 1e-12 && (e[1] + 0.01).abs() < 1e-12,
            "{e}"
        );
        assert_eq!(reference.nearer_readings(1, &y[1]), [false]);
        // The coordinates' own error keeps the measured reading (π + 0.06 to the nearest turn).
        let own = reference.coordinate_error(0, &y[0]);
        assert!(
            (own[0] - (0.06 - PI)).abs() < 1e-12 && (own[1] - 1.39).abs() < 1e-12,
            "{own}"
        );
    }
}
