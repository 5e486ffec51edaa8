//! One continuum segment: its configuration coordinates and its local pose `T(q_i, s)`.

use crate::pose::Pose;
use crate::quadrature::UnitQuadrature;
use crate::scalar::{
    Real, rotation_about_planar_axis, sinc_and_versine_of_angle, sinc_and_versine_of_squared,
};
use nalgebra::Vector3;
use std::num::NonZeroUsize;

/// How one segment's curvature is parametrised (model-spec §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parametrization {
    /// Piecewise constant curvature, `q_i = [φ, θ, δL]`; singular inertia at `θ = 0`.
    Pcc,
    /// Polynomial curvature `c(s) = Σ_k θ_k s^k`, `q_i = [φ, θ_0, …, θ_o, δL]`.
    Poly {
        /// Truncation order `o ≥ 0` (`o = 0` is `Pcc`).
        order: usize,
    },
    /// Singularity-free constant curvature, `q_i = [Δx, Δy, δL]`, `Δx = θ d_Δ cos φ`.
    DeltaPcc {
        /// The scale `d_Δ > 0` (m or dimensionless, 1 in the paper).
        d_delta: f64,
    },
}

impl Parametrization {
    /// Number of configuration coordinates `n_i`.
    pub fn dof(&self) -> usize {
        match self {
            Parametrization::Pcc | Parametrization::DeltaPcc { .. } => 3,
            Parametrization::Poly { order } => order + 3,
        }
    }
}

/// Points of the inner rule that integrates the tangent of a `Poly` segment.
pub const DEFAULT_TANGENT_QUADRATURE_POINTS: usize = 16;

/// A segment's kinematics: parametrisation and rest length.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    parametrization: Parametrization,
    length: f64,
    tangent_rule: UnitQuadrature,
}

impl Segment {
    /// A segment of rest length `length` (m, > 0).
    pub fn new(parametrization: Parametrization, length: f64) -> Self {
        let points = NonZeroUsize::new(DEFAULT_TANGENT_QUADRATURE_POINTS).expect("constant > 0");
        Self {
            parametrization,
            length,
            tangent_rule: UnitQuadrature::new(points),
        }
    }

    /// The parametrisation.
    pub fn parametrization(&self) -> Parametrization {
        self.parametrization
    }

    /// Rest length `L` (m).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Number of configuration coordinates `n_i`.
    pub fn dof(&self) -> usize {
        self.parametrization.dof()
    }

    /// The bend of the whole segment projected on the direction `β` (rad) of the base xy-plane,
    /// `θ cos(φ − β)` for `Pcc`, `α(1) cos(φ − β)` for `Poly`, `(Δx cos β + Δy sin β)/d_Δ` for
    /// `DeltaPcc`: how much a tendon at angle `β` shortens, per unit radius. Smooth everywhere.
    pub fn bend_toward<T: Real>(&self, q: &[T], beta: f64) -> T {
        let (sin_b, cos_b) = beta.sin_cos();
        match self.parametrization {
            Parametrization::Pcc => q[1] * (q[0] - T::from(beta)).cos(),
            Parametrization::Poly { order } => {
                poly_alpha(&q[1..order + 2], 1.0) * (q[0] - T::from(beta)).cos()
            }
            Parametrization::DeltaPcc { d_delta } => {
                (q[0] * T::from(cos_b) + q[1] * T::from(sin_b)) * T::from(1.0 / d_delta)
            }
        }
    }

    /// Pose at arc length `s ∈ [0, 1]` relative to the segment's base frame; `q` has `dof()`
    /// entries (rad, rad, m). The rotation maps segment-frame vectors to the base frame.
    pub fn local_pose<T: Real>(&self, q: &[T], s: f64) -> Pose<T> {
        self.shape(q).pose_at(s)
    }

    /// What the poses along the segment share at `q` (bending plane, arc length): evaluate
    /// it once, then [`Shape::pose_at`] for as many `s` as needed.
    pub fn shape<'a, T: Real>(&'a self, q: &'a [T]) -> Shape<'a, T> {
        debug_assert_eq!(q.len(), self.dof());
        let elongation = q[q.len() - 1];
        let arc = T::from(self.length) + elongation;
        let (plane_x, plane_y) = match self.parametrization {
            Parametrization::Pcc | Parametrization::Poly { .. } => {
                let (sin_phi, cos_phi) = q[0].sin_cos();
                (cos_phi, sin_phi)
            }
            Parametrization::DeltaPcc { d_delta } => {
                let inv_d = T::from(1.0 / d_delta);
                (q[0] * inv_d, q[1] * inv_d)
            }
        };
        Shape {
            segment: self,
            q,
            arc,
            plane_x,
            plane_y,
        }
    }
}

/// One segment at one configuration, ready to give poses at any `s` (see [`Segment::shape`]).
#[derive(Debug, Clone, Copy)]
pub struct Shape<'a, T: Real> {
    segment: &'a Segment,
    q: &'a [T],
    /// `L + δL` (m).
    arc: T,
    /// `(cos φ, sin φ)` for Pcc/Poly; `(Δx, Δy)/d_Δ` for ΔPCC.
    plane_x: T,
    plane_y: T,
}

impl<T: Real> Shape<'_, T> {
    /// Pose at arc length `s ∈ [0, 1]` relative to the segment's base frame.
    pub fn pose_at(&self, s: f64) -> Pose<T> {
        let sr = T::from(s);
        let (cx, cy, arc) = (self.plane_x, self.plane_y, self.arc);
        match self.segment.parametrization {
            Parametrization::Pcc => {
                let theta = self.q[1];
                let bend = theta * sr;
                let (sinc, versine) = sinc_and_versine_of_angle(bend);
                // (1 − cos θs)/θ = θ s² (1 − cos θs)/(θs)²; sin θs/θ = s sinc(θs).
                let lateral = arc * theta * T::from(s * s) * versine;
                Pose {
                    rotation: rotation_about_planar_axis(-cy * bend, cx * bend, (sinc, versine)),
                    position: Vector3::new(cx * lateral, cy * lateral, arc * sr * sinc),
                }
            }
            Parametrization::DeltaPcc { .. } => {
                let (wx, wy) = (-cy * sr, cx * sr);
                let (sinc, versine) = sinc_and_versine_of_squared(wx * wx + wy * wy);
                let lateral = arc * T::from(s * s) * versine;
                Pose {
                    rotation: rotation_about_planar_axis(wx, wy, (sinc, versine)),
                    position: Vector3::new(cx * lateral, cy * lateral, arc * sr * sinc),
                }
            }
            Parametrization::Poly { order } => {
                let thetas = &self.q[1..order + 2];
                let alpha = poly_alpha(thetas, s);
                // p(s) = (L + δL) ∫₀ˢ [cos φ sin α, sin φ sin α, cos α] dσ, Gauss–Legendre on [0, s].
                let rule = &self.segment.tangent_rule;
                let mut planar = T::from(0.0);
                let mut axial = T::from(0.0);
                for (&x, &wk) in rule.nodes().iter().zip(rule.weights()) {
                    let (sin_a, cos_a) = poly_alpha(thetas, s * x).sin_cos();
                    planar += sin_a * T::from(wk);
                    axial += cos_a * T::from(wk);
                }
                let scale = arc * sr;
                Pose {
                    rotation: rotation_about_planar_axis(
                        -cy * alpha,
                        cx * alpha,
                        sinc_and_versine_of_angle(alpha),
                    ),
                    position: Vector3::new(cx * planar * scale, cy * planar * scale, axial * scale),
                }
            }
        }
    }
}

/// `α(s) = Σ_k θ_k s^(k+1)/(k+1)`, by Horner's rule.
fn poly_alpha<T: Real>(thetas: &[T], s: f64) -> T {
    let mut acc = T::from(0.0);
    for (k, &theta) in thetas.iter().enumerate().rev() {
        acc = acc * T::from(s) + theta * T::from(1.0 / (k as f64 + 1.0));
    }
    acc * T::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn rz(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
    }
    fn ry(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
    }

    #[test]
    fn pcc_rotation_is_the_papers_product() {
        let seg = Segment::new(Parametrization::Pcc, 0.3);
        let (phi, theta, s) = (0.7, 1.3, 0.6);
        let pose = seg.local_pose(&[phi, theta, 0.01], s);
        let expected = rz(phi) * ry(theta * s) * rz(-phi);
        assert!((pose.rotation - expected).norm() < 1e-15);
    }

    #[test]
    fn pcc_closed_form_equals_quadrature_of_the_tangent() {
        let pcc = Segment::new(Parametrization::Pcc, 0.3);
        let poly0 = Segment::new(Parametrization::Poly { order: 0 }, 0.3);
        for &(phi, theta) in &[(0.4, 2.9), (-1.1, 1e-7), (2.0, 0.0), (0.3, -3.0)] {
            for s in [0.0, 0.25, 1.0] {
                let a = pcc.local_pose(&[phi, theta, -0.02], s);
                let b = poly0.local_pose(&[phi, theta, -0.02], s);
                assert!((a.position - b.position).norm() < 1e-15, "θ={theta} s={s}");
                assert!((a.rotation - b.rotation).norm() < 1e-15);
            }
        }
    }

    #[test]
    fn delta_pcc_equals_pcc_through_the_coordinate_map() {
        let pcc = Segment::new(Parametrization::Pcc, 0.098);
        let dpcc = Segment::new(Parametrization::DeltaPcc { d_delta: 1.3 }, 0.098);
        let (phi, theta): (f64, f64) = (2.2, 0.8);
        let q_delta = [theta * 1.3 * phi.cos(), theta * 1.3 * phi.sin(), 0.004];
        for s in [0.1, 0.5, 1.0] {
            let a = pcc.local_pose(&[phi, theta, 0.004], s);
            let b = dpcc.local_pose(&q_delta, s);
            assert!((a.position - b.position).norm() < 1e-15);
            assert!((a.rotation - b.rotation).norm() < 1e-15);
        }
    }

    #[test]
    fn straight_segment_is_along_z() {
        for p in [
            Parametrization::Pcc,
            Parametrization::Poly { order: 3 },
            Parametrization::DeltaPcc { d_delta: 1.0 },
        ] {
            let seg = Segment::new(p, 0.2);
            let q = vec![0.0; seg.dof()];
            let pose = seg.local_pose(&q, 1.0);
            assert!((pose.position - Vector3::new(0.0, 0.0, 0.2)).norm() < 1e-15);
            assert!((pose.rotation - Matrix3::identity()).norm() < 1e-15);
        }
    }

    #[test]
    fn backbone_runs_base_to_tip_along_the_arc() {
        use crate::Chain;
        let chain = Chain::new(vec![
            Segment::new(Parametrization::Pcc, 0.3),
            Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.2),
        ]);
        let q = [0.4, 1.1, 0.0, 0.3, -0.2, 0.0];
        let line = chain.backbone(&q, 50);
        assert_eq!(line.len(), 101);
        assert_eq!(line[0], Vector3::zeros());
        assert!((line[100] - chain.tip_pose(&q).position).norm() < 1e-15);
        // Unstretched: the polyline's length tends to the rest length 0.5 m from below.
        let length: f64 = line.windows(2).map(|p| (p[1] - p[0]).norm()).sum();
        assert!(length < 0.5 && length > 0.5 - 1e-4, "{length}");
    }
}
