//! Running a scenario: the PD baseline and every controller, on the twin or on the rig, with
//! `summary.json` and a trace written as each trial ends.

use crate::certify::certify_all;
use crate::hardware::{HardwareTarget, Session, open_session, snapshot_of};
use crate::plan::{ControllerSetup, InitialInput, Plan, Scenario, Target};
use crate::reach::{ComponentErrors, ReferenceReach, out_of_reach};
use crate::trace::{reference_trace, remove_old_traces, summary_of, trial_trace, write_trace};
use crate::twin_plant::TwinPlant;
use anyhow::{Context, Result};
use ilc::{IterationReport, PdGains, Plant, TrialData};
use nalgebra::DVector;
use softilc_files::{
    BaselineSummary, CertificateSummary, RigSummary, RunSummary, RunTraces, Summary,
    write_json_atomically,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, MutexGuard};

/// Where a run goes and what it runs on.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Run the trials on the rig or the emulators instead of the pure simulation.
    pub hardware: Option<HardwareTarget>,
    /// Set by a Ctrl-C handler: a hardware trial in progress stops with torque off.
    pub interrupt: Arc<AtomicBool>,
    /// Write every trial's trace (`traces/`); without, `summary.json` alone (a sweep's cells).
    pub traces: bool,
    /// Refuse the run, before any trial, if a condition of its certificate fails.
    pub strict: bool,
}

impl RunOptions {
    /// Pure simulation into `out`, with traces.
    pub fn simulated(out: PathBuf) -> Self {
        Self {
            out,
            hardware: None,
            interrupt: Arc::new(AtomicBool::new(false)),
            traces: true,
            strict: false,
        }
    }
}

/// Whoever watches a run (a progress bar, the figures, a page): called from the controllers'
/// threads, after what it is told of is on disk. Every method has a do-nothing default.
pub trait RunObserver: Sync {
    /// `controller`'s learning starts, with at most `budget` trials.
    fn controller_started(&self, _scenario: &Scenario, _controller: &str, _budget: usize) {}
    /// One trial of `controller` was measured and recorded.
    fn iteration(&self, _scenario: &Scenario, _controller: &str, _report: &IterationReport) {}
    /// One trial of `controller` (`pd` for the PD baseline) as measured, with the feedforward
    /// input it ran (zero for `pd`); called before [`RunObserver::iteration`], after its trace
    /// is on disk.
    fn trial(
        &self,
        _scenario: &Scenario,
        _controller: &str,
        _trial: &TrialData,
        _feedforward: &[DVector<f64>],
    ) {
    }
    /// A line worth keeping (a warning, an outcome), already prefixed with the run's names.
    fn note(&self, _line: &str) {}
    /// `controller` (a learning run, or `pd` for the PD baseline) stopped with `error`; by
    /// default a [note](RunObserver::note).
    fn controller_failed(&self, scenario: &Scenario, controller: &str, error: &str) {
        self.note(&format!(
            "{:>16} {controller:<16} stopped: {error}",
            scenario.spec.name
        ));
    }
    /// `controller`'s learning ended; `summary` is as written to `out`.
    fn controller_finished(
        &self,
        _scenario: &Scenario,
        _controller: &str,
        _out: &Path,
        _summary: &Summary,
    ) {
    }
    /// The run ended, also with an error (then `traces` is `None`); `summary` is on disk.
    fn run_finished(
        &self,
        _scenario: &Scenario,
        _out: &Path,
        _summary: &Summary,
        _traces: Option<&RunTraces>,
    ) {
    }
}

/// An observer that is told everything and does nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl RunObserver for Silent {}

/// What one run is made of, built once from the plan before any trial.
struct RunSetup<'a> {
    scenario: &'a Scenario,
    plan: Plan,
    /// Where the reference's wrench is beyond the tendons (on the model).
    reach: ReferenceReach,
    /// The run is on the rig (emulated or real), not the twin.
    on_hardware: bool,
    /// The paper's conditions on the model along the reference (the scenario's controller).
    certificate: CertificateSummary,
    /// The same for each variant controller.
    variant_certificates: Vec<CertificateSummary>,
}

impl<'a> RunSetup<'a> {
    fn new(scenario: &'a Scenario, on_hardware: bool) -> Result<Self> {
        let plan = scenario.plan(Target::on_hardware(on_hardware))?;
        // Every controller's at once: the model along the path is evaluated once for all.
        let (mut certificates, reach) = certify_all(scenario, &plan);
        let certificate = certificates.remove(0);
        Ok(Self {
            reach,
            certificate,
            variant_certificates: certificates,
            on_hardware,
            scenario,
            plan,
        })
    }

    /// The summary before any trial: one empty run per controller.
    fn empty_summary(&self) -> Summary {
        Summary {
            scenario: self.scenario.spec.name.clone(),
            description: self.scenario.spec.description.clone(),
            outputs: self.scenario.output_components(),
            inputs: self.scenario.input_components(),
            runs: (self.plan.controllers.iter())
                .map(|c| RunSummary {
                    controller: c.name.clone(),
                    initial_guess: c.initial_guess.keyword().to_owned(),
                    law: c.law_spec.clone(),
                    converged: false,
                    iterations: 0,
                    per_iteration: Vec::new(),
                    error: None,
                    out_of_reach: None,
                })
                .collect(),
            pd_baseline: None,
            pd_error: None,
            complete: false,
            rig: None,
            certificate: Some(self.certificate.clone()),
            variant_certificates: self.variant_certificates.clone(),
        }
    }

    /// A fresh simulated plant for one job.
    fn twin_plant(&self) -> TwinPlant {
        TwinPlant {
            twin: self.plan.twin.clone(),
            reference: self.plan.trajectory.clone(),
            report_true_gain: !self.scenario.plant_is_model(),
        }
    }
}

/// One unit of work of a run.
#[derive(Debug, Clone, Copy)]
enum Job {
    Baseline(PdGains),
    Learn(usize),
}

/// The run's jobs in phases: a phase's jobs may run side by side, phases run in order. The
/// PD baseline comes first when a controller starts from its trial, else beside the learning.
fn schedule(setup: &RunSetup) -> Vec<Vec<Job>> {
    let baseline = setup.scenario.baseline().map(Job::Baseline);
    let baseline_first =
        (setup.plan.controllers.iter()).any(|c| c.initial_guess == InitialInput::Baseline);
    let learning = (0..setup.plan.controllers.len()).map(Job::Learn);
    if baseline_first {
        vec![baseline.into_iter().collect(), learning.collect()]
    } else {
        vec![learning.chain(baseline).collect()]
    }
}

/// The summary being written and the trials the figures need, behind one lock.
struct State {
    summary: Summary,
    last_trial: Option<TrialData>,
    pd_trial: Option<TrialData>,
}

/// What every job of one run shares.
struct RunContext<'a> {
    setup: &'a RunSetup<'a>,
    out: &'a Path,
    state: &'a Mutex<State>,
    observer: &'a dyn RunObserver,
    /// The hardware figures to put in the summary after every trial.
    rig: Option<&'a (dyn Fn() -> RigSummary + Sync)>,
    /// Write each trial's trace (always on the rig: its measurements are kept).
    traces: bool,
}

impl RunContext<'_> {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panicking job cannot leave the summary half-written: every write is a whole file.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Changes the summary under the lock, refreshes the hardware figures and saves it.
    fn record(&self, change: impl FnOnce(&mut State)) -> Result<()> {
        let mut state = self.lock();
        change(&mut state);
        if let Some(rig) = self.rig {
            state.summary.rig = Some(rig());
        }
        write_json_atomically(&self.out.join("summary.json"), &state.summary)
    }

    fn name(&self) -> &str {
        &self.setup.scenario.spec.name
    }

    fn run_job(&self, job: Job, plant: &mut dyn Plant) -> Result<()> {
        match job {
            Job::Baseline(gains) => self.baseline(gains, plant),
            Job::Learn(index) => self.learn(index, plant),
        }
    }

    /// Controller `index`'s `u₀`, or why there is none.
    fn first_input(&self, index: usize) -> Result<Vec<DVector<f64>>, String> {
        if let Some(u0) = &self.setup.plan.first_inputs[index] {
            return Ok(u0.clone());
        }
        // The schedule runs the baseline before any controller that starts from it.
        let state = self.lock();
        match (&state.pd_trial, &state.summary.pd_error) {
            // What the PD trial's tendons delivered (the twin's PD drive saturates; the rig's
            // delivers through the learning's own map, which the learner applies to u₀).
            (Some(trial), _) if !self.setup.on_hardware => Ok((trial.input.iter())
                .map(|v| {
                    let delivered = self
                        .setup
                        .plan
                        .twin
                        .inputs
                        .delivered_saturating(v.as_slice());
                    DVector::from_vec(delivered)
                })
                .collect()),
            (Some(trial), _) => Ok(trial.input.clone()),
            (None, Some(e)) => Err(format!(
                "initial guess: Baseline starts from the PD baseline's trial, which failed: {e}"
            )),
            (None, None) => Err(
                "initial guess: Baseline starts from the PD baseline's trial, which did not run"
                    .to_owned(),
            ),
        }
    }

    /// Controller `index`'s whole learning run.
    fn learn(&self, index: usize, plant: &mut dyn Plant) -> Result<()> {
        let setup = self.setup;
        let controller = &setup.plan.controllers[index];
        let name = controller.name.as_str();
        let trace_dir = self.out.join("traces").join(name);
        if self.traces {
            std::fs::create_dir_all(&trace_dir)
                .with_context(|| format!("creating {}", trace_dir.display()))?;
            remove_old_traces(&trace_dir)?;
        }
        let u0 = match self.first_input(index) {
            Ok(u) => u,
            Err(e) => {
                self.observer.controller_failed(setup.scenario, name, &e);
                return self.record(|s| s.summary.runs[index].error = Some(e));
            }
        };
        let learner = setup.plan.learner(setup.scenario, index);
        let budget = setup.scenario.stop_rule().max_iterations.max(1);
        self.observer
            .controller_started(setup.scenario, name, budget);
        let mut last_errors: Option<ComponentErrors> = None;
        let result = learner.run(plant, u0, |report, trial, input| {
            let error = ilc::tracking_error(&setup.plan.reference, trial);
            let final_measure = setup.scenario.stop_rule().measure == ilc::StopMeasure::FinalError;
            last_errors = Some(ComponentErrors::of(&error, final_measure));
            self.record_trial(index, &trace_dir, report, trial, input)
                .map_err(|e| format!("{e:#}"))?;
            self.observer.trial(setup.scenario, name, trial, input);
            self.observer.iteration(setup.scenario, name, report);
            self.warn_if_not_contracting(controller, report);
            Ok(())
        });
        let converged = result.as_ref().is_ok_and(|o| o.converged);
        let error = result.err().map(|e| e.to_string());
        if let Some(e) = &error {
            self.observer.controller_failed(setup.scenario, name, e);
        }
        let unreachable = last_errors
            .as_ref()
            .and_then(|e| out_of_reach(setup.scenario, &setup.plan.reference, &setup.reach, e));
        if let Some(line) = &unreachable {
            self.observer
                .note(&format!("{:>16} {name:<16} {line}", self.name()));
        }
        self.record(|s| {
            let run = &mut s.summary.runs[index];
            run.converged = converged;
            run.error = error;
            run.out_of_reach = unreachable;
        })?;
        let summary = self.lock().summary.clone();
        self.observer
            .controller_finished(setup.scenario, name, self.out, &summary);
        Ok(())
    }

    /// One measured trial of controller `index`: its trace, then its line in the summary.
    fn record_trial(
        &self,
        index: usize,
        trace_dir: &Path,
        report: &IterationReport,
        trial: &TrialData,
        input: &[DVector<f64>],
    ) -> Result<()> {
        let setup = self.setup;
        if self.traces {
            let path = trace_dir.join(format!("iteration-{:02}.csv", report.iteration));
            write_trace(&path, &setup.plan.reference, trial, input)?;
        }
        let trial_domain = setup.plan.controllers[index].law.gain.is_trial_domain();
        let plant_is_model = self.rig.is_none() && setup.scenario.plant_is_model() && !trial_domain;
        self.record(|state| {
            let run = &mut state.summary.runs[index];
            run.per_iteration.push(summary_of(report, plant_is_model));
            run.iterations = run.per_iteration.len();
            if index == 0 {
                state.last_trial = Some(trial.clone());
            }
        })
    }

    /// σ̄ ≥ 1 breaks eq. (27)'s guarantee: a warning for the pointwise laws with an
    /// acceleration term (the only ones whose σ̄ can reach 1).
    fn warn_if_not_contracting(&self, controller: &ControllerSetup, report: &IterationReport) {
        let law = &controller.law;
        if law.gain.is_trial_domain() || law.acceleration_weight == 0.0 {
            return;
        }
        for (sigma, on) in [
            (report.contraction, "the model"),
            (report.plant_contraction, "the true plant"),
        ] {
            if let Some(sigma) = sigma.filter(|&s| s >= 1.0) {
                self.observer.note(&format!(
                    "{:>16} {:<16} warning: σ̄ = {sigma:.3} ≥ 1 on {on} at j = {}, eq. (27) does not hold; convergence is not guaranteed",
                    "", controller.name, report.iteration
                ));
            }
        }
    }

    /// The PD baseline trial.
    fn baseline(&self, gains: PdGains, plant: &mut dyn Plant) -> Result<()> {
        let setup = self.setup;
        let controls = setup.plan.model.controls();
        let trial = ilc::pd_baseline(
            plant,
            &setup.plan.reference,
            controls,
            gains,
            setup.scenario.lambda(),
        );
        match trial {
            Ok((m, trial)) => {
                let zero = vec![DVector::zeros(controls); setup.plan.reference.len()];
                if self.traces {
                    let path = self.out.join("traces").join("pd.csv");
                    write_trace(&path, &setup.plan.reference, &trial, &zero)?;
                }
                self.observer.trial(setup.scenario, "pd", &trial, &zero);
                self.observer.note(&format!(
                    "{:>16} {:<16} RMS {:.5}  max {:.5}",
                    self.name(),
                    "pd",
                    m.rms,
                    m.max_error
                ));
                self.record(|state| {
                    state.summary.pd_baseline = Some(BaselineSummary {
                        kp: gains.kp,
                        kv: gains.kv,
                        rms: m.rms,
                        max_error: m.max_error,
                        final_error: m.final_error,
                    });
                    state.pd_trial = Some(trial);
                })
            }
            Err(e) => {
                let message = format!("PD baseline failed: {e}");
                self.observer
                    .controller_failed(setup.scenario, "pd", &message);
                self.record(|state| state.summary.pd_error = Some(e.to_string()))
            }
        }
    }

    /// The first fault of a learning run on the rig, if any.
    fn fault(&self) -> Option<String> {
        self.lock()
            .summary
            .runs
            .iter()
            .find_map(|r| r.error.clone())
    }
}

/// The message of a caught panic (`panic!` with a `String` or a `&str`; empty otherwise).
pub(crate) fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_default()
}

/// The phases on the twin: each job on its own thread with its own copy of the twin (results
/// do not depend on the scheduling: every trial's noise is drawn from (seed, iteration)).
fn run_on_twin(context: &RunContext, phases: &[Vec<Job>]) -> Vec<Result<()>> {
    let joined = |job: Job, result: std::thread::Result<Result<()>>| {
        result.unwrap_or_else(|panic| {
            let (who, index) = match job {
                Job::Learn(i) => (context.setup.plan.controllers[i].name.as_str(), Some(i)),
                Job::Baseline(_) => ("pd", None),
            };
            let message = format!("the {who} run panicked: {}", panic_message(&*panic));
            let mut state = context.lock();
            match index {
                Some(i) => state.summary.runs[i].error = Some(message.clone()),
                None => state.summary.pd_error = Some(message.clone()),
            }
            Err(anyhow::anyhow!(message))
        })
    };
    let mut results = Vec::new();
    for phase in phases {
        results.extend(std::thread::scope(|scope| {
            let jobs: Vec<_> = phase
                .iter()
                .map(|&job| {
                    let run = move || context.run_job(job, &mut context.setup.twin_plant());
                    (job, scope.spawn(run))
                })
                .collect();
            jobs.into_iter()
                .map(|(job, handle)| joined(job, handle.join()))
                .collect::<Vec<_>>()
        }));
    }
    results
}

/// The phases on the rig, one job at a time on the one arm. After a fault (device, envelope,
/// Ctrl-C) the rig stays off: a PD trial still to come is recorded as not run.
fn run_on_rig(
    setup: &RunSetup,
    out: &Path,
    state: &Mutex<State>,
    observer: &dyn RunObserver,
    phases: &[Vec<Job>],
    mut session: Session,
) -> Vec<Result<()>> {
    let mut results = Vec::new();
    // The jobs drive the session's plant while the summary reads its log and emulator.
    let Session {
        plant,
        log,
        emulator,
        summary: base,
    } = &mut session;
    if let Some(plant) = plant.as_mut() {
        let snapshot = || snapshot_of(base, log, emulator.as_ref());
        let context = RunContext {
            setup,
            out,
            state,
            observer,
            rig: Some(&snapshot),
            traces: true,
        };
        results.push(context.record(|_| {}));
        for &job in phases.iter().flatten() {
            match (job, context.fault()) {
                (Job::Baseline(_), Some(fault)) => results.push(context.record(|s| {
                    s.summary.pd_error = Some(format!(
                        "not run: the learning run ended with a fault ({fault})"
                    ));
                })),
                _ => results.push(context.run_job(job, plant.as_mut())),
            }
        }
    }
    // Torque off first (the emulator still answers it), then the last figures; the emulator
    // stops when the session is dropped.
    session.release_rig();
    let rig = session.snapshot();
    state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .summary
        .rig = Some(rig);
    results
}

/// `--strict`: an error naming every condition of `certificate` that fails or could not be
/// evaluated, before any trial.
pub(crate) fn refuse_if_strict(
    scenario: &Scenario,
    certificate: &CertificateSummary,
) -> Result<()> {
    let refused: Vec<String> = (certificate.refused().iter())
        .map(|c| {
            format!(
                "{} ({}) {}: {}",
                c.name,
                c.source,
                c.verdict.word(),
                c.detail
            )
        })
        .collect();
    if refused.is_empty() {
        return Ok(());
    }
    anyhow::bail!(
        "{}: --strict: the certificate does not hold before trial 0: {}",
        scenario.spec.name,
        refused.join("; ")
    )
}

/// Runs every controller of `scenario` (and the PD baseline), writing `summary.json` and
/// `traces/CONTROLLER/iteration-NN.csv` into `options.out` as each trial ends. Once the plan's
/// parts are built, `observer` hears of every trial and of the end, also when the run stops
/// with an error.
pub fn run_scenario(
    scenario: &Scenario,
    options: &RunOptions,
    observer: &dyn RunObserver,
) -> Result<Summary> {
    let out = options.out.as_path();
    let dir = match options.traces || options.hardware.is_some() {
        true => out.join("traces"),
        false => out.to_owned(),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let setup = RunSetup::new(scenario, options.hardware.is_some())?;
    let certificate = &setup.certificate;
    observer.note(&format!(
        "{:>16} {}",
        scenario.spec.name,
        certificate.line()
    ));
    if options.strict {
        refuse_if_strict(scenario, certificate)?;
    }
    let state = Mutex::new(State {
        summary: setup.empty_summary(),
        last_trial: None,
        pd_trial: None,
    });
    let phases = schedule(&setup);
    let results = match &options.hardware {
        None => {
            let context = RunContext {
                setup: &setup,
                out,
                state: &state,
                observer,
                rig: None,
                traces: options.traces,
            };
            match context.record(|_| {}) {
                Ok(()) => run_on_twin(&context, &phases),
                Err(e) => vec![Err(e)],
            }
        }
        Some(target) => {
            let session = open_session(
                scenario,
                &setup.plan.twin,
                target,
                options.interrupt.clone(),
            );
            let session = session.inspect_err(|e| {
                let mut st = state
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                st.summary.runs[0].error = Some(format!("{e:#}"));
            });
            match session {
                Ok(session) => run_on_rig(&setup, out, &state, observer, &phases, session),
                Err(e) => vec![Err(e)],
            }
        }
    };
    finish(&setup, out, state, results, observer)
}

/// The run's last save (`complete` when every job succeeded), and the observer's last word.
fn finish(
    setup: &RunSetup,
    out: &Path,
    state: Mutex<State>,
    results: Vec<Result<()>>,
    observer: &dyn RunObserver,
) -> Result<Summary> {
    let mut state = state
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    state.summary.complete = results.iter().all(Result::is_ok);
    write_json_atomically(&out.join("summary.json"), &state.summary)?;
    if let Err(e) = results.into_iter().collect::<Result<Vec<()>>>() {
        observer.run_finished(setup.scenario, out, &state.summary, None);
        return Err(e);
    }
    let traces = RunTraces {
        reference: reference_trace(&setup.plan.reference),
        last: state.last_trial.as_ref().map(trial_trace),
        pd: state.pd_trial.as_ref().map(trial_trace),
    };
    observer.run_finished(setup.scenario, out, &state.summary, Some(&traces));
    Ok(state.summary)
}
