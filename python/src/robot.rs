//! `softilc.Robot`: a robot file's model, its terms at NumPy states.

use crate::arrays::{Arg, StateArg, evaluate, to_array};
use crate::file_error;
use dynamics::{Data, Model, TipWrench};
use nalgebra::Vector3;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use softilc_files::{Robot, coordinate_names};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A robot: `M(q) q̈ + C(q, q̇) q̇ + G(q) + D q̇ + K q = A(q) u + J(q)ᵀ τ_ext`, from a robot file.
#[pyclass(name = "Robot", module = "softilc", frozen)]
pub struct PyRobot {
    pub(crate) robot: Arc<Robot>,
    /// The workspace of single-state calls (a batch, or a call while another thread holds
    /// it, makes its own).
    data: Mutex<Data<f64>>,
}

impl PyRobot {
    pub(crate) fn new(robot: Robot) -> Self {
        let data = Mutex::new(Data::new(&robot.model));
        Self {
            robot: Arc::new(robot),
            data,
        }
    }

    fn model(&self) -> &Model {
        &self.robot.model
    }

    fn coordinates_text(&self) -> String {
        format!(
            "robot {}: {}",
            self.robot.name,
            coordinate_names(self.model()).join(", ")
        )
    }

    fn q_arg<'a>(&self, name: &'static str, array: &'a Arg<'_>) -> PyResult<StateArg<'a>> {
        StateArg::of(name, array, self.model().dof(), || self.coordinates_text())
    }

    fn u_arg<'a>(&self, array: &'a Arg<'_>) -> PyResult<StateArg<'a>> {
        let m = self.model().inputs();
        StateArg::of("u", array, m, || {
            format!("robot {} has {m} actuator inputs", self.robot.name)
        })
    }

    fn require_actuation(&self) -> PyResult<()> {
        match self.model().actuation() {
            Some(_) => Ok(()),
            None => Err(PyValueError::new_err(format!(
                "robot {} has no actuation",
                self.robot.name
            ))),
        }
    }

    /// `f` at every broadcast state of `args`, `tail`-shaped outputs each.
    fn per_state<'py, F>(
        &self,
        py: Python<'py>,
        args: &[&StateArg<'_>],
        tail: &[usize],
        f: F,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>>
    where
        F: Fn(&Model, &mut Data<f64>, &[&[f64]], &mut [f64]) -> Result<(), String> + Sync + Send,
    {
        let model = self.model();
        let width = tail.iter().product();
        let (data, leading) = evaluate(
            py,
            args,
            width,
            || Data::new(model),
            Some(&self.data),
            |w, s, o| f(model, w, s, o),
        )?;
        to_array(py, data, &leading, tail)
    }
}

/// `m` (column-major, as nalgebra stores it) into `out` row-major.
fn rows_into(m: &nalgebra::DMatrix<f64>, out: &mut [f64]) {
    let cols = m.ncols();
    for r in 0..m.nrows() {
        for c in 0..cols {
            out[r * cols + c] = m[(r, c)];
        }
    }
}

/// Reads a robot file (`FileNotFoundError` if it is not there, `ValueError` naming
/// `file:line:column` if it is not a valid robot).
#[pyfunction]
pub fn load_robot(path: PathBuf) -> PyResult<PyRobot> {
    softilc_files::load_robot(&path)
        .map(PyRobot::new)
        .map_err(|e| file_error(&e))
}

#[pymethods]
impl PyRobot {
    /// A robot from the text of a robot file (`path` names it in errors).
    #[staticmethod]
    #[pyo3(signature = (text, path = "<string>"))]
    fn from_ron(text: &str, path: &str) -> PyResult<Self> {
        softilc_files::parse_robot(text, Path::new(path))
            .map(PyRobot::new)
            .map_err(|e| file_error(&e))
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> &str {
        &self.robot.name
    }

    /// Number of coordinates `n`.
    #[getter]
    fn dof(&self) -> usize {
        self.model().dof()
    }

    /// Number of actuator inputs `m` (the columns of `A(q)`; 0 without actuation).
    #[getter]
    fn inputs(&self) -> usize {
        self.model().inputs()
    }

    /// Number of outputs `p` of `y = h(q)`.
    #[getter]
    fn outputs(&self) -> usize {
        self.robot.output.dim(self.model().chain())
    }

    /// The coordinates' names, in the order of `q`.
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        coordinate_names(self.model())
    }

    /// `K` (n × n; N·m/rad, N/m).
    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = self.model().dof();
        let mut out = vec![0.0; n * n];
        rows_into(self.model().stiffness(), &mut out);
        to_array(py, out, &[], &[n, n])
    }

    /// `D` (n × n).
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let n = self.model().dof();
        let mut out = vec![0.0; n * n];
        rows_into(self.model().damping(), &mut out);
        to_array(py, out, &[], &[n, n])
    }

    /// `M(q)`, shape `(..., n, n)`.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let n = self.model().dof();
        self.per_state(py, &[&q], &[n, n], |model, data, s, out| {
            rows_into(dynamics::mass_matrix(model, data, s[0]), out);
            Ok(())
        })
    }

    /// The bias `C(q, q̇) q̇ + G(q) + K q + D q̇` (as `softilc model` reports `n`), shape
    /// `(..., n)`.
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qdot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let qdot = Arg::extract("qdot", qdot)?;
        let qdot = self.q_arg("qdot", &qdot)?;
        let n = self.model().dof();
        self.per_state(py, &[&q, &qdot], &[n], |model, data, s, out| {
            out.copy_from_slice(dynamics::bias(model, data, s[0], s[1]).as_slice());
            Ok(())
        })
    }

    /// `A(q)`, shape `(..., n, m)`.
    fn actuation<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        self.require_actuation()?;
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let (n, m) = (self.model().dof(), self.model().inputs());
        self.per_state(py, &[&q], &[n, m], |model, data, s, out| {
            rows_into(dynamics::actuation_matrix(model, data, s[0]), out);
            Ok(())
        })
    }

    /// `y = h(q)`, the robot file's output, shape `(..., p)`.
    fn output<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let output = &self.robot.output;
        let p = output.dim(self.model().chain());
        self.per_state(py, &[&q], &[p], |model, _, s, out| {
            let y = output.evaluate(model.chain(), s[0]);
            out.copy_from_slice(y.as_slice());
            Ok(())
        })
    }

    /// The tip pose in the base frame: `(position (..., 3) in m, rotation (..., 3, 3))`, the
    /// rotation mapping tip-frame vectors to the base frame.
    #[allow(clippy::type_complexity)]
    fn tip_pose<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let model = self.model();
        let (both, leading) = evaluate(
            py,
            &[&q],
            12,
            || (),
            None,
            |_, s, out| {
                let pose = model.chain().tip_pose(s[0]);
                out[..3].copy_from_slice(pose.position.as_slice());
                for r in 0..3 {
                    for c in 0..3 {
                        out[3 + 3 * r + c] = pose.rotation[(r, c)];
                    }
                }
                Ok(())
            },
        )?;
        let count = both.len() / 12;
        let mut position = Vec::with_capacity(3 * count);
        let mut rotation = Vec::with_capacity(9 * count);
        for chunk in both.chunks(12) {
            position.extend_from_slice(&chunk[..3]);
            rotation.extend_from_slice(&chunk[3..]);
        }
        Ok((
            to_array(py, position, &leading, &[3])?,
            to_array(py, rotation, &leading, &[3, 3])?,
        ))
    }

    /// The tip's geometric Jacobian, shape `(..., 6, n)`: linear rows first (m per unit of
    /// `q`), then angular (rad per unit of `q`), base frame.
    fn tip_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let n = self.model().dof();
        self.per_state(py, &[&q], &[6, n], |model, data, s, out| {
            dynamics::update_frames(model, data, s[0], None);
            let tip = data.tip();
            for c in 0..n {
                for r in 0..3 {
                    out[r * n + c] = tip.jacobian_linear[c][r];
                    out[(r + 3) * n + c] = tip.jacobian_angular[c][r];
                }
            }
            Ok(())
        })
    }

    /// `q̈` of `M q̈ + C q̇ + G + D q̇ + K q = A(q) u + J(q)ᵀ τ_ext`, shape `(..., n)`. `u`
    /// has the `m` actuator inputs (tendon tensions in N); `tau_ext` is a tip wrench
    /// `[fx, fy, fz, mx, my, mz]` (N, N·m; base frame, at the tip origin).
    #[pyo3(signature = (q, qdot, u, tau_ext = None))]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qdot: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        tau_ext: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = Arg::extract("q", q)?;
        let q = self.q_arg("q", &q)?;
        let qdot = Arg::extract("qdot", qdot)?;
        let qdot = self.q_arg("qdot", &qdot)?;
        let u = Arg::extract("u", u)?;
        let u = self.u_arg(&u)?;
        let n = self.model().dof();
        match &tau_ext {
            None => self.per_state(py, &[&q, &qdot, &u], &[n], |model, data, s, out| {
                let qddot = dynamics::forward_dynamics(model, data, s[0], s[1], s[2], None)
                    .map_err(|e| format!("forward dynamics: {e}"))?;
                out.copy_from_slice(qddot.as_slice());
                Ok(())
            }),
            Some(tau) => {
                let tau = Arg::extract("tau_ext", tau)?;
                let tau = StateArg::of("tau_ext", &tau, 6, || {
                    "a tip wrench [fx, fy, fz, mx, my, mz], base frame".to_owned()
                })?;
                self.per_state(py, &[&q, &qdot, &u, &tau], &[n], |model, data, s, out| {
                    let w = s[3];
                    let wrench = TipWrench {
                        force: Vector3::new(w[0], w[1], w[2]),
                        moment: Vector3::new(w[3], w[4], w[5]),
                    };
                    let qddot =
                        dynamics::forward_dynamics(model, data, s[0], s[1], s[2], Some(&wrench))
                            .map_err(|e| format!("forward dynamics: {e}"))?;
                    out.copy_from_slice(qddot.as_slice());
                    Ok(())
                })
            }
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot({:?}, dof={}, inputs={})",
            self.robot.name,
            self.model().dof(),
            self.model().inputs()
        )
    }
}
