//! `softilc.Learner`: Algorithm 1 with the caller's plant, one trial at a time.

use crate::arrays::{ArrayArg, matrix, per_sample, rows_of, vector_of};
use crate::scenario::{PyScenario, reference_dict, to_python};
use crate::{LearningError, scenario_error};
use ilc::{Session, Shortfall, TrialData};
use kinematics::OutputMap;
use nalgebra::DVector;
use numpy::PyUntypedArrayMethods;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sim::InputMap;
use softilc_experiment::{InitialInput, Target, summary_of};
use softilc_files::coordinate_names;

/// One vector per sample.
type Samples = Vec<DVector<f64>>;

/// Newton tolerance on `h(q) = y` when `q` is recovered from the output (output units).
const INVERSE_TOLERANCE: f64 = 1e-12;

/// The learning controller of a scenario, stepped by the caller's own plant.
#[pyclass(name = "Learner", module = "softilc")]
pub struct PyLearner {
    session: Session<'static>,
    controller: String,
    /// How the controller input reaches the tendons (the scenario's): the saturation of a
    /// trial's input, and `tensions`.
    inputs: InputMap,
    /// The learning model's initial configuration: where `q` is recovered from `y` first.
    start: Vec<f64>,
}

impl PyLearner {
    fn dims(&self) -> (usize, usize, usize, usize) {
        let learner = self.session.learner();
        let model = &learner.model;
        (
            learner.reference.len(),
            model.output.dim(model.model.chain()),
            model.model.dof(),
            model.controls(),
        )
    }

    /// `q` and `q̇` from `y` and `ẏ` where the output determines the configuration (`p = n`):
    /// `y` itself for `y = q`, else `h(q) = y` by Newton from the previous sample's `q` and
    /// `q̇ = (∂h/∂q)⁻¹ ẏ`.
    fn configurations(
        &self,
        y: &[DVector<f64>],
        ydot: &[DVector<f64>],
    ) -> PyResult<(Samples, Samples)> {
        let model = &self.session.learner().model;
        let chain = model.model.chain();
        let (_, p, n, _) = self.dims();
        if p != n {
            return Err(PyValueError::new_err(format!(
                "q and qdot are needed: the output's {p} components do not determine the robot's {n} coordinates ({})",
                coordinate_names(&model.model).join(", ")
            )));
        }
        if matches!(model.output, OutputMap::Identity) {
            return Ok((y.to_vec(), ydot.to_vec()));
        }
        let mut near = self.start.clone();
        let (mut qs, mut qdots) = (Vec::with_capacity(y.len()), Vec::with_capacity(y.len()));
        for (k, (yk, ydk)) in y.iter().zip(ydot).enumerate() {
            let q = model
                .output
                .inverse(chain, yk, &near, INVERSE_TOLERANCE)
                .map_err(|e| {
                    PyValueError::new_err(format!(
                        "y[{k}]: no configuration gives this output ({e}); pass q and qdot"
                    ))
                })?;
            let jacobian = model.output.jacobian(chain, &q);
            let qdot = jacobian.lu().solve(ydk).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "y[{k}]: the output's Jacobian is singular there; pass q and qdot"
                ))
            })?;
            near.clone_from(&q);
            qs.push(DVector::from_vec(q));
            qdots.push(qdot);
        }
        Ok((qs, qdots))
    }
}

#[pymethods]
impl PyLearner {
    /// The learner of `controller` (`"ilc"`, the scenario's own, or a variant's name) on
    /// `scenario`'s learning model, reference, law and stop rule, starting from its initial
    /// guess or from `initial_input` (`(samples, inputs)`). `target="rig"` learns for a
    /// plant that holds each sample's input over the period (a motor command loop), the
    /// default `"twin"` for one that interpolates between samples (`softilc.simulate`).
    #[new]
    #[pyo3(signature = (scenario, controller = "ilc", initial_input = None, target = "twin"))]
    fn new(
        scenario: &PyScenario,
        controller: &str,
        initial_input: Option<ArrayArg<'_>>,
        target: &str,
    ) -> PyResult<Self> {
        let scenario = &scenario.scenario;
        let target = match target {
            "twin" => Target::Twin,
            "rig" => Target::Rig,
            other => {
                return Err(PyValueError::new_err(format!(
                    "target {other:?}: expected \"twin\" or \"rig\""
                )));
            }
        };
        let plan = scenario.plan(target).map_err(|e| scenario_error(&e))?;
        let names: Vec<&str> = plan.controllers.iter().map(|c| c.name.as_str()).collect();
        let index = names.iter().position(|n| *n == controller).ok_or_else(|| {
            PyValueError::new_err(format!(
                "scenario {} has no controller {controller:?}: it has {}",
                scenario.spec.name,
                names.join(", ")
            ))
        })?;
        let setup = &plan.controllers[index];
        let (samples, controls) = (plan.reference.len(), plan.model.controls());
        let u0 = match (&initial_input, &plan.first_inputs[index]) {
            (Some(u), _) => rows_of("initial_input", u, Some(samples), controls, || {
                format!("{controls} inputs per reference sample")
            })?,
            (None, Some(u0)) => u0.clone(),
            (None, None) => {
                debug_assert_eq!(setup.initial_guess, InitialInput::Baseline);
                return Err(PyValueError::new_err(format!(
                    "controller {controller} starts from the PD baseline's trial (initial_guess: Baseline): pass initial_input, e.g. the input your own PD trial applied"
                )));
            }
        };
        let learner = plan.learner(scenario, index);
        Ok(Self {
            session: learner.into_session(u0),
            controller: controller.to_owned(),
            inputs: plan.twin.inputs.clone(),
            start: plan.start,
        })
    }

    /// The first trial's input, `(samples, inputs)`: the controller inputs (`τx, τy, fz`
    /// through tendons) at the reference's sample times.
    fn first_input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if self.session.iteration() > 0 {
            return Err(LearningError::new_err(format!(
                "{} trials were measured already: the next trial's input is `input`",
                self.session.iteration()
            )));
        }
        per_sample(py, self.session.input())
    }

    /// The input of the next trial (of the last one, once the learning stopped).
    #[getter]
    fn input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        per_sample(py, self.session.input())
    }

    /// Hands back what the trial of the current input measured, at the reference's sample
    /// times `t`: the outputs `y` and their rates `ydot` `(samples, outputs)`, and the
    /// configurations `q`, `qdot` `(samples, dof)` (recovered from `y` when the output
    /// determines them). Returns the next trial's input, or `None` once the learning stopped
    /// (`converged`, or `max_iterations` spent).
    #[pyo3(signature = (t, y, ydot, q = None, qdot = None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        t: ArrayArg<'py>,
        y: ArrayArg<'py>,
        ydot: ArrayArg<'py>,
        q: Option<ArrayArg<'py>>,
        qdot: Option<ArrayArg<'py>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        if self.session.is_done() {
            return Err(LearningError::new_err(format!(
                "the learning has stopped after {} trials (converged: {}): no trial is due",
                self.session.iteration(),
                self.session.converged()
            )));
        }
        let (samples, p, n, _) = self.dims();
        let reference_time = self.session.learner().reference.time.clone();
        if t.ndim() != 1 || t.shape()[0] != samples {
            return Err(PyValueError::new_err(format!(
                "t has shape {:?}, expected ({samples},): the reference's samples",
                t.shape()
            )));
        }
        let time = vector_of("t", &t, samples, || "sample times in s".to_owned())?;
        if let Some(k) = (0..samples).find(|&k| (time[k] - reference_time[k]).abs() > 1e-9) {
            return Err(PyValueError::new_err(format!(
                "t[{k}] = {}, the reference's sample {k} is at {} s",
                time[k], reference_time[k]
            )));
        }
        let outputs = || format!("{p} outputs per reference sample");
        let y = rows_of("y", &y, Some(samples), p, outputs)?;
        let ydot = rows_of("ydot", &ydot, Some(samples), p, outputs)?;
        let coordinates = || format!("{n} coordinates per reference sample");
        let (q, qdot) = match (&q, &qdot) {
            (Some(q), Some(qdot)) => (
                rows_of("q", q, Some(samples), n, coordinates)?,
                rows_of("qdot", qdot, Some(samples), n, coordinates)?,
            ),
            (None, None) => self.configurations(&y, &ydot)?,
            _ => {
                return Err(PyValueError::new_err(
                    "q and qdot go together: pass both or neither",
                ));
            }
        };
        let input = self.session.input().to_vec();
        let m = self.session.learner().model.model.inputs();
        let mut u = vec![0.0; m];
        let (mut saturated, mut shortfalls) = (0, Vec::with_capacity(samples));
        for v in &input {
            self.inputs.apply(v.as_slice(), &mut u);
            let s = self.inputs.shortfall(v.as_slice(), &u);
            saturated += usize::from(InputMap::falls_short(&s, v.as_slice()));
            shortfalls.push(s);
        }
        let trial = TrialData {
            time,
            q,
            qdot,
            y,
            ydot,
            input,
            saturated_samples: saturated,
            shortfall: Shortfall::of(&shortfalls),
            true_input_gain: None,
            applied: None,
        };
        let session = &mut self.session;
        let step = py.detach(|| {
            session.measure(&trial)?;
            session.advance()
        });
        step.map_err(|e| LearningError::new_err(format!("controller {}: {e}", self.controller)))?;
        match self.session.is_done() {
            true => Ok(None),
            false => Ok(Some(per_sample(py, self.session.input())?)),
        }
    }

    /// The tendon tensions (N) that carry the controller input `v` `(samples, inputs)` to the
    /// arm, `(samples, tendons)` (the limits and pre-tension of the scenario); `v` itself for
    /// direct actuation.
    fn tensions<'py>(&self, py: Python<'py>, v: ArrayArg<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (_, _, _, controls) = self.dims();
        let m = self.session.learner().model.model.inputs();
        let v = rows_of("v", &v, None, controls, || {
            format!("{controls} controller inputs per sample")
        })?;
        let tensions: Vec<Vec<f64>> = (v.iter())
            .map(|v| {
                let mut u = vec![0.0; m];
                self.inputs.apply(v.as_slice(), &mut u);
                u
            })
            .collect();
        Ok(matrix(py, &tensions, m)?.into_any())
    }

    /// Whether the last trial met the stop rule's tolerance.
    #[getter]
    fn converged(&self) -> bool {
        self.session.converged()
    }

    /// Whether the learning stopped (converged, `max_iterations` spent, or failed).
    #[getter]
    fn done(&self) -> bool {
        self.session.is_done()
    }

    /// Trials measured so far.
    #[getter]
    fn iteration(&self) -> usize {
        self.session.iteration()
    }

    /// One dict per measured trial, with summary.json's `per_iteration` keys: `rms`,
    /// `rms_component`, `final_error`, `lambda_norm`, `sigma` (σ̄ of the update it gave),
    /// `saturated_samples`, `shortfall_max`, `met`, …
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for report in self.session.iterations() {
            list.append(to_python(py, &summary_of(report, false))?)?;
        }
        Ok(list)
    }

    /// The learned input (for a trial-domain law that did not converge, its best trial's).
    #[getter]
    fn final_input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let outcome = self.session.clone().finish();
        per_sample(py, &outcome.final_input)
    }

    /// The reference: a dict of arrays `t`, `y`, `ydot`, `yddot`, one row per sample.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        reference_dict(py, &self.session.learner().reference)
    }

    fn __repr__(&self) -> String {
        format!(
            "Learner(controller={:?}, iteration={}, converged={}, done={})",
            self.controller,
            self.session.iteration(),
            self.session.converged(),
            self.session.is_done()
        )
    }
}
