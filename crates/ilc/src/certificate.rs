//! The paper's conditions on the learning model along the reference, before any trial:
//! Proposition 1's `∂_q (K q + G) ≻ 0` (eq. 6), Assumption 1's full-rank `∂h M⁻¹ A`, and eq.
//! (27)'s `σ̄` for a pointwise law (Assumption 2's input is [`crate::model_based_inputs`]).
//! Numbers only: what holds is decided by the caller (`softilc-experiment`).

use crate::error::LawError;
use crate::law::{LearningGain, LearningLaw, ModelBasedSample, model_based_sample};
use crate::model::LearningModel;
use crate::reference::Reference;
use dynamics::{Data, Model, gravity_force};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// `∂_q (K q + G(q))` at `q` (n × n): the constant stiffness plus gravity's Jacobian, one dual
/// pass per coordinate (N·m/rad, N/m). (One pass of a 3-direction `DualSVec64` was slower.)
pub fn static_stiffness(model: &Model, q: &[f64]) -> DMatrix<f64> {
    static_stiffness_in(model, &mut Data::<Dual64>::new(model), q)
}

/// [`static_stiffness`] in a caller's workspace (one per path, not one per sample).
fn static_stiffness_in(model: &Model, data: &mut Data<Dual64>, q: &[f64]) -> DMatrix<f64> {
    let n = q.len();
    let mut out = model.stiffness().clone();
    for j in 0..n {
        let seeded: Vec<Dual64> = (q.iter().enumerate())
            .map(|(i, &x)| Dual64::new(x, if i == j { 1.0 } else { 0.0 }))
            .collect();
        let g = gravity_force(model, data, &seeded);
        for i in 0..n {
            out[(i, j)] += g[i].eps;
        }
    }
    out
}

/// Samples between two evaluations of the stiffness along the path: `q_d` moves smoothly, so
/// its minimum is then looked for at every sample within a stride either side of the smallest.
const STIFFNESS_STRIDE: usize = 5;

/// The smallest eigenvalue of `m`'s symmetric part (`∂_q G` is a Hessian, so symmetric up to
/// rounding).
pub fn smallest_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let symmetric = (m + m.transpose()) * 0.5;
    symmetric.symmetric_eigenvalues().min()
}

/// The equilibrium with no input (Proposition 1's `q̄`, `u ≡ 0`): `K q + G(q) = 0` by Newton's
/// method from `from`; `None` if it does not converge in 50 steps (to 1e-12 of the gravity
/// force's scale) or its Jacobian is singular on the way.
pub fn rest_equilibrium(model: &Model, from: &[f64]) -> Option<Vec<f64>> {
    let n = model.dof();
    let mut data = Data::<f64>::new(model);
    let mut dual = Data::<Dual64>::new(model);
    let mut q = DVector::from_column_slice(from);
    let residual = |q: &DVector<f64>, data: &mut Data<f64>| {
        model.stiffness() * q + gravity_force(model, data, q.as_slice())
    };
    let zero = vec![0.0; n];
    let scale = gravity_force(model, &mut data, &zero).norm().max(1.0);
    for _ in 0..50 {
        let r = residual(&q, &mut data);
        if r.norm() <= 1e-12 * scale {
            return Some(q.iter().copied().collect());
        }
        let step = static_stiffness_in(model, &mut dual, q.as_slice())
            .lu()
            .solve(&r)?;
        q -= step;
        if !q.iter().all(|x| x.is_finite()) {
            return None;
        }
    }
    None
}

/// Proposition 1 on the learning model: its equilibrium with no input (from straight, [`rest_equilibrium`])
/// and `λ_min(∂_q (K q + G))` there (a PCC bend kept off straight, where `φ` is undefined);
/// `None` if no equilibrium was found.
pub fn rest_stiffness(model: &LearningModel) -> Option<(Vec<f64>, f64)> {
    let zero = vec![0.0; model.model.dof()];
    let rest = rest_equilibrium(&model.model, &model.away_from_singularity(&zero))?;
    let at = model.away_from_singularity(&rest);
    Some((
        rest,
        smallest_eigenvalue(&static_stiffness(&model.model, &at)),
    ))
}

/// The conditions at every sample of the reference, on the learning model along `q_d` (eq.
/// 25's inverse solution, continued from `start`).
#[derive(Debug, Clone, PartialEq)]
pub struct PathConditions {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// `λ_min(∂_q (K q + G))` at `q_d(t_k)`: at every [`STIFFNESS_STRIDE`]-th sample, the
    /// last, and every sample within a stride of the smallest of those (`None` elsewhere).
    pub stiffness: Vec<Option<f64>>,
    /// `σ_min(∂h M⁻¹ A P)` at `(q_d, q̇_d)(t_k)`: 0 where the input cannot move some output.
    pub input_gain: Vec<f64>,
    /// `σ_max(∂h M⁻¹ A P)` there: what `input_gain` is small against.
    pub input_gain_largest: Vec<f64>,
    /// For each law, in the caller's order: eq. (27)'s `σ̄_k = ‖I − w Υ ∂h M⁻¹ A P‖₂` of a
    /// pointwise law at `q_d` (`w` its acceleration weight, 1 in the paper; a run evaluates
    /// the same at each trial's measured `q`); NaN where `Υ` is undefined; exactly 1 for
    /// `w = 0` (`Υ` not formed); `None` for a trial-domain law, which has no pointwise `Υ`.
    pub contraction: Vec<Vec<Option<f64>>>,
    /// The same with each `plant_gains[k]` in place of the model's `∂h M⁻¹ A P`.
    pub plant_contraction: Vec<Vec<Option<f64>>>,
    /// Eq. (25) at each sample ([`crate::model_based_inputs_along`], from the same model
    /// evaluation): Assumption 2's input.
    pub inputs: Vec<ModelBasedSample>,
}

/// [`PathConditions`] of each of `laws` (with its `inertia_bound`, eq. 34's `b_M`) on `model`
/// along `reference` at `desired`, the `[q_d, q̇_d, q̈_d]` of
/// [`LearningModel::desired_configurations_from`]: the model evaluated once per sample for all
/// of them; `plant_gains`, if given, is the true plant's `∂h M⁻¹ A P` at each sample.
pub fn path_conditions(
    model: &LearningModel,
    laws: &[(&LearningLaw, f64)],
    reference: &Reference,
    desired: &[Vec<DVector<f64>>; 3],
    plant_gains: Option<&[DMatrix<f64>]>,
) -> Result<PathConditions, LawError> {
    let [qd, qdot_d, qddot_d] = desired;
    let map = model.tension_map();
    let mut data = Data::<f64>::new(&model.model);
    let mut dual = Data::<Dual64>::new(&model.model);
    let p = model.controls();
    let identity = DMatrix::<f64>::identity(p, p);
    let mut out = PathConditions {
        time: reference.time.clone(),
        stiffness: Vec::with_capacity(qd.len()),
        input_gain: Vec::with_capacity(qd.len()),
        input_gain_largest: Vec::with_capacity(qd.len()),
        contraction: vec![Vec::with_capacity(qd.len()); laws.len()],
        plant_contraction: vec![Vec::with_capacity(qd.len()); laws.len()],
        inputs: Vec::with_capacity(qd.len()),
    };
    for k in 0..reference.len() {
        let time = reference.time[k];
        let local = model.local(&mut data, qd[k].as_slice(), qdot_d[k].as_slice(), k, time)?;
        let sample = model_based_sample(model, map.as_ref(), &local, &qddot_d[k], k)?;
        let gain = &sample.output_gain;
        let singular = gain.singular_values();
        out.input_gain.push(singular.min());
        out.input_gain_largest.push(singular.max());
        let plant = plant_gains.and_then(|g| g.get(k));
        for (l, &(law, inertia_bound)) in laws.iter().enumerate() {
            let (model_sigma, plant_sigma) = match &law.gain {
                // ‖I − 0 · Υ G‖ = 1 whatever Υ: not formed.
                LearningGain::Pointwise(_) if law.acceleration_weight == 0.0 => {
                    (Some(1.0), plant.map(|_| 1.0))
                }
                LearningGain::Pointwise(pointwise) => {
                    // Where Υ is undefined σ̄ is NaN (the caller says so), and the other
                    // conditions stand.
                    match pointwise.upsilon(&local, gain, inertia_bound, law.inverse_damping, k) {
                        Ok(upsilon) => {
                            let sigma = |g: &DMatrix<f64>| {
                                (&identity - &upsilon * g * law.acceleration_weight)
                                    .singular_values()
                                    .max()
                            };
                            (Some(sigma(gain)), plant.map(sigma))
                        }
                        Err(_) => (Some(f64::NAN), plant.map(|_| f64::NAN)),
                    }
                }
                LearningGain::TrialDomain(_) => (None, None),
            };
            out.contraction[l].push(model_sigma);
            out.plant_contraction[l].push(plant_sigma);
        }
        out.inputs.push(sample);
    }
    let mut stiffness_at = |k: usize| {
        let floored = model.away_from_singularity(qd[k].as_slice());
        smallest_eigenvalue(&static_stiffness_in(&model.model, &mut dual, &floored))
    };
    let n = qd.len();
    out.stiffness = vec![None; n];
    let coarse: Vec<usize> = (0..n)
        .step_by(STIFFNESS_STRIDE)
        .chain(n.checked_sub(1))
        .collect();
    for &k in &coarse {
        out.stiffness[k] = Some(stiffness_at(k));
    }
    let smallest = (coarse.iter().copied()).min_by(|&a, &b| {
        out.stiffness[a]
            .unwrap_or(f64::INFINITY)
            .total_cmp(&out.stiffness[b].unwrap_or(f64::INFINITY))
    });
    if let Some(k) = smallest {
        for j in k.saturating_sub(STIFFNESS_STRIDE)..(k + STIFFNESS_STRIDE).min(n) {
            if out.stiffness[j].is_none() {
                out.stiffness[j] = Some(stiffness_at(j));
            }
        }
    }
    Ok(out)
}
