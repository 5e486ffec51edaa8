//! `M(q) = Σ_points w (m J_vᵀ J_v + J_ω,bᵀ I J_ω,b)` (model-spec §2), `J_ω,b = Rᵀ J_ω` the
//! body-frame angular Jacobian; quadrature points for distributed mass, one body per tip mass.

use crate::model::{Data, Model};
use kinematics::Real;
use nalgebra::DMatrix;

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
