//! Host side: [`Protocol2`] runs Protocol 2.0 transactions over a [`Link`] with a timeout and
//! bounded retries; [`XdTendonMotors`] drives XD430-T350-R motors in current mode as a
//! [`TendonMotorBus`] in SI units.
//!
//! Every error names the motor, the register and the status error in words, e.g.
//! `motor 3, Goal Current (102): data limit error`.

use std::io;
use std::time::{Duration, Instant};

use super::control_table::{self as ct, describe_register, hardware_error_names};
use super::models::{XD430_T350, XModel};
use super::packet::{self as pk, PacketError, Raw, decode_into};
use crate::{DeviceError, DeviceErrorKind, Link, MotorState, TendonMotorBus};

/// What a ping returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PingInfo {
    /// The motor's id.
    pub id: u8,
    /// Model Number (1001 for the XD430-T350-R).
    pub model_number: u16,
    /// Firmware Version.
    pub firmware: u8,
}

/// A motor found by [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorInfo {
    /// The motor's id.
    pub id: u8,
    /// Model Number.
    pub model_number: u16,
    /// Firmware Version.
    pub firmware: u8,
    /// Return Delay Time (µs).
    pub return_delay_us: u32,
    /// Operating Mode (0 = current control).
    pub operating_mode: u8,
    /// Torque Enable.
    pub torque_enabled: bool,
    /// Status Return Level.
    pub status_return_level: u8,
    /// Hardware Error Status bits.
    pub hardware_error: u8,
}

/// Why a receive failed (before it becomes a [`DeviceError`]).
enum RxFail {
    Timeout,
    Corrupt(String),
    Io(io::Error),
}

/// How one attempt at a transaction failed.
enum Attempt {
    /// No usable reply from motor `id` (timeout or corrupt reply; `address`: the register
    /// asked for): worth repeating the whole transaction.
    Unanswered {
        fail: RxFail,
        id: u8,
        address: Option<u16>,
    },
    /// Repeating cannot help: the port failed, the motor refused, the request is invalid.
    Final(DeviceError),
}

impl From<DeviceError> for Attempt {
    fn from(e: DeviceError) -> Self {
        Attempt::Final(e)
    }
}

impl Attempt {
    /// A failed receive from `id`: a port failure is final, a silent or garbled reply is not.
    fn receive(fail: RxFail, id: u8, address: Option<u16>) -> Self {
        match fail {
            RxFail::Io(e) => Attempt::Final(io_err(e)),
            fail => Attempt::Unanswered { fail, id, address },
        }
    }
}

/// A Protocol 2.0 master on one link.
#[derive(Debug)]
pub struct Protocol2<L: Link> {
    link: L,
    timeout: Duration,
    retries: u32,
    tx: Vec<u8>,
    rx: Vec<u8>,
    params: Vec<u8>,
    reply: Vec<u8>,
    alerts: Vec<u8>,
}

fn err(kind: DeviceErrorKind, message: impl Into<String>) -> DeviceError {
    DeviceError::new(kind, message)
}

fn io_err(e: io::Error) -> DeviceError {
    err(DeviceErrorKind::Io, format!("serial port: {e}"))
}

/// The error of a status packet with a nonzero error number.
fn status_fail(id: u8, address: Option<u16>, error: u8) -> DeviceError {
    let what = pk::status_error_name(error).unwrap_or("no error");
    match address {
        Some(a) => err(
            DeviceErrorKind::Device,
            format!("motor {id}, {}: {what}", describe_register(a)),
        ),
        None => err(DeviceErrorKind::Device, format!("motor {id}: {what}")),
    }
}

impl<L: Link> Protocol2<L> {
    /// A master on `link`: timeout 10 ms per reply, 2 retries.
    pub fn new(link: L) -> Self {
        let mut p = Self {
            link,
            timeout: Duration::from_millis(10),
            retries: 2,
            tx: Vec::with_capacity(64),
            rx: Vec::with_capacity(256),
            params: Vec::with_capacity(64),
            reply: Vec::with_capacity(64),
            alerts: Vec::new(),
        };
        let _ = p.link.set_timeout(p.timeout);
        p
    }

    /// Sets how long to wait for each reply.
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        let _ = self.link.set_timeout(timeout);
        self
    }

    /// Sets how many times a transaction is repeated after a timeout or corrupt reply (never
    /// after a status error: the motor understood and refused).
    pub fn with_retries(mut self, retries: u32) -> Self {
        self.retries = retries;
        self
    }

    /// The link (e.g. the emulator behind an [`crate::InMemoryLink`]).
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// Ids whose status packets in the last transaction had the alert bit (a hardware error
    /// latched; read Hardware Error Status, 70).
    pub fn last_alerts(&self) -> &[u8] {
        &self.alerts
    }

    /// Sends `self.tx`, dropping stale input first (half duplex: leftovers of an earlier,
    /// late reply would otherwise be taken for this one).
    fn send(&mut self) -> Result<(), DeviceError> {
        self.link.discard_input().map_err(io_err)?;
        self.rx.clear();
        self.link.write_all(&self.tx).map_err(io_err)?;
        self.link.flush().map_err(io_err)
    }

    /// Receives the next status packet from `id` (0xFE for a Fast Sync Read), params (error
    /// byte first) into `self.reply`. Other ids' packets and our own echo are skipped.
    fn receive(&mut self, id: u8, destuff: bool) -> Result<(), RxFail> {
        let deadline = Instant::now() + self.timeout;
        let mut corrupt: Option<PacketError> = None;
        let mut chunk = [0u8; 256];
        loop {
            match decode_into(&self.rx, destuff, &mut self.reply) {
                Raw::Packet {
                    id: got,
                    instruction,
                    consumed,
                } => {
                    self.rx.drain(..consumed);
                    if instruction == pk::INST_STATUS && got == id {
                        return Ok(());
                    }
                }
                Raw::Invalid { error, consumed } => {
                    self.rx.drain(..consumed);
                    corrupt = Some(error);
                }
                Raw::NeedMore => {
                    if Instant::now() >= deadline {
                        return Err(self.timeout_or_corrupt(corrupt));
                    }
                    match self.link.read(&mut chunk) {
                        Ok(0) => return Err(self.timeout_or_corrupt(corrupt)),
                        Ok(n) => self.rx.extend_from_slice(&chunk[..n]),
                        Err(e) if e.kind() == io::ErrorKind::TimedOut => {
                            return Err(self.timeout_or_corrupt(corrupt));
                        }
                        Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                        Err(e) => return Err(RxFail::Io(e)),
                    }
                }
            }
        }
    }

    /// Bytes that arrived but never made a packet mean a damaged reply, not a silent motor.
    fn timeout_or_corrupt(&self, corrupt: Option<PacketError>) -> RxFail {
        match corrupt {
            Some(e) => RxFail::Corrupt(e.to_string()),
            None if !self.rx.is_empty() => {
                RxFail::Corrupt(format!("incomplete reply ({} bytes)", self.rx.len()))
            }
            None => RxFail::Timeout,
        }
    }

    /// The error of a transaction `what` (of register `address`) that motor `id` left
    /// unanswered, e.g. `motor 3: no reply to read of Present Position (132)`.
    fn fail(f: RxFail, id: u8, what: &str, address: Option<u16>) -> DeviceError {
        let what = match address {
            Some(a) => format!("{what} of {}", describe_register(a)),
            None => what.to_owned(),
        };
        match f {
            RxFail::Timeout => err(
                DeviceErrorKind::Timeout,
                format!("motor {id}: no reply to {what}"),
            ),
            RxFail::Corrupt(why) => err(
                DeviceErrorKind::Corrupt,
                format!("motor {id}: corrupt reply to {what}: {why}"),
            ),
            RxFail::Io(e) => io_err(e),
        }
    }

    /// Runs `attempt`, and again up to `self.retries` more times while it goes unanswered
    /// (timeout, corrupt reply; never after a final error). `what` names the transaction in
    /// the error once the retries are spent.
    fn retrying<T>(
        &mut self,
        what: &str,
        mut attempt: impl FnMut(&mut Self) -> Result<T, Attempt>,
    ) -> Result<T, DeviceError> {
        let mut retried = 0;
        loop {
            match attempt(self) {
                Ok(value) => return Ok(value),
                Err(Attempt::Final(e)) => return Err(e),
                Err(Attempt::Unanswered { fail, id, address }) if retried >= self.retries => {
                    return Err(Self::fail(fail, id, what, address));
                }
                Err(Attempt::Unanswered { .. }) => retried += 1,
            }
        }
    }

    /// Sends `self.params` as `instruction` to `id` and receives its status into
    /// `self.reply`, retrying on timeout or corruption. `what` (of register `address`) names
    /// the transaction in errors.
    fn transact(
        &mut self,
        id: u8,
        instruction: u8,
        what: &str,
        address: Option<u16>,
    ) -> Result<(), DeviceError> {
        self.tx.clear();
        pk::encode_packet(id, instruction, &self.params, &mut self.tx);
        self.retrying(what, |bus| {
            bus.send()?;
            bus.receive(id, true)
                .map_err(|f| Attempt::receive(f, id, address))?;
            bus.alerts.clear();
            if bus.reply[0] & pk::ERR_ALERT != 0 {
                bus.alerts.push(id);
            }
            Ok(())
        })
    }

    /// Pings `id`: `Ok(None)` if nothing answers (absent, or another baud rate).
    pub fn ping(&mut self, id: u8) -> Result<Option<PingInfo>, DeviceError> {
        self.params.clear();
        match self.transact(id, pk::INST_PING, "ping", None) {
            Ok(()) => {}
            Err(e) if e.kind == DeviceErrorKind::Timeout => return Ok(None),
            Err(e) => return Err(e),
        }
        let r = &self.reply;
        if r[0] & 0x7F != 0 {
            return Err(status_fail(id, None, r[0]));
        }
        if r.len() < 4 {
            return Err(err(
                DeviceErrorKind::Corrupt,
                format!(
                    "motor {id}: ping reply of {} bytes, expected 3",
                    r.len() - 1
                ),
            ));
        }
        Ok(Some(PingInfo {
            id,
            model_number: u16::from_le_bytes([r[1], r[2]]),
            firmware: r[3],
        }))
    }

    /// Reads `len` bytes from `address` of motor `id`.
    pub fn read(&mut self, id: u8, address: u16, len: u16) -> Result<Vec<u8>, DeviceError> {
        let mut out = Vec::new();
        self.read_into(id, address, len, &mut out)?;
        Ok(out)
    }

    /// [`Protocol2::read`] into a reusable buffer.
    pub fn read_into(
        &mut self,
        id: u8,
        address: u16,
        len: u16,
        out: &mut Vec<u8>,
    ) -> Result<(), DeviceError> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&len.to_le_bytes());
        self.transact(id, pk::INST_READ, "read", Some(address))?;
        self.check_data(id, address, len)?;
        out.clear();
        out.extend_from_slice(&self.reply[1..]);
        Ok(())
    }

    /// Fails on a status error, or if the reply holds other than `len` data bytes.
    fn check_data(&self, id: u8, address: u16, len: u16) -> Result<(), DeviceError> {
        let e = self.reply.first().copied().unwrap_or(0);
        if e & 0x7F != 0 {
            return Err(status_fail(id, Some(address), e));
        }
        let got = self.reply.len().saturating_sub(1);
        if got != usize::from(len) {
            return Err(err(
                DeviceErrorKind::Corrupt,
                format!(
                    "motor {id}, {}: {got} data bytes, expected {len}",
                    describe_register(address)
                ),
            ));
        }
        Ok(())
    }

    /// Writes `data` at `address` of motor `id` and waits for its status.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), DeviceError> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(data);
        self.transact(id, pk::INST_WRITE, "write", Some(address))?;
        let e = self.reply[0];
        if e & 0x7F != 0 {
            return Err(status_fail(id, Some(address), e));
        }
        Ok(())
    }

    /// Reboots motor `id` (RAM back to power-on values, torque off, hardware error cleared).
    pub fn reboot(&mut self, id: u8) -> Result<(), DeviceError> {
        self.params.clear();
        self.transact(id, pk::INST_REBOOT, "reboot", None)?;
        let e = self.reply[0];
        if e & 0x7F != 0 {
            return Err(status_fail(id, None, e));
        }
        Ok(())
    }

    /// Sync Write: `data_len` bytes at `address` to each `(id, data)`; no reply.
    pub fn sync_write(
        &mut self,
        address: u16,
        data_len: u16,
        writes: &[(u8, &[u8])],
    ) -> Result<(), DeviceError> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&data_len.to_le_bytes());
        for &(id, data) in writes {
            if data.len() != usize::from(data_len) {
                return Err(err(
                    DeviceErrorKind::Request,
                    format!(
                        "motor {id}, {}: sync write of {} bytes, expected {data_len}",
                        describe_register(address),
                        data.len()
                    ),
                ));
            }
            self.params.push(id);
            self.params.extend_from_slice(data);
        }
        self.send_params(pk::INST_SYNC_WRITE)
    }

    /// Sync Write with the data of all motors concatenated (`ids.len() × data_len` bytes):
    /// the allocation-free form for the control cycle.
    pub fn sync_write_flat(
        &mut self,
        address: u16,
        data_len: u16,
        ids: &[u8],
        data: &[u8],
    ) -> Result<(), DeviceError> {
        let n = usize::from(data_len);
        if n == 0 || data.len() != ids.len() * n {
            return Err(err(
                DeviceErrorKind::Request,
                format!(
                    "{}: sync write of {} bytes for {} motors of {data_len}",
                    describe_register(address),
                    data.len(),
                    ids.len()
                ),
            ));
        }
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&data_len.to_le_bytes());
        for (&id, d) in ids.iter().zip(data.chunks_exact(n)) {
            self.params.push(id);
            self.params.extend_from_slice(d);
        }
        self.send_params(pk::INST_SYNC_WRITE)
    }

    /// Write to every motor at once (broadcast id 0xFE): no motor answers, so nothing is
    /// confirmed; for torque off, where reaching every motor matters more than a status.
    pub fn write_broadcast(&mut self, address: u16, data: &[u8]) -> Result<(), DeviceError> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(data);
        self.send_params(pk::INST_WRITE)
    }

    fn send_params(&mut self, instruction: u8) -> Result<(), DeviceError> {
        self.tx.clear();
        pk::encode_packet(pk::BROADCAST_ID, instruction, &self.params, &mut self.tx);
        self.send()
    }

    fn check_out(ids: &[u8], out: &[Vec<u8>]) -> Result<(), DeviceError> {
        if ids.len() != out.len() {
            return Err(err(
                DeviceErrorKind::Request,
                format!("{} ids but {} output buffers", ids.len(), out.len()),
            ));
        }
        Ok(())
    }

    /// Sends the prepared request and reads one status packet per `target(k)` (id, address,
    /// length) into `out[k]`, in order; the whole transaction is retried on a timeout or a
    /// corrupt reply.
    fn collect_replies(
        &mut self,
        count: usize,
        target: impl Fn(usize) -> (u8, u16, u16),
        out: &mut [Vec<u8>],
        what: &str,
    ) -> Result<(), DeviceError> {
        self.retrying(what, |bus| {
            bus.send()?;
            bus.alerts.clear();
            for (k, buf) in out.iter_mut().enumerate().take(count) {
                let (id, address, len) = target(k);
                bus.receive(id, true)
                    .map_err(|f| Attempt::receive(f, id, Some(address)))?;
                if bus.reply[0] & pk::ERR_ALERT != 0 {
                    bus.alerts.push(id);
                }
                bus.check_data(id, address, len)?;
                buf.clear();
                buf.extend_from_slice(&bus.reply[1..]);
            }
            Ok(())
        })
    }

    /// The request of a (Fast) Sync Read of `len` bytes at `address` from `ids`, into `tx`.
    fn prepare_sync_read(
        &mut self,
        instruction: u8,
        address: u16,
        len: u16,
        ids: &[u8],
        out: &[Vec<u8>],
    ) -> Result<(), DeviceError> {
        Self::check_out(ids, out)?;
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&len.to_le_bytes());
        self.params.extend_from_slice(ids);
        self.tx.clear();
        pk::encode_packet(pk::BROADCAST_ID, instruction, &self.params, &mut self.tx);
        Ok(())
    }

    /// Sync Read: `len` bytes at `address` from each of `ids` into `out` (one buffer per id,
    /// reused). The whole transaction is retried on a timeout or corrupt reply.
    pub fn sync_read(
        &mut self,
        address: u16,
        len: u16,
        ids: &[u8],
        out: &mut [Vec<u8>],
    ) -> Result<(), DeviceError> {
        self.prepare_sync_read(pk::INST_SYNC_READ, address, len, ids, out)?;
        self.collect_replies(ids.len(), |k| (ids[k], address, len), out, "sync read")
    }

    /// Fast Sync Read: like [`Protocol2::sync_read`], answered by one combined packet (id
    /// 0xFE, per motor `error, id, data[len], CRC`; the last CRC is the packet's; no byte
    /// stuffing; e-manual, Fast Sync Read 0x8A). Only the packet CRC is checked, as the
    /// e-manual advises; the blocks' ids must match `ids` in order.
    pub fn fast_sync_read(
        &mut self,
        address: u16,
        len: u16,
        ids: &[u8],
        out: &mut [Vec<u8>],
    ) -> Result<(), DeviceError> {
        self.prepare_sync_read(pk::INST_FAST_SYNC_READ, address, len, ids, out)?;
        // The combined reply comes from id 0xFE: a silent bus is reported as the first motor's.
        let first = ids.first().copied().unwrap_or(pk::BROADCAST_ID);
        self.retrying("fast sync read", |bus| {
            bus.send()?;
            bus.receive(pk::BROADCAST_ID, false)
                .map_err(|f| Attempt::receive(f, first, Some(address)))
        })?;
        // Built only on an error: the reply's description names the register.
        let what = || format!("fast sync read of {}", describe_register(address));
        // self.reply = [err1, id1, data1.., crc1(2), err2, id2, data2.., crc2(2), ..., errN,
        // idN, dataN..]: blocks of len + 4 bytes, the last without its CRC.
        self.alerts.clear();
        let block = usize::from(len) + 4;
        for (k, (&id, buf)) in ids.iter().zip(out.iter_mut()).enumerate() {
            let at = k * block;
            let Some(b) = self.reply.get(at..at + usize::from(len) + 2) else {
                return Err(err(
                    DeviceErrorKind::Timeout,
                    format!("motor {id}: missing from the {} reply", what()),
                ));
            };
            if b[1] != id {
                return Err(err(
                    DeviceErrorKind::Corrupt,
                    format!("motor {id}: {} reply block holds id {}", what(), b[1]),
                ));
            }
            if b[0] & pk::ERR_ALERT != 0 {
                self.alerts.push(id);
            }
            if b[0] & 0x7F != 0 {
                return Err(status_fail(id, Some(address), b[0]));
            }
            buf.clear();
            buf.extend_from_slice(&b[2..]);
        }
        Ok(())
    }

    /// Bulk Read: each `(id, address, len)` in turn; one buffer per entry.
    pub fn bulk_read(&mut self, reads: &[(u8, u16, u16)]) -> Result<Vec<Vec<u8>>, DeviceError> {
        self.params.clear();
        for &(id, address, len) in reads {
            self.params.push(id);
            self.params.extend_from_slice(&address.to_le_bytes());
            self.params.extend_from_slice(&len.to_le_bytes());
        }
        self.tx.clear();
        pk::encode_packet(
            pk::BROADCAST_ID,
            pk::INST_BULK_READ,
            &self.params,
            &mut self.tx,
        );
        let mut out = vec![Vec::new(); reads.len()];
        self.collect_replies(reads.len(), |k| reads[k], &mut out, "bulk read")?;
        Ok(out)
    }

    /// Bulk Write: each `(id, address, data)`; no reply.
    pub fn bulk_write(&mut self, writes: &[(u8, u16, &[u8])]) -> Result<(), DeviceError> {
        self.params.clear();
        for &(id, address, data) in writes {
            let Ok(len) = u16::try_from(data.len()) else {
                return Err(err(
                    DeviceErrorKind::Request,
                    format!(
                        "motor {id}, {}: bulk write too long",
                        describe_register(address)
                    ),
                ));
            };
            self.params.push(id);
            self.params.extend_from_slice(&address.to_le_bytes());
            self.params.extend_from_slice(&len.to_le_bytes());
            self.params.extend_from_slice(data);
        }
        self.send_params(pk::INST_BULK_WRITE)
    }

    /// Reads Hardware Error Status (70) of `id` and turns set bits into a Device error.
    fn hardware_check(&mut self, id: u8) -> Result<(), DeviceError> {
        let bits = self.read(id, ct::HARDWARE_ERROR_STATUS, 1)?[0];
        if bits != 0 {
            return Err(err(
                DeviceErrorKind::Device,
                format!(
                    "motor {id}: hardware error: {} (Hardware Error Status {bits:#04x}; reboot to clear)",
                    hardware_error_names(bits).join(", ")
                ),
            ));
        }
        Ok(())
    }
}

/// Pings each of `ids` and describes the motors that answer.
pub fn scan<L: Link>(
    link: &mut Protocol2<L>,
    ids: impl IntoIterator<Item = u8>,
) -> Result<Vec<MotorInfo>, DeviceError> {
    let mut found = Vec::new();
    for id in ids {
        let Some(p) = link.ping(id)? else { continue };
        // Return Delay Time (9), Operating Mode (11) in one read; then 64..=70.
        let eeprom = link.read(id, ct::RETURN_DELAY_TIME, 3)?;
        let ram = link.read(id, ct::TORQUE_ENABLE, 7)?;
        found.push(MotorInfo {
            id,
            model_number: p.model_number,
            firmware: p.firmware,
            return_delay_us: u32::from(eeprom[0]) * 2,
            operating_mode: eeprom[2],
            torque_enabled: ram[0] != 0,
            status_return_level: ram[4],
            hardware_error: ram[6],
        });
    }
    Ok(found)
}

/// How [`XdTendonMotors::open`] configures the motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XdConfig {
    /// Current Limit (units of 2.69 mA, at most 648 = 1.74 A).
    pub current_limit_units: u16,
    /// Return Delay Time (µs, even, at most 508).
    pub return_delay_us: u32,
    /// Bus Watchdog period (ms, multiple of 20, at most 2 540; `XdTendonMotors` refuses 0).
    pub watchdog_ms: u32,
    /// Read states with Fast Sync Read (one combined reply) instead of Sync Read.
    pub fast_sync_read: bool,
}

impl Default for XdConfig {
    fn default() -> Self {
        Self {
            current_limit_units: ct::MAX_CURRENT_LIMIT_UNITS,
            return_delay_us: 0,
            watchdog_ms: 100,
            fast_sync_read: false,
        }
    }
}

impl XdConfig {
    fn check(&self) -> Result<(), DeviceError> {
        let bad = |m: String| Err(err(DeviceErrorKind::Request, m));
        if self.current_limit_units > ct::MAX_CURRENT_LIMIT_UNITS {
            return bad(format!(
                "Current Limit {} units above the XD430-T350-R's {}",
                self.current_limit_units,
                ct::MAX_CURRENT_LIMIT_UNITS
            ));
        }
        if !self.return_delay_us.is_multiple_of(2) || self.return_delay_us > 508 {
            return bad(format!(
                "Return Delay Time {} µs: must be even and at most 508",
                self.return_delay_us
            ));
        }
        if !self.watchdog_ms.is_multiple_of(20) || self.watchdog_ms > 127 * 20 {
            return bad(format!(
                "Bus Watchdog {} ms: must be a multiple of 20 and at most 2540",
                self.watchdog_ms
            ));
        }
        Ok(())
    }
}

/// Bytes per motor read by [`TendonMotorBus::read_states`]: Present Current (126, 2),
/// Present Velocity (128, 4), Present Position (132, 4).
const STATE_LEN: u16 = 10;

/// One tendon motor to open: its id, the model the rig says it is, and its Current Limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSetup {
    /// Dynamixel id.
    pub id: u8,
    /// The model it must report.
    pub model: XModel,
    /// Current Limit (38) to set (units of the model's current unit).
    pub current_limit_units: u16,
}

/// X-series motors (XD430, XM430, XH430, XM540) in current control as a
/// [`TendonMotorBus`].
#[derive(Debug)]
pub struct XdTendonMotors<L: Link> {
    bus: Protocol2<L>,
    ids: Vec<u8>,
    config: XdConfig,
    goal: Vec<u8>,
    states: Vec<Vec<u8>>,
    checks: Vec<Vec<u8>>,
}

impl<L: Link> XdTendonMotors<L> {
    /// Finds and configures the motors `ids` on `link`: each must answer a ping with model
    /// 1001 (else an Identity error naming it); then torque off, Operating Mode 0 (current),
    /// Current Limit, Return Delay Time and Bus Watchdog (0 first, clearing an earlier
    /// watchdog error) as `config` says. Returns one note per setting changed or that could
    /// not be changed; failing to turn torque off or select current mode is an error.
    pub fn open(link: L, ids: &[u8], config: XdConfig) -> Result<(Self, Vec<String>), DeviceError> {
        Self::open_with(Protocol2::new(link), ids, config)
    }

    /// [`XdTendonMotors::open`] over a configured [`Protocol2`] (timeout, retries), every
    /// motor an XD430-T350-R with `config`'s Current Limit.
    pub fn open_with(
        bus: Protocol2<L>,
        ids: &[u8],
        config: XdConfig,
    ) -> Result<(Self, Vec<String>), DeviceError> {
        let motors: Vec<MotorSetup> = (ids.iter())
            .map(|&id| MotorSetup {
                id,
                model: XD430_T350,
                current_limit_units: config.current_limit_units,
            })
            .collect();
        Self::open_motors(bus, &motors, config)
    }

    /// Finds and configures `motors` on `bus`: each id must answer a ping with its model's
    /// number (else an Identity error naming the id, the model found and the one expected,
    /// before any torque comes on); then torque off, current control, that motor's Current
    /// Limit, and `config`'s Return Delay Time and Bus Watchdog.
    pub fn open_motors(
        mut bus: Protocol2<L>,
        motors: &[MotorSetup],
        config: XdConfig,
    ) -> Result<(Self, Vec<String>), DeviceError> {
        config.check()?;
        if config.watchdog_ms == 0 {
            return Err(err(
                DeviceErrorKind::Request,
                "the tendon motors always run with the Bus Watchdog armed (watchdog_ms > 0)",
            ));
        }
        for m in motors {
            if let Some(why) = m.model.refused {
                return Err(err(
                    DeviceErrorKind::Request,
                    format!(
                        "motor {}: {} cannot drive a tendon: {why}",
                        m.id, m.model.name
                    ),
                ));
            }
            if m.current_limit_units > m.model.max_current_limit {
                return Err(err(
                    DeviceErrorKind::Request,
                    format!(
                        "motor {}: Current Limit {} units above the {}'s {}",
                        m.id, m.current_limit_units, m.model.name, m.model.max_current_limit
                    ),
                ));
            }
        }
        let mut notes = Vec::new();
        // Every identity first: a wrong motor anywhere stops the opening before any setting.
        for m in motors {
            check_identity(&mut bus, m.id, &m.model)?;
        }
        for m in motors {
            answer_every_instruction(&mut bus, m.id, &mut notes)?;
            let own = XdConfig {
                current_limit_units: m.current_limit_units,
                ..config
            };
            apply_settings(&mut bus, m.id, &own, &mut notes)?;
        }
        let n = motors.len();
        Ok((
            Self {
                bus,
                ids: motors.iter().map(|m| m.id).collect(),
                config,
                goal: Vec::with_capacity(2 * n),
                states: vec![Vec::with_capacity(usize::from(STATE_LEN)); n],
                checks: Vec::new(),
            },
            notes,
        ))
    }

    /// The Protocol 2.0 master (for register access beyond the trait).
    pub fn protocol(&mut self) -> &mut Protocol2<L> {
        &mut self.bus
    }

    /// The configuration the motors were opened with.
    pub fn config(&self) -> &XdConfig {
        &self.config
    }

    /// After a transaction: the first motor with the alert bit, as a Device error.
    fn check_alerts(&mut self) -> Result<(), DeviceError> {
        if let Some(&id) = self.bus.last_alerts().first() {
            self.bus.hardware_check(id)?;
            return Err(err(
                DeviceErrorKind::Device,
                format!("motor {id}: alert bit set, Hardware Error Status reads 0"),
            ));
        }
        Ok(())
    }
}

/// Fails unless motor `id` answers a ping as `expected`.
fn check_identity<L: Link>(
    bus: &mut Protocol2<L>,
    id: u8,
    expected: &XModel,
) -> Result<(), DeviceError> {
    let p = bus.ping(id)?.ok_or_else(|| {
        err(
            DeviceErrorKind::Identity,
            format!("motor {id}: no reply to ping (absent, other id or baud rate)"),
        )
    })?;
    if p.model_number != expected.model_number {
        let found = XModel::with_number(p.model_number).map_or_else(
            || "a model softilc does not know".to_owned(),
            |m| m.name.to_owned(),
        );
        return Err(err(
            DeviceErrorKind::Identity,
            format!(
                "motor {id}: model number {} ({found}), expected {} ({}); torque left off",
                p.model_number, expected.model_number, expected.name
            ),
        ));
    }
    Ok(())
}

/// Sets Status Return Level 2 on motor `id` if it is not, noting the change.
fn answer_every_instruction<L: Link>(
    bus: &mut Protocol2<L>,
    id: u8,
    notes: &mut Vec<String>,
) -> Result<(), DeviceError> {
    // Status Return Level 2 (answer every instruction): below it writes are never
    // confirmed. Set blind, since a motor at level 0 or 1 does not answer the write.
    let level = bus.read(id, ct::STATUS_RETURN_LEVEL, 1).map(|b| b[0]);
    if level.as_ref().map_or(true, |&l| l != 2) {
        let _ = bus.write(id, ct::STATUS_RETURN_LEVEL, &[2]);
        match bus.read(id, ct::STATUS_RETURN_LEVEL, 1).map(|b| b[0]) {
            Ok(2) => notes.push(format!(
                "motor {id}: Status Return Level was {}, set to 2",
                level.map_or("unknown".to_owned(), |l| l.to_string())
            )),
            _ => {
                return Err(err(
                    DeviceErrorKind::Device,
                    format!(
                        "motor {id}, Status Return Level (68): cannot set it to 2 (answer all)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Torque off, then current control, Current Limit, Return Delay Time and Bus Watchdog as
/// `config` says on motor `id`, noting each change (or why one could not be made).
fn apply_settings<L: Link>(
    bus: &mut Protocol2<L>,
    id: u8,
    config: &XdConfig,
    notes: &mut Vec<String>,
) -> Result<(), DeviceError> {
    bus.write(id, ct::TORQUE_ENABLE, &[0])?;
    let mode = bus.read(id, ct::OPERATING_MODE, 1)?[0];
    if mode != 0 {
        bus.write(id, ct::OPERATING_MODE, &[0])?;
        notes.push(format!(
            "motor {id}: Operating Mode was {mode}, set to 0 (current control)"
        ));
    }
    let limit = bus.read(id, ct::CURRENT_LIMIT, 2)?;
    let limit = u16::from_le_bytes([limit[0], limit[1]]);
    let want = config.current_limit_units;
    if limit != want {
        // The motors' own limit is the second barrier behind the host's limiter.
        bus.write(id, ct::CURRENT_LIMIT, &want.to_le_bytes())?;
        notes.push(format!(
            "motor {id}: Current Limit was {limit} units, set to {want} ({:.3} A)",
            f64::from(want) * ct::CURRENT_UNIT_A
        ));
    }
    let delay = u32::from(bus.read(id, ct::RETURN_DELAY_TIME, 1)?[0]) * 2;
    let want = config.return_delay_us;
    if delay != want {
        let units = (want / 2) as u8;
        notes.push(match bus.write(id, ct::RETURN_DELAY_TIME, &[units]) {
            Ok(()) => {
                format!("motor {id}: Return Delay Time was {delay} µs, set to {want} µs")
            }
            Err(e) => {
                format!("motor {id}: could not set Return Delay Time to {want} µs: {e}")
            }
        });
    }
    let wd = bus.read(id, ct::BUS_WATCHDOG, 1)?[0] as i8;
    let want = (config.watchdog_ms / 20) as u8;
    if wd < 0 {
        notes.push(format!(
            "motor {id}: Bus Watchdog error from an earlier run cleared"
        ));
    }
    let result = bus
        .write(id, ct::BUS_WATCHDOG, &[0])
        .and_then(|()| bus.write(id, ct::BUS_WATCHDOG, &[want]));
    match result {
        Ok(()) if i16::from(wd) != i16::from(want) => notes.push(format!(
            "motor {id}: Bus Watchdog was {} ms, set to {} ms",
            i32::from(wd.max(0)) * 20,
            config.watchdog_ms
        )),
        Ok(()) => {}
        Err(e) => notes.push(format!(
            "motor {id}: could not set Bus Watchdog to {} ms: {e}",
            config.watchdog_ms
        )),
    }
    Ok(())
}

/// Goal Current register units for `amps`, towards zero: a rounded unit never exceeds the
/// range the caller limited to.
fn current_units(amps: f64) -> f64 {
    (amps / ct::CURRENT_UNIT_A).trunc()
}

impl<L: Link> TendonMotorBus for XdTendonMotors<L> {
    fn ids(&self) -> &[u8] {
        &self.ids
    }

    /// The Goal Current register holds whole units of 2.69 mA, rounded towards zero.
    fn sent_current(&self, _k: usize, amps: f64) -> f64 {
        current_units(amps) * ct::CURRENT_UNIT_A
    }

    /// Off: one broadcast write reaches every motor on the bus (any id, not only ours), then
    /// each of ours is told (and confirms) in turn, going on past a motor that fails; the
    /// first failure is returned. On, motor by motor: the Bus Watchdog cleared (a trip in an
    /// earlier trial left it at −1, which locks the goal), Goal Current 0 written and
    /// confirmed (a motor never resumes an old command), the watchdog re-armed, torque on.
    fn set_torque(&mut self, on: bool) -> Result<(), DeviceError> {
        if !on {
            let broadcast = self.bus.write_broadcast(ct::TORQUE_ENABLE, &[0]);
            let mut first = broadcast.err();
            for k in 0..self.ids.len() {
                if let Err(e) = self.bus.write(self.ids[k], ct::TORQUE_ENABLE, &[0]) {
                    first.get_or_insert(e);
                }
            }
            return first.map_or(Ok(()), Err);
        }
        let period = (self.config.watchdog_ms / 20) as u8;
        for k in 0..self.ids.len() {
            let id = self.ids[k];
            self.bus.write(id, ct::BUS_WATCHDOG, &[0])?;
            self.bus.write(id, ct::GOAL_CURRENT, &[0, 0])?;
            self.bus.write(id, ct::BUS_WATCHDOG, &[period])?;
            self.bus.write(id, ct::TORQUE_ENABLE, &[1])?;
        }
        Ok(())
    }

    fn command_currents(&mut self, amps: &[f64]) -> Result<(), DeviceError> {
        if amps.len() != self.ids.len() {
            return Err(err(
                DeviceErrorKind::Request,
                format!("{} currents for {} motors", amps.len(), self.ids.len()),
            ));
        }
        let limit = i64::from(self.config.current_limit_units);
        self.goal.clear();
        for (&id, &a) in self.ids.iter().zip(amps) {
            let units = current_units(a);
            if !units.is_finite() || units.abs() > limit as f64 {
                return Err(err(
                    DeviceErrorKind::Request,
                    format!(
                        "motor {id}, Goal Current (102): {a} A outside ±{:.3} A (Current Limit {limit})",
                        limit as f64 * ct::CURRENT_UNIT_A
                    ),
                ));
            }
            self.goal.extend_from_slice(&(units as i16).to_le_bytes());
        }
        let goal = std::mem::take(&mut self.goal);
        let r = self
            .bus
            .sync_write_flat(ct::GOAL_CURRENT, 2, &self.ids, &goal);
        self.goal = goal;
        r
    }

    fn read_states(&mut self, out: &mut [MotorState]) -> Result<(), DeviceError> {
        if out.len() != self.ids.len() {
            return Err(err(
                DeviceErrorKind::Request,
                format!("{} state slots for {} motors", out.len(), self.ids.len()),
            ));
        }
        let mut states = std::mem::take(&mut self.states);
        let r = if self.config.fast_sync_read {
            self.bus
                .fast_sync_read(ct::PRESENT_CURRENT, STATE_LEN, &self.ids, &mut states)
        } else {
            self.bus
                .sync_read(ct::PRESENT_CURRENT, STATE_LEN, &self.ids, &mut states)
        };
        for (s, b) in out.iter_mut().zip(&states) {
            if b.len() == usize::from(STATE_LEN) {
                let current = i16::from_le_bytes([b[0], b[1]]);
                let velocity = i32::from_le_bytes([b[2], b[3], b[4], b[5]]);
                let position = i32::from_le_bytes([b[6], b[7], b[8], b[9]]);
                *s = MotorState {
                    position: f64::from(position) * ct::POSITION_UNIT_RAD,
                    velocity: f64::from(velocity) * ct::VELOCITY_UNIT_RAD_S,
                    current: f64::from(current) * ct::CURRENT_UNIT_A,
                };
            }
        }
        self.states = states;
        r?;
        self.check_alerts()
    }

    /// Hardware Error Status (70) and Bus Watchdog (98) of every motor in one Sync Read of
    /// 70..=98: a hardware error names the motor and its bits; a watchdog at −1 means it
    /// expired (no instruction for its period while torque was on) and the motor zeroed its goal.
    fn check_hardware(&mut self) -> Result<(), DeviceError> {
        const SPAN: u16 = ct::BUS_WATCHDOG - ct::HARDWARE_ERROR_STATUS + 1;
        let mut bufs = std::mem::take(&mut self.checks);
        bufs.resize_with(self.ids.len(), Vec::new);
        let r = self
            .bus
            .sync_read(ct::HARDWARE_ERROR_STATUS, SPAN, &self.ids, &mut bufs);
        let found = r.and_then(|()| {
            for (&id, b) in self.ids.iter().zip(&bufs) {
                if b.len() != usize::from(SPAN) {
                    continue;
                }
                if b[0] != 0 {
                    return Err(err(
                        DeviceErrorKind::Device,
                        format!(
                            "motor {id}, Hardware Error Status (70): {}",
                            ct::hardware_error_names(b[0]).join(", ")
                        ),
                    ));
                }
                if (b[usize::from(SPAN) - 1] as i8) < 0 {
                    return Err(err(
                        DeviceErrorKind::Device,
                        format!(
                            "motor {id}, Bus Watchdog (98): expired (no command for {} ms with torque on); the motor zeroed its goal",
                            self.config.watchdog_ms
                        ),
                    ));
                }
            }
            Ok(())
        });
        self.checks = bufs;
        found
    }
}
