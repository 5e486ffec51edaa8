//! What the learning sees of a robot: a `Plant` that runs one trial and returns its record.

use nalgebra::{DMatrix, DVector};

/// One trial as recorded (one entry per sample, `time[k] = k · sample_period`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialData {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Configurations `q_j(t)`.
    pub q: Vec<DVector<f64>>,
    /// Velocities `q̇_j(t)`.
    pub qdot: Vec<DVector<f64>>,
    /// Measured outputs `y_j(t)`.
    pub y: Vec<DVector<f64>>,
    /// Measured output rates `ẏ_j(t)`.
    pub ydot: Vec<DVector<f64>>,
    /// The controller input actually applied (feedforward plus any feedback).
    pub input: Vec<DVector<f64>>,
    /// Samples at which an actuator saturated.
    pub saturated_samples: usize,
    /// The true plant's `∂ÿ/∂v` at every sample (output units per input unit per s²), from a
    /// plant that knows its own dynamics (a simulated twin); `None` on hardware.
    pub true_input_gain: Option<Vec<DMatrix<f64>>>,
}

/// PD output feedback `v = K_P e + K_V ė` for the baseline (the plant knows its reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdGains {
    /// `K_P`.
    pub kp: f64,
    /// `K_V`.
    pub kv: f64,
}

/// Anything that can run a trial: the simulated twin, the real rig.
pub trait Plant {
    /// Runs trial `iteration` with one feedforward input per sample; with `feedback`, the
    /// plant closes a PD loop on its reference as well.
    fn trial(
        &mut self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<PdGains>,
    ) -> Result<TrialData, PlantError>;
}

/// A trial that could not be completed; the message names the iteration, time and cause.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlantError(pub String);
