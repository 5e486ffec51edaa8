//! Inputs the tendons can give: every learned input is replaced, sample by sample, by the
//! realisable wrench nearest it in the metric of the output it moves (constrained ILC by
//! projection, docs/learning.md "Inputs the tendons can give").

use crate::error::LawError;
use crate::model::{LearningModel, Local};
use crate::plant::TrialData;
use actuation::{TensionLimits, TensionMap};
use dynamics::Data;
use nalgebra::{DMatrix, DVector, Matrix3};

/// A projection moved a sample when it changed the input by more than this, relative to
/// `1 + ‖v‖` (the tension map's own rounding is ~1e-12 relative).
const MOVED: f64 = 1e-9;

/// What making one update realisable cost.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Projection {
    /// Samples whose update the projection changed (the limits cost the learning there).
    pub samples: usize,
    /// `max_k |v_k − v'_k|` per input component (N·m, N·m, N on tendons): what the limits
    /// withheld of the update.
    pub withheld_max: Vec<f64>,
    /// Per output component, the share (0…1) of the update's output change `Gₖ (v_k − v_prev,k)`
    /// that the projection removed, summed over the samples (`Gₖ = ∂h M⁻¹ A P`): near 1 where
    /// the limits stop the learning from moving that output at all.
    pub withheld_output_share: Vec<f64>,
}

/// An update made realisable, and what that cost.
pub type Realised = (Vec<DVector<f64>>, Projection);

impl LearningModel {
    /// The input whose tensions give the arm the generalised force `needed` (n entries) at
    /// the state `local` was evaluated at, `A (u − ū 1) = needed`, or, where no tensions within
    /// the limits can, the tensions whose output acceleration `∂h M⁻¹ A (u − ū 1)` is nearest
    /// that of `needed` (the metric the learning projects in; docs/learning.md, "Inputs the
    /// tendons can give"). `start = (A P)⁺ needed` is exact while `ū 1 + P v` stays within the
    /// limits; beyond them the tension map would meet `start` in the tension metric of the
    /// straight arm's `W`, which gives up bend to keep compression. The tensions come from a
    /// box-constrained least squares, the request is `W (u − ū 1)` (which the map gives back
    /// exactly); never further from `needed` than `start`. Returns the request and the
    /// tensions `map` gives for it.
    pub(crate) fn through_tensions(
        &self,
        map: &TensionMap,
        local: &Local,
        needed: &DVector<f64>,
        start: DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let tensions = |v: &DVector<f64>| {
            let mut u = DVector::zeros(map.tendons());
            map.tensions(v.as_slice(), u.as_mut_slice());
            u
        };
        let start_tensions = tensions(&start);
        let Some(minv) = local.mass.clone().try_inverse() else {
            return (start, start_tensions);
        };
        let weight = &local.dh * minv;
        let b = &weight * &local.tendon_actuation;
        let wanted = &weight * needed;
        let miss = |u: &DVector<f64>| (&wanted - &b * (u - &self.input_offset)).norm();
        let (limits, pretension) = (map.limits(), map.pretension());
        let x = box_least_squares(
            &b,
            &wanted,
            limits.min - pretension,
            limits.max - pretension,
        );
        let candidate = map.wrench_map() * x;
        let candidate_tensions = tensions(&candidate);
        if miss(&candidate_tensions) < miss(&start_tensions) {
            (candidate, candidate_tensions)
        } else {
            (start, start_tensions)
        }
    }

    /// The tendon map `v → u` the plant applies, `None` for direct actuation.
    pub fn tension_map(&self) -> Option<TensionMap> {
        let (min, max) = self.tension_limits?;
        let pretension = self.input_offset.iter().next().copied().unwrap_or(0.0);
        TensionMap::new(
            self.input_gain.clone(),
            pretension,
            TensionLimits { min, max },
        )
        .ok()
    }

    /// `inputs` with every sample replaced by the wrench the tendons deliver for it (the
    /// nearest realisable one in the tension metric), for an input with no trial behind it
    /// (the initial guess). Unchanged for direct actuation.
    pub fn delivered_inputs(&self, inputs: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let Some(map) = self.tension_map() else {
            return inputs.to_vec();
        };
        let mut u = vec![0.0; map.tendons()];
        inputs
            .iter()
            .map(|v| {
                map.tensions(v.as_slice(), &mut u);
                DVector::from_column_slice(map.delivered(&u).as_slice())
            })
            .collect()
    }

    /// The update `next` made realisable: sample k becomes the realisable wrench nearest it in
    /// the metric `Gₖᵀ W_y Gₖ` (`Gₖ = ∂h M⁻¹ A P` at the trial's state k, `W_y` = diag of
    /// `weights`, else I): among the inputs the tendons can give, the one whose output
    /// acceleration is nearest the update's. `previous` is the input `next` updates (for the
    /// shares). With `follow_moments` the axial force first moves with the least compression
    /// of the new moments (laws that do not learn it themselves; see docs/learning.md).
    /// `None` for direct actuation (nothing to project).
    pub fn realisable_update(
        &self,
        trial: &TrialData,
        previous: &[DVector<f64>],
        next: &[DVector<f64>],
        weights: Option<&DVector<f64>>,
        follow_moments: bool,
    ) -> Result<Option<Realised>, LawError> {
        let Some(map) = self.tension_map() else {
            return Ok(None);
        };
        let mut data = Data::<f64>::new(&self.model);
        let outputs = trial.y.first().map_or(0, DVector::len);
        let weights = weights
            .cloned()
            .unwrap_or_else(|| DVector::from_element(outputs, 1.0));
        let mut projected = Vec::with_capacity(next.len());
        let mut cost = Projection {
            samples: 0,
            withheld_max: vec![0.0; 3],
            withheld_output_share: vec![0.0; outputs],
        };
        let (mut withheld, mut intended) = (vec![0.0; outputs], vec![0.0; outputs]);
        for (k, v) in next.iter().enumerate() {
            let state = k.min(trial.q.len().saturating_sub(1));
            let (q, qdot) = (trial.q[state].as_slice(), trial.qdot[state].as_slice());
            let time = trial.time.get(state).copied().unwrap_or(0.0);
            let local = self.local(&mut data, q, qdot, state, time)?;
            let gain: DMatrix<f64> = &local.dh * &local.minv_a;
            let metric = output_metric(&gain, &weights);
            // The axial force is learned relative to the least compression the moments need
            // (tendons only pull: bending compresses); it follows the moments as they change.
            let mut candidate = v.clone();
            if let Some(p) = previous.get(k).filter(|_| follow_moments) {
                candidate[2] +=
                    map.least_compression([v[0], v[1]]) - map.least_compression([p[0], p[1]]);
            }
            let nearest = map.nearest_realisable(candidate.as_slice(), &metric);
            let out = DVector::from_column_slice(nearest.as_slice());
            let cut = v - &out;
            let step = previous.get(k).map_or_else(|| v.clone(), |p| v - p);
            for (i, wanted) in (&gain * step).iter().enumerate() {
                intended[i] += wanted.abs();
            }
            if cut.norm() > MOVED * (1.0 + v.norm()) {
                cost.samples += 1;
                for (m, c) in cost.withheld_max.iter_mut().zip(cut.iter()) {
                    *m = m.max(c.abs());
                }
                for (i, lost) in (&gain * &cut).iter().enumerate() {
                    withheld[i] += lost.abs();
                }
            }
            projected.push(out);
        }
        for (i, share) in cost.withheld_output_share.iter_mut().enumerate() {
            *share = if intended[i] > 0.0 {
                (withheld[i] / intended[i]).min(1.0)
            } else {
                0.0
            };
        }
        Ok(Some((projected, cost)))
    }
}

/// `Gᵀ diag(w) G` (3 × 3), made definite by a floor of 1e-9 of its trace (an output the
/// input cannot move then weighs nothing, the input's own size decides).
fn output_metric(gain: &DMatrix<f64>, weights: &DVector<f64>) -> Matrix3<f64> {
    let mut metric = Matrix3::<f64>::zeros();
    for r in 0..3 {
        for c in 0..3 {
            metric[(r, c)] = (0..gain.nrows())
                .map(|i| weights.get(i).copied().unwrap_or(1.0) * gain[(i, r)] * gain[(i, c)])
                .sum::<f64>();
        }
    }
    let floor = 1e-9 * metric.trace().max(f64::MIN_POSITIVE);
    metric + Matrix3::identity() * floor
}

/// `argmin ‖B x − b‖² + μ ‖x‖²` over `lo ≤ x_j ≤ hi` (B: k × m), by a primal active-set method
/// from the clamped unconstrained solution; `μ = 1e-12 tr(BᵀB)/m` picks the least `‖x‖` (the
/// tensions nearest the pre-tension) among equal fits, as the tension map does. Written by
/// hand: m ≤ 16 and it runs once per sample of an initial guess, where a QP crate's setup
/// would cost more than the solve (docs/learning.md).
fn box_least_squares(b: &DMatrix<f64>, rhs: &DVector<f64>, lo: f64, hi: f64) -> DVector<f64> {
    let m = b.ncols();
    let normal = b.transpose() * b;
    let mu = 1e-12 * normal.trace().max(f64::MIN_POSITIVE) / m.max(1) as f64;
    let gram = &normal + DMatrix::identity(m, m) * mu;
    let target = b.transpose() * rhs;
    // The free variables' optimum with the held ones fixed at their limits.
    let optimum = |x: &DVector<f64>, held: &[i8]| -> DVector<f64> {
        let free: Vec<usize> = (0..m).filter(|&j| held[j] == 0).collect();
        let mut out = x.clone();
        if free.is_empty() {
            return out;
        }
        let mut reduced = DMatrix::zeros(free.len(), free.len());
        let mut right = DVector::zeros(free.len());
        for (r, &i) in free.iter().enumerate() {
            right[r] = target[i]
                - (0..m)
                    .filter(|&j| held[j] != 0)
                    .map(|j| gram[(i, j)] * x[j])
                    .sum::<f64>();
            for (c, &j) in free.iter().enumerate() {
                reduced[(r, c)] = gram[(i, j)];
            }
        }
        if let Some(solution) = reduced.cholesky().map(|ch| ch.solve(&right)) {
            for (r, &i) in free.iter().enumerate() {
                out[i] = solution[r];
            }
        }
        out
    };
    let mut held = vec![0i8; m];
    let mut x = optimum(&DVector::zeros(m), &held);
    for j in 0..m {
        if x[j] <= lo {
            (x[j], held[j]) = (lo, -1);
        } else if x[j] >= hi {
            (x[j], held[j]) = (hi, 1);
        }
    }
    for _ in 0..(8 * m + 8) {
        let goal = optimum(&x, &held);
        // Step towards the subspace optimum, stopping at the first limit met.
        let (mut step, mut blocking) = (1.0, None);
        for j in (0..m).filter(|&j| held[j] == 0) {
            let d = goal[j] - x[j];
            let t = if x[j] + d < lo {
                (lo - x[j]) / d
            } else if x[j] + d > hi {
                (hi - x[j]) / d
            } else {
                continue;
            };
            if t < step {
                (step, blocking) = (t.max(0.0), Some((j, if d < 0.0 { -1 } else { 1 })));
            }
        }
        for j in (0..m).filter(|&j| held[j] == 0) {
            x[j] += step * (goal[j] - x[j]);
        }
        if let Some((j, side)) = blocking {
            (x[j], held[j]) = (if side < 0 { lo } else { hi }, side);
            continue;
        }
        // Release the held variable whose gradient points into the box, the largest first.
        let gradient = &gram * &x - &target;
        let scale = 1e-13 * (1.0 + target.amax());
        let release = (0..m)
            .map(|j| (j, -f64::from(held[j]) * gradient[j]))
            .filter(|&(j, pull)| held[j] != 0 && pull < -scale)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match release {
            Some((j, _)) => held[j] = 0,
            None => break,
        }
    }
    x
}
