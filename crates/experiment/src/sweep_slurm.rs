//! A sweep past one machine: `emit_slurm` writes the sweep's folder as a local run would start
//! it (every cell's own scenario file, the robots, `summary.json` with no cell done) and one
//! SLURM job-array script that runs `softilc run` on each cell; `collect` merges the finished
//! cells into the same `summary.json` a local sweep writes.

use crate::sweep::Sweep;
use crate::sweep_cells::{
    CellFiles, conclude, empty_summary, finished_run, finished_with, load_cell_scenario,
    prepare_cell, record, write_sweep_copy,
};
use anyhow::{Context, Result, bail};
use softilc_files::{
    FileKind, SweepSpec, SweepSummary, read_ron, write_atomically, write_json_atomically,
};
use std::path::{Path, PathBuf};

/// SLURM's default `MaxArraySize` is 1001 (indices 0 … 1000): without `cells_per_task`, a
/// sweep of more cells runs several per array task, so that it fits.
pub const MAX_ARRAY_TASKS: usize = 1000;

/// The job-array script's name in the sweep's folder.
pub const SLURM_SCRIPT: &str = "sweep.sbatch";

/// The array's shape, for `collect` to name the tasks to resubmit.
const ARRAY_FILE: &str = "array.json";

#[derive(serde::Serialize, serde::Deserialize)]
struct ArrayShape {
    cells_per_task: usize,
}

/// How to hand a sweep to SLURM.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// The sweep's folder (created); cluster nodes must see it at the same path.
    pub dir: PathBuf,
    /// The `softilc` the nodes run (this one by default; `$SOFTILC` overrides it at run time).
    pub softilc: PathBuf,
    /// Cells per array task (default: enough for at most [`MAX_ARRAY_TASKS`] tasks).
    pub cells_per_task: Option<usize>,
    /// Each cell keeps its trial traces.
    pub traces: bool,
    /// Each cell draws its figures and page.
    pub figures: bool,
}

/// What [`emit_slurm`] wrote.
#[derive(Debug, Clone)]
pub struct Emitted {
    /// The sweep's folder, absolute.
    pub dir: PathBuf,
    /// The job-array script.
    pub script: PathBuf,
    /// Cells.
    pub cells: usize,
    /// Array tasks (`--array=0-(tasks-1)`).
    pub tasks: usize,
    /// Cells per task.
    pub cells_per_task: usize,
}

/// Writes `options.dir` for a SLURM job array: per cell `cells/SCENARIO/CELL/scenario.ron`,
/// the robots, `summary.json` (no cell done), a copy of the sweep file (`sweep.ron`, for
/// `collect`'s table), `cells.txt` (cell `i`'s folder on line `i + 1`) and `sweep.sbatch`, whose
/// task `t` runs cells `t·k … t·k + k − 1` one after another. A cell whose folder already
/// holds a finished run of the same scenario file (an earlier emit, a local sweep) keeps it.
pub fn emit_slurm(sweep: &Sweep, options: &SlurmOptions) -> Result<Emitted> {
    let dir = std::path::absolute(&options.dir)
        .with_context(|| format!("resolving {}", options.dir.display()))?;
    // `#SBATCH --output=…` cannot quote a path: sbatch splits it at white space and reads `%`.
    let text = dir.to_string_lossy();
    if text
        .chars()
        .any(|c| c.is_whitespace() || c.is_control() || "%\"'\\".contains(c))
    {
        bail!(
            "{}: the sweep folder's path goes into the job script's #SBATCH lines, which cannot quote it: choose one without spaces, %, quotes or backslashes",
            dir.display()
        );
    }
    let n = sweep.cells.len();
    let per_task = match options.cells_per_task {
        Some(0) => bail!("cells per task must be at least 1"),
        Some(k) => k,
        None => n.div_ceil(MAX_ARRAY_TASKS).max(1),
    };
    let tasks = n.div_ceil(per_task).max(1);
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("creating {}", dir.join("logs").display()))?;
    let files = CellFiles::write_robots(&dir, sweep)?;
    let mut list = String::new();
    for cell in &sweep.cells {
        let folder = dir.join(cell.folder());
        let text = files.scenario_text(cell)?;
        if finished_with(&folder, &text).is_none() {
            prepare_cell(&folder, &text)?;
        }
        list.push_str(&format!("{}\n", cell.folder().display()));
    }
    write_atomically(&dir.join("cells.txt"), list.as_bytes())?;
    write_sweep_copy(&dir, sweep)?;
    write_json_atomically(&dir.join("summary.json"), &empty_summary(sweep, tasks))?;
    write_json_atomically(
        &dir.join(ARRAY_FILE),
        &ArrayShape {
            cells_per_task: per_task,
        },
    )?;
    let script = dir.join(SLURM_SCRIPT);
    write_atomically(
        &script,
        job_script(sweep, &dir, options, tasks, per_task)?.as_bytes(),
    )?;
    Ok(Emitted {
        dir,
        script,
        cells: n,
        tasks,
        cells_per_task: per_task,
    })
}

/// A path inside single quotes in the script.
fn quoted(path: &Path) -> Result<String> {
    let text = path
        .to_str()
        .with_context(|| format!("{} is not UTF-8", path.display()))?;
    Ok(format!("'{}'", text.replace('\'', r"'\''")))
}

fn job_script(
    sweep: &Sweep,
    dir: &Path,
    options: &SlurmOptions,
    tasks: usize,
    per_task: usize,
) -> Result<String> {
    let softilc = std::path::absolute(&options.softilc)
        .with_context(|| format!("resolving {}", options.softilc.display()))?;
    let mut flags = String::from("--quiet");
    if !options.figures {
        flags.push_str(" --no-figures");
    }
    if !options.traces {
        flags.push_str(" --no-traces");
    }
    let name: String = (sweep.spec.name.chars())
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    Ok(format!(
        r#"#!/usr/bin/env bash
# The {cells} cells of sweep {sweep_name:?} as a SLURM job array, {per_task} cell(s) per task.
# Written by `softilc sweep {file:?} --emit slurm`. Submit it, then merge what finished:
#   sbatch {script}
#   softilc sweep collect {dir_text}
#SBATCH --job-name=softilc-{name}
#SBATCH --array=0-{last}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output={dir_text}/logs/%A_%a.out
set -euo pipefail
softilc=${{SOFTILC:-{softilc}}}
dir={dir}
first=$((SLURM_ARRAY_TASK_ID * {per_task}))
status=0
for ((i = first; i < first + {per_task} && i < {cells}; i++)); do
  folder="$dir/$(sed -n "$((i + 1))p" "$dir/cells.txt")"
  # A run that ended, converged or not (exit 3), diverged or stopped (exit 1 with its
  # summary complete), is a result; a failure is a run that left no complete summary.
  "$softilc" run "$folder/scenario.ron" --out "$folder" {flags} || {{
    code=$?
    if [ "$code" -ne 3 ] && ! grep -qs '^  "complete": true' "$folder/summary.json"; then
      echo "cell $i ($folder): softilc run exited $code and left no finished run" >&2
      status=1
    fi
  }}
done
exit "$status"
"#,
        cells = sweep.cells.len(),
        sweep_name = sweep.spec.name,
        file = sweep.path,
        script = dir.join(SLURM_SCRIPT).display(),
        dir_text = dir.display(),
        last = tasks - 1,
        softilc = quoted(&softilc)?,
        dir = quoted(dir)?,
    ))
}

/// What [`collect`] found.
#[derive(Debug, Clone)]
pub struct Collected {
    /// The sweep file as emitted (`sweep.ron`).
    pub spec: SweepSpec,
    /// The merged summary (also written to `summary.json`): `complete` when every cell
    /// finished.
    pub summary: SweepSummary,
    /// The array tasks whose cells did not all finish (to resubmit with `sbatch --array=…`);
    /// empty for a local sweep's folder.
    pub unfinished_tasks: Vec<usize>,
}

/// Merges the finished cells of the sweep folder `dir` (written by [`emit_slurm`], or by a
/// local sweep) into its `summary.json`: each cell from its own run's `summary.json` and its
/// scenario file, as a local sweep records it. A cell with no finished run is left not done.
pub fn collect(dir: &Path) -> Result<Collected> {
    let path = dir.join("summary.json");
    let bytes = std::fs::read(&path).with_context(|| {
        format!(
            "reading {} (a folder written by `softilc sweep FILE --emit slurm DIR`)",
            path.display()
        )
    })?;
    let mut summary: SweepSummary = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not a sweep's summary", path.display()))?;
    let spec: SweepSpec = read_ron(&dir.join("sweep.ron"), FileKind::Sweep)?;
    // Without the array's shape (a local sweep's folder), no task to name.
    let per_task = std::fs::read(dir.join(ARRAY_FILE))
        .ok()
        .and_then(|b| serde_json::from_slice::<ArrayShape>(&b).ok())
        .map(|a| a.cells_per_task);
    let mut unfinished_tasks = Vec::new();
    summary.reused = 0;
    for (i, cell) in summary.cells.iter_mut().enumerate() {
        let folder = dir.join(&cell.folder);
        *cell = cell.cleared();
        match finished_run(&folder) {
            Some(run) => {
                record(cell, &run, &load_cell_scenario(&folder)?);
                summary.reused += 1;
            }
            None => {
                if let Some(task) = per_task.map(|k| i / k.max(1))
                    && unfinished_tasks.last() != Some(&task)
                {
                    unfinished_tasks.push(task);
                }
            }
        }
    }
    summary.wall_time = 0.0;
    conclude(&mut summary);
    write_json_atomically(&path, &summary)?;
    Ok(Collected {
        spec,
        summary,
        unfinished_tasks,
    })
}
