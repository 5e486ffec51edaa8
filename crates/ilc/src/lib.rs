//! Iterative learning control of continuum soft robots (paper Sec. IV, model-spec §6): a purely
//! feedforward input refined trial after trial from the model and the recorded data.
//!
//! The learning sees a robot only through the [`Plant`] trait (a simulated twin or the real
//! rig), and the model through a [`LearningModel`]. Per iteration it reports RMS, max and
//! final-time error, the λ-norm and the contraction factor `σ̄_j` of eq. (27).

mod law;
mod learner;
mod metrics;
mod plant;
mod qfilter;
mod reference;
mod trial_domain;

pub use law::{
    DEFAULT_INVERSE_DAMPING, FeedbackTerms, InitialGuess, LawError, LearningGain, LearningLaw,
    LearningModel, MODEL_MIN_BEND, OutputGain, Update, initial_guess,
};
pub use learner::{
    IterationReport, LearnError, Learner, LearningOutcome, StopMeasure, StopRule, pd_baseline,
};
pub use metrics::{ErrorMetrics, error_metrics, tracking_error};
pub use plant::{PdGains, Plant, PlantError, Shortfall, TrialData};
pub use qfilter::QFilter;
pub use reference::Reference;
pub use trial_domain::{InputHold, TrialLinearisation, TrialStep};
