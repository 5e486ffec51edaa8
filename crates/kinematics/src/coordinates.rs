//! Coordinates of one chain expressed in another's (model-spec §1): a ΔPCC plant seen through
//! a PCC model and the reverse, segment by segment.
//!
//! Per segment: the same parametrisation maps by identity (ΔPCC's `[Δx, Δy]` rescaled when
//! `d_Δ` differs); `Pcc → DeltaPcc` is `Δx = θ d_Δ cos φ`, `Δy = θ d_Δ sin φ`, smooth
//! everywhere; `DeltaPcc → Pcc` is `θ = ±|(Δx, Δy)| / d_Δ`, `φ = atan2(Δy, Δx)` (+ π for the
//! negative bend, + whole turns), the branch nearest a given configuration, defined except at
//! the straight pose, where `φ` keeps the value it is given to stay near. `Poly` maps only to
//! a `Poly` of the same order (its `θ_k` have no counterpart in the other forms).

use crate::chain::Chain;
use crate::scalar::Real;
use crate::segment::Parametrization;
use nalgebra::DMatrix;
use num_dual::Dual64;
use std::f64::consts::PI;

/// Below this bend (rad) a ΔPCC pose counts as straight: its PCC `φ` is undefined there.
pub const STRAIGHT_BEND: f64 = 1e-9;

/// Why two chains' coordinates cannot be mapped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoordinateMapError {
    /// The chains have different numbers of segments.
    #[error("the chains have {from} and {to} segments; coordinates map segment by segment")]
    SegmentCount {
        /// Segments of the source chain.
        from: usize,
        /// Segments of the target chain.
        to: usize,
    },
    /// Two segments' parametrisations have no map between them.
    #[error("segment {segment}: {from:?} coordinates cannot be expressed as {to:?}")]
    Parametrization {
        /// Segment index.
        segment: usize,
        /// Source parametrisation.
        from: Parametrization,
        /// Target parametrisation.
        to: Parametrization,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum SegmentMap {
    /// Same coordinates; ΔPCC bends multiplied by `scale` (`d_Δ,to / d_Δ,from`).
    Same { scale: f64 },
    /// `[φ, θ, δL] → [Δx, Δy, δL]`.
    PccToDelta { d_delta: f64 },
    /// `[Δx, Δy, δL] → [φ, θ, δL]`.
    DeltaToPcc { d_delta: f64 },
}

/// The map from one chain's configuration coordinates to another's (same segments, possibly
/// other parametrisations).
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinateMap {
    /// Per segment: the map, where its coordinates start in the source and target `q`, and
    /// how many the source has.
    segments: Vec<(SegmentMap, usize, usize, usize)>,
    from_dof: usize,
    to_dof: usize,
}

impl CoordinateMap {
    /// The map from `from`'s coordinates to `to`'s.
    pub fn new(from: &Chain, to: &Chain) -> Result<Self, CoordinateMapError> {
        let (a, b) = (from.segments(), to.segments());
        if a.len() != b.len() {
            return Err(CoordinateMapError::SegmentCount {
                from: a.len(),
                to: b.len(),
            });
        }
        let mut segments = Vec::with_capacity(a.len());
        for i in 0..a.len() {
            use Parametrization::{DeltaPcc, Pcc, Poly};
            let (pa, pb) = (a[i].parametrization(), b[i].parametrization());
            let map = match (pa, pb) {
                (Pcc | Poly { order: 0 }, Pcc | Poly { order: 0 }) => {
                    SegmentMap::Same { scale: 1.0 }
                }
                (Poly { order: x }, Poly { order: y }) if x == y => SegmentMap::Same { scale: 1.0 },
                (DeltaPcc { d_delta: x }, DeltaPcc { d_delta: y }) => {
                    SegmentMap::Same { scale: y / x }
                }
                (Pcc | Poly { order: 0 }, DeltaPcc { d_delta }) => {
                    SegmentMap::PccToDelta { d_delta }
                }
                (DeltaPcc { d_delta }, Pcc | Poly { order: 0 }) => {
                    SegmentMap::DeltaToPcc { d_delta }
                }
                _ => {
                    return Err(CoordinateMapError::Parametrization {
                        segment: i,
                        from: pa,
                        to: pb,
                    });
                }
            };
            segments.push((
                map,
                from.coordinates(i).start,
                to.coordinates(i).start,
                a[i].dof(),
            ));
        }
        Ok(Self {
            segments,
            from_dof: from.dof(),
            to_dof: to.dof(),
        })
    }

    /// Whether the map is the identity (same parametrisations and scales).
    pub fn is_identity(&self) -> bool {
        self.segments
            .iter()
            .all(|(m, _, _, _)| *m == SegmentMap::Same { scale: 1.0 })
    }

    /// Coordinates of the source chain.
    pub fn from_dof(&self) -> usize {
        self.from_dof
    }

    /// Coordinates of the target chain.
    pub fn to_dof(&self) -> usize {
        self.to_dof
    }

    /// `q` in the target's coordinates. `near` is a target configuration (e.g. the previous
    /// sample's): every PCC `φ` is taken on the branch nearest its `φ`, and kept at it where
    /// the pose is straight. Generic over dual numbers, so `apply` on a dual `q` gives `q̇`.
    pub fn apply<T: Real>(&self, q: &[T], near: &[f64]) -> Vec<T> {
        let mut out = vec![T::from(0.0); self.to_dof];
        for &(map, a, b, width) in &self.segments {
            match map {
                SegmentMap::Same { scale } => {
                    out[b..b + width].copy_from_slice(&q[a..a + width]);
                    if scale != 1.0 {
                        out[b] *= T::from(scale);
                        out[b + 1] *= T::from(scale);
                    }
                }
                SegmentMap::PccToDelta { d_delta } => {
                    let (phi, theta) = (q[a], q[a + 1]);
                    out[b] = theta * phi.cos() * T::from(d_delta);
                    out[b + 1] = theta * phi.sin() * T::from(d_delta);
                    out[b + 2] = q[a + 2];
                }
                SegmentMap::DeltaToPcc { d_delta } => {
                    let (dx, dy) = (q[a], q[a + 1]);
                    let r2 = dx * dx + dy * dy;
                    let phi_near = near.get(b).copied().unwrap_or(0.0);
                    if r2.re().sqrt() / d_delta < STRAIGHT_BEND {
                        // Straight: θ = 0 and φ undefined; θ̇ = |(Δẋ, Δẏ)|/d_Δ is lost here
                        // (a measure-zero instant on a trajectory).
                        out[b] = T::from(phi_near);
                        out[b + 1] = T::from(0.0);
                    } else {
                        // (φ, θ) and (φ + π, −θ) are the same pose: take the branch, and the
                        // turn of φ, nearest `near` in |Δφ| + |Δθ| (φ stays continuous when
                        // the arm bends through straight in one plane; θ changes sign).
                        let theta_near = near.get(b + 1).copied().unwrap_or(0.0);
                        let raw = dy.atan2(dx);
                        let bend = r2.re().sqrt() / d_delta;
                        let branch = |offset: f64, sign: f64| {
                            let base = raw.re() + offset;
                            let turns = ((phi_near - base) / (2.0 * PI)).round();
                            let phi = base + turns * 2.0 * PI;
                            let cost = (phi - phi_near).abs() + (sign * bend - theta_near).abs();
                            (cost, offset + turns * 2.0 * PI, sign)
                        };
                        let (plus, minus) = (branch(0.0, 1.0), branch(PI, -1.0));
                        let (_, shift, sign) = if minus.0 < plus.0 { minus } else { plus };
                        out[b] = raw + T::from(shift);
                        out[b + 1] = r2.sqrt() * T::from(sign / d_delta);
                    }
                    out[b + 2] = q[a + 2];
                }
            }
        }
        out
    }

    /// `(q, q̇)` in the target's coordinates (see [`CoordinateMap::apply`] for `near`).
    pub fn apply_with_rate(&self, q: &[f64], qdot: &[f64], near: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let seeded: Vec<Dual64> = q
            .iter()
            .zip(qdot)
            .map(|(&x, &v)| Dual64::new(x, v))
            .collect();
        let mapped = self.apply(&seeded, near);
        (
            mapped.iter().map(|d| d.re).collect(),
            mapped.iter().map(|d| d.eps).collect(),
        )
    }

    /// `∂q_to/∂q_from` at `q` (`to_dof × from_dof`), by forward-mode autodiff.
    pub fn jacobian(&self, q: &[f64], near: &[f64]) -> DMatrix<f64> {
        let mut jac = DMatrix::zeros(self.to_dof, self.from_dof);
        let mut seed = vec![0.0; self.from_dof];
        for c in 0..self.from_dof {
            seed.fill(0.0);
            seed[c] = 1.0;
            let (_, column) = self.apply_with_rate(q, &seed, near);
            jac.column_mut(c).copy_from_slice(&column);
        }
        jac
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::Segment;
    use proptest::prelude::*;

    fn chain(p: Parametrization) -> Chain {
        Chain::new(vec![Segment::new(p, 0.1), Segment::new(p, 0.2)])
    }

    const DELTA: Parametrization = Parametrization::DeltaPcc { d_delta: 1.0 };

    proptest! {
        /// PCC → ΔPCC → PCC is the identity (θ > 0, φ near the start), and the two chains'
        /// tips coincide: the map is the same physical pose.
        #[test]
        fn pcc_delta_round_trip_is_the_same_pose(
            phi in -3.0..3.0f64, theta in 0.01..1.5f64, dl in -0.01..0.01f64,
            phi2 in -3.0..3.0f64, theta2 in 0.01..1.5f64,
        ) {
            let (pcc, delta) = (chain(Parametrization::Pcc), chain(DELTA));
            let there = CoordinateMap::new(&pcc, &delta).expect("mappable");
            let back = CoordinateMap::new(&delta, &pcc).expect("mappable");
            let q = [phi, theta, dl, phi2, theta2, 0.0];
            let d = there.apply(&q, &[]);
            let q2 = back.apply(&d, &q);
            for (a, b) in q.iter().zip(&q2) {
                prop_assert!((a - b).abs() < 1e-12, "{q:?} → {q2:?}");
            }
            let (t1, t2) = (pcc.tip_pose(&q).position, delta.tip_pose(&d).position);
            prop_assert!((t1 - t2).norm() < 1e-12);
        }

        /// The rate through the map is the Jacobian times q̇, and equals a central difference.
        #[test]
        fn rates_are_the_jacobian_times_the_velocity(
            dx in -1.0..1.0f64, dy in -1.0..1.0f64, v in prop::array::uniform3(-1.0..1.0f64),
        ) {
            prop_assume!(dx.hypot(dy) > 0.05);
            let map = CoordinateMap::new(&chain(DELTA), &chain(Parametrization::Pcc)).expect("mappable");
            let q = [dx, dy, 0.0, 0.0, 0.0, 0.0];
            let qdot = [v[0], v[1], v[2], 0.0, 0.0, 0.0];
            let near = map.apply(&q, &[]);
            let (_, rate) = map.apply_with_rate(&q, &qdot, &near);
            let jv = map.jacobian(&q, &near) * nalgebra::DVector::from_column_slice(&qdot);
            let h = 1e-6;
            for i in 0..6 {
                let plus: Vec<f64> = q.iter().zip(&qdot).map(|(a, b)| a + h * b).collect();
                let minus: Vec<f64> = q.iter().zip(&qdot).map(|(a, b)| a - h * b).collect();
                let fd = (map.apply(&plus, &near)[i] - map.apply(&minus, &near)[i]) / (2.0 * h);
                prop_assert!((rate[i] - jv[i]).abs() < 1e-12);
                prop_assert!((rate[i] - fd).abs() < 1e-6 * (1.0 + fd.abs()));
            }
        }
    }

    #[test]
    fn phi_stays_on_the_branch_of_its_neighbour_and_holds_when_straight() {
        let map =
            CoordinateMap::new(&chain(DELTA), &chain(Parametrization::Pcc)).expect("mappable");
        // atan2 gives −π + 0.1; near φ = π it is read as π + 0.1.
        let q = [-(0.1f64.cos()), -(0.1f64.sin()), 0.0, 0.0, 0.0, 0.0];
        let near = [PI, 1.0, 0.0, 0.0, 0.0, 0.0];
        let mapped = map.apply(&q, &near);
        assert!((mapped[0] - (PI + 0.1)).abs() < 1e-12, "{mapped:?}");
        assert!((mapped[1] - 1.0).abs() < 1e-12);
        let straight = map.apply(&[0.0; 6], &[0.7, 0.2, 0.0, -0.3, 0.1, 0.0]);
        assert_eq!(&straight[..2], &[0.7, 0.0]);
        assert_eq!(&straight[3..5], &[-0.3, 0.0]);
    }

    #[test]
    fn negative_bends_and_straight_passages_keep_phi_continuous() {
        let map =
            CoordinateMap::new(&chain(DELTA), &chain(Parametrization::Pcc)).expect("mappable");
        // A PCC start with θ < 0 is read back as itself, not as (φ + π, −θ).
        let pcc =
            CoordinateMap::new(&chain(Parametrization::Pcc), &chain(DELTA)).expect("mappable");
        let start = [0.5, -0.05, 0.0, 0.0, 0.0, 0.0];
        let back = map.apply(&pcc.apply(&start, &[]), &start);
        assert!(
            (back[0] - 0.5).abs() < 1e-12 && (back[1] + 0.05).abs() < 1e-12,
            "{back:?}"
        );
        // Bending through straight in the plane φ = 0.3: θ changes sign, φ stays.
        let mut near = vec![0.3, 0.02, 0.0, 0.0, 0.0, 0.0];
        for step in 1..=8 {
            let theta = 0.02 - 0.005 * step as f64;
            let q = [
                theta * 0.3f64.cos(),
                theta * 0.3f64.sin(),
                0.0,
                0.0,
                0.0,
                0.0,
            ];
            let mapped = map.apply(&q, &near);
            if theta.abs() > 1e-12 {
                assert!((mapped[0] - 0.3).abs() < 1e-12, "step {step}: {mapped:?}");
                assert!((mapped[1] - theta).abs() < 1e-12, "step {step}: {mapped:?}");
            }
            near = mapped;
        }
    }

    #[test]
    fn unmappable_chains_are_named() {
        let poly = chain(Parametrization::Poly { order: 2 });
        let err =
            CoordinateMap::new(&poly, &chain(Parametrization::Pcc)).expect_err("not mappable");
        assert!(err.to_string().contains("segment 0"), "{err}");
        let one = Chain::new(vec![Segment::new(Parametrization::Pcc, 0.1)]);
        let err = CoordinateMap::new(&one, &chain(Parametrization::Pcc)).expect_err("not mappable");
        assert!(matches!(
            err,
            CoordinateMapError::SegmentCount { from: 1, to: 2 }
        ));
        assert!(
            CoordinateMap::new(&poly, &poly)
                .expect("mappable")
                .is_identity()
        );
    }

    #[test]
    fn delta_scales_rescale_the_bend_coordinates() {
        let a = chain(DELTA);
        let b = chain(Parametrization::DeltaPcc { d_delta: 2.0 });
        let map = CoordinateMap::new(&a, &b).expect("mappable");
        let q = [0.1, -0.2, 0.003, 0.3, 0.4, 0.0];
        let mapped = map.apply(&q, &[]);
        assert_eq!(mapped, vec![0.2, -0.4, 0.003, 0.6, 0.8, 0.0]);
        let (t1, t2) = (a.tip_pose(&q).position, b.tip_pose(&mapped).position);
        assert!((t1 - t2).norm() < 1e-12);
    }
}
