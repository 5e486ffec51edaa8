//! The learning law (model-spec §6, paper eq. 24 read as `Υ` on the whole correction):
//! `u_{j+1} = u_j + Υ_j [w (ÿ_d − ŷ̈_j) + K_V ė_j + K_P e_j]`,
//! `ŷ̈_j = ∂h(q_j) M⁻¹(q_j) (A(q_j) u_j − n(q_j, q̇_j)) + ∂̇h q̇_j`, evaluated on recorded trial j.
//!
//! `u` here is the controller input (`v` for tendon robots, `u = ū + P v`), so the model's
//! actuation is `A(q) P` with the constant pre-tension force `A(q) ū` folded into the bias.

use crate::plant::TrialData;
use crate::reference::Reference;
use crate::trial_domain::InputHold;
use dynamics::{Data, DynamicsError, Model, forward_dynamics};
use kinematics::OutputMap;
use nalgebra::{DMatrix, DVector};

/// The model the learning uses (it may differ from the true plant).
#[derive(Debug, Clone)]
pub struct LearningModel {
    /// Dynamics (without any load the learning does not know about).
    pub model: Model,
    /// `y = h(q)`.
    pub output: OutputMap,
    /// `∂u/∂v` (m × p): `P` for tendons, `I` for direct actuation.
    pub input_gain: DMatrix<f64>,
    /// `u` at `v = 0` (m): the pre-tension.
    pub input_offset: DVector<f64>,
    /// Bounds `(min, max)` on every actuator input `u` (tendon tensions, N); `None` for
    /// direct actuation. The trial-domain laws linearise through this clamp.
    pub tension_limits: Option<(f64, f64)>,
    /// How the plant applies `u` between samples (the trial-domain laws discretise for it).
    pub input_hold: InputHold,
}

/// The learning gain: a pointwise `Υ` (p × p) in the law of model-spec §6, or a law on the
/// whole trial (`NormOptimal`, `Gradient`: the model linearised along the recorded trial).
#[derive(Debug, Clone, PartialEq)]
pub enum LearningGain {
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
    /// Norm-optimal ILC: `u_{j+1} = u_j + argmin ‖e_{j+1}‖²_Q + ‖u_{j+1} − u_j‖²_R` on the
    /// linearisation along trial j (`K_P`, `K_V`, `w` unused).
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

impl LearningGain {
    /// `Q`'s diagonal of the trial-domain laws.
    pub fn output_weights(&self) -> Option<&DVector<f64>> {
        match self {
            LearningGain::NormOptimal { output_weights, .. }
            | LearningGain::Gradient { output_weights, .. } => Some(output_weights),
            _ => None,
        }
    }

    /// The same law `caution` times more careful: `R × caution` (NormOptimal), `step / caution`
    /// (Gradient); the pointwise gains are returned unchanged.
    pub fn cautious(&self, caution: f64) -> LearningGain {
        match self {
            LearningGain::NormOptimal {
                output_weights,
                input_weights,
            } => LearningGain::NormOptimal {
                output_weights: output_weights.clone(),
                input_weights: input_weights * caution,
            },
            LearningGain::Gradient {
                step,
                output_weights,
            } => LearningGain::Gradient {
                step: step / caution,
                output_weights: output_weights.clone(),
            },
            other => other.clone(),
        }
    }

    /// Whether the law works on the whole trial (its `σ̄` is the linear model's predicted
    /// trial-to-trial factor, not eq. 27's).
    pub fn is_trial_domain(&self) -> bool {
        matches!(
            self,
            LearningGain::NormOptimal { .. } | LearningGain::Gradient { .. }
        )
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

/// Why an update could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LawError {
    /// The dynamics failed on a recorded or desired state.
    #[error("sample {sample} (t = {time:.3} s): {source}")]
    Dynamics {
        /// Sample index.
        sample: usize,
        /// Time (s).
        time: f64,
        /// Cause.
        source: DynamicsError,
    },
    /// A pseudo-inverse or solve had nothing to invert.
    #[error("sample {sample}: {what} is singular")]
    Singular {
        /// Sample index.
        sample: usize,
        /// Which matrix.
        what: &'static str,
    },
    /// The model-based guess needs an invertible linear output map (Assumption 2).
    #[error("the model-based initial guess needs a linear output map (Sum, Identity, Linear)")]
    NonlinearOutput,
    /// Lengths do not match.
    #[error("{0}")]
    Shape(String),
}

/// Model quantities at one state `(q, q̇)`.
struct Local {
    /// `∂_q h` (p × n).
    dh: DMatrix<f64>,
    /// `M⁻¹ A P` (n × p).
    minv_a: DMatrix<f64>,
    /// `q̈` at `v = 0`: `M⁻¹ (A ū − n)`.
    free_acceleration: DVector<f64>,
    /// `∂̇_q h q̇` (p).
    curvature: DVector<f64>,
    /// `M` and `A P`, for the model-based guess.
    mass: DMatrix<f64>,
    actuation: DMatrix<f64>,
    bias_less_offset: DVector<f64>,
}

impl LearningModel {
    /// Controller input dimension `p`.
    pub fn controls(&self) -> usize {
        self.input_gain.ncols()
    }

    fn local(
        &self,
        data: &mut Data<f64>,
        q: &[f64],
        qdot: &[f64],
        sample: usize,
        time: f64,
    ) -> Result<Local, LawError> {
        let floored = self.away_from_singularity(q);
        let q = floored.as_slice();
        let offset: Vec<f64> = self.input_offset.iter().copied().collect();
        let free_acceleration = forward_dynamics(&self.model, data, q, qdot, &offset, None)
            .map_err(|source| LawError::Dynamics {
                sample,
                time,
                source,
            })?
            .clone();
        let mass = data.mass_matrix.clone();
        let bias_less_offset = &data.bias - &data.actuation * &self.input_offset;
        let actuation = &data.actuation * &self.input_gain;
        let chol = mass
            .clone()
            .cholesky()
            .ok_or(LawError::Singular { sample, what: "M" })?;
        let minv_a = chol.solve(&actuation);
        let chain = self.model.chain();
        Ok(Local {
            dh: self.output.jacobian(chain, q),
            minv_a,
            free_acceleration,
            curvature: self.output.velocity_product(chain, q, qdot),
            mass,
            actuation,
            bias_less_offset,
        })
    }

    /// The inverse damping a law on this model gets unless told otherwise:
    /// [`DEFAULT_INVERSE_DAMPING`] where any segment has a `φ` coordinate (Pcc, Poly: singular
    /// direction near straight), whatever the actuation; 0 (the plain inverse) on models
    /// without one (ΔPCC only).
    pub fn default_inverse_damping(&self) -> f64 {
        let has_phi = self.model.chain().segments().iter().any(|s| {
            matches!(
                s.parametrization(),
                kinematics::Parametrization::Pcc | kinematics::Parametrization::Poly { .. }
            )
        });
        if has_phi {
            DEFAULT_INVERSE_DAMPING
        } else {
            0.0
        }
    }

    /// The output components that hold one segment's bending plane and bend, `(φ, θ)` index
    /// pairs of `y`: every Pcc segment's under `Identity`, the single segment's `(φ, Σθ)`
    /// under `Sum` on a one-segment Pcc or Poly chain. The trial-domain laws measure these in
    /// the bend's Cartesian chart (`θ cos φ, θ sin φ`), where straight is not singular.
    pub fn bend_planes(&self) -> Vec<(usize, usize)> {
        let chain = self.model.chain();
        // Poly of order 0 is PCC: one bend after φ.
        let is_pcc = |s: &kinematics::Segment| {
            matches!(
                s.parametrization(),
                kinematics::Parametrization::Pcc | kinematics::Parametrization::Poly { order: 0 }
            )
        };
        match &self.output {
            OutputMap::Identity => (0..chain.segments().len())
                .filter(|&i| is_pcc(&chain.segments()[i]))
                .map(|i| {
                    let start = chain.coordinates(i).start;
                    (start, start + 1)
                })
                .collect(),
            OutputMap::Sum if chain.segments().len() == 1 => {
                let has_phi = !matches!(
                    chain.segments()[0].parametrization(),
                    kinematics::Parametrization::DeltaPcc { .. }
                );
                if has_phi { vec![(0, 1)] } else { Vec::new() }
            }
            _ => Vec::new(),
        }
    }

    /// The error the trial-domain laws weigh with `Q`: `g(y_d) − g(y)` per sample, `g` the
    /// bend's Cartesian chart on [`Self::bend_planes`] and the identity elsewhere (so it is
    /// `y_d − y` on models without a bending plane in `y`).
    pub fn trial_cost_error(&self, reference: &Reference, trial: &TrialData) -> Vec<DVector<f64>> {
        let planes = self.bend_planes();
        reference
            .y
            .iter()
            .zip(&trial.y)
            .map(|(yd, y)| bend_chart(&planes, yd) - bend_chart(&planes, y))
            .collect()
    }

    /// `q` with every straight Pcc or Poly segment (all curvature coefficients below
    /// [`MODEL_MIN_BEND`]) bent by `θ_0 = ±MODEL_MIN_BEND` (sign kept, 0 → +).
    pub(crate) fn away_from_singularity(&self, q: &[f64]) -> Vec<f64> {
        let chain = self.model.chain();
        let mut out = q.to_vec();
        for (i, segment) in chain.segments().iter().enumerate() {
            let bends = match segment.parametrization() {
                kinematics::Parametrization::Pcc => 1,
                kinematics::Parametrization::Poly { order } => order + 1,
                kinematics::Parametrization::DeltaPcc { .. } => continue,
            };
            // Straight when every curvature coefficient is below the floor: θ_0 takes it.
            let start = chain.coordinates(i).start + 1;
            if out[start..start + bends]
                .iter()
                .all(|t| t.abs() < MODEL_MIN_BEND)
            {
                out[start] = floored_bend(out[start]);
            }
        }
        out
    }

    /// The largest eigenvalue of `M` over the given configurations (an estimate of `b_M`).
    pub fn inertia_bound(&self, configurations: &[DVector<f64>]) -> f64 {
        let mut data = Data::<f64>::new(&self.model);
        configurations
            .iter()
            .map(|q| {
                dynamics::mass_matrix(&self.model, &mut data, q.as_slice())
                    .clone()
                    .symmetric_eigenvalues()
                    .max()
            })
            .fold(0.0, f64::max)
    }

    /// The desired configuration from the desired output by the minimum-norm inverse of a
    /// linear `h` (Assumption 2): `q_d = C⁺ y_d` (for `Sum`, the output split evenly).
    pub fn desired_configurations(
        &self,
        reference: &Reference,
    ) -> Result<[Vec<DVector<f64>>; 3], LawError> {
        if matches!(self.output, OutputMap::TipPosition) {
            return Err(LawError::NonlinearOutput);
        }
        let n = self.model.dof();
        let c = self.output.jacobian(self.model.chain(), &vec![0.0; n]);
        let pinv = pinv(&c, 0, "output map")?;
        let map = |v: &[DVector<f64>]| v.iter().map(|y| &pinv * y).collect::<Vec<_>>();
        Ok([
            map(&reference.y),
            map(&reference.ydot),
            map(&reference.yddot),
        ])
    }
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
}

/// `θ` kept at least [`MODEL_MIN_BEND`] away from straight (sign kept, 0 → +), where the
/// model is evaluated.
fn floored_bend(theta: f64) -> f64 {
    if theta.abs() >= MODEL_MIN_BEND {
        theta
    } else {
        MODEL_MIN_BEND.copysign(if theta == 0.0 { 1.0 } else { theta })
    }
}

/// `y` with each `(φ, θ)` pair of `planes` replaced by `(θ cos φ, θ sin φ)`.
fn bend_chart(planes: &[(usize, usize)], y: &DVector<f64>) -> DVector<f64> {
    let mut z = y.clone();
    for &(a, b) in planes {
        let (phi, theta) = (y[a], y[b]);
        z[a] = theta * phi.cos();
        z[b] = theta * phi.sin();
    }
    z
}

/// `∂(bend_chart)/∂y` at `y`.
fn bend_chart_jacobian(planes: &[(usize, usize)], y: &DVector<f64>) -> DMatrix<f64> {
    let mut j = DMatrix::identity(y.len(), y.len());
    for &(a, b) in planes {
        let (phi, theta) = (y[a], y[b]);
        let (sin, cos) = phi.sin_cos();
        j[(a, a)] = -theta * sin;
        j[(a, b)] = cos;
        j[(b, a)] = theta * cos;
        j[(b, b)] = sin;
    }
    j
}

/// `m⁺`: the inverse of a square regular matrix by LU, `(mᵀm)⁻¹mᵀ` of a full-column-rank tall
/// one by QR, SVD otherwise. (nalgebra's SVD pseudo-inverse loses accuracy when singular values
/// nearly coincide, as the two bending ones of a symmetric segment do.)
fn pinv(m: &DMatrix<f64>, sample: usize, what: &'static str) -> Result<DMatrix<f64>, LawError> {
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
fn damped_pinv(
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

/// The default `inverse_damping` for a model with a `φ` coordinate (Pcc, Poly): at θ = 0.7 rad
/// the `φ` gain keeps 85 % of its plain-inverse value, at θ = 0.05 rad it is cut from 20× to
/// 0.5× the bend gain (docs/learning.md, "Regulation").
pub const DEFAULT_INVERSE_DAMPING: f64 = 0.3;

/// Below this bend (rad) a PCC segment's state is evaluated at ±`MODEL_MIN_BEND`: the model is
/// singular at θ = 0 (its φ inertia vanishes), a real arm passing straight is not.
pub const MODEL_MIN_BEND: f64 = 1e-3;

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
        let p = model.controls();
        let outputs = reference.y.first().map_or(0, DVector::len);
        if self.gain.is_trial_domain() {
            return self.trial_domain_update(model, reference, input, trial);
        }
        if !(self.kp.fits(outputs) && self.kv.fits(outputs)) {
            return Err(LawError::Shape(format!(
                "K_P and K_V need one entry per output component ({outputs})"
            )));
        }
        let mut data = Data::<f64>::new(&model.model);
        let mut next = Vec::with_capacity(samples);
        let mut contraction = 0.0f64;
        let mut plant_contraction = None;
        let identity = DMatrix::<f64>::identity(p, p);
        for k in 0..samples {
            let time = reference.time[k];
            let local = model.local(
                &mut data,
                trial.q[k].as_slice(),
                trial.qdot[k].as_slice(),
                k,
                time,
            )?;
            let plant_gain = &local.dh * &local.minv_a; // ∂h M⁻¹ A (p × p)
            let upsilon = match &self.gain {
                LearningGain::Paper { zeta, .. } => {
                    let zeta = *zeta;
                    damped_pinv(
                        &(&local.dh * &local.actuation / inertia_bound),
                        self.inverse_damping,
                        k,
                        "∂h A / b_M",
                    )? * zeta
                }
                LearningGain::ModelInverse { zeta } => {
                    damped_pinv(&plant_gain, self.inverse_damping, k, "∂h M⁻¹ A")? * *zeta
                }
                LearningGain::Identity => identity.clone(),
                LearningGain::NormOptimal { .. } | LearningGain::Gradient { .. } => {
                    unreachable!("trial-domain laws return above")
                }
            };
            let predicted = &local.dh * (&local.free_acceleration + &local.minv_a * &input[k])
                + &local.curvature;
            let acceleration = (&reference.yddot[k] - predicted) * self.acceleration_weight;
            let e = &reference.y[k] - &trial.y[k];
            let edot = &reference.ydot[k] - &trial.ydot[k];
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
            if let Some(true_gain) = trial.true_input_gain.as_ref().and_then(|g| g.get(k)) {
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
        })
    }

    /// `NormOptimal` and `Gradient`: one step on the linearisation along trial j. Its `σ̄` is
    /// the predicted factor `‖e_{j+1}‖_Q / ‖e_j‖_Q` of the linear model (< 1 by construction).
    fn trial_domain_update(
        &self,
        model: &LearningModel,
        reference: &Reference,
        input: &[DVector<f64>],
        trial: &TrialData,
    ) -> Result<Update, LawError> {
        let error = crate::metrics::tracking_error(reference, trial);
        let lin = model.linearise(&reference.time, trial, input, model.input_hold)?;
        let planes = model.bend_planes();
        // Weigh the error in the bend's chart: ∂g/∂y at the measured output times C_k.
        let (cost_error, cost_lin) = if planes.is_empty() {
            (error.clone(), None)
        } else {
            let mut chart = lin.clone();
            for (c, y) in chart.c.iter_mut().zip(&trial.y) {
                // At the bend the model was linearised at: |θ| ≥ MODEL_MIN_BEND, as there.
                let mut at = y.clone();
                for &(_, b) in &planes {
                    at[b] = floored_bend(at[b]);
                }
                *c = bend_chart_jacobian(&planes, &at) * &*c;
            }
            (model.trial_cost_error(reference, trial), Some(chart))
        };
        let cost_lin_ref = cost_lin.as_ref().unwrap_or(&lin);
        let (step, q) = match &self.gain {
            LearningGain::NormOptimal {
                output_weights,
                input_weights,
            } => (
                cost_lin_ref.norm_optimal(output_weights, input_weights, &cost_error)?,
                output_weights,
            ),
            LearningGain::Gradient {
                step,
                output_weights,
            } => (
                cost_lin_ref.gradient(output_weights, *step, &cost_error)?,
                output_weights,
            ),
            _ => unreachable!("called for trial-domain laws only"),
        };
        let q_norm = |e: &[DVector<f64>]| crate::trial_domain::q_norm_squared(q, e);
        let before = q_norm(&cost_error);
        let predicted_cost = q_norm(&step.predicted_error);
        let contraction = if before > 0.0 {
            (predicted_cost / before).sqrt()
        } else {
            0.0
        };
        // The prediction in the output's own coordinates, for the report.
        let predicted_error = if cost_lin.is_some() {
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
        })
    }
}

/// The first input `u_0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialGuess {
    /// `u_0 ≡ 0`.
    Zero,
    /// Eq. (25) with `q̈_d`: `u_0 = (A P)⁺(q_d) (M(q_d) q̈_d + n(q_d, q̇_d) − A ū)`.
    ModelBased,
}

/// `u_0` for the reference.
pub fn initial_guess(
    guess: InitialGuess,
    model: &LearningModel,
    reference: &Reference,
) -> Result<Vec<DVector<f64>>, LawError> {
    let p = model.controls();
    match guess {
        InitialGuess::Zero => Ok(vec![DVector::zeros(p); reference.len()]),
        InitialGuess::ModelBased => {
            let [qd, qdd, qddd] = model.desired_configurations(reference)?;
            let mut data = Data::<f64>::new(&model.model);
            let mut out = Vec::with_capacity(reference.len());
            for k in 0..reference.len() {
                let local = model.local(
                    &mut data,
                    qd[k].as_slice(),
                    qdd[k].as_slice(),
                    k,
                    reference.time[k],
                )?;
                let needed = &local.mass * &qddd[k] + &local.bias_less_offset;
                out.push(pinv(&local.actuation, k, "A P")? * needed);
            }
            Ok(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `∂g/∂y` equals central differences of the chart, away from and at straight.
    #[test]
    fn the_bend_chart_jacobian_is_its_derivative() {
        let planes = [(0, 1)];
        for y in [[-0.7, 0.05, 1e-3], [2.0, -0.4, 0.0], [0.3, 0.0, -2e-3]] {
            let y = DVector::from_row_slice(&y);
            let jacobian = bend_chart_jacobian(&planes, &y);
            let h = 1e-6;
            for col in 0..3 {
                let mut up = y.clone();
                let mut down = y.clone();
                up[col] += h;
                down[col] -= h;
                let numeric = (bend_chart(&planes, &up) - bend_chart(&planes, &down)) / (2.0 * h);
                assert!(
                    (numeric - jacobian.column(col)).amax() < 1e-9,
                    "column {col} at {y}"
                );
            }
        }
    }

    /// In the chart, φ ± 2π is no error, and a φ error at straight costs nothing: the point
    /// is the same, though the PCC coordinates differ.
    #[test]
    fn the_bend_chart_sees_points_not_coordinates() {
        let planes = [(0, 1)];
        let y = DVector::from_row_slice(&[-1.2, 0.5, 1e-3]);
        let turned = DVector::from_row_slice(&[-1.2 + std::f64::consts::TAU, 0.5, 1e-3]);
        assert!((bend_chart(&planes, &y) - bend_chart(&planes, &turned)).amax() < 1e-15);
        let straight = DVector::from_row_slice(&[-0.7, 0.0, 2e-3]);
        let other_plane = DVector::from_row_slice(&[1.9, 0.0, 2e-3]);
        assert_eq!(
            bend_chart(&planes, &straight),
            bend_chart(&planes, &other_plane)
        );
        // δL and components outside the planes pass through.
        assert_eq!(bend_chart(&planes, &y)[2], 1e-3);
    }
}
