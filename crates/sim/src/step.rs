//! Free-running simulation in short steps: the arm under inputs held constant over each step,
//! for a real-time emulator that learns the inputs only as they arrive.

use crate::trial::TrialError;
use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use dynamics::{Data, DynamicsError, Model, TipWrench, forward_dynamics_forced};
use kinematics::{Real, lift3};
use nalgebra::Vector3;
use num_dual::Dual64;
use std::cell::RefCell;

/// Error control and budget of [`Stepper::advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSettings {
    /// Relative tolerance of diffsol's ESDIRK3(4).
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// An advance fails after this many internal steps (never hangs).
    pub max_steps: usize,
}

impl Default for StepSettings {
    /// The trial default (`rtol = 1e-4`, `atol = 1e-6`, docs/model.md).
    fn default() -> Self {
        Self {
            rtol: 1e-4,
            atol: 1e-6,
            max_steps: 20_000,
        }
    }
}

/// The state of a free-running plant and its workspaces.
#[derive(Debug, Clone)]
pub struct Stepper {
    model: Model,
    /// `[q; q̇]`.
    state: Vec<f64>,
    /// Time since the start (s).
    time: f64,
    settings: StepSettings,
}

struct ConstantInput<'a> {
    model: &'a Model,
    u: &'a [f64],
    force: Vector3<f64>,
    data: RefCell<Data<f64>>,
    dual: RefCell<Data<Dual64>>,
    error: RefCell<Option<DynamicsError>>,
}

impl ConstantInput<'_> {
    fn eval<T: Real>(
        &self,
        data: &mut Data<T>,
        x: &[T],
        out: &mut [T],
    ) -> Result<(), DynamicsError> {
        let n = self.model.dof();
        let (q, qdot) = x.split_at(n);
        let u: Vec<T> = self.u.iter().map(|&v| T::from(v)).collect();
        let wrench = (self.force != Vector3::zeros()).then(|| TipWrench {
            force: lift3::<T>(&self.force),
            moment: Vector3::zeros(),
        });
        let qddot = forward_dynamics_forced(self.model, data, q, qdot, &u, wrench.as_ref(), None)?;
        out[..n].copy_from_slice(qdot);
        out[n..].copy_from_slice(qddot.as_slice());
        Ok(())
    }

    fn rhs(&self, x: &[f64], out: &mut [f64]) {
        if let Err(e) = self.eval(&mut self.data.borrow_mut(), x, out) {
            self.error.borrow_mut().get_or_insert(e);
            out.fill(f64::NAN);
        }
    }

    fn jacobian_product(&self, x: &[f64], dx: &[f64], out: &mut [f64]) {
        let seeded: Vec<Dual64> = x.iter().zip(dx).map(|(&a, &b)| Dual64::new(a, b)).collect();
        let mut result = vec![Dual64::from(0.0); x.len()];
        match self.eval(&mut self.dual.borrow_mut(), &seeded, &mut result) {
            Ok(()) => out.iter_mut().zip(&result).for_each(|(o, r)| *o = r.eps),
            Err(e) => {
                self.error.borrow_mut().get_or_insert(e);
                out.fill(f64::NAN);
            }
        }
    }
}

impl Stepper {
    /// A plant `model` at rest at `q0`.
    pub fn new(model: Model, q0: &[f64], settings: StepSettings) -> Self {
        let n = model.dof();
        let mut state = vec![0.0; 2 * n];
        for (s, &q) in state.iter_mut().zip(q0) {
            *s = q;
        }
        Self {
            model,
            state,
            time: 0.0,
            settings,
        }
    }

    /// The plant.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Configuration `q`.
    pub fn q(&self) -> &[f64] {
        &self.state[..self.model.dof()]
    }

    /// Velocity `q̇`.
    pub fn qdot(&self) -> &[f64] {
        &self.state[self.model.dof()..]
    }

    /// Time since the start (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Advances by `span` seconds with actuator inputs `u` and tip force `tip_force` (N, base
    /// frame) held constant; returns the internal steps taken. On failure the state is kept
    /// as it was before the call. Errors carry iteration 0 and the stepper's time.
    pub fn advance(
        &mut self,
        span: f64,
        u: &[f64],
        tip_force: Vector3<f64>,
    ) -> Result<usize, TrialError> {
        let time = self.time;
        let solver_error = |message: String| TrialError::Solver {
            iteration: 0,
            time,
            message,
        };
        if !(span > 0.0 && span.is_finite()) {
            return Ok(0);
        }
        if u.len() != self.model.inputs() {
            return Err(solver_error(format!(
                "{} actuator inputs for a plant with {}",
                u.len(),
                self.model.inputs()
            )));
        }
        let rhs = ConstantInput {
            model: &self.model,
            u,
            force: tip_force,
            data: RefCell::new(Data::new(&self.model)),
            dual: RefCell::new(Data::new(&self.model)),
            error: RefCell::new(None),
        };
        let dim = self.state.len();
        let start = self.state.clone();
        let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
            .rtol(self.settings.rtol)
            .atol(vec![self.settings.atol; dim])
            .h0(span * 1e-2)
            .rhs_implicit(
                |x: &[f64], _p: &[f64], _t: f64, y: &mut [f64]| rhs.rhs(x, y),
                |x: &[f64], _p: &[f64], _t: f64, v: &[f64], y: &mut [f64]| {
                    rhs.jacobian_product(x, v, y)
                },
            )
            .init(
                move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&start),
                dim,
            )
            .build()
            .map_err(|e| solver_error(e.to_string()))?;
        problem.ode_options.max_number_timesteps = self.settings.max_steps + 2;
        let mut solver = problem
            .esdirk34::<NalgebraLU<f64>>()
            .map_err(|e| solver_error(e.to_string()))?;
        solver
            .set_stop_time(span)
            .map_err(|e| solver_error(e.to_string()))?;
        let mut steps = 0;
        let mut x = vec![0.0; dim];
        loop {
            let reason = solver.step();
            steps += 1;
            let y = solver.state().y;
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = y.get_index(i);
            }
            let at = time + solver.state().t;
            if let Some(source) = rhs.error.borrow_mut().take() {
                return Err(TrialError::Dynamics {
                    iteration: 0,
                    time: at,
                    source,
                });
            }
            if x.iter().any(|v| !v.is_finite()) {
                return Err(TrialError::NonFinite {
                    iteration: 0,
                    time: at,
                });
            }
            match reason {
                Ok(OdeSolverStopReason::TstopReached) => break,
                Ok(_) => {}
                Err(e) => return Err(solver_error(e.to_string())),
            }
            if steps > self.settings.max_steps {
                return Err(TrialError::TooManySteps {
                    iteration: 0,
                    time: at,
                    steps: self.settings.max_steps,
                });
            }
        }
        self.state = x;
        self.time += span;
        Ok(steps)
    }
}
