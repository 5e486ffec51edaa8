//! The full Coriolis matrix from the Christoffel symbols of `M`, and `Ṁ`, by one dual pass of
//! the mass matrix per coordinate. For tests and analysis: the dynamics use `C q̇` directly.

use crate::data::Data;
use crate::mass_matrix::mass_matrix;
use crate::model::Model;
use kinematics::Real;
use nalgebra::DMatrix;
use num_dual::Dual;

/// `∂M/∂q_k` for every `k` (n matrices of n × n).
pub fn mass_matrix_gradient<T: Real>(model: &Model, q: &[T]) -> Vec<DMatrix<T>> {
    let mut data = Data::<Dual<T>>::new(model);
    let mut seeded: Vec<Dual<T>> = q.iter().map(|&x| Dual::from_re(x)).collect();
    (0..q.len())
        .map(|k| {
            seeded[k].eps = T::from(1.0);
            let dm = mass_matrix(model, &mut data, &seeded).map(|x| x.eps);
            seeded[k].eps = T::from(0.0);
            dm
        })
        .collect()
}

/// `C(q, q̇)` with `C_ij = Σ_k Γ_ijk q̇_k`, `Γ_ijk = ½ (∂_k M_ij + ∂_j M_ik − ∂_i M_jk)`, so that
/// `Ṁ − 2C` is skew-symmetric.
pub fn coriolis_matrix<T: Real>(model: &Model, q: &[T], qdot: &[T]) -> DMatrix<T> {
    let dm = mass_matrix_gradient(model, q);
    let n = q.len();
    DMatrix::from_fn(n, n, |i, j| {
        let mut c = T::from(0.0);
        for k in 0..n {
            c += (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qdot[k];
        }
        c * T::from(0.5)
    })
}

/// `Ṁ = Σ_k ∂M/∂q_k q̇_k`, by one dual pass along `q̇`.
pub fn mass_matrix_rate<T: Real>(model: &Model, q: &[T], qdot: &[T]) -> DMatrix<T> {
    let mut data = Data::<Dual<T>>::new(model);
    let seeded: Vec<Dual<T>> = q.iter().zip(qdot).map(|(&x, &v)| Dual::new(x, v)).collect();
    mass_matrix(model, &mut data, &seeded).map(|x| x.eps)
}
