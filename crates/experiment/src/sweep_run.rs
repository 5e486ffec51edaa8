//! Running a sweep here: its cells side by side on `jobs` threads, each a normal run of its
//! scenario's controller in its own folder; with `resume`, every cell whose folder holds a
//! finished run of the same scenario file is kept, not run again.

use crate::run::{RunObserver, RunOptions, panic_message, run_scenario};
use crate::sweep::{Sweep, SweepCell};
use crate::sweep_cells::{
    CellFiles, conclude, empty_summary, finished_with, prepare_cell, record, write_sweep_copy,
};
use anyhow::{Context, Result};
use softilc_files::{SweepSpec, SweepSummary, cell_text, write_json_atomically};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Cells run at once (at least 1).
    pub jobs: usize,
    /// Keep every cell whose folder holds a finished run of its scenario file.
    pub resume: bool,
    /// Write each cell's trial traces (`cells/…/traces/`); off, each cell keeps its
    /// `summary.json` alone.
    pub traces: bool,
}

impl SweepOptions {
    /// Into `out`, one cell per core, every cell run, no traces.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            resume: false,
            traces: false,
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
    fn sweep_finished(
        &self,
        _spec: &SweepSpec,
        _out: &Path,
        _summary: &SweepSummary,
    ) -> Result<()> {
        Ok(())
    }
}

/// The summary is rewritten at most this often while cells end (and always at the end): a
/// Monte Carlo sweep's is megabytes, and each cell's own folder already says it finished.
const SAVE_INTERVAL: Duration = Duration::from_secs(2);

/// The cells' indices, the expected longest first, so that no long cell starts last and leaves
/// the other cores idle (results do not depend on the order). The estimate is the trial time
/// times the iteration budget, ×3 with noise: measured, noisy learned inputs make the integrator
/// take 3–7× more steps (`robustness.ron`'s noise cells against its nominal ones).
fn longest_first(cells: &[SweepCell], pending: &[usize]) -> Vec<usize> {
    let cost = |c: &SweepCell| {
        let spec = &c.scenario_run.spec;
        let robot = &c.scenario_run.robot;
        let noisy = spec.plant.actuator_noise > 0.0
            || (0..robot.output.dim(robot.model.chain()))
                .any(|i| spec.plant.measurement_noise.component(i) > 0.0);
        c.scenario_run.trajectory().duration()
            * spec.stop.max_iterations as f64
            * if noisy { 3.0 } else { 1.0 }
    };
    let mut order = pending.to_vec();
    // Stable: equal costs keep the sweep's order (a Monte Carlo sweep's samples in turn).
    order.sort_by(|&a, &b| cost(&cells[b]).total_cmp(&cost(&cells[a])));
    order
}

/// Whether an error came from the file system (which aborts the sweep).
fn is_io(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<std::io::Error>())
}

fn save(out: &Path, summary: &SweepSummary) -> Result<()> {
    write_json_atomically(&out.join("summary.json"), summary)
}

/// The summary and when it was last written.
struct Shared {
    summary: SweepSummary,
    saved: Instant,
}

/// What the sweep's worker threads share.
struct Workers<'a> {
    sweep: &'a Sweep,
    out: &'a Path,
    options: &'a SweepOptions,
    observer: &'a dyn SweepObserver,
    start: Instant,
    state: Mutex<Shared>,
    /// Each cell's scenario file.
    texts: Vec<String>,
    /// Cells to run, in the order they are taken (longest first).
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

    /// Cell `i`'s run in its emptied folder, recorded in the summary.
    fn run_cell(&self, i: usize) {
        let cell = &self.sweep.cells[i];
        let began = Instant::now();
        let folder = self.out.join(cell.folder());
        if let Err(e) = prepare_cell(&folder, &self.texts[i]) {
            self.fail(e);
            return;
        }
        let run_options = RunOptions {
            traces: self.options.traces,
            ..RunOptions::simulated(folder)
        };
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
        let entry = &mut s.summary.cells[i];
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
        let total = self.order.len();
        let line = format!(
            "[{done:>w$}/{total}] {} {}: {} ({:.1} s)",
            entry.scenario,
            entry.cell,
            cell_text(entry),
            entry.seconds.unwrap_or(0.0),
            w = total.to_string().len()
        );
        if s.saved.elapsed() >= SAVE_INTERVAL {
            s.summary.wall_time = self.start.elapsed().as_secs_f64();
            if let Err(e) = save(self.out, &s.summary) {
                self.fail(e);
            }
            s.saved = Instant::now();
        }
        drop(s);
        self.observer.cell_finished(&line);
    }
}

/// Runs every cell of `sweep` (`options.jobs` at a time, each a normal run of its scenario's
/// controller into `options.out/cells/SCENARIO/CELL/`, next to the cell's own scenario file),
/// rewriting `options.out/summary.json` as cells end, then tells `observer` (which writes the
/// table, figures and page, `softilc-report`). With `options.resume` a cell whose folder holds
/// a finished run of the same scenario file is kept; any other is run afresh. A cell that fails
/// (diverged, a trial failed, a panic) is recorded and the sweep goes on; a file-system error
/// stops it (the summary says `complete: false`).
pub fn run_sweep(
    sweep: &Sweep,
    options: &SweepOptions,
    observer: &dyn SweepObserver,
) -> Result<SweepSummary> {
    let out = &options.out;
    let cells_dir = out.join("cells");
    std::fs::create_dir_all(&cells_dir)
        .with_context(|| format!("creating {}", cells_dir.display()))?;
    let files = CellFiles::write_robots(out, sweep)?;
    write_sweep_copy(out, sweep)?;
    let texts = (sweep.cells.iter())
        .map(|c| files.scenario_text(c))
        .collect::<Result<Vec<_>>>()?;
    let mut summary = empty_summary(sweep, 1);
    let mut pending = Vec::new();
    for (i, cell) in sweep.cells.iter().enumerate() {
        let kept = options
            .resume
            .then(|| finished_with(&out.join(cell.folder()), &texts[i]))
            .flatten();
        match kept {
            Some(run) => {
                record(&mut summary.cells[i], &run, &cell.scenario_run);
                summary.reused += 1;
            }
            None => pending.push(i),
        }
    }
    let jobs = options.jobs.clamp(1, pending.len().max(1));
    summary.jobs = jobs;
    save(out, &summary)?;
    let workers = Workers {
        sweep,
        out,
        options,
        observer,
        start: Instant::now(),
        state: Mutex::new(Shared {
            summary,
            saved: Instant::now(),
        }),
        texts,
        order: longest_first(&sweep.cells, &pending),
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
    let mut summary = (workers.state.into_inner())
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .summary;
    summary.wall_time = elapsed;
    let failure = (workers.failure.into_inner()).unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(e) = failure {
        // The summary says what finished; it may itself be what could not be written.
        let _ = save(out, &summary);
        return Err(e.context(format!("sweep {}", sweep.path.display())));
    }
    conclude(&mut summary);
    save(out, &summary)?;
    observer.sweep_finished(&sweep.spec, out, &summary)?;
    Ok(summary)
}
