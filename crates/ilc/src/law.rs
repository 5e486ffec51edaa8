//! The learning law (model-spec §6, paper eq. 24 read as `Υ` on the whole correction):
//! `u_{j+1} = u_j + Υ_j [w (ÿ_d − ŷ̈_j) + K_V ė_j + K_P e_j]`,
//! `ŷ̈_j = ∂h(q_j) M⁻¹(q_j) (A(q_j) u_j − n(q_j, q̇_j)) + ∂̇h q̇_j`, evaluated on recorded trial j;
//! or one step of a law on the whole trial (`trial_domain.rs`).
//!
//! `u` here is the controller input (`v` for tendon robots, `u = ū + P v`), so the model's
//! actuation is `A(q) P` with the constant pre-tension force `A(q) ū` folded into the bias.

use crate::error::LawError;
use crate::inverse::{damped_pinv, pinv};
use crate::model::{LearningModel, Local};
use crate::plant::TrialData;
use crate::realisable::Projection;
use crate::reference::Reference;
use crate::reference::{flip_output_rate, flip_state};
use crate::trial_domain::{TrialLinearisation, TrialStep, q_norm_squared};
use dynamics::Data;
use nalgebra::{DMatrix, DVector};

/// The learning gain: a pointwise `Υ` (p × p) in the law of model-spec §6, or a law on the
/// whole trial (the model linearised along the recorded trial).
#[derive(Debug, Clone, PartialEq)]
pub enum LearningGain {
    /// `Υ` sample by sample.
    Pointwise(PointwiseGain),
    /// One step on the whole trial.
    TrialDomain(TrialDomainGain),
}

/// A pointwise `Υ` (p × p), evaluated sample by sample on the recorded trial.
#[derive(Debug, Clone, PartialEq)]
pub enum PointwiseGain {
    /// Eq. (34): `Υ = ζ (∂h A / b_M)⁺`, `b_M` given or `λ_max(M)` on the desired trajectory.
    Paper {
        /// `ζ ∈ (0, 1)`.
        zeta: f64,
        /// `b_M`; `None` computes it.
        inertia_bound: Option<f64>,
    },
    /// `Υ = ζ (∂h M⁻¹ A)⁺` on the recorded trial: eq. (27) holds with `σ̄ = 1 − ζ`.
    ModelInverse {
        /// `ζ ∈ (0, 1)`.
        zeta: f64,
    },
    /// `Υ = I` (the authors' hardware code).
    Identity,
}

/// A law on the whole trial, on the model linearised along trial j (`K_P`, `K_V`, `w` unused).
#[derive(Debug, Clone, PartialEq)]
pub enum TrialDomainGain {
    /// Norm-optimal ILC: `u_{j+1} = u_j + argmin ‖e_{j+1}‖²_Q + ‖u_{j+1} − u_j‖²_R`.
    NormOptimal {
        /// `Q = diag(q)`, one weight per output component (> 0).
        output_weights: DVector<f64>,
        /// `R = diag(r)`, one weight per controller input (> 0).
        input_weights: DVector<f64>,
    },
    /// Gradient ILC: `u_{j+1} = u_j + β Gᵀ Q e_j`, `β = step / λ_max(GᵀQG)`.
    Gradient {
        /// Step relative to the largest monotone one's half (`0 < step < 2`).
        step: f64,
        /// `Q = diag(q)`, one weight per output component (> 0).
        output_weights: DVector<f64>,
    },
}

impl From<PointwiseGain> for LearningGain {
    fn from(gain: PointwiseGain) -> Self {
        LearningGain::Pointwise(gain)
    }
}

impl From<TrialDomainGain> for LearningGain {
    fn from(gain: TrialDomainGain) -> Self {
        LearningGain::TrialDomain(gain)
    }
}

impl LearningGain {
    /// `Q`'s diagonal of the trial-domain laws.
    pub fn output_weights(&self) -> Option<&DVector<f64>> {
        match self {
            LearningGain::Pointwise(_) => None,
            LearningGain::TrialDomain(gain) => Some(gain.output_weights()),
        }
    }

    /// The same law `caution` times more careful ([`TrialDomainGain::cautious`]); the
    /// pointwise gains are returned unchanged.
    pub fn cautious(&self, caution: f64) -> LearningGain {
        match self {
            LearningGain::Pointwise(_) => self.clone(),
            LearningGain::TrialDomain(gain) => LearningGain::TrialDomain(gain.cautious(caution)),
        }
    }

    /// Whether the law works on the whole trial (its `σ̄` is the linear model's predicted
    /// trial-to-trial factor, not eq. 27's).
    pub fn is_trial_domain(&self) -> bool {
        matches!(self, LearningGain::TrialDomain(_))
    }
}

impl PointwiseGain {
    /// `Υ` (p × p) at sample `k`; `plant_gain` is the model's `∂h M⁻¹ A` there.
    pub(crate) fn upsilon(
        &self,
        local: &Local,
        plant_gain: &DMatrix<f64>,
        inertia_bound: f64,
        inverse_damping: f64,
        k: usize,
    ) -> Result<DMatrix<f64>, LawError> {
        Ok(match self {
            PointwiseGain::Paper { zeta, .. } => {
                damped_pinv(
                    &(&local.dh * &local.actuation / inertia_bound),
                    inverse_damping,
                    k,
                    "∂h A / b_M",
                )? * *zeta
            }
            PointwiseGain::ModelInverse { zeta } => {
                damped_pinv(plant_gain, inverse_damping, k, "∂h M⁻¹ A")? * *zeta
            }
            PointwiseGain::Identity => {
                let p = local.minv_a.ncols();
                DMatrix::identity(p, p)
            }
        })
    }
}

impl TrialDomainGain {
    /// `Q`'s diagonal.
    pub fn output_weights(&self) -> &DVector<f64> {
        match self {
            TrialDomainGain::NormOptimal { output_weights, .. }
            | TrialDomainGain::Gradient { output_weights, .. } => output_weights,
        }
    }

    /// The same law `caution` times more careful: `R × caution` (NormOptimal), `step / caution`
    /// (Gradient).
    pub fn cautious(&self, caution: f64) -> TrialDomainGain {
        match self {
            TrialDomainGain::NormOptimal {
                output_weights,
                input_weights,
            } => TrialDomainGain::NormOptimal {
                output_weights: output_weights.clone(),
                input_weights: input_weights * caution,
            },
            TrialDomainGain::Gradient {
                step,
                output_weights,
            } => TrialDomainGain::Gradient {
                step: step / caution,
                output_weights: output_weights.clone(),
            },
        }
    }

    /// This law's step on `lin` against `error`.
    fn step(
        &self,
        lin: &TrialLinearisation,
        error: &[DVector<f64>],
    ) -> Result<TrialStep, LawError> {
        match self {
            TrialDomainGain::NormOptimal {
                output_weights,
                input_weights,
            } => lin.norm_optimal(output_weights, input_weights, error),
            TrialDomainGain::Gradient {
                step,
                output_weights,
            } => lin.gradient(output_weights, *step, error),
        }
    }

    /// One step on the linearisation along trial j, the error weighed in the bend's chart
    /// where `y` holds a bending plane. Its `σ̄` is the linear model's predicted factor
    /// `‖ε_{j+1}‖_Q / ‖ε_j‖_Q` (< 1 by construction).
    fn update(
        &self,
        model: &LearningModel,
        reference: &Reference,
        input: &[DVector<f64>],
        trial: &TrialData,
    ) -> Result<Update, LawError> {
        // In the measured reading: the linearisation runs along the measured coordinates.
        let error: Vec<DVector<f64>> = (0..reference.len().min(trial.y.len()))
            .map(|k| reference.coordinate_error(k, &trial.y[k]))
            .collect();
        let lin = model.linearise(&reference.time, trial, input, model.input_hold)?;
        let chart = model.in_bend_chart(&lin, &trial.y);
        let cost_error = match &chart {
            Some(_) => model.trial_cost_error(reference, trial),
            None => error.clone(),
        };
        let weighed = chart.as_ref().unwrap_or(&lin);
        let mut step = self.step(weighed, &cost_error)?;
        let mut projection = None;
        // The step made realisable here, so that its prediction (and the trust region judging
        // trials by it) is the realisable step's, not the unconstrained one's.
        let wanted: Vec<DVector<f64>> = (input.iter().zip(&step.input_change))
            .map(|(u, du)| u + du)
            .collect();
        if let Some((projected, cost)) =
            model.realisable_update(trial, input, &wanted, Some(self.output_weights()), false)?
        {
            projection = Some(cost);
            let change: Vec<DVector<f64>> =
                (projected.iter().zip(input)).map(|(v, u)| v - u).collect();
            let response = weighed.response(&change);
            step = TrialStep {
                predicted_error: (cost_error.iter().zip(&response))
                    .map(|(e, dy)| e - dy)
                    .collect(),
                input_change: change,
            };
        }
        let q = self.output_weights();
        let before = q_norm_squared(q, &cost_error);
        let predicted_cost = q_norm_squared(q, &step.predicted_error);
        let contraction = if before > 0.0 {
            (predicted_cost / before).sqrt()
        } else {
            0.0
        };
        // The report's prediction is in the output's own coordinates, not the chart's.
        let predicted_error = if chart.is_some() {
            let response = lin.response(&step.input_change);
            error.iter().zip(&response).map(|(e, dy)| e - dy).collect()
        } else {
            step.predicted_error
        };
        Ok(Update {
            input: input
                .iter()
                .zip(&step.input_change)
                .map(|(u, du)| u + du)
                .collect(),
            contraction,
            plant_contraction: None,
            predicted_error: Some(predicted_error),
            predicted_cost: Some(predicted_cost),
            projection,
        })
    }
}

/// Where the `K_P e + K_V ė` terms enter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeedbackTerms {
    /// Through `Υ`, as the paper writes it.
    ThroughGain,
    /// Added directly (the split gain of model-spec §6).
    Direct,
}

/// A diagonal gain on the output error: one value for every component, or one per component
/// (outputs of mixed units, e.g. rad and m, need their own scale).
#[derive(Debug, Clone, PartialEq)]
pub enum OutputGain {
    /// `K = k I`.
    Uniform(f64),
    /// `K = diag(k)`, one entry per output component.
    PerOutput(DVector<f64>),
}

impl From<f64> for OutputGain {
    fn from(k: f64) -> Self {
        OutputGain::Uniform(k)
    }
}

impl OutputGain {
    /// `K e`.
    pub fn apply(&self, e: &DVector<f64>) -> DVector<f64> {
        match self {
            OutputGain::Uniform(k) => e * *k,
            OutputGain::PerOutput(k) => e.component_mul(k),
        }
    }

    /// Whether the gain fits an output of `p` components.
    pub fn fits(&self, p: usize) -> bool {
        match self {
            OutputGain::Uniform(_) => true,
            OutputGain::PerOutput(k) => k.len() == p,
        }
    }
}

/// The whole update law.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningLaw {
    /// `Υ`.
    pub gain: LearningGain,
    /// `K_P`.
    pub kp: OutputGain,
    /// `K_V`.
    pub kv: OutputGain,
    /// Weight `w` on the acceleration term (1 reproduces the paper, 0 drops it).
    pub acceleration_weight: f64,
    /// How `K_P e + K_V ė` enter.
    pub feedback_terms: FeedbackTerms,
    /// Damping `μ_rel` of the inverse in `Υ`: `J⁺` becomes `(JᵀJ + μ² I)⁻¹ Jᵀ` with
    /// `μ = μ_rel σ_max(J)` (damped least squares). 0 is the plain inverse; > 0 bounds the gain
    /// where `J` is nearly singular, e.g. PCC's `φ` direction ∝ θ near straight.
    pub inverse_damping: f64,
}

/// `(Υ ∂h M⁻¹ A)`-related quantities of one update, per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// `u_{j+1}` at every sample.
    pub input: Vec<DVector<f64>>,
    /// `σ̄_j = sup_t ‖I − w Υ_j ∂h M⁻¹ A‖₂` of the model (eq. 27 for w = 1); for the
    /// trial-domain laws the linear model's predicted `‖ε_{j+1}‖_Q / ‖ε_j‖_Q`, in the chart
    /// they weigh (`predicted_error` stays in `y`).
    pub contraction: f64,
    /// The same with the true plant's `∂ÿ/∂v` along the measured trial, when the trial
    /// carries it: what decides convergence when the model is wrong.
    pub plant_contraction: Option<f64>,
    /// The trial-domain laws' prediction of trial j+1's error, `e_j − G δu` (linear model).
    pub predicted_error: Option<Vec<DVector<f64>>>,
    /// The trial-domain laws' predicted `‖ε_{j+1}‖²_Q`, `ε` the error in the chart they weigh
    /// ([`LearningModel::trial_cost_error`]).
    pub predicted_cost: Option<f64>,
    /// Where the law itself made `input` realisable (the trial-domain laws on tendons, so that
    /// their prediction is the realisable step's), what that cost; `None` otherwise.
    pub projection: Option<Projection>,
}

impl LearningLaw {
    /// `u_{j+1}` from `u_j` (the feedforward input of trial j) and the record of trial j.
    pub fn update(
        &self,
        model: &LearningModel,
        reference: &Reference,
        input: &[DVector<f64>],
        trial: &TrialData,
        inertia_bound: f64,
    ) -> Result<Update, LawError> {
        let samples = reference.len();
        if input.len() != samples || trial.q.len() != samples {
            return Err(LawError::Shape(format!(
                "reference has {samples} samples, input {} and trial {}",
                input.len(),
                trial.q.len()
            )));
        }
        match &self.gain {
            LearningGain::Pointwise(gain) => {
                self.pointwise_update(gain, model, reference, input, trial, inertia_bound)
            }
            LearningGain::TrialDomain(gain) => gain.update(model, reference, input, trial),
        }
    }

    /// The law of model-spec §6 sample by sample, with eq. (27)'s `σ̄` on the model and, where
    /// the trial carries the plant's gain, on the plant.
    fn pointwise_update(
        &self,
        gain: &PointwiseGain,
        model: &LearningModel,
        reference: &Reference,
        input: &[DVector<f64>],
        trial: &TrialData,
        inertia_bound: f64,
    ) -> Result<Update, LawError> {
        let outputs = reference.y.first().map_or(0, DVector::len);
        if !(self.kp.fits(outputs) && self.kv.fits(outputs)) {
            return Err(LawError::Shape(format!(
                "K_P and K_V need one entry per output component ({outputs})"
            )));
        }
        let p = model.controls();
        let mut data = Data::<f64>::new(&model.model);
        let mut next = Vec::with_capacity(reference.len());
        let mut contraction = 0.0f64;
        let mut plant_contraction = None;
        let identity = DMatrix::<f64>::identity(p, p);
        for k in 0..reference.len() {
            // Each sample in the reading of its bending planes nearer the reference, the state
            // with it, so that the error and the gain speak of the same coordinates.
            let flipped = reference.nearer_readings(k, &trial.y[k]);
            let (mut q, mut qdot) = (trial.q[k].clone(), trial.qdot[k].clone());
            let (mut y, mut ydot) = (trial.y[k].clone(), trial.ydot[k].clone());
            let mut true_gain = trial
                .true_input_gain
                .as_ref()
                .and_then(|g| g.get(k))
                .cloned();
            for (flip, _) in reference.flips.iter().zip(&flipped).filter(|(_, f)| **f) {
                flip_state(q.as_mut_slice(), qdot.as_mut_slice(), flip);
                ydot = flip_output_rate(&ydot, flip);
                if let Some(g) = true_gain.as_mut() {
                    for &i in &flip.output_bends {
                        g.row_mut(i).neg_mut();
                    }
                }
            }
            if flipped.iter().any(|&f| f) {
                y = reference.read(&y, &flipped);
            }
            let local = model.local(
                &mut data,
                q.as_slice(),
                qdot.as_slice(),
                k,
                reference.time[k],
            )?;
            let plant_gain = &local.dh * &local.minv_a; // ∂h M⁻¹ A (p × p)
            let upsilon =
                gain.upsilon(&local, &plant_gain, inertia_bound, self.inverse_damping, k)?;
            let predicted = &local.dh * (&local.free_acceleration + &local.minv_a * &input[k])
                + &local.curvature;
            let acceleration = (&reference.yddot[k] - predicted) * self.acceleration_weight;
            let e = reference.coordinate_error(k, &y);
            let edot = &reference.ydot[k] - &ydot;
            let feedback = self.kp.apply(&e) + self.kv.apply(&edot);
            let correction = match self.feedback_terms {
                FeedbackTerms::ThroughGain => &upsilon * (acceleration + feedback),
                FeedbackTerms::Direct => &upsilon * acceleration + feedback,
            };
            let sigma = |gain: &DMatrix<f64>| {
                (&identity - &upsilon * gain * self.acceleration_weight)
                    .singular_values()
                    .max()
            };
            contraction = contraction.max(sigma(&plant_gain));
            if let Some(true_gain) = &true_gain {
                if true_gain.shape() != plant_gain.shape() {
                    return Err(LawError::Shape(format!(
                        "the plant's input gain is {:?}, the model's {:?}",
                        true_gain.shape(),
                        plant_gain.shape()
                    )));
                }
                let s = sigma(true_gain);
                plant_contraction = Some(plant_contraction.map_or(s, |c: f64| c.max(s)));
            }
            next.push(&input[k] + correction);
        }
        Ok(Update {
            input: next,
            contraction,
            plant_contraction,
            predicted_error: None,
            predicted_cost: None,
            projection: None,
        })
    }
}

/// The first input `u_0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialGuess {
    /// `u_0 ≡ 0`.
    Zero,
    /// Eq. (25) with `q̈_d`: `u_0 = (A P)⁺(q_d) (M(q_d) q̈_d + n(q_d, q̇_d) − A ū)`, on tendons
    /// through `A(q_d)` where the limits hold a tendon ([`ModelBasedSample`]).
    ModelBased,
}

/// Eq. (25) at one sample of the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelBasedSample {
    /// `v_d = (A P)⁺ (M q̈_d + n − A ū)` at `q_d`: the wrench the model needs, in the input's
    /// coordinates (what `ū 1 + P v_d` would give the arm, were those tensions allowed).
    pub needed: DVector<f64>,
    /// The input whose tensions give the arm that force through `A(q_d)`, or the nearest the
    /// limits allow in the output-acceleration metric `∂h M⁻¹` (a box-constrained least
    /// squares in the tensions); `needed` itself for direct actuation and wherever
    /// `ū 1 + P v_d` is within the limits.
    pub input: DVector<f64>,
    /// What `input`'s tensions give, in `needed`'s coordinates: `(A P)⁺ A (u(input) − ū 1)`.
    pub delivered: DVector<f64>,
    /// The actuator inputs of `input`: the tensions within the limits (N), or `input` itself
    /// for direct actuation.
    pub actuators: DVector<f64>,
    /// `∂h M⁻¹ A P` at `q_d` (floored off straight, as the model is evaluated; outputs × p):
    /// the output acceleration per unit of input, what Assumption 1 and the out-of-reach
    /// analysis measure `input` by.
    pub output_gain: DMatrix<f64>,
}

/// Eq. (25) along the reference, `q_d` by [`LearningModel::desired_configurations_from`] the
/// robot's initial configuration `start`.
pub fn model_based_inputs(
    model: &LearningModel,
    reference: &Reference,
    start: &[f64],
) -> Result<Vec<ModelBasedSample>, LawError> {
    let desired = model.desired_configurations_from(reference, start)?;
    model_based_inputs_along(model, reference, &desired)
}

/// [`model_based_inputs`] along `desired`, the `[q_d, q̇_d, q̈_d]` of
/// [`LearningModel::desired_configurations_from`] (computed once by a caller that needs them
/// too).
pub fn model_based_inputs_along(
    model: &LearningModel,
    reference: &Reference,
    desired: &[Vec<DVector<f64>>; 3],
) -> Result<Vec<ModelBasedSample>, LawError> {
    let [qd, qdd, qddd] = desired;
    let mut data = Data::<f64>::new(&model.model);
    let map = model.tension_map();
    let mut out = Vec::with_capacity(reference.len());
    for k in 0..reference.len() {
        let local = model.local(
            &mut data,
            qd[k].as_slice(),
            qdd[k].as_slice(),
            k,
            reference.time[k],
        )?;
        out.push(model_based_sample(
            model,
            map.as_ref(),
            &local,
            &qddd[k],
            k,
        )?);
    }
    Ok(out)
}

/// Eq. (25) at one sample: `local` the model at `(q_d, q̇_d)`, `qddot` `q̈_d`.
pub(crate) fn model_based_sample(
    model: &LearningModel,
    map: Option<&actuation::TensionMap>,
    local: &Local,
    qddot: &DVector<f64>,
    k: usize,
) -> Result<ModelBasedSample, LawError> {
    let force = &local.mass * qddot + &local.bias_less_offset;
    let inverse = pinv(&local.actuation, k, "A P")?;
    let needed = &inverse * &force;
    let (input, u) = match map {
        Some(map) => model.through_tensions(map, local, &force, needed.clone()),
        None => (needed.clone(), model.actuator_inputs(&needed).0),
    };
    let delivered = &inverse * (&local.tendon_actuation * (&u - &model.input_offset));
    Ok(ModelBasedSample {
        needed,
        input,
        delivered,
        actuators: u,
        output_gain: &local.dh * &local.minv_a,
    })
}

/// `u_0` for the reference, `q_d` from the straight arm (`q = 0`) where `h` is nonlinear
/// ([`initial_guess_from`]).
pub fn initial_guess(
    guess: InitialGuess,
    model: &LearningModel,
    reference: &Reference,
) -> Result<Vec<DVector<f64>>, LawError> {
    initial_guess_from(guess, model, reference, &vec![0.0; model.model.dof()])
}

/// `u_0` for the reference; for `ModelBased`, `q_d` by
/// [`LearningModel::desired_configurations_from`] the robot's initial configuration `start`.
pub fn initial_guess_from(
    guess: InitialGuess,
    model: &LearningModel,
    reference: &Reference,
    start: &[f64],
) -> Result<Vec<DVector<f64>>, LawError> {
    let p = model.controls();
    match guess {
        InitialGuess::Zero => Ok(vec![DVector::zeros(p); reference.len()]),
        InitialGuess::ModelBased => Ok(model_based_inputs(model, reference, start)?
            .into_iter()
            .map(|sample| sample.input)
            .collect()),
    }
}
