//! The bias `n(q, q̇) = C(q, q̇) q̇ + G(q) + D q̇ + K q` (paper eq. 3).
//!
//! `C q̇` comes directly from the second-order kinematics, without the Christoffel tensor: for
//! every body (quadrature slice, tip body or payload) it is the Newton–Euler force at `q̈ = 0`,
//! `Σ w [m J_vᵀ (J̇_v q̇) + J_ω,bᵀ (I α_b + ω_b × I ω_b)]`, which equals the Christoffel
//! `C(q, q̇) q̇` because both are `d/dt(∂T/∂q̇) − ∂T/∂q` at `q̈ = 0`.

use crate::model::{Data, Model};
use kinematics::{Real, lift3};
use nalgebra::{DVector, Vector3};

/// Evaluates the frames at `(q, q̇)` and fills `data.coriolis` (`C q̇`), `data.gravity` (`G`) and
/// `data.bias` (`n`); returns `n`.
pub fn bias<'a, T: Real>(
    model: &Model,
    data: &'a mut Data<T>,
    q: &[T],
    qdot: &[T],
) -> &'a DVector<T> {
    model.chain.update_frames(&mut data.frames, q, Some(qdot));
    assemble_bias(model, data, q, qdot);
    &data.bias
}

/// Evaluates the frames at `q` and returns `G(q) = ∂U_g/∂q`.
pub fn gravity_force<'a, T: Real>(model: &Model, data: &'a mut Data<T>, q: &[T]) -> &'a DVector<T> {
    model.chain.update_frames(&mut data.frames, q, None);
    assemble_gravity(model, data);
    &data.gravity
}

pub(crate) fn assemble_gravity<T: Real>(model: &Model, data: &mut Data<T>) {
    let g = lift3::<T>(&model.gravity);
    data.gravity.fill(T::from(0.0));
    for (f, frame) in data.frames.frames().iter().enumerate() {
        let mass = model.point_mass[f];
        if mass != 0.0 {
            // U = −m gᵀ p, so ∂U/∂q = −m J_vᵀ g.
            frame.add_wrench_transpose(
                &(g * T::from(-mass)),
                &Vector3::zeros(),
                data.gravity.as_mut_slice(),
            );
        }
    }
}

pub(crate) fn assemble_bias<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: &[T]) {
    assemble_gravity(model, data);
    data.coriolis.fill(T::from(0.0));
    for (f, frame) in data.frames.frames().iter().enumerate() {
        let mass = model.point_mass[f];
        let inertia = lift3::<T>(&model.point_inertia[f]);
        if mass == 0.0 && model.point_inertia[f] == Vector3::zeros() {
            continue;
        }
        let rot = frame.pose.rotation;
        let rt = rot.transpose();
        let omega_b = rt * frame.angular_velocity;
        let alpha_b = rt * frame.angular_bias;
        let i_omega = inertia.component_mul(&omega_b);
        let torque_b = inertia.component_mul(&alpha_b) + omega_b.cross(&i_omega);
        let force = frame.linear_bias * T::from(mass);
        // J_ω,bᵀ τ_b = J_ωᵀ (R τ_b).
        frame.add_wrench_transpose(&force, &(rot * torque_b), data.coriolis.as_mut_slice());
    }
    let n = q.len();
    for r in 0..n {
        let mut elastic = T::from(0.0);
        for c in 0..n {
            let (k, d) = (model.stiffness[(r, c)], model.damping[(r, c)]);
            if k != 0.0 {
                elastic += q[c] * T::from(k);
            }
            if d != 0.0 {
                elastic += qdot[c] * T::from(d);
            }
        }
        data.bias[r] = data.coriolis[r] + data.gravity[r] + elastic;
    }
}
