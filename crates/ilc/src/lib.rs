//! Iterative learning control of continuum soft robots (paper Sec. IV, model-spec §6): a purely
//! feedforward input refined trial after trial from the model and the recorded data.
//!
//! The learning sees a robot only through the [`Plant`] trait (a simulated twin or the real
//! rig), and the model through a [`LearningModel`]. Per iteration it reports RMS, max and
//! final-time error, the λ-norm and the contraction factor `σ̄_j` of eq. (27).
//!
//! Modules depend one way only: `trial_domain` (the linear system along a trial and its laws)
//! ← `model` (the learning model and its linearisation) ← `law` (the gains and the update)
//! ← `learner` (Algorithm 1), and on the leaves `error`, `inverse` and `bend_chart`.

mod bend_chart;
mod error;
mod inverse;
mod law;
mod learner;
mod metrics;
mod model;
mod plant;
mod qfilter;
mod reference;
mod trial_domain;

pub use error::LawError;
pub use law::{
    FeedbackTerms, InitialGuess, LearningGain, LearningLaw, OutputGain, PointwiseGain,
    TrialDomainGain, Update, initial_guess,
};
pub use learner::{
    IterationReport, LearnError, Learner, LearningOutcome, StopMeasure, StopRule, pd_baseline,
};
pub use metrics::{ErrorMetrics, error_metrics, tracking_error};
pub use model::{DEFAULT_INVERSE_DAMPING, LearningModel, MODEL_MIN_BEND};
pub use plant::{PdGains, Plant, PlantError, Shortfall, TrialData};
pub use qfilter::QFilter;
pub use reference::Reference;
pub use trial_domain::{InputHold, TrialLinearisation, TrialStep};
