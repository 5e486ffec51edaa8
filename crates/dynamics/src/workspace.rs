//! The recursions' per-segment workspace inside [`crate::Data`] (see [`crate::recursive`]).

use crate::linalg::Cholesky;
use crate::model::Model;
use kinematics::{FrameState, LocalFramesData, Real};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

pub(crate) type V6<T> = Vector6<T>;
pub(crate) type M6<T> = Matrix6<T>;

/// The recursions' workspace, made once per model (nothing is allocated per call).
#[derive(Debug, Clone)]
pub(crate) struct Workspace<T: Real> {
    pub(crate) locals: LocalFramesData<T>,
    pub(crate) segments: Vec<SegmentTerms<T>>,
    /// The actuation frame with its full Jacobian (tip tendons), built in O(n).
    pub(crate) actuation_frame: FrameState<T>,
}

/// One segment's terms at the current state, in its base frame.
#[derive(Debug, Clone)]
pub(crate) struct SegmentTerms<T: Real> {
    pub(crate) offset: usize,
    pub(crate) dof: usize,
    /// Pose of the base frame in the robot base frame.
    pub(crate) rotation: Matrix3<T>,
    pub(crate) position: Vector3<T>,
    /// Angular velocity of the base frame (rad/s, its own axes).
    pub(crate) omega: Vector3<T>,
    /// `Σ Xᵀ M X`: the bodies' spatial inertia at the base origin.
    pub(crate) own_inertia: M6<T>,
    /// `Σ Xᵀ M G`: the bodies' momentum per unit rate of each local coordinate.
    pub(crate) own_coupling: Vec<V6<T>>,
    /// `Σ Gᵀ M G`: the segment's own block of `M`.
    pub(crate) own_mass: DMatrix<T>,
    /// `Σ Gᵀ c` and `Σ Xᵀ c`, `c = M β + [0; ω × I ω]`: the velocity-product forces.
    pub(crate) own_joint_bias: DVector<T>,
    pub(crate) own_bias: V6<T>,
    /// Tip frame in the base frame, its motion columns `S` and bias acceleration `β_t`.
    pub(crate) tip_rotation: Matrix3<T>,
    pub(crate) tip_position: Vector3<T>,
    pub(crate) tip_columns: Vec<V6<T>>,
    pub(crate) tip_bias: V6<T>,
    /// Articulated-body workspace: `U`, `D`, its factor, `D⁻¹(τ − e)`, `D⁻¹ Uᵀ` by rows.
    pub(crate) coupling: Vec<V6<T>>,
    pub(crate) joint_mass: DMatrix<T>,
    pub(crate) factor: Cholesky<T>,
    pub(crate) reduced: DVector<T>,
    pub(crate) gain: Vec<V6<T>>,
    /// Newton–Euler: the gravity and velocity parts of the base acceleration.
    pub(crate) gravity_acceleration: V6<T>,
    pub(crate) velocity_acceleration: V6<T>,
}

impl<T: Real> Workspace<T> {
    pub(crate) fn new(model: &Model) -> Self {
        let zero = T::from(0.0);
        let chain = &model.chain;
        let n = chain.dof();
        let segments = (0..chain.segments().len())
            .map(|i| {
                let range = chain.coordinates(i);
                let k = range.len();
                let column = vec![V6::zeros(); k];
                SegmentTerms {
                    offset: range.start,
                    dof: k,
                    rotation: Matrix3::identity(),
                    position: Vector3::zeros(),
                    omega: Vector3::zeros(),
                    own_inertia: M6::zeros(),
                    own_coupling: column.clone(),
                    own_mass: DMatrix::from_element(k, k, zero),
                    own_joint_bias: DVector::from_element(k, zero),
                    own_bias: V6::zeros(),
                    tip_rotation: Matrix3::identity(),
                    tip_position: Vector3::zeros(),
                    tip_columns: column.clone(),
                    tip_bias: V6::zeros(),
                    coupling: column.clone(),
                    joint_mass: DMatrix::from_element(k, k, zero),
                    factor: Cholesky::new(k),
                    reduced: DVector::from_element(k, zero),
                    gain: column,
                    gravity_acceleration: V6::zeros(),
                    velocity_acceleration: V6::zeros(),
                }
            })
            .collect();
        Self {
            locals: chain.local_frames_data(&model.segment_arcs),
            segments,
            actuation_frame: FrameState::at_base(n),
        }
    }
}
