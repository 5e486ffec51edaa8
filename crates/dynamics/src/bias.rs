//! The bias `n(q, q̇) = C(q, q̇) q̇ + G(q) + D q̇ + K q` (paper eq. 3) by recursive Newton–Euler
//! at `q̈ = 0` over the segments (see [`crate::recursive`]).

use crate::data::Data;
use crate::model::Model;
use kinematics::Real;
use nalgebra::DVector;

/// Fills `data.coriolis` (`C q̇`), `data.gravity` (`G`) and `data.bias` (`n`); returns `n`.
pub fn bias<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
    qdot: &[T],
) -> &'a DVector<T> {
    crate::recursive::newton_euler(model, data, q, Some(qdot));
    add_elastic(model, data, q, qdot);
    &data.bias
}

/// `G(q) = ∂U_g/∂q` into `data.gravity`.
pub fn gravity_force<'a, T: Real>(model: &Model, data: &'a mut Data<T>, q: &[T]) -> &'a DVector<T> {
    crate::recursive::newton_euler(model, data, q, None);
    &data.gravity
}

/// Every term of the dynamics at `(q, q̇)` from one walk of the chain: `data.mass_matrix`,
/// `data.coriolis`, `data.gravity`, `data.bias` and `data.actuation`.
pub fn terms<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: &[T]) {
    crate::recursive::terms(model, data, q, qdot);
    add_elastic(model, data, q, qdot);
}

/// `n = C q̇ + G + D q̇ + K q` from `data.coriolis` and `data.gravity`.
pub(crate) fn add_elastic<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: &[T]) {
    for r in 0..q.len() {
        data.bias[r] = data.coriolis[r] + data.gravity[r] + model.elastic_force(q, qdot, r);
    }
}
