//! `out/identify-NAME/summary.json`: an identification study (docs/identify.md), as
//! `softilc identify-study` writes it and `softilc results` reads it.

use serde::{Deserialize, Serialize};

/// An identification study: the fit against the hidden truth, and the learning with each model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentificationSummary {
    /// The study's scenario.
    pub scenario: String,
    /// The robot file the fit started from.
    pub robot: String,
    /// The hidden arm's robot file.
    pub plant: String,
    /// The sensing simulated on the recorded trials.
    pub sensing: SensingSummary,
    /// Seconds of excitation fitted.
    pub excitation_seconds: f64,
    /// Wall time of the fit and its validation (s).
    pub fit_seconds: f64,
    /// Condition number of the fit's regressor.
    pub condition: f64,
    /// Each fitted parameter.
    pub parameters: Vec<FittedParameter>,
    /// Coordinate names (the validation's columns).
    pub coordinates: Vec<String>,
    /// Held-out trials.
    pub validation: Vec<ValidationSummary>,
    /// The learning with each model: `nominal`, `fitted`, `matched` (the truth).
    pub runs: Vec<StudyRun>,
}

/// The sensor noise of the recorded trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensingSummary {
    /// σ on the bends (rad).
    pub angle_noise: f64,
    /// Quantisation of δL (m).
    pub dl_step: f64,
}

/// A fitted parameter against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FittedParameter {
    /// The robot-file field (`segments[0].kappa`).
    pub name: String,
    /// The start file's value.
    pub start: f64,
    /// The fit.
    pub fitted: f64,
    /// Its standard error.
    pub std_error: f64,
    /// The hidden arm's value.
    pub truth: f64,
    /// `fitted / truth − 1`.
    pub relative_error: f64,
}

/// How a model reproduces a held-out trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationSummary {
    /// The trial's file name.
    pub trial: String,
    /// Fit % per coordinate, fitted model.
    pub fit_percent: Vec<f64>,
    /// Fit % per coordinate, start model.
    pub start_fit_percent: Vec<f64>,
}

/// The study's scenario learned with one model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyRun {
    /// `nominal`, `fitted` or `matched`.
    pub model: String,
    /// Each controller of the scenario.
    pub controllers: Vec<StudyController>,
}

/// One controller's learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyController {
    /// `ilc` or the variant's name.
    pub controller: String,
    /// Whether it reached the tolerance.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// Trials up to and including the first that met the tolerance (`None`: none did). A
    /// study runs a few trials more than that (`stop.min_iterations`), so that σ̄ is seen on
    /// every model.
    #[serde(default)]
    pub to_tolerance: Option<usize>,
    /// RMS error per trial.
    pub rms: Vec<f64>,
    /// Largest σ̄ on the learning model over the trials, where reported.
    pub sigma_model_max: Option<f64>,
    /// Largest σ̄ on the true plant over the trials, where reported.
    pub sigma_true_plant_max: Option<f64>,
    /// The run's error, if it stopped on one.
    pub error: Option<String>,
}
