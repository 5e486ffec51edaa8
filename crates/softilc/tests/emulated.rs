//! The whole hardware path against the emulators, in real time: drivers, pseudo-terminals,
//! the emulated motors and IMU backed by the twin, the trial runner and its safety stops.
//! Each test takes real seconds (trials run at 100 Hz) and mostly waits on the clock, so this
//! file has its own harness (libtest-mimic: libtest's command line). It runs them one at a
//! time (`RUST_TEST_THREADS` overrides): side by side, even at real-time priority, they
//! starved the emulators on two cores now and then (25 overruns in one 301-sample trial in CI,
//! against 15 allowed; one failure in four runs of two at a time), and a flaky test says
//! nothing (docs/rig.md).

use libtest_mimic::{Arguments, Trial};
use softilc::{HardwareTarget, RunOptions, Summary};
use std::path::PathBuf;
use std::time::Duration;

/// Options of libtest's command line that take a value (the word after them is no filter).
const VALUED: [&str; 6] = [
    "--test-threads",
    "--logfile",
    "--skip",
    "--color",
    "--format",
    "-Z",
];

fn main() -> std::process::ExitCode {
    // libtest takes any number of filters, libtest-mimic one: keep the first for it and apply
    // them all here, so that `cargo test --workspace -- a b` works as in every other binary.
    let mut filters = Vec::new();
    let mut rest = Vec::new();
    let mut words = std::env::args();
    rest.extend(words.next());
    while let Some(word) = words.next() {
        if VALUED.contains(&word.as_str()) {
            rest.push(word);
            rest.extend(words.next());
        } else if word.starts_with('-') {
            rest.push(word);
        } else {
            filters.push(word);
        }
    }
    let mut args = Arguments::from_iter(rest);
    let exact = args.exact;
    if args.test_threads.is_none() {
        args.test_threads = std::env::var("RUST_TEST_THREADS")
            .ok()
            .and_then(|n| n.parse().ok())
            .or(Some(1));
    }
    let trial = |name: &'static str, check: fn()| {
        Trial::test(name, move || {
            check();
            Ok(())
        })
    };
    let trials: Vec<Trial> = vec![
        trial(
            "disturbance_through_the_emulators_converges_like_the_simulation",
            disturbance_through_the_emulators_converges_like_the_simulation,
        ),
        trial(
            "motors_that_stop_answering_end_the_run_with_the_trials_so_far_saved",
            motors_that_stop_answering_end_the_run_with_the_trials_so_far_saved,
        ),
        trial(
            "an_imu_sending_garbage_ends_the_run_naming_the_imu",
            an_imu_sending_garbage_ends_the_run_naming_the_imu,
        ),
        trial(
            "a_single_dropped_reply_is_retried_and_the_run_goes_on",
            a_single_dropped_reply_is_retried_and_the_run_goes_on,
        ),
        trial(
            "a_lab_rig_from_its_file_learns_like_the_simulation",
            a_lab_rig_from_its_file_learns_like_the_simulation,
        ),
        trial(
            "the_three_tendon_rig_learns_track_like_its_simulation",
            the_three_tendon_rig_learns_track_like_its_simulation,
        ),
        trial(
            "the_authors_arduino_imu_learns_like_the_simulation",
            the_authors_arduino_imu_learns_like_the_simulation,
        ),
        trial(
            "a_stalled_imu_stream_ends_the_run_naming_the_imu",
            a_stalled_imu_stream_ends_the_run_naming_the_imu,
        ),
        trial(
            "excitation_through_the_emulators_identifies_the_hidden_arm",
            excitation_through_the_emulators_identifies_the_hidden_arm,
        ),
    ]
    .into_iter()
    .filter(|t| {
        filters.is_empty()
            || filters.iter().any(|f| {
                if exact {
                    t.name() == f
                } else {
                    t.name().contains(f.as_str())
                }
            })
    })
    .collect();
    libtest_mimic::run(&args, trials).exit_code()
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-emulated-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn disturbance() -> softilc::Scenario {
    softilc::load_scenario(&repo().join("scenarios/disturbance.ron")).expect("shipped scenario")
}

fn emulated(
    out: PathBuf,
    motor_fault: Option<hardware::FaultPlan>,
    imu_fault: Option<hardware::FaultPlan>,
) -> RunOptions {
    RunOptions {
        hardware: Some(HardwareTarget::Emulated {
            motor_fault,
            imu_fault,
            imu_mount: [0.1, -0.2, 0.3],
            rig: softilc::paper_rig(),
        }),
        ..RunOptions::simulated(out, true)
    }
}

fn final_rms(s: &Summary) -> f64 {
    s.per_iteration().last().map_or(f64::NAN, |r| r.rms)
}

/// The issue's end-to-end check: Disturbance learned through the emulated devices converges
/// like the pure simulation (final RMS within 2× of it), at the scheduled rate.
fn disturbance_through_the_emulators_converges_like_the_simulation() {
    let scenario = disturbance();
    let dir = temp_dir("e2e");
    let emu = learns_like_the_simulation(
        &scenario,
        softilc::paper_rig(),
        [0.1, -0.2, 0.3],
        &dir,
        "Disturbance",
    );
    let out = dir.join("emulated");
    assert!(emu.runs.len() == 1, "variants stay on the twin");
    let rig = emu.rig.clone().expect("hardware summary");
    assert_eq!(rig.mode, "emulated");
    assert!(
        rig.notes.iter().any(|n| n.contains("mlockall")),
        "the run says whether its memory is locked: {:?}",
        rig.notes
    );
    assert_eq!(
        rig.notes
            .iter()
            .filter(|n| n.contains("real-time priority"))
            .count(),
        1,
        "the run says once whether its trial loop runs at real-time priority: {:?}",
        rig.notes
    );
    assert!(
        scenario.baseline().is_none(),
        "Disturbance has no PD baseline"
    );
    assert_eq!(rig.trials.len(), emu.iterations(), "every trial timed");
    for t in &rig.trials {
        assert!((t.period_mean - 0.01).abs() < 2e-4, "{t:?}");
        assert!(t.overruns <= t.samples / 20, "{t:?}");
    }
    let margin = rig.emulator.expect("emulator figures").realtime_margin;
    assert!(margin > 1.0, "the emulator fell behind real time: {margin}");
    assert!(out.join("traces/ilc/iteration-00.csv").exists());
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary written"))
            .expect("valid JSON");
    assert_eq!(
        on_disk["rig"]["trials"].as_array().map(Vec::len),
        Some(emu.iterations())
    );
}

/// A fault mid-run ends the learning with the fault named, the completed trials on disk.
fn fault_run(
    tag: &str,
    motor: Option<hardware::FaultPlan>,
    imu: Option<hardware::FaultPlan>,
) -> (Summary, PathBuf) {
    fault_run_on(tag, softilc::paper_rig(), motor, imu)
}

/// [`fault_run`] through `rig`.
fn fault_run_on(
    tag: &str,
    rig: softilc::Rig,
    motor: Option<hardware::FaultPlan>,
    imu: Option<hardware::FaultPlan>,
) -> (Summary, PathBuf) {
    let mut scenario = disturbance();
    scenario.spec.stop.max_iterations = 3;
    let out = temp_dir(tag);
    let mut options = emulated(out.clone(), motor, imu);
    if let Some(HardwareTarget::Emulated { rig: target, .. }) = &mut options.hardware {
        *target = rig;
    }
    let summary = softilc::run_scenario(&scenario, &options)
        .expect("a device fault is reported in the summary, not a crash");
    (summary, out)
}

fn arduino_rig() -> softilc::Rig {
    softilc::load_rig(&repo().join("scenarios/rigs/paper-rig-arduino.ron")).expect("shipped rig")
}

/// The paper's rig as its authors wired the IMU (`paper-rig-arduino.ron`): the BNO055 read by
/// an Arduino that streams Euler angles in degrees after a handshake. Disturbance through the
/// emulated board converges like the pure simulation (final RMS within 2×), two decimals of a
/// degree and all.
fn the_authors_arduino_imu_learns_like_the_simulation() {
    let dir = temp_dir("arduino");
    let emu = learns_like_the_simulation(
        &disturbance(),
        arduino_rig(),
        [0.1, -0.2, 0.3],
        &dir,
        "Arduino IMU",
    );
    let notes = emu.rig.map(|r| r.notes).unwrap_or_default();
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("IMU stream (EulerDegrees): handshake done")),
        "{notes:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The stream stops mid-trial (the board hangs): the trial ends within the stale limit with
/// the IMU named, torque off, trial 0 kept.
fn a_stalled_imu_stream_ends_the_run_naming_the_imu() {
    let fault = hardware::FaultPlan {
        kind: hardware::FaultKind::Silence,
        // The handshake adds the sketch's second of `handshake2` before calibration.
        after: MID_TRIAL_1 + Duration::from_secs(1),
        count: None,
    };
    let (s, out) = fault_run_on("stream-stall", arduino_rig(), None, Some(fault));
    let error = s.runs[0].error.clone().expect("the run names its fault");
    assert!(
        error.contains("iteration 1")
            && error.contains("IMU stream (EulerDegrees)")
            && error.contains("stalled"),
        "{error}"
    );
    assert!(error.contains("torque off"), "{error}");
    assert_eq!(s.per_iteration().len(), 1, "trial 0 completed and was kept");
    assert!(out.join("traces/ilc/iteration-00.csv").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// Calibration (3 s) and trial 0 (2.5 s settling, 3 s, 0.5 s rest) end near 9 s; the fault
/// starts in trial 1, after its settling.
const MID_TRIAL_1: Duration = Duration::from_millis(12_500);

fn motors_that_stop_answering_end_the_run_with_the_trials_so_far_saved() {
    let fault = hardware::FaultPlan {
        kind: hardware::FaultKind::Silence,
        after: MID_TRIAL_1,
        count: None,
    };
    let (s, out) = fault_run("silence", Some(fault), None);
    let error = s.runs[0].error.clone().expect("the run names its fault");
    assert!(
        error.contains("iteration 1") && error.contains("timeout"),
        "{error}"
    );
    assert!(error.contains("motor"), "{error}");
    assert!(error.contains("torque off"), "{error}");
    assert_eq!(s.per_iteration().len(), 1, "trial 0 completed and was kept");
    assert!(out.join("traces/ilc/iteration-00.csv").exists());
    let notes = s.rig.expect("hardware summary").notes;
    assert!(notes.iter().any(|n| n.contains("timeout")), "{notes:?}");
}

fn an_imu_sending_garbage_ends_the_run_naming_the_imu() {
    let fault = hardware::FaultPlan {
        kind: hardware::FaultKind::Garbage,
        after: MID_TRIAL_1,
        count: None,
    };
    let (s, out) = fault_run("garbage", None, Some(fault));
    let error = s.runs[0].error.clone().expect("the run names its fault");
    assert!(
        error.contains("IMU") && error.contains("iteration 1"),
        "{error}"
    );
    assert_eq!(s.per_iteration().len(), 1);
    assert!(out.join("summary.json").exists());
}

fn a_single_dropped_reply_is_retried_and_the_run_goes_on() {
    let fault = hardware::FaultPlan {
        kind: hardware::FaultKind::DropReply,
        after: MID_TRIAL_1,
        count: Some(1),
    };
    let (s, _) = fault_run("drop", Some(fault), None);
    assert!(s.runs[0].error.is_none(), "{:?}", s.runs[0].error);
    assert_eq!(s.per_iteration().len(), 3);
}

/// Another lab's rig, described in a file and emulated from it: ids 11–14, XM430-W350 motors
/// (another Model Number, torque constant and Current Limit), 8 mm spools, motor 12 mounted
/// mirrored. Disturbance through it converges like the pure simulation (final RMS within 2×),
/// and the run says which motor it flipped.
fn a_lab_rig_from_its_file_learns_like_the_simulation() {
    let dir = temp_dir("lab-rig");
    let file = dir.join("lab.ron");
    std::fs::write(
        &file,
        r#"Rig(
    name: "lab-xm430",
    motors: (
        baud: 1000000,
        tendons: [
            (id: 11, model: "XM430-W350", spool_radius: 0.008),
            (id: 12, model: "XM430-W350", spool_radius: 0.008, winds: Negative),
            (id: 13, model: "XM430-W350", spool_radius: 0.008),
            (id: 14, model: "XM430-W350", spool_radius: 0.008),
        ],
    ),
    imu: (kind: Bno055, baud: 115200, mount: (0.1, -0.2, 0.3)),
)
"#,
    )
    .expect("write the rig file");
    let rig = softilc::load_rig(&file).expect("a valid rig file");
    let emu = learns_like_the_simulation(&disturbance(), rig, [0.1, -0.2, 0.3], &dir, "lab rig");
    let notes = emu
        .rig
        .as_ref()
        .map(|r| r.notes.clone())
        .unwrap_or_default();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("motors 12 wind with negative current")),
        "{notes:?}"
    );
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("motor 11: Current Limit")),
        "the XM430's own Current Limit is set: {notes:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The second shipped rig: Track on the three-tendon twin (`track-3.ron`), through the
/// emulated `three-tendon-xm430.ron` (ids 11–13, XM430-W350, 8 mm spools, motor 12 mirrored),
/// converges like its pure simulation (final RMS within 2×).
fn the_three_tendon_rig_learns_track_like_its_simulation() {
    let dir = temp_dir("three-tendon");
    let scenario =
        softilc::load_scenario(&repo().join("scenarios/track-3.ron")).expect("shipped scenario");
    let rig = softilc::load_rig(&repo().join("scenarios/rigs/three-tendon-xm430.ron"))
        .expect("shipped rig");
    learns_like_the_simulation(&scenario, rig, [0.0; 3], &dir, "three-tendon rig");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `scenario` on its twin and through `rig` emulated (IMU mounted `imu_mount`), into `dir`:
/// both converge, the emulated run's final RMS within 2× of the simulation's. Returns the
/// emulated run.
fn learns_like_the_simulation(
    scenario: &softilc::Scenario,
    rig: softilc::Rig,
    imu_mount: [f64; 3],
    dir: &std::path::Path,
    label: &str,
) -> Summary {
    let sim = softilc::run_scenario(scenario, &RunOptions::simulated(dir.join("sim"), true))
        .expect("simulated run");
    let options = RunOptions {
        hardware: Some(HardwareTarget::Emulated {
            motor_fault: None,
            imu_fault: None,
            imu_mount,
            rig,
        }),
        ..RunOptions::simulated(dir.join("emulated"), true)
    };
    let emu = softilc::run_scenario(scenario, &options).expect("emulated run");
    let rms: Vec<f64> = emu.per_iteration().iter().map(|r| r.rms).collect();
    eprintln!("{label}, emulated RMS per iteration: {rms:?}");
    eprintln!(
        "{label}, simulated RMS per iteration: {:?}",
        sim.per_iteration()
            .iter()
            .map(|r| r.rms)
            .collect::<Vec<_>>()
    );
    assert!(sim.converged(), "{label}: the simulation converges");
    assert!(
        emu.converged() && final_rms(&emu) <= 2.0 * final_rms(&sim),
        "{label}: final RMS {} vs simulation {}: {rms:?}, error {:?}, notes {:?}",
        final_rms(&emu),
        final_rms(&sim),
        emu.runs[0].error,
        emu.rig.as_ref().map(|r| &r.notes)
    );
    emu
}

/// Identification through the whole hardware path: `softilc excite --emulated` records the
/// hidden arm `rig-delta-pcc-unknown.ron` through the emulated motors and IMU (calibration,
/// torque off between trials, `q` from the estimator, each period's currents held), and the
/// fit from a start file with the weighed mass (1.3 kg) and a constant force on δL (its
/// calibration rests on the start model) finds κ, d and κ_δL within 2 % and d_δL within 5 %,
/// the issue's targets, under the default 10 % limit on standard errors (docs/identify.md).
/// That needs the tensions the motors were sent (the 2.69 mA current unit, rounded towards
/// zero, is 0.48 N on the rig's spools) and the input's delay fitted: the motors' 1 ms current
/// loop reads as a 1 ms delay of each period's tension (a first-order lag's mean over a 10 ms
/// period trails by its time constant), and the emulator's 2 ms physics sub-steps add up to
/// one more; the host's clock sees neither.
fn excitation_through_the_emulators_identifies_the_hidden_arm() {
    let dir = temp_dir("excite");
    let data = dir.join("data");
    let target = HardwareTarget::Emulated {
        motor_fault: None,
        imu_fault: None,
        imu_mount: [0.0; 3],
        rig: softilc::paper_rig(),
    };
    let written = softilc::excite_on_hardware(
        &repo().join("scenarios/robots/rig-delta-pcc.ron"),
        Some(&repo().join("scenarios/robots/rig-delta-pcc-unknown.ron")),
        &identify::ExcitationSettings::default(),
        &target,
        &data,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )
    .expect("excitation through the emulators");
    assert_eq!(written.len(), 2);
    // Held out: another seed, 35 s (the static holds and 14 s of multisine).
    let held_out = dir.join("held-out");
    softilc::excite_on_hardware(
        &repo().join("scenarios/robots/rig-delta-pcc.ron"),
        Some(&repo().join("scenarios/robots/rig-delta-pcc-unknown.ron")),
        &identify::ExcitationSettings {
            duration: 35.0,
            seed: 2,
            ..identify::ExcitationSettings::default()
        },
        &target,
        &held_out,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )
    .expect("held-out excitation through the emulators");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data.join("excitation.json")).expect("manifest"))
            .expect("JSON");
    assert_eq!(manifest["input_hold"], "zero-order");
    let measured = manifest["input_delay"].as_f64().expect("the host's delay");
    assert!(measured > 0.0 && measured < 0.01, "{measured} s");
    for t in manifest["rig"]["trials"].as_array().expect("timed trials") {
        assert!(
            t["overruns"].as_u64().expect("overruns")
                <= t["samples"].as_u64().expect("samples") / 20,
            "{t}"
        );
    }
    let start = dir.join("weighed.ron");
    std::fs::write(
        &start,
        std::fs::read_to_string(repo().join("scenarios/robots/rig-delta-pcc.ron"))
            .expect("robot")
            .replace("mass: 1.0,", "mass: 1.3,"),
    )
    .expect("write");
    let found = softilc::identify(&softilc::IdentifyRequest {
        data: vec![data.clone()],
        robot: start,
        free: ["kappa", "d", "kappa_dl", "d_dl"]
            .map(String::from)
            .to_vec(),
        out: dir.join("fitted.ron"),
        validate: vec![held_out],
        smoothing: (25, 6),
        options: identify::FitOptions::default(),
        dl_offset: true,
        output_error: None,
    })
    .expect("a fit");
    let truth = [7.0, 7.5, 7000.0, 150.0];
    for (i, name) in ["kappa", "d", "kappa_dl", "d_dl"].iter().enumerate() {
        let rel = found.fit.values[i] / truth[i] - 1.0;
        eprintln!(
            "through the emulators: {name} {:.5e} ± {:.1e}, error {:+.3} %",
            found.fit.values[i],
            found.fit.std_errors[i],
            100.0 * rel
        );
        let target = if i < 3 { 0.02 } else { 0.05 };
        assert!(rel.abs() < target, "{name}: {:+.3} %", 100.0 * rel);
    }
    let (_, delay, error) = (found.data_terms())
        .find(|(name, _, _)| *name == identify::INPUT_DELAY)
        .expect("the input delay is fitted on held data");
    eprintln!(
        "through the emulators: input delay {delay:.3e} ± {error:.1e} s (host {measured:.1e} s)"
    );
    // The current loop's 1 ms, plus up to one 2 ms physics sub-step before a command reaches
    // the arm (the emulator's clock runs in its own phase to the host's: 1.0, 1.03 and 1.8 ms
    // in three runs).
    assert!((0.5e-3..3.5e-3).contains(&delay), "{delay} s");
    // The held-out trials, replayed as held with that delay: the fitted model reproduces
    // every coordinate better than the start model, the bends to 95 % (δL to 80 %: the
    // calibration's offset, fitted as a force of the data, is not written into the file).
    assert_eq!(found.validation.len(), 2);
    for (fitted, start) in &found.validation {
        for i in 0..3 {
            let (f, s) = (fitted.fit_percent[i], start.fit_percent[i]);
            eprintln!(
                "through the emulators: {} coordinate {i}: fit {f:.1} % (start {s:.1} %)",
                fitted.trial
            );
            assert!(
                f > s && f > if i < 2 { 95.0 } else { 80.0 },
                "{}: {i}: {f} against {s}",
                fitted.trial
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
