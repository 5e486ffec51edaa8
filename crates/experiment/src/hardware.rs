//! A scenario's learning on hardware: the real rig on two serial ports, or the whole hardware
//! path against the emulators (pseudo-terminals backed by the twin) in this process.

use crate::plan::{Scenario, load_scenario};
use crate::rig_file::RigSetup;
use anyhow::{Context, Result, anyhow};
use hardware::dynamixel::{MotorInfo, PingInfo, Protocol2, XdTendonMotors};
use hardware::serial::PortReport;
use hardware::{CurrentLimiter, FaultPlan, Mirrored};
use rig::{
    Calibration, EmulatedArm, Emulator, EmulatorConfig, Estimator, ImuMounting, Rig, RigConfig,
    RigLog, RigPorts, TendonDrive, TrialTiming,
};
use sim::Twin;
use softilc_files::{EmulatorSummary, RigSummary, TimingSummary};
use std::path::Path;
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
        /// The rig the emulators emulate (ids, models, spools, winding directions).
        rig: softilc_files::Rig,
    },
    /// The real rig.
    Rig {
        /// Motor bus port.
        motors: String,
        /// IMU port.
        imu: String,
        /// The IMU's mounting on the tip (rotation vector, rad, sensor in tip frame).
        imu_mount: [f64; 3],
        /// The rig on those ports.
        rig: softilc_files::Rig,
    },
}

impl HardwareTarget {
    /// The rig file of the target.
    pub fn rig(&self) -> &softilc_files::Rig {
        let (HardwareTarget::Emulated { rig, .. } | HardwareTarget::Rig { rig, .. }) = self;
        rig
    }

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
        input_delay_mean: t.input_delay_mean,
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

/// The tendon drive of a scenario: its model's tendons, pre-tension and limits, tendon k on
/// the rig's motor k (model and spool).
pub fn tendon_drive(scenario: &Scenario, rig: &RigSetup) -> Result<TendonDrive> {
    match scenario.input_map() {
        sim::InputMap::Tendons(map) => {
            TendonDrive::with_motors(*map, rig.motors.clone()).map_err(|e| anyhow!("{e}"))
        }
        sim::InputMap::Direct => Err(anyhow!(
            "{} is not tendon-driven: the rig needs tendons",
            scenario.robot.name
        )),
    }
}

/// `rig` checked against `model`'s tendons (their count).
pub fn rig_setup(rig: &softilc_files::Rig, model: &dynamics::Model) -> Result<RigSetup> {
    let tendons = rig::tendon_geometry(model).map_err(|e| anyhow!("{e}"))?;
    RigSetup::resolve(rig, tendons.angles.len())
}

/// The emulated arm of a plant `model` (a twin's, or a robot file's), straight at rest, with
/// the IMU mounted as `mounting` says and the motors, spools and winding directions of `rig`.
pub fn emulated_arm(
    model: &dynamics::Model,
    mounting: ImuMounting,
    rig: &RigSetup,
) -> Result<EmulatedArm> {
    let tendons = rig::tendon_geometry(model).map_err(|e| anyhow!("{e}"))?;
    let n = model.dof();
    Ok(EmulatedArm::with_motors(
        model.clone(),
        tendons,
        rig.motors.clone(),
        rig.winds.clone(),
        mounting,
        &vec![0.0; n],
    ))
}

/// The rig's devices, opened behind the drive's current limiter, and their calibration.
struct Calibrated {
    motors: CurrentLimiter<Mirrored<XdTendonMotors<serialport::TTYPort>>>,
    imu: rig::TipImu,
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
    let ranges = drive.current_ranges();
    let tops: Vec<f64> = ranges.iter().map(|&(_, hi)| hi).collect();
    let devices = rig::open_devices(ports, &tops).map_err(|e| anyhow!("opening the rig: {e}"))?;
    let mut motors = CurrentLimiter::per_motor(devices.motors, ranges)?;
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
    let model = &scenario.robot.model;
    let tendons = rig::tendon_geometry(model).map_err(|e| anyhow!("{e}"))?;
    let setup = RigSetup::resolve(target.rig(), tendons.angles.len())?;
    let drive = tendon_drive(scenario, &setup)?;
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
                emulated_arm(&twin.model, mounting, &setup)?,
                EmulatorConfig {
                    motor_fault: *motor_fault,
                    imu_fault: *imu_fault,
                    ..setup.emulator_config()
                },
            )
            .context("starting the emulators")?;
            let ports = setup.ports(emulator.motors_path(), emulator.imu_path());
            (Some(emulator), ports, "emulated")
        }
        HardwareTarget::Rig { motors, imu, .. } => (None, setup.ports(motors, imu), "rig"),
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
        drive.motors.iter().map(|m| m.pulley_radius).collect(),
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

/// A motor bus on a serial port, opened for `softilc hw scan` and `ping`.
pub struct MotorBus {
    bus: Protocol2<serialport::TTYPort>,
    /// What opening the port found (the USB latency timer, a note worth showing).
    pub report: PortReport,
}

impl MotorBus {
    /// Opens the bus on `port` at `baud` (20 ms reply timeout).
    pub fn open(port: &str, baud: u32) -> Result<Self> {
        let (link, report) = hardware::serial::open(port, baud, Duration::from_millis(20))?;
        Ok(Self {
            bus: Protocol2::new(link),
            report,
        })
    }

    /// The motors answering on ids `0..=max_id`.
    pub fn scan(&mut self, max_id: u8) -> Result<Vec<MotorInfo>> {
        Ok(hardware::dynamixel::scan(&mut self.bus, 0..=max_id)?)
    }

    /// Pings motor `id`: `None` when it did not answer.
    pub fn ping(&mut self, id: u8) -> Result<Option<PingInfo>> {
        Ok(self.bus.ping(id)?)
    }
}

/// Opens the rig's devices on `motors` and `imu` for the scenario file `scenario` and
/// calibrates (the arm at rest, straight; `interrupt` stops it with torque off): the
/// calibration and what opening the devices found.
pub fn calibrate(
    motors: &str,
    imu: &str,
    scenario: &Path,
    rig: &softilc_files::Rig,
    interrupt: &AtomicBool,
) -> Result<(Calibration, Vec<String>)> {
    let scenario = load_scenario(scenario)?;
    let setup = rig_setup(rig, &scenario.robot.model)?;
    let drive = tendon_drive(&scenario, &setup)?;
    let Calibrated {
        calibration, notes, ..
    } = open_and_calibrate(&scenario, &drive, &setup.ports(motors, imu), interrupt)?;
    Ok((calibration, notes))
}

/// Writes `calibration` to `out` as pretty JSON (its folder created).
pub fn write_calibration(calibration: &Calibration, out: &Path) -> Result<()> {
    let json = serde_json::json!({
        "imu_at_rest_wxyz": calibration.imu_at_rest,
        "pulleys_at_rest_rad": calibration.pulleys_at_rest,
        "delta_l_at_rest_m": calibration.delta_l_at_rest,
    });
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(out, serde_json::to_vec_pretty(&json)?)
        .with_context(|| format!("writing {}", out.display()))
}
