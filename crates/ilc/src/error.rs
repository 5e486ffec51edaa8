//! Why an update, a linearisation or an initial guess could not be computed.

use dynamics::DynamicsError;

/// Why an update could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LawError {
    /// The dynamics failed on a recorded or desired state.
    #[error("sample {sample} (t = {time:.3} s): {source}")]
    Dynamics {
        /// Sample index.
        sample: usize,
        /// Time (s).
        time: f64,
        /// Cause.
        source: DynamicsError,
    },
    /// A pseudo-inverse or solve had nothing to invert.
    #[error("sample {sample}: {what} is singular")]
    Singular {
        /// Sample index.
        sample: usize,
        /// Which matrix.
        what: &'static str,
    },
    /// The model-based guess needs an invertible linear output map (Assumption 2).
    #[error("the model-based initial guess needs a linear output map (Sum, Identity, Linear)")]
    NonlinearOutput,
    /// Lengths do not match.
    #[error("{0}")]
    Shape(String),
}
