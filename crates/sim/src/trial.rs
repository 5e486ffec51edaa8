//! One trial: the twin driven by a sampled input for the length of the task, integrated by a
//! stiff, error-controlled solver, recorded at the control period.
//!
//! Inputs between samples are piecewise linear: over `[t_k, t_{k+1}]` the feedforward input is
//! `(1 − α) v_k + α v_{k+1}`; the solver stops at every sample time, so the kinks of the input
//! never fall inside a step. PD feedback (the baseline) acts in continuous time on the true
//! output. Hit windows and actuator noise change at sample times only.

use crate::plant::{InputMap, Integrator, Twin};
use crate::trajectory::Trajectory;
use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use dynamics::{Data, DynamicsError, TipWrench, forward_dynamics_forced};
use kinematics::{Real, lift3};
use nalgebra::{DVector, Vector3};
use num_dual::Dual64;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal, StandardNormal};
use std::cell::{Cell, RefCell};

/// PD output feedback `v = K_P e + K_V ė` added to the feedforward input (paper's baseline).
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    /// The reference the feedback tracks.
    pub reference: Trajectory,
    /// `K_P` (input units per output unit).
    pub kp: f64,
    /// `K_V` (input units per output unit per second).
    pub kv: f64,
}

/// Integrator statistics of one trial.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverStats {
    /// Internal steps taken.
    pub steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: usize,
    /// Jacobian-vector products (one dual pass each).
    pub jacobian_products: usize,
}

/// What one trial recorded, one entry per sample (`t_k = k · sample_period`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Configurations in the learning model's coordinates.
    pub q: Vec<DVector<f64>>,
    /// Velocities in the learning model's coordinates.
    pub qdot: Vec<DVector<f64>>,
    /// Configurations in the plant's own coordinates (the same as `q` without a model view).
    pub plant_q: Vec<DVector<f64>>,
    /// Velocities in the plant's own coordinates.
    pub plant_qdot: Vec<DVector<f64>>,
    /// Measured outputs (with measurement noise).
    pub y: Vec<DVector<f64>>,
    /// Measured output rates.
    pub ydot: Vec<DVector<f64>>,
    /// Controller input actually commanded (feedforward + feedback).
    pub v: Vec<DVector<f64>>,
    /// Actuator inputs actually applied (after saturation).
    pub u: Vec<DVector<f64>>,
    /// Whether the tension limits cost wrench at the sample: the applied `u` misses the
    /// requested `v` by more than rounding ([`crate::InputMap::falls_short`]); a tendon that
    /// merely rests at a limit is not saturation. Never for direct actuation.
    pub saturated: Vec<bool>,
    /// `v − W (u − ū)` at the sample: what the tension limits cost of the requested `v`
    /// (N·m, N·m, N; zero without saturation and for direct actuation).
    pub shortfall: Vec<DVector<f64>>,
    /// Solver statistics.
    pub stats: SolverStats,
}

/// Why a trial ended early. Every variant names the iteration and the time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrialError {
    /// The input sequence does not fit the task.
    #[error(
        "iteration {iteration}: input has {got} samples of {got_dim} values, the task needs {expected} samples of {expected_dim}"
    )]
    InputShape {
        /// Iteration.
        iteration: usize,
        /// Samples given.
        got: usize,
        /// Their length.
        got_dim: usize,
        /// Samples needed.
        expected: usize,
        /// Length needed.
        expected_dim: usize,
    },
    /// A `Pcc` segment came too close to its singularity `θ = 0`.
    #[error(
        "iteration {iteration}, t = {time:.4} s: segment {segment} bend θ = {bend:.3e} rad is within {limit:e} of the Pcc singularity (use DeltaPcc for straight poses)"
    )]
    PccSingularity {
        /// Iteration.
        iteration: usize,
        /// Time (s).
        time: f64,
        /// Segment index.
        segment: usize,
        /// The bend (rad).
        bend: f64,
        /// The configured limit (rad).
        limit: f64,
    },
    /// The dynamics failed (singular `M`, non-finite acceleration).
    #[error("iteration {iteration}, t = {time:.4} s: {source}")]
    Dynamics {
        /// Iteration.
        iteration: usize,
        /// Time (s).
        time: f64,
        /// Cause.
        source: DynamicsError,
    },
    /// The state stopped being finite (a diverging simulation).
    #[error(
        "iteration {iteration}, t = {time:.4} s: the state is no longer finite (the simulation diverged)"
    )]
    NonFinite {
        /// Iteration.
        iteration: usize,
        /// Time (s).
        time: f64,
    },
    /// The integrator gave up.
    #[error("iteration {iteration}, t = {time:.4} s: integrator failed: {message}")]
    Solver {
        /// Iteration.
        iteration: usize,
        /// Time (s).
        time: f64,
        /// Its message.
        message: String,
    },
    /// The step budget ran out (the trial would otherwise take unbounded time).
    #[error(
        "iteration {iteration}, t = {time:.4} s: more than {steps} integrator steps; the dynamics are too stiff or diverging"
    )]
    TooManySteps {
        /// Iteration.
        iteration: usize,
        /// Time (s).
        time: f64,
        /// The budget.
        steps: usize,
    },
}

/// The right-hand side `ẋ = f(t, x)`, `x = [q; q̇]`, with its workspaces.
struct Rhs<'a> {
    twin: &'a Twin,
    feedforward: &'a [DVector<f64>],
    feedback: Option<&'a Feedback>,
    xi: Vec<DVector<f64>>,
    hit_windows: Vec<(f64, f64, Vector3<f64>)>,
    data: RefCell<Data<f64>>,
    dual: RefCell<Data<Dual64>>,
    error: RefCell<Option<DynamicsError>>,
    rhs_count: Cell<usize>,
    jac_count: Cell<usize>,
    /// The last recorded configuration in model coordinates: the branch feedback's angles stay
    /// near (the recorder's, so that feedback and record see the same `y`).
    near: RefCell<Vec<f64>>,
}

impl Rhs<'_> {
    fn interval(&self, t: f64) -> (usize, f64) {
        let ts = self.twin.settings.sample_period;
        let last = self.feedforward.len() - 1;
        if last == 0 {
            return (0, 0.0);
        }
        let k = ((t / ts).floor().max(0.0) as usize).min(last - 1);
        (k, ((t - k as f64 * ts) / ts).clamp(0.0, 1.0))
    }

    /// Controller input `v(t)` and actuator input `u(v)`; returns saturation.
    fn inputs<T: Real>(&self, t: f64, q: &[T], qdot: &[T], v: &mut Vec<T>, u: &mut Vec<T>) -> bool {
        let (k, a) = self.interval(t);
        let p = self.feedforward[0].len();
        v.clear();
        for i in 0..p {
            let next = self
                .feedforward
                .get(k + 1)
                .map_or(self.feedforward[k][i], |n| n[i]);
            v.push(T::from((1.0 - a) * self.feedforward[k][i] + a * next));
        }
        if let Some(fb) = self.feedback {
            let (yd, ydd, _) = fb.reference.sample(t);
            let seeded: Vec<num_dual::Dual<T>> = q
                .iter()
                .zip(qdot)
                .map(|(&x, &d)| num_dual::Dual::new(x, d))
                .collect();
            let y = self.twin.observe(&seeded, &self.near.borrow());
            for i in 0..p.min(y.len()) {
                let e = T::from(yd[i]) - y[i].re;
                let edot = T::from(ydd[i]) - y[i].eps;
                v[i] += e * T::from(fb.kp) + edot * T::from(fb.kv);
            }
        }
        u.clear();
        u.resize(self.twin.model.inputs(), T::from(0.0));
        match self.feedback {
            Some(_) => self.twin.inputs.apply_saturating(v, u),
            None => self.twin.inputs.apply(v, u),
        }
    }

    fn eval<T: Real>(
        &self,
        data: &mut Data<T>,
        t: f64,
        x: &[T],
        out: &mut [T],
    ) -> Result<(), DynamicsError> {
        let n = self.twin.model.dof();
        let (q, qdot) = x.split_at(n);
        let (mut v, mut u) = (Vec::new(), Vec::new());
        self.inputs(t, q, qdot, &mut v, &mut u);
        let force = self
            .hit_windows
            .iter()
            .filter(|(a, b, _)| *a <= t && t < *b)
            .fold(Vector3::zeros(), |acc, w| acc + w.2);
        let wrench = (force != Vector3::zeros()).then(|| TipWrench {
            force: lift3::<T>(&force),
            moment: Vector3::zeros(),
        });
        let (k, _) = self.interval(t);
        let xi: Option<Vec<T>> = self
            .xi
            .get(k)
            .map(|x| x.iter().map(|&e| T::from(e)).collect());
        let qddot = forward_dynamics_forced(
            &self.twin.model,
            data,
            q,
            qdot,
            &u,
            wrench.as_ref(),
            xi.as_deref(),
        )?;
        out[..n].copy_from_slice(qdot);
        out[n..].copy_from_slice(qddot.as_slice());
        Ok(())
    }

    fn record_error(&self, e: DynamicsError, out: &mut [f64]) {
        self.error.borrow_mut().get_or_insert(e);
        out.fill(f64::NAN);
    }

    fn rhs(&self, x: &[f64], t: f64, out: &mut [f64]) {
        self.rhs_count.set(self.rhs_count.get() + 1);
        let mut data = self.data.borrow_mut();
        if let Err(e) = self.eval(&mut data, t, x, out) {
            self.record_error(e, out);
        }
    }

    fn jacobian_product(&self, x: &[f64], t: f64, dx: &[f64], out: &mut [f64]) {
        self.jac_count.set(self.jac_count.get() + 1);
        let seeded: Vec<Dual64> = x.iter().zip(dx).map(|(&a, &b)| Dual64::new(a, b)).collect();
        let mut result = vec![Dual64::from(0.0); x.len()];
        let mut data = self.dual.borrow_mut();
        match self.eval(&mut data, t, &seeded, &mut result) {
            Ok(()) => out.iter_mut().zip(&result).for_each(|(o, r)| *o = r.eps),
            Err(e) => self.record_error(e, out),
        }
    }
}

impl Twin {
    /// Number of samples of a task of `duration` seconds (both ends included).
    pub fn samples(&self, duration: f64) -> usize {
        (duration / self.settings.sample_period).round() as usize + 1
    }

    /// Controller input dimension `p`.
    pub fn controls(&self) -> usize {
        self.inputs.controls(self.model.inputs())
    }

    /// Runs trial `iteration` with the feedforward input `feedforward` (one `p`-vector per
    /// sample) and optional PD feedback; the trial lasts `(feedforward.len() − 1)` periods.
    pub fn run_trial(
        &self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<&Feedback>,
    ) -> Result<TrialRecord, TrialError> {
        let qdot0 = vec![0.0; self.model.dof()];
        self.run_trial_from(
            iteration,
            (&self.rest_start(), &qdot0),
            feedforward,
            feedback,
        )
    }

    /// Where every trial starts, at rest (plant coordinates): `initial_q` plus the
    /// differences' `initial_error`, a missing entry 0.
    pub fn rest_start(&self) -> Vec<f64> {
        let e = &self.differences.initial_error;
        (0..self.model.dof())
            .map(|i| {
                self.initial_q.get(i).copied().unwrap_or(0.0) + e.get(i).copied().unwrap_or(0.0)
            })
            .collect()
    }

    /// [`Twin::run_trial`] from the state `(q₀, q̇₀)` (plant coordinates; `initial_q` and
    /// `initial_error` are not used) instead of the twin's rest start.
    pub fn run_trial_from(
        &self,
        iteration: usize,
        (q0, qdot0): (&[f64], &[f64]),
        feedforward: &[DVector<f64>],
        feedback: Option<&Feedback>,
    ) -> Result<TrialRecord, TrialError> {
        let p = self.controls();
        if feedforward.is_empty() || feedforward.iter().any(|v| v.len() != p) {
            return Err(TrialError::InputShape {
                iteration,
                got: feedforward.len(),
                got_dim: feedforward.first().map_or(0, DVector::len),
                expected: feedforward.len().max(1),
                expected_dim: p,
            });
        }
        let n = self.model.dof();
        let samples = feedforward.len();
        let d = &self.differences;
        let mut rng =
            StdRng::seed_from_u64(d.seed ^ (iteration as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let xi = if d.actuator_noise > 0.0 {
            let normal = Normal::new(0.0, d.actuator_noise)
                .map_err(|e| solver_error(iteration, 0.0, e.to_string()))?;
            (0..samples)
                .map(|_| DVector::from_fn(n, |_, _| normal.sample(&mut rng)))
                .collect()
        } else {
            Vec::new()
        };
        let hit_windows = d
            .hits
            .iter()
            .filter(|h| h.iterations.contains(&iteration))
            .map(|h| (h.start, h.end, h.force))
            .collect();
        let rhs = Rhs {
            twin: self,
            feedforward,
            feedback,
            xi,
            hit_windows,
            data: RefCell::new(Data::new(&self.model)),
            dual: RefCell::new(Data::new(&self.model)),
            error: RefCell::new(None),
            rhs_count: Cell::new(0),
            jac_count: Cell::new(0),
            near: RefCell::new(self.view.as_ref().map_or(Vec::new(), |v| v.start.clone())),
        };
        if q0.len() != n || qdot0.len() != n {
            return Err(solver_error(
                iteration,
                0.0,
                format!(
                    "the initial state has {} and {} values, the plant has {n} coordinates",
                    q0.len(),
                    qdot0.len()
                ),
            ));
        }
        let x0: Vec<f64> = q0.iter().chain(qdot0).copied().collect();
        let mut recorder = Recorder::new(self, &rhs, iteration, samples, &mut rng);
        recorder.record(0.0, &x0)?;
        let steps = match self.settings.integrator {
            Integrator::Esdirk34 { rtol, atol } => integrate_implicit(
                self,
                &rhs,
                &x0,
                (Method::Esdirk34, rtol, atol),
                iteration,
                samples,
                &mut recorder,
            )?,
            Integrator::Bdf { rtol, atol } => integrate_implicit(
                self,
                &rhs,
                &x0,
                (Method::Bdf, rtol, atol),
                iteration,
                samples,
                &mut recorder,
            )?,
            Integrator::Rk4 { dt } => {
                integrate_rk4(self, &rhs, &x0, dt, iteration, samples, &mut recorder)?
            }
        };
        let mut record = recorder.finish();
        record.stats = SolverStats {
            steps,
            rhs_evaluations: rhs.rhs_count.get(),
            jacobian_products: rhs.jac_count.get(),
        };
        debug_assert_eq!(record.time.len(), samples);
        Ok(record)
    }
}

fn solver_error(iteration: usize, time: f64, message: String) -> TrialError {
    TrialError::Solver {
        iteration,
        time,
        message,
    }
}

/// Checks each sampled state and stores it with outputs, inputs and noise.
struct Recorder<'a, 'r> {
    twin: &'a Twin,
    rhs: &'a Rhs<'r>,
    iteration: usize,
    noise: Option<(Vec<f64>, &'a mut StdRng)>,
    record: TrialRecord,
}

impl<'a, 'r> Recorder<'a, 'r> {
    fn new(
        twin: &'a Twin,
        rhs: &'a Rhs<'r>,
        iteration: usize,
        samples: usize,
        rng: &'a mut StdRng,
    ) -> Self {
        let sigma = &twin.differences.measurement_noise;
        let noise = sigma.iter().any(|&s| s > 0.0).then(|| (sigma.clone(), rng));
        Self {
            twin,
            rhs,
            iteration,
            noise,
            record: TrialRecord {
                time: Vec::with_capacity(samples),
                q: Vec::with_capacity(samples),
                qdot: Vec::with_capacity(samples),
                plant_q: Vec::with_capacity(samples),
                plant_qdot: Vec::with_capacity(samples),
                y: Vec::with_capacity(samples),
                ydot: Vec::with_capacity(samples),
                v: Vec::with_capacity(samples),
                u: Vec::with_capacity(samples),
                saturated: Vec::with_capacity(samples),
                shortfall: Vec::with_capacity(samples),
                stats: SolverStats::default(),
            },
        }
    }

    /// The checks made after every step: dynamics errors, finiteness, the Pcc singularity.
    fn check(&self, time: f64, x: &[f64]) -> Result<(), TrialError> {
        let iteration = self.iteration;
        if let Some(source) = self.rhs.error.borrow_mut().take() {
            return Err(TrialError::Dynamics {
                iteration,
                time,
                source,
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TrialError::NonFinite { iteration, time });
        }
        let limit = self.twin.settings.pcc_min_bend;
        for (segment, index) in self.twin.pcc_bends() {
            if x[index].abs() < limit {
                return Err(TrialError::PccSingularity {
                    iteration,
                    time,
                    segment,
                    bend: x[index],
                    limit,
                });
            }
        }
        Ok(())
    }

    fn record(&mut self, time: f64, x: &[f64]) -> Result<(), TrialError> {
        self.check(time, x)?;
        let n = self.twin.model.dof();
        let (q, qdot) = x.split_at(n);
        let seeded: Vec<Dual64> = q
            .iter()
            .zip(qdot)
            .map(|(&a, &b)| Dual64::new(a, b))
            .collect();
        // Angles of the model's coordinates stay on the branch of the previous sample.
        let near = match (&self.twin.view, self.record.q.last()) {
            (None, _) => Vec::new(),
            (Some(_), Some(previous)) => previous.as_slice().to_vec(),
            (Some(view), None) => view.start.clone(),
        };
        let mapped = self.twin.model_coordinates(&seeded, &near);
        let out = self.twin.observe(&seeded, &near);
        let mut y = out.map(|v| v.re);
        let mut ydot = out.map(|v| v.eps);
        if let Some((sigma, rng)) = &mut self.noise {
            let p = y.len();
            for (i, v) in y.iter_mut().chain(ydot.iter_mut()).enumerate() {
                let z: f64 = StandardNormal.sample(*rng);
                *v += sigma.get(i % p).copied().unwrap_or(0.0) * z;
            }
        }
        let (mut v, mut u) = (Vec::new(), Vec::new());
        self.rhs.inputs(time, q, qdot, &mut v, &mut u);
        let shortfall = self.twin.inputs.shortfall(&v, &u);
        let saturated = InputMap::falls_short(&shortfall, &v);
        let r = &mut self.record;
        r.time.push(time);
        r.q.push(DVector::from_iterator(
            mapped.len(),
            mapped.iter().map(|d| d.re),
        ));
        r.qdot.push(DVector::from_iterator(
            mapped.len(),
            mapped.iter().map(|d| d.eps),
        ));
        if self.twin.view.is_some() {
            *self.rhs.near.borrow_mut() = mapped.iter().map(|d| d.re).collect();
        }
        r.plant_q.push(DVector::from_column_slice(q));
        r.plant_qdot.push(DVector::from_column_slice(qdot));
        r.y.push(y);
        r.ydot.push(ydot);
        r.v.push(DVector::from_vec(v));
        r.u.push(DVector::from_vec(u));
        r.saturated.push(saturated);
        r.shortfall.push(shortfall);
        Ok(())
    }

    fn finish(self) -> TrialRecord {
        self.record
    }
}

/// The implicit methods diffsol offers that suit this stiff problem.
#[derive(Clone, Copy)]
enum Method {
    Esdirk34,
    Bdf,
}

fn integrate_implicit(
    twin: &Twin,
    rhs: &Rhs<'_>,
    x0: &[f64],
    (method, rtol, atol): (Method, f64, f64),
    iteration: usize,
    samples: usize,
    recorder: &mut Recorder<'_, '_>,
) -> Result<usize, TrialError> {
    let dim = x0.len();
    let ts = twin.settings.sample_period;
    let start = x0.to_vec();
    let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol(vec![atol; dim])
        .h0(ts * 1e-3)
        .rhs_implicit(
            |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| rhs.rhs(x, t, y),
            |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
                rhs.jacobian_product(x, t, v, y)
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&start),
            dim,
        )
        .build()
        .map_err(|e| solver_error(iteration, 0.0, e.to_string()))?;
    // Our own budget (max_steps) reports a named error first.
    problem.ode_options.max_number_timesteps = twin.settings.max_steps + 2;
    let setup = |e: diffsol::error::DiffsolError| solver_error(iteration, 0.0, e.to_string());
    let run = Run {
        twin,
        iteration,
        samples,
        dim,
    };
    match method {
        Method::Esdirk34 => run.drive(
            problem.esdirk34::<NalgebraLU<f64>>().map_err(setup)?,
            recorder,
        ),
        Method::Bdf => run.drive(problem.bdf::<NalgebraLU<f64>>().map_err(setup)?, recorder),
    }
}

/// What stepping a diffsol solver through the samples needs.
struct Run<'a> {
    twin: &'a Twin,
    iteration: usize,
    samples: usize,
    dim: usize,
}

impl Run<'_> {
    /// Steps `solver` to every sample time in turn, checking each step and recording each
    /// sample; returns the steps taken.
    fn drive<'p, Eqn, S>(
        &self,
        mut solver: S,
        recorder: &mut Recorder<'_, '_>,
    ) -> Result<usize, TrialError>
    where
        Eqn: diffsol::OdeEquations<T = f64> + 'p,
        S: OdeSolverMethod<'p, Eqn>,
    {
        let (iteration, max_steps) = (self.iteration, self.twin.settings.max_steps);
        let ts = self.twin.settings.sample_period;
        let mut steps = 0;
        let mut x = vec![0.0; self.dim];
        for k in 1..self.samples {
            let t_k = k as f64 * ts;
            solver
                .set_stop_time(t_k)
                .map_err(|e| solver_error(iteration, t_k, e.to_string()))?;
            loop {
                let reason = solver.step();
                steps += 1;
                let time = solver.state().t;
                let y = solver.state().y;
                for (i, xi) in x.iter_mut().enumerate() {
                    *xi = y.get_index(i);
                }
                recorder.check(time, &x)?;
                match reason {
                    Ok(OdeSolverStopReason::TstopReached) => break,
                    Ok(_) => {}
                    Err(e) => return Err(solver_error(iteration, time, e.to_string())),
                }
                if steps > max_steps {
                    return Err(TrialError::TooManySteps {
                        iteration,
                        time,
                        steps: max_steps,
                    });
                }
            }
            recorder.record(t_k, &x)?;
        }
        Ok(steps)
    }
}

fn integrate_rk4(
    twin: &Twin,
    rhs: &Rhs<'_>,
    x0: &[f64],
    dt: f64,
    iteration: usize,
    samples: usize,
    recorder: &mut Recorder<'_, '_>,
) -> Result<usize, TrialError> {
    let ts = twin.settings.sample_period;
    let per_sample = (ts / dt).ceil().max(1.0) as usize;
    let h = ts / per_sample as f64;
    let dim = x0.len();
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
    );
    let mut steps = 0;
    for k in 1..samples {
        let t0 = (k - 1) as f64 * ts;
        for s in 0..per_sample {
            let t = t0 + s as f64 * h;
            rhs.rhs(&x, t, &mut k1);
            axpy(&x, h / 2.0, &k1, &mut tmp);
            rhs.rhs(&tmp, t + h / 2.0, &mut k2);
            axpy(&x, h / 2.0, &k2, &mut tmp);
            rhs.rhs(&tmp, t + h / 2.0, &mut k3);
            axpy(&x, h, &k3, &mut tmp);
            rhs.rhs(&tmp, t + h, &mut k4);
            for i in 0..dim {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            steps += 1;
            recorder.check(t + h, &x)?;
            if steps > twin.settings.max_steps {
                return Err(TrialError::TooManySteps {
                    iteration,
                    time: t + h,
                    steps: twin.settings.max_steps,
                });
            }
        }
        recorder.record(k as f64 * ts, &x)?;
    }
    Ok(steps)
}

fn axpy(x: &[f64], a: f64, k: &[f64], out: &mut [f64]) {
    for i in 0..x.len() {
        out[i] = x[i] + a * k[i];
    }
}
