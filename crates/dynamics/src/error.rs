//! Why forward dynamics could not be evaluated.

/// Why forward dynamics could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// The input vector has the wrong length.
    #[error("input u has {got} entries, the robot has {expected} inputs")]
    InputLength {
        /// Entries given.
        got: usize,
        /// Inputs of the robot.
        expected: usize,
    },
    /// `M(q)` is not positive definite (e.g. a `Pcc` segment at θ = 0, where φ has no inertia).
    #[error(
        "mass matrix is singular at pivot {index} (value {pivot:e}); a Pcc segment near θ = 0 has no inertia in φ"
    )]
    SingularMass {
        /// Coordinate index of the failing pivot.
        index: usize,
        /// Pivot value.
        pivot: f64,
    },
    /// The result is not finite.
    #[error("forward dynamics produced a non-finite acceleration at coordinate {index}")]
    NonFinite {
        /// Coordinate index.
        index: usize,
    },
}
