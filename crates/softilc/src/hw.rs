//! `softilc emulate` and `softilc hw …`: the library's hardware functions, and what the
//! command line prints of them.

use anyhow::{Context, Result, anyhow};
use hardware::dynamixel::MotorInfo;
use rig::{Emulator, EmulatorConfig, ImuMounting};
use softilc_experiment::{MotorBus, emulated_arm};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// `softilc emulate`: the rig's devices on two pseudo-terminals until `stop` is set. Prints
/// the ports (`motors PATH`, `imu PATH`) on stdout, warnings and the emulator's figures on
/// stderr.
pub fn emulate(
    robot: &Path,
    config: EmulatorConfig,
    mounting: ImuMounting,
    stop: &AtomicBool,
) -> Result<()> {
    let robot = softilc_files::load_robot(robot)?;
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
    while !stop.load(Ordering::SeqCst) {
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
        scenario: PathBuf,
        /// Output file.
        out: PathBuf,
    },
}

/// `softilc hw …`; `interrupt` (Ctrl-C) stops a calibration with torque off.
pub fn hw_command(request: HwRequest, interrupt: &AtomicBool) -> Result<()> {
    match request {
        HwRequest::Scan { port, max_id } => {
            let found = open_bus(&port)?.scan(max_id)?;
            if found.is_empty() {
                println!("no motor answered on ids 0-{max_id}");
            }
            found.iter().for_each(print_motor);
        }
        HwRequest::Ping { port, id } => match open_bus(&port)?.ping(id)? {
            Some(info) => println!(
                "id {}: model {}, firmware {}",
                info.id, info.model_number, info.firmware
            ),
            None => anyhow::bail!("motor {id} on {port} did not answer"),
        },
        HwRequest::Calibrate {
            port,
            imu,
            scenario,
            out,
        } => {
            let (calibration, notes) =
                softilc_experiment::calibrate(&port, &imu, &scenario, interrupt)?;
            for note in &notes {
                println!("{note}");
            }
            softilc_experiment::write_calibration(&calibration, &out)?;
            println!("calibration written to {}", out.display());
        }
    }
    Ok(())
}

/// Opens the motor bus on `port` and says what it found of the USB latency timer.
fn open_bus(port: &str) -> Result<MotorBus> {
    let bus = MotorBus::open(port)?;
    match bus.report.latency_timer_ms {
        Some(ms) => println!("{port}: USB latency timer {ms} ms"),
        None => println!("{port}: no USB latency timer (not a usb-serial adapter)"),
    }
    if let Some(note) = &bus.report.note {
        println!("{note}");
    }
    Ok(bus)
}

/// One line of `softilc hw scan`.
fn print_motor(m: &MotorInfo) {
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
