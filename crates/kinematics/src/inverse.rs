//! Inverse kinematics of an output map: the configuration `q` with `h(q) = y`, by damped
//! Newton (Levenberg–Marquardt) steps from a start configuration.

use crate::chain::Chain;
use crate::output::OutputMap;
use nalgebra::{DMatrix, DVector};

/// How far a segment may stretch or shorten in the inverse (fraction of its rest length): the
/// kinematic model admits any `δL`, so without a bound every point is "reachable" by a
/// segment many times its length, or of negative length. ±50 % is far beyond what the
/// shipped arms do under their tendon limits (κ_δL = 10⁴ N/m: 100 N is 10 mm, 10 % of the
/// rig's 98 mm) and beyond where their models hold.
pub const ELONGATION_LIMIT: f64 = 0.5;

/// Newton iterations at most; from a nearby start (the previous sample of a path) the solve
/// takes 2–4.
const MAX_ITERATIONS: usize = 100;

/// No configuration within the bounds puts the output at the target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no configuration reaches it: the closest is {residual:.3e} away")]
pub struct Unreached {
    /// `‖y − h(q)‖` at the best configuration found (output units).
    pub residual: f64,
    /// That configuration.
    pub q: Vec<f64>,
}

impl OutputMap {
    /// `q` with `‖h(q) − y‖ ≤ tolerance`, by Levenberg–Marquardt from `start`: each step is the
    /// damped minimum-norm step `Jᵀ (J Jᵀ + μ² I)⁻¹ (y − h(q))`, `μ` raised until the residual
    /// falls and lowered after each success (Gauss–Newton near the solution, quadratic
    /// convergence). On an arm with more coordinates than outputs the minimum-norm steps
    /// stay near `start`: from the previous sample of a path, the solution closest to it (to
    /// first order). Every segment's `δL` is kept within ±[`ELONGATION_LIMIT`] of its rest
    /// length; a target outside that workspace ends as [`Unreached`].
    ///
    /// # Panics
    /// If `start` does not have `chain.dof()` entries or `y` not `self.dim(chain)`.
    pub fn inverse(
        &self,
        chain: &Chain,
        y: &DVector<f64>,
        start: &[f64],
        tolerance: f64,
    ) -> Result<Vec<f64>, Unreached> {
        assert_eq!(y.len(), self.dim(chain), "target of {} outputs", y.len());
        let mut q = start.to_vec();
        clamp_elongation(chain, &mut q);
        let mut residual = y - self.evaluate(chain, &q);
        let mut cost = residual.norm();
        // μ² relative to the largest diagonal entry of J Jᵀ (scale-free across output units).
        let mut damping = 1e-6;
        for _ in 0..MAX_ITERATIONS {
            if cost <= tolerance {
                return Ok(q);
            }
            if !cost.is_finite() {
                break;
            }
            let j = self.jacobian(chain, &q);
            let jjt = &j * j.transpose();
            let scale = jjt.diagonal().max().max(f64::MIN_POSITIVE);
            let mut improved = false;
            while damping < 1e12 {
                let damped = &jjt + DMatrix::identity(jjt.nrows(), jjt.nrows()) * (damping * scale);
                let Some(chol) = damped.cholesky() else {
                    damping *= 10.0;
                    continue;
                };
                let step = j.transpose() * chol.solve(&residual);
                let mut next: Vec<f64> = q.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
                clamp_elongation(chain, &mut next);
                let next_residual = y - self.evaluate(chain, &next);
                let next_cost = next_residual.norm();
                if next_cost < cost {
                    (q, residual, cost) = (next, next_residual, next_cost);
                    damping = (damping * 0.1).max(1e-12);
                    improved = true;
                    break;
                }
                damping *= 10.0;
            }
            if !improved {
                break;
            }
        }
        if cost <= tolerance {
            Ok(q)
        } else {
            Err(Unreached { residual: cost, q })
        }
    }
}

/// Every segment's `δL` (its last coordinate) into `±ELONGATION_LIMIT · L`.
fn clamp_elongation(chain: &Chain, q: &mut [f64]) {
    for (i, segment) in chain.segments().iter().enumerate() {
        let last = chain.coordinates(i).end - 1;
        let bound = ELONGATION_LIMIT * segment.length();
        q[last] = q[last].clamp(-bound, bound);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::{Parametrization, Segment};

    fn delta_pcc() -> Chain {
        Chain::new(vec![Segment::new(
            Parametrization::DeltaPcc { d_delta: 1.0 },
            0.098,
        )])
    }

    #[test]
    fn the_inverse_puts_the_tip_back_where_a_configuration_put_it() {
        let chain = delta_pcc();
        let q = [0.2, -0.1, -0.004];
        let y = OutputMap::TipPosition.evaluate(&chain, &q);
        let found = OutputMap::TipPosition
            .inverse(&chain, &y, &[0.0; 3], 1e-12)
            .expect("reachable");
        // 3 coordinates for 3 outputs: the solution is unique near q = 0.
        for (a, b) in found.iter().zip(q) {
            assert!((a - b).abs() < 1e-9, "{found:?} against {q:?}");
        }
    }

    #[test]
    fn a_redundant_arm_stays_near_its_start() {
        let chain = Chain::new(vec![
            Segment::new(Parametrization::Pcc, 0.3),
            Segment::new(Parametrization::Pcc, 0.3),
        ]);
        let start = [0.3, 0.4, 0.0, 0.3, 0.4, 0.0];
        let y0 = OutputMap::TipPosition.evaluate(&chain, &start);
        // 1 mm away: the solution moves the coordinates by about that, not to another branch.
        let target = &y0 + DVector::from_vec(vec![1e-3, 0.0, 0.0]);
        let q = OutputMap::TipPosition
            .inverse(&chain, &target, &start, 1e-12)
            .expect("reachable");
        let y = OutputMap::TipPosition.evaluate(&chain, &q);
        assert!((&y - &target).norm() < 1e-12);
        let moved = q
            .iter()
            .zip(start)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>();
        assert!(moved.sqrt() < 0.02, "moved {} in q", moved.sqrt());
    }

    #[test]
    fn a_target_beyond_the_stretch_is_unreached() {
        let chain = delta_pcc();
        // Twice the rest length straight ahead: δL would be +98 mm, beyond +49 mm.
        let target = DVector::from_vec(vec![0.0, 0.0, 0.196]);
        let err = OutputMap::TipPosition
            .inverse(&chain, &target, &[0.0; 3], 1e-9)
            .expect_err("out of reach");
        assert!(
            (err.residual - 0.049).abs() < 1e-6,
            "the closest is the fully stretched arm: {err}"
        );
    }
}
