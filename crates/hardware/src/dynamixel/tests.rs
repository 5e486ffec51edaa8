//! The host driver against the emulated bus, and the emulator's protocol behaviour.

use std::f64::consts::PI;
use std::time::Duration;

use super::control_table as ct;
use super::packet::{self as pk, Decoded, decode_packet, encode_packet};
use super::{EmulatedBus, Protocol2, XdConfig, XdTendonMotors, scan};
use crate::{
    DeviceErrorKind, FaultKind, FaultPlan, InMemoryLink, MotorState, Responder, TendonMotorBus,
};

type Link = InMemoryLink<EmulatedBus>;

fn protocol(ids: &[u8]) -> Protocol2<Link> {
    Protocol2::new(InMemoryLink::new(EmulatedBus::new(ids)))
}

fn motors(config: XdConfig) -> (XdTendonMotors<Link>, Vec<String>) {
    XdTendonMotors::open(
        InMemoryLink::new(EmulatedBus::new(&[1, 2, 3, 4])),
        &[1, 2, 3, 4],
        config,
    )
    .expect("opens")
}

fn bus(m: &mut XdTendonMotors<Link>) -> &mut EmulatedBus {
    m.protocol().link_mut().device_mut()
}

/// All status packets in `bytes`.
fn statuses(mut bytes: &[u8]) -> Vec<pk::Packet> {
    let mut found = Vec::new();
    loop {
        match decode_packet(bytes) {
            Decoded::Packet { packet, consumed } => {
                if packet.instruction == pk::INST_STATUS {
                    found.push(packet);
                }
                bytes = &bytes[consumed..];
            }
            Decoded::Invalid { consumed, .. } => bytes = &bytes[consumed..],
            Decoded::NeedMore => return found,
        }
    }
}

fn request(bus: &mut EmulatedBus, now_ms: u64, id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut tx = Vec::new();
    encode_packet(id, instruction, params, &mut tx);
    let mut out = Vec::new();
    bus.respond(&tx, Duration::from_millis(now_ms), &mut out);
    out
}

#[test]
fn scan_finds_exactly_the_four_motors() {
    let mut p = protocol(&[1, 2, 3, 4]);
    let found = scan(&mut p, 0..10).expect("scan");
    assert_eq!(
        found.iter().map(|m| m.id).collect::<Vec<_>>(),
        vec![1, 2, 3, 4]
    );
    for m in &found {
        assert_eq!(m.model_number, 1001);
        assert_eq!(m.firmware, 52);
        assert_eq!(m.return_delay_us, 500);
        assert_eq!(m.operating_mode, 3);
        assert!(!m.torque_enabled);
        assert_eq!(m.status_return_level, 2);
        assert_eq!(m.hardware_error, 0);
    }
    assert_eq!(p.ping(7).expect("no error"), None);
}

#[test]
fn open_configures_and_reports_what_it_changed() {
    let (mut m, notes) = motors(XdConfig::default());
    assert!(
        notes.contains(&"motor 2: Return Delay Time was 500 µs, set to 0 µs".to_string()),
        "{notes:?}"
    );
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("motor 4: Operating Mode was 3, set to 0"))
    );
    assert!(
        notes
            .iter()
            .any(|n| n == "motor 1: Bus Watchdog was 0 ms, set to 100 ms")
    );
    for id in 1..=4 {
        let p = m.protocol();
        assert_eq!(p.read(id, ct::OPERATING_MODE, 1).expect("read"), vec![0]);
        assert_eq!(p.read(id, ct::RETURN_DELAY_TIME, 1).expect("read"), vec![0]);
        assert_eq!(
            p.read(id, ct::CURRENT_LIMIT, 2).expect("read"),
            648u16.to_le_bytes()
        );
        assert_eq!(p.read(id, ct::BUS_WATCHDOG, 1).expect("read"), vec![5]);
        assert_eq!(p.read(id, ct::TORQUE_ENABLE, 1).expect("read"), vec![0]);
    }
    // Opening again changes nothing.
    let link = std::mem::replace(
        m.protocol().link_mut(),
        InMemoryLink::new(EmulatedBus::new(&[])),
    );
    let (_, notes) = XdTendonMotors::open(link, &[1, 2, 3, 4], XdConfig::default()).expect("opens");
    assert!(notes.is_empty(), "{notes:?}");
}

#[test]
fn open_refuses_absent_wrong_model_and_bad_config() {
    let link = InMemoryLink::new(EmulatedBus::new(&[1, 2]));
    let e = XdTendonMotors::open(link, &[1, 5], XdConfig::default()).expect_err("absent");
    assert_eq!(e.kind, DeviceErrorKind::Identity);
    assert!(e.message.contains("motor 5"), "{e}");

    let mut bus = EmulatedBus::new(&[1, 2]);
    bus.motor_mut(2).expect("present").set_model_number(1020);
    let e = XdTendonMotors::open(InMemoryLink::new(bus), &[1, 2], XdConfig::default())
        .expect_err("wrong model");
    assert_eq!(e.kind, DeviceErrorKind::Identity);
    assert!(
        e.message.contains("motor 2") && e.message.contains("1020"),
        "{e}"
    );

    for config in [
        XdConfig {
            current_limit_units: 649,
            ..XdConfig::default()
        },
        XdConfig {
            return_delay_us: 3,
            ..XdConfig::default()
        },
        XdConfig {
            return_delay_us: 510,
            ..XdConfig::default()
        },
        XdConfig {
            watchdog_ms: 30,
            ..XdConfig::default()
        },
        XdConfig {
            watchdog_ms: 0,
            ..XdConfig::default()
        },
    ] {
        let link = InMemoryLink::new(EmulatedBus::new(&[1]));
        let e = XdTendonMotors::open(link, &[1], config).expect_err("bad config");
        assert_eq!(e.kind, DeviceErrorKind::Request, "{config:?}");
    }
}

#[test]
fn currents_arrive_in_goal_current() {
    let (mut m, _) = motors(XdConfig::default());
    m.set_torque(true).expect("torque");
    m.command_currents(&[0.1, -0.2, 0.0, 1.0]).expect("sent");
    let goals: Vec<i16> = bus(&mut m)
        .motors()
        .iter()
        .map(|x| x.goal_current_units())
        .collect();
    // Towards zero: 0.1 A / 2.69 mA = 37.17 → 37; 1 A → 371.7 → 371 (never above the ask).
    assert_eq!(goals, vec![37, -74, 0, 371]);
    // What a record of the applied currents holds is what reached the register.
    for (k, (&asked, &units)) in [0.1, -0.2, 0.0, 1.0].iter().zip(&goals).enumerate() {
        let sent = m.sent_current(k, asked);
        assert!(
            (sent - f64::from(units) * ct::CURRENT_UNIT_A).abs() < 1e-15,
            "{sent}"
        );
    }
    assert!(bus(&mut m).motors().iter().all(|x| x.torque_enabled()));

    for bad in [
        [f64::NAN, 0.0, 0.0, 0.0],
        [0.0, 1.75, 0.0, 0.0],
        [0.0, 0.0, f64::INFINITY, 0.0],
    ] {
        let e = m.command_currents(&bad).expect_err("refused");
        assert_eq!(e.kind, DeviceErrorKind::Request);
        assert!(e.message.contains("Goal Current"), "{e}");
    }
    assert_eq!(
        m.command_currents(&[0.0]).expect_err("length").kind,
        DeviceErrorKind::Request
    );
    // Refused commands changed nothing.
    assert_eq!(bus(&mut m).motors()[1].goal_current_units(), -74);
}

fn check_states(fast: bool) {
    let (mut m, _) = motors(XdConfig {
        fast_sync_read: fast,
        ..XdConfig::default()
    });
    bus(&mut m)
        .motor_mut(2)
        .expect("present")
        .set_present(1024, 100, -50);
    bus(&mut m)
        .motor_mut(4)
        .expect("present")
        .set_present(-4096 * 3, -7, 600);
    let mut out = [MotorState::default(); 4];
    m.read_states(&mut out).expect("read");
    assert_eq!(out[0], MotorState::default());
    assert!((out[1].position - PI / 2.0).abs() < 1e-12);
    assert!((out[1].velocity - 100.0 * 0.229 * 2.0 * PI / 60.0).abs() < 1e-12);
    assert!((out[1].current + 0.1345).abs() < 1e-12);
    assert!((out[3].position + 6.0 * PI).abs() < 1e-12);
    assert!((out[3].current - 1.614).abs() < 1e-12);
    assert!(out[3].velocity < 0.0);
}

#[test]
fn states_read_back_in_si_units_sync_read() {
    check_states(false);
}

#[test]
fn states_read_back_in_si_units_fast_sync_read() {
    check_states(true);
}

#[test]
fn eeprom_write_with_torque_on_is_an_access_error_naming_the_register() {
    let (mut m, _) = motors(XdConfig::default());
    m.set_torque(true).expect("torque");
    let e = m
        .protocol()
        .write(3, ct::OPERATING_MODE, &[1])
        .expect_err("refused");
    assert_eq!(e.kind, DeviceErrorKind::Device);
    assert_eq!(e.message, "motor 3, Operating Mode (11): access error");
    let e = m
        .protocol()
        .write(3, ct::GOAL_CURRENT, &700i16.to_le_bytes())
        .expect_err("limit");
    assert_eq!(e.message, "motor 3, Goal Current (102): data limit error");
    let e = m
        .protocol()
        .write(3, ct::PRESENT_POSITION, &[0; 4])
        .expect_err("read-only");
    assert_eq!(e.message, "motor 3, Present Position (132): access error");
    let e = m
        .protocol()
        .write(3, ct::GOAL_CURRENT, &[1])
        .expect_err("half an item");
    assert_eq!(e.message, "motor 3, Goal Current (102): data length error");
    let e = m
        .protocol()
        .write(3, 700, &[1])
        .expect_err("beyond the table");
    assert_eq!(e.message, "motor 3, address 700: data range error");
    let e = m.protocol().read(3, 650, 20).expect_err("past the end");
    assert!(e.message.contains("data length error"), "{e}");
}

fn fault_error(kind: FaultKind) -> crate::DeviceError {
    let (mut m, _) = motors(XdConfig::default());
    bus(&mut m).set_fault(Some(FaultPlan {
        kind,
        after: Duration::ZERO,
        count: None,
    }));
    let mut out = [MotorState::default(); 4];
    m.read_states(&mut out).expect_err("fault")
}

#[test]
fn each_fault_gives_its_error_kind() {
    for kind in [
        FaultKind::Garbage,
        FaultKind::TruncateReply,
        FaultKind::CorruptCrc,
    ] {
        let e = fault_error(kind);
        assert_eq!(e.kind, DeviceErrorKind::Corrupt, "{kind:?}: {e}");
        assert!(e.message.contains("motor "), "{e}");
    }
    for kind in [FaultKind::DropReply, FaultKind::Silence] {
        let e = fault_error(kind);
        assert_eq!(e.kind, DeviceErrorKind::Timeout, "{kind:?}: {e}");
        assert!(e.message.starts_with("motor 1: no reply"), "{e}");
    }
    let e = fault_error(FaultKind::HardwareError);
    assert_eq!(e.kind, DeviceErrorKind::Device);
    assert!(
        e.message.contains("motor 1") && e.message.contains("overload"),
        "{e}"
    );
}

#[test]
fn hardware_error_turns_torque_off_and_check_hardware_names_it() {
    let (mut m, _) = motors(XdConfig::default());
    m.set_torque(true).expect("torque");
    m.check_hardware().expect("healthy");
    bus(&mut m)
        .motor_mut(3)
        .expect("present")
        .set_hardware_error(0x24);
    assert!(!bus(&mut m).motors()[2].torque_enabled());
    let e = m.check_hardware().expect_err("error");
    assert_eq!(e.kind, DeviceErrorKind::Device);
    assert!(
        e.message.contains("motor 3") && e.message.contains("overheating, overload"),
        "{e}"
    );
    // Reboot clears it.
    m.protocol().reboot(3).expect("reboot");
    m.check_hardware().expect("cleared");
}

#[test]
fn retries_recover_from_one_dropped_reply() {
    let (mut m, _) = motors(XdConfig::default());
    let plan = FaultPlan {
        kind: FaultKind::DropReply,
        after: Duration::ZERO,
        count: Some(1),
    };
    bus(&mut m).set_fault(Some(plan));
    let mut out = [MotorState::default(); 4];
    m.read_states(&mut out).expect("second attempt answers");
    for kind in [
        FaultKind::CorruptCrc,
        FaultKind::Garbage,
        FaultKind::TruncateReply,
    ] {
        bus(&mut m).set_fault(Some(FaultPlan { kind, ..plan }));
        m.read_states(&mut out).expect("recovered");
    }
    // Without retries, the single drop is a timeout.
    let mut p = protocol(&[1]).with_retries(0);
    p.link_mut().device_mut().set_fault(Some(plan));
    assert_eq!(
        p.read(1, ct::ID, 1).expect_err("dropped").kind,
        DeviceErrorKind::Timeout
    );
    assert_eq!(p.read(1, ct::ID, 1).expect("answers"), vec![1]);
}

/// Every transaction that expects replies is repeated `retries` times after a silent or
/// corrupt reply, then fails naming the motor, the transaction and the register.
#[test]
fn every_transaction_retries_alike_and_names_what_failed() {
    type Transaction = fn(&mut Protocol2<Link>) -> Result<(), crate::DeviceError>;
    let state = ct::describe_register(ct::PRESENT_CURRENT);
    let transactions: [(Transaction, String); 5] = [
        (
            |p| p.read(2, ct::ID, 1).map(drop),
            format!("motor 2: {{}} read of {}", ct::describe_register(ct::ID)),
        ),
        (
            |p| p.write(2, ct::LED, &[1]),
            format!("motor 2: {{}} write of {}", ct::describe_register(ct::LED)),
        ),
        (|p| p.reboot(2), "motor 2: {} reboot".to_owned()),
        (
            |p| p.sync_read(ct::PRESENT_CURRENT, 10, &[2], &mut [vec![]]),
            format!("motor 2: {{}} sync read of {state}"),
        ),
        (
            |p| p.fast_sync_read(ct::PRESENT_CURRENT, 10, &[2], &mut [vec![]]),
            format!("motor 2: {{}} fast sync read of {state}"),
        ),
    ];
    for (transact, expected) in &transactions {
        for (kind, words, error) in [
            (
                FaultKind::DropReply,
                "no reply to",
                DeviceErrorKind::Timeout,
            ),
            (
                FaultKind::CorruptCrc,
                "corrupt reply to",
                DeviceErrorKind::Corrupt,
            ),
        ] {
            let mut p = protocol(&[1, 2]);
            let faults = |count| {
                Some(FaultPlan {
                    kind,
                    after: Duration::ZERO,
                    count: Some(count),
                })
            };
            p.link_mut().device_mut().set_fault(faults(2));
            transact(&mut p).expect("the third attempt (second retry) answers");
            p.link_mut().device_mut().set_fault(faults(3));
            let e = transact(&mut p).expect_err("three attempts unanswered");
            assert_eq!(e.kind, error, "{e}");
            let expected = expected.replace("{}", words);
            assert!(e.message.starts_with(&expected), "{e} is not {expected}");
            transact(&mut p).expect("the faults are used up");
        }
    }
}

#[test]
fn status_errors_are_not_retried() {
    let mut p = protocol(&[1]);
    let plan = FaultPlan {
        kind: FaultKind::DropReply,
        after: Duration::ZERO,
        count: Some(1),
    };
    // A refused write comes back at once; the drop then hits the next request.
    let e = p
        .write(1, ct::MODEL_NUMBER, &[0, 0])
        .expect_err("read-only");
    assert_eq!(e.kind, DeviceErrorKind::Device);
    p.link_mut().device_mut().set_fault(Some(plan));
    p.write(1, ct::LED, &[1]).expect("retried after the drop");
}

#[test]
fn bus_watchdog_stops_a_silent_motor() {
    let mut bus = EmulatedBus::new(&[1, 2]);
    // t = 0: torque on both, watchdog 5 × 20 ms on motor 1 only, goal 50 units.
    request(
        &mut bus,
        0,
        pk::BROADCAST_ID,
        pk::INST_WRITE,
        &[ct::BUS_WATCHDOG as u8, 0, 0],
    );
    request(
        &mut bus,
        0,
        1,
        pk::INST_WRITE,
        &[ct::OPERATING_MODE as u8, 0, 0],
    );
    request(
        &mut bus,
        0,
        2,
        pk::INST_WRITE,
        &[ct::OPERATING_MODE as u8, 0, 0],
    );
    request(
        &mut bus,
        0,
        pk::BROADCAST_ID,
        pk::INST_WRITE,
        &[ct::TORQUE_ENABLE as u8, 0, 1],
    );
    request(
        &mut bus,
        0,
        1,
        pk::INST_WRITE,
        &[ct::BUS_WATCHDOG as u8, 0, 5],
    );
    let goal = [ct::GOAL_CURRENT as u8, 0, 1, 50, 0, 2, 50, 0];
    request(
        &mut bus,
        10,
        pk::BROADCAST_ID,
        pk::INST_SYNC_WRITE,
        &[&goal[..2], &[2, 0], &goal[2..]].concat(),
    );
    assert_eq!(bus.motors()[0].goal_current_units(), 50);
    // Traffic for motor 2 only does not feed motor 1's watchdog; a sync write would.
    request(&mut bus, 60, 2, pk::INST_PING, &[]);
    bus.tick(Duration::from_millis(109));
    assert_eq!(
        bus.motors()[0].bus_watchdog(),
        5,
        "not yet: 99 ms since the sync write"
    );
    bus.tick(Duration::from_millis(110));
    assert_eq!(bus.motors()[0].goal_current_units(), 0);
    assert_eq!(bus.motors()[0].bus_watchdog(), -1);
    assert!(
        bus.motors()[0].torque_enabled(),
        "torque stays on, the motor stops"
    );
    assert_eq!(
        bus.motors()[1].goal_current_units(),
        50,
        "no watchdog on motor 2"
    );
    // Goal writes refused with a data range error until Bus Watchdog is written 0.
    let reply = request(
        &mut bus,
        120,
        1,
        pk::INST_WRITE,
        &[ct::GOAL_CURRENT as u8, 0, 10, 0],
    );
    assert_eq!(statuses(&reply)[0].status_error(), Some(pk::ERR_DATA_RANGE));
    request(
        &mut bus,
        130,
        1,
        pk::INST_WRITE,
        &[ct::BUS_WATCHDOG as u8, 0, 0],
    );
    let reply = request(
        &mut bus,
        140,
        1,
        pk::INST_WRITE,
        &[ct::GOAL_CURRENT as u8, 0, 10, 0],
    );
    assert_eq!(statuses(&reply)[0].status_error(), Some(0));
    assert_eq!(bus.motors()[0].goal_current_units(), 10);
}

#[test]
fn driver_sees_the_watchdog_error_and_open_clears_it() {
    let (mut m, _) = motors(XdConfig::default());
    m.set_torque(true).expect("torque");
    // The in-memory link stamps requests with real time: jump far ahead of it.
    bus(&mut m).tick(Duration::from_secs(3600));
    let e = m
        .protocol()
        .write(2, ct::GOAL_CURRENT, &[1, 0])
        .expect_err("watchdog error");
    assert_eq!(e.message, "motor 2, Goal Current (102): data range error");
    let link = std::mem::replace(
        m.protocol().link_mut(),
        InMemoryLink::new(EmulatedBus::new(&[])),
    );
    let (mut m, notes) =
        XdTendonMotors::open(link, &[1, 2, 3, 4], XdConfig::default()).expect("opens");
    assert!(
        notes
            .iter()
            .any(|n| n.contains("motor 2: Bus Watchdog error")),
        "{notes:?}"
    );
    m.command_currents(&[0.01; 4]).expect("sent");
    // 0.01 A = 3.7 units, towards zero 3.
    assert_eq!(bus(&mut m).motors()[1].goal_current_units(), 3);
}

#[test]
fn emulator_fast_sync_read_matches_the_e_manual() {
    // e-manual Protocol 2.0, Fast Sync Read (0x8A) example: IDs 3, 7, 4 at 166, 2079, 1023.
    let mut bus = EmulatedBus::new(&[3, 4, 7]);
    for (id, pos) in [(3, 166), (7, 2079), (4, 1023)] {
        bus.motor_mut(id).expect("present").set_present(pos, 0, 0);
    }
    let reply = request(
        &mut bus,
        0,
        pk::BROADCAST_ID,
        pk::INST_FAST_SYNC_READ,
        &[0x84, 0, 4, 0, 3, 7, 4],
    );
    let expected: Vec<u8> = "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08 \
                             00 07 1F 08 00 00 16 CA 00 04 FF 03 00 00 D1 9E"
        .split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex"))
        .collect();
    assert_eq!(reply, expected);
    let mut p = protocol(&[3, 4, 7]);
    for (id, pos) in [(3, 166), (7, 2079), (4, 1023)] {
        p.link_mut()
            .device_mut()
            .motor_mut(id)
            .expect("present")
            .set_present(pos, 0, 0);
    }
    let mut out = vec![Vec::new(); 3];
    p.fast_sync_read(ct::PRESENT_POSITION, 4, &[3, 7, 4], &mut out)
        .expect("read");
    assert_eq!(
        out,
        vec![
            166i32.to_le_bytes().to_vec(),
            2079i32.to_le_bytes().to_vec(),
            1023i32.to_le_bytes().to_vec()
        ]
    );
    let e = p
        .fast_sync_read(ct::PRESENT_POSITION, 4, &[3, 9], &mut out[..2])
        .expect_err("9 absent");
    assert!(e.message.contains("motor 9"), "{e}");
}

#[test]
fn emulator_protocol_rules() {
    let mut bus = EmulatedBus::new(&[2, 1]);
    // Broadcast ping: every motor, in id order.
    let ids: Vec<u8> = statuses(&request(&mut bus, 0, pk::BROADCAST_ID, pk::INST_PING, &[]))
        .iter()
        .map(|p| p.id)
        .collect();
    assert_eq!(ids, vec![1, 2]);
    // Absent id: silence. Broadcast read/write: silence.
    assert!(request(&mut bus, 0, 9, pk::INST_PING, &[]).is_empty());
    assert!(request(&mut bus, 0, pk::BROADCAST_ID, pk::INST_READ, &[7, 0, 1, 0]).is_empty());
    assert!(request(&mut bus, 0, pk::BROADCAST_ID, pk::INST_WRITE, &[65, 0, 1]).is_empty());
    // Sync read: listed order, absent ids skipped.
    let r = statuses(&request(
        &mut bus,
        0,
        pk::BROADCAST_ID,
        pk::INST_SYNC_READ,
        &[7, 0, 1, 0, 2, 5, 1],
    ));
    assert_eq!(
        r.iter()
            .map(|p| (p.id, p.params.clone()))
            .collect::<Vec<_>>(),
        vec![(2, vec![0, 2]), (1, vec![0, 1])]
    );
    // Bad CRC to a present id: CRC error status; to an absent one: nothing; garbage skipped.
    let mut tx = vec![0x13, 0x37];
    encode_packet(1, pk::INST_READ, &[7, 0, 1, 0], &mut tx);
    *tx.last_mut().expect("non-empty") ^= 0x55;
    let mut out = Vec::new();
    bus.respond(&tx, Duration::ZERO, &mut out);
    assert_eq!(statuses(&out)[0].status_error(), Some(pk::ERR_CRC));
    // Status Return Level 1: reads answered, writes not; 0: only pings.
    request(
        &mut bus,
        0,
        1,
        pk::INST_WRITE,
        &[ct::STATUS_RETURN_LEVEL as u8, 0, 1],
    );
    assert!(request(&mut bus, 0, 1, pk::INST_WRITE, &[65, 0, 1]).is_empty());
    assert_eq!(
        statuses(&request(&mut bus, 0, 1, pk::INST_READ, &[65, 0, 1, 0]))[0].params,
        vec![0, 1]
    );
    request(
        &mut bus,
        0,
        1,
        pk::INST_WRITE,
        &[ct::STATUS_RETURN_LEVEL as u8, 0, 0],
    );
    assert!(request(&mut bus, 0, 1, pk::INST_READ, &[65, 0, 1, 0]).is_empty());
    assert_eq!(
        statuses(&request(&mut bus, 0, 1, pk::INST_PING, &[])).len(),
        1
    );
    // Reboot (no status at level 0) restores RAM: level 2 and LED off again.
    assert!(request(&mut bus, 0, 1, pk::INST_REBOOT, &[]).is_empty());
    assert_eq!(
        statuses(&request(&mut bus, 0, 1, pk::INST_READ, &[65, 0, 4, 0]))[0].params,
        vec![0, 0, 0, 0, 2]
    );
    // Unknown instruction: instruction error.
    assert_eq!(
        statuses(&request(&mut bus, 0, 2, 0x42, &[]))[0].status_error(),
        Some(pk::ERR_INSTRUCTION)
    );
    // Bulk read through the driver.
    let mut p = protocol(&[1, 2]);
    let got = p
        .bulk_read(&[
            (1, ct::PRESENT_INPUT_VOLTAGE, 2),
            (2, ct::PRESENT_TEMPERATURE, 1),
        ])
        .expect("bulk");
    assert_eq!(got, vec![vec![120, 0], vec![30]]);
    // Bulk write (the e-manual's example values), read back.
    p.bulk_write(&[
        (1, ct::MAX_VOLTAGE_LIMIT, &[150, 0]),
        (2, ct::TEMPERATURE_LIMIT, &[70]),
    ])
    .expect("bulk write");
    assert_eq!(
        p.read(1, ct::MAX_VOLTAGE_LIMIT, 2).expect("read"),
        vec![150, 0]
    );
    assert_eq!(p.read(2, ct::TEMPERATURE_LIMIT, 1).expect("read"), vec![70]);
}

#[test]
fn host_cycle_is_cheap() {
    let (mut m, _) = motors(XdConfig::default());
    let mut out = [MotorState::default(); 4];
    let n = 2000;
    let t = std::time::Instant::now();
    for _ in 0..n {
        m.command_currents(&[0.1, 0.2, 0.3, 0.4]).expect("sent");
        m.read_states(&mut out).expect("read");
    }
    // Host and emulator together, test build (opt-level 1): generous bound.
    let per_cycle = t.elapsed() / n;
    eprintln!("host + emulator cycle: {per_cycle:?}");
    assert!(
        per_cycle < Duration::from_millis(1),
        "{per_cycle:?} per cycle"
    );
}

#[test]
fn open_raises_a_silent_status_return_level_to_answer_all() {
    let mut bus = EmulatedBus::new(&[1, 2]);
    // Level 0: motor 2 answers only pings (set on its table through a broadcast write).
    let mut out = Vec::new();
    let mut req = Vec::new();
    pk::encode_packet(
        pk::BROADCAST_ID,
        pk::INST_WRITE,
        &[ct::STATUS_RETURN_LEVEL as u8, 0, 0],
        &mut req,
    );
    bus.respond(&req, Duration::ZERO, &mut out);
    let (_, notes) = XdTendonMotors::open(InMemoryLink::new(bus), &[1, 2], XdConfig::default())
        .expect("opens after raising the level");
    assert!(
        notes
            .iter()
            .any(|n| n.contains("motor 2: Status Return Level was")),
        "{notes:?}"
    );
}

#[test]
fn check_hardware_reports_an_expired_watchdog_and_torque_on_rearms_it_from_zero_goal() {
    let (mut m, _) = motors(XdConfig::default());
    m.set_torque(true).expect("on");
    m.command_currents(&[0.1; 4]).expect("sent");
    // No instruction for an hour of the link's clock: every watchdog expires.
    bus(&mut m).tick(Duration::from_secs(3600));
    let e = m.check_hardware().expect_err("watchdog expired");
    assert!(e.message.contains("Bus Watchdog (98): expired"), "{e}");
    m.set_torque(false).expect("off");
    m.set_torque(true).expect("re-armed and on");
    m.check_hardware().expect("clear again");
    for motor in bus(&mut m).motors() {
        assert!(motor.torque_enabled());
        assert_eq!(
            motor.goal_current_units(),
            0,
            "torque on starts from a zero goal"
        );
        assert_eq!(motor.bus_watchdog(), 5, "100 ms armed again");
    }
}

/// A rig of mixed models: each motor is checked against the model the rig file names, and a
/// mismatch anywhere stops the opening before any motor is configured (torque stays off, no
/// setting written), naming the id, the model found and the model expected.
#[test]
fn open_motors_checks_each_model_before_touching_any_motor() {
    use crate::dynamixel::{MotorSetup, XModel};
    let xd = XModel::named("XD430-T350").expect("driven");
    let xm = XModel::named("XM430-W350").expect("driven");
    let mut bus = EmulatedBus::new(&[11, 12, 13]);
    bus.motor_mut(12).expect("present").set_model(&xm);
    // Operating Mode 3 (position, the factory value): a configured motor would be at 0.
    let setups = [
        MotorSetup {
            id: 11,
            model: xd,
            current_limit_units: 600,
        },
        MotorSetup {
            id: 12,
            model: xm,
            current_limit_units: 1100,
        },
        MotorSetup {
            id: 13,
            model: xd,
            current_limit_units: 600,
        },
    ];
    let (mut motors, _) = XdTendonMotors::open_motors(
        Protocol2::new(InMemoryLink::new(bus)),
        &setups,
        XdConfig::default(),
    )
    .expect("the models the rig names");
    let p = motors.protocol();
    assert_eq!(
        p.read(12, ct::CURRENT_LIMIT, 2).expect("read"),
        1100u16.to_le_bytes()
    );
    assert_eq!(
        p.read(11, ct::CURRENT_LIMIT, 2).expect("read"),
        600u16.to_le_bytes()
    );

    // The rig file says XD430 for motor 12, which is an XM430-W350.
    let mut bus = EmulatedBus::new(&[11, 12, 13]);
    bus.motor_mut(12).expect("present").set_model(&xm);
    let wrong = [
        setups[0],
        MotorSetup {
            model: xd,
            current_limit_units: 600,
            ..setups[1]
        },
        setups[2],
    ];
    let mut link = InMemoryLink::new(bus);
    let e =
        match XdTendonMotors::open_motors(Protocol2::new(&mut link), &wrong, XdConfig::default()) {
            Err(e) => e,
            Ok(_) => panic!("a wrong model opened"),
        };
    assert_eq!(e.kind, DeviceErrorKind::Identity);
    assert!(
        e.message
            .contains("motor 12: model number 1020 (XM430-W350), expected 1001 (XD430-T350)"),
        "{e}"
    );
    for motor in link.device().motors() {
        assert!(!motor.torque_enabled(), "motor {} torque", motor.id());
        assert_eq!(
            motor.operating_mode(),
            3,
            "motor {} was configured",
            motor.id()
        );
    }

    // A model without current control is refused before the bus is touched.
    let xl = crate::dynamixel::X_MODELS
        .iter()
        .find(|m| m.name == "XL430-W250")
        .copied()
        .expect("listed");
    let e = XdTendonMotors::open_motors(
        Protocol2::new(InMemoryLink::new(EmulatedBus::new(&[1]))),
        &[MotorSetup {
            id: 1,
            model: xl,
            current_limit_units: 1,
        }],
        XdConfig::default(),
    )
    .expect_err("no current mode");
    assert!(
        e.message.contains("XL430-W250 cannot drive a tendon"),
        "{e}"
    );
}
