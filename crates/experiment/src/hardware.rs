//! A scenario's learning on hardware: the real rig on two serial ports, or the whole hardware
//! path against the emulators (pseudo-terminals backed by the twin) in this process.

use crate::plan::{Scenario, load_scenario};
use anyhow::{Context, Result, anyhow};
use hardware::bno055::Bno055;
use hardware::dynamixel::XdTendonMotors;
use hardware::{CurrentLimiter, FaultPlan};
use rig::{
    Calibration, EmulatedArm, Emulator, EmulatorConfig, Estimator, ImuMounting, MotorModel, Rig,
    RigConfig, RigLog, RigPorts, TendonDrive, TrialTiming,
};
use sim::Twin;
use softilc_files::{EmulatorSummary, RigSummary, TimingSummary, load_robot};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Where a run's trials happen when not on the pure simulation.
#[derive(Debug, Clone, PartialEq)]
pub enum HardwareTarget {
    /// The emulated motors and IMU, backed by the scenario's twin, driven through the drivers.
    Emulated {
        /// A fault the motor bus injects.
        motor_fault: Option<FaultPlan>,
        /// A fault the IMU injects.
        imu_fault: Option<FaultPlan>,
        /// The IMU's mounting on the tip, a rotation vector (rad) of the sensor frame in
        /// the tip frame; the emulated IMU is mounted so, and the estimator assumes it.
        imu_mount: [f64; 3],
    },
    /// The real rig.
    Rig {
        /// Motor bus port.
        motors: String,
        /// IMU port.
        imu: String,
        /// The IMU's mounting on the tip (rotation vector, rad, sensor in tip frame).
        imu_mount: [f64; 3],
    },
}

impl HardwareTarget {
    /// `R_TS`, the sensor frame in the tip frame.
    pub fn imu_mount(&self) -> nalgebra::UnitQuaternion<f64> {
        let (HardwareTarget::Emulated { imu_mount, .. } | HardwareTarget::Rig { imu_mount, .. }) =
            self;
        nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::from(*imu_mount))
    }
}

/// One trial's timing as `summary.json` holds it.
fn timing_summary(trial: usize, t: &TrialTiming) -> TimingSummary {
    TimingSummary {
        trial,
        iteration: t.iteration,
        samples: t.samples,
        period_mean: t.period_mean,
        jitter_p99: t.jitter_p99,
        jitter_max: t.jitter_max,
        overruns: t.overruns,
        work_mean: t.work_mean,
    }
}

/// An opened rig (real or emulated) ready to run trials. The rig turns its torque off when
/// dropped, which must reach the emulator: however the session ends (done, an error, a
/// panic), the rig goes first and the emulator stops after it.
pub(crate) struct Session {
    /// The rig as a plant; `None` once released.
    pub(crate) plant: Option<Box<dyn ilc::Plant + Send>>,
    pub(crate) log: Arc<Mutex<RigLog>>,
    pub(crate) emulator: Option<Emulator>,
    pub(crate) summary: RigSummary,
}

impl Session {
    /// Drops the rig (torque off); the emulator, if any, keeps running until the session ends.
    pub(crate) fn release_rig(&mut self) {
        self.plant = None;
    }

    /// `summary` with the latest timings, notes and emulator figures.
    pub(crate) fn snapshot(&self) -> RigSummary {
        snapshot_of(&self.summary, &self.log, self.emulator.as_ref())
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.release_rig();
        if let Some(emulator) = self.emulator.take() {
            emulator.stop();
        }
    }
}

/// `base` with the latest timings, notes and emulator figures.
pub(crate) fn snapshot_of(
    base: &RigSummary,
    log: &Mutex<RigLog>,
    emulator: Option<&Emulator>,
) -> RigSummary {
    let mut s = base.clone();
    let log = log
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    s.trials = log
        .timings
        .iter()
        .enumerate()
        .map(|(trial, t)| timing_summary(trial, t))
        .collect();
    s.notes.extend(log.notes.iter().cloned());
    if let Some(e) = emulator {
        let stats = e.stats();
        s.emulator = Some(EmulatorSummary {
            realtime_margin: stats.margin(),
            worst_step: stats.worst_step,
            worst_lag: stats.worst_lag,
        });
        if let Some(err) = e.error() {
            s.notes.push(err);
        }
    }
    s
}

/// The tendon drive of a scenario: its model's tendons, pre-tension and limits.
pub fn tendon_drive(scenario: &Scenario) -> Result<TendonDrive> {
    match scenario.input_map() {
        sim::InputMap::Tendons {
            p,
            pretension,
            limits,
        } => Ok(TendonDrive::new(
            p,
            pretension,
            limits,
            MotorModel::default(),
        )),
        sim::InputMap::Direct => Err(anyhow!(
            "{} is not tendon-driven: the rig needs tendons",
            scenario.robot.name
        )),
    }
}

/// The emulated arm of a plant `model` (a twin's, or a robot file's), straight at rest, with
/// the IMU mounted as `mounting` says.
pub fn emulated_arm(model: &dynamics::Model, mounting: ImuMounting) -> Result<EmulatedArm> {
    let tendons = rig::tendon_geometry(model).map_err(|e| anyhow!("{e}"))?;
    let n = model.dof();
    Ok(EmulatedArm::new(
        model.clone(),
        tendons,
        MotorModel::default(),
        mounting,
        &vec![0.0; n],
    ))
}

/// The rig's devices, opened behind the drive's current limiter, and their calibration.
struct Calibrated {
    motors: CurrentLimiter<XdTendonMotors<serialport::TTYPort>>,
    imu: Bno055<serialport::TTYPort>,
    calibration: Calibration,
    /// What opening the devices found.
    notes: Vec<String>,
    /// The control period (the scenario's sample period).
    period: Duration,
}

/// Opens the devices on `ports` for `scenario` and calibrates (the arm at rest, straight):
/// what a hardware run and `softilc hw calibrate` share.
fn open_and_calibrate(
    scenario: &Scenario,
    drive: &TendonDrive,
    ports: &RigPorts,
    interrupt: &AtomicBool,
) -> Result<Calibrated> {
    let period = Duration::from_secs_f64(scenario.spec.simulation.sample_period);
    if period < Duration::from_millis(10) {
        return Err(anyhow!(
            "{}: sample_period {} s is faster than the BNO055's 100 Hz fusion rate; the rig needs >= 0.01 s",
            scenario.path.display(),
            scenario.spec.simulation.sample_period
        ));
    }
    let (lo, hi) = drive.current_range();
    let devices = rig::open_devices(ports, hi).map_err(|e| anyhow!("opening the rig: {e}"))?;
    let mut motors = CurrentLimiter::new(devices.motors, lo, hi)?;
    let mut imu = devices.imu;
    let calibration = rig::calibrate(
        &mut motors,
        &mut imu,
        drive,
        &scenario.robot.model,
        (Duration::from_secs(3), period),
        interrupt,
    )
    .map_err(|e| anyhow!("calibration: {e}"))?;
    Ok(Calibrated {
        motors,
        imu,
        calibration,
        notes: devices.notes,
        period,
    })
}

/// Opens the target's devices, calibrates (the arm must be at rest and straight) and returns
/// the rig as a plant for `scenario`.
pub(crate) fn open_session(
    scenario: &Scenario,
    twin: &Twin,
    target: &HardwareTarget,
    interrupt: Arc<AtomicBool>,
) -> Result<Session> {
    let drive = tendon_drive(scenario)?;
    let model = &scenario.robot.model;
    let tendons = rig::tendon_geometry(model).map_err(|e| anyhow!("{e}"))?;
    let (emulator, ports, mode) = match target {
        HardwareTarget::Emulated {
            motor_fault,
            imu_fault,
            ..
        } => {
            let mounting = ImuMounting {
                sensor_in_tip: target.imu_mount(),
                ..ImuMounting::default()
            };
            let emulator = Emulator::start(
                emulated_arm(&twin.model, mounting)?,
                EmulatorConfig {
                    motor_fault: *motor_fault,
                    imu_fault: *imu_fault,
                    ..EmulatorConfig::default()
                },
            )
            .context("starting the emulators")?;
            let ports = RigPorts::new(emulator.motors_path(), emulator.imu_path());
            (Some(emulator), ports, "emulated")
        }
        HardwareTarget::Rig { motors, imu, .. } => (None, RigPorts::new(motors, imu), "rig"),
    };
    let Calibrated {
        motors,
        imu,
        calibration,
        mut notes,
        period,
    } = open_and_calibrate(scenario, &drive, &ports, &interrupt)?;
    notes.push(
        rig::lock_memory().map_or_else(|e| e, |()| "process memory locked (mlockall)".into()),
    );
    let estimator = Estimator::new(
        tendons,
        drive.motor.pulley_radius,
        target.imu_mount(),
        calibration,
    )
    .map_err(|e| anyhow!("{e}"))?;
    let mut rig = Rig::new(
        motors.into_inner(),
        imu,
        estimator,
        drive,
        model,
        scenario.robot.output.clone(),
        scenario.trajectory(),
        RigConfig {
            period,
            ..RigConfig::default()
        },
    )
    .map_err(|e| anyhow!("{e}"))?
    .with_interrupt(interrupt);
    if let Some(e) = &emulator {
        // The emulated operator: the scenario's hits, timed from each trial's first sample.
        let pusher = e.pusher();
        let hits = twin.differences.hits.clone();
        rig = rig.on_trial_start(move |iteration| {
            for h in hits.iter().filter(|h| h.iterations.contains(&iteration)) {
                pusher.push_in(h.start, h.end - h.start, h.force);
            }
        });
    }
    let log = rig.log();
    Ok(Session {
        plant: Some(Box::new(rig)),
        log,
        summary: RigSummary {
            mode: mode.into(),
            motors: ports.motors.clone(),
            imu: ports.imu.clone(),
            notes,
            trials: Vec::new(),
            emulator: None,
        },
        emulator,
    })
}

/// `softilc emulate`: the rig's devices on two pseudo-terminals until `stop` is set.
pub fn emulate(
    robot: &std::path::Path,
    config: rig::EmulatorConfig,
    mounting: ImuMounting,
    stop: &AtomicBool,
) -> Result<()> {
    use std::io::Write as _;
    let robot = load_robot(robot)?;
    let arm = emulated_arm(&robot.model, mounting).with_context(|| robot.name.clone())?;
    if let Err(e) = rig::lock_memory() {
        eprintln!("softilc emulate: {e}");
    }
    let emulator = Emulator::start(arm, config).context("starting the emulators")?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "motors {}", emulator.motors_path())?;
        writeln!(out, "imu {}", emulator.imu_path())?;
        out.flush()?;
    }
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
        if let Some(e) = emulator.error() {
            return Err(anyhow!("{e}"));
        }
    }
    let stats = emulator.stop();
    eprintln!(
        "emulator: {:.1} s simulated, real-time margin {:.1}x, worst physics step {:.2} ms",
        stats.simulated,
        stats.margin(),
        stats.worst_step * 1e3
    );
    Ok(())
}

/// What `softilc hw` does.
#[derive(Debug, Clone)]
pub enum HwRequest {
    /// List the motors on a bus.
    Scan {
        /// Port.
        port: String,
        /// Highest id tried.
        max_id: u8,
    },
    /// Ping one motor.
    Ping {
        /// Port.
        port: String,
        /// Id.
        id: u8,
    },
    /// Calibrate, writing the result as JSON.
    Calibrate {
        /// Motors' port.
        port: String,
        /// IMU's port.
        imu: String,
        /// Scenario (robot, pre-tension, limits).
        scenario: std::path::PathBuf,
        /// Output file.
        out: std::path::PathBuf,
    },
}

/// `softilc hw …`; `interrupt` (Ctrl-C) stops a calibration with torque off.
pub fn hw_command(request: HwRequest, interrupt: &AtomicBool) -> Result<()> {
    use hardware::dynamixel::{Protocol2, scan};
    let open_bus = |port: &str| -> Result<Protocol2<serialport::TTYPort>> {
        let (link, report) = hardware::serial::open(port, 1_000_000, Duration::from_millis(20))?;
        match report.latency_timer_ms {
            Some(ms) => println!("{port}: USB latency timer {ms} ms"),
            None => println!("{port}: no USB latency timer (not a usb-serial adapter)"),
        }
        if let Some(note) = report.note {
            println!("{note}");
        }
        Ok(Protocol2::new(link))
    };
    match request {
        HwRequest::Scan { port, max_id } => {
            let mut bus = open_bus(&port)?;
            let found = scan(&mut bus, 0..=max_id)?;
            if found.is_empty() {
                println!("no motor answered on ids 0-{max_id}");
            }
            for m in found {
                println!(
                    "id {:3}  model {:5}  firmware {:3}  return delay {:4} us  operating mode {}  torque {}  hardware error 0x{:02x}",
                    m.id,
                    m.model_number,
                    m.firmware,
                    m.return_delay_us,
                    m.operating_mode,
                    if m.torque_enabled { "on" } else { "off" },
                    m.hardware_error
                );
            }
        }
        HwRequest::Ping { port, id } => {
            let mut bus = open_bus(&port)?;
            match bus.ping(id)? {
                Some(info) => println!(
                    "id {}: model {}, firmware {}",
                    info.id, info.model_number, info.firmware
                ),
                None => anyhow::bail!("motor {id} on {port} did not answer"),
            }
        }
        HwRequest::Calibrate {
            port,
            imu,
            scenario,
            out,
        } => {
            let scenario = load_scenario(&scenario)?;
            let drive = tendon_drive(&scenario)?;
            let Calibrated {
                calibration: c,
                notes,
                ..
            } = open_and_calibrate(&scenario, &drive, &RigPorts::new(port, imu), interrupt)?;
            for note in &notes {
                println!("{note}");
            }
            let json = serde_json::json!({
                "imu_at_rest_wxyz": c.imu_at_rest,
                "pulleys_at_rest_rad": c.pulleys_at_rest,
                "delta_l_at_rest_m": c.delta_l_at_rest,
            });
            if let Some(dir) = out.parent() {
                std::fs::create_dir_all(dir)?;
            }
            std::fs::write(&out, serde_json::to_vec_pretty(&json)?)
                .with_context(|| format!("writing {}", out.display()))?;
            println!("calibration written to {}", out.display());
        }
    }
    Ok(())
}
