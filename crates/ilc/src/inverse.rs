//! The inverses the laws and the initial guess take: `m⁺` and its damped variant, and the
//! desired configurations of a nonlinear output map by inverse kinematics.

use crate::error::LawError;
use crate::reference::Reference;
use kinematics::{Chain, OutputMap};
use nalgebra::{DMatrix, DVector};

/// How close the inverse kinematics puts `h(q_d)` to `y_d` (output units; m for the tip):
/// 10⁻⁹ m is 10⁻⁶ of the 1 mm the Cartesian runs learn to, and Newton reaches it in 2–4 steps.
pub(crate) const PATH_TOLERANCE: f64 = 1e-9;

/// `q_d`, `q̇_d`, `q̈_d` along `reference` for a nonlinear `output`: `q_d(t_k)` by the damped
/// Newton solve of `h(q) = y_d(t_k)` started from `q_d(t_{k−1})` (from `start` at `t_0`), so
/// the path is continued without jumping branches, and on a redundant arm stays nearest the
/// previous sample. The derivatives follow from `y_d`'s through `J = ∂h(q_d)`:
/// `q̇_d = J⁺ ẏ_d`, `q̈_d = J⁺ (ÿ_d − J̇ q̇_d)`: exact where `J` is square (every shipped
/// tip-position robot), the minimum-norm rates otherwise, which the continuation follows to
/// first order in the sample period. Fails where `y_d` leaves the workspace.
pub(crate) fn desired_path(
    output: &OutputMap,
    chain: &Chain,
    reference: &Reference,
    start: &[f64],
) -> Result<[Vec<DVector<f64>>; 3], LawError> {
    let mut q = start.to_vec();
    let (mut qs, mut qdots, mut qddots) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..reference.len() {
        let y = &reference.y[k];
        q = output
            .inverse(chain, y, &q, PATH_TOLERANCE)
            .map_err(|e| LawError::Unreachable {
                sample: k,
                time: reference.time[k],
                point: y.iter().copied().collect(),
                residual: e.residual,
            })?;
        let j_inv = pinv(&output.jacobian(chain, &q), k, "∂h at q_d")?;
        let qdot = &j_inv * &reference.ydot[k];
        let drift = output.velocity_product(chain, &q, qdot.as_slice());
        qddots.push(&j_inv * (&reference.yddot[k] - drift));
        qs.push(DVector::from_column_slice(&q));
        qdots.push(qdot);
    }
    Ok([qs, qdots, qddots])
}

/// `m⁺`: the inverse of a square regular matrix by LU, `(mᵀm)⁻¹mᵀ` of a full-column-rank tall
/// one by QR, SVD otherwise. (nalgebra's SVD pseudo-inverse loses accuracy when singular values
/// nearly coincide, as the two bending ones of a symmetric segment do.)
pub(crate) fn pinv(
    m: &DMatrix<f64>,
    sample: usize,
    what: &'static str,
) -> Result<DMatrix<f64>, LawError> {
    let (rows, cols) = m.shape();
    if rows == cols {
        if let Some(inv) = m.clone().try_inverse() {
            return Ok(inv);
        }
    } else if rows > cols {
        let qr = m.clone().qr();
        let r = qr.r();
        if (0..cols).all(|i| r[(i, i)].abs() > 1e-12 * r.amax())
            && let Some(r_inv) = r.try_inverse()
        {
            return Ok(r_inv * qr.q().transpose());
        }
    }
    if rows < cols
        && let Ok(t) = pinv(&m.transpose(), sample, what)
    {
        return Ok(t.transpose());
    }
    m.clone()
        .pseudo_inverse(1e-12)
        .map_err(|_| LawError::Singular { sample, what })
}

/// `m⁺`, or with `damping > 0` the damped least-squares inverse `(mᵀm + μ²I)⁻¹mᵀ`,
/// `μ = damping · σ_max(m)`, through the SVD: each singular value σ becomes `σ / (σ² + μ²)`.
pub(crate) fn damped_pinv(
    m: &DMatrix<f64>,
    damping: f64,
    sample: usize,
    what: &'static str,
) -> Result<DMatrix<f64>, LawError> {
    if damping == 0.0 {
        return pinv(m, sample, what);
    }
    let svd = m.clone().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(LawError::Singular { sample, what });
    };
    let mu = damping * svd.singular_values.max();
    if !(mu > 0.0 && mu.is_finite()) {
        return Err(LawError::Singular { sample, what });
    }
    let inverted = svd.singular_values.map(|s| s / (s * s + mu * mu));
    Ok(v_t.transpose() * DMatrix::from_diagonal(&inverted) * u.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::{Parametrization, Segment};

    /// The reference `h(q(t))` of a configuration path `q(t)` (with `q̇`, `q̈`), every `period`.
    fn reference_of(
        output: &OutputMap,
        chain: &Chain,
        samples: usize,
        period: f64,
        path: impl Fn(f64) -> [DVector<f64>; 3],
    ) -> Reference {
        Reference::sample(samples, period, |t| {
            let [q, v, a] = path(t);
            let j = output.jacobian(chain, q.as_slice());
            let drift = output.velocity_product(chain, q.as_slice(), v.as_slice());
            (
                output.evaluate(chain, q.as_slice()),
                &j * &v,
                &j * a + drift,
            )
        })
    }

    #[test]
    fn a_square_tip_jacobian_gives_back_the_path_and_its_rates() {
        let chain = Chain::new(vec![Segment::new(
            Parametrization::DeltaPcc { d_delta: 1.0 },
            0.098,
        )]);
        let output = OutputMap::TipPosition;
        // Δx, Δy, δL as smooth functions of t (rad, rad, m), bent up to 0.3 rad.
        let path = |t: f64| {
            let v = |a: [f64; 3]| DVector::from_row_slice(&a);
            [
                v([0.3 * t.sin(), 0.2 * (2.0 * t).sin(), -0.004 * t.sin()]),
                v([0.3 * t.cos(), 0.4 * (2.0 * t).cos(), -0.004 * t.cos()]),
                v([-0.3 * t.sin(), -0.8 * (2.0 * t).sin(), 0.004 * t.sin()]),
            ]
        };
        let reference = reference_of(&output, &chain, 301, 0.01, path);
        let [q, qdot, qddot] = desired_path(&output, &chain, &reference, &[0.0; 3]).expect("path");
        for k in 0..reference.len() {
            let [q_true, v_true, a_true] = path(reference.time[k]);
            // 3 outputs, 3 coordinates: the inverse is unique, and the rates exact.
            assert!((&q[k] - q_true).amax() < 1e-7, "q at {k}");
            assert!((&qdot[k] - v_true).amax() < 1e-9, "q̇ at {k}");
            assert!((&qddot[k] - a_true).amax() < 1e-8, "q̈ at {k}");
        }
    }

    #[test]
    fn a_redundant_arm_follows_the_path_continuously_at_its_rates() {
        let chain = Chain::new(vec![
            Segment::new(Parametrization::Pcc, 0.3),
            Segment::new(Parametrization::Pcc, 0.3),
        ]);
        let output = OutputMap::TipPosition;
        let start = [0.2, 0.3, 0.0, 0.2, 0.3, 0.0];
        let path = |t: f64| {
            let s = DVector::from_row_slice(&start);
            let d = DVector::from_row_slice(&[0.5, 0.2, 0.01, -0.3, 0.4, 0.0]);
            [&s + &d * t.sin(), &d * t.cos(), -&d * t.sin()]
        };
        let period = 0.01;
        let reference = reference_of(&output, &chain, 201, period, path);
        let [q, qdot, _] = desired_path(&output, &chain, &reference, &start).expect("path");
        for k in 0..reference.len() {
            let y = output.evaluate(&chain, q[k].as_slice());
            assert!(
                (y - &reference.y[k]).norm() <= PATH_TOLERANCE,
                "h(q_d) at {k}"
            );
        }
        // Continued, not jumping between solutions: q_d's central difference is its rate J⁺ ẏ_d
        // (measured within 0.09 %: the continuation follows the minimum-norm rate).
        for k in 1..reference.len() - 1 {
            let central = (&q[k + 1] - &q[k - 1]) / (2.0 * period);
            let gap = (&central - &qdot[k]).norm();
            assert!(gap < 5e-3 * qdot[k].norm().max(0.1), "q̇ at {k}: {gap}");
        }
    }
}
