//! An external wrench on the tip, as forward dynamics takes it.

use kinematics::Real;
use nalgebra::Vector3;

/// A wrench on the last segment's tip: force (N) and moment (N·m), both in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipWrench<T: Real> {
    /// Force at the tip origin (N, base frame).
    pub force: Vector3<T>,
    /// Moment (N·m, base frame).
    pub moment: Vector3<T>,
}
