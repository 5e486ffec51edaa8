//! A true plant that differs from the learning model: its own robot (ΔPCC under PCC), scaled
//! parameters, σ̄ on the true plant, and the errors of bad plant specifications.

use softilc::{RunOptions, Summary, load_scenario, run_scenario};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh folder with the shipped robots beside it, for scenario files written by the tests.
fn scenario_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-plant-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("robots")).expect("temp dir");
    for entry in std::fs::read_dir(repo().join("scenarios/robots")).expect("robots") {
        let path = entry.expect("entry").path();
        std::fs::copy(
            &path,
            dir.join("robots").join(path.file_name().expect("name")),
        )
        .expect("copy robot");
    }
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).expect("write scenario");
    path
}

fn run(path: &Path, out: &Path) -> Summary {
    let scenario = load_scenario(path).unwrap_or_else(|e| panic!("{e}"));
    run_scenario(&scenario, &RunOptions::simulated(out.to_owned(), true))
        .unwrap_or_else(|e| panic!("{e:#}"))
}

/// The same physical task for the ΔPCC arm, learned through `robot` (`rig-pcc` or
/// `rig-delta-pcc`) in that robot's coordinates: from θ = 0.3 rad at φ = −0.7 to θ = 0.45 rad
/// at φ = −1.2, shortening 5 → 8 mm.
///
/// `K_P = 5`, `K_V = 0.5`: the tendons now deliver the learned moments in full (issue 18). Until
/// 27e8bad the clamp on the slack tendon delivered about half of them, and at twice these gains
/// the PCC model's learning overshot once the moments arrived whole (RMS 0.47 → 0.19, not
/// converging in 15 trials; at these gains both runs converge in 11).
fn arm_task(name: &str, robot: &str, plant: &str) -> String {
    let (from, to) = if robot == "rig-pcc" {
        ([-0.7, 0.3, -5e-3], [-1.2, 0.45, -8e-3])
    } else {
        let delta = |phi: f64, theta: f64, dl: f64| [theta * phi.cos(), theta * phi.sin(), dl];
        (delta(-0.7, 0.3, -5e-3), delta(-1.2, 0.45, -8e-3))
    };
    format!(
        r#"Scenario(
    name: "{name}",
    robot: "robots/{robot}.ron",
    plant: ({plant}),
    reference: MinimumJerk(from: {from:?}, to: {to:?}, duration: 3.0),
    controller: (gain: InputInverse, kp: 5.0, kv: 0.5, acceleration_weight: 0.0, initial_guess: Zero, tension_limits: (0.1, 200.0)),
    stop: (tolerance: 0.01, max_iterations: 15),
)"#
    )
}

/// The last trial's final configuration `q(t_f)` (model coordinates), from its trace.
fn final_configuration(out: &Path, summary: &Summary) -> Vec<f64> {
    let trace = out.join(format!(
        "traces/ilc/iteration-{:02}.csv",
        summary.iterations() - 1
    ));
    let text = std::fs::read_to_string(trace).expect("trace");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    let last: Vec<&str> = text.lines().last().expect("rows").split(',').collect();
    (0..3)
        .map(|i| {
            let column = header
                .iter()
                .position(|h| *h == format!("q{i}"))
                .expect("q");
            last[column].parse().expect("number")
        })
        .collect()
}

#[test]
fn a_delta_pcc_plant_under_a_pcc_model_tracks_like_the_matched_twin() {
    let dir = scenario_dir("delta-under-pcc");
    let matched_file = write(&dir, "matched", &arm_task("matched", "rig-delta-pcc", ""));
    let matched = run(&matched_file, &dir.join("out-matched"));
    let plant = r#"robot: "robots/rig-delta-pcc.ron""#;
    let mapped = run(
        &write(&dir, "mapped", &arm_task("mapped", "rig-pcc", plant)),
        &dir.join("out-mapped"),
    );
    for s in [&matched, &mapped] {
        let rms: Vec<f64> = s.per_iteration().iter().map(|i| i.rms).collect();
        assert!(
            s.converged() && s.runs[0].error.is_none(),
            "{}: {rms:?}",
            s.scenario
        );
        assert!(s.per_iteration().last().expect("trials").final_error < 0.01);
    }
    // Both end in the same physical pose: the PCC run's q(t_f) mapped to ΔPCC coordinates.
    let [phi, theta, dl]: [f64; 3] = final_configuration(&dir.join("out-mapped"), &mapped)
        .try_into()
        .expect("three coordinates");
    let through_pcc = [theta * phi.cos(), theta * phi.sin(), dl];
    let direct = final_configuration(&dir.join("out-matched"), &matched);
    let gap = through_pcc
        .iter()
        .zip(&direct)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(gap < 2.0 * 0.01, "{through_pcc:?} vs {direct:?}");
}

#[test]
fn regulation_converges_although_the_plant_passes_through_straight() {
    let dir = std::env::temp_dir().join(format!("softilc-plant-regulation-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = run(&repo().join("scenarios/regulation.ron"), &dir);
    let ilc = &summary.runs[0];
    assert!(ilc.error.is_none(), "{:?}", ilc.error);
    assert!(
        ilc.converged && ilc.iterations <= 15,
        "{:?}",
        ilc.per_iteration
    );
    let last = ilc.per_iteration.last().expect("iterations");
    assert!(last.final_error < 0.03, "‖e(t_f)‖ = {}", last.final_error);
    // In trial 0 the arm relaxes through straight, where the PCC model is singular (θ column
    // of the trace, model coordinates): the learning went on from there.
    let trace = std::fs::read_to_string(dir.join("traces/ilc/iteration-00.csv")).expect("trace");
    let header: Vec<&str> = trace.lines().next().expect("header").split(',').collect();
    let theta = header.iter().position(|h| *h == "q1").expect("q1 column");
    let min_bend = trace
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(theta)
                .expect("q1")
                .parse::<f64>()
                .expect("number")
        })
        .fold(f64::INFINITY, |a, b| a.min(b.abs()));
    assert!(min_bend < ilc::MODEL_MIN_BEND, "min θ = {min_bend}");
}

/// A short Track run (the rig twin), with `plant` and `controller` fields spliced in.
fn short_track(name: &str, plant: &str, controller: &str) -> String {
    format!(
        r#"Scenario(
    name: "{name}",
    robot: "robots/rig-delta-pcc.ron",
    plant: ({plant}),
    reference: MinimumJerk(from: [-0.05, 0.01, 0.0], to: [0.15, 0.2, -5e-3], duration: 2.0),
    controller: ({controller}),
    stop: (tolerance: 1e-9, max_iterations: 3),
)"#
    )
}

const DEFAULT_LAW: &str =
    "gain: InputInverse, kp: 10.0, kv: 0.5, acceleration_weight: 0.0, initial_guess: Zero";

#[test]
fn scaling_by_one_reproduces_the_nominal_run_bit_for_bit() {
    let dir = scenario_dir("scale-one");
    let nominal = run(
        &write(&dir, "nominal", &short_track("nominal", "", DEFAULT_LAW)),
        &dir.join("out-nominal"),
    );
    let ones = "scale: (kappa: 1.0, mass: 1.0, damping: 1.0, kappa_dl: 1.0, tendon_radius: 1.0)";
    let scaled = run(
        &write(&dir, "scaled", &short_track("scaled", ones, DEFAULT_LAW)),
        &dir.join("out-scaled"),
    );
    assert_eq!(nominal.iterations(), 3);
    for (a, b) in nominal.per_iteration().iter().zip(scaled.per_iteration()) {
        assert_eq!(a.rms.to_bits(), b.rms.to_bits());
        assert_eq!(a.final_error.to_bits(), b.final_error.to_bits());
    }
    for j in 0..3 {
        let name = format!("traces/ilc/iteration-{j:02}.csv");
        let a = std::fs::read(dir.join("out-nominal").join(&name)).expect("trace");
        let b = std::fs::read(dir.join("out-scaled").join(&name)).expect("trace");
        assert!(a == b, "{name} differs");
    }
    // And a real scale changes the run.
    let heavier = run(
        &write(
            &dir,
            "heavier",
            &short_track("heavier", "scale: (kappa: 1.3)", DEFAULT_LAW),
        ),
        &dir.join("out-heavier"),
    );
    assert!((heavier.per_iteration()[0].rms - nominal.per_iteration()[0].rms).abs() > 1e-4);
}

#[test]
fn sigma_on_the_true_plant_is_the_models_when_they_agree_and_differs_when_they_do_not() {
    let dir = scenario_dir("sigma");
    // ζ (∂h M⁻¹ A)⁺ makes the model's σ̄ exactly 1 − ζ = 0.5 (eq. 27 with w = 1).
    let law = "gain: ModelInverse(zeta: 0.5), kp: 25.0, kv: 1.0, acceleration_weight: 1.0, initial_guess: Zero";
    let sigmas = |s: &Summary| {
        let it = &s.per_iteration()[0];
        (
            it.sigma.expect("model σ̄"),
            it.sigma_true_plant.expect("true σ̄"),
        )
    };
    // A scale of 1 makes the twin compute the plant's own gain (it is the model's).
    let nominal = run(
        &write(
            &dir,
            "nominal",
            &short_track("nominal", "scale: (mass: 1.0)", law),
        ),
        &dir.join("out-nominal"),
    );
    let (model, truth) = sigmas(&nominal);
    assert!(
        (model - 0.5).abs() < 1e-9 && (truth - model).abs() < 1e-9,
        "{model} {truth}"
    );
    let light = run(
        &write(
            &dir,
            "light",
            &short_track("light", "scale: (mass: 0.5)", law),
        ),
        &dir.join("out-light"),
    );
    let (model, truth) = sigmas(&light);
    assert!((model - 0.5).abs() < 1e-9, "{model}");
    // Half the inertia doubles the true gain: I − ½·2 I ≈ 0 along most of the trial.
    assert!(
        (truth - model).abs() > 0.05,
        "σ̄ model {model}, true plant {truth}"
    );
}

fn load_error(dir: &Path, name: &str, text: &str) -> String {
    load_scenario(&write(dir, name, text))
        .expect_err("a bad plant")
        .to_string()
}

#[test]
fn bad_plant_specs_name_the_file_the_line_and_the_field() {
    let dir = scenario_dir("bad-plant");
    let err = load_error(
        &dir,
        "zero-scale",
        &short_track("zero-scale", "\n        scale: (kappa: 0.0),", DEFAULT_LAW),
    );
    assert!(
        err.contains("zero-scale.ron:5:") && err.contains("scale factor") && err.contains("> 0"),
        "{err}"
    );
    // A plant with three tendons under a four-tendon model.
    let three = std::fs::read_to_string(dir.join("robots/rig-delta-pcc.ron"))
        .expect("robot")
        .replace("[0.0, 90.0, 180.0, 270.0]", "[0.0, 120.0, 240.0]");
    std::fs::write(dir.join("robots/three.ron"), three).expect("write robot");
    let err = load_error(
        &dir,
        "three",
        &short_track(
            "three",
            "\n        robot: \"robots/three.ron\",",
            DEFAULT_LAW,
        ),
    );
    assert!(
        err.contains("three.ron:5:9: plant.robot")
            && err.contains("3 actuators")
            && err.contains("4"),
        "{err}"
    );
    // A Poly plant has no map into ΔPCC coordinates.
    let err = load_error(
        &dir,
        "poly",
        &short_track(
            "poly",
            "robot: \"robots/poly2-tip-tendons.ron\"",
            DEFAULT_LAW,
        ),
    );
    assert!(
        err.contains("plant.robot") && err.contains("cannot be mapped"),
        "{err}"
    );
    let err = load_error(
        &dir,
        "noise",
        &short_track("noise", "measurement_noise: [0.005, 0.005]", DEFAULT_LAW),
    );
    assert!(
        err.contains("noise.ron:4:13: plant.measurement_noise has 2 entries") && err.contains("3"),
        "{err}"
    );
    let err = load_error(
        &dir,
        "missing",
        &short_track("missing", "robot: \"robots/nowhere.ron\"", DEFAULT_LAW),
    );
    assert!(err.contains("nowhere.ron"), "{err}");
}
