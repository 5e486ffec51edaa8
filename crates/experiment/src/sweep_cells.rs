//! A sweep's output folder, the same whether the cells ran here or on a cluster:
//! `summary.json`, `sweep.ron` (the sweep file, for `collect`'s table), `robots/` (the robot
//! files the cells use), and per cell
//! `cells/SCENARIO/CELL/` holding the cell's own scenario file (`scenario.ron`, which
//! `softilc run` takes as it is) and its run's `summary.json`. A cell counts as finished only
//! when that summary says `complete` and the scenario file is the cell's: that is what
//! `--resume` keeps and `collect` merges.

use crate::plan::{Scenario, load_scenario};
use crate::sweep::{Sweep, SweepCell};
use anyhow::{Context, Result};
use softilc_files::{
    AxisSummary, CellSummary, Summary, SweepSummary, describe_overrides, monte_carlo,
    scenario_text, write_atomically,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A cell's own scenario file, in its folder.
pub const CELL_SCENARIO: &str = "scenario.ron";

/// The robot files of a sweep's cells, copied into `out/robots/` as `STEM-CRC.ron` (the
/// CRC-32 of the content): a robot edited between two runs is a new name, so every cell's
/// scenario text changes with it and `--resume` runs the cell again.
#[derive(Debug, Clone, Default)]
pub struct CellFiles {
    /// A robot file as a scenario names it (resolved) → its name in `robots/`.
    robots: HashMap<PathBuf, String>,
}

impl CellFiles {
    /// Copies every robot file the cells name into `out/robots/`.
    pub fn write_robots(out: &Path, sweep: &Sweep) -> Result<CellFiles> {
        let dir = out.join("robots");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut files = CellFiles::default();
        for cell in &sweep.cells {
            for source in robot_files(&cell.scenario_run) {
                if files.robots.contains_key(&source) {
                    continue;
                }
                let bytes = std::fs::read(&source)
                    .with_context(|| format!("reading {}", source.display()))?;
                let stem = source
                    .file_stem()
                    .map_or("robot".into(), |s| s.to_string_lossy());
                let name = format!("{stem}-{:08x}.ron", crc32fast::hash(&bytes));
                let path = dir.join(&name);
                if std::fs::read(&path).ok().as_deref() != Some(&bytes[..]) {
                    write_atomically(&path, &bytes)?;
                }
                files.robots.insert(source, name);
            }
        }
        Ok(files)
    }

    /// The cell's scenario as its own file's text, its robots in `robots/`.
    pub fn scenario_text(&self, cell: &SweepCell) -> Result<String> {
        let scenario = &cell.scenario_run;
        let mut spec = scenario.spec.clone();
        let moved = |file: &str| -> Result<String> {
            let source = resolve(scenario, file);
            let name = self
                .robots
                .get(&source)
                .with_context(|| format!("{} was not copied", source.display()))?;
            // From cells/SCENARIO/CELL/ to robots/.
            Ok(format!("../../../robots/{name}"))
        };
        spec.robot = moved(&scenario.spec.robot)?;
        if let Some(plant) = &scenario.spec.plant.robot {
            spec.plant.robot = Some(moved(plant)?);
        }
        let text = scenario_text(&spec).map_err(anyhow::Error::msg)?;
        // A line saying what the file is, after the RON attributes (which must come first).
        // One line: a value with a line break (a gain written over lines) would end it.
        let overrides: String = describe_overrides(&cell.overrides)
            .chars()
            .map(|c| if c.is_control() { ' ' } else { c })
            .collect();
        let note = format!(
            "// Cell {} of a sweep: scenario {} with {overrides}; `softilc run` runs it alone.\n",
            cell.name, cell.scenario,
        );
        Ok(match text.find("Scenario(") {
            Some(at) => format!("{}{note}{}", &text[..at], &text[at..]),
            None => text,
        })
    }
}

/// A robot file a scenario names, as a path from here.
fn resolve(scenario: &Scenario, file: &str) -> PathBuf {
    scenario.path.parent().unwrap_or(Path::new(".")).join(file)
}

/// The robot files `scenario` names: its robot and its plant's.
fn robot_files(scenario: &Scenario) -> Vec<PathBuf> {
    std::iter::once(&scenario.spec.robot)
        .chain(scenario.spec.plant.robot.as_ref())
        .map(|f| resolve(scenario, f))
        .collect()
}

/// Copies the sweep file into `out/sweep.ron`: what `collect` draws the table from.
pub fn write_sweep_copy(out: &Path, sweep: &Sweep) -> Result<()> {
    let text =
        std::fs::read(&sweep.path).with_context(|| format!("reading {}", sweep.path.display()))?;
    write_atomically(&out.join("sweep.ron"), &text)
}

/// Empties the cell's folder (what a killed run left) and writes its scenario file.
pub fn prepare_cell(folder: &Path, text: &str) -> Result<()> {
    if folder.exists() {
        std::fs::remove_dir_all(folder)
            .with_context(|| format!("clearing {}", folder.display()))?;
    }
    std::fs::create_dir_all(folder).with_context(|| format!("creating {}", folder.display()))?;
    write_atomically(&folder.join(CELL_SCENARIO), text.as_bytes())
}

/// The run in `folder`, if it finished: its `summary.json` reads and says `complete`. A run
/// killed half-way has none, or one that is not complete (each trial rewrites it whole).
pub fn finished_run(folder: &Path) -> Option<Summary> {
    let bytes = std::fs::read(folder.join("summary.json")).ok()?;
    let summary: Summary = serde_json::from_slice(&bytes).ok()?;
    summary.complete.then_some(summary)
}

/// The run in `folder` if it finished with `text` as its scenario file.
pub fn finished_with(folder: &Path, text: &str) -> Option<Summary> {
    let written = std::fs::read(folder.join(CELL_SCENARIO)).ok()?;
    (written == text.as_bytes())
        .then(|| finished_run(folder))
        .flatten()
}

/// The cell's scenario as its own file gives it (what `collect` measures a cluster's run by).
pub fn load_cell_scenario(folder: &Path) -> Result<Scenario> {
    let path = folder.join(CELL_SCENARIO);
    load_scenario(&path).with_context(|| format!("reading cell scenario {}", path.display()))
}

/// The cell's line in the sweep's summary from its finished run.
pub fn record(cell: &mut CellSummary, summary: &Summary, scenario: &Scenario) {
    let stop = scenario.stop_rule();
    let met = |r: &softilc_files::IterationSummary| {
        stop.met_by(
            (r.rms, &r.rms_component),
            (r.final_error, &r.final_error_component),
        )
    };
    cell.done = true;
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

/// The sweep's summary before any cell ran.
pub fn empty_summary(sweep: &Sweep, jobs: usize) -> SweepSummary {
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
        samples: spec.samples.clone(),
        monte_carlo: Vec::new(),
        scenarios: sweep.scenarios.clone(),
        cells: sweep
            .cells
            .iter()
            .map(|c| {
                CellSummary::not_run(
                    c.scenario.clone(),
                    c.name.clone(),
                    c.index.clone(),
                    c.folder().display().to_string(),
                    c.overrides.clone(),
                )
            })
            .collect(),
        complete: false,
        jobs,
        wall_time: 0.0,
        reused: 0,
    }
}

/// Every cell ended: `complete`, and a Monte Carlo sweep's result per scenario.
pub fn conclude(summary: &mut SweepSummary) {
    summary.complete = summary.cells.iter().all(|c| c.done);
    if summary.samples.is_some() {
        summary.monte_carlo = monte_carlo(&summary.scenarios, &summary.cells);
    }
}
