//! `softilc.simulate` and `softilc.Twin`: one trial on the twin, from NumPy inputs.

use crate::SimulationError;
use crate::arrays::{ArrayArg, per_sample, rows_of, vector_of};
use crate::robot::PyRobot;
use numpy::PyUntypedArrayMethods;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::{InputMap, Integrator, PlantDifferences, SimSettings, Twin};
use softilc_files::coordinate_names;

/// A scenario's simulated arm (`Scenario.twin`): the true plant (which may be another robot
/// than the learning model), how the controller input reaches its tendons, its payloads,
/// hits, noise and integrator. `softilc.simulate(..., plant=twin)` runs its trials.
#[pyclass(name = "Twin", module = "softilc", frozen)]
pub struct PyTwin {
    pub(crate) twin: Twin,
}

#[pymethods]
impl PyTwin {
    /// Number of the plant's own coordinates (the state `q0` is given in).
    #[getter]
    fn dof(&self) -> usize {
        self.twin.model.dof()
    }

    /// Number of controller inputs per sample (`τx, τy, fz` through tendons; the actuator
    /// inputs of direct actuation).
    #[getter]
    fn controls(&self) -> usize {
        self.twin.controls()
    }

    /// Number of actuator inputs (tendons).
    #[getter]
    fn actuators(&self) -> usize {
        self.twin.model.inputs()
    }

    /// The control period (s): `t` must be sampled at it.
    #[getter]
    fn sample_period(&self) -> f64 {
        self.twin.settings.sample_period
    }

    /// The plant's rest start `q0` (its coordinates, `initial_q` plus `plant.initial_error`).
    #[getter]
    fn initial_q(&self) -> Vec<f64> {
        self.twin.rest_start()
    }

    fn __repr__(&self) -> String {
        format!(
            "Twin(dof={}, controls={}, sample_period={})",
            self.twin.model.dof(),
            self.twin.controls(),
            self.twin.settings.sample_period
        )
    }
}

/// The integrator `method` names (`None`: `default`'s method), with the tolerances given,
/// else `default`'s when it is the same method, else the method's defaults.
fn integrator(
    method: Option<&str>,
    rtol: Option<f64>,
    atol: Option<f64>,
    dt: Option<f64>,
    default: Integrator,
) -> PyResult<Integrator> {
    let method = method.unwrap_or(match default {
        Integrator::Esdirk34 { .. } => "esdirk34",
        Integrator::Bdf { .. } => "bdf",
        Integrator::Rk4 { .. } => "rk4",
    });
    let (default_rtol, default_atol) = match (method, default) {
        ("esdirk34", Integrator::Esdirk34 { rtol, atol }) => (rtol, atol),
        ("bdf", Integrator::Bdf { rtol, atol }) => (rtol, atol),
        ("bdf", _) => (1e-6, 1e-8),
        _ => (1e-4, 1e-6),
    };
    let (rtol, atol) = (rtol.unwrap_or(default_rtol), atol.unwrap_or(default_atol));
    for (name, value) in [("rtol", rtol), ("atol", atol)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(PyValueError::new_err(format!(
                "{name} = {value}: a tolerance must be positive"
            )));
        }
    }
    match method {
        "esdirk34" => Ok(Integrator::Esdirk34 { rtol, atol }),
        "bdf" => Ok(Integrator::Bdf { rtol, atol }),
        "rk4" => {
            let dt = match (dt, default) {
                (Some(dt), _) => dt,
                (None, Integrator::Rk4 { dt }) => dt,
                (None, _) => 1e-4,
            };
            if !(dt.is_finite() && dt > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "dt = {dt}: the RK4 step must be positive"
                )));
            }
            Ok(Integrator::Rk4 { dt })
        }
        other => Err(PyValueError::new_err(format!(
            "method {other:?}: expected \"esdirk34\", \"bdf\" or \"rk4\""
        ))),
    }
}

/// The sample period of `t` (`t[0] = 0`, equally spaced), or which sample is off.
fn sample_period(t: &[f64]) -> PyResult<f64> {
    if t.len() < 2 {
        return Err(PyValueError::new_err(format!(
            "t has {} samples: a trial needs at least 2",
            t.len()
        )));
    }
    if t[0] != 0.0 {
        return Err(PyValueError::new_err(format!(
            "t[0] = {}: a trial's samples start at t = 0",
            t[0]
        )));
    }
    let dt = t[1];
    if dt <= 0.0 {
        return Err(PyValueError::new_err(format!(
            "t[1] = {dt}: the samples must increase"
        )));
    }
    for (k, &tk) in t.iter().enumerate() {
        if (tk - k as f64 * dt).abs() > 1e-9 * dt.max(1.0) * (k as f64).max(1.0) {
            return Err(PyValueError::new_err(format!(
                "t[{k}] = {tk}, but the samples are {dt} s apart from 0 (expected {}): the twin samples at one period",
                k as f64 * dt
            )));
        }
    }
    Ok(dt)
}

/// One trial on the twin, as the learning runs one: the controller input `u` sampled at `t`
/// (piecewise linear between samples), the robot started from `(q0, qdot0)`.
///
/// Without `plant`, the twin is `robot` alone: `u` has its `m` actuator inputs per sample
/// (tensions in N, unlimited), `y` its file's output, and the integrator is ESDIRK3(4) at
/// `rtol = 1e-4`, `atol = 1e-6` unless `method`, `rtol`, `atol` say otherwise. With `plant`
/// (a scenario's `Twin`), the trial is that twin's trial `iteration` (its hits and noise are
/// those of that iteration, its integrator the default), `u` is the controller input (`τx, τy,
/// fz` through the tendons and their limits), `q0`, `qdot0` are in the plant's coordinates
/// (default: its rest start) and `q`, `y` are reported in the coordinates of the plant's
/// learning model, which `robot` must be (only its coordinate count is checked).
///
/// Returns a dict of arrays, one row per sample: `t`, `q`, `qdot`, `y`, `ydot`,
/// `tensions` (the actuator inputs applied), `v` (the controller input commanded),
/// `plant_q`, `plant_qdot`, `saturated` (bool), `shortfall`; and `steps`.
#[pyfunction]
#[pyo3(signature = (robot, t, u, q0 = None, qdot0 = None, plant = None, method = None, rtol = None, atol = None, dt = None, iteration = 0))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    t: ArrayArg<'py>,
    u: ArrayArg<'py>,
    q0: Option<ArrayArg<'py>>,
    qdot0: Option<ArrayArg<'py>>,
    plant: Option<&PyTwin>,
    method: Option<&str>,
    rtol: Option<f64>,
    atol: Option<f64>,
    dt: Option<f64>,
    iteration: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let model = &robot.robot.model;
    if t.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "t has shape {:?}, expected (samples,)",
            t.shape()
        )));
    }
    let samples = t.shape()[0];
    let time = vector_of("t", &t, samples, || "sample times in s".to_owned())?;
    let period = sample_period(&time)?;
    let mut twin = match plant {
        Some(p) => {
            let twin = p.twin.clone();
            let model_dof = twin
                .view
                .as_ref()
                .map_or(twin.model.dof(), |v| v.chain.dof());
            if model_dof != model.dof() {
                return Err(PyValueError::new_err(format!(
                    "robot {} has {} coordinates, but the plant's learning model has {model_dof}: pass the scenario's robot",
                    robot.robot.name,
                    model.dof()
                )));
            }
            let expected = twin.settings.sample_period;
            if (period - expected).abs() > 1e-9 * expected {
                return Err(PyValueError::new_err(format!(
                    "t is sampled every {period} s, the plant's control period is {expected} s"
                )));
            }
            twin
        }
        None => Twin {
            model: model.clone(),
            output: robot.robot.output.clone(),
            view: None,
            inputs: InputMap::Direct,
            differences: PlantDifferences::default(),
            settings: SimSettings {
                sample_period: period,
                ..SimSettings::default()
            },
            initial_q: Vec::new(),
        },
    };
    twin.settings.integrator = integrator(method, rtol, atol, dt, twin.settings.integrator)?;
    let n = twin.model.dof();
    let names = || {
        format!(
            "the plant's coordinates: {}",
            coordinate_names(&twin.model).join(", ")
        )
    };
    let q0 = match (&q0, plant) {
        (Some(q0), _) => vector_of("q0", q0, n, names)?,
        (None, Some(p)) => p.initial_q(),
        (None, None) => {
            return Err(PyValueError::new_err(format!(
                "q0 is needed: the robot {} alone has no start ({})",
                robot.robot.name,
                names()
            )));
        }
    };
    let qdot0 = match &qdot0 {
        Some(v) => vector_of("qdot0", v, n, names)?,
        None => vec![0.0; n],
    };
    let controls = twin.controls();
    let feedforward = rows_of("u", &u, Some(samples), controls, || match plant {
        Some(_) => format!("{controls} controller inputs per sample of t"),
        None => format!("{controls} actuator inputs per sample of t"),
    })?;
    let record = py
        .detach(|| twin.run_trial_from(iteration, (&q0, &qdot0), &feedforward, None))
        .map_err(|e| SimulationError::new_err(e.to_string()))?;
    let out = PyDict::new(py);
    out.set_item("t", numpy::PyArray1::from_slice(py, &record.time))?;
    out.set_item("q", per_sample(py, &record.q)?)?;
    out.set_item("qdot", per_sample(py, &record.qdot)?)?;
    out.set_item("y", per_sample(py, &record.y)?)?;
    out.set_item("ydot", per_sample(py, &record.ydot)?)?;
    out.set_item("tensions", per_sample(py, &record.u)?)?;
    out.set_item("v", per_sample(py, &record.v)?)?;
    out.set_item("plant_q", per_sample(py, &record.plant_q)?)?;
    out.set_item("plant_qdot", per_sample(py, &record.plant_qdot)?)?;
    out.set_item(
        "saturated",
        numpy::PyArray1::from_slice(py, &record.saturated),
    )?;
    out.set_item("shortfall", per_sample(py, &record.shortfall)?)?;
    out.set_item("steps", record.stats.steps)?;
    Ok(out)
}
