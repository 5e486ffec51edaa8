//! `softilc.Scenario`: a scenario file, run as `softilc run` runs it.

use crate::arrays::per_sample;
use crate::robot::PyRobot;
use crate::simulate::PyTwin;
use crate::{RunError, scenario_error};
use ilc::{IterationReport, Reference, TrialData};
use nalgebra::DVector;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use softilc::{Outcome, Reporter};
use softilc_experiment::{RunObserver, RunOptions, Scenario};
use softilc_files::{RunTraces, Summary};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A loaded, checked scenario file.
#[pyclass(name = "Scenario", module = "softilc", frozen)]
pub struct PyScenario {
    pub(crate) scenario: Scenario,
}

/// Reads and checks a scenario file and the robot files it names (`FileNotFoundError` if one
/// is not there, `ValueError` naming `file:line:column` for what is wrong).
#[pyfunction]
pub fn load_scenario(path: PathBuf) -> PyResult<PyScenario> {
    softilc_experiment::load_scenario(&path)
        .map(|scenario| PyScenario { scenario })
        .map_err(|e| scenario_error(&e))
}

/// One trial as a run measured it.
struct Measured {
    trial: TrialData,
    feedforward: Vec<DVector<f64>>,
}

/// Hears a run: keeps every trial in memory, prints a line per trial unless quiet, and with
/// an output folder draws the figures and page as `softilc run` does (its `Reporter`).
struct Collector {
    reporter: Option<Reporter>,
    quiet: bool,
    trials: Mutex<BTreeMap<String, Vec<Measured>>>,
}

impl RunObserver for Collector {
    fn controller_started(&self, scenario: &Scenario, controller: &str, budget: usize) {
        if let Some(r) = &self.reporter {
            r.controller_started(scenario, controller, budget);
        }
    }
    fn trial(
        &self,
        _scenario: &Scenario,
        controller: &str,
        trial: &TrialData,
        feedforward: &[DVector<f64>],
    ) {
        let mut trials = self.trials.lock().unwrap_or_else(|p| p.into_inner());
        trials
            .entry(controller.to_owned())
            .or_default()
            .push(Measured {
                trial: trial.clone(),
                feedforward: feedforward.to_vec(),
            });
    }
    fn iteration(&self, scenario: &Scenario, controller: &str, report: &IterationReport) {
        match &self.reporter {
            Some(r) => r.iteration(scenario, controller, report),
            None if !self.quiet => eprintln!(
                "{} {controller} iteration {:>2}: RMS {:.5}{}",
                scenario.spec.name,
                report.iteration,
                report.metrics.rms,
                report
                    .contraction
                    .map_or(String::new(), |s| format!("  σ̄ {s:.3}"))
            ),
            None => {}
        }
    }
    fn note(&self, line: &str) {
        match &self.reporter {
            Some(r) => r.note(line),
            None if !self.quiet => eprintln!("{line}"),
            None => {}
        }
    }
    fn controller_failed(&self, scenario: &Scenario, controller: &str, error: &str) {
        match &self.reporter {
            Some(r) => r.controller_failed(scenario, controller, error),
            // As `softilc run --quiet`: an error is said on stderr.
            None => eprintln!("{} {controller} stopped: {error}", scenario.spec.name),
        }
    }
    fn controller_finished(
        &self,
        scenario: &Scenario,
        controller: &str,
        out: &Path,
        summary: &Summary,
    ) {
        if let Some(r) = &self.reporter {
            r.controller_finished(scenario, controller, out, summary);
        }
    }
    fn run_finished(
        &self,
        scenario: &Scenario,
        out: &Path,
        summary: &Summary,
        traces: Option<&RunTraces>,
    ) {
        if let Some(r) = &self.reporter {
            r.run_finished(scenario, out, summary, traces);
        }
    }
}

/// The sampled reference as a dict of arrays `t`, `y`, `ydot`, `yddot`.
pub(crate) fn reference_dict<'py>(
    py: Python<'py>,
    reference: &Reference,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", numpy::PyArray1::from_slice(py, &reference.time))?;
    d.set_item("y", per_sample(py, &reference.y)?)?;
    d.set_item("ydot", per_sample(py, &reference.ydot)?)?;
    d.set_item("yddot", per_sample(py, &reference.yddot)?)?;
    Ok(d)
}

/// A JSON-serialisable value as Python objects (through `json.loads`, as summary.json reads).
pub(crate) fn to_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("internal: serialising: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A unique folder for a run whose files the caller did not ask for.
fn scratch_folder() -> PathBuf {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    std::env::temp_dir().join(format!(
        "softilc-python-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ))
}

#[pymethods]
impl PyScenario {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.spec.name
    }

    /// The scenario file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.scenario.path.clone()
    }

    /// The learning model's robot.
    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot::new(self.scenario.robot.clone())
    }

    /// The simulated arm the scenario's trials run on (`softilc.simulate(..., plant=twin)`).
    #[getter]
    fn twin(&self) -> PyResult<PyTwin> {
        self.scenario
            .twin()
            .map(|twin| PyTwin { twin })
            .map_err(PyValueError::new_err)
    }

    /// The controllers a run learns with: the scenario's own (`"ilc"`) and its variants.
    #[getter]
    fn controllers(&self) -> Vec<String> {
        (self.scenario.controllers().into_iter())
            .map(|c| c.name)
            .collect()
    }

    /// The output's components as `(name, unit)`, in `y`'s order.
    #[getter]
    fn outputs(&self) -> Vec<(String, String)> {
        (self.scenario.output_components().into_iter())
            .map(|c| (c.name, c.unit))
            .collect()
    }

    /// The controller input's components as `(name, unit)`, in `v`'s order.
    #[getter]
    fn inputs(&self) -> Vec<(String, String)> {
        (self.scenario.input_components().into_iter())
            .map(|c| (c.name, c.unit))
            .collect()
    }

    /// The reference sampled at the control period: a dict of arrays `t` (s), `y`, `ydot`,
    /// `yddot` (one row per sample).
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let twin = self.scenario.twin().map_err(PyValueError::new_err)?;
        reference_dict(py, &self.scenario.sampled_reference(&twin))
    }

    /// Runs the scenario on its twin as `softilc run` does: the PD baseline and every
    /// controller. With `out`, its files are written there as the command writes them
    /// (summary.json after every trial, traces, figures, index.html); without, nothing is
    /// kept on disk. Returns summary.json's content as a dict, with `traces`: per
    /// controller (and `pd`) one dict of arrays per trial (`t`, `y`, `ydot`, `q`, `qdot`,
    /// `v` the input applied, `feedforward`), and `reference`. A run that ends with an error
    /// (what `softilc run` exits 1 for) raises `RunError`, whose `summary` holds the dict;
    /// one that does not converge returns with `converged` false. A run that could not
    /// record anything (an `out` that cannot be written) raises `RunError` with `summary`
    /// `None`. A scenario's `speed_series` is not run here (`softilc run` runs it): this runs
    /// the scenario at its own duration.
    #[pyo3(signature = (out = None, quiet = true))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        out: Option<PathBuf>,
        quiet: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let scratch = out.is_none();
        let folder = out.unwrap_or_else(scratch_folder);
        let collector = Collector {
            reporter: (!scratch).then(|| Reporter::new(quiet)),
            quiet,
            trials: Mutex::new(BTreeMap::new()),
        };
        let options = RunOptions::simulated(folder.clone());
        let result =
            py.detach(|| softilc_experiment::run_scenario(&self.scenario, &options, &collector));
        if scratch {
            let _ = std::fs::remove_dir_all(&folder);
        }
        let summary = match result {
            Ok(summary) => summary,
            Err(e) => {
                // Stopped before a summary could be kept (e.g. `out` cannot be written).
                let err = RunError::new_err(format!("{e:#}"));
                err.value(py).setattr("summary", py.None())?;
                return Err(err);
            }
        };
        let dict = to_python(py, &summary)?.cast_into::<PyDict>()?;
        let traces = PyDict::new(py);
        let trials = collector
            .trials
            .into_inner()
            .unwrap_or_else(|p| p.into_inner());
        for (controller, measured) in &trials {
            let list = PyList::empty(py);
            for m in measured {
                let d = PyDict::new(py);
                let t = &m.trial;
                d.set_item("t", numpy::PyArray1::from_slice(py, &t.time))?;
                d.set_item("y", per_sample(py, &t.y)?)?;
                d.set_item("ydot", per_sample(py, &t.ydot)?)?;
                d.set_item("q", per_sample(py, &t.q)?)?;
                d.set_item("qdot", per_sample(py, &t.qdot)?)?;
                d.set_item("v", per_sample(py, &t.input)?)?;
                d.set_item("feedforward", per_sample(py, &m.feedforward)?)?;
                list.append(d)?;
            }
            traces.set_item(controller, list)?;
        }
        dict.set_item("traces", traces)?;
        if let Ok(twin) = self.scenario.twin() {
            let reference = self.scenario.sampled_reference(&twin);
            dict.set_item("reference", reference_dict(py, &reference)?)?;
        }
        if Outcome::of_run(&summary) == Outcome::Error {
            let mut reasons: Vec<String> = Vec::new();
            if let Some(e) = &summary.pd_error {
                reasons.push(format!("pd: {e}"));
            }
            for run in &summary.runs {
                if let Some(e) = &run.error {
                    reasons.push(format!("{}: {e}", run.controller));
                }
            }
            if reasons.is_empty() {
                reasons.push("the run did not complete".to_owned());
            }
            let err = RunError::new_err(format!(
                "scenario {}: {}",
                self.scenario.spec.name,
                reasons.join("; ")
            ));
            err.value(py).setattr("summary", dict)?;
            return Err(err);
        }
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, path={:?})",
            self.scenario.spec.name, self.scenario.path
        )
    }
}
