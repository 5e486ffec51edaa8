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
    /// The desired output leaves the model's workspace: no configuration puts `h(q)` at
    /// `y_d` (inverse kinematics, `kinematics::OutputMap::inverse`).
    #[error(
        "the reference leaves the workspace at t = {time:.3} s (sample {sample}): no configuration puts the output at y_d = [{point}], the closest configuration misses it by {residual:.3e} (output units; each segment's length within ±{limit:.0} % of its rest length)",
        limit = 100.0 * kinematics::ELONGATION_LIMIT,
        point = point.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ")
    )]
    Unreachable {
        /// Sample index.
        sample: usize,
        /// Time (s).
        time: f64,
        /// `y_d` there (output units).
        point: Vec<f64>,
        /// `‖y_d − h(q)‖` at the closest configuration found.
        residual: f64,
    },
    /// Lengths do not match.
    #[error("{0}")]
    Shape(String),
}
