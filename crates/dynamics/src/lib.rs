//! Lagrangian dynamics of continuum soft robots (paper eq. 3, model-spec §2–3):
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) + D q̇ + K q = A(q) u + J(q)ᵀ τ_ext`.
//!
//! A constant [`Model`] and a reusable [`Data`] workspace: every algorithm takes both, and
//! evaluating the dynamics in a loop allocates nothing. One module per algorithm, named for
//! what it computes. All derivatives by forward-mode autodiff (num-dual); every function is
//! generic over the scalar, so the dynamics themselves can be differentiated.
//!
//! The algorithms recurse over the segments (articulated body for `q̈`, O(N); composite rigid
//! body for `M`, O(N²); Newton–Euler for `n`, O(N)); [`mod@reference`] keeps the direct O(N³)
//! evaluation of the definitions that they are tested against.
//!
//! ```
//! use dynamics::{Data, Elasticity, MassModel, Model, SegmentModel, forward_dynamics, mass_matrix};
//! use kinematics::{Parametrization, Segment};
//! use nalgebra::Vector3;
//!
//! let elasticity = Elasticity { kappa: 10.0, kappa_phi: 10.0, kappa_dl: 2000.0, d: 5.0, d_phi: 5.0, d_dl: 20.0 };
//! let segment = SegmentModel {
//!     segment: Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.098),
//!     mass_model: MassModel::Distributed,
//!     mass: 1.0,
//!     inertia: Vector3::new(3e-4, 3e-4, 0.0),
//!     elasticity,
//! };
//! let model = Model::new(vec![segment], vec![], Vector3::new(0.0, 0.0, -9.81), None, 8).expect("valid robot");
//! let mut data = Data::<f64>::new(&model);
//!
//! let q = [0.05, -0.02, 0.0];
//! let m = mass_matrix(&model, &mut data, &q);
//! assert!(m.clone().cholesky().is_some()); // symmetric positive definite
//!
//! // Released from rest, the bent arm springs back: Δx accelerates towards 0.
//! let qddot = forward_dynamics(&model, &mut data, &q, &[0.0; 3], &[], None).expect("regular");
//! assert!(qddot[0] < 0.0);
//! ```

mod bias;
mod christoffel;
mod data;
mod energy;
mod error;
mod forward_dynamics;
mod linalg;
mod mass_matrix;
mod model;
mod recursive;
pub mod reference;
mod workspace;
mod wrench;

pub use bias::{bias, gravity_force, terms};
pub use christoffel::{coriolis_matrix, mass_matrix_gradient, mass_matrix_rate};
pub use data::{Data, update_frames};
pub use energy::{Energy, elastic_energy, energy, gravity_energy};
pub use error::DynamicsError;
pub use forward_dynamics::{
    actuation_matrix, forward_dynamics, forward_dynamics_forced, forward_dynamics_with_terms,
};
pub use linalg::NotPositiveDefinite;
pub use mass_matrix::mass_matrix;
pub use model::{
    DEFAULT_QUADRATURE_POINTS, Elasticity, MassModel, Model, ModelError, Payload, SegmentModel,
};
pub use wrench::TipWrench;
