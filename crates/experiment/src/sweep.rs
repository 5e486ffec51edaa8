//! Parameter sweeps: scenario files run over a grid of overrides (the cartesian product of
//! axes) or over named cases, each cell a normal run of the scenario's own controller in its
//! own folder, cells side by side on all cores (schema in `docs/scenarios.md`, "Sweeps").

use crate::plan::{Scenario, load_scenario};
use crate::run::{RunObserver, RunOptions, panic_message, run_scenario};
use anyhow::{Context, Result};
use softilc_files::{
    AxisSummary, CellSummary, FileKind, Overrides, RobotFileError, ScenarioError, Summary,
    SweepSpec, SweepSummary, cell_spec, cell_text, describe_overrides, grid, plain, read_ron,
    write_json_atomically,
};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// The cells' indices, the expected longest first, so that no long cell starts last and leaves
/// the other cores idle (results do not depend on the order). The estimate is the trial time
/// times the iteration budget, ×3 with noise: measured, noisy learned inputs make the integrator
/// take 3–7× more steps (`robustness.ron`'s noise cells against its nominal ones).
fn longest_first(cells: &[SweepCell]) -> Vec<usize> {
    let cost = |c: &SweepCell| {
        let spec = &c.scenario_run.spec;
        let noisy = spec.plant.actuator_noise > 0.0
            || (0..c
                .scenario_run
                .robot
                .output
                .dim(c.scenario_run.robot.model.chain()))
                .any(|i| spec.plant.measurement_noise.component(i) > 0.0);
        c.scenario_run.trajectory().duration()
            * spec.stop.max_iterations as f64
            * if noisy { 3.0 } else { 1.0 }
    };
    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_by(|&a, &b| cost(&cells[b]).total_cmp(&cost(&cells[a])));
    order
}

/// One run of a sweep: a scenario with a set of overrides.
#[derive(Debug, Clone)]
pub struct SweepCell {
    /// The scenario's name (`cells/SCENARIO/`).
    pub scenario: String,
    /// The cell's name (`cells/SCENARIO/NAME/`): the case's, or `kp=10_kv=0.5` on a grid.
    pub name: String,
    /// The overrides, as written.
    pub overrides: Overrides,
    /// On a grid, the index of each axis' value; for cases, the case's index.
    pub index: Vec<usize>,
    /// The scenario with the overrides applied, checked, its controller alone.
    pub scenario_run: Scenario,
}

impl SweepCell {
    /// The cell's folder, relative to the output folder.
    pub fn folder(&self) -> PathBuf {
        Path::new("cells").join(&self.scenario).join(&self.name)
    }
}

/// A loaded, checked sweep: every cell built before any runs.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The file as written.
    pub spec: SweepSpec,
    /// Where it was.
    pub path: PathBuf,
    /// The scenarios' names, in the file's order.
    pub scenarios: Vec<String>,
    /// Every cell: scenario by scenario, then grid combinations (last axis fastest) or cases.
    pub cells: Vec<SweepCell>,
}

/// Why a sweep could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Reading or parsing the sweep file failed (with line and column).
    #[error(transparent)]
    File(#[from] RobotFileError),
    /// The file is inconsistent.
    #[error("{path}: {message}")]
    Invalid {
        /// Sweep file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A scenario it names could not be read: the cause names the scenario file (with its
    /// path from here), so the message holds it and it is not also the `source`.
    #[error("{path}: {cause}")]
    Scenario {
        /// Sweep file.
        path: PathBuf,
        /// The scenario, as written.
        scenario: String,
        /// Cause.
        cause: Box<ScenarioError>,
    },
    /// A cell's overrides do not apply, or give no valid scenario.
    #[error("{path}: cell {cell:?} of scenario {scenario} ({overrides}): {message}")]
    Cell {
        /// Sweep file.
        path: PathBuf,
        /// Scenario name.
        scenario: String,
        /// Cell name.
        cell: String,
        /// The cell's overrides, `field = value, …`.
        overrides: String,
        /// What is wrong.
        message: String,
    },
}

/// Reads a sweep file, loads its scenarios, and applies and checks every cell's overrides.
pub fn load_sweep(path: &Path) -> Result<Sweep, SweepError> {
    let spec: SweepSpec = read_ron(path, FileKind::Sweep)?;
    let invalid = |message: String| SweepError::Invalid {
        path: path.to_owned(),
        message,
    };
    if spec.scenarios.is_empty() {
        return Err(invalid(
            "scenarios must name at least one scenario file".into(),
        ));
    }
    let combinations = combinations(&spec).map_err(invalid)?;
    let scenarios = load_scenarios(&spec, path)?;
    check_case_scenarios(&spec, &scenarios).map_err(invalid)?;
    let cells = build_cells(&spec, path, &scenarios, &combinations)?;
    Ok(Sweep {
        path: path.to_owned(),
        scenarios: scenarios.into_iter().map(|(_, s)| s.spec.name).collect(),
        spec,
        cells,
    })
}

/// A cell of the sweep before a scenario is chosen: its name, overrides and index.
type Combination = (String, Overrides, Vec<usize>);

/// The grid's combinations, or the named cases.
fn combinations(spec: &SweepSpec) -> Result<Vec<Combination>, String> {
    match (&spec.axes, &spec.cases) {
        (Some(_), Some(_)) | (None, None) => {
            Err("give exactly one of axes (a grid) and cases (named cases)".into())
        }
        (Some(axes), None) => grid(axes),
        (None, Some(cases)) => {
            if cases.is_empty() {
                return Err("cases is empty".into());
            }
            let mut names: Vec<&str> = Vec::new();
            for c in cases {
                if !plain(&c.name) {
                    return Err(format!(
                        "case name {:?} must be a plain folder name (it names cells/SCENARIO/NAME/)",
                        c.name
                    ));
                }
                if names.contains(&c.name.as_str()) {
                    return Err(format!("case name {:?} is used twice", c.name));
                }
                names.push(&c.name);
            }
            Ok(cases
                .iter()
                .enumerate()
                .map(|(i, c)| (c.name.clone(), c.set.clone(), vec![i]))
                .collect())
        }
    }
}

/// The sweep's scenarios, as written and loaded; their names must differ and name folders.
fn load_scenarios(spec: &SweepSpec, path: &Path) -> Result<Vec<(String, Scenario)>, SweepError> {
    let invalid = |message: String| SweepError::Invalid {
        path: path.to_owned(),
        message,
    };
    let base = path.parent().unwrap_or(Path::new("."));
    let mut scenarios: Vec<(String, Scenario)> = Vec::new();
    for file in &spec.scenarios {
        let scenario = load_scenario(&base.join(file)).map_err(|cause| SweepError::Scenario {
            path: path.to_owned(),
            scenario: file.clone(),
            cause: Box::new(cause),
        })?;
        if let Some((other, _)) = scenarios
            .iter()
            .find(|(_, s)| s.spec.name == scenario.spec.name)
        {
            return Err(invalid(format!(
                "scenarios {other} and {file} are both named {:?} (it names cells/{}/)",
                scenario.spec.name, scenario.spec.name
            )));
        }
        if !plain(&scenario.spec.name) {
            return Err(invalid(format!(
                "scenario {file}: its name {:?} is no plain folder name",
                scenario.spec.name
            )));
        }
        scenarios.push((file.clone(), scenario));
    }
    Ok(scenarios)
}

/// Every scenario a case's `only` names is one of the sweep's.
fn check_case_scenarios(spec: &SweepSpec, scenarios: &[(String, Scenario)]) -> Result<(), String> {
    for case in spec.cases.iter().flatten() {
        if let Some(name) = case
            .only
            .iter()
            .flatten()
            .find(|n| !scenarios.iter().any(|(_, s)| &s.spec.name == *n))
        {
            return Err(format!(
                "case {:?}: only names {name:?}, which is none of the sweep's scenarios",
                case.name
            ));
        }
    }
    Ok(())
}

/// Every cell: each scenario with each combination that applies to it, built and checked.
fn build_cells(
    spec: &SweepSpec,
    path: &Path,
    scenarios: &[(String, Scenario)],
    combinations: &[Combination],
) -> Result<Vec<SweepCell>, SweepError> {
    let applies = |index: &[usize], scenario: &str| match (&spec.cases, index) {
        (Some(cases), [k]) => cases[*k]
            .only
            .as_ref()
            .is_none_or(|names| names.iter().any(|n| n == scenario)),
        _ => true,
    };
    let mut cells = Vec::new();
    for (_, scenario) in scenarios {
        for (name, overrides, index) in combinations {
            if !applies(index, &scenario.spec.name) {
                continue;
            }
            let cell_error = |message: String| SweepError::Cell {
                path: path.to_owned(),
                scenario: scenario.spec.name.clone(),
                cell: name.clone(),
                overrides: describe_overrides(overrides),
                message,
            };
            let spec = cell_spec(&scenario.spec, &spec.set, overrides).map_err(&cell_error)?;
            // `from_spec` checks the scenario, its twin included.
            let built =
                Scenario::from_spec(spec, &scenario.path).map_err(|e| cell_error(e.to_string()))?;
            cells.push(SweepCell {
                scenario: scenario.spec.name.clone(),
                name: name.clone(),
                overrides: overrides.clone(),
                index: index.clone(),
                scenario_run: built,
            });
        }
    }
    Ok(cells)
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Cells run at once (at least 1).
    pub jobs: usize,
}

impl SweepOptions {
    /// Into `out`, one cell per core.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// Whoever watches a sweep: every cell's run, each finished cell, the end.
pub trait SweepObserver: Sync {
    /// What watches one cell's run (the figures of the cell, say): one per cell, so that
    /// cells side by side share nothing through it.
    fn cell_observer(&self) -> Box<dyn RunObserver + '_>;
    /// A cell finished: `line` says which, how, and how many are done (`[3/53] …`).
    fn cell_finished(&self, _line: &str) {}
    /// Every cell finished: `summary` is complete on disk. An error (the table could not be
    /// written) fails the sweep.
    fn sweep_finished(&self, _sweep: &Sweep, _out: &Path, _summary: &SweepSummary) -> Result<()> {
        Ok(())
    }
}

/// The figures of a finished run.
fn record(cell: &mut CellSummary, summary: &Summary, scenario: &Scenario) {
    let stop = scenario.stop_rule();
    let met = |r: &softilc_files::IterationSummary| {
        stop.met_by(
            (r.rms, &r.rms_component),
            (r.final_error, &r.final_error_component),
        )
    };
    cell.converged = summary.converged();
    cell.iterations = summary.iterations();
    cell.iterations_to_tolerance = summary
        .per_iteration()
        .iter()
        .find(|r| met(r))
        .map(|r| r.iteration);
    cell.final_rms = summary.per_iteration().last().map(|r| r.rms);
    cell.final_error = summary.per_iteration().last().map(|r| r.final_error);
    cell.error = summary.runs.first().and_then(|r| r.error.clone());
}

/// Whether an error came from the file system (which aborts the sweep).
fn is_io(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<std::io::Error>())
}

fn save(out: &Path, summary: &SweepSummary) -> Result<()> {
    write_json_atomically(&out.join("summary.json"), summary)
}

/// The sweep's summary before any cell ran.
fn empty_summary(sweep: &Sweep, jobs: usize) -> SweepSummary {
    let spec = &sweep.spec;
    SweepSummary {
        sweep: spec.name.clone(),
        description: spec.description.clone(),
        file: sweep.path.display().to_string(),
        measure: spec.measure,
        set: spec.set.clone(),
        axes: (spec.axes.iter().flatten())
            .map(|a| AxisSummary {
                field: a.field.clone(),
                values: a.values.clone(),
            })
            .collect(),
        cases: spec
            .cases
            .iter()
            .flatten()
            .map(|c| c.name.clone())
            .collect(),
        scenarios: sweep.scenarios.clone(),
        cells: sweep
            .cells
            .iter()
            .map(|c| CellSummary {
                scenario: c.scenario.clone(),
                cell: c.name.clone(),
                index: c.index.clone(),
                folder: c.folder().display().to_string(),
                overrides: c.overrides.clone(),
                done: false,
                converged: false,
                iterations: 0,
                iterations_to_tolerance: None,
                final_rms: None,
                final_error: None,
                error: None,
                seconds: None,
            })
            .collect(),
        complete: false,
        jobs,
        wall_time: 0.0,
    }
}

/// What the sweep's worker threads share.
struct Workers<'a> {
    sweep: &'a Sweep,
    out: &'a Path,
    observer: &'a dyn SweepObserver,
    start: Instant,
    state: Mutex<SweepSummary>,
    /// Cells in the order they are taken (longest first).
    order: Vec<usize>,
    next: AtomicUsize,
    finished: AtomicUsize,
    stop: AtomicBool,
    /// The first error that stops the sweep (the file system's).
    failure: Mutex<Option<anyhow::Error>>,
}

impl Workers<'_> {
    fn fail(&self, e: anyhow::Error) {
        self.stop.store(true, Ordering::SeqCst);
        let mut f = self
            .failure
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if f.is_none() {
            *f = Some(e);
        }
    }

    /// Takes the next cell until none is left or the sweep stops.
    fn work(&self) {
        while !self.stop.load(Ordering::SeqCst) {
            let Some(&i) = self.order.get(self.next.fetch_add(1, Ordering::SeqCst)) else {
                break;
            };
            self.run_cell(i);
        }
    }

    /// Cell `i`'s run, recorded in the summary, which is saved.
    fn run_cell(&self, i: usize) {
        let cell = &self.sweep.cells[i];
        let began = Instant::now();
        let run_options = RunOptions::simulated(self.out.join(cell.folder()));
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run_scenario(
                &cell.scenario_run,
                &run_options,
                &*self.observer.cell_observer(),
            )
        }));
        let mut s = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let entry = &mut s.cells[i];
        entry.done = true;
        entry.seconds = Some(began.elapsed().as_secs_f64());
        match run {
            Ok(Ok(summary)) => record(entry, &summary, &cell.scenario_run),
            Ok(Err(e)) => {
                entry.error = Some(format!("run failed: {e:#}"));
                if is_io(&e) {
                    self.fail(e.context(format!("cell {}", cell.folder().display())));
                }
            }
            Err(panic) => {
                entry.error = Some(format!("the run panicked: {}", panic_message(&*panic)));
            }
        }
        let done = self.finished.fetch_add(1, Ordering::SeqCst) + 1;
        let total = self.sweep.cells.len();
        let line = format!(
            "[{done:>w$}/{total}] {} {}: {} ({:.1} s)",
            entry.scenario,
            entry.cell,
            cell_text(entry),
            entry.seconds.unwrap_or(0.0),
            w = total.to_string().len()
        );
        s.wall_time = self.start.elapsed().as_secs_f64();
        if let Err(e) = save(self.out, &s) {
            self.fail(e);
        }
        drop(s);
        self.observer.cell_finished(&line);
    }
}

/// Runs every cell of `sweep` (`options.jobs` at a time, each a normal run of its scenario's
/// controller into `options.out/cells/SCENARIO/CELL/`), rewriting `options.out/summary.json`
/// as each ends, then tells `observer` (which writes the table and heat maps,
/// `softilc-report`). A cell that fails (diverged, a trial failed, a panic) is recorded and
/// the sweep goes on; a file-system error stops it (the summary says `complete: false`).
pub fn run_sweep(
    sweep: &Sweep,
    options: &SweepOptions,
    observer: &dyn SweepObserver,
) -> Result<SweepSummary> {
    let out = &options.out;
    let cells_dir = out.join("cells");
    std::fs::create_dir_all(&cells_dir)
        .with_context(|| format!("creating {}", cells_dir.display()))?;
    let jobs = options.jobs.clamp(1, sweep.cells.len().max(1));
    let summary = empty_summary(sweep, jobs);
    save(out, &summary)?;
    let workers = Workers {
        sweep,
        out,
        observer,
        start: Instant::now(),
        state: Mutex::new(summary),
        order: longest_first(&sweep.cells),
        next: AtomicUsize::new(0),
        finished: AtomicUsize::new(0),
        stop: AtomicBool::new(false),
        failure: Mutex::new(None),
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| workers.work());
        }
    });
    let elapsed = workers.start.elapsed().as_secs_f64();
    let mut summary =
        (workers.state.into_inner()).unwrap_or_else(std::sync::PoisonError::into_inner);
    summary.wall_time = elapsed;
    let failure = (workers.failure.into_inner()).unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(e) = failure {
        // The summary says what finished; it may itself be what could not be written.
        let _ = save(out, &summary);
        return Err(e.context(format!("sweep {}", sweep.path.display())));
    }
    summary.complete = true;
    save(out, &summary)?;
    observer.sweep_finished(sweep, out, &summary)?;
    Ok(summary)
}
