//! `q̈ = M⁻¹ (A u + Jᵀ τ_ext − n)` (paper eq. 3 with ξ = 0) by the articulated-body recursion
//! over the segments (see [`crate::recursive`]), and the actuation matrix.

use crate::data::Data;
use crate::error::DynamicsError;
use crate::model::Model;
use crate::wrench::TipWrench;
use kinematics::Real;
use nalgebra::{DMatrix, DVector};

/// Returns `q̈` (into `data.acceleration`) and fills `data.actuation` with `A(q)`. `u` has
/// `model.inputs()` entries (empty without actuation). O(N) in the segments; `M` and `n` are
/// not formed (see [`crate::terms`] for them).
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
    check_inputs(model, u)?;
    crate::recursive::articulated_body(model, data, q, qdot, u, external, generalized)?;
    check_finite(&data.acceleration)?;
    Ok(&data.acceleration)
}

/// `q̈` as [`forward_dynamics`] gives it (without `τ_ext`), from `M`, `n` and `A` formed by
/// [`crate::terms`] and a Cholesky of `M`; all of them stay in `data`. For callers that need
/// `M` at the same state anyway (the learning law, the trial-domain linearisation): one walk
/// of the chain instead of two. O(N²) for `M` and O(n³) for its factor.
pub fn forward_dynamics_with_terms<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
    qdot: &[T],
    u: &[T],
) -> Result<&'a DVector<T>, DynamicsError> {
    check_inputs(model, u)?;
    crate::bias::terms(model, data, q, qdot);
    input_minus_bias(data, u);
    solve_dense(data)?;
    Ok(&data.acceleration)
}

/// `data.force = A u − n` from `data.actuation` and `data.bias`.
pub(crate) fn input_minus_bias<T: Real>(data: &mut Data<T>, u: &[T]) {
    for r in 0..data.force.len() {
        let mut v = -data.bias[r];
        for (j, &uj) in u.iter().enumerate() {
            v += data.actuation[(r, j)] * uj;
        }
        data.force[r] = v;
    }
}

/// `q̈` of `M q̈ = data.force` into `data.acceleration`, by a Cholesky of `data.mass_matrix`.
pub(crate) fn solve_dense<T: Real>(data: &mut Data<T>) -> Result<(), DynamicsError> {
    data.factor
        .factor(&data.mass_matrix)
        .map_err(|e| DynamicsError::SingularMass {
            index: e.index,
            pivot: e.pivot,
        })?;
    data.acceleration.copy_from(&data.force);
    data.factor.solve_in_place(&mut data.acceleration);
    check_finite(&data.acceleration)
}

pub(crate) fn check_inputs(model: &Model, u: &[impl Sized]) -> Result<(), DynamicsError> {
    if u.len() != model.inputs() {
        return Err(DynamicsError::InputLength {
            got: u.len(),
            expected: model.inputs(),
        });
    }
    Ok(())
}

pub(crate) fn check_finite<T: Real>(acceleration: &DVector<T>) -> Result<(), DynamicsError> {
    match acceleration.iter().position(|a| !a.re().is_finite()) {
        Some(index) => Err(DynamicsError::NonFinite { index }),
        None => Ok(()),
    }
}

/// Returns `A(q)` (n × m).
pub fn actuation_matrix<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
) -> &'a DMatrix<T> {
    crate::recursive::actuation_only(model, data, q);
    &data.actuation
}
