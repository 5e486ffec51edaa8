//! Parameter sweeps: scenario files run over a grid of overrides (the cartesian product of
//! axes), over named cases or over samples drawn from distributions (Monte Carlo), each cell
//! a normal run of the scenario's own controller in its own folder (schema in
//! `docs/scenarios.md`, "Sweeps"). This module loads and checks a sweep; `sweep_run` runs it
//! here, `sweep_slurm` hands it to a cluster.

use crate::plan::{Scenario, load_scenario};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::Distribution as _;
use softilc_files::{
    Distribution, FieldMap, FileKind, Overrides, RobotFileError, SamplesSpec, ScenarioError,
    SweepSpec, SweepValue, cell_spec, check_samples, describe_overrides, grid, plain, read_ron,
};
use std::path::{Path, PathBuf};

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
pub type Combination = (String, Overrides, Vec<usize>);

/// The grid's combinations, the named cases, or the samples.
fn combinations(spec: &SweepSpec) -> Result<Vec<Combination>, String> {
    match (&spec.axes, &spec.cases, &spec.samples) {
        (Some(axes), None, None) => grid(axes),
        (None, None, Some(samples)) => {
            check_samples(samples)?;
            Ok(draw_samples(samples))
        }
        (None, Some(cases), None) => {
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
        _ => Err(
            "give exactly one of axes (a grid), cases (named cases) and samples (Monte Carlo)"
                .into(),
        ),
    }
}

/// Every sample's draws, `sample-K` with index `[K]`: sample `K` from its own stream, keyed by
/// the seed and `K` (ChaCha12, `StdRng`), each field drawn in the file's order; so a sample's
/// values do not depend on `n`, and one sample can be drawn alone.
pub fn draw_samples(samples: &SamplesSpec) -> Vec<Combination> {
    (0..samples.n)
        .map(|k| {
            let mut key = [0u8; 32];
            key[..8].copy_from_slice(&samples.seed.to_le_bytes());
            key[8..16].copy_from_slice(&(k as u64).to_le_bytes());
            let mut rng = StdRng::from_seed(key);
            let values = (samples.draw.0.iter())
                .map(|(field, d)| (field.clone(), SweepValue::Number(draw(d, &mut rng))))
                .collect();
            (samples.cell_name(k), FieldMap(values), vec![k])
        })
        .collect()
}

/// One value of `d` (its parameters checked by [`Distribution::check`]).
fn draw(d: &Distribution, rng: &mut StdRng) -> f64 {
    match *d {
        Distribution::Uniform(low, high) => rng.random_range(low..high),
        Distribution::Normal(mean, sd) => {
            rand_distr::Normal::new(mean, sd).map_or(mean, |normal| normal.sample(rng))
        }
        Distribution::LogUniform(low, high) => rng.random_range(low.ln()..high.ln()).exp(),
        Distribution::Integer(low, high) => rng.random_range(low as i64..=high as i64) as f64,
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
