//! Algorithm 1: trial, measure, update, until the error is small enough or the budget is spent.

use crate::error::LawError;
use crate::law::{LearningLaw, Update};
use crate::metrics::{ErrorMetrics, error_metrics, tracking_error};
use crate::model::LearningModel;
use crate::plant::{PdGains, Plant, PlantError, Shortfall, TrialData};
use crate::qfilter::QFilter;
use crate::realisable::Projection;
use crate::reference::Reference;
use crate::trial_domain::q_norm_squared;
use nalgebra::DVector;
use std::borrow::Cow;

/// When Algorithm 1 stops (the paper's "or j ≥ max_iter" is read as "and j < max_iter").
#[derive(Debug, Clone, PartialEq)]
pub struct StopRule {
    /// Stop once the measure is below this.
    pub tolerance: Tolerance,
    /// Which measure: RMS (the paper's tracking tasks) or the final-time error (Regulation).
    pub measure: StopMeasure,
    /// At most this many trials.
    pub max_iterations: usize,
    /// At least this many trials (never more than `max_iterations`), met tolerance or not: a run that
    /// plans disturbances for later trials keeps learning through them (Disturbance).
    pub min_iterations: usize,
}

/// What a stop rule's measure must be below.
#[derive(Debug, Clone, PartialEq)]
pub enum Tolerance {
    /// The paper's: one bound on the norm over the output's components (which adds their
    /// units: rad and m for a robot's coordinates).
    Aggregate(f64),
    /// One bound per output component, each in that component's unit: met when every
    /// component's measure is below its own.
    PerComponent(Vec<f64>),
}

impl Tolerance {
    /// Whether a trial's `aggregate` measure, or its measure per component (`components`), is
    /// below the tolerance. A component missing from `components` is not met.
    pub fn met(&self, aggregate: f64, components: &[f64]) -> bool {
        match self {
            Tolerance::Aggregate(t) => aggregate < *t,
            Tolerance::PerComponent(t) => {
                t.len() == components.len() && components.iter().zip(t).all(|(m, t)| m < t)
            }
        }
    }

    /// The aggregate bound, if it is one (a learning curve of the aggregate RMS can draw it).
    pub fn aggregate(&self) -> Option<f64> {
        match self {
            Tolerance::Aggregate(t) => Some(*t),
            Tolerance::PerComponent(_) => None,
        }
    }
}

impl StopRule {
    /// Whether a trial with `metrics` meets the rule's tolerance.
    pub fn met(&self, metrics: &ErrorMetrics) -> bool {
        self.met_by(
            (metrics.rms, &metrics.rms_component),
            (metrics.final_error, &metrics.final_error_component),
        )
    }

    /// [`StopRule::met`] from a trial's RMS and final error, each as (aggregate, per
    /// component), as a summary records them.
    pub fn met_by(&self, rms: (f64, &[f64]), final_error: (f64, &[f64])) -> bool {
        let (aggregate, components) = match self.measure {
            StopMeasure::Rms => rms,
            StopMeasure::FinalError => final_error,
        };
        self.tolerance.met(aggregate, components)
    }
}

/// The error measure a stop rule compares with its tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopMeasure {
    /// `RMS_j`.
    Rms,
    /// `‖e_j(t_f)‖`.
    FinalError,
}

/// What one iteration did.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationReport {
    /// Iteration index `j`.
    pub iteration: usize,
    /// Error metrics of trial j.
    pub metrics: ErrorMetrics,
    /// Whether trial j met the stop rule's tolerance (a run with `min_iterations` goes on).
    pub met: bool,
    /// `σ̄_j` of the update computed from trial j on the model (`None` on the last trial).
    pub contraction: Option<f64>,
    /// `σ̄_j` with the true plant's gain along trial j, where the plant reports it.
    pub plant_contraction: Option<f64>,
    /// Samples at which the actuator limits cost input (`TrialData::saturated_samples`).
    pub saturated_samples: usize,
    /// The RMS error the linear model predicted for this trial when the previous update was
    /// computed (trial-domain laws only): next to `metrics.rms`, it shows how far the
    /// linearisation can be trusted.
    pub predicted_rms: Option<f64>,
    /// Trial-domain laws: this trial's `‖ε‖_Q` was above the best trial's, so the next update
    /// starts again from the best trial's input, with the law made more cautious (`ε` the
    /// error the law weighs: `LearningModel::trial_cost_error`, the bend's chart where `y`
    /// holds a bending plane).
    pub rejected: bool,
    /// Samples in trial j.
    pub samples: usize,
    /// What the limits cost of the requested input over trial j.
    pub shortfall: Shortfall,
    /// What making the update after trial j realisable cost (tendon robots; `None` on the
    /// last trial and for direct actuation).
    pub projection: Option<Projection>,
}

/// How a learning run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningOutcome {
    /// One report per trial.
    pub iterations: Vec<IterationReport>,
    /// Whether the stop rule's tolerance was met.
    pub converged: bool,
    /// The input of the last trial (for the trial-domain laws that did not converge, of the
    /// best trial by `‖ε‖_Q`, which the stop rule in `y` may rank otherwise).
    pub final_input: Vec<DVector<f64>>,
}

/// Why learning stopped before its rule said so.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A trial failed (the plant's message names the iteration, time and cause).
    #[error("trial failed: {source}")]
    Plant {
        /// Iteration.
        iteration: usize,
        /// Cause.
        source: PlantError,
    },
    /// The update failed.
    #[error("iteration {iteration}: update failed: {source}")]
    Law {
        /// Iteration.
        iteration: usize,
        /// Cause.
        source: LawError,
    },
    /// The learned input is no longer finite (learning diverged).
    #[error(
        "iteration {iteration}: the learned input is no longer finite (learning diverged; contraction factor {contraction:.3e})"
    )]
    Diverged {
        /// Iteration.
        iteration: usize,
        /// `σ̄` of the failing update.
        contraction: f64,
    },
    /// A session was stepped out of turn (a trial measured after the learning stopped, or
    /// twice without the update in between).
    #[error("iteration {iteration}: {message}")]
    OutOfTurn {
        /// Iteration.
        iteration: usize,
        /// What was out of turn.
        message: String,
    },
    /// The observer (e.g. the writer of results) failed.
    #[error("iteration {iteration}: {message}")]
    Observer {
        /// Iteration.
        iteration: usize,
        /// Its message.
        message: String,
    },
}

/// Everything Algorithm 1 needs besides the plant.
#[derive(Debug, Clone)]
pub struct Learner {
    /// The model used by the law.
    pub model: LearningModel,
    /// The update law.
    pub law: LearningLaw,
    /// The desired output.
    pub reference: Reference,
    /// Stopping.
    pub stop: StopRule,
    /// Optional Q-filter on the learned input.
    pub q_filter: Option<QFilter>,
    /// λ of the λ-norm (1/s).
    pub lambda: f64,
    /// `b_M` for the paper's gain.
    pub inertia_bound: f64,
}

impl Learner {
    /// Runs Algorithm 1 from `u_0`. `observe` sees every trial as soon as it is measured
    /// (write results there, incrementally); returning `Err` stops the run.
    pub fn run<P: Plant + ?Sized>(
        &self,
        plant: &mut P,
        initial_input: Vec<DVector<f64>>,
        mut observe: impl FnMut(&IterationReport, &TrialData, &[DVector<f64>]) -> Result<(), String>,
    ) -> Result<LearningOutcome, LearnError> {
        let mut session = self.start(initial_input);
        while !session.is_done() {
            let j = session.iteration();
            let trial =
                plant
                    .trial(j, session.input(), None)
                    .map_err(|source| LearnError::Plant {
                        iteration: j,
                        source,
                    })?;
            let report = session.measure(&trial)?;
            observe(&report, &trial, session.input()).map_err(|message| LearnError::Observer {
                iteration: j,
                message,
            })?;
            session.advance()?;
        }
        Ok(session.finish())
    }

    /// Algorithm 1 one trial at a time, for a plant that is not a [`Plant`] (a script's own
    /// rig loop): run [`Session::input`], hand back what was measured with
    /// [`Session::measure`], then [`Session::advance`], until [`Session::is_done`]. The same
    /// steps as [`Learner::run`], which is built on it.
    pub fn start(&self, initial_input: Vec<DVector<f64>>) -> Session<'_> {
        Session::new(Cow::Borrowed(self), initial_input)
    }

    /// [`Learner::start`] owning the learner (a session that outlives its caller's borrow).
    pub fn into_session(self, initial_input: Vec<DVector<f64>>) -> Session<'static> {
        Session::new(Cow::Owned(self), initial_input)
    }

    /// Why `trial` cannot be learned from: samples other than the reference's, or vectors of
    /// another length than the model's outputs and coordinates.
    fn check_trial(&self, trial: &TrialData) -> Result<(), String> {
        let samples = self.reference.len();
        let p = self.reference.y.first().map_or(0, DVector::len);
        let n = self.model.model.dof();
        let series: [(&str, usize, &[DVector<f64>]); 4] = [
            ("y", p, &trial.y),
            ("ẏ", p, &trial.ydot),
            ("q", n, &trial.q),
            ("q̇", n, &trial.qdot),
        ];
        if trial.time.len() != samples {
            return Err(format!(
                "the trial recorded {} samples, the reference has {samples}",
                trial.time.len()
            ));
        }
        for (name, width, values) in series {
            if values.len() != samples {
                return Err(format!(
                    "the trial recorded {} samples of {name}, the reference has {samples}",
                    values.len()
                ));
            }
            if let Some(k) = values.iter().position(|v| v.len() != width) {
                return Err(format!(
                    "sample {k} of {name} has {} values, the model {width}",
                    values[k].len()
                ));
            }
        }
        Ok(())
    }

    /// The input of the next trial from the update: Q-filtered, then made realisable on a
    /// tendon robot ([`LearningModel::realisable_update`]), with what that cost: the law's own
    /// projection where it made one (the trial-domain laws; projecting their already
    /// realisable step again finds next to nothing to cut).
    fn next_input(
        &self,
        update: &Update,
        input: &[DVector<f64>],
        trial: &TrialData,
    ) -> Result<(Vec<DVector<f64>>, Option<Projection>), LawError> {
        let filtered = match &self.q_filter {
            Some(q) => q.apply(&update.input),
            None => update.input.clone(),
        };
        // The trial-domain laws learn the axial force with the rest (NormOptimal within the
        // limits already); the pointwise ones barely learn a static δL (docs/learning.md).
        let weights = self.law.gain.output_weights();
        let follow_moments = weights.is_none();
        Ok(
            match self
                .model
                .realisable_update(trial, input, &filtered, weights, follow_moments)?
            {
                Some((projected, cost)) => (projected, update.projection.clone().or(Some(cost))),
                None => (filtered, None),
            },
        )
    }

    /// The update after trial j (`input`, `trial`); under the trust region from the best trial
    /// so far, with the law made as cautious as it says.
    fn next_update(
        &self,
        safeguard: Option<&Safeguard>,
        input: &[DVector<f64>],
        trial: &TrialData,
    ) -> Result<Update, LawError> {
        match safeguard {
            Some(g) => {
                let (_, u, t) = g.best.as_ref().expect("judged at least once");
                let mut law = self.law.clone();
                law.gain = law.gain.cautious(g.caution);
                law.update(&self.model, &self.reference, u, t, self.inertia_bound)
            }
            None => self.law.update(
                &self.model,
                &self.reference,
                input,
                trial,
                self.inertia_bound,
            ),
        }
    }
}

/// One learning run in progress (see [`Learner::start`]): the input of the next trial, the
/// reports so far, and the update computed from the last measured trial until it is applied.
#[derive(Debug, Clone)]
pub struct Session<'a> {
    learner: Cow<'a, Learner>,
    /// The input of the next trial (of the last measured one until [`Session::advance`]).
    input: Vec<DVector<f64>>,
    iterations: Vec<IterationReport>,
    converged: bool,
    predicted_rms: Option<f64>,
    safeguard: Option<Safeguard>,
    /// Measured and not yet advanced: the update and next input (`None`: the last trial).
    pending: Option<Option<(Update, Vec<DVector<f64>>)>>,
    done: bool,
}

impl<'a> Session<'a> {
    fn new(learner: Cow<'a, Learner>, initial_input: Vec<DVector<f64>>) -> Self {
        // The tendons deliver the nearest realisable wrench of u₀: learn from that one.
        let input = learner.model.delivered_inputs(&initial_input);
        let safeguard = learner.law.gain.output_weights().map(|q| Safeguard {
            weights: q.clone(),
            caution: 1.0,
            best: None,
            expected: None,
        });
        Self {
            learner,
            input,
            iterations: Vec::new(),
            converged: false,
            predicted_rms: None,
            safeguard,
            pending: None,
            done: false,
        }
    }

    /// The learner this session runs.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// The input of the next trial, one controller input per reference sample (until
    /// [`Session::advance`], of the trial just measured).
    pub fn input(&self) -> &[DVector<f64>] {
        &self.input
    }

    /// Index `j` of the next trial to measure.
    pub fn iteration(&self) -> usize {
        self.iterations.len()
    }

    /// The reports of every measured trial.
    pub fn iterations(&self) -> &[IterationReport] {
        &self.iterations
    }

    /// Whether the last measured trial met the stop rule's tolerance.
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// Whether the stop rule ended the run (or it failed): no more trials.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Trial `j` = [`Session::iteration`] ran with [`Session::input`] and measured `trial`:
    /// its report, and the next update computed (applied by [`Session::advance`]). An error
    /// ends the session.
    pub fn measure(&mut self, trial: &TrialData) -> Result<IterationReport, LearnError> {
        let j = self.iteration();
        if self.done || self.pending.is_some() {
            return Err(LearnError::OutOfTurn {
                iteration: j,
                message: match self.done {
                    true => "the learning has stopped: no trial is due".to_owned(),
                    false => "the last trial's update was not applied yet".to_owned(),
                },
            });
        }
        let result = self.measure_trial(j, trial);
        if result.is_err() {
            self.done = true;
        }
        result
    }

    fn measure_trial(
        &mut self,
        j: usize,
        trial: &TrialData,
    ) -> Result<IterationReport, LearnError> {
        let learner = &*self.learner;
        learner
            .check_trial(trial)
            .map_err(|message| LearnError::Plant {
                iteration: j,
                source: PlantError(message),
            })?;
        let error = tracking_error(&learner.reference, trial);
        let metrics = error_metrics(&learner.reference.time, &error, learner.lambda);
        let converged = learner.stop.met(&metrics);
        let enough = j + 1 >= learner.stop.min_iterations;
        let last = (converged && enough) || j + 1 >= learner.stop.max_iterations;
        // Judged on a copy: a failing update leaves the session as it was before the trial.
        let mut safeguard = self.safeguard.clone();
        let rejected = safeguard.as_mut().is_some_and(|g| {
            let cost_error = learner.model.trial_cost_error(&learner.reference, trial);
            !g.judge(&cost_error, &self.input, trial)
        });
        let law_error = |source| LearnError::Law {
            iteration: j,
            source,
        };
        // The update, the next input and what making it realisable cost (none after the last).
        let mut step = match last {
            true => None,
            false => {
                let update = (learner.next_update(safeguard.as_ref(), &self.input, trial))
                    .map_err(law_error)?;
                let (next, projection) =
                    (learner.next_input(&update, &self.input, trial)).map_err(law_error)?;
                Some((update, next, projection))
            }
        };
        self.converged = converged;
        self.safeguard = safeguard;
        let report = IterationReport {
            iteration: j,
            metrics,
            met: converged,
            contraction: step.as_ref().map(|(u, _, _)| u.contraction),
            plant_contraction: step.as_ref().and_then(|(u, _, _)| u.plant_contraction),
            saturated_samples: trial.saturated_samples,
            predicted_rms: self.predicted_rms,
            rejected,
            samples: trial.time.len(),
            shortfall: trial.shortfall.clone(),
            projection: step.as_mut().and_then(|(_, _, p)| p.take()),
        };
        self.iterations.push(report.clone());
        self.pending = Some(step.map(|(u, next, _)| (u, next)));
        Ok(report)
    }

    /// Applies the update computed from the last measured trial: [`Session::input`] becomes
    /// the next trial's, or the session is done after the last trial. A learned input that is
    /// no longer finite is [`LearnError::Diverged`] (and ends the session).
    pub fn advance(&mut self) -> Result<(), LearnError> {
        let iteration = self.iterations.len().saturating_sub(1);
        let Some(pending) = self.pending.take() else {
            return Err(LearnError::OutOfTurn {
                iteration,
                message: "no trial was measured since the last update".to_owned(),
            });
        };
        let Some((update, next)) = pending else {
            self.done = true;
            return Ok(());
        };
        let learner = &*self.learner;
        self.predicted_rms = update
            .predicted_error
            .as_ref()
            .map(|e| error_metrics(&learner.reference.time, e, learner.lambda).rms);
        if let Some(g) = self.safeguard.as_mut() {
            g.expected = update.predicted_cost;
        }
        if next.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            self.done = true;
            return Err(LearnError::Diverged {
                iteration,
                contraction: update.contraction,
            });
        }
        self.input = next;
        Ok(())
    }

    /// How the run ended: its reports, whether it converged, and its final input (for a
    /// trial-domain law that did not converge, the best trial's).
    pub fn finish(self) -> LearningOutcome {
        let final_input = match self.safeguard.and_then(|g| g.best) {
            Some((_, best, _)) if !self.converged => best,
            _ => self.input,
        };
        LearningOutcome {
            iterations: self.iterations,
            converged: self.converged,
            final_input,
        }
    }
}

/// The trust region of the trial-domain laws (Levenberg–Marquardt on the trial): a trial whose
/// `‖ε‖²_Q` (the error in the chart the law weighs) is above the best so far is rejected (the
/// next update starts again from the best trial, `caution` × 4); an accepted trial that
/// achieved at least 3/4 of the predicted decrease halves `caution` (not below 1), one that
/// achieved less than 1/4 doubles it.
#[derive(Debug, Clone)]
struct Safeguard {
    weights: DVector<f64>,
    /// Multiplies R (divides the gradient step).
    caution: f64,
    /// `(‖e‖²_Q, input, trial)` of the best trial.
    best: Option<(f64, Vec<DVector<f64>>, TrialData)>,
    /// The linear model's `‖e‖²_Q` for the trial being run.
    expected: Option<f64>,
}

impl Safeguard {
    fn q_norm2(&self, error: &[DVector<f64>]) -> f64 {
        q_norm_squared(&self.weights, error)
    }

    /// Whether the trial is accepted (it becomes the best).
    fn judge(&mut self, error: &[DVector<f64>], input: &[DVector<f64>], trial: &TrialData) -> bool {
        let measured = self.q_norm2(error);
        if let Some((best, _, _)) = &self.best {
            if measured > *best {
                self.caution *= 4.0;
                return false;
            }
            if let Some(expected) = self.expected.filter(|e| *e < *best) {
                let achieved = (best - measured) / (best - expected);
                if achieved >= 0.75 {
                    self.caution = (self.caution / 2.0).max(1.0);
                } else if achieved < 0.25 {
                    self.caution *= 2.0;
                }
            }
        }
        self.best = Some((measured, input.to_vec(), trial.clone()));
        true
    }
}

/// The PD baseline: one trial under PD output feedback `gains` with a zero feedforward input
/// of `controls` entries per sample, measured against `reference` (λ for the λ-norm).
pub fn pd_baseline<P: Plant + ?Sized>(
    plant: &mut P,
    reference: &Reference,
    controls: usize,
    gains: PdGains,
    lambda: f64,
) -> Result<(ErrorMetrics, TrialData), LearnError> {
    let zero = vec![DVector::zeros(controls); reference.len()];
    let trial = plant
        .trial(0, &zero, Some(gains))
        .map_err(|source| LearnError::Plant {
            iteration: 0,
            source,
        })?;
    let error = tracking_error(reference, &trial);
    Ok((error_metrics(&reference.time, &error, lambda), trial))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Track's miss (issue 18): the angles small, δL 2.2 mm off. The aggregate RMS, adding
    /// radians to metres, is below 0.005; δL's own RMS is not below 0.5 mm.
    #[test]
    fn a_per_component_tolerance_holds_every_component_to_its_own_bound() {
        let e = |x: f64, y: f64, dl: f64| DVector::from_vec(vec![x, y, dl]);
        let error = vec![e(0.004, -0.002, 0.0), e(0.003, 0.001, 0.0022)];
        let metrics = error_metrics(&[0.0, 1.0], &error, 1.0);
        assert!(metrics.rms < 0.005, "aggregate RMS {}", metrics.rms);
        let rule = |tolerance, measure| StopRule {
            tolerance,
            measure,
            max_iterations: 10,
            min_iterations: 1,
        };
        let scalar = rule(Tolerance::Aggregate(0.005), StopMeasure::Rms);
        let tight = Tolerance::PerComponent(vec![0.005, 0.005, 0.0005]);
        assert!(scalar.met(&metrics));
        assert!(!rule(tight.clone(), StopMeasure::Rms).met(&metrics));
        // Loose enough on δL, it holds; one component over its bound is enough to fail.
        let loose = Tolerance::PerComponent(vec![0.005, 0.005, 0.002]);
        assert!(rule(loose, StopMeasure::Rms).met(&metrics));
        let angle = Tolerance::PerComponent(vec![0.003, 0.005, 0.002]);
        assert!(!rule(angle, StopMeasure::Rms).met(&metrics));
        // On the final error: |e(t_f)| per component is [0.003, 0.001, 0.0022].
        let final_ok = Tolerance::PerComponent(vec![0.0031, 0.0011, 0.0023]);
        assert!(rule(final_ok, StopMeasure::FinalError).met(&metrics));
        assert!(!rule(tight, StopMeasure::FinalError).met(&metrics));
        // A tolerance of another length than the output is never met.
        assert!(!Tolerance::PerComponent(vec![1.0; 2]).met(0.0, &[0.0; 3]));
    }
}
