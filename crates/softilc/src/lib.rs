//! softilc: the `softilc` command line, and the facade a user of the library needs. The work
//! is in the crates below: `softilc-files` (the file schemas), `softilc-experiment` (plans
//! and runs), `softilc-report` (figures and pages); this crate joins them the way the command
//! line does (a run draws its figures and page as it ends) and re-exports them.
//!
//! ```
//! use softilc::{evaluate, parse_robot};
//! use std::path::Path;
//!
//! let text = r#"Robot(
//!     name: "one-delta", gravity: (0.0, 0.0, -9.81),
//!     segments: [(parametrization: DeltaPcc(d_delta: 1.0), length: 0.098, mass: 1.0,
//!                 inertia: (3e-4, 3e-4, 0.0), kappa: 10.0, kappa_dl: 2000.0, d: 5.0, d_dl: 20.0)],
//! )"#;
//! let robot = parse_robot(text, Path::new("inline.ron")).expect("valid robot");
//! let report = evaluate(&robot, &[0.1, 0.0, 0.0], None, None).expect("right length");
//! assert_eq!(report.M.len(), 3);
//! assert!(evaluate(&robot, &[0.1], None, None).is_err()); // says 3 values were expected
//! ```

mod hw;
mod identify;
mod progress;

pub use hw::{HwRequest, emulate, hw_command};
pub use identify::{ExciteArgs, STUDY_FREE, excite, identification_study, identify, table};
pub use progress::{Reporter, SweepReporter};
pub use softilc_experiment::{
    CELL_SCENARIO, Collected, Combination, ControllerSetup, Emitted, EnergyReport, ExciteRequest,
    HardwareTarget, Identified, IdentifyRequest, InitialInput, MAX_ARRAY_TASKS, ModelReport,
    OUT_OF_REACH_FRACTION, OUTPUT_ERROR_ITERATIONS, Plan, ReportError, RigSetup, RunObserver,
    SLURM_SCRIPT, Scenario, Sensing, Silent, SlurmOptions, Sweep, SweepCell, SweepError,
    SweepObserver, Target, TwinPlant, Validation, certify, certify_all, certify_variants,
    draw_samples, emit_slurm, emulated_arm, evaluate, excite_on_hardware, load_scenario,
    load_sweep, out_of_reach, reference_reach, rig_setup, tendon_drive,
};
pub use softilc_files::{
    AxisSpec, AxisSummary, BaselineSummary, CaseSpec, CellSummary, CertificateSummary,
    ConditionSummary, Distribution, EmulatorSummary, FieldMap, IterationSummary, MonteCarloSummary,
    Overrides, Quantiles, Rig, RigSummary, Robot, RobotFileError, RobotSpec, RunSummary, RunTraces,
    SWEEP_FIELDS, SamplesSpec, ScenarioError, ScenarioSpec, SpeedPoint, SpeedSeriesSummary,
    Summary, SweepMeasure, SweepSpec, SweepSummary, SweepValue, TendonMargin, TimingSummary,
    TrialTrace, Verdict, apply_override, cell_text, coordinate_names, load_rig, load_robot,
    paper_rig, parse_rig, parse_robot, ron_files, wilson_interval,
};
pub use softilc_report::{figures, write_results_index};

use anyhow::Result;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Where a run goes, what it runs on, and whether it shows progress.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// No progress bar or lines (a controller's error is still said on stderr).
    pub quiet: bool,
    /// Run the trials on the rig or the emulators instead of the pure simulation.
    pub hardware: Option<HardwareTarget>,
    /// Set by a Ctrl-C handler: a hardware trial in progress stops with torque off.
    pub interrupt: Arc<AtomicBool>,
    /// Draw the figures and the page (`--no-figures` turns them off).
    pub figures: bool,
    /// Write every trial's trace on the twin (`--no-traces` turns them off; the rig's are
    /// always written).
    pub traces: bool,
    /// Refuse the run before trial 0 if a condition of its certificate fails (`--strict`).
    pub strict: bool,
}

impl RunOptions {
    /// Pure simulation into `out`, with figures and traces.
    pub fn simulated(out: PathBuf, quiet: bool) -> Self {
        Self {
            out,
            quiet,
            hardware: None,
            interrupt: Arc::new(AtomicBool::new(false)),
            figures: true,
            traces: true,
            strict: false,
        }
    }

    fn experiment(&self) -> softilc_experiment::RunOptions {
        softilc_experiment::RunOptions {
            out: self.out.clone(),
            hardware: self.hardware.clone(),
            interrupt: self.interrupt.clone(),
            traces: self.traces,
            strict: self.strict,
        }
    }

    fn reporter(&self) -> Reporter {
        Reporter::new(self.quiet).with_figures(self.figures)
    }
}

/// Runs `scenario` as `softilc run` does: every controller and the PD baseline, with
/// `summary.json` and the traces written as each trial ends, the figures
/// (`figures/{rms,tracking,backbone}.{png,svg}`) as runs end and `index.html` at the end (also
/// when the run stops with an error).
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> Result<Summary> {
    let reporter = options.reporter();
    softilc_experiment::run_scenario(scenario, &options.experiment(), &reporter)
}

/// Runs `scenario` once per duration of its `speed_series` (fastest first) into
/// `options.out/duration-D s/`, each run as [`run_scenario`].
pub fn run_speed_series(scenario: &Scenario, options: &RunOptions) -> Result<SpeedSeriesSummary> {
    let reporter = options.reporter();
    softilc_experiment::run_speed_series(scenario, &options.experiment(), &reporter)
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Cells run at once (at least 1).
    pub jobs: usize,
    /// No line per finished cell.
    pub quiet: bool,
    /// Keep every cell whose folder holds a finished run of its scenario file (`--resume`).
    pub resume: bool,
    /// Each cell draws its figures and page (`--figures`).
    pub figures: bool,
    /// Each cell writes its trial traces (`--traces`).
    pub traces: bool,
}

impl SweepOptions {
    /// Into `out`, one cell per core, every cell run, each keeping its `summary.json` alone.
    pub fn new(out: PathBuf) -> Self {
        let options = softilc_experiment::SweepOptions::new(out);
        Self {
            out: options.out,
            jobs: options.jobs,
            quiet: false,
            resume: false,
            figures: false,
            traces: false,
        }
    }
}

/// Runs every cell of `sweep` as `softilc sweep` does: each cell a quiet run (its figures and
/// page when asked), `summary.json` rewritten as cells end, then the sweep's `table.md`,
/// figures and `index.html`.
pub fn run_sweep(sweep: &Sweep, options: &SweepOptions) -> Result<SweepSummary> {
    let reporter = SweepReporter::new(options.quiet, options.figures);
    let experiment = softilc_experiment::SweepOptions {
        out: options.out.clone(),
        jobs: options.jobs,
        resume: options.resume,
        traces: options.traces,
    };
    softilc_experiment::run_sweep(sweep, &experiment, &reporter)
}

/// `softilc sweep collect DIR`: the finished cells merged into `DIR/summary.json`, then the
/// same table, figures and page as a local sweep; warnings (a figure not drawn) on stderr.
pub fn collect_sweep(dir: &std::path::Path) -> Result<Collected> {
    let collected = softilc_experiment::collect(dir)?;
    for warning in softilc_report::write_sweep_report(dir, &collected.spec, &collected.summary)? {
        eprintln!("{warning}");
    }
    Ok(collected)
}

/// How a command ended, as its exit status says: 0 done, 1 error, 3 finished but not
/// converged (2 is the command line's own usage error). `softilc --help` and the README
/// ("Exit status") say the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// Exit 0: a run's scenario controller converged (every point of a speed series did; a
    /// sweep's every cell ran, whatever it converged to).
    Done,
    /// Exit 3: every trial ran, but the scenario's controller did not reach the tolerance in
    /// `max_iterations` (at some duration of a speed series).
    NotConverged,
    /// Exit 1: the scenario's controller stopped with an error (a trial or an update failed,
    /// a device fault, Ctrl-C), or a sweep cell ran no trial.
    Error,
}

impl Outcome {
    /// The exit status.
    pub fn code(self) -> u8 {
        match self {
            Outcome::Done => 0,
            Outcome::Error => 1,
            Outcome::NotConverged => 3,
        }
    }

    /// A run's: its scenario controller's (`runs[0]`). The variants are comparisons (the
    /// shipped scenarios' `paper` variants do not converge by design): their outcomes are on
    /// stderr and in `summary.json`, not in the status. On the rig a PD trial that failed is
    /// a device fault (or Ctrl-C), an error too.
    pub fn of_run(summary: &Summary) -> Outcome {
        if summary.rig.is_some() && summary.pd_error.is_some() {
            return Outcome::Error;
        }
        match summary.controller() {
            Some(run) if run.error.is_none() && summary.complete => match run.converged {
                true => Outcome::Done,
                false => Outcome::NotConverged,
            },
            _ => Outcome::Error,
        }
    }

    /// A speed series': the worst of its points'.
    pub fn of_speed_series(series: &SpeedSeriesSummary) -> Outcome {
        (series.speed_series.iter())
            .map(|p| match (&p.error, p.converged) {
                (Some(_), _) => Outcome::Error,
                (None, true) => Outcome::Done,
                (None, false) => Outcome::NotConverged,
            })
            .fold(Outcome::Done, Outcome::max)
    }

    /// A sweep's: it maps where a law converges, so its cells' outcomes are its table; an
    /// error only where a cell ran no trial (it could not start, its first trial failed, it
    /// panicked) or the sweep did not finish.
    pub fn of_sweep(summary: &SweepSummary) -> Outcome {
        let ran = |c: &CellSummary| c.done && (c.error.is_none() || c.iterations > 0);
        match summary.complete && summary.cells.iter().all(ran) {
            true => Outcome::Done,
            false => Outcome::Error,
        }
    }
}
