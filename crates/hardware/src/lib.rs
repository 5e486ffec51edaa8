//! The rig's devices as bytes, registers and ports: Dynamixel Protocol 2.0 motors and the
//! BNO055 orientation sensor over UART, each with a codec shared by the host driver and the
//! device emulator, behind one small trait per device kind.
//!
//! - [`TendonMotorBus`]: the tendon motors (currents in, pulley angles out). Implemented by
//!   [`dynamixel::XdTendonMotors`] over any [`Link`]; wrapped by [`CurrentLimiter`].
//! - [`OrientationSensor`]: a unit quaternion of the sensor's frame. Implemented by
//!   [`bno055::Bno055`] and by [`stream::StreamImu`] (an IMU behind a microcontroller that
//!   streams text lines).
//! - [`Link`]: a byte stream with a read timeout: a serial port ([`serial::open`]) or an
//!   [`InMemoryLink`] to an emulated device ([`Responder`]) for tests and benches.
//!
//! ```
//! use hardware::{CurrentLimiter, TendonMotorBus, MotorState, DeviceError};
//! # struct Null(Vec<f64>);
//! # impl TendonMotorBus for Null {
//! #     fn ids(&self) -> &[u8] { &[1, 2] }
//! #     fn set_torque(&mut self, _: bool) -> Result<(), DeviceError> { Ok(()) }
//! #     fn command_currents(&mut self, a: &[f64]) -> Result<(), DeviceError> { self.0 = a.to_vec(); Ok(()) }
//! #     fn read_states(&mut self, _: &mut [MotorState]) -> Result<(), DeviceError> { Ok(()) }
//! #     fn check_hardware(&mut self) -> Result<(), DeviceError> { Ok(()) }
//! # }
//! // Whatever the controller asks for, the motors never see more than 0.5 A or less than 0.
//! let mut bus = CurrentLimiter::new(Null(vec![]), 0.0, 0.5).expect("valid range");
//! bus.command_currents(&[0.7, -0.2]).expect("clamped, not refused");
//! assert_eq!(bus.inner().0, vec![0.5, 0.0]);
//! ```

pub mod bno055;
pub mod dynamixel;
mod limiter;
mod link;
mod mirror;
pub mod serial;
pub mod stream;

pub use limiter::CurrentLimiter;
pub use link::{InMemoryLink, Link, Responder};
pub use mirror::Mirrored;

use std::time::Duration;

/// What went wrong with a device. The message names the device (motor id, register, sensor
/// register) so that a user can find the cable or setting at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{kind}: {message}")]
pub struct DeviceError {
    /// The class of fault (what a supervisor reacts to).
    pub kind: DeviceErrorKind,
    /// Human-readable detail naming the device and register.
    pub message: String,
}

impl DeviceError {
    /// An error of `kind` with `message`.
    pub fn new(kind: DeviceErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }
}

/// Classes of device faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceErrorKind {
    /// No (complete) reply within the timeout, after the bounded retries.
    Timeout,
    /// A reply arrived but was malformed (CRC, header, length, garbage).
    Corrupt,
    /// The device reported an error (status error byte, hardware error, refused write).
    Device,
    /// The device is not what was expected (absent id, wrong model, wrong chip id).
    Identity,
    /// The operating system's port failed (unplugged adapter, permissions).
    Io,
    /// A request was invalid before it reached the wire (wrong lengths, NaN, out of range).
    Request,
}

impl std::fmt::Display for DeviceErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DeviceErrorKind::Timeout => "timeout",
            DeviceErrorKind::Corrupt => "corrupt reply",
            DeviceErrorKind::Device => "device error",
            DeviceErrorKind::Identity => "unexpected device",
            DeviceErrorKind::Io => "port error",
            DeviceErrorKind::Request => "invalid request",
        })
    }
}

/// One motor's measured state, in SI units at the motor's output shaft.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotorState {
    /// Shaft angle (rad), multi-turn, counter-clockwise positive seen from the horn.
    pub position: f64,
    /// Shaft velocity (rad/s).
    pub velocity: f64,
    /// Motor current (A).
    pub current: f64,
}

/// A bus of tendon motors driven in current mode, one entry per motor in `ids()` order.
pub trait TendonMotorBus {
    /// The motors' ids, in the order of every slice this trait takes or fills.
    fn ids(&self) -> &[u8];
    /// Enables or disables torque on every motor.
    fn set_torque(&mut self, on: bool) -> Result<(), DeviceError>;
    /// Commands goal currents (A), one per motor, in one bus transaction.
    fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError>;
    /// Reads every motor's position, velocity and current in one bus transaction.
    fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError>;
    /// Fails, naming the motor and the error bits, if any motor reports a hardware error.
    fn check_hardware(&mut self) -> Result<(), DeviceError>;
    /// The current (A) motor `k` (in [`TendonMotorBus::ids`]' order) is sent when `amps` is
    /// commanded: after the bus's own limits and the register's resolution. What a record of
    /// the applied tensions should hold (identification fits to it).
    fn sent_current(&self, k: usize, amps: f64) -> f64 {
        let _ = k;
        amps
    }
}

/// A sensor that reports its orientation.
pub trait OrientationSensor {
    /// The sensor frame's orientation as a unit quaternion `[w, x, y, z]` (sensor → world).
    fn quaternion(&mut self) -> Result<[f64; 4], DeviceError>;
}

impl<B: TendonMotorBus + ?Sized> TendonMotorBus for Box<B> {
    fn ids(&self) -> &[u8] {
        (**self).ids()
    }
    fn set_torque(&mut self, on: bool) -> Result<(), DeviceError> {
        (**self).set_torque(on)
    }
    fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError> {
        (**self).command_currents(amps)
    }
    fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError> {
        (**self).read_states(out)
    }
    fn check_hardware(&mut self) -> Result<(), DeviceError> {
        (**self).check_hardware()
    }
    fn sent_current(&self, k: usize, amps: f64) -> f64 {
        (**self).sent_current(k, amps)
    }
}

impl<S: OrientationSensor + ?Sized> OrientationSensor for Box<S> {
    fn quaternion(&mut self) -> Result<[f64; 4], DeviceError> {
        (**self).quaternion()
    }
}

/// The rotation matrix of the unit quaternion `[w, x, y, z]`, rows first.
pub(crate) fn rotation_matrix([w, x, y, z]: [f64; 4]) -> [[f64; 3]; 3] {
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The next byte of line noise for a `Garbage` fault: xorshift64 on `state` (reproducible,
/// no dependency), shared by both emulators.
pub(crate) fn noise_byte(state: &mut u64) -> u8 {
    let mut x = *state;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    *state = x;
    (x >> 24) as u8
}

/// A fault an emulated device injects (docs/rig.md says what each does to a run).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Random bytes in place of a reply.
    Garbage,
    /// No reply to a request that needs one.
    DropReply,
    /// A reply cut short.
    TruncateReply,
    /// A reply whose checksum is wrong (Dynamixel CRC; for the BNO055, a wrong length byte).
    CorruptCrc,
    /// The device reports a hardware error (Dynamixel: alert bit and Hardware Error Status;
    /// BNO055: every read answered `EE 02`, read fail).
    HardwareError,
    /// The device stops answering altogether.
    Silence,
    /// A value outside its range (a stream IMU's heading of 400°; the Dynamixel and BNO055
    /// emulators have no such fault and refuse it).
    OutOfRange,
}

impl FaultKind {
    /// Every kind.
    pub const ALL: [FaultKind; 7] = [
        FaultKind::Garbage,
        FaultKind::DropReply,
        FaultKind::TruncateReply,
        FaultKind::CorruptCrc,
        FaultKind::HardwareError,
        FaultKind::Silence,
        FaultKind::OutOfRange,
    ];

    /// The name the command line uses (`--motor-fault KIND@SECONDS`).
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Garbage => "garbage",
            FaultKind::DropReply => "drop",
            FaultKind::TruncateReply => "truncate",
            FaultKind::CorruptCrc => "crc",
            FaultKind::HardwareError => "hardware-error",
            FaultKind::Silence => "silence",
            FaultKind::OutOfRange => "out-of-range",
        }
    }

    /// The kind of that name.
    pub fn named(name: &str) -> Option<FaultKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// When an emulated device injects a fault: from `after` (since the emulator started) for
/// `count` replies (`None`: for good).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultPlan {
    /// The fault.
    pub kind: FaultKind,
    /// Start time, since the emulator started.
    pub after: Duration,
    /// Number of replies affected (`None`: every reply from then on).
    pub count: Option<u32>,
}

impl FaultPlan {
    /// Whether the fault applies to a reply at `now`, given `used` replies already affected.
    pub fn applies(&self, now: Duration, used: u32) -> bool {
        now >= self.after && self.count.is_none_or(|c| used < c)
    }
}
