//! `M(q)` by the composite-rigid-body recursion over the segments (see [`crate::recursive`]).

use crate::data::Data;
use crate::model::Model;
use kinematics::Real;
use nalgebra::DMatrix;

/// Evaluates `M(q)` (n × n, symmetric positive definite away from a `Pcc` singularity).
pub fn mass_matrix<'a, T: Real>(model: &Model, data: &'a mut Data<T>, q: &[T]) -> &'a DMatrix<T> {
    crate::recursive::composite_mass_matrix(model, data, q);
    &data.mass_matrix
}
