//! Running a scenario: every controller on the twin, results written as they arrive.

use crate::figures;
use crate::hardware_run::{HardwareTarget, RigSummary, Session, open_session, snapshot_of};
use crate::page;
use crate::robot_file::coordinate_names;
use crate::scenario::{ControllerSetup, InitialInput, Scenario};
use crate::twin_plant::TwinPlant;
use anyhow::{Context, Result};
use ilc::{
    ErrorMetrics, IterationReport, Learner, PdGains, Plant, Reference, TrialData, initial_guess,
};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use kinematics::{OutputMap, Parametrization};
use nalgebra::DVector;
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// One iteration in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct IterationSummary {
    /// `j`.
    pub iteration: usize,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
    /// λ-norm.
    pub lambda_norm: f64,
    /// `σ̄_j` of the update from this trial on the model (`null` on the last).
    pub sigma: Option<f64>,
    /// `σ̄_j` with the true plant's gain along the measured trial (`null` on the last trial
    /// and on hardware, whose dynamics are unknown).
    pub sigma_true_plant: Option<f64>,
    /// Samples at which the actuator limits cost input: the limited tensions deliver less (or
    /// other) than the requested `v` (a tendon merely resting at a limit does not count).
    pub saturated_samples: usize,
    /// The RMS error the linear model predicted for this trial from the previous one
    /// (NormOptimal and Gradient only; `null` on the first trial).
    pub predicted_rms: Option<f64>,
    /// NormOptimal and Gradient: this trial was worse than the best one, so the next update
    /// starts again from the best trial, more cautiously.
    pub rejected: bool,
    /// `max_t ‖v − W (u − ū)‖` over the trial: what the limits cost at worst (N·m and N for
    /// tendons; 0 for direct actuation).
    pub shortfall_max: f64,
    /// `sqrt(mean_t ‖v − W (u − ū)‖²)` over the trial.
    pub shortfall_rms: f64,
    /// `max_t |v_i − (W (u − ū))_i|` per input component (`τx`, `τy`, `fz` for tendons).
    pub shortfall_max_component: Vec<f64>,
}

/// A last trial with a wrench shortfall on more than this fraction of its samples means the
/// limits, not the learning, decide the result: the run says "reference out of reach".
pub const OUT_OF_REACH_FRACTION: f64 = 0.05;

/// The one line a run prints (and `summary.json` holds as `out_of_reach`) when the tension
/// limits, not the learning, decided it: the run did not reach its tolerance, its last trial
/// (of `samples`) still fell short of the requested input on more than
/// [`OUT_OF_REACH_FRACTION`] of the samples, and so does the wrench the model needs along the
/// reference (`reference_beyond`: samples where eq. 25's wrench is beyond any tensions within
/// the limits, [`reference_beyond_limits`]). A converged run never gets the line; a law that
/// diverges on such a reference does (its requests grow without bound). `None` otherwise.
pub fn out_of_reach(
    last: &IterationReport,
    samples: usize,
    converged: bool,
    reference_beyond: usize,
) -> Option<String> {
    let k = last.saturated_samples;
    let many = |count: usize| count as f64 > OUT_OF_REACH_FRACTION * samples as f64;
    (!converged && samples > 0 && many(k) && many(reference_beyond)).then(|| {
        let max = last.shortfall.max;
        // A diverging law's requests reach 1e20 and more: those in exponent form.
        let max = if max < 1e4 {
            format!("{max:.3}")
        } else {
            format!("{max:.3e}")
        };
        format!(
            "reference out of reach: tendons fall short of the requested wrench by up to {max} N·m/N on {k} of {samples} samples in the last trial"
        )
    })
}

/// Samples of `reference` at which the wrench the learning model needs to follow it (eq. 25's
/// `v₀`, plus the pre-tension's `W ū 1`) is beyond every tension distribution within the
/// scenario's limits (`actuation`'s bounded QP); 0 for direct actuation, or when the model
/// cannot give `v₀`.
pub fn reference_beyond_limits(
    scenario: &Scenario,
    model: &ilc::LearningModel,
    reference: &Reference,
) -> usize {
    let sim::InputMap::Tendons {
        pretension, limits, ..
    } = scenario.input_map()
    else {
        return 0;
    };
    let (Some(actuation), Some(w)) = (
        scenario.robot.model.actuation(),
        scenario.input_map().wrench_map(),
    ) else {
        return 0;
    };
    let Ok(v0) = initial_guess(ilc::InitialGuess::ModelBased, model, reference) else {
        return 0;
    };
    let offset = &w * DVector::from_element(w.ncols(), pretension);
    v0.iter()
        .filter(|v| {
            let wrench = *v + &offset;
            actuation
                .distribute(wrench.as_slice(), limits)
                .is_ok_and(|d| d.saturated())
        })
        .count()
}

/// One controller's learning run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Controller name ("ilc" or the variant's).
    pub controller: String,
    /// Initial guess.
    pub initial_guess: String,
    /// The law, as configured.
    pub law: String,
    /// Whether the stopping tolerance was met.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// Per-iteration figures.
    pub per_iteration: Vec<IterationSummary>,
    /// Why the run stopped early, if it did (diverged, trial failed).
    pub error: Option<String>,
    /// [`out_of_reach`]'s line, when the tension limits decided the result.
    pub out_of_reach: Option<String>,
    /// The RMS column of `per_iteration`, for the figures.
    #[serde(skip)]
    pub rms: Vec<f64>,
}

impl RunSummary {
    fn sigmas(&self) -> (Vec<Option<f64>>, Vec<Option<f64>>) {
        self.per_iteration
            .iter()
            .map(|i| (i.sigma, i.sigma_true_plant))
            .unzip()
    }
}

/// PD baseline figures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BaselineSummary {
    /// `K_P`.
    pub kp: f64,
    /// `K_V`.
    pub kv: f64,
    /// RMS error.
    pub rms: f64,
    /// Max error.
    pub max_error: f64,
    /// Final-time error.
    pub final_error: f64,
}

/// `summary.json`: the scenario's controller first (its figures also at the top level).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// Whether the scenario's controller converged.
    pub converged: bool,
    /// Its trial count.
    pub iterations: usize,
    /// Its per-iteration figures.
    pub per_iteration: Vec<IterationSummary>,
    /// Its [`out_of_reach`] line, when the tension limits decided its result.
    pub out_of_reach: Option<String>,
    /// Every controller run (the scenario's and its variants).
    pub runs: Vec<RunSummary>,
    /// PD baseline, where the scenario has one.
    pub pd_baseline: Option<BaselineSummary>,
    /// Why the PD baseline failed, if it did.
    pub pd_error: Option<String>,
    /// False while the run is still going (the file is rewritten after every iteration).
    pub complete: bool,
    /// The devices, timing per trial and faults, when the trials ran on hardware.
    pub rig: Option<RigSummary>,
}

/// Output settings.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// No progress bar or lines.
    pub quiet: bool,
    /// Run the trials on the rig or the emulators instead of the pure simulation.
    pub hardware: Option<HardwareTarget>,
    /// Set by a Ctrl-C handler: a hardware trial in progress stops with torque off.
    pub interrupt: Arc<AtomicBool>,
}

impl RunOptions {
    /// Pure simulation into `out`.
    pub fn simulated(out: PathBuf, quiet: bool) -> Self {
        Self {
            out,
            quiet,
            hardware: None,
            interrupt: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// Writes `bytes` to `path` through `PATH.tmp`, so a reader never sees a half-written file.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("replacing {}", path.display()))
}

/// Writes `value` as pretty JSON to `path` atomically (a reader never sees half a summary).
pub(crate) fn write_json_atomically(path: &Path, value: &impl Serialize) -> Result<()> {
    let bytes = serde_json::to_vec_pretty(value).context("serialising the summary")?;
    write_atomically(path, &bytes)
}

/// The message of a caught panic (`panic!` with a `String` or a `&str`; empty otherwise).
pub(crate) fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_default()
}

fn write_trace(
    path: &Path,
    reference: &Reference,
    trial: &TrialData,
    feedforward: &[DVector<f64>],
) -> Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    let p = reference.y.first().map_or(0, DVector::len);
    let n = trial.q.first().map_or(0, DVector::len);
    let m = trial.input.first().map_or(0, DVector::len);
    let mut header = vec!["t".to_string()];
    header.extend((0..p).map(|i| format!("y_d{i}")));
    header.extend((0..p).map(|i| format!("y{i}")));
    header.extend((0..p).map(|i| format!("e{i}")));
    header.extend((0..n).map(|i| format!("q{i}")));
    header.extend((0..m).map(|i| format!("v{i}")));
    header.extend((0..feedforward.first().map_or(0, DVector::len)).map(|i| format!("u_ff{i}")));
    writeln!(f, "{}", header.join(","))?;
    for k in 0..trial.time.len() {
        let mut row = vec![format!("{:.6}", trial.time[k])];
        let yd = &reference.y[k];
        row.extend(yd.iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.y[k].iter().map(|x| format!("{x:.9e}")));
        row.extend((yd - &trial.y[k]).iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.q[k].iter().map(|x| format!("{x:.9e}")));
        row.extend(trial.input[k].iter().map(|x| format!("{x:.9e}")));
        if let Some(u) = feedforward.get(k) {
            row.extend(u.iter().map(|x| format!("{x:.9e}")));
        }
        writeln!(f, "{}", row.join(","))?;
    }
    f.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// `plant_is_model`: the trials ran on the learning model itself, so σ̄ on the plant is σ̄.
/// Removes the `iteration-NN.csv` of an earlier run into the same folder, so that a shorter run
/// never leaves a longer one's last trials beside its own (other files are left alone).
fn remove_old_traces(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let ours = name
            .strip_prefix("iteration-")
            .and_then(|n| n.strip_suffix(".csv"))
            .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
        if ours {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("removing {}", entry.path().display()))?;
        }
    }
    Ok(())
}

/// `plant_is_model`: the twin's dynamics are the model's, so σ̄ on the plant is σ̄ (not for
/// trial-domain laws, whose σ̄ is the linear model's prediction).
fn summary_of(report: &IterationReport, plant_is_model: bool) -> IterationSummary {
    let ErrorMetrics {
        rms,
        max_error,
        final_error,
        lambda_norm,
    } = report.metrics;
    IterationSummary {
        iteration: report.iteration,
        rms,
        max_error,
        final_error,
        lambda_norm,
        sigma: report.contraction,
        sigma_true_plant: report
            .plant_contraction
            .or(report.contraction.filter(|_| plant_is_model)),
        saturated_samples: report.saturated_samples,
        predicted_rms: report.predicted_rms,
        rejected: report.rejected,
        shortfall_max: report.shortfall.max,
        shortfall_rms: report.shortfall.rms,
        shortfall_max_component: report.shortfall.max_component.clone(),
    }
}

/// How a run reports progress on stderr: a bar on a terminal, one line per iteration when
/// stderr is a pipe or file (logs, CI), nothing with `--quiet`.
enum Progress {
    Bar(ProgressBar),
    Lines,
    Quiet,
}

impl Progress {
    fn start(
        quiet: bool,
        bars: &MultiProgress,
        scenario: &str,
        controller: &str,
        iterations: usize,
    ) -> Self {
        if quiet {
            return Progress::Quiet;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines;
        }
        let bar = bars.add(ProgressBar::new(iterations as u64));
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:24}] j {pos}/{len}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{scenario:>16} {controller:<16}"));
        Progress::Bar(bar)
    }

    fn iteration(&self, prefix: (&str, &str), report: &IterationReport) {
        let sigma = match (report.contraction, report.plant_contraction) {
            (Some(model), Some(truth)) if (model - truth).abs() > 5e-4 * model.abs() => {
                format!("  σ̄ {model:.3} (true plant {truth:.3})")
            }
            (Some(model), _) => format!("  σ̄ {model:.3}"),
            (None, _) => String::new(),
        };
        let predicted = report
            .predicted_rms
            .map_or(String::new(), |p| format!(" (predicted {p:.5})"))
            + if report.rejected { " rejected" } else { "" };
        let figures = format!(
            "RMS {:.5}{predicted}  max {:.5}{sigma}",
            report.metrics.rms, report.metrics.max_error
        );
        match self {
            Progress::Bar(bar) => {
                bar.set_position(report.iteration as u64 + 1);
                bar.set_message(figures);
            }
            Progress::Lines => eprintln!(
                "{:>16} {:<16} j = {:>2}  {figures}",
                prefix.0, prefix.1, report.iteration
            ),
            Progress::Quiet => {}
        }
    }

    /// A line that stays (warnings, the outcome), above the bar if there is one.
    fn note(&self, line: String) {
        match self {
            Progress::Bar(bar) => bar.println(line),
            Progress::Lines => eprintln!("{line}"),
            Progress::Quiet => {}
        }
    }

    fn finish(&self) {
        if let Progress::Bar(bar) = self {
            // Leaves the bar where the run stopped (converged early, or failed).
            bar.abandon();
        }
    }
}

/// Axis labels of the output components.
fn output_labels(scenario: &Scenario, p: usize) -> Vec<String> {
    let model = &scenario.robot.model;
    let unit = |name: &str| {
        if name.starts_with('δ') {
            format!("{name} (m)")
        } else if name.starts_with('φ') || name.starts_with('θ') || name.starts_with("Σθ") {
            format!("{name} (rad)")
        } else {
            name.to_owned()
        }
    };
    match &scenario.robot.output {
        OutputMap::Identity => coordinate_names(model).iter().map(|n| unit(n)).collect(),
        OutputMap::Sum => {
            let delta = model.segments().first().is_some_and(|s| {
                matches!(
                    s.segment.parametrization(),
                    Parametrization::DeltaPcc { .. }
                )
            });
            let names = if delta {
                ["ΣΔx", "ΣΔy", "δL"]
            } else {
                ["φ", "Σθ", "δL"]
            };
            names.iter().map(|n| unit(n)).collect()
        }
        OutputMap::TipPosition => ["x (m)", "y (m)", "z (m)"].map(String::from).to_vec(),
        OutputMap::Linear(_) => (0..p).map(|i| format!("y{i}")).collect(),
    }
}

fn columns(v: &[DVector<f64>]) -> Vec<Vec<f64>> {
    v.iter().map(|x| x.iter().copied().collect()).collect()
}

/// What `figures/rms` shows, copied out of the summary so that drawing holds no lock.
/// One controller's curves: name, RMS, σ̄ on the model, σ̄ on the true plant.
type Curve = (String, Vec<f64>, Vec<Option<f64>>, Vec<Option<f64>>);

struct RmsCurves {
    title: String,
    curves: Vec<Curve>,
    pd_rms: Option<f64>,
}

impl RmsCurves {
    fn of(summary: &Summary) -> Self {
        Self {
            title: format!("{}: RMS error per iteration", summary.scenario),
            curves: summary
                .runs
                .iter()
                .map(|r| {
                    let (sigma, truth) = r.sigmas();
                    (r.controller.clone(), r.rms.clone(), sigma, truth)
                })
                .collect(),
            pd_rms: summary.pd_baseline.map(|b| b.rms),
        }
    }

    /// `figures/rms`: every controller's learning curve, the PD RMS and the tolerance.
    fn draw(&self, dir: &Path, tolerance: f64) -> Result<()> {
        let series: Vec<figures::RmsSeries<'_>> = self
            .curves
            .iter()
            .map(|(label, rms, sigma, truth)| figures::RmsSeries {
                label,
                rms,
                sigma,
                sigma_true_plant: truth,
            })
            .collect();
        figures::rms_figure(
            &dir.join("rms"),
            &self.title,
            &series,
            self.pd_rms,
            Some(tolerance),
        )
    }
}

/// `figures/tracking` and `figures/backbone` of the scenario's controller's last trial (and
/// the PD trial beside it); `figures/path3d` too when the output is the tip position.
fn draw_last_trial(
    dir: &Path,
    scenario: &Scenario,
    reference: &Reference,
    last: &TrialData,
    pd: Option<&TrialData>,
) -> Result<()> {
    let p = reference.y.first().map_or(0, DVector::len);
    let y = columns(&last.y);
    let pd_y = pd.map(|t| columns(&t.y));
    let mut outputs: Vec<(&str, &[Vec<f64>])> = vec![("ILC, last iteration", &y)];
    if let Some(pd_y) = &pd_y {
        outputs.push(("PD", pd_y));
    }
    let name = &scenario.spec.name;
    figures::tracking_figure(
        &dir.join("tracking"),
        &format!("{name}: output against the reference"),
        &reference.time,
        &columns(&reference.y),
        &outputs,
        &output_labels(scenario, p),
    )?;
    let chain = scenario.robot.model.chain();
    let samples = last.q.len();
    let snapshots = 8.min(samples);
    let shapes: Vec<(f64, Vec<[f64; 3]>)> = (0..snapshots)
        .map(|i| {
            let k = if snapshots > 1 {
                i * (samples - 1) / (snapshots - 1)
            } else {
                0
            };
            let points = chain
                .backbone(last.q[k].as_slice(), 20)
                .iter()
                .map(|v| [v.x, v.y, v.z])
                .collect();
            (last.time[k], points)
        })
        .collect();
    let g = scenario.robot.model.gravity();
    figures::backbone_figure(
        &dir.join("backbone"),
        &format!("{name}: backbone, last iteration"),
        &shapes,
        [g.x, g.y, g.z],
    )?;
    if scenario.robot.output == OutputMap::TipPosition {
        let points = |ys: &[DVector<f64>]| -> Vec<[f64; 3]> {
            ys.iter().map(|y| [y[0], y[1], y[2]]).collect()
        };
        let trial = points(&last.y);
        figures::path3d_figure(
            &dir.join("path3d"),
            &format!("{name}: tip path, last iteration"),
            scenario.robot.model.gravity().into(),
            &points(&reference.y),
            &[("ILC, last iteration", &trial)],
        )?;
    }
    Ok(())
}

/// What every job of one scenario run shares.
struct RunContext<'a> {
    scenario: &'a Scenario,
    twin: &'a sim::Twin,
    trajectory: &'a sim::Trajectory,
    reference: &'a Reference,
    model: &'a ilc::LearningModel,
    out: &'a Path,
    quiet: bool,
    lambda: f64,
    bars: &'a MultiProgress,
    state: &'a Mutex<State>,
    /// Held while a figure is drawn: two jobs never write the same file at once.
    drawing: &'a Mutex<()>,
    /// The hardware figures to put in the summary after every trial.
    rig: Option<&'a (dyn Fn() -> RigSummary + Sync)>,
    /// [`reference_beyond_limits`] of the reference.
    reference_beyond: usize,
}

/// The summary being written and what the figures need, behind one lock.
struct State {
    summary: Summary,
    last_trial: Option<TrialData>,
    pd_trial: Option<TrialData>,
}

impl RunContext<'_> {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A panicking job cannot leave the summary half-written: every write is a whole file.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// A line on stderr, above the progress bars if they are drawn; nothing with `--quiet`.
    fn say(&self, line: String) {
        if self.quiet {
            return;
        }
        if std::io::stderr().is_terminal() {
            self.bars
                .println(&line)
                .unwrap_or_else(|_| eprintln!("{line}"));
        } else {
            eprintln!("{line}");
        }
    }

    /// Draws the learning curves; a figure that cannot be drawn is reported, not fatal (the
    /// summary and traces are already written).
    fn draw_rms(&self, curves: &RmsCurves) {
        let _drawing = self
            .drawing
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let dir = self.out.join("figures");
        if let Err(e) = curves.draw(&dir, self.scenario.stop_rule().tolerance) {
            eprintln!("{:>16} warning: {e:#}", self.scenario.spec.name);
        }
    }

    fn save(&self, summary: &Summary) -> Result<()> {
        write_json_atomically(&self.out.join("summary.json"), summary)
    }

    /// Controller `index`'s whole learning run.
    fn learn(
        &self,
        index: usize,
        setup: ControllerSetup,
        inertia_bound: f64,
        plant: &mut dyn Plant,
    ) -> Result<()> {
        let ControllerSetup {
            name,
            law,
            initial_guess: guess,
        } = setup;
        let trial_domain = law.gain.is_trial_domain();
        // σ̄ ≥ 1 warns only for the pointwise laws with an acceleration term (eq. 27).
        let acceleration_weight = if trial_domain {
            0.0
        } else {
            law.acceleration_weight
        };
        let learner = Learner {
            model: self.model.clone(),
            law,
            reference: self.reference.clone(),
            stop: self.scenario.stop_rule(),
            q_filter: self
                .scenario
                .spec
                .controller
                .q_filter_hz
                .and_then(|hz| ilc::QFilter::new(hz, self.twin.settings.sample_period)),
            lambda: self.lambda,
            inertia_bound,
        };
        let trace_dir = self.out.join("traces").join(&name);
        std::fs::create_dir_all(&trace_dir)
            .with_context(|| format!("creating {}", trace_dir.display()))?;
        remove_old_traces(&trace_dir)?;
        let u0 = match guess {
            InitialInput::Model(guess) => initial_guess(guess, self.model, self.reference)
                .map_err(|e| format!("initial guess: {e}")),
            // run_scenario runs the baseline before any controller that starts from it.
            InitialInput::Baseline => {
                let state = self.lock();
                match (&state.pd_trial, &state.summary.pd_error) {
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
        };
        let u0 = match u0 {
            Ok(u) => u,
            Err(e) => {
                let mut state = self.lock();
                state.summary.runs[index].error = Some(e);
                return self.save(&state.summary);
            }
        };
        let scenario_name = self.scenario.spec.name.as_str();
        let progress = Progress::start(
            self.quiet,
            self.bars,
            scenario_name,
            &name,
            self.scenario.stop_rule().max_iterations.max(1),
        );
        let mut last_report: Option<IterationReport> = None;
        let result = learner.run(plant, u0, |report, trial, input| {
            last_report = Some(report.clone());
            let path = trace_dir.join(format!("iteration-{:02}.csv", report.iteration));
            write_trace(&path, self.reference, trial, input).map_err(|e| format!("{e:#}"))?;
            {
                let mut state = self.lock();
                let State {
                    summary,
                    last_trial,
                    ..
                } = &mut *state;
                let run = &mut summary.runs[index];
                run.per_iteration.push(summary_of(
                    report,
                    self.rig.is_none() && self.scenario.plant_is_model() && !trial_domain,
                ));
                run.rms.push(report.metrics.rms);
                run.iterations = run.per_iteration.len();
                if index == 0 {
                    summary.per_iteration = run.per_iteration.clone();
                    summary.iterations = run.iterations;
                    *last_trial = Some(trial.clone());
                }
                if let Some(rig) = self.rig {
                    summary.rig = Some(rig());
                }
                self.save(summary).map_err(|e| format!("{e:#}"))?;
            }
            progress.iteration((scenario_name, &name), report);
            if acceleration_weight != 0.0 {
                for (sigma, on) in [
                    (report.contraction, "the model"),
                    (report.plant_contraction, "the true plant"),
                ] {
                    if let Some(sigma) = sigma.filter(|&s| s >= 1.0) {
                        progress.note(format!(
                            "{:>16} {name:<16} warning: σ̄ = {sigma:.3} ≥ 1 on {on} at j = {}, eq. (27) does not hold; convergence is not guaranteed",
                            "", report.iteration
                        ));
                    }
                }
            }
            Ok(())
        });
        progress.finish();
        if let Err(e) = &result {
            progress.note(format!("{scenario_name:>16} {name:<16} stopped: {e}"));
        }
        let converged = result.as_ref().is_ok_and(|o| o.converged);
        let unreachable = last_report
            .as_ref()
            .and_then(|r| out_of_reach(r, r.samples, converged, self.reference_beyond));
        if let Some(line) = &unreachable {
            progress.note(format!("{scenario_name:>16} {name:<16} {line}"));
        }
        let curves = {
            let mut state = self.lock();
            let summary = &mut state.summary;
            match result {
                Ok(outcome) => summary.runs[index].converged = outcome.converged,
                Err(e) => summary.runs[index].error = Some(e.to_string()),
            }
            summary.runs[index].out_of_reach = unreachable;
            if index == 0 {
                summary.converged = summary.runs[0].converged;
                summary.out_of_reach = summary.runs[0].out_of_reach.clone();
            }
            self.save(summary)?;
            RmsCurves::of(summary)
        };
        self.draw_rms(&curves);
        Ok(())
    }

    /// The PD baseline trial.
    fn baseline(&self, gains: PdGains, plant: &mut dyn Plant) -> Result<()> {
        let name = &self.scenario.spec.name;
        let controls = self.model.controls();
        match ilc::pd_baseline(plant, self.reference, controls, gains, self.lambda) {
            Ok((m, trial)) => {
                let zero = vec![DVector::zeros(controls); self.reference.len()];
                write_trace(
                    &self.out.join("traces").join("pd.csv"),
                    self.reference,
                    &trial,
                    &zero,
                )?;
                self.say(format!(
                    "{name:>16} {:<16} RMS {:.5}  max {:.5}",
                    "pd", m.rms, m.max_error
                ));
                let mut state = self.lock();
                state.summary.pd_baseline = Some(BaselineSummary {
                    kp: gains.kp,
                    kv: gains.kv,
                    rms: m.rms,
                    max_error: m.max_error,
                    final_error: m.final_error,
                });
                state.pd_trial = Some(trial);
                if let Some(rig) = self.rig {
                    state.summary.rig = Some(rig());
                }
                self.save(&state.summary)
            }
            Err(e) => {
                self.say(format!("{name:>16} {:<16} PD baseline failed: {e}", "pd"));
                let mut state = self.lock();
                state.summary.pd_error = Some(e.to_string());
                if let Some(rig) = self.rig {
                    state.summary.rig = Some(rig());
                }
                self.save(&state.summary)
            }
        }
    }
}

/// Runs every controller of `scenario` (and the PD baseline) on its twin, each on its own
/// thread, writing `summary.json` and `traces/CONTROLLER/iteration-NN.csv` into `options.out`
/// as each trial ends, `figures/{rms,tracking,backbone}.{png,svg}` as runs end, and
/// `index.html` (page.rs) when the run ends, also when it stops with an error. Results do
/// not depend on the scheduling: every trial's noise is drawn from (seed, iteration).
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> Result<Summary> {
    let out = &options.out;
    let figure_dir = out.join("figures");
    for dir in [out.join("traces"), figure_dir.clone()] {
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let twin = scenario
        .twin()
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("building the twin of {}", scenario.path.display()))?;
    let trajectory = scenario.trajectory();
    let reference = scenario.sampled_reference(&twin);
    let mut model = scenario.learning_model();
    // The rig writes one command per period and holds it; the twin interpolates.
    if options.hardware.is_some() {
        model.input_hold = ilc::InputHold::Zero;
    }
    let desired = model
        .desired_configurations(&reference)
        .map(|[q, _, _]| q)
        .unwrap_or_else(|_| reference.y.clone());
    let mut controllers = scenario.controllers();
    // One rig, one run at a time: on hardware only the scenario's own controller and the PD
    // baseline run (variants such as the paper's divergent gains stay on the twin).
    if options.hardware.is_some() {
        controllers.truncate(1);
    }
    let summary = Summary {
        scenario: scenario.spec.name.clone(),
        description: scenario.spec.description.clone(),
        converged: false,
        iterations: 0,
        per_iteration: Vec::new(),
        out_of_reach: None,
        runs: controllers
            .iter()
            .map(|c| RunSummary {
                controller: c.name.clone(),
                initial_guess: c.initial_guess.keyword().to_owned(),
                law: format!("{:?}", c.law),
                converged: false,
                iterations: 0,
                per_iteration: Vec::new(),
                error: None,
                out_of_reach: None,
                rms: Vec::new(),
            })
            .collect(),
        pd_baseline: None,
        pd_error: None,
        complete: false,
        rig: None,
    };
    let state = Mutex::new(State {
        summary,
        last_trial: None,
        pd_trial: None,
    });
    let bars = MultiProgress::new();
    let session = match &options.hardware {
        Some(target) => match open_session(scenario, &twin, target, options.interrupt.clone()) {
            Ok(session) => Some(session),
            Err(e) => {
                let mut st = state
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                st.summary.runs[0].error = Some(format!("{e:#}"));
                write_json_atomically(&out.join("summary.json"), &st.summary)?;
                page::write_or_warn(out, &scenario.path, &st.summary); // index.html (page.rs)
                return Err(e);
            }
        },
        None => None,
    };
    let on_hardware = session.is_some();
    // The emulator is declared first so that it is dropped last: the rig's own torque-off
    // on drop must still reach it.
    let (rig_emulator, mut rig_plant, rig_log, rig_summary) = match session {
        Some(Session {
            plant,
            log,
            emulator,
            summary,
        }) => (emulator, Some(plant), Some(log), Some(summary)),
        None => (None, None, None, None),
    };
    let snapshot = || {
        let base = rig_summary.clone().unwrap_or_default();
        match &rig_log {
            Some(log) => snapshot_of(&base, log, rig_emulator.as_ref()),
            None => base,
        }
    };
    let context = RunContext {
        scenario,
        twin: &twin,
        trajectory: &trajectory,
        reference: &reference,
        model: &model,
        out,
        quiet: options.quiet,
        lambda: scenario.spec.controller.lambda.unwrap_or(1.0),
        bars: &bars,
        state: &state,
        drawing: &Mutex::new(()),
        rig: on_hardware.then_some(&snapshot as &(dyn Fn() -> RigSummary + Sync)),
        reference_beyond: reference_beyond_limits(scenario, &model, &reference),
    };
    context.save(&context.lock().summary)?;
    let bound = |setup: &ControllerSetup| match setup.law.gain {
        ilc::LearningGain::Pointwise(ilc::PointwiseGain::Paper {
            inertia_bound: Some(b),
            ..
        }) => b,
        _ => model.inertia_bound(&desired),
    };
    // A controller that starts from the PD baseline's input needs that trial first.
    let baseline_first = controllers
        .iter()
        .any(|c| c.initial_guess == InitialInput::Baseline);
    let results: Vec<Result<()>> = if let Some(plant) = rig_plant.as_mut() {
        // Hardware: the controller's run, then the PD baseline, on the one rig (the baseline
        // first when the controller starts from its input).
        let mut results = Vec::new();
        if let (true, Some(gains)) = (baseline_first, scenario.baseline()) {
            results.push(context.baseline(gains, plant.as_mut()));
        }
        for (index, setup) in controllers.into_iter().enumerate() {
            let b = bound(&setup);
            results.push(context.learn(index, setup, b, plant.as_mut()));
        }
        // After a fault (device, envelope, Ctrl-C) the rig stays off: no PD trial.
        let fault = context
            .lock()
            .summary
            .runs
            .iter()
            .find_map(|r| r.error.clone());
        match (scenario.baseline(), fault) {
            _ if baseline_first => {}
            (Some(_), Some(fault)) => {
                let mut st = context.lock();
                st.summary.pd_error = Some(format!(
                    "not run: the learning run ended with a fault ({fault})"
                ));
                context.save(&st.summary)?;
            }
            (Some(gains), None) => results.push(context.baseline(gains, plant.as_mut())),
            (None, _) => {}
        }
        drop(rig_plant);
        let mut st = context.lock();
        st.summary.rig = Some(snapshot());
        results
    } else {
        let twin_plant = || TwinPlant {
            twin: context.twin.clone(),
            reference: context.trajectory.clone(),
            report_true_gain: !scenario.plant_is_model(),
        };
        let context = &context;
        let joined = |index: Option<usize>, name: &str, result: std::thread::Result<Result<()>>| {
            result.unwrap_or_else(|panic| {
                let message = format!("the {name} run panicked: {}", panic_message(&*panic));
                let mut state = context.lock();
                match index {
                    Some(i) => state.summary.runs[i].error = Some(message.clone()),
                    None => state.summary.pd_error = Some(message.clone()),
                }
                Err(anyhow::anyhow!(message))
            })
        };
        // The baseline's trial before the controllers when one starts from its input (a
        // failure is recorded in the summary, and that controller's run says so).
        let mut results = Vec::new();
        let baseline = scenario.baseline();
        if let (true, Some(gains)) = (baseline_first, baseline) {
            let run = std::thread::scope(|scope| {
                scope
                    .spawn(move || context.baseline(gains, &mut twin_plant()))
                    .join()
            });
            results.push(joined(None, "pd", run));
        }
        results.extend(std::thread::scope(|scope| {
            let mut jobs = Vec::new();
            for (index, setup) in controllers.into_iter().enumerate() {
                let inertia_bound = bound(&setup);
                let name = setup.name.clone();
                let job = scope
                    .spawn(move || context.learn(index, setup, inertia_bound, &mut twin_plant()));
                jobs.push((Some(index), name, job));
            }
            if let (false, Some(gains)) = (baseline_first, baseline) {
                let job = scope.spawn(move || context.baseline(gains, &mut twin_plant()));
                jobs.push((None, "pd".to_owned(), job));
            }
            jobs.into_iter()
                .map(|(index, name, job)| joined(index, &name, job.join()))
                .collect::<Vec<_>>()
        }));
        results
    };
    if let Some(e) = rig_emulator {
        e.stop();
    }
    let mut state = state
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    state.summary.complete = results.iter().all(Result::is_ok);
    write_json_atomically(&out.join("summary.json"), &state.summary)?;
    // --- index.html (page.rs): a run that stopped with an error gets its page now ---
    let outcome = results.into_iter().collect::<Result<Vec<()>>>();
    if outcome.is_err() {
        page::write_or_warn(out, &scenario.path, &state.summary);
    }
    outcome?;
    // ---
    // The figures are drawn after the data are safe on disk; one that fails is a warning.
    let curves = RmsCurves::of(&state.summary);
    let drawn = curves
        .draw(&figure_dir, scenario.stop_rule().tolerance)
        .and_then(|()| match &state.last_trial {
            Some(last) => draw_last_trial(
                &figure_dir,
                scenario,
                &reference,
                last,
                state.pd_trial.as_ref(),
            ),
            None => Ok(()),
        });
    if let Err(e) = drawn {
        eprintln!("{:>16} warning: {e:#}", scenario.spec.name);
    }
    page::write_or_warn(out, &scenario.path, &state.summary); // index.html (page.rs)
    Ok(state.summary)
}

/// One duration of a speed series in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedPoint {
    /// Reference duration (s).
    pub duration: f64,
    /// The run's folder, relative to the series' output folder.
    pub folder: String,
    /// Whether the scenario's controller converged.
    pub converged: bool,
    /// Its trial count.
    pub iterations: usize,
    /// Its RMS at `j = 0`.
    pub rms_first: Option<f64>,
    /// Its last RMS.
    pub rms_final: Option<f64>,
    /// PD baseline RMS, where the scenario has one.
    pub pd_rms: Option<f64>,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
}

/// `summary.json` of a speed series: the scenario replayed at several durations.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedSeriesSummary {
    /// Scenario name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// One entry per duration, fastest first, as each run ends.
    pub speed_series: Vec<SpeedPoint>,
    /// False while the series is still going.
    pub complete: bool,
}

/// Runs `scenario` once per duration of its `speed_series` (fastest first) into
/// `options.out/duration-D s/`, with `options.out/summary.json` rewritten after every run.
pub fn run_speed_series(scenario: &Scenario, options: &RunOptions) -> Result<SpeedSeriesSummary> {
    let out = &options.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut durations = scenario.spec.speed_series.clone();
    durations.sort_by(f64::total_cmp);
    let mut series = SpeedSeriesSummary {
        scenario: scenario.spec.name.clone(),
        description: scenario.spec.description.clone(),
        speed_series: Vec::new(),
        complete: false,
    };
    let path = out.join("summary.json");
    let save = |s: &SpeedSeriesSummary| write_json_atomically(&path, s);
    save(&series)?;
    // Every retimed scenario is checked before the first run starts.
    let retimed: Vec<(f64, Scenario)> = durations
        .iter()
        .map(|&d| scenario.with_duration(d).map(|s| (d, s)))
        .collect::<Result<_, _>>()?;
    let mut failures = Vec::new();
    for (duration, retimed) in retimed {
        let folder = format!("duration-{duration}s");
        let run = run_scenario(
            &retimed,
            &RunOptions {
                out: out.join(&folder),
                ..options.clone()
            },
        );
        let point = match run {
            Ok(summary) => SpeedPoint {
                duration,
                folder,
                converged: summary.converged,
                iterations: summary.iterations,
                rms_first: summary.per_iteration.first().map(|r| r.rms),
                rms_final: summary.per_iteration.last().map(|r| r.rms),
                pd_rms: summary.pd_baseline.map(|b| b.rms),
                error: summary.runs.first().and_then(|r| r.error.clone()),
            },
            // A failed run (I/O, a panic) is recorded and the series goes on.
            Err(e) => {
                failures.push(format!("{duration} s: {e:#}"));
                SpeedPoint {
                    duration,
                    folder,
                    converged: false,
                    iterations: 0,
                    rms_first: None,
                    rms_final: None,
                    pd_rms: None,
                    error: Some(format!("run failed: {e:#}")),
                }
            }
        };
        series.speed_series.push(point);
        save(&series)?;
    }
    series.complete = true;
    save(&series)?;
    if !failures.is_empty() {
        anyhow::bail!("speed series: {}", failures.join("; "));
    }
    Ok(series)
}
