//! Bounded tension distribution: tendons only pull, `u_min ≤ u_j ≤ u_max`.
//!
//! Written here rather than taken from a QP crate: the problem is a box-constrained convex
//! quadratic in m ≤ ~12 variables, which a textbook primal active-set method solves exactly in a
//! few dense solves; the pure-Rust QP solvers (e.g. clarabel) are interior-point codes built for
//! large sparse problems and would add a heavy dependency for this.

use crate::ActuationError;
use nalgebra::{DMatrix, DVector};

/// Tension bounds (N), `0 ≤ min ≤ max`; `min > 0` keeps every tendon taut (the pre-tension).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionLimits {
    /// Lowest tension (N).
    pub min: f64,
    /// Highest tension (N).
    pub max: f64,
}

/// The outcome of [`crate::Actuation::distribute`].
#[derive(Debug, Clone, PartialEq)]
pub struct TensionDistribution {
    /// Tendon tensions `u_j` (N), within the limits.
    pub tensions: Vec<f64>,
    /// The wrench these tensions produce, `W u` (N·m, N·m, N).
    pub achieved: [f64; 3],
    /// Whether the request was met (to 1e-9 relative); `false` means it was saturated.
    pub met: bool,
    /// Tendons held at the lower limit.
    pub at_min: Vec<bool>,
    /// Tendons held at the upper limit.
    pub at_max: Vec<bool>,
}

impl TensionDistribution {
    /// The request could not be met within the limits.
    pub fn saturated(&self) -> bool {
        !self.met
    }
}

/// Relative weight of "stay near the pre-tension" against "meet the request".
const REGULARISATION: f64 = 1e-10;

pub(crate) fn distribute(
    w: &DMatrix<f64>,
    v: &[f64],
    limits: TensionLimits,
) -> Result<TensionDistribution, ActuationError> {
    if v.len() != 3 {
        return Err(ActuationError::RequestLength {
            got: v.len(),
            expected: 3,
        });
    }
    let TensionLimits { min, max } = limits;
    if !(min.is_finite() && max.is_finite() && 0.0 <= min && min <= max) {
        return Err(ActuationError::Limits { min, max });
    }
    let m = w.ncols();
    let v = DVector::from_column_slice(v);
    let preferred = DVector::from_element(m, min);
    let scale = (w.transpose() * w).trace().max(1e-300) / m as f64;
    let mu = REGULARISATION * scale;
    let h = w.transpose() * w + DMatrix::identity(m, m) * mu;
    let c = w.transpose() * &v + &preferred * mu;
    let mut u = box_qp(&h, &c, min, max);
    polish_exact(w, &v, &preferred, min, max, &mut u);
    let achieved = w * &u;
    let residual = (&achieved - &v).norm();
    let met = residual <= 1e-9 * (1.0 + v.norm());
    let tol = 1e-12 * (1.0 + max);
    Ok(TensionDistribution {
        achieved: [achieved[0], achieved[1], achieved[2]],
        met,
        at_min: u.iter().map(|&x| x <= min + tol).collect(),
        at_max: u.iter().map(|&x| x >= max - tol).collect(),
        tensions: u.iter().copied().collect(),
    })
}

/// Primal active-set method for `min ½uᵀHu − cᵀu`, `lo ≤ u ≤ hi`, `H ≻ 0`.
fn box_qp(h: &DMatrix<f64>, c: &DVector<f64>, lo: f64, hi: f64) -> DVector<f64> {
    let m = c.len();
    let mut u = DVector::from_element(m, lo);
    // 0: free, -1: at lo, +1: at hi. Start with everything at the lower bound (feasible).
    let mut state = vec![-1i8; m];
    for _ in 0..(20 * m + 20) {
        let free: Vec<usize> = (0..m).filter(|&j| state[j] == 0).collect();
        let target = solve_on_free(h, c, &u, &free);
        // Step towards the subspace minimiser, stopping at the first bound met.
        let mut step = 1.0;
        let mut blocking = None;
        for (idx, &j) in free.iter().enumerate() {
            let d = target[idx] - u[j];
            if d < 0.0 && u[j] + d < lo {
                let t = (lo - u[j]) / d;
                if t < step {
                    (step, blocking) = (t, Some((j, -1)));
                }
            } else if d > 0.0 && u[j] + d > hi {
                let t = (hi - u[j]) / d;
                if t < step {
                    (step, blocking) = (t, Some((j, 1)));
                }
            }
        }
        for (idx, &j) in free.iter().enumerate() {
            u[j] += step * (target[idx] - u[j]);
        }
        if let Some((j, side)) = blocking {
            u[j] = if side < 0 { lo } else { hi };
            state[j] = side;
            continue;
        }
        // At the subspace minimum: release the bound with the most wrong-signed multiplier.
        let grad = h * &u - c;
        let mut worst = (0.0, None);
        for j in 0..m {
            let wrong = match state[j] {
                -1 => -grad[j],
                1 => grad[j],
                _ => 0.0,
            };
            if wrong > worst.0 {
                worst = (wrong, Some(j));
            }
        }
        match worst.1 {
            Some(j) if worst.0 > 1e-14 * (1.0 + c.norm()) => state[j] = 0,
            _ => break,
        }
    }
    u
}

fn solve_on_free(
    h: &DMatrix<f64>,
    c: &DVector<f64>,
    u: &DVector<f64>,
    free: &[usize],
) -> DVector<f64> {
    let k = free.len();
    if k == 0 {
        return DVector::zeros(0);
    }
    let hff = DMatrix::from_fn(k, k, |a, b| h[(free[a], free[b])]);
    let rhs = DVector::from_fn(k, |a, _| {
        let j = free[a];
        c[j] - (0..u.len())
            .filter(|i| !free.contains(i))
            .map(|i| h[(j, i)] * u[i])
            .sum::<f64>()
    });
    match hff.clone().cholesky() {
        Some(ch) => ch.solve(&rhs),
        None => hff
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| DVector::from_fn(k, |a, _| u[free[a]])),
    }
}

/// Removes the small bias of the regularisation: on the final active set, take the exact
/// solution nearest the preferred tensions if it exists and stays within the bounds.
fn polish_exact(
    w: &DMatrix<f64>,
    v: &DVector<f64>,
    preferred: &DVector<f64>,
    lo: f64,
    hi: f64,
    u: &mut DVector<f64>,
) {
    let m = u.len();
    let tol = 1e-12 * (1.0 + hi);
    let free: Vec<usize> = (0..m)
        .filter(|&j| u[j] > lo + tol && u[j] < hi - tol)
        .collect();
    if free.len() < 3 {
        return;
    }
    let wf = DMatrix::from_fn(3, free.len(), |r, a| w[(r, free[a])]);
    let mut rest = v.clone();
    for j in (0..m).filter(|j| !free.contains(j)) {
        rest -= w.column(j) * u[j];
    }
    let pf = DVector::from_fn(free.len(), |a, _| preferred[free[a]]);
    let gram = &wf * wf.transpose();
    let Some(inv) = gram.try_inverse() else {
        return;
    };
    let uf = &pf + wf.transpose() * (inv * (rest - &wf * &pf));
    if uf.iter().all(|&x| x >= lo - tol && x <= hi + tol) {
        for (a, &j) in free.iter().enumerate() {
            u[j] = uf[a].clamp(lo, hi);
        }
    }
}
