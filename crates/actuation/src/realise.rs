//! From a requested tip wrench to tensions that deliver it: `v = W (u − ū 1)` with every
//! `u_j ∈ [u_min, u_max]` (tendons only pull), and the set of wrenches that such tensions can
//! deliver (the realisable set), onto which the learning projects its inputs.
//!
//! Written by hand, allocation-free (the rig calls it every 10 ms period): the problem is a
//! box-constrained least squares in `m ≤ MAX_TENDONS` tensions whose every linear solve is at
//! most 3 × 3 (docs/learning.md, "Inputs the tendons can give").

use crate::{ActuationError, TensionLimits};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// Tendons a [`TensionMap`] handles (stack buffers).
pub const MAX_TENDONS: usize = 16;

/// Relative weight of "stay near `ū + P v`" against "deliver the request": it picks one
/// tension set among the exact ones (the null space of `W`) and keeps every solve regular.
const REGULARISATION: f64 = 1e-12;

/// `v → u` for a tendon set: the wrench map `W` (3 × m), its pseudo-inverse `P = W⁺`, the
/// pre-tension `ū` and the tension limits.
///
/// [`TensionMap::tensions`] delivers every realisable request exactly (using the null space of
/// `W` where `ū + P v` would leave the limits), and meets the others as closely as the limits
/// allow in the tension metric `(W Wᵀ)⁻¹` (a moment error weighs as the tension difference
/// that would cause it).
#[derive(Debug, Clone, PartialEq)]
pub struct TensionMap {
    p: DMatrix<f64>,
    w: DMatrix<f64>,
    pretension: f64,
    limits: TensionLimits,
    /// `W Wᵀ` and its inverse: the tension metric's inverse and the metric.
    gram: Matrix3<f64>,
    gram_inv: Matrix3<f64>,
}

/// Which tensions a solution holds at a limit (`-1` lower, `+1` upper, `0` free).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActiveSet {
    state: [i8; MAX_TENDONS],
    len: usize,
}

impl ActiveSet {
    /// Whether tendon `j` is free (strictly within its limits).
    pub fn free(&self, j: usize) -> bool {
        self.state[j] == 0
    }

    /// Whether any tendon is held at a limit.
    pub fn any_held(&self) -> bool {
        self.state[..self.len].iter().any(|&s| s != 0)
    }
}

impl TensionMap {
    /// The map for `P` (m × 3, full column rank), pre-tension `ū` (N) and `limits`
    /// (`min ≤ ū ≤ max`, so that `v = 0` is realisable).
    pub fn new(
        p: DMatrix<f64>,
        pretension: f64,
        limits: TensionLimits,
    ) -> Result<Self, ActuationError> {
        let TensionLimits { min, max } = limits;
        if !(min.is_finite() && max.is_finite() && 0.0 <= min && min <= max) {
            return Err(ActuationError::Limits { min, max });
        }
        let m = p.nrows();
        let shape = || ActuationError::TendonMap {
            rows: m,
            cols: p.ncols(),
        };
        if p.ncols() != 3 || !(3..=MAX_TENDONS).contains(&m) {
            return Err(shape());
        }
        let w = (p.transpose() * &p)
            .try_inverse()
            .map(|inv| inv * p.transpose())
            .ok_or_else(shape)?;
        let gram: Matrix3<f64> = Matrix3::from_fn(|r, c| w.row(r).dot(&w.row(c)));
        let gram_inv = gram.try_inverse().ok_or_else(shape)?;
        Ok(Self {
            p,
            w,
            pretension,
            limits,
            gram,
            gram_inv,
        })
    }

    /// `P` (m × 3).
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// `W = P⁺` (3 × m): tensions `u` deliver `W (u − ū 1)`.
    pub fn wrench_map(&self) -> &DMatrix<f64> {
        &self.w
    }

    /// Pre-tension `ū` (N).
    pub fn pretension(&self) -> f64 {
        self.pretension
    }

    /// Tension limits (N).
    pub fn limits(&self) -> TensionLimits {
        self.limits
    }

    /// Number of tendons `m`.
    pub fn tendons(&self) -> usize {
        self.p.nrows()
    }

    /// Tensions `u` (N) for the request `v` (3 entries) into `u` (m entries), allocating
    /// nothing: exactly `ū + P v` while that is within the limits; otherwise the tensions
    /// within the limits whose wrench is nearest `v` in the tension metric, and among those
    /// (free tendons) nearest `ū`. Returns which tendons it held at a limit.
    ///
    /// # Panics
    /// If `v` has not 3 entries or `u` not m.
    pub fn tensions(&self, v: &[f64], u: &mut [f64]) -> ActiveSet {
        self.solve(v, &self.gram_inv, &self.gram, u)
    }

    /// The realisable wrench nearest `v` in the metric `metric` (3 × 3, symmetric positive
    /// definite): `W (u − ū 1)` for the tensions `u` within the limits that minimise
    /// `‖W (u − ū 1) − v‖²_metric`. A realisable `v` is returned unchanged (to rounding).
    pub fn nearest_realisable(&self, v: &[f64], metric: &Matrix3<f64>) -> Vector3<f64> {
        let metric_inv = metric.try_inverse().unwrap_or(self.gram);
        let mut u = [0.0; MAX_TENDONS];
        let m = self.tendons();
        self.solve(v, metric, &metric_inv, &mut u[..m]);
        self.delivered(&u[..m])
    }

    /// The largest `f_z` (N; the least compression) of a realisable wrench with the moments
    /// `[τx, τy]` (N·m), or of the nearest moments the limits allow. Tendons only pull, so
    /// bending loads them and `f_z = −Σ (u_j − ū)` can be no larger than this.
    pub fn least_compression(&self, moments: [f64; 2]) -> f64 {
        // Above every realisable f_z (all tensions at their minimum), so the nearest
        // realisable point keeping the moments maximises f_z.
        let ceiling = self.tendons() as f64 * (self.pretension - self.limits.min).max(0.0) + 1.0;
        self.nearest_keeping_moments(&[moments[0], moments[1], ceiling])[2]
    }

    /// The realisable wrench nearest `v` that keeps its moments wherever tensions within the
    /// limits can give them: the tension metric with the moments weighted 1e8 times (so a
    /// moment gives way only by ~1e-8 of what the axial force does).
    pub fn nearest_keeping_moments(&self, v: &[f64]) -> Vector3<f64> {
        let mut metric = self.gram_inv;
        for r in 0..2 {
            for c in 0..3 {
                metric[(r, c)] *= 1e4;
                metric[(c, r)] *= 1e4;
            }
        }
        self.nearest_realisable(v, &metric)
    }

    /// The wrench `W (u − ū 1)` that tensions `u` deliver.
    pub fn delivered(&self, u: &[f64]) -> Vector3<f64> {
        let mut out = Vector3::zeros();
        for (j, &uj) in u.iter().enumerate() {
            for r in 0..3 {
                out[r] += self.w[(r, j)] * (uj - self.pretension);
            }
        }
        out
    }

    /// The slope `∂u/∂v` (m × 3) on `active`'s free tendons (held ones do not move), into
    /// `out`: how small changes of the request move the tensions [`TensionMap::tensions`]
    /// returns.
    pub fn slope(&self, active: &ActiveSet, out: &mut [[f64; 3]; MAX_TENDONS]) {
        let m = self.tendons();
        let free = free_list(active, m);
        for row in out.iter_mut() {
            *row = [0.0; 3];
        }
        for c in 0..3 {
            let mut r = Vector3::zeros();
            r[c] = 1.0;
            let mut x = [0.0; MAX_TENDONS];
            self.free_solution(&free, &r, &self.gram, &self.gram_inv, &mut x);
            for &j in free.as_slice() {
                out[j][c] = x[j];
            }
        }
    }

    /// The box-constrained least squares `min ‖W x − v‖²_S` (ties: least `‖x‖`) over
    /// `x = u − ū 1 ∈ [min − ū, max − ū]`, by a primal active-set method started from the
    /// clamped `P v` (feasible).
    fn solve(
        &self,
        v: &[f64],
        metric: &Matrix3<f64>,
        metric_inv: &Matrix3<f64>,
        u: &mut [f64],
    ) -> ActiveSet {
        let m = self.tendons();
        assert_eq!(v.len(), 3, "a tendon request has 3 entries");
        assert_eq!(u.len(), m, "one tension per tendon");
        let (lo, hi) = (
            self.limits.min - self.pretension,
            self.limits.max - self.pretension,
        );
        let request = Vector3::new(v[0], v[1], v[2]);
        let mut active = ActiveSet {
            state: [0; MAX_TENDONS],
            len: m,
        };
        let mut x = [0.0; MAX_TENDONS];
        // A request whose tensions pass a limit by no more than rounding is delivered by the
        // clamped tensions as it is (the held ones still reported): sent through the
        // active-set solve, a request at a corner of the realisable set (every tendon at its
        // maximum) could come back 1e-6 inside it in an ill-conditioned metric.
        let rounding = 1e-12 * lo.abs().max(hi.abs()).max(1.0);
        let mut beyond = false;
        for j in 0..m {
            let mut xj = 0.0;
            for (k, &vk) in v.iter().enumerate() {
                xj += vk * self.p[(j, k)];
            }
            beyond |= xj < lo - rounding || xj > hi + rounding;
            x[j] = if xj < lo {
                active.state[j] = -1;
                lo
            } else if xj > hi {
                active.state[j] = 1;
                hi
            } else {
                xj
            };
        }
        if beyond {
            self.active_set_iterations(&request, metric, metric_inv, lo, hi, &mut x, &mut active);
        }
        for j in 0..m {
            // Exactly on a limit where the solution holds a tendon there.
            u[j] = (self.pretension + x[j]).clamp(self.limits.min, self.limits.max);
        }
        active
    }

    #[allow(clippy::too_many_arguments)]
    fn active_set_iterations(
        &self,
        request: &Vector3<f64>,
        metric: &Matrix3<f64>,
        metric_inv: &Matrix3<f64>,
        lo: f64,
        hi: f64,
        x: &mut [f64; MAX_TENDONS],
        active: &mut ActiveSet,
    ) {
        let m = self.tendons();
        let scale = 1.0 + request.norm();
        for _ in 0..(8 * m + 8) {
            // The free tensions' best values with the held ones fixed.
            let free = free_list(active, m);
            let mut rest = *request;
            for j in 0..m {
                if !active.free(j) {
                    for r in 0..3 {
                        rest[r] -= self.w[(r, j)] * x[j];
                    }
                }
            }
            let mut target = [0.0; MAX_TENDONS];
            self.free_solution(&free, &rest, metric, metric_inv, &mut target);
            // Step towards them, stopping at the first limit met.
            let (mut step, mut blocking) = (1.0, None);
            for &j in free.as_slice() {
                let d = target[j] - x[j];
                let room = if d < 0.0 { lo - x[j] } else { hi - x[j] };
                if d != 0.0 && (x[j] + d < lo || x[j] + d > hi) {
                    let t = (room / d).clamp(0.0, 1.0);
                    if t < step {
                        (step, blocking) = (t, Some((j, if d < 0.0 { -1 } else { 1 })));
                    }
                }
            }
            for &j in free.as_slice() {
                x[j] += step * (target[j] - x[j]);
            }
            if let Some((j, side)) = blocking {
                x[j] = if side < 0 { lo } else { hi };
                active.state[j] = side;
                continue;
            }
            // At the subspace optimum: release the held tendon whose multiplier has the wrong
            // sign (the gradient Wᵀ S (W x − v) points into the box), the largest first.
            let mut residual = -*request;
            for j in 0..m {
                for r in 0..3 {
                    residual[r] += self.w[(r, j)] * x[j];
                }
            }
            let pull = metric * residual;
            let mut worst = (1e-13 * scale, None);
            for j in 0..m {
                let g: f64 = (0..3).map(|r| self.w[(r, j)] * pull[r]).sum();
                let wrong = match active.state[j] {
                    -1 => -g,
                    1 => g,
                    _ => 0.0,
                };
                if wrong > worst.0 {
                    worst = (wrong, Some(j));
                }
            }
            match worst.1 {
                Some(j) => active.state[j] = 0,
                None => break,
            }
        }
    }

    /// The free tensions `x_F` that best meet `rest` (the request less the held tensions'
    /// wrench) into `out[j]` for the free `j`: with three or more free tendons the exact
    /// solution of least norm, `W_Fᵀ (W_F W_Fᵀ + μ S⁻¹)⁻¹ rest`; with fewer, the least squares
    /// `(W_Fᵀ S W_F + μ I)⁻¹ W_Fᵀ S rest` (every solve at most 3 × 3).
    fn free_solution(
        &self,
        free: &FreeList,
        rest: &Vector3<f64>,
        metric: &Matrix3<f64>,
        metric_inv: &Matrix3<f64>,
        out: &mut [f64; MAX_TENDONS],
    ) {
        let f = free.as_slice();
        if f.is_empty() {
            return;
        }
        if f.len() >= 3 {
            let mut gram = Matrix3::<f64>::zeros();
            for &j in f {
                let col = self.w.column(j);
                for r in 0..3 {
                    for c in 0..3 {
                        gram[(r, c)] += col[r] * col[c];
                    }
                }
            }
            let mu = REGULARISATION * gram.norm() / metric_inv.norm().max(f64::MIN_POSITIVE);
            let mut regularised: Matrix3<f64> = gram + metric_inv * mu;
            regularised = (regularised + regularised.transpose()) * 0.5;
            let y = regularised
                .cholesky()
                .map(|ch| ch.solve(rest))
                .unwrap_or_else(Vector3::zeros);
            for &j in f {
                out[j] = (0..3).map(|r| self.w[(r, j)] * y[r]).sum();
            }
        } else {
            // |F| ≤ 2: a 1 × 1 or 2 × 2 normal equation.
            let col =
                |a: usize| Vector3::new(self.w[(0, f[a])], self.w[(1, f[a])], self.w[(2, f[a])]);
            let mut h = [[0.0; 2]; 2];
            let mut b = [0.0; 2];
            for a in 0..f.len() {
                let sa = metric * col(a);
                b[a] = sa.dot(rest);
                for (c, hc) in h[a].iter_mut().enumerate().take(f.len()) {
                    *hc = sa.dot(&col(c));
                }
            }
            let size = h[0][0].abs() + h[1][1].abs();
            for (a, row) in h.iter_mut().enumerate().take(f.len()) {
                row[a] += REGULARISATION * size;
            }
            let sol = if f.len() == 1 {
                [b[0] / h[0][0], 0.0]
            } else {
                let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
                [
                    (h[1][1] * b[0] - h[0][1] * b[1]) / det,
                    (h[0][0] * b[1] - h[1][0] * b[0]) / det,
                ]
            };
            for (a, &j) in f.iter().enumerate() {
                out[j] = if sol[a].is_finite() { sol[a] } else { 0.0 };
            }
        }
    }
}

/// The free tendons of an active set, on the stack.
struct FreeList {
    index: [usize; MAX_TENDONS],
    len: usize,
}

impl FreeList {
    fn as_slice(&self) -> &[usize] {
        &self.index[..self.len]
    }
}

fn free_list(active: &ActiveSet, m: usize) -> FreeList {
    let mut list = FreeList {
        index: [0; MAX_TENDONS],
        len: 0,
    };
    for j in 0..m {
        if active.free(j) {
            list.index[list.len] = j;
            list.len += 1;
        }
    }
    list
}
