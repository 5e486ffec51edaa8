//! `q̈ = M⁻¹ (A u + Jᵀ τ_ext − n)` (paper eq. 3 with ξ = 0), and the actuation matrix.

use crate::bias::assemble_bias;
use crate::mass_matrix::assemble_mass_matrix;
use crate::model::{Data, Model};
use kinematics::Real;
use nalgebra::{DMatrix, DVector, Vector3};

/// A wrench on the last segment's tip: force (N) and moment (N·m), both in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipWrench<T: Real> {
    /// Force at the tip origin (N, base frame).
    pub force: Vector3<T>,
    /// Moment (N·m, base frame).
    pub moment: Vector3<T>,
}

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

/// Evaluates `M`, `n`, `A` and returns `q̈`; every intermediate stays in `data`.
/// `u` has `model.inputs()` entries (empty without actuation).
pub fn forward_dynamics<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
    qdot: &[T],
    u: &[T],
    external: Option<&TipWrench<T>>,
) -> Result<&'a DVector<T>, DynamicsError> {
    forward_dynamics_forced(model, data, q, qdot, u, external, None)
}

/// [`forward_dynamics`] with an extra generalised force `ξ` (n entries, e.g. actuator noise or
/// model artefacts, paper eq. 3): `q̈ = M⁻¹ (A u + Jᵀ τ_ext + ξ − n)`.
pub fn forward_dynamics_forced<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
    qdot: &[T],
    u: &[T],
    external: Option<&TipWrench<T>>,
    generalized: Option<&[T]>,
) -> Result<&'a DVector<T>, DynamicsError> {
    if u.len() != model.inputs() {
        return Err(DynamicsError::InputLength {
            got: u.len(),
            expected: model.inputs(),
        });
    }
    model.chain.update_frames(&mut data.frames, q, Some(qdot));
    assemble_mass_matrix(model, data);
    assemble_bias(model, data, q, qdot);
    fill_actuation(model, data, q);
    let n = model.dof();
    for r in 0..n {
        let mut v = -data.bias[r];
        for (j, &uj) in u.iter().enumerate() {
            v += data.actuation[(r, j)] * uj;
        }
        data.force[r] = v;
    }
    if let Some(xi) = generalized {
        for (f, &x) in data.force.iter_mut().zip(xi) {
            *f += x;
        }
    }
    if let Some(w) = external {
        let tip = &data.frames.frames()[model.tip_frame];
        tip.add_wrench_transpose(&w.force, &w.moment, data.force.as_mut_slice());
    }
    data.factor
        .factor(&data.mass_matrix)
        .map_err(|e| DynamicsError::SingularMass {
            index: e.index,
            pivot: e.pivot,
        })?;
    data.acceleration.copy_from(&data.force);
    data.factor.solve_in_place(&mut data.acceleration);
    if let Some(index) = data.acceleration.iter().position(|a| !a.re().is_finite()) {
        return Err(DynamicsError::NonFinite { index });
    }
    Ok(&data.acceleration)
}

/// Evaluates the frames at `q` and returns `A(q)` (n × m).
pub fn actuation_matrix<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
) -> &'a DMatrix<T> {
    model.chain.update_frames(&mut data.frames, q, None);
    fill_actuation(model, data, q);
    &data.actuation
}

fn fill_actuation<T: Real>(model: &Model, data: &mut Data<T>, q: &[T]) {
    if let Some(act) = &model.actuation {
        let frame = model.actuation_frame.map(|f| &data.frames.frames()[f]);
        act.matrix_into(&model.chain, q, frame, &mut data.actuation);
    }
}
