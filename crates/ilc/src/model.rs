//! The model the learning uses: its dynamics and output map evaluated away from PCC's
//! singularity, the bending planes its output holds, and its linearisation along a recorded
//! trial for the trial-domain laws (docs/learning.md, "Norm-optimal ILC").

use crate::bend_chart::{bend_chart, bend_chart_jacobian};
use crate::error::LawError;
use crate::inverse::{desired_path, pinv};
use crate::plant::TrialData;
use crate::reference::Reference;
use crate::trial_domain::{InputHold, TrialLinearisation, discretise};
use dynamics::{Data, DynamicsError, Model, forward_dynamics_with_terms};
use kinematics::{OutputMap, Parametrization};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// The default `inverse_damping` for a model with a `φ` coordinate (Pcc, Poly): at θ = 0.7 rad
/// the `φ` gain keeps 85 % of its plain-inverse value, at θ = 0.05 rad it is cut from 20× to
/// 0.5× the bend gain (docs/learning.md, "Regulation").
pub const DEFAULT_INVERSE_DAMPING: f64 = 0.3;

/// Below this bend (rad) a PCC segment's state is evaluated at ±`MODEL_MIN_BEND`: the model is
/// singular at θ = 0 (its φ inertia vanishes), a real arm passing straight is not.
pub const MODEL_MIN_BEND: f64 = 1e-3;

/// Samples between two evaluations of `F`, linearly interpolated in between: `F` changes by
/// a few % over 60 ms on the shipped motions (interpolation error ≪ the O(T) of the frozen
/// discretisation), and its dual passes are the cost of an update (docs/learning.md).
const JACOBIAN_STRIDE: usize = 6;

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
    /// direct actuation. With them, `v → u` is [`actuation::TensionMap`] (the plant's map),
    /// which the trial-domain laws linearise through and the learning projects onto.
    pub tension_limits: Option<(f64, f64)>,
    /// How the plant applies `u` between samples (the trial-domain laws discretise for it).
    pub input_hold: InputHold,
}

/// Model quantities at one state `(q, q̇)`.
pub(crate) struct Local {
    /// `∂_q h` (p × n).
    pub(crate) dh: DMatrix<f64>,
    /// `M⁻¹ A P` (n × p).
    pub(crate) minv_a: DMatrix<f64>,
    /// `q̈` at `v = 0`: `M⁻¹ (A ū − n)`.
    pub(crate) free_acceleration: DVector<f64>,
    /// `∂̇_q h q̇` (p).
    pub(crate) curvature: DVector<f64>,
    /// `M`, for the model-based guess.
    pub(crate) mass: DMatrix<f64>,
    /// `A P`.
    pub(crate) actuation: DMatrix<f64>,
    /// `A` (n × m): what the tensions themselves give the arm here.
    pub(crate) tendon_actuation: DMatrix<f64>,
    /// `n − A ū`, for the model-based guess.
    pub(crate) bias_less_offset: DVector<f64>,
}

/// The curvature coefficients after a segment's bending-plane angle `φ`: 1 for Pcc (and Poly
/// of order 0, which is PCC), `o + 1` for Poly of order `o`; `None` without a `φ` (ΔPCC).
fn bends_after_phi(parametrization: Parametrization) -> Option<usize> {
    match parametrization {
        Parametrization::Pcc => Some(1),
        Parametrization::Poly { order } => Some(order + 1),
        Parametrization::DeltaPcc { .. } => None,
    }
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

/// `F` evaluated at two knots `a ≤ b`, interpolated linearly for the samples in between.
struct KnotWindow {
    a: usize,
    fa: DMatrix<f64>,
    b: usize,
    fb: DMatrix<f64>,
}

impl KnotWindow {
    /// `F` at sample `k` (`a ≤ k ≤ b`).
    fn at(&self, k: usize) -> DMatrix<f64> {
        if self.b == self.a {
            self.fa.clone()
        } else {
            let w = (k - self.a) as f64 / (self.b - self.a) as f64;
            &self.fa * (1.0 - w) + &self.fb * w
        }
    }
}

impl LearningModel {
    /// Controller input dimension `p`.
    pub fn controls(&self) -> usize {
        self.input_gain.ncols()
    }

    /// The model at `(q, q̇)`, `q` floored away from straight.
    pub(crate) fn local(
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
        let free_acceleration = forward_dynamics_with_terms(&self.model, data, q, qdot, &offset)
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
            tendon_actuation: data.actuation.clone(),
            bias_less_offset,
        })
    }

    /// The inverse damping a law on this model gets unless told otherwise:
    /// [`DEFAULT_INVERSE_DAMPING`] where any segment has a `φ` coordinate (Pcc, Poly: singular
    /// direction near straight), whatever the actuation; 0 (the plain inverse) on models
    /// without one (ΔPCC only).
    pub fn default_inverse_damping(&self) -> f64 {
        let has_phi = self
            .model
            .chain()
            .segments()
            .iter()
            .any(|s| bends_after_phi(s.parametrization()).is_some());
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
        // The planes `y` shows whole ([`OutputMap::bend_flips`]) that have one bend.
        (self.output.bend_flips(self.model.chain()).into_iter())
            .filter_map(|flip| match flip.output_bends[..] {
                [bend] => Some((flip.output_phi, bend)),
                _ => None,
            })
            .collect()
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

    /// `lin` seen in the chart of [`Self::trial_cost_error`]: each `C_k` times `∂g/∂y` at the
    /// measured output `y_k`; `None` where `y` holds no bending plane (the chart is `y`).
    pub(crate) fn in_bend_chart(
        &self,
        lin: &TrialLinearisation,
        y: &[DVector<f64>],
    ) -> Option<TrialLinearisation> {
        let planes = self.bend_planes();
        if planes.is_empty() {
            return None;
        }
        let mut chart = lin.clone();
        for (c, y) in chart.c.iter_mut().zip(y) {
            // At the bend the model was linearised at: |θ| ≥ MODEL_MIN_BEND, as there.
            let mut at = y.clone();
            for &(_, b) in &planes {
                at[b] = floored_bend(at[b]);
            }
            *c = bend_chart_jacobian(&planes, &at) * &*c;
        }
        Some(chart)
    }

    /// `q` with every straight Pcc or Poly segment (all curvature coefficients below
    /// [`MODEL_MIN_BEND`]) bent by `θ_0 = ±MODEL_MIN_BEND` (sign kept, 0 → +): where the
    /// model is evaluated (a plant in the model's coordinates is compared there too).
    pub fn away_from_singularity(&self, q: &[f64]) -> Vec<f64> {
        let chain = self.model.chain();
        let mut out = q.to_vec();
        for (i, segment) in chain.segments().iter().enumerate() {
            let Some(bends) = bends_after_phi(segment.parametrization()) else {
                continue;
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

    /// The desired configuration from the desired output, [`Self::desired_configurations_from`]
    /// the configuration `q = 0` (the straight arm).
    pub fn desired_configurations(
        &self,
        reference: &Reference,
    ) -> Result<[Vec<DVector<f64>>; 3], LawError> {
        self.desired_configurations_from(reference, &vec![0.0; self.model.dof()])
    }

    /// The desired configuration from the desired output: by the minimum-norm inverse of a
    /// linear `h` (Assumption 2), `q_d = C⁺ y_d` (for `Sum`, the output split evenly); for the
    /// tip position by inverse kinematics continued along the path from `start` (the robot's
    /// initial configuration), which fails where the path leaves the workspace.
    pub fn desired_configurations_from(
        &self,
        reference: &Reference,
        start: &[f64],
    ) -> Result<[Vec<DVector<f64>>; 3], LawError> {
        let n = self.model.dof();
        if start.len() != n {
            return Err(LawError::Shape(format!(
                "a start configuration of {} coordinates for a model of {n}",
                start.len()
            )));
        }
        if matches!(self.output, OutputMap::TipPosition) {
            return desired_path(&self.output, self.model.chain(), reference, start);
        }
        let c = self.output.jacobian(self.model.chain(), &vec![0.0; n]);
        let pinv = pinv(&c, 0, "output map")?;
        let map = |v: &[DVector<f64>]| v.iter().map(|y| &pinv * y).collect::<Vec<_>>();
        Ok([
            map(&reference.y),
            map(&reference.ydot),
            map(&reference.yddot),
        ])
    }

    /// The learning model linearised along recorded trial `trial` driven by `input` (the
    /// feedforward of that trial): Jacobians of forward dynamics by dual numbers at every
    /// sample, discretised exactly (matrix exponential) for `hold` over each period.
    pub fn linearise(
        &self,
        time: &[f64],
        trial: &TrialData,
        input: &[DVector<f64>],
        hold: InputHold,
    ) -> Result<TrialLinearisation, LawError> {
        let samples = time.len();
        if trial.q.len() != samples || input.len() != samples {
            return Err(LawError::Shape(format!(
                "{samples} sample times, {} recorded states and {} inputs",
                trial.q.len(),
                input.len()
            )));
        }
        let n = self.model.dof();
        let chain = self.model.chain();
        let mut data = Data::<f64>::new(&self.model);
        let mut dual = Data::<Dual64>::new(&self.model);
        let mut lin = TrialLinearisation {
            phi: Vec::with_capacity(samples.saturating_sub(1)),
            gamma_now: Vec::with_capacity(samples.saturating_sub(1)),
            gamma_next: Vec::with_capacity(samples.saturating_sub(1)),
            c: Vec::with_capacity(samples),
        };
        // F at the knots 0, STRIDE, 2·STRIDE, …, N − 2, linear in between.
        let last = samples.saturating_sub(2);
        let mut window: Option<KnotWindow> = None;
        for k in 0..samples {
            let q = self.away_from_singularity(trial.q[k].as_slice());
            let mut c = DMatrix::zeros(self.output.dim(chain), 2 * n);
            c.view_mut((0, 0), (c.nrows(), n))
                .copy_from(&self.output.jacobian(chain, &q));
            lin.c.push(c);
            if k + 1 == samples {
                break;
            }
            // G exactly at every sample (interpolating it costs 0.3 % of a step's effect on
            // 2PCC, against second-order agreement this way: tests/norm_optimal.rs).
            let g = self.input_jacobian(&mut data, &q, trial.qdot[k].as_slice(), &input[k], k)?;
            let current = match window.take() {
                Some(w) if k <= w.b => w,
                previous => self.next_knots(previous, last, &mut dual, trial, input, time)?,
            };
            let f = current.at(k);
            window = Some(current);
            let (phi, now, next) = discretise(&f, &g, time[k + 1] - time[k], hold);
            lin.phi.push(phi);
            lin.gamma_now.push(now);
            lin.gamma_next.push(next);
        }
        Ok(lin)
    }

    /// The knot window after `previous` (its end becomes the new start; the first starts at
    /// sample 0), ending `JACOBIAN_STRIDE` later or at `last`.
    fn next_knots(
        &self,
        previous: Option<KnotWindow>,
        last: usize,
        dual: &mut Data<Dual64>,
        trial: &TrialData,
        input: &[DVector<f64>],
        time: &[f64],
    ) -> Result<KnotWindow, LawError> {
        let (a, fa) = match previous {
            Some(w) => (w.b, w.fb),
            None => (0, self.state_jacobian(dual, trial, input, 0, time[0])?),
        };
        let b = (a + JACOBIAN_STRIDE).min(last);
        let fb = if b == a {
            fa.clone()
        } else {
            self.state_jacobian(dual, trial, input, b, time[b])?
        };
        Ok(KnotWindow { a, fa, b, fb })
    }

    /// `G = ∂(q̇, q̈)/∂v` (2n × p) at the floored state `(q, q̇)` driven by `v`: `M⁻¹ A ∂u/∂v`
    /// under zeros, the clamped actuators' rows of `∂u/∂v` zero (they do not respond).
    fn input_jacobian(
        &self,
        data: &mut Data<f64>,
        q: &[f64],
        qdot: &[f64],
        v: &DVector<f64>,
        sample: usize,
    ) -> Result<DMatrix<f64>, LawError> {
        let (n, p) = (self.model.dof(), self.controls());
        let (_, du_dv) = self.actuator_inputs(v);
        dynamics::terms(&self.model, data, q, qdot);
        let chol = data
            .mass_matrix
            .clone()
            .cholesky()
            .ok_or(LawError::Singular { sample, what: "M" })?;
        let minv_a = chol.solve(&(&data.actuation * du_dv));
        let mut g = DMatrix::zeros(2 * n, p);
        g.view_mut((n, 0), (n, p)).copy_from(&minv_a);
        Ok(g)
    }

    /// `F = ∂(q̇, q̈)/∂(q, q̇)` at sample `k`: one dual pass of forward dynamics per `q_i` gives
    /// `∂q̈/∂q` and `∂M/∂q_i`; the `q̇` half is analytic, `∂q̈/∂q̇ = −M⁻¹ (2 C + D)` with the
    /// Christoffel `C` (`C q̇` is quadratic in `q̇`, `D` constant).
    fn state_jacobian(
        &self,
        dual: &mut Data<Dual64>,
        trial: &TrialData,
        input: &[DVector<f64>],
        k: usize,
        time: f64,
    ) -> Result<DMatrix<f64>, LawError> {
        let model = &self.model;
        let n = model.dof();
        let q = self.away_from_singularity(trial.q[k].as_slice());
        let qdot = trial.qdot[k].as_slice();
        let (tensions, _) = self.actuator_inputs(&input[k]);
        let u: Vec<Dual64> = tensions.iter().map(|&u| Dual64::from(u)).collect();
        let qdot_dual: Vec<Dual64> = qdot.iter().map(|&v| Dual64::from(v)).collect();
        let mut f = DMatrix::zeros(2 * n, 2 * n);
        f.view_mut((0, n), (n, n)).fill_with_identity();
        let mut dm = Vec::with_capacity(n);
        let mut mass = DMatrix::zeros(n, n);
        for d in 0..n {
            let seeded: Vec<Dual64> = q
                .iter()
                .enumerate()
                .map(|(i, &x)| Dual64::new(x, if i == d { 1.0 } else { 0.0 }))
                .collect();
            let qddot = forward_dynamics_with_terms(model, dual, &seeded, &qdot_dual, &u).map_err(
                |source: DynamicsError| LawError::Dynamics {
                    sample: k,
                    time,
                    source,
                },
            )?;
            for i in 0..n {
                f[(n + i, d)] = qddot[i].eps;
            }
            dm.push(dual.mass_matrix.map(|x| x.eps));
            if d == 0 {
                mass = dual.mass_matrix.map(|x| x.re);
            }
        }
        let coriolis = DMatrix::from_fn(n, n, |i, j| {
            0.5 * (0..n)
                .map(|l| (dm[l][(i, j)] + dm[j][(i, l)] - dm[i][(j, l)]) * qdot[l])
                .sum::<f64>()
        });
        let chol = mass.cholesky().ok_or(LawError::Singular {
            sample: k,
            what: "M",
        })?;
        let rate = chol.solve(&(coriolis * 2.0 + model.damping()));
        f.view_mut((n, n), (n, n)).copy_from(&(-rate));
        Ok(f)
    }

    /// The actuator inputs the plant applies for `v` (`ū + P v`, or within the tension limits
    /// [`actuation::TensionMap::tensions`]) and their slope `∂u/∂v` there (m × p).
    pub(crate) fn actuator_inputs(&self, v: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        match self.tension_map() {
            Some(map) => {
                let m = map.tendons();
                let mut u = vec![0.0; m];
                let active = map.tensions(v.as_slice(), &mut u);
                let mut slope = [[0.0; 3]; actuation::MAX_TENDONS];
                map.slope(&active, &mut slope);
                (
                    DVector::from_vec(u),
                    DMatrix::from_fn(m, 3, |i, j| slope[i][j]),
                )
            }
            None => (
                &self.input_offset + &self.input_gain * v,
                self.input_gain.clone(),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One rule for "has a φ coordinate" and how many bends follow it.
    #[test]
    fn bends_after_phi_counts_the_curvature_coefficients() {
        assert_eq!(bends_after_phi(Parametrization::Pcc), Some(1));
        assert_eq!(bends_after_phi(Parametrization::Poly { order: 0 }), Some(1));
        assert_eq!(bends_after_phi(Parametrization::Poly { order: 2 }), Some(3));
        assert_eq!(
            bends_after_phi(Parametrization::DeltaPcc { d_delta: 1.0 }),
            None
        );
    }
}
