//! softilc from Python: the model (`Robot`), the twin (`simulate`, `Twin`), scenarios
//! (`Scenario.run`) and the learning controller with the caller's own plant (`Learner`).
//! Bindings over the library crates only; every error is a Python exception with the command
//! line's message, and nothing panics across the boundary (PyO3 turns a panic into
//! `PanicException`, which the tests treat as a failure).

mod arrays;
mod learner;
mod robot;
mod scenario;
mod simulate;

use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use softilc_files::{RobotFileError, ScenarioError};

create_exception!(
    softilc,
    SimulationError,
    PyRuntimeError,
    "A trial on the twin failed (a diverging simulation, a PCC bend at its singularity, the step budget spent); the message names the iteration and the time."
);
create_exception!(
    softilc,
    LearningError,
    PyRuntimeError,
    "The learning controller stopped: an update failed, the learned input diverged, or a session was stepped out of turn."
);
create_exception!(
    softilc,
    RunError,
    PyRuntimeError,
    "A scenario run ended with an error (what `softilc run` exits 1 for); `.summary` holds what was recorded."
);

/// A file error as Python raises it: a file that is not there is `FileNotFoundError`, any
/// other read error `OSError`, a file that parses wrong or describes nothing valid
/// `ValueError` (`file:line:column: message`).
pub(crate) fn file_error(error: &RobotFileError) -> PyErr {
    match error {
        RobotFileError::Io { cause, .. } if cause.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(error.to_string())
        }
        RobotFileError::Io { .. } => pyo3::exceptions::PyOSError::new_err(error.to_string()),
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// [`file_error`] for a scenario file (its robot's file errors included).
pub(crate) fn scenario_error(error: &ScenarioError) -> PyErr {
    match error {
        ScenarioError::File(e) => file_error(e),
        ScenarioError::Robot {
            cause: RobotFileError::Io { cause, .. },
            ..
        } if cause.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(error.to_string())
        }
        _ => PyValueError::new_err(error.to_string()),
    }
}

/// The Python module `softilc`.
#[pymodule]
#[pyo3(name = "softilc")]
fn softilc_python(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("LearningError", py.get_type::<LearningError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add_class::<robot::PyRobot>()?;
    m.add_function(wrap_pyfunction!(robot::load_robot, m)?)?;
    m.add_class::<simulate::PyTwin>()?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_function(wrap_pyfunction!(scenario::load_scenario, m)?)?;
    m.add_class::<learner::PyLearner>()?;
    Ok(())
}
