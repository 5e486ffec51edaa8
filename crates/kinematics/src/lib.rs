//! Kinematics of continuum soft robots: curvature to pose.
//!
//! Segments parametrised by piecewise constant curvature ([`Parametrization::Pcc`]),
//! polynomial curvature ([`Parametrization::Poly`]) or the singularity-free ΔPCC
//! ([`Parametrization::DeltaPcc`]) are chained on the robot's base frame. Every function is
//! generic over the scalar ([`Real`]: `f64` or any, possibly nested, num-dual number), so
//! derivatives come from forward-mode autodiff. Units are SI; arc length is normalised,
//! `s ∈ [0, 1]` on every segment; all poses are in the base frame.
//!
//! ```
//! use kinematics::{Chain, FramePoint, Parametrization, Segment};
//!
//! // Two PCC segments of 0.3 m, q = [φ₁, θ₁, δL₁, φ₂, θ₂, δL₂].
//! let chain = Chain::new(vec![
//!     Segment::new(Parametrization::Pcc, 0.3),
//!     Segment::new(Parametrization::Pcc, 0.3),
//! ]);
//! let q = [0.0, 0.5, 0.0, 0.0, 0.5, 0.0];
//! let tip = chain.tip_pose(&q);
//! assert!(tip.position.x > 0.0); // bent towards +x (φ = 0)
//!
//! // Jacobian of the tip, 6 × n, linear rows first.
//! let jac = chain.jacobian(&q, 1, 1.0);
//! assert_eq!(jac.shape(), (6, 6));
//!
//! // The allocation-free pass used by the dynamics: poses, Jacobians, J q̇ and J̇ q̇.
//! let mut data = chain.frames_data::<f64>(&[FramePoint { segment: 1, s: 1.0 }]);
//! let qdot = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
//! chain.update_frames(&mut data, &q, Some(&qdot));
//! let frame = &data.frames()[0];
//! assert!((frame.jacobian_linear[1] - jac.fixed_view::<3, 1>(0, 1)).norm() < 1e-14);
//! ```

mod chain;
mod coordinates;
mod inverse;
mod output;
mod pose;
mod quadrature;
mod scalar;
mod segment;

pub use chain::{Chain, FramePoint, FrameState, FramesData, LocalFramesData, LocalPoint};
pub use coordinates::{CoordinateMap, CoordinateMapError, STRAIGHT_BEND};
pub use inverse::{ELONGATION_LIMIT, Unreached};
pub use output::{BendFlip, Component, OutputMap, common_unit};
pub use pose::Pose;
pub use quadrature::UnitQuadrature;
pub use scalar::{
    Real, angular_from_rotation_rate, lift3, rotation_about_planar_axis, rotation_from_vector,
    sinc_and_versine_of_angle, sinc_and_versine_of_squared, sinc_of_squared, skew,
    vee_of_skew_part, versine_ratio_of_squared,
};
pub use segment::{DEFAULT_TANGENT_QUADRATURE_POINTS, Parametrization, Segment};
