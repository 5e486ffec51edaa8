//! The host driver: register reads and writes with bounded retries, the start-up sequence
//! (reset, identity check, NDOF fusion mode) and the orientation read.

use super::codec::{self, ResponseInPlace, status};
use super::registers::{self as reg, mode, register_name};
use crate::{DeviceError, DeviceErrorKind, Link, OrientationSensor};
use std::io;
use std::ops::Range;
use std::thread::sleep;
use std::time::{Duration, Instant};

/// Default wait for one reply (a 130-byte reply takes 11 ms at 115200 bps).
pub const DEFAULT_TIMEOUT: Duration = Duration::from_millis(100);
/// How long [`Bno055::reset`] waits for the chip to answer again (650 ms typical).
pub const RESET_DEADLINE: Duration = Duration::from_secs(1);
/// Attempts per register access (a bus over-run, a timeout or a corrupt reply is retried).
pub const ATTEMPTS: u32 = 3;
/// Pause between chip-id polls after a reset.
const POLL_INTERVAL: Duration = Duration::from_millis(20);
/// Pause before resending after a bus over-run (the chip's receive buffer must drain).
const OVERRUN_PAUSE: Duration = Duration::from_millis(5);
/// Largest deviation of the quaternion's norm from 1 accepted as fusion output.
const NORM_TOLERANCE: f64 = 0.05;

/// CALIB_STAT split into its four 2-bit fields (0: uncalibrated … 3: fully calibrated).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CalibrationStatus {
    /// Fusion system (bits 7:6).
    pub sys: u8,
    /// Gyroscope (bits 5:4).
    pub gyro: u8,
    /// Accelerometer (bits 3:2).
    pub accel: u8,
    /// Magnetometer (bits 1:0).
    pub mag: u8,
}

impl CalibrationStatus {
    /// Splits a CALIB_STAT value.
    pub fn from_register(v: u8) -> Self {
        Self {
            sys: v >> 6,
            gyro: (v >> 4) & 3,
            accel: (v >> 2) & 3,
            mag: v & 3,
        }
    }

    /// Whether all four are at 3.
    pub fn fully_calibrated(&self) -> bool {
        [self.sys, self.gyro, self.accel, self.mag] == [3; 4]
    }
}

/// What one request got back.
enum Reply {
    /// A read reply: where its data lies in the driver's receive buffer.
    Data(Range<usize>),
    Status(u8),
    /// Bytes that are no reply (first byte given).
    Invalid(u8),
    /// Bytes of a reply that stopped short (count given).
    Incomplete(usize),
    Nothing,
}

/// A BNO055 on a UART [`Link`], in NDOF fusion mode once opened.
#[derive(Debug)]
pub struct Bno055<L: Link> {
    link: L,
    timeout: Duration,
    tx: Vec<u8>,
    rx: Vec<u8>,
}

fn io_error(e: io::Error) -> DeviceError {
    DeviceError::new(DeviceErrorKind::Io, format!("IMU port: {e}"))
}

fn reg_label(register: u8) -> String {
    format!(
        "IMU register {} (0x{register:02X})",
        register_name(register)
    )
}

impl<L: Link> Bno055<L> {
    /// Resets the chip, waits for it, checks that it is a BNO055 and starts NDOF fusion;
    /// replies are awaited [`DEFAULT_TIMEOUT`].
    pub fn open(link: L) -> Result<Self, DeviceError> {
        Self::with_timeout(link, DEFAULT_TIMEOUT)
    }

    /// As [`Bno055::open`], with `timeout` as the wait for one reply.
    pub fn with_timeout(link: L, timeout: Duration) -> Result<Self, DeviceError> {
        let mut imu = Self::attach(link, timeout)?;
        imu.reset()?;
        imu.configure()?;
        Ok(imu)
    }

    /// As [`Bno055::open`] without the reset (and its ~0.65 s): selects page 0, checks the
    /// chip id and (re)starts NDOF fusion.
    pub fn open_without_reset(link: L) -> Result<Self, DeviceError> {
        let mut imu = Self::attach(link, DEFAULT_TIMEOUT)?;
        imu.configure()?;
        Ok(imu)
    }

    pub(super) fn attach(mut link: L, timeout: Duration) -> Result<Self, DeviceError> {
        link.set_timeout(timeout).map_err(io_error)?;
        Ok(Self {
            link,
            timeout,
            tx: Vec::with_capacity(4 + codec::MAX_LENGTH),
            rx: Vec::with_capacity(2 + codec::MAX_LENGTH),
        })
    }

    /// The link.
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The link, mutably (tests reach the emulated chip through it).
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// Sets the wait for one reply.
    pub fn set_timeout(&mut self, timeout: Duration) -> Result<(), DeviceError> {
        self.link.set_timeout(timeout).map_err(io_error)?;
        self.timeout = timeout;
        Ok(())
    }

    /// Resets the chip (SYS_TRIGGER bit 5) and polls CHIP_ID until it answers, for at most
    /// [`RESET_DEADLINE`]. The chip may or may not acknowledge the reset write; both are fine.
    /// Afterwards it is in CONFIG mode with reset values.
    pub fn reset(&mut self) -> Result<(), DeviceError> {
        match self.write_with(reg::SYS_TRIGGER, &[reg::RST_SYS], 1) {
            Ok(()) => {}
            Err(e) if matches!(e.kind, DeviceErrorKind::Timeout | DeviceErrorKind::Corrupt) => {}
            Err(e) => return Err(e),
        }
        let deadline = Instant::now() + RESET_DEADLINE;
        loop {
            match self.read_with(reg::CHIP_ID, 1, 1) {
                Ok(_) => return Ok(()),
                Err(e) if e.kind == DeviceErrorKind::Io => return Err(e),
                Err(e) if Instant::now() >= deadline => {
                    return Err(DeviceError::new(
                        if e.kind == DeviceErrorKind::Device {
                            DeviceErrorKind::Device
                        } else {
                            DeviceErrorKind::Timeout
                        },
                        format!(
                            "IMU did not answer within {} ms after reset (last: {})",
                            RESET_DEADLINE.as_millis(),
                            e.message
                        ),
                    ));
                }
                Err(_) => sleep(POLL_INTERVAL),
            }
        }
    }

    /// Page 0, identity check, normal power, known units, NDOF.
    fn configure(&mut self) -> Result<(), DeviceError> {
        self.write_register(reg::PAGE_ID, &[0])?;
        let id = self.read_registers(reg::CHIP_ID, 1)?[0];
        if id != reg::BNO055_CHIP_ID {
            return Err(DeviceError::new(
                DeviceErrorKind::Identity,
                format!(
                    "IMU chip id 0x{id:02X} at CHIP_ID (0x00), expected 0x{:02X} (a BNO055)",
                    reg::BNO055_CHIP_ID
                ),
            ));
        }
        self.set_mode(mode::CONFIG)?;
        self.write_register(reg::PWR_MODE, &[0])?;
        // Datasheet default units, written so that open_without_reset knows them too:
        // m/s², dps, degrees, °C, Android orientation.
        self.write_register(reg::UNIT_SEL, &[0x80])?;
        self.set_mode(mode::NDOF)?;
        let now = self.mode()?;
        if now != mode::NDOF {
            return Err(DeviceError::new(
                DeviceErrorKind::Device,
                format!("IMU stayed in mode 0x{now:02X} after OPR_MODE was set to NDOF (0x0C)"),
            ));
        }
        Ok(())
    }

    /// The operation mode (OPR_MODE bits 3:0; [`mode`](super::registers::mode)).
    pub fn mode(&mut self) -> Result<u8, DeviceError> {
        Ok(self.read_registers(reg::OPR_MODE, 1)?[0] & 0x0F)
    }

    /// Switches to operation mode `m` (through CONFIG, waiting the datasheet's switching
    /// times: 19 ms into CONFIG, 7 ms out of it).
    pub fn set_mode(&mut self, m: u8) -> Result<(), DeviceError> {
        if m > mode::NDOF {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!("IMU operation mode 0x{m:02X} does not exist (0x00..=0x0C)"),
            ));
        }
        let current = self.mode()?;
        if current == m {
            return Ok(());
        }
        if current != mode::CONFIG {
            self.write_register(reg::OPR_MODE, &[mode::CONFIG])?;
            sleep(Duration::from_millis(20));
        }
        if m != mode::CONFIG {
            self.write_register(reg::OPR_MODE, &[m])?;
            sleep(Duration::from_millis(10));
        }
        Ok(())
    }

    /// The calibration status (CALIB_STAT).
    pub fn calibration(&mut self) -> Result<CalibrationStatus, DeviceError> {
        let v = self.read_registers(reg::CALIB_STAT, 1)?[0];
        Ok(CalibrationStatus::from_register(v))
    }

    /// SYS_STATUS and SYS_ERR (datasheet 4.3.58/4.3.59).
    pub fn system_status(&mut self) -> Result<(u8, u8), DeviceError> {
        let d = self.read_registers(reg::SYS_STATUS, 2)?;
        Ok((d[0], d[1]))
    }

    /// Angular velocity in the sensor frame (rad/s), from GYR_DATA in the units `open` set
    /// (16 LSB per dps).
    pub fn angular_velocity(&mut self) -> Result<[f64; 3], DeviceError> {
        let d = self.read_registers(reg::GYR_DATA, 6)?;
        let dps = |i: usize| i16::from_le_bytes([d[2 * i], d[2 * i + 1]]) as f64 / 16.0;
        Ok([0, 1, 2].map(|i| dps(i).to_radians()))
    }

    /// Reads `len` (1..=128) registers from `register` (page 0 unless PAGE_ID was changed).
    pub fn read_registers(&mut self, register: u8, len: u8) -> Result<Vec<u8>, DeviceError> {
        let data = self.read_with(register, len, ATTEMPTS)?;
        Ok(self.rx[data].to_vec())
    }

    /// Writes `data` (1..=128 bytes) to registers from `register`.
    pub fn write_register(&mut self, register: u8, data: &[u8]) -> Result<(), DeviceError> {
        self.write_with(register, data, ATTEMPTS)
    }

    fn check_range(register: u8, len: usize) -> Result<(), DeviceError> {
        if len == 0 || len > codec::MAX_LENGTH || register as usize + len > 0x80 {
            return Err(DeviceError::new(
                DeviceErrorKind::Request,
                format!(
                    "{}: {len} bytes do not fit the register map (1..=128, up to 0x7F)",
                    reg_label(register)
                ),
            ));
        }
        Ok(())
    }

    /// Reads `len` registers from `register`; the data is left in `self.rx` at the range returned.
    fn read_with(
        &mut self,
        register: u8,
        len: u8,
        attempts: u32,
    ) -> Result<Range<usize>, DeviceError> {
        Self::check_range(register, len as usize)?;
        self.tx.clear();
        codec::encode_read(register, len, &mut self.tx);
        let mut last = None;
        for attempt in 0..attempts {
            let (kind, detail) = match self.exchange()? {
                Reply::Data(d) if d.len() == len as usize => return Ok(d),
                Reply::Data(d) => (
                    DeviceErrorKind::Corrupt,
                    format!("reply of {} bytes to a read of {len}", d.len()),
                ),
                Reply::Status(status::BUS_OVER_RUN_ERROR) => {
                    sleep(OVERRUN_PAUSE * (attempt + 1));
                    (DeviceErrorKind::Device, "bus over-run".to_string())
                }
                Reply::Status(s) if s == status::READ_FAIL => {
                    let why = self.why_failed();
                    return Err(DeviceError::new(
                        DeviceErrorKind::Device,
                        format!("{}: {}{why}", reg_label(register), status::name(s)),
                    ));
                }
                Reply::Status(s @ 0x02..=0x0A) => {
                    return Err(DeviceError::new(
                        DeviceErrorKind::Device,
                        format!("{}: {} (EE {s:02X})", reg_label(register), status::name(s)),
                    ));
                }
                other => Self::malformed(other, self.timeout),
            };
            last = Some((kind, detail));
        }
        Err(Self::exhausted(register, attempts, last))
    }

    fn write_with(&mut self, register: u8, data: &[u8], attempts: u32) -> Result<(), DeviceError> {
        Self::check_range(register, data.len())?;
        self.tx.clear();
        codec::encode_write(register, data, &mut self.tx);
        let mut last = None;
        for attempt in 0..attempts {
            let (kind, detail) = match self.exchange()? {
                Reply::Status(status::WRITE_SUCCESS) => return Ok(()),
                Reply::Status(status::BUS_OVER_RUN_ERROR) => {
                    sleep(OVERRUN_PAUSE * (attempt + 1));
                    (DeviceErrorKind::Device, "bus over-run".to_string())
                }
                Reply::Status(s @ 0x02..=0x0A) => {
                    return Err(DeviceError::new(
                        DeviceErrorKind::Device,
                        format!("{}: {} (EE {s:02X})", reg_label(register), status::name(s)),
                    ));
                }
                Reply::Data(d) => (
                    DeviceErrorKind::Corrupt,
                    format!("data reply of {} bytes to a write", d.len()),
                ),
                other => Self::malformed(other, self.timeout),
            };
            last = Some((kind, detail));
        }
        Err(Self::exhausted(register, attempts, last))
    }

    fn malformed(reply: Reply, timeout: Duration) -> (DeviceErrorKind, String) {
        match reply {
            Reply::Nothing => (
                DeviceErrorKind::Timeout,
                format!("no reply within {} ms", timeout.as_millis()),
            ),
            Reply::Incomplete(n) => (
                DeviceErrorKind::Corrupt,
                format!("reply cut short after {n} bytes"),
            ),
            Reply::Invalid(b) => (
                DeviceErrorKind::Corrupt,
                format!("not a reply (first byte 0x{b:02X})"),
            ),
            Reply::Status(s) => (
                DeviceErrorKind::Corrupt,
                format!("unexpected status EE {s:02X} ({})", status::name(s)),
            ),
            Reply::Data(d) => (
                DeviceErrorKind::Corrupt,
                format!("unexpected data reply of {} bytes", d.len()),
            ),
        }
    }

    fn exhausted(
        register: u8,
        attempts: u32,
        last: Option<(DeviceErrorKind, String)>,
    ) -> DeviceError {
        let (kind, detail) =
            last.unwrap_or((DeviceErrorKind::Request, "no attempt made".to_string()));
        DeviceError::new(
            kind,
            format!(
                "{}: {detail} ({attempts} attempt{})",
                reg_label(register),
                if attempts == 1 { "" } else { "s" }
            ),
        )
    }

    /// After a read fail: what SYS_STATUS and SYS_ERR say, if the chip still answers them.
    fn why_failed(&mut self) -> String {
        let saved = std::mem::take(&mut self.tx);
        self.tx.clear();
        codec::encode_read(reg::SYS_STATUS, 2, &mut self.tx);
        let why = match self.exchange() {
            Ok(Reply::Data(d)) if d.len() == 2 => {
                let d = &self.rx[d];
                format!(" (SYS_STATUS {}, SYS_ERR {})", d[0], d[1])
            }
            _ => String::new(),
        };
        self.tx = saved;
        why
    }

    /// Sends `self.tx` once and collects one reply, waiting at most the timeout.
    fn exchange(&mut self) -> Result<Reply, DeviceError> {
        self.link.discard_input().map_err(io_error)?;
        self.link.write_all(&self.tx).map_err(io_error)?;
        self.link.flush().map_err(io_error)?;
        self.rx.clear();
        let deadline = Instant::now() + self.timeout;
        let mut chunk = [0u8; 64];
        loop {
            match codec::decode_response_in_place(&self.rx) {
                ResponseInPlace::Data { data, .. } => return Ok(Reply::Data(data)),
                ResponseInPlace::Status { status, .. } => return Ok(Reply::Status(status)),
                ResponseInPlace::Invalid { .. } => {
                    return Ok(Reply::Invalid(self.rx.first().copied().unwrap_or(0)));
                }
                ResponseInPlace::NeedMore => {}
            }
            let gave_up = || {
                if self.rx.is_empty() {
                    Reply::Nothing
                } else {
                    Reply::Incomplete(self.rx.len())
                }
            };
            if Instant::now() >= deadline {
                return Ok(gave_up());
            }
            match self.link.read(&mut chunk) {
                // A port at end of file will never say more.
                Ok(0) => return Ok(gave_up()),
                Ok(n) => self.rx.extend_from_slice(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                    ) =>
                {
                    return Ok(gave_up());
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io_error(e)),
            }
        }
    }
}

impl<L: Link> OrientationSensor for Bno055<L> {
    /// QUA_DATA (one 8-byte read), 2^14 LSB per unit. Fails with a device error when the
    /// norm is more than 0.05 from 1 (all zeros: fusion not running, e.g. in CONFIG mode).
    fn quaternion(&mut self) -> Result<[f64; 4], DeviceError> {
        // Read in place: the control cycle calls this every period.
        let data = self.read_with(reg::QUA_DATA, 8, ATTEMPTS)?;
        let d = &self.rx[data];
        let q = [0, 1, 2, 3].map(|i| i16::from_le_bytes([d[2 * i], d[2 * i + 1]]) as f64 / 16384.0);
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > NORM_TOLERANCE {
            return Err(DeviceError::new(
                DeviceErrorKind::Device,
                format!("IMU quaternion not unit (norm {norm:.3}): fusion not running?"),
            ));
        }
        Ok(q)
    }
}
