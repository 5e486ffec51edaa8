//! The reusable workspace (`Data`) every algorithm writes into (Pinocchio's Model/Data split).

use crate::linalg::Cholesky;
use crate::model::Model;
use kinematics::{FramesData, Real};
use nalgebra::{DMatrix, DVector, Vector3};

/// The mutable workspace every algorithm writes into; made once per model, reused in loops,
/// so evaluating the dynamics allocates nothing.
#[derive(Debug, Clone)]
pub struct Data<T: Real> {
    pub(crate) frames: FramesData<T>,
    /// `M(q)` after [`crate::mass_matrix`], [`crate::terms`] or
    /// [`crate::forward_dynamics_with_terms`] ([`crate::forward_dynamics`] does not form it).
    pub mass_matrix: DMatrix<T>,
    /// `C(q, q̇) q̇` after [`crate::bias`] or [`crate::terms`].
    pub coriolis: DVector<T>,
    /// `G(q)` after [`crate::bias`], [`crate::gravity_force`] or [`crate::terms`].
    pub gravity: DVector<T>,
    /// The bias `n = C q̇ + G + D q̇ + K q` after [`crate::bias`] or [`crate::terms`].
    pub bias: DVector<T>,
    /// `A(q)` (n × m) after [`crate::actuation_matrix`], [`crate::terms`] or either forward
    /// dynamics.
    pub actuation: DMatrix<T>,
    /// `q̈` after [`crate::forward_dynamics`] or [`crate::forward_dynamics_with_terms`].
    pub acceleration: DVector<T>,
    pub(crate) body_columns: Vec<Vector3<T>>,
    pub(crate) factor: Cholesky<T>,
    pub(crate) force: DVector<T>,
    pub(crate) tip_frame: usize,
    pub(crate) recursive: crate::workspace::Workspace<T>,
}

impl<T: Real> Data<T> {
    /// A workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.dof();
        let zero = T::from(0.0);
        Self {
            frames: model.chain.frames_data(&model.points),
            mass_matrix: DMatrix::from_element(n, n, zero),
            coriolis: DVector::from_element(n, zero),
            gravity: DVector::from_element(n, zero),
            bias: DVector::from_element(n, zero),
            actuation: DMatrix::from_element(n, model.inputs(), zero),
            acceleration: DVector::from_element(n, zero),
            body_columns: vec![Vector3::zeros(); n],
            factor: Cholesky::new(n),
            force: DVector::from_element(n, zero),
            tip_frame: model.tip_frame,
            recursive: crate::workspace::Workspace::new(model),
        }
    }

    /// The kinematic state of the last segment's tip frame, as of the last
    /// [`crate::update_frames`] (or [`crate::reference`] evaluation).
    pub fn tip(&self) -> &kinematics::FrameState<T> {
        &self.frames.frames()[self.tip_frame]
    }
}

/// Evaluates the full frames at `(q, q̇)`: every body's pose and Jacobian, and the tip's
/// ([`Data::tip`]). The recursive algorithms do not need them; this is for callers that do.
pub fn update_frames<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: Option<&[T]>) {
    model.chain.update_frames(&mut data.frames, q, qdot);
}
