//! The direct algorithms the recursive ones are tested against (model-spec §2): every body's
//! full geometric Jacobian from [`kinematics::Chain::update_frames`], `M` summed from them, and
//! `q̈` by a dense Cholesky of `M`. O(N³) in the number of segments; kept as the reference.
//!
//! `M(q) = Σ_points w (m J_vᵀ J_v + J_ω,bᵀ I J_ω,b)`, `J_ω,b = Rᵀ J_ω` the body-frame angular
//! Jacobian. `C q̇` comes from the second-order kinematics, without the Christoffel tensor: for
//! every body it is the Newton–Euler force at `q̈ = 0`, `Σ w [m J_vᵀ (J̇_v q̇) + J_ω,bᵀ (I α_b +
//! ω_b × I ω_b)]`, which equals the Christoffel `C(q, q̇) q̇` because both are
//! `d/dt(∂T/∂q̇) − ∂T/∂q` at `q̈ = 0`.

use crate::data::Data;
use crate::error::DynamicsError;
use crate::forward_dynamics::{check_inputs, input_minus_bias, solve_dense};
use crate::model::Model;
use crate::wrench::TipWrench;
use kinematics::{Real, lift3};
use nalgebra::{DMatrix, DVector, Vector3};

/// Evaluates the frames at `q` (no velocities) and returns `M(q)`.
pub fn mass_matrix<'a, T: Real>(model: &Model, data: &'a mut Data<T>, q: &[T]) -> &'a DMatrix<T> {
    model.chain.update_frames(&mut data.frames, q, None);
    assemble_mass_matrix(model, data);
    &data.mass_matrix
}

/// Assembles `M` from the frames already in `data`.
pub(crate) fn assemble_mass_matrix<T: Real>(model: &Model, data: &mut Data<T>) {
    let Data {
        frames,
        mass_matrix,
        body_columns,
        ..
    } = data;
    mass_matrix.fill(T::from(0.0));
    for (f, frame) in frames.frames().iter().enumerate() {
        let mass = model.point_mass[f];
        let inertia = model.point_inertia[f];
        if mass == 0.0 && inertia == nalgebra::Vector3::zeros() {
            continue;
        }
        let (m, ixx, iyy, izz) = (
            T::from(mass),
            T::from(inertia.x),
            T::from(inertia.y),
            T::from(inertia.z),
        );
        let rt = frame.pose.rotation.transpose();
        let active = frame.active;
        for a in 0..active {
            body_columns[a] = rt * frame.jacobian_angular[a];
        }
        for a in 0..active {
            let (va, wa) = (&frame.jacobian_linear[a], &body_columns[a]);
            for b in 0..=a {
                let wb = &body_columns[b];
                let entry = m * va.dot(&frame.jacobian_linear[b])
                    + ixx * wa.x * wb.x
                    + iyy * wa.y * wb.y
                    + izz * wa.z * wb.z;
                mass_matrix[(a, b)] += entry;
            }
        }
    }
    let n = mass_matrix.nrows();
    for a in 0..n {
        for b in a + 1..n {
            mass_matrix[(a, b)] = mass_matrix[(b, a)];
        }
    }
}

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
    crate::bias::add_elastic(model, data, q, qdot);
}

/// Evaluates `M`, `n`, `A` and returns `q̈` by a Cholesky of `M`; every intermediate stays in
/// `data`.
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
    check_inputs(model, u)?;
    model.chain.update_frames(&mut data.frames, q, Some(qdot));
    assemble_mass_matrix(model, data);
    assemble_bias(model, data, q, qdot);
    fill_actuation(model, data, q);
    input_minus_bias(data, u);
    if let Some(xi) = generalized {
        for (f, &x) in data.force.iter_mut().zip(xi) {
            *f += x;
        }
    }
    if let Some(w) = external {
        let tip = &data.frames.frames()[model.tip_frame];
        tip.add_wrench_transpose(&w.force, &w.moment, data.force.as_mut_slice());
    }
    solve_dense(data)?;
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
