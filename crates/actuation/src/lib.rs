//! Actuation of continuum soft robots (model-spec §4): the actuation matrix `A(q)` (n × m) that
//! maps actuator inputs `u` (tendon tensions, N) to generalised forces, the wrench map and the
//! `P` mapping between `v = [τx, τy, fz]` and tensions, and a bounded tension distribution.
//!
//! ```
//! use actuation::{Actuation, TensionLimits, Tendons};
//! use kinematics::{Chain, Parametrization, Segment};
//!
//! let chain = Chain::new(vec![Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.098)]);
//! let tendons = Tendons::evenly_spaced(4, 0.02, 0); // β = 0°, 90°, 180°, 270°, ρ = 2 cm
//! let act = Actuation::TipTendons(tendons);
//! let a = act.matrix(&chain, &[0.01, -0.02, 0.0]);
//! assert_eq!(a.shape(), (3, 4));
//!
//! // Tensions for a bending moment τy = 0.05 N·m with 5 N of axial compression; all pull ≥ 0.5 N.
//! let limits = TensionLimits { min: 0.5, max: 20.0 };
//! let out = act.distribute(&[0.0, 0.05, -5.0], limits).expect("tendon actuation");
//! assert!(out.met && out.tensions.iter().all(|&u| u >= 0.5 - 1e-12));
//! ```

mod realise;
mod tension;

use kinematics::{Chain, FramePoint, FrameState, Real, lift3};
use nalgebra::{DMatrix, Vector3};
use num_dual::Dual;

pub use realise::{ActiveSet, MAX_TENDONS, TensionMap};
pub use tension::{TensionDistribution, TensionLimits};

/// A set of tendons, all at radius `radius` (m) from the backbone, at angles `angles` (rad)
/// about the segment z axis measured from its x axis, ending at the tip of `segment`.
#[derive(Debug, Clone, PartialEq)]
pub struct Tendons {
    /// Distance of every tendon from the backbone (m).
    pub radius: f64,
    /// Angle `β_j` of each tendon (rad).
    pub angles: Vec<f64>,
    /// The segment at whose tip the tendons end (index, base first).
    pub segment: usize,
}

impl Tendons {
    /// `count` tendons at `β_j = 2π j / count`.
    pub fn evenly_spaced(count: usize, radius: f64, segment: usize) -> Self {
        let angles = (0..count)
            .map(|j| std::f64::consts::TAU * j as f64 / count as f64)
            .collect();
        Self {
            radius,
            angles,
            segment,
        }
    }

    /// Tip-frame attachment point `r_j = ρ [cos β_j, sin β_j, 0]` (m).
    pub fn attachment(&self, j: usize) -> Vector3<f64> {
        let (s, c) = self.angles[j].sin_cos();
        Vector3::new(self.radius * c, self.radius * s, 0.0)
    }

    /// The wrench map `W` (3 × m): `[τx, τy, fz] = W u` in the tip frame, for tension `u_j`
    /// pulling the tip towards the base at `r_j` (`f_j = [0, 0, −u_j]`).
    pub fn wrench_map(&self) -> DMatrix<f64> {
        DMatrix::from_fn(3, self.angles.len(), |r, j| {
            let (s, c) = self.angles[j].sin_cos();
            [-self.radius * s, self.radius * c, -1.0][r]
        })
    }
}

/// Errors of actuation set-up and use.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ActuationError {
    /// The direct matrix has the wrong number of rows.
    #[error("direct actuation matrix has {rows} rows, the robot has {dof} coordinates")]
    DirectRows {
        /// Rows given.
        rows: usize,
        /// Coordinates of the robot.
        dof: usize,
    },
    /// Tendons end at a segment the robot lacks.
    #[error("tendons end at segment {segment}, the robot has {segments} segments")]
    Segment {
        /// Segment named.
        segment: usize,
        /// Segments of the robot.
        segments: usize,
    },
    /// Non-positive radius, or fewer than three tendons (the wrench map needs rank 3).
    #[error(
        "tendon set needs radius > 0 and at least 3 tendons whose wrench map has rank 3 (radius {radius}, {count} tendons)"
    )]
    Geometry {
        /// Radius given (m).
        radius: f64,
        /// Number of tendons.
        count: usize,
    },
    /// The request has the wrong length.
    #[error("request has {got} entries, expected {expected}")]
    RequestLength {
        /// Entries given.
        got: usize,
        /// Entries expected.
        expected: usize,
    },
    /// Bounds are not `0 ≤ min ≤ max`, or not finite.
    #[error("tension limits must satisfy 0 <= min <= max and be finite (min {min}, max {max})")]
    Limits {
        /// Lower bound (N).
        min: f64,
        /// Upper bound (N).
        max: f64,
    },
    /// A tendon map's `P` is not m × 3 of full column rank with 3 ≤ m ≤ `MAX_TENDONS`.
    #[error(
        "the tendon map P is {rows} × {cols}: it needs 3 columns of full rank and 3 to {MAX_TENDONS} tendons"
    )]
    TendonMap {
        /// Rows of P (tendons).
        rows: usize,
        /// Columns of P.
        cols: usize,
    },
    /// Direct actuation has no tendons to distribute over.
    #[error("direct actuation has no tendons: its inputs are used as given")]
    NotTendons,
}

/// How actuator inputs enter the dynamics: the `A(q) u` term.
#[derive(Debug, Clone, PartialEq)]
pub enum Actuation {
    /// A constant `n × m` matrix (the paper's 2PCC uses `[I₃, I₃]ᵀ`).
    Direct(DMatrix<f64>),
    /// Tendons ending at a segment tip, each a pure force `[0, 0, −u_j]` in that tip frame at
    /// `r_j` (paper Sec. V-a): `A_j = J_T,jᵀ R_tip [0, 0, −1]ᵀ`.
    TipTendons(Tendons),
    /// Tendons routed along every segment up to `segment`, by virtual work of their length
    /// `l_j(q) = Σ_i (L_i + δL_i − ρ bend_i(β_j))`: `A_j = −(∂l_j/∂q)ᵀ`.
    RoutedTendons(Tendons),
}

impl Actuation {
    /// Checks the actuation against the chain it drives.
    pub fn validate(&self, chain: &Chain) -> Result<(), ActuationError> {
        match self {
            Actuation::Direct(a) if a.nrows() != chain.dof() => Err(ActuationError::DirectRows {
                rows: a.nrows(),
                dof: chain.dof(),
            }),
            Actuation::Direct(_) => Ok(()),
            Actuation::TipTendons(t) | Actuation::RoutedTendons(t) => {
                let segments = chain.segments().len();
                if t.segment >= segments {
                    return Err(ActuationError::Segment {
                        segment: t.segment,
                        segments,
                    });
                }
                let w = t.wrench_map();
                let rank_ok = t.angles.len() >= 3
                    && w.clone().svd(false, false).rank(1e-9 * t.radius.max(1.0)) == 3;
                if !(t.radius > 0.0 && t.radius.is_finite() && rank_ok) {
                    return Err(ActuationError::Geometry {
                        radius: t.radius,
                        count: t.angles.len(),
                    });
                }
                Ok(())
            }
        }
    }

    /// Number of inputs `m`.
    pub fn inputs(&self) -> usize {
        match self {
            Actuation::Direct(a) => a.ncols(),
            Actuation::TipTendons(t) | Actuation::RoutedTendons(t) => t.angles.len(),
        }
    }

    /// The frame whose pose and Jacobian [`Actuation::matrix_into`] needs, if any.
    pub fn frame_point(&self) -> Option<FramePoint> {
        match self {
            Actuation::TipTendons(t) => Some(FramePoint {
                segment: t.segment,
                s: 1.0,
            }),
            _ => None,
        }
    }

    /// `A(q)` into `out` (n × m) without allocating. `frame` is the state of
    /// [`Actuation::frame_point`] at `q` (ignored, and may be `None`, for the other kinds).
    ///
    /// # Panics
    /// If `out` has the wrong shape, or tip tendons are given no frame.
    pub fn matrix_into<T: Real>(
        &self,
        chain: &Chain,
        q: &[T],
        frame: Option<&FrameState<T>>,
        out: &mut DMatrix<T>,
    ) {
        assert_eq!(
            out.shape(),
            (chain.dof(), self.inputs()),
            "actuation matrix buffer shape"
        );
        out.fill(T::from(0.0));
        match self {
            Actuation::Direct(a) => {
                for (o, &x) in out.iter_mut().zip(a.iter()) {
                    *o = T::from(x);
                }
            }
            Actuation::TipTendons(t) => {
                let frame = frame.expect("tip tendons need the tip frame state");
                let rot = frame.pose.rotation;
                // Unit pull −z of the tip frame, in the base frame; moment r × f about the tip origin.
                let pull = -rot.column(2).into_owned();
                for j in 0..t.angles.len() {
                    let r = rot * lift3::<T>(&t.attachment(j));
                    let moment = r.cross(&pull);
                    let mut col = out.column_mut(j);
                    frame.add_wrench_transpose(&pull, &moment, col.as_mut_slice());
                }
            }
            Actuation::RoutedTendons(t) => {
                // A_j = −∂l_j/∂q: −1 on each δL_i, ρ ∂bend_i(β_j)/∂q_i on the bending coordinates.
                let mut buf = [Dual::from_re(T::from(0.0)); MAX_LOCAL_DOF];
                for i in 0..=t.segment {
                    let seg = &chain.segments()[i];
                    let range = chain.coordinates(i);
                    let qi = &q[range.clone()];
                    let last = range.end - 1;
                    let mut heap = Vec::new();
                    let local: &mut [Dual<T>] = if qi.len() <= MAX_LOCAL_DOF {
                        &mut buf[..qi.len()]
                    } else {
                        heap.resize(qi.len(), Dual::from_re(T::from(0.0)));
                        &mut heap
                    };
                    for (d, &x) in local.iter_mut().zip(qi) {
                        *d = Dual::from_re(x);
                    }
                    for (j, &beta) in t.angles.iter().enumerate() {
                        out[(last, j)] = T::from(-1.0);
                        for k in 0..qi.len() - 1 {
                            local[k].eps = T::from(1.0);
                            let bend = seg.bend_toward(local, beta);
                            local[k].eps = T::from(0.0);
                            out[(range.start + k, j)] = bend.eps * T::from(t.radius);
                        }
                    }
                }
            }
        }
    }

    /// `A(q)` (n × m); allocates (see [`Actuation::matrix_into`] for loops).
    pub fn matrix<T: Real>(&self, chain: &Chain, q: &[T]) -> DMatrix<T> {
        let mut out = DMatrix::from_element(chain.dof(), self.inputs(), T::from(0.0));
        match self.frame_point() {
            Some(point) => {
                let mut data = chain.frames_data::<T>(&[point]);
                chain.update_frames(&mut data, q, None);
                self.matrix_into(chain, q, Some(&data.frames()[0]), &mut out);
            }
            None => self.matrix_into(chain, q, None, &mut out),
        }
        out
    }

    /// The `P` mapping (m × 3), `u = v̄ + P v`: the pseudo-inverse of the wrench map, so that
    /// `W P = I₃`. `None` for direct actuation, whose inputs are used as given.
    pub fn p_mapping(&self) -> Option<DMatrix<f64>> {
        match self {
            Actuation::Direct(_) => None,
            Actuation::TipTendons(t) | Actuation::RoutedTendons(t) => {
                let w = t.wrench_map();
                let wwt = &w * w.transpose();
                wwt.try_inverse().map(|inv| w.transpose() * inv)
            }
        }
    }

    /// Tensions `u` (N) that produce the tip wrench `v = [τx, τy, fz]` (N·m, N·m, N; tip frame)
    /// with every `u_j` in `[limits.min, limits.max]`. Among exact solutions it returns the one
    /// nearest the pre-tension `limits.min`; a request outside the reachable set is met as
    /// closely as the limits allow and reported with `met = false`.
    pub fn distribute(
        &self,
        v: &[f64],
        limits: TensionLimits,
    ) -> Result<TensionDistribution, ActuationError> {
        match self {
            Actuation::Direct(_) => Err(ActuationError::NotTendons),
            Actuation::TipTendons(t) | Actuation::RoutedTendons(t) => {
                tension::distribute(&t.wrench_map(), v, limits)
            }
        }
    }
}

/// Segments with up to this many coordinates are differentiated on the stack.
const MAX_LOCAL_DOF: usize = 16;
