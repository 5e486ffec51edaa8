//! A rigid pose (rotation, position).

use crate::scalar::Real;
use nalgebra::{Matrix3, Vector3};

/// A frame relative to a parent: `x_parent = rotation · x_frame + position` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T: Real> {
    /// Maps frame vectors into the parent frame.
    pub rotation: Matrix3<T>,
    /// Frame origin in the parent frame (m).
    pub position: Vector3<T>,
}

impl<T: Real> Pose<T> {
    /// The parent frame itself.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            position: Vector3::zeros(),
        }
    }

    /// `self ∘ child`: the child's pose expressed in this pose's parent frame.
    pub fn compose(&self, child: &Pose<T>) -> Pose<T> {
        Pose {
            rotation: self.rotation * child.rotation,
            position: self.position + self.rotation * child.position,
        }
    }
}
