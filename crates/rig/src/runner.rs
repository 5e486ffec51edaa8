//! The real-time trial runner: the rig as an [`ilc::Plant`].
//!
//! One trial: torque on, hold the first input for `settle` (the arm comes to the trial's
//! start), then every `period` read the motors and the IMU, estimate `q`, check the envelope,
//! and command `v_k` (plus PD feedback) as tensions → currents through the current limiter;
//! torque off at the end and `relax` with the arm at rest. Any device error, a state outside
//! the envelope, or an interrupt ends the trial with torque off.

use crate::estimate::{Calibration, Estimator, VelocityFilter, central_differences};
use crate::motor::MotorModel;
use actuation::TensionLimits;
use dynamics::{Data, Model};
use hardware::{CurrentLimiter, DeviceError, MotorState, OrientationSensor, TendonMotorBus};
use ilc::{PdGains, Plant, PlantError, TrialData};
use kinematics::{Chain, OutputMap};
use nalgebra::DVector;
use sim::{InputMap, Trajectory};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Limits on the estimated state; leaving them stops the trial with torque off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest bend `θ` (rad).
    pub max_bend: f64,
    /// Largest `|δL|` (m).
    pub max_elongation: f64,
}

impl Default for Envelope {
    /// 1.2 rad of bend, 2 cm of elongation: well outside every experiment of the paper.
    fn default() -> Self {
        Self {
            max_bend: 1.2,
            max_elongation: 0.02,
        }
    }
}

/// Timing and safety settings of the runner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigConfig {
    /// Control period (default 10 ms: the BNO055's 100 Hz fusion rate).
    pub period: Duration,
    /// Time the first input is held before a trial so the arm starts at rest there.
    pub settle: Duration,
    /// Time with torque off after a trial.
    pub relax: Duration,
    /// State limits.
    pub envelope: Envelope,
    /// Cut-off of the online velocity filter used by PD feedback (Hz).
    pub velocity_cutoff_hz: f64,
}

impl Default for RigConfig {
    /// Settling 2.5 s is 5 time constants `d/κ = 0.5 s` of the rig's bending.
    fn default() -> Self {
        Self {
            period: Duration::from_millis(10),
            settle: Duration::from_millis(2500),
            relax: Duration::from_millis(500),
            envelope: Envelope::default(),
            velocity_cutoff_hz: 20.0,
        }
    }
}

/// From the controller's `v = [τx, τy, fz]` to motor currents: the tensions the learning
/// model assumes, `u = clamp(ū 1 + P v, u_min, u_max)` ([`sim::InputMap`]), then through the
/// motor model. (The bounded QP of `actuation::distribute` meets a feasible request with the
/// same tensions, but trades torque for axial force once a limit binds, which the learning
/// model's input gain `P` does not know; the clamp keeps model and rig one map.)
#[derive(Debug, Clone)]
pub struct TendonDrive {
    /// `v → u` (must be `InputMap::Tendons`).
    pub inputs: InputMap,
    /// Number of tendons.
    pub tendons: usize,
    /// Motor and pulley.
    pub motor: MotorModel,
}

impl TendonDrive {
    /// A drive for `tendons` tendons with pre-tension `ū` and `limits`, through `P` (m × 3).
    pub fn new(
        p: nalgebra::DMatrix<f64>,
        pretension: f64,
        limits: TensionLimits,
        motor: MotorModel,
    ) -> Self {
        Self {
            tendons: p.nrows(),
            inputs: InputMap::Tendons {
                p,
                pretension,
                limits,
            },
            motor,
        }
    }

    /// Tension limits (N).
    pub fn limits(&self) -> TensionLimits {
        match &self.inputs {
            InputMap::Tendons { limits, .. } => *limits,
            InputMap::Direct => TensionLimits { min: 0.0, max: 0.0 },
        }
    }

    /// Pre-tension `ū` (N).
    pub fn pretension(&self) -> f64 {
        match &self.inputs {
            InputMap::Tendons { pretension, .. } => *pretension,
            InputMap::Direct => 0.0,
        }
    }

    /// The current range `[i(T_min), i(T_max)]` (A) that the limiter enforces.
    pub fn current_range(&self) -> (f64, f64) {
        let l = self.limits();
        (self.motor.current_for(l.min), self.motor.current_for(l.max))
    }

    /// Currents (A) for `v`; returns what the tension limits cost of the request,
    /// `v − W (u − ū)` ([`InputMap::shortfall`]: zero unless a limit binds and costs wrench).
    /// The current limiter's range is the tension limits' own, so it clips nothing more.
    pub fn currents(&self, v: &[f64], out: &mut [f64]) -> Result<DVector<f64>, String> {
        if !matches!(self.inputs, InputMap::Tendons { .. }) {
            return Err("the rig needs tendon actuation".into());
        }
        if v.len() != 3 || out.len() != self.tendons {
            return Err(format!(
                "{} inputs and {} currents for a drive of 3 inputs and {} tendons",
                v.len(),
                out.len(),
                self.tendons
            ));
        }
        self.inputs.apply(v, out);
        let shortfall = self.inputs.shortfall(v, out);
        for o in out.iter_mut() {
            *o = self.motor.current_for(*o);
        }
        Ok(shortfall)
    }
}

/// Timing of one trial, as `summary.json` reports it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrialTiming {
    /// Iteration.
    pub iteration: usize,
    /// Samples.
    pub samples: usize,
    /// Mean achieved period (s).
    pub period_mean: f64,
    /// 99th percentile of `|start − scheduled start|` (s).
    pub jitter_p99: f64,
    /// Largest `|start − scheduled start|` (s).
    pub jitter_max: f64,
    /// Cycles whose work ended after the next cycle's deadline.
    pub overruns: usize,
    /// Mean time of a cycle's work, wire included (s).
    pub work_mean: f64,
}

/// The rig's recent history, shared with whoever reports it.
#[derive(Debug, Default)]
pub struct RigLog {
    /// One entry per completed trial.
    pub timings: Vec<TrialTiming>,
    /// Lines worth telling the user (device notes, faults).
    pub notes: Vec<String>,
    /// The fault that stopped the rig, if one did (no trial runs after it).
    pub faulted: Option<String>,
}

/// One cycle's measurement.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Estimated configuration.
    pub q: DVector<f64>,
    /// The input applied.
    pub v: DVector<f64>,
    /// Whether the tension request was met: the limited tensions deliver the requested `v`
    /// (to [`sim::InputMap::falls_short`]'s tolerance).
    pub met: bool,
    /// What the tension limits cost of `v` (`v − W (u − ū)`; zero when met).
    pub shortfall: DVector<f64>,
}

/// The real (or emulated) arm: motors, IMU, estimation, safety.
pub struct Rig<M: TendonMotorBus, S: OrientationSensor> {
    motors: CurrentLimiter<M>,
    imu: S,
    estimator: Estimator,
    drive: TendonDrive,
    chain: Chain,
    output: OutputMap,
    reference: Trajectory,
    config: RigConfig,
    interrupt: Arc<AtomicBool>,
    on_trial_start: Option<Box<dyn FnMut(usize) + Send>>,
    log: Arc<Mutex<RigLog>>,
    states: Vec<MotorState>,
    pulleys: Vec<f64>,
    currents: Vec<f64>,
    q: Vec<f64>,
    velocity: VelocityFilter,
    /// The fault that ended an earlier trial: the rig runs no more trials after one.
    faulted: Option<String>,
    /// When the motors were last commanded (their watchdog counts from there).
    last_command: Option<Instant>,
    /// Whether the log says yet if the trial loop runs at real-time priority.
    priority_noted: bool,
}

impl<M: TendonMotorBus, S: OrientationSensor> std::fmt::Debug for Rig<M, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// Why the rig could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// A device failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The set-up is inconsistent.
    #[error("{0}")]
    Setup(String),
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A fault that ends a trial; its message names the iteration, the stage and the time.
struct Fault(String);

/// A gap between two commands this long asks the motors whether their 100 ms watchdog
/// expired in it.
const WATCHDOG_SUSPECT: Duration = Duration::from_millis(50);

impl<M: TendonMotorBus, S: OrientationSensor> Rig<M, S> {
    /// A rig of `motors` (wrapped in the current limiter of `drive`), `imu`, `estimator`, for
    /// the learning model `model` with output `output` tracking `reference`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        motors: M,
        imu: S,
        estimator: Estimator,
        drive: TendonDrive,
        model: &Model,
        output: OutputMap,
        reference: Trajectory,
        config: RigConfig,
    ) -> Result<Self, RigError> {
        let m = motors.ids().len();
        if m != drive.tendons {
            return Err(RigError::Setup(format!(
                "{m} motors for {} tendons",
                drive.tendons
            )));
        }
        let (lo, hi) = drive.current_range();
        let n = model.dof();
        Ok(Self {
            motors: CurrentLimiter::new(motors, lo, hi)?,
            imu,
            estimator,
            chain: model.chain().clone(),
            output,
            reference,
            velocity: VelocityFilter::new(
                n,
                config.period.as_secs_f64(),
                config.velocity_cutoff_hz,
            ),
            config,
            interrupt: Arc::new(AtomicBool::new(false)),
            on_trial_start: None,
            priority_noted: false,
            log: Arc::new(Mutex::new(RigLog::default())),
            states: vec![MotorState::default(); m],
            pulleys: vec![0.0; m],
            currents: vec![0.0; m],
            q: vec![0.0; n],
            drive,
            faulted: None,
            last_command: None,
        })
    }

    /// The flag that stops a trial (set it from a Ctrl-C handler).
    pub fn interrupt_flag(&self) -> Arc<AtomicBool> {
        self.interrupt.clone()
    }

    /// Uses `flag` as the interrupt flag.
    pub fn with_interrupt(mut self, flag: Arc<AtomicBool>) -> Self {
        self.interrupt = flag;
        self
    }

    /// Calls `hook(iteration)` when a trial's first sample is taken (the emulated operator).
    /// It runs on the trial loop's thread, at its real-time priority: keep it short.
    pub fn on_trial_start(mut self, hook: impl FnMut(usize) + Send + 'static) -> Self {
        self.on_trial_start = Some(Box::new(hook));
        self
    }

    /// The shared log of timings and notes.
    pub fn log(&self) -> Arc<Mutex<RigLog>> {
        self.log.clone()
    }

    /// The configuration.
    pub fn config(&self) -> &RigConfig {
        &self.config
    }

    /// The motors (behind the limiter).
    pub fn motors_mut(&mut self) -> &mut CurrentLimiter<M> {
        &mut self.motors
    }

    /// Torque off on every motor (best effort, for shutdown paths).
    pub fn torque_off(&mut self) -> Result<(), DeviceError> {
        self.motors.set_torque(false)
    }

    /// One control cycle: read, estimate, check, command `v_ff` (+ PD on the reference at
    /// `t`). This is the runner's whole per-cycle work besides sleeping.
    pub fn cycle(
        &mut self,
        t: f64,
        v_ff: &DVector<f64>,
        feedback: Option<PdGains>,
    ) -> Result<Sample, String> {
        self.motors
            .read_states(&mut self.states)
            .map_err(|e| format!("motors: {e}"))?;
        let wxyz = self.imu.quaternion().map_err(|e| format!("IMU: {e}"))?;
        for (p, s) in self.pulleys.iter_mut().zip(&self.states) {
            *p = s.position;
        }
        self.estimator
            .configuration(wxyz, &self.pulleys, &mut self.q)
            .map_err(|e| format!("state estimation: {e}"))?;
        self.check_envelope()?;
        let qdot = self.velocity.update(&self.q).to_vec();
        let mut v = v_ff.clone();
        if let Some(g) = feedback {
            let (yd, yd_rate, _) = self.reference.sample(t);
            let seeded: Vec<num_dual::Dual64> = self
                .q
                .iter()
                .zip(&qdot)
                .map(|(&a, &b)| num_dual::Dual64::new(a, b))
                .collect();
            let y = self.output.evaluate(&self.chain, &seeded);
            for i in 0..v.len().min(y.len()) {
                v[i] += g.kp * (yd[i] - y[i].re) + g.kv * (yd_rate[i] - y[i].eps);
            }
        }
        let shortfall = self.drive.currents(v.as_slice(), &mut self.currents)?;
        let met = !InputMap::falls_short(&shortfall, v.as_slice());
        self.motors
            .command_currents(&self.currents)
            .map_err(|e| format!("motors: {e}"))?;
        let now = Instant::now();
        let gap = self.last_command.map(|t| now - t);
        self.last_command = Some(now);
        if gap.is_some_and(|g| g > WATCHDOG_SUSPECT) {
            self.motors.check_hardware().map_err(|e| {
                let ms = gap.map_or(0.0, |g| g.as_secs_f64() * 1e3);
                format!("motors after a {ms:.0} ms pause: {e}")
            })?;
        }
        Ok(Sample {
            q: DVector::from_column_slice(&self.q),
            v,
            met,
            shortfall,
        })
    }

    fn check_envelope(&self) -> Result<(), String> {
        let n = self.q.len();
        let seg = &self.chain.segments()[0];
        let bend = seg
            .bend_toward(&self.q, 0.0)
            .hypot(seg.bend_toward(&self.q, std::f64::consts::FRAC_PI_2));
        let e = self.config.envelope;
        if !self.q.iter().all(|x| x.is_finite()) {
            return Err(format!("estimated state {:?} is not finite", self.q));
        }
        if bend > e.max_bend {
            return Err(format!(
                "state outside the envelope: bend {bend:.3} rad > {} rad",
                e.max_bend
            ));
        }
        if self.q[n - 1].abs() > e.max_elongation {
            return Err(format!(
                "state outside the envelope: |δL| = {:.4} m > {} m",
                self.q[n - 1].abs(),
                e.max_elongation
            ));
        }
        Ok(())
    }

    fn interrupted(&self) -> Result<(), String> {
        if self.interrupt.load(Ordering::SeqCst) {
            Err("interrupted (Ctrl-C)".into())
        } else {
            Ok(())
        }
    }

    /// Holds `v` for `duration`, cycling at the period (the arm settles; the bus watchdog is fed).
    fn hold(&mut self, v: &DVector<f64>, duration: Duration) -> Result<(), String> {
        let start = Instant::now();
        let mut k = 0u32;
        while start.elapsed() < duration {
            self.interrupted()?;
            self.cycle(0.0, v, None)?;
            k += 1;
            sleep_until(start + self.config.period * k);
        }
        Ok(())
    }

    fn run_trial(
        &mut self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<PdGains>,
    ) -> Result<(TrialData, TrialTiming), Fault> {
        let fault = |stage: &str, t: f64, e: String| {
            let stage = if stage.is_empty() {
                String::new()
            } else {
                format!("{stage} ")
            };
            Fault(format!("iteration {iteration}, {stage}t = {t:.3} s: {e}"))
        };
        let p = 3;
        if feedforward.is_empty() || feedforward.iter().any(|v| v.len() != p) {
            return Err(fault(
                "before the trial,",
                0.0,
                format!("input must be {} samples of {p} values", feedforward.len()),
            ));
        }
        if let Some(earlier) = &self.faulted {
            return Err(fault(
                "before the trial,",
                0.0,
                format!("the rig stopped after an earlier fault ({earlier})"),
            ));
        }
        self.interrupted()
            .map_err(|e| fault("before the trial,", 0.0, e))?;
        // The driver turns torque on from a confirmed zero goal (never an old command).
        self.motors
            .set_torque(true)
            .map_err(|e| fault("torque on,", 0.0, e.to_string()))?;
        self.last_command = Some(Instant::now());
        self.estimator.reset();
        self.velocity.reset();
        let period = self.config.period;
        self.hold(&feedforward[0], self.config.settle)
            .map_err(|e| fault("settling,", 0.0, e))?;
        if let Some(hook) = &mut self.on_trial_start {
            hook(iteration);
        }
        let samples = feedforward.len();
        let mut q = Vec::with_capacity(samples);
        let mut input = Vec::with_capacity(samples);
        let mut unmet = 0;
        let mut shortfalls = Vec::with_capacity(samples);
        let mut starts = Vec::with_capacity(samples);
        let mut work = 0.0;
        let mut overruns = 0;
        let t0 = Instant::now();
        for (k, v_k) in feedforward.iter().enumerate() {
            let deadline = t0 + period * k as u32;
            sleep_until(deadline);
            let began = Instant::now();
            starts.push(began.duration_since(t0).as_secs_f64());
            let t = k as f64 * period.as_secs_f64();
            self.interrupted().map_err(|e| fault("", t, e))?;
            let sample = self.cycle(t, v_k, feedback).map_err(|e| fault("", t, e))?;
            let spent = began.elapsed();
            work += spent.as_secs_f64();
            if Instant::now() > deadline + period {
                overruns += 1;
            }
            unmet += usize::from(!sample.met);
            shortfalls.push(sample.shortfall);
            q.push(sample.q);
            input.push(sample.v);
        }
        // A watchdog that expired unnoticed would have zeroed the goals mid-trial.
        self.motors.check_hardware().map_err(|e| {
            fault(
                "end of the trial,",
                samples as f64 * period.as_secs_f64(),
                e.to_string(),
            )
        })?;
        let ts = period.as_secs_f64();
        let qdot = central_differences(&q, ts);
        let (mut y, mut ydot) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
        for (qk, vk) in q.iter().zip(&qdot) {
            let seeded: Vec<num_dual::Dual64> = qk
                .iter()
                .zip(vk.iter())
                .map(|(&a, &b)| num_dual::Dual64::new(a, b))
                .collect();
            let out = self.output.evaluate(&self.chain, &seeded);
            y.push(out.map(|d| d.re));
            ydot.push(out.map(|d| d.eps));
        }
        let timing = timing_of(iteration, &starts, ts, work, overruns);
        Ok((
            TrialData {
                time: (0..samples).map(|k| k as f64 * ts).collect(),
                q,
                qdot,
                y,
                ydot,
                input,
                saturated_samples: unmet,
                shortfall: ilc::Shortfall::of(&shortfalls),
                // The rig does not know its own dynamics.
                true_input_gain: None,
            },
            timing,
        ))
    }
}

fn sleep_until(deadline: Instant) {
    if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
}

fn timing_of(iteration: usize, starts: &[f64], ts: f64, work: f64, overruns: usize) -> TrialTiming {
    let samples = starts.len();
    let mut jitter: Vec<f64> = starts
        .iter()
        .enumerate()
        .map(|(k, &s)| (s - k as f64 * ts).abs())
        .collect();
    jitter.sort_by(f64::total_cmp);
    let p99 = jitter
        .get(((samples as f64 * 0.99).ceil() as usize).saturating_sub(1))
        .copied()
        .unwrap_or(0.0);
    TrialTiming {
        iteration,
        samples,
        period_mean: if samples > 1 {
            (starts[samples - 1] - starts[0]) / (samples - 1) as f64
        } else {
            0.0
        },
        jitter_p99: p99,
        jitter_max: jitter.last().copied().unwrap_or(0.0),
        overruns,
        work_mean: work / samples.max(1) as f64,
    }
}

impl<M: TendonMotorBus + Send, S: OrientationSensor + Send> Plant for Rig<M, S> {
    fn trial(
        &mut self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<PdGains>,
    ) -> Result<TrialData, PlantError> {
        // The trial loop, torque off included, on a thread of its own at real-time priority,
        // so that the caller's thread (learning updates, figures) stays ordinary.
        let looped = std::thread::scope(|scope| {
            let spawned = std::thread::Builder::new()
                .name("trial-loop".into())
                .spawn_scoped(scope, || {
                    let priority = crate::realtime_thread(crate::TRIAL_PRIORITY);
                    if !self.priority_noted {
                        self.priority_noted = true;
                        lock(&self.log).notes.push(priority.map_or_else(
                            |e| e,
                            |()| {
                                format!(
                                    "trial loop at real-time priority (SCHED_FIFO {})",
                                    crate::TRIAL_PRIORITY
                                )
                            },
                        ));
                    }
                    let result = self.run_trial(iteration, feedforward, feedback);
                    // Torque off at the end of every trial, whatever happened.
                    (result, self.motors.set_torque(false))
                });
            match spawned {
                Ok(handle) => handle.join().map_err(|panic| {
                    let what = panic
                        .downcast_ref::<String>()
                        .map(String::as_str)
                        .or_else(|| panic.downcast_ref::<&str>().copied())
                        .unwrap_or("no message");
                    format!("iteration {iteration}: the trial loop panicked ({what})")
                }),
                Err(e) => Err(format!(
                    "iteration {iteration}: the trial loop's thread could not start ({e})"
                )),
            }
        });
        // A loop that panicked or never started did not turn the torque off: do it here.
        let (result, off) =
            looped.unwrap_or_else(|message| (Err(Fault(message)), self.motors.set_torque(false)));
        match (result, off) {
            (Ok((data, timing)), Ok(())) => {
                lock(&self.log).timings.push(timing);
                std::thread::sleep(self.config.relax);
                Ok(data)
            }
            (Ok(_), Err(e)) => {
                let message = format!(
                    "iteration {iteration}: torque off after the trial FAILED ({e}): switch the motors' power off"
                );
                self.faulted.get_or_insert_with(|| message.clone());
                let mut log = lock(&self.log);
                log.faulted.get_or_insert_with(|| message.clone());
                log.notes.push(message.clone());
                Err(PlantError(message))
            }
            (Err(Fault(message)), off) => {
                let mut message = format!("{message}; torque off");
                if let Err(e) = off {
                    message.push_str(&format!(" FAILED ({e}): switch the motors' power off"));
                }
                self.faulted.get_or_insert_with(|| message.clone());
                let mut log = lock(&self.log);
                log.faulted.get_or_insert_with(|| message.clone());
                log.notes.push(message.clone());
                Err(PlantError(message))
            }
        }
    }
}

impl<M: TendonMotorBus, S: OrientationSensor> Drop for Rig<M, S> {
    fn drop(&mut self) {
        let _ = self.motors.set_torque(false);
    }
}

/// The arm's elongation at rest straight under the pre-tension: the fixed point of the `δL`
/// row of `K q + G(q) = A(q) u` at `q = [0, 0, δL]` (the model's static equilibrium).
pub fn rest_elongation(model: &Model, pretension: f64) -> Result<f64, RigError> {
    let n = model.dof();
    let m = model.inputs();
    let mut data = Data::<f64>::new(model);
    let u = vec![pretension; m];
    let k = model.stiffness()[(n - 1, n - 1)];
    if !(k > 0.0 && k.is_finite()) {
        return Err(RigError::Setup(format!(
            "the elongation stiffness κ_δL = {k} must be > 0 to hold the arm"
        )));
    }
    let mut q = vec![0.0; n];
    for _ in 0..50 {
        let g = dynamics::gravity_force(model, &mut data, &q)[n - 1];
        let a = model
            .actuation()
            .map(|act| act.matrix(model.chain(), &q))
            .map_or(0.0, |a| (0..m).map(|j| a[(n - 1, j)] * u[j]).sum::<f64>());
        let next = (a - g) / k;
        let step = (next - q[n - 1]).abs();
        q[n - 1] = next;
        if step <= 1e-12 {
            return Ok(next);
        }
    }
    Err(RigError::Setup(format!(
        "the rest elongation under {pretension} N of pre-tension did not settle (κ_δL = {k} too soft?)"
    )))
}

/// Calibration with the arm at rest and straight: holds the pre-tension for `hold` (so the
/// tendons are taut and the arm settles), averages the IMU and encoders over the last 0.5 s,
/// then turns torque off. Setting `interrupt` stops it (with torque off).
pub fn calibrate<M: TendonMotorBus, S: OrientationSensor>(
    motors: &mut CurrentLimiter<M>,
    imu: &mut S,
    drive: &TendonDrive,
    model: &Model,
    timing: (Duration, Duration),
    interrupt: &AtomicBool,
) -> Result<Calibration, RigError> {
    let (hold, period) = timing;
    let delta_l_at_rest = rest_elongation(model, drive.pretension())?;
    let m = motors.ids().len();
    let mut currents = vec![0.0; m];
    drive
        .currents(&[0.0, 0.0, 0.0], &mut currents)
        .map_err(RigError::Setup)?;
    let mut states = vec![MotorState::default(); m];
    let mut run = |motors: &mut CurrentLimiter<M>, imu: &mut S| -> Result<Calibration, RigError> {
        if interrupt.load(Ordering::SeqCst) {
            return Err(RigError::Setup("calibration interrupted (Ctrl-C)".into()));
        }
        motors.set_torque(true)?;
        let start = Instant::now();
        let average_from = hold.saturating_sub(Duration::from_millis(500));
        let (mut quat, mut pulleys, mut count) = ([0.0; 4], vec![0.0; m], 0usize);
        let mut first: Option<[f64; 4]> = None;
        let mut k = 0u32;
        while start.elapsed() < hold {
            if interrupt.load(Ordering::SeqCst) {
                return Err(RigError::Setup("calibration interrupted (Ctrl-C)".into()));
            }
            motors.command_currents(&currents)?;
            motors.read_states(&mut states)?;
            let q = imu.quaternion()?;
            if start.elapsed() >= average_from {
                // q and −q are one rotation: align signs before averaging.
                let reference = *first.get_or_insert(q);
                let dot: f64 = (0..4).map(|i| q[i] * reference[i]).sum();
                let sign = if dot < 0.0 { -1.0 } else { 1.0 };
                for i in 0..4 {
                    quat[i] += sign * q[i];
                }
                for (p, s) in pulleys.iter_mut().zip(&states) {
                    *p += s.position;
                }
                count += 1;
            }
            k += 1;
            sleep_until(start + period * k);
        }
        if count == 0 {
            return Err(RigError::Setup("calibration took no samples".into()));
        }
        let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
        Ok(Calibration {
            imu_at_rest: quat.map(|x| x / norm),
            pulleys_at_rest: pulleys.iter().map(|p| p / count as f64).collect(),
            delta_l_at_rest,
        })
    };
    let result = run(motors, imu).and_then(|c| {
        motors.check_hardware()?;
        Ok(c)
    });
    let off = motors.set_torque(false);
    let calibration = result?;
    off?;
    Ok(calibration)
}
