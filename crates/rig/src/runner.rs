//! The real-time trial runner: the rig as an [`ilc::Plant`].
//!
//! One trial: torque on, hold the first input for `settle` (the arm comes to the trial's
//! start), then every `period` read the motors and the IMU, estimate `q`, check the envelope,
//! and command `v_k` (plus PD feedback) as tensions → currents through the current limiter;
//! torque off at the end and `relax` with the arm at rest. Any device error, a state outside
//! the envelope, or an interrupt ends the trial with torque off.

use crate::estimate::{Calibration, Estimator, VelocityFilter, central_differences};
use crate::motor::MotorModel;
use actuation::{TensionLimits, TensionMap};
use dynamics::{Data, Model};
use hardware::{CurrentLimiter, DeviceError, MotorState, OrientationSensor, TendonMotorBus};
use ilc::{PdGains, Plant, PlantError, TrialData};
use kinematics::{Chain, OutputMap};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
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

/// From the controller's `v = [τx, τy, fz]` to motor currents: the tensions the twin applies
/// ([`sim::InputMap::Tendons`]: every realisable wrench exactly, within the limits), then
/// through the motor model. Model, twin and rig share the one map.
#[derive(Debug, Clone)]
pub struct TendonDrive {
    /// `v → u` (must be `InputMap::Tendons`).
    pub inputs: InputMap,
    /// Number of tendons.
    pub tendons: usize,
    /// Motor and pulley of each tendon, in order.
    pub motors: Vec<MotorModel>,
}

impl TendonDrive {
    /// A drive for the tendons of `map` (its `P`, pre-tension and limits), every one on the
    /// same `motor`.
    pub fn new(map: TensionMap, motor: MotorModel) -> Self {
        let motors = vec![motor; map.tendons()];
        Self {
            tendons: map.tendons(),
            inputs: InputMap::Tendons(Box::new(map)),
            motors,
        }
    }

    /// A drive for the tendons of `map`, tendon k on `motors[k]` (a rig file's models and
    /// spools); fails unless there is one motor per tendon.
    pub fn with_motors(map: TensionMap, motors: Vec<MotorModel>) -> Result<Self, String> {
        if motors.len() != map.tendons() {
            return Err(format!(
                "{} motors for {} tendons: one motor per tendon",
                motors.len(),
                map.tendons()
            ));
        }
        Ok(Self {
            tendons: map.tendons(),
            inputs: InputMap::Tendons(Box::new(map)),
            motors,
        })
    }

    /// Tension limits (N).
    pub fn limits(&self) -> TensionLimits {
        match &self.inputs {
            InputMap::Tendons(map) => map.limits(),
            InputMap::Direct => TensionLimits { min: 0.0, max: 0.0 },
        }
    }

    /// Pre-tension `ū` (N).
    pub fn pretension(&self) -> f64 {
        match &self.inputs {
            InputMap::Tendons(map) => map.pretension(),
            InputMap::Direct => 0.0,
        }
    }

    /// Each tendon's current range `[i(T_min), i(T_max)]` (A) that the limiter enforces.
    pub fn current_ranges(&self) -> Vec<(f64, f64)> {
        let l = self.limits();
        (self.motors.iter())
            .map(|m| (m.current_for(l.min), m.current_for(l.max)))
            .collect()
    }

    /// The largest current (A) any tendon's range reaches.
    pub fn max_current(&self) -> f64 {
        (self.current_ranges().iter()).fold(0.0, |top, &(_, hi)| f64::max(top, hi))
    }

    /// Number of controller inputs `v` (3 for `P` of m × 3).
    pub fn controls(&self) -> usize {
        self.inputs.controls(self.tendons)
    }

    /// Currents (A) for `v`; returns what the tension limits cost of the request,
    /// `v − W (u − ū)` ([`InputMap::shortfall`]: zero unless a limit binds and costs wrench).
    /// The current limiter's range is the tension limits' own, so it clips nothing more.
    pub fn currents(&self, v: &[f64], out: &mut [f64]) -> Result<DVector<f64>, String> {
        let mut shortfall = DVector::zeros(v.len());
        self.currents_into(v, out, &mut ShortfallMap::new(&self.inputs), &mut shortfall)?;
        Ok(shortfall)
    }

    /// Fails unless the drive maps `inputs` controller inputs to `currents` tendon currents.
    fn check_request(&self, inputs: usize, currents: usize) -> Result<(), String> {
        if !matches!(self.inputs, InputMap::Tendons(_)) {
            return Err("the rig needs tendon actuation".into());
        }
        if inputs != self.controls() || currents != self.tendons {
            return Err(format!(
                "{inputs} inputs and {currents} currents for a drive of {} inputs and {} tendons",
                self.controls(),
                self.tendons
            ));
        }
        Ok(())
    }

    /// [`TendonDrive::currents`] with the shortfall into `shortfall` (as long as `v`), through
    /// `map` made for this drive: allocates nothing.
    fn currents_into(
        &self,
        v: &[f64],
        out: &mut [f64],
        map: &mut ShortfallMap,
        shortfall: &mut DVector<f64>,
    ) -> Result<(), String> {
        self.check_request(v.len(), out.len())?;
        self.inputs.apply(v, out);
        map.write(v, out, shortfall);
        for (o, motor) in out.iter_mut().zip(&self.motors) {
            *o = motor.current_for(*o);
        }
        Ok(())
    }
}

/// [`InputMap::shortfall`] without allocating: `W` is computed once, not per call, and the
/// products go to buffers of their own.
#[derive(Debug, Clone)]
struct ShortfallMap {
    /// `W = P⁺` (p × m); `None` without tendons or for a `P` without full column rank.
    wrench: Option<DMatrix<f64>>,
    /// `ū` (N).
    pretension: f64,
    /// `u − ū` (N), m entries.
    above: DVector<f64>,
    /// `W (u − ū)`, p entries.
    delivered: DVector<f64>,
}

impl ShortfallMap {
    fn new(inputs: &InputMap) -> Self {
        let wrench = inputs.wrench_map();
        let (p, m) = wrench.as_ref().map_or((0, 0), DMatrix::shape);
        let pretension = match inputs {
            InputMap::Tendons(map) => map.pretension(),
            InputMap::Direct => 0.0,
        };
        Self {
            wrench,
            pretension,
            above: DVector::zeros(m),
            delivered: DVector::zeros(p),
        }
    }

    /// `out = v − W (u − ū)`, or `0 · v` where [`InputMap::shortfall`] gives that (direct
    /// actuation, rank-deficient `P`, `u` of another length).
    fn write(&mut self, v: &[f64], u: &[f64], out: &mut DVector<f64>) {
        match &self.wrench {
            Some(w) if w.ncols() == u.len() && w.nrows() == v.len() => {
                for (a, &x) in self.above.iter_mut().zip(u) {
                    *a = x - self.pretension;
                }
                // `mul_to` is what `W * x` computes, into a buffer.
                w.mul_to(&self.above, &mut self.delivered);
                for ((o, &x), &d) in out.iter_mut().zip(v).zip(self.delivered.iter()) {
                    *o = x - d;
                }
            }
            _ => {
                for (o, &x) in out.iter_mut().zip(v) {
                    *o = x * 0.0;
                }
            }
        }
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
    /// Mean time from the encoders' read to the command written (s): how long after the
    /// configuration recorded for a period its tensions start (identification's input delay).
    pub input_delay_mean: f64,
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
    /// The tensions sent (N): the goal currents after the motors' register resolution,
    /// through each tendon's motor and spool.
    pub tensions: DVector<f64>,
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
    buffers: CycleBuffers,
    velocity: VelocityFilter,
    /// The fault that ended an earlier trial: the rig runs no more trials after one.
    faulted: Option<String>,
    /// When the motors were last commanded (their watchdog counts from there).
    last_command: Option<Instant>,
    /// When the encoders were last read (a period's command lands this long after them).
    last_sensed: Option<Instant>,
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

/// Everything a cycle writes, sized at set-up (m motors, n coordinates, p inputs and
/// outputs) and reused: a cycle allocates nothing.
#[derive(Debug, Clone)]
struct CycleBuffers {
    /// Motor states and their shaft angles (rad).
    states: Vec<MotorState>,
    pulleys: Vec<f64>,
    /// Goal currents (A).
    currents: Vec<f64>,
    /// Filtered `q̇`.
    qdot: Vec<f64>,
    /// `q + q̇ ε`, and the output `y + ẏ ε` it maps to.
    seeded: Vec<Dual64>,
    output: Vec<Dual64>,
    /// The reference `(y_d, ẏ_d, ÿ_d)` at the cycle's time.
    reference: (DVector<f64>, DVector<f64>, DVector<f64>),
    shortfall: ShortfallMap,
    /// What the cycle returns.
    sample: Sample,
}

impl CycleBuffers {
    fn new(motors: usize, dof: usize, outputs: usize, drive: &TendonDrive) -> Self {
        let zeros = || DVector::zeros(outputs);
        Self {
            states: vec![MotorState::default(); motors],
            pulleys: vec![0.0; motors],
            currents: vec![0.0; motors],
            qdot: vec![0.0; dof],
            seeded: vec![Dual64::from(0.0); dof],
            output: vec![Dual64::from(0.0); outputs],
            reference: (zeros(), zeros(), zeros()),
            shortfall: ShortfallMap::new(&drive.inputs),
            sample: Sample {
                q: DVector::zeros(dof),
                v: zeros(),
                met: true,
                shortfall: zeros(),
                tensions: DVector::zeros(motors),
            },
        }
    }
}

/// `y` and `ẏ = ∂h/∂q q̇` by one dual pass of `output` at `(q, q̇)`, into `out` (`y + ẏ ε`),
/// through `seeded` (as long as `q`).
fn output_and_rate(
    output: &OutputMap,
    chain: &Chain,
    (q, qdot): (&[f64], &[f64]),
    seeded: &mut [Dual64],
    out: &mut [Dual64],
) {
    for ((d, &a), &b) in seeded.iter_mut().zip(q).zip(qdot) {
        *d = Dual64::new(a, b);
    }
    output.evaluate_into(chain, seeded, out);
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
    /// the learning model `model` with output `output` tracking `reference`. Fails unless
    /// there is one motor per tendon and the drive's inputs, the output map and the reference
    /// have one dimension `p`; every buffer a cycle needs is allocated here.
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
        let chain = model.chain().clone();
        let p = output.dim(&chain);
        if reference.dim() != p || drive.controls() != p {
            return Err(RigError::Setup(format!(
                "a reference of {} outputs and a drive of {} inputs for an output map of {p}",
                reference.dim(),
                drive.controls()
            )));
        }
        let n = model.dof();
        Ok(Self {
            motors: CurrentLimiter::per_motor(motors, drive.current_ranges())?,
            imu,
            estimator,
            chain,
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
            buffers: CycleBuffers::new(m, n, p, &drive),
            drive,
            faulted: None,
            last_command: None,
            last_sensed: None,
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

    /// The IMU.
    pub fn imu_mut(&mut self) -> &mut S {
        &mut self.imu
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
    /// `t`). This is the runner's whole per-cycle work besides sleeping; it allocates
    /// nothing (the sample returned is the rig's own, overwritten by the next cycle).
    pub fn cycle(
        &mut self,
        t: f64,
        v_ff: &DVector<f64>,
        feedback: Option<PdGains>,
    ) -> Result<&Sample, String> {
        self.estimate()?;
        let b = &mut self.buffers;
        b.qdot
            .copy_from_slice(self.velocity.update(b.sample.q.as_slice()));
        self.drive.check_request(v_ff.len(), b.currents.len())?;
        b.sample.v.copy_from(v_ff);
        if let Some(gains) = feedback {
            self.add_feedback(t, gains);
        }
        self.command()?;
        Ok(&self.buffers.sample)
    }

    /// Reads the motors and the IMU, estimates `q` into the sample and checks the envelope.
    fn estimate(&mut self) -> Result<(), String> {
        let b = &mut self.buffers;
        self.motors
            .read_states(&mut b.states)
            .map_err(|e| format!("motors: {e}"))?;
        self.last_sensed = Some(Instant::now());
        let wxyz = self.imu.quaternion().map_err(|e| format!("IMU: {e}"))?;
        for (p, s) in b.pulleys.iter_mut().zip(&b.states) {
            *p = s.position;
        }
        self.estimator
            .configuration(wxyz, &b.pulleys, b.sample.q.as_mut_slice())
            .map_err(|e| format!("state estimation: {e}"))?;
        self.check_envelope()
    }

    /// `v += k_p (y_d − y) + k_v (ẏ_d − ẏ)` on the reference at `t` (s).
    fn add_feedback(&mut self, t: f64, gains: PdGains) {
        let b = &mut self.buffers;
        let (yd, yd_rate, yd_accel) = &mut b.reference;
        self.reference.sample_into(t, yd, yd_rate, yd_accel);
        let state = (b.sample.q.as_slice(), b.qdot.as_slice());
        output_and_rate(
            &self.output,
            &self.chain,
            state,
            &mut b.seeded,
            &mut b.output,
        );
        for (i, y) in b.output.iter().enumerate() {
            b.sample.v[i] += gains.kp * (yd[i] - y.re) + gains.kv * (yd_rate[i] - y.eps);
        }
    }

    /// Sends the sample's `v` as currents (recording the shortfall), and after a long gap
    /// asks the motors whether their watchdog expired in it.
    fn command(&mut self) -> Result<(), String> {
        let b = &mut self.buffers;
        let v = b.sample.v.as_slice();
        self.drive.currents_into(
            v,
            &mut b.currents,
            &mut b.shortfall,
            &mut b.sample.shortfall,
        )?;
        b.sample.met = !InputMap::falls_short(&b.sample.shortfall, v);
        self.motors
            .command_currents(&b.currents)
            .map_err(|e| format!("motors: {e}"))?;
        for (k, (sent, motor)) in (b.sample.tensions.iter_mut())
            .zip(&self.drive.motors)
            .enumerate()
        {
            *sent = motor.tension(self.motors.sent_current(k, b.currents[k]));
        }
        let now = Instant::now();
        let gap = self.last_command.map(|t| now - t);
        self.last_command = Some(now);
        if gap.is_some_and(|g| g > WATCHDOG_SUSPECT) {
            self.motors.check_hardware().map_err(|e| {
                let ms = gap.map_or(0.0, |g| g.as_secs_f64() * 1e3);
                format!("motors after a {ms:.0} ms pause: {e}")
            })?;
        }
        Ok(())
    }

    fn check_envelope(&self) -> Result<(), String> {
        let q = self.buffers.sample.q.as_slice();
        let n = q.len();
        let seg = &self.chain.segments()[0];
        let bend = seg
            .bend_toward(q, 0.0)
            .hypot(seg.bend_toward(q, std::f64::consts::FRAC_PI_2));
        let e = self.config.envelope;
        if !q.iter().all(|x| x.is_finite()) {
            return Err(format!("estimated state {q:?} is not finite"));
        }
        if bend > e.max_bend {
            return Err(format!(
                "state outside the envelope: bend {bend:.3} rad > {} rad",
                e.max_bend
            ));
        }
        if q[n - 1].abs() > e.max_elongation {
            return Err(format!(
                "state outside the envelope: |δL| = {:.4} m > {} m",
                q[n - 1].abs(),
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

    /// Checks the input, turns torque on and holds the first input for `settle`; then the
    /// trial-start hook runs.
    fn start_trial(&mut self, iteration: usize, feedforward: &[DVector<f64>]) -> Result<(), Fault> {
        let before = |e: String| fault(iteration, "before the trial,", 0.0, e);
        let p = self.buffers.sample.v.len();
        if feedforward.is_empty() || feedforward.iter().any(|v| v.len() != p) {
            return Err(before(format!(
                "input must be {} samples of {p} values",
                feedforward.len()
            )));
        }
        if let Some(earlier) = &self.faulted {
            return Err(before(format!(
                "the rig stopped after an earlier fault ({earlier})"
            )));
        }
        self.interrupted().map_err(before)?;
        // The driver turns torque on from a confirmed zero goal (never an old command).
        self.motors
            .set_torque(true)
            .map_err(|e| fault(iteration, "torque on,", 0.0, e.to_string()))?;
        self.last_command = Some(Instant::now());
        self.estimator.reset();
        self.velocity.reset();
        self.hold(&feedforward[0], self.config.settle)
            .map_err(|e| fault(iteration, "settling,", 0.0, e))?;
        if let Some(hook) = &mut self.on_trial_start {
            hook(iteration);
        }
        Ok(())
    }

    fn run_trial(
        &mut self,
        iteration: usize,
        feedforward: &[DVector<f64>],
        feedback: Option<PdGains>,
    ) -> Result<(TrialData, TrialTiming), Fault> {
        self.start_trial(iteration, feedforward)?;
        let period = self.config.period;
        let ts = period.as_secs_f64();
        let mut record = Recording::new(
            feedforward.len(),
            self.buffers.sample.q.len(),
            feedforward[0].len(),
            self.buffers.sample.tensions.len(),
        );
        let t0 = Instant::now();
        for (k, v_k) in feedforward.iter().enumerate() {
            let deadline = t0 + period * k as u32;
            sleep_until(deadline);
            let began = Instant::now();
            record.starts.push(began.duration_since(t0).as_secs_f64());
            let t = k as f64 * ts;
            self.interrupted().map_err(|e| fault(iteration, "", t, e))?;
            let sample = self
                .cycle(t, v_k, feedback)
                .map_err(|e| fault(iteration, "", t, e))?;
            let spent = began.elapsed();
            let overran = Instant::now() > deadline + period;
            record.keep(k, sample);
            if let (Some(sensed), Some(commanded)) = (self.last_sensed, self.last_command) {
                record.delay += commanded.saturating_duration_since(sensed).as_secs_f64();
            }
            record.work += spent.as_secs_f64();
            record.overruns += usize::from(overran);
        }
        // A watchdog that expired unnoticed would have zeroed the goals mid-trial.
        let end = record.samples() as f64 * ts;
        self.motors
            .check_hardware()
            .map_err(|e| fault(iteration, "end of the trial,", end, e.to_string()))?;
        let mut timing = timing_of(iteration, &record.starts, ts, record.work, record.overruns);
        timing.input_delay_mean = record.delay / record.samples().max(1) as f64;
        Ok((self.trial_data(record, ts), timing))
    }

    /// The recorded trial as the learning takes it: `q̇` by central differences, `y` and `ẏ`
    /// through the output map.
    fn trial_data(&mut self, record: Recording, ts: f64) -> TrialData {
        let samples = record.samples();
        let qdot = central_differences(&record.q, ts);
        let (mut y, mut ydot) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
        let b = &mut self.buffers;
        for (qk, vk) in record.q.iter().zip(&qdot) {
            let state = (qk.as_slice(), vk.as_slice());
            output_and_rate(
                &self.output,
                &self.chain,
                state,
                &mut b.seeded,
                &mut b.output,
            );
            y.push(DVector::from_iterator(
                b.output.len(),
                b.output.iter().map(|d| d.re),
            ));
            ydot.push(DVector::from_iterator(
                b.output.len(),
                b.output.iter().map(|d| d.eps),
            ));
        }
        TrialData {
            time: (0..samples).map(|k| k as f64 * ts).collect(),
            q: record.q,
            qdot,
            y,
            ydot,
            input: record.input,
            saturated_samples: record.unmet,
            shortfall: ilc::Shortfall::of(&record.shortfalls),
            // The rig does not know its own dynamics.
            true_input_gain: None,
            applied: Some(record.tensions),
        }
    }
}

/// The fault of `iteration` at `stage` ("settling,"; empty in the loop) and time `t` (s).
fn fault(iteration: usize, stage: &str, t: f64, e: impl std::fmt::Display) -> Fault {
    let stage = if stage.is_empty() {
        String::new()
    } else {
        format!("{stage} ")
    };
    Fault(format!("iteration {iteration}, {stage}t = {t:.3} s: {e}"))
}

/// A trial's samples, allocated before its first period: the loop copies each cycle's
/// sample into place and allocates nothing.
struct Recording {
    q: Vec<DVector<f64>>,
    input: Vec<DVector<f64>>,
    shortfalls: Vec<DVector<f64>>,
    tensions: Vec<DVector<f64>>,
    /// Start of each cycle since the first (s).
    starts: Vec<f64>,
    unmet: usize,
    /// Total time of the cycles' work (s).
    work: f64,
    /// Total time from the encoders' read to the command, over the cycles (s).
    delay: f64,
    overruns: usize,
}

impl Recording {
    fn new(samples: usize, dof: usize, inputs: usize, tendons: usize) -> Self {
        Self {
            q: vec![DVector::zeros(dof); samples],
            input: vec![DVector::zeros(inputs); samples],
            shortfalls: vec![DVector::zeros(inputs); samples],
            tensions: vec![DVector::zeros(tendons); samples],
            starts: Vec::with_capacity(samples),
            unmet: 0,
            work: 0.0,
            delay: 0.0,
            overruns: 0,
        }
    }

    fn samples(&self) -> usize {
        self.q.len()
    }

    /// Copies sample `k`.
    fn keep(&mut self, k: usize, sample: &Sample) {
        self.unmet += usize::from(!sample.met);
        self.q[k].copy_from(&sample.q);
        self.input[k].copy_from(&sample.v);
        self.shortfalls[k].copy_from(&sample.shortfall);
        self.tensions[k].copy_from(&sample.tensions);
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
        input_delay_mean: 0.0,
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
