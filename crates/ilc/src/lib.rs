//! Iterative learning control of continuum soft robots (paper Sec. IV, model-spec §6): a purely
//! feedforward input refined trial after trial from the model and the recorded data.
//!
//! The learning sees a robot only through the [`Plant`] trait (a simulated twin or the real
//! rig), and the model through a [`LearningModel`]. Per iteration it reports RMS, max and
//! final-time error, the λ-norm and the contraction factor `σ̄_j` of eq. (27).
//!
//! ```
//! use ilc::{Reference, error_metrics};
//! use nalgebra::DVector;
//!
//! // A reference sampled every 10 ms for 1 s (y, ẏ, ÿ), and a trial that lags it by 1 mm.
//! let reference = Reference::sample(101, 0.01, |t| {
//!     let v = |x: f64| DVector::from_element(1, x);
//!     (v(0.1 * t), v(0.1), v(0.0))
//! });
//! let error: Vec<DVector<f64>> = reference.y.iter().map(|_| DVector::from_element(1, 1e-3)).collect();
//! let m = error_metrics(&reference.time, &error, 1.0);
//! assert!((m.rms - 1e-3).abs() < 1e-15 && (m.max_error - 1e-3).abs() < 1e-15);
//! assert!((m.final_error - 1e-3).abs() < 1e-15);
//! ```
//!
//! Modules depend one way only: `trial_domain` (the linear system along a trial and its laws)
//! ← `model` (the learning model and its linearisation) ← `law` (the gains and the update)
//! ← `learner` (Algorithm 1), and on the leaves `error`, `inverse` and `bend_chart`.

mod bend_chart;
mod certificate;
mod error;
mod inverse;
mod law;
mod learner;
mod metrics;
mod model;
mod plant;
mod qfilter;
mod realisable;
mod reference;
mod trial_domain;

pub use certificate::{
    PathConditions, path_conditions, rest_equilibrium, rest_stiffness, smallest_eigenvalue,
    static_stiffness,
};
pub use error::LawError;
pub use law::{
    FeedbackTerms, InitialGuess, LearningGain, LearningLaw, ModelBasedSample, OutputGain,
    PointwiseGain, TrialDomainGain, Update, initial_guess, initial_guess_from, model_based_inputs,
    model_based_inputs_along,
};
pub use learner::{
    IterationReport, LearnError, Learner, LearningOutcome, Session, StopMeasure, StopRule,
    Tolerance, pd_baseline,
};
pub use metrics::{ErrorMetrics, error_metrics, tracking_error};
pub use model::{DEFAULT_INVERSE_DAMPING, LearningModel, MODEL_MIN_BEND};
pub use plant::{PdGains, Plant, PlantError, Shortfall, TrialData};
pub use qfilter::QFilter;
pub use realisable::Projection;
pub use reference::Reference;
pub use trial_domain::{InputHold, TrialLinearisation, TrialStep};
