//! Simulation of continuum soft robots: reference trajectories, the simulated robot (the twin,
//! which may differ from the learning model), and trials integrated by diffsol's stiff,
//! error-controlled BDF with the Jacobian from forward-mode autodiff.
//!
//! ```
//! use sim::{InputMap, PlantDifferences, SimSettings, Twin};
//! use dynamics::{Elasticity, MassModel, Model, SegmentModel};
//! use kinematics::{OutputMap, Parametrization, Segment};
//! use nalgebra::{DMatrix, DVector, Vector3};
//!
//! let e = Elasticity { kappa: 10.0, kappa_phi: 0.0, kappa_dl: 2000.0, d: 5.0, d_phi: 0.0, d_dl: 20.0 };
//! let seg = SegmentModel { segment: Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.098),
//!     mass_model: MassModel::Distributed, mass: 1.0, inertia: Vector3::new(3e-4, 3e-4, 0.0), elasticity: e };
//! let act = actuation::Actuation::Direct(DMatrix::identity(3, 3));
//! let model = Model::new(vec![seg], vec![], Vector3::new(0.0, 0.0, -9.81), Some(act), 8).expect("valid");
//! let twin = Twin { model, output: OutputMap::Identity, view: None, inputs: InputMap::Direct,
//!     differences: PlantDifferences::default(), settings: SimSettings::default(), initial_q: vec![0.0; 3] };
//!
//! // One second of a constant bending torque: the arm bends towards +Δx and settles.
//! let input = vec![DVector::from_vec(vec![0.5, 0.0, 0.0]); twin.samples(1.0)];
//! let record = twin.run_trial(0, &input, None).expect("regular trial");
//! assert_eq!(record.time.len(), 101);
//! assert!(record.q[100][0] > 0.0);
//! ```

mod plant;
mod step;
mod trajectory;
mod trial;

pub use plant::{Hit, InputMap, Integrator, ModelView, PlantDifferences, SimSettings, Twin};
pub use step::{StepSettings, Stepper};
pub use trajectory::Trajectory;
pub use trial::{Feedback, SolverStats, TrialError, TrialRecord};
