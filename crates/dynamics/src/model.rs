//! The constant robot description (`Model`); its reusable workspace is [`crate::Data`].

use actuation::{Actuation, ActuationError};
use kinematics::{Chain, FramePoint, Parametrization, Real, Segment, UnitQuadrature};
use nalgebra::{DMatrix, Vector3};
use std::num::NonZeroUsize;

/// How a segment's mass is placed (model-spec §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassModel {
    /// Mass and rotational inertia spread uniformly over `s ∈ [0, 1]`.
    #[default]
    Distributed,
    /// Mass and inertia lumped in one rigid body at the segment's tip frame.
    Tip,
}

/// Stiffness and damping of one segment (model-spec §3). `kappa_phi`, `d_phi` act on `φ` and
/// are unused by `DeltaPcc`. Units: N·m/rad (bending), N/m (elongation), and per second for `d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elasticity {
    /// Bending stiffness `κ`.
    pub kappa: f64,
    /// Stiffness on the bending-plane angle `κ_φ`.
    pub kappa_phi: f64,
    /// Axial stiffness `κ_δL`.
    pub kappa_dl: f64,
    /// Bending damping `d`.
    pub d: f64,
    /// Damping on `φ`, `d_φ`.
    pub d_phi: f64,
    /// Axial damping `d_δL`.
    pub d_dl: f64,
}

/// One segment: kinematics, inertia and elasticity.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentModel {
    /// Parametrisation and rest length.
    pub segment: Segment,
    /// Where the mass sits.
    pub mass_model: MassModel,
    /// Total mass (kg).
    pub mass: f64,
    /// Total body-frame rotational inertia `diag(I_xx, I_yy, I_zz)` (kg·m²).
    pub inertia: Vector3<f64>,
    /// Stiffness and damping.
    pub elasticity: Elasticity,
}

/// A point mass (kg) rigidly attached at arc length `s` of a segment (e.g. the 200 g load).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Mass (kg).
    pub mass: f64,
    /// Segment index, base first.
    pub segment: usize,
    /// Normalised arc length on that segment.
    pub s: f64,
}

/// Why a model could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModelError {
    /// A robot needs at least one segment.
    #[error("a robot needs at least one segment")]
    NoSegments,
    /// A parameter is out of its range.
    #[error("segment {segment}: {what} must be {rule} (got {value})")]
    Parameter {
        /// Segment index.
        segment: usize,
        /// Parameter name.
        what: &'static str,
        /// The rule it breaks.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
    /// A payload is misplaced or has a bad mass.
    #[error("payload {index}: {problem}")]
    Payload {
        /// Payload index.
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// Gravity is not finite.
    #[error("gravity must be finite")]
    Gravity,
    /// Quadrature needs at least one point.
    #[error("quadrature needs at least one point")]
    Quadrature,
    /// The actuation does not fit the robot.
    #[error("actuation: {0}")]
    Actuation(#[from] ActuationError),
}

/// The default number of Gauss–Legendre points per segment for distributed mass: it integrates
/// the paper's configurations to round-off (error below 1e-15 relative for bends up to π).
pub const DEFAULT_QUADRATURE_POINTS: usize = 8;

/// A constant robot: geometry, masses, stiffness, gravity and actuation. Algorithms take it
/// with a [`crate::Data`] workspace (Pinocchio's Model/Data split).
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) chain: Chain,
    pub(crate) segments: Vec<SegmentModel>,
    pub(crate) payloads: Vec<Payload>,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) stiffness: DMatrix<f64>,
    pub(crate) damping: DMatrix<f64>,
    pub(crate) actuation: Option<Actuation>,
    pub(crate) points: Vec<FramePoint>,
    pub(crate) point_mass: Vec<f64>,
    pub(crate) point_inertia: Vec<Vector3<f64>>,
    pub(crate) tip_frame: usize,
    pub(crate) actuation_frame: Option<usize>,
    pub(crate) quadrature_points: usize,
    /// Per segment, the arc lengths in `[0, 1)` of its bodies for the recursive algorithms
    /// (the tip, `s = 1`, is implicit) and the bodies on them.
    pub(crate) segment_arcs: Vec<Vec<f64>>,
    pub(crate) segment_bodies: Vec<Vec<Body>>,
    /// The segment each coordinate belongs to.
    pub(crate) coordinate_segment: Vec<usize>,
}

/// A rigid body of one segment, for the recursive algorithms: which of the segment's local
/// points carries it (the last is the tip), its mass (kg) and body-frame inertia (kg·m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Body {
    pub(crate) point: usize,
    pub(crate) mass: f64,
    pub(crate) inertia: Vector3<f64>,
}

/// Groups the massive points by segment: arcs off the tip, and the bodies on them.
fn bodies_by_segment(
    segments: usize,
    points: &[FramePoint],
    mass: &[f64],
    inertia: &[Vector3<f64>],
) -> (Vec<Vec<f64>>, Vec<Vec<Body>>) {
    let mut arcs: Vec<Vec<f64>> = vec![Vec::new(); segments];
    for p in points {
        if p.s != 1.0 && !arcs[p.segment].contains(&p.s) {
            arcs[p.segment].push(p.s);
        }
    }
    let mut bodies = vec![Vec::new(); segments];
    for ((p, &mass), &inertia) in points.iter().zip(mass).zip(inertia) {
        if mass == 0.0 && inertia == Vector3::zeros() {
            continue;
        }
        let along = &arcs[p.segment];
        let point = along.iter().position(|&s| s == p.s).unwrap_or(along.len());
        bodies[p.segment].push(Body {
            point,
            mass,
            inertia,
        });
    }
    (arcs, bodies)
}

impl Model {
    /// Builds and checks a model. `gravity` is in the base frame (m/s²), e.g. `[0, 0, −9.81]`
    /// standing up; `quadrature_points` is the Gauss–Legendre rule per distributed segment.
    pub fn new(
        segments: Vec<SegmentModel>,
        payloads: Vec<Payload>,
        gravity: Vector3<f64>,
        actuation: Option<Actuation>,
        quadrature_points: usize,
    ) -> Result<Self, ModelError> {
        if segments.is_empty() {
            return Err(ModelError::NoSegments);
        }
        if !gravity.iter().all(|g| g.is_finite()) {
            return Err(ModelError::Gravity);
        }
        let rule = UnitQuadrature::new(
            NonZeroUsize::new(quadrature_points).ok_or(ModelError::Quadrature)?,
        );
        for (i, seg) in segments.iter().enumerate() {
            validate_segment(i, seg)?;
        }
        let chain = Chain::new(segments.iter().map(|s| s.segment.clone()).collect());
        for (index, p) in payloads.iter().enumerate() {
            if !(p.mass.is_finite() && p.mass >= 0.0) {
                return Err(ModelError::Payload {
                    index,
                    problem: format!("mass must be finite and >= 0 (got {})", p.mass),
                });
            }
            if p.segment >= segments.len() {
                return Err(ModelError::Payload {
                    index,
                    problem: format!(
                        "segment {} does not exist ({} segments)",
                        p.segment,
                        segments.len()
                    ),
                });
            }
            if !(0.0..=1.0).contains(&p.s) {
                return Err(ModelError::Payload {
                    index,
                    problem: format!("s must be in [0, 1] (got {})", p.s),
                });
            }
        }
        if let Some(act) = &actuation {
            act.validate(&chain)?;
        }

        let mut points = Vec::new();
        let mut point_mass = Vec::new();
        let mut point_inertia = Vec::new();
        for (i, seg) in segments.iter().enumerate() {
            match seg.mass_model {
                MassModel::Distributed => {
                    for (&s, &w) in rule.nodes().iter().zip(rule.weights()) {
                        points.push(FramePoint { segment: i, s });
                        point_mass.push(seg.mass * w);
                        point_inertia.push(seg.inertia * w);
                    }
                }
                MassModel::Tip => {
                    points.push(FramePoint { segment: i, s: 1.0 });
                    point_mass.push(seg.mass);
                    point_inertia.push(seg.inertia);
                }
            }
        }
        for p in &payloads {
            points.push(FramePoint {
                segment: p.segment,
                s: p.s,
            });
            point_mass.push(p.mass);
            point_inertia.push(Vector3::zeros());
        }
        let massless = |points: &mut Vec<FramePoint>,
                        mass: &mut Vec<f64>,
                        inertia: &mut Vec<Vector3<f64>>,
                        at: FramePoint| {
            points.push(at);
            mass.push(0.0);
            inertia.push(Vector3::zeros());
            points.len() - 1
        };
        let tip_frame = massless(
            &mut points,
            &mut point_mass,
            &mut point_inertia,
            FramePoint {
                segment: segments.len() - 1,
                s: 1.0,
            },
        );
        let actuation_frame = actuation
            .as_ref()
            .and_then(Actuation::frame_point)
            .map(|at| massless(&mut points, &mut point_mass, &mut point_inertia, at));

        let (stiffness, damping) = elastic_matrices(&chain, &segments);
        let coordinate_segment = (0..chain.segments().len())
            .flat_map(|i| chain.coordinates(i).map(move |_| i))
            .collect();
        let (segment_arcs, segment_bodies) =
            bodies_by_segment(segments.len(), &points, &point_mass, &point_inertia);
        Ok(Self {
            chain,
            segments,
            payloads,
            gravity,
            stiffness,
            damping,
            actuation,
            points,
            point_mass,
            point_inertia,
            tip_frame,
            actuation_frame,
            quadrature_points,
            segment_arcs,
            segment_bodies,
            coordinate_segment,
        })
    }

    /// Number of configuration coordinates `n`.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// The kinematic chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The segments with their inertia and elasticity.
    pub fn segments(&self) -> &[SegmentModel] {
        &self.segments
    }

    /// The point payloads.
    pub fn payloads(&self) -> &[Payload] {
        &self.payloads
    }

    /// Gravity in the base frame (m/s²).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// The stiffness matrix `K` (n × n, block diagonal).
    pub fn stiffness(&self) -> &DMatrix<f64> {
        &self.stiffness
    }

    /// The damping matrix `D` (n × n, block diagonal).
    pub fn damping(&self) -> &DMatrix<f64> {
        &self.damping
    }

    /// The actuation, if the robot has one.
    pub fn actuation(&self) -> Option<&Actuation> {
        self.actuation.as_ref()
    }

    /// Number of actuator inputs `m` (0 without actuation).
    pub fn inputs(&self) -> usize {
        self.actuation.as_ref().map_or(0, Actuation::inputs)
    }

    /// Gauss–Legendre points per distributed segment.
    pub fn quadrature_points(&self) -> usize {
        self.quadrature_points
    }

    /// Row `r` of `K q + D q̇` (N·m or N); both are block diagonal, so only `r`'s segment
    /// block is read.
    pub(crate) fn elastic_force<T: Real>(&self, q: &[T], qdot: &[T], r: usize) -> T {
        let block = self.chain.coordinates(self.coordinate_segment[r]);
        let mut force = T::from(0.0);
        for c in block {
            let (k, d) = (self.stiffness[(r, c)], self.damping[(r, c)]);
            if k != 0.0 {
                force += q[c] * T::from(k);
            }
            if d != 0.0 {
                force += qdot[c] * T::from(d);
            }
        }
        force
    }

    /// The same robot with other payloads (e.g. a true plant carrying an unmodelled load).
    pub fn with_payloads(&self, payloads: Vec<Payload>) -> Result<Self, ModelError> {
        Model::new(
            self.segments.clone(),
            payloads,
            self.gravity,
            self.actuation.clone(),
            self.quadrature_points,
        )
    }
}

fn validate_segment(i: usize, seg: &SegmentModel) -> Result<(), ModelError> {
    let check = |what: &'static str, value: f64, positive: bool| {
        let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
        if ok {
            Ok(())
        } else {
            Err(ModelError::Parameter {
                segment: i,
                what,
                rule: if positive {
                    "finite and > 0"
                } else {
                    "finite and >= 0"
                },
                value,
            })
        }
    };
    check("length", seg.segment.length(), true)?;
    check("mass", seg.mass, false)?;
    for (name, v) in ["I_xx", "I_yy", "I_zz"].iter().zip(seg.inertia.iter()) {
        check(name, *v, false)?;
    }
    let e = &seg.elasticity;
    check("kappa", e.kappa, false)?;
    check("kappa_dl", e.kappa_dl, false)?;
    check("d", e.d, false)?;
    check("d_dl", e.d_dl, false)?;
    check("kappa_phi", e.kappa_phi, false)?;
    check("d_phi", e.d_phi, false)?;
    if let Parametrization::DeltaPcc { d_delta } = seg.segment.parametrization() {
        check("d_delta", d_delta, true)?;
    }
    Ok(())
}

/// `K` and `D`, block diagonal: `Pcc`/`Poly` blocks `[κ_φ; κ/(k+l+1); κ_δL]`, `DeltaPcc`
/// `diag(κ/d_Δ², κ/d_Δ², κ_δL)` (model-spec §3).
fn elastic_matrices(chain: &Chain, segments: &[SegmentModel]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = chain.dof();
    let mut k = DMatrix::zeros(n, n);
    let mut d = DMatrix::zeros(n, n);
    for (i, seg) in segments.iter().enumerate() {
        let o = chain.coordinates(i).start;
        let e = &seg.elasticity;
        match seg.segment.parametrization() {
            Parametrization::Pcc | Parametrization::Poly { .. } => {
                let modes = seg.segment.dof() - 2;
                k[(o, o)] = e.kappa_phi;
                d[(o, o)] = e.d_phi;
                for a in 0..modes {
                    for b in 0..modes {
                        let hilbert = 1.0 / (a + b + 1) as f64;
                        k[(o + 1 + a, o + 1 + b)] = e.kappa * hilbert;
                        d[(o + 1 + a, o + 1 + b)] = e.d * hilbert;
                    }
                }
                k[(o + modes + 1, o + modes + 1)] = e.kappa_dl;
                d[(o + modes + 1, o + modes + 1)] = e.d_dl;
            }
            Parametrization::DeltaPcc { d_delta } => {
                let s = 1.0 / (d_delta * d_delta);
                for a in 0..2 {
                    k[(o + a, o + a)] = e.kappa * s;
                    d[(o + a, o + a)] = e.d * s;
                }
                k[(o + 2, o + 2)] = e.kappa_dl;
                d[(o + 2, o + 2)] = e.d_dl;
            }
        }
    }
    (k, d)
}
