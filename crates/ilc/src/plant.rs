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
    /// Samples at which the actuator limits cost input: the applied actuator inputs deliver
    /// less (or other) than the requested `input` (a tendon merely resting at its limit does
    /// not count). Zero for direct actuation.
    pub saturated_samples: usize,
    /// How far the delivered input fell short of the requested one over the trial.
    pub shortfall: Shortfall,
    /// The true plant's `∂ÿ/∂v` at every sample (output units per input unit per s²), from a
    /// plant that knows its own dynamics (a simulated twin); `None` on hardware.
    pub true_input_gain: Option<Vec<DMatrix<f64>>>,
    /// The actuator inputs as sent (tendon tensions, N: the currents after the motors'
    /// register resolution), where the plant knows them better than `input` says (the rig);
    /// `None` elsewhere.
    pub applied: Option<Vec<DVector<f64>>>,
}

/// What the actuator limits cost of the requested controller input over one trial: the
/// sample-wise shortfall `s_k = v_k − W (u_k − ū)` (the requested wrench less the one the
/// limited tensions deliver; N·m, N·m, N on a tendon robot), summarised.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Shortfall {
    /// `max_k ‖s_k‖`.
    pub max: f64,
    /// `sqrt((1/N) Σ_k ‖s_k‖²)`.
    pub rms: f64,
    /// `max_k |s_k,i|` per input component (empty when nothing was recorded).
    pub max_component: Vec<f64>,
}

impl Shortfall {
    /// The summary of per-sample shortfalls (none: all zero).
    pub fn of(samples: &[DVector<f64>]) -> Self {
        let n = samples.len();
        if n == 0 {
            return Self::default();
        }
        let p = samples.iter().map(DVector::len).max().unwrap_or(0);
        let mut max_component = vec![0.0_f64; p];
        let (mut max, mut sum) = (0.0_f64, 0.0);
        for s in samples {
            let norm = s.norm();
            max = max.max(norm);
            sum += norm * norm;
            for (m, x) in max_component.iter_mut().zip(s.iter()) {
                *m = m.max(x.abs());
            }
        }
        Self {
            max,
            rms: (sum / n as f64).sqrt(),
            max_component,
        }
    }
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
