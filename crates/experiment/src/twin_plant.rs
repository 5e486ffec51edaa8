//! The simulated twin as an ILC plant: where the simulator and the learning meet.

use ilc::{PdGains, Plant, PlantError, TrialData};
use nalgebra::{DMatrix, DVector};
use sim::{Feedback, Trajectory, TrialRecord, Twin};

/// A [`Twin`] tracking `reference`, seen by the learning as a [`Plant`].
#[derive(Debug, Clone)]
pub struct TwinPlant {
    /// The simulated robot.
    pub twin: Twin,
    /// The task's reference (used by PD feedback).
    pub reference: Trajectory,
    /// Whether trials carry the true plant's `∂ÿ/∂v` (≈ 11 % of a trial's cost): only worth it
    /// where the plant's dynamics differ from the learning model's.
    pub report_true_gain: bool,
}

impl Plant for TwinPlant {
    fn trial(
        &mut self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<PdGains>,
    ) -> Result<TrialData, PlantError> {
        let fb = feedback.map(|g| Feedback {
            reference: self.reference.clone(),
            kp: g.kp,
            kv: g.kv,
        });
        let r = self
            .twin
            .run_trial(iteration, feedforward, fb.as_ref())
            .map_err(|e| PlantError(e.to_string()))?;
        // A diagnostic only: not for PD trials (no update follows), and where it cannot be
        // evaluated (a PCC plant at its singularity) the trial is still a good trial.
        let gains = (self.report_true_gain && feedback.is_none())
            .then(|| self.twin.input_gains(&r).ok())
            .flatten();
        Ok(trial_data(r, gains))
    }
}

/// A twin's trial record as the learning sees it, with the true plant's `∂ÿ/∂v` if known.
pub fn trial_data(r: TrialRecord, true_input_gain: Option<Vec<DMatrix<f64>>>) -> TrialData {
    TrialData {
        true_input_gain,
        applied: None,
        saturated_samples: r.saturated.iter().filter(|&&s| s).count(),
        shortfall: ilc::Shortfall::of(&r.shortfall),
        time: r.time,
        q: r.q,
        qdot: r.qdot,
        y: r.y,
        ydot: r.ydot,
        input: r.v,
    }
}
