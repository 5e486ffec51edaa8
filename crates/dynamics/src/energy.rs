//! Kinetic, gravitational and elastic energy (J).

use crate::data::Data;
use crate::model::Model;
use crate::reference::assemble_mass_matrix;
use kinematics::{Real, lift3};

/// The three energies of the robot at `(q, q̇)` (J).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Energy<T> {
    /// `½ q̇ᵀ M(q) q̇`.
    pub kinetic: T,
    /// `U_g = −Σ m gᵀ p` over bodies and payloads (zero at the base height).
    pub gravity: T,
    /// `½ qᵀ K q`.
    pub elastic: T,
}

impl<T: Real> Energy<T> {
    /// Kinetic + gravity + elastic.
    pub fn total(&self) -> T {
        self.kinetic + self.gravity + self.elastic
    }
}

/// Evaluates the energies (updates `data`'s frames and mass matrix).
pub fn energy<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: &[T]) -> Energy<T> {
    model.chain.update_frames(&mut data.frames, q, None);
    assemble_mass_matrix(model, data);
    Energy {
        kinetic: kinetic_from_mass(data, qdot),
        gravity: gravity_energy_from_frames(model, data),
        elastic: elastic_energy(model, q),
    }
}

/// `U_g(q)` alone.
pub fn gravity_energy<T: Real>(model: &Model, data: &mut Data<T>, q: &[T]) -> T {
    model.chain.update_frames(&mut data.frames, q, None);
    gravity_energy_from_frames(model, data)
}

fn gravity_energy_from_frames<T: Real>(model: &Model, data: &Data<T>) -> T {
    let g = lift3::<T>(&model.gravity);
    let mut u = T::from(0.0);
    for (f, frame) in data.frames.frames().iter().enumerate() {
        let mass = model.point_mass[f];
        if mass != 0.0 {
            u -= g.dot(&frame.pose.position) * T::from(mass);
        }
    }
    u
}

fn kinetic_from_mass<T: Real>(data: &Data<T>, qdot: &[T]) -> T {
    let m = &data.mass_matrix;
    let n = qdot.len();
    let mut t = T::from(0.0);
    for a in 0..n {
        for b in 0..n {
            t += qdot[a] * m[(a, b)] * qdot[b];
        }
    }
    t * T::from(0.5)
}

/// `½ qᵀ K q`.
pub fn elastic_energy<T: Real>(model: &Model, q: &[T]) -> T {
    let k = &model.stiffness;
    let mut e = T::from(0.0);
    for a in 0..q.len() {
        for b in 0..q.len() {
            if k[(a, b)] != 0.0 {
                e += q[a] * q[b] * T::from(k[(a, b)]);
            }
        }
    }
    e * T::from(0.5)
}
