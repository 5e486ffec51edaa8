//! The schema's defaults are the shipped ones (docs/scenarios.md, "Controller defaults"), and
//! saturation counts only the wrench the tension limits cost.

use ilc::{
    FeedbackTerms, InitialGuess, LearningGain, OutputGain, Plant, PointwiseGain, StopMeasure,
};
use nalgebra::DVector;
use sim::InputMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A scenario with only the required fields: Track's reference on the rig twin.
fn minimal(dir: &Path, duration: f64) -> PathBuf {
    let robot = repo().join("scenarios/robots/rig-delta-pcc.ron");
    let text = format!(
        "Scenario(\n    name: \"minimal\",\n    robot: {:?},\n    reference: MinimumJerk(from: [-0.05, 0.01, 0.0], to: [0.15, 0.2, -5e-3], duration: {duration:?}),\n)\n",
        robot.to_str().expect("utf-8 path")
    );
    let file = dir.join("minimal.ron");
    std::fs::write(&file, text).expect("write");
    file
}

#[test]
fn a_minimal_scenario_gets_the_shipped_defaults_and_converges() {
    let dir = temp_dir("minimal");
    let file = minimal(&dir, 5.0);
    let s = softilc::load_scenario(&file).expect("a scenario of the required fields only");
    let c = s.controllers();
    assert_eq!(c.len(), 1);
    let law = &c[0].law;
    assert!(
        matches!(
            law.gain,
            LearningGain::Pointwise(PointwiseGain::Paper { zeta, inertia_bound: Some(b) })
                if zeta == 1.0 && b == 1.0
        ),
        "InputInverse: {:?}",
        law.gain
    );
    assert_eq!(law.kp, OutputGain::Uniform(10.0));
    assert_eq!(law.kv, OutputGain::Uniform(2.0));
    assert_eq!(law.acceleration_weight, 0.0, "no acceleration term");
    assert_eq!(law.feedback_terms, FeedbackTerms::ThroughGain);
    assert_eq!(law.inverse_damping, 0.0, "a ΔPCC model needs no damping");
    assert_eq!(
        c[0].initial_guess,
        softilc::InitialInput::Model(InitialGuess::ModelBased)
    );
    let stop = s.stop_rule();
    assert_eq!(
        (stop.tolerance, stop.measure, stop.max_iterations),
        (ilc::Tolerance::Aggregate(0.005), StopMeasure::Rms, 10)
    );
    match s.input_map() {
        InputMap::Tendons(map) => assert_eq!(
            (map.pretension(), map.limits().min, map.limits().max),
            (1.0, 0.1, 100.0)
        ),
        InputMap::Direct => panic!("the rig twin has tendons"),
    }
    assert!(s.spec.controller.q_filter_hz.is_none() && s.spec.controller.lambda.is_none());

    let out = dir.join("out");
    let status = Command::new(env!("CARGO_BIN_EXE_softilc"))
        .args(["run", file.to_str().expect("utf-8"), "--out"])
        .arg(&out)
        .arg("--quiet")
        .status()
        .expect("runs");
    assert!(status.success());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
            .expect("JSON");
    // The twin is the model: eq. (25), solved through A(q_d) where the limits hold a tendon,
    // lands within the tolerance at once (it started at RMS 0.0274 while the tension map's
    // null-space shift, which is W's and not A(q)'s, went unseen: docs/learning.md).
    let trials = summary["runs"][0]["per_iteration"]
        .as_array()
        .expect("trials");
    assert_eq!(trials.len(), 1, "{summary}");
    let first = trials[0]["rms"].as_f64().expect("RMS");
    assert!(first < 0.005, "RMS₀ {first}");
    assert_eq!(summary["runs"][0]["converged"], true, "{summary}");
    // Converged, but δL cannot reach its target while the arm bends (tendons only pull): the
    // run names that component alone.
    let line = summary["runs"][0]["out_of_reach"].as_str().unwrap_or("");
    assert!(
        line.starts_with("reference out of reach for δL (") && !line.contains("Δx"),
        "{line}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_trial_counts_only_the_samples_where_the_limits_cost_wrench() {
    let dir = temp_dir("saturation");
    let s = softilc::load_scenario(&minimal(&dir, 0.5)).expect("scenario");
    let mut plant = softilc::TwinPlant {
        twin: s.twin().expect("twin"),
        reference: s.trajectory(),
        report_true_gain: false,
    };
    let samples = s.sampled_reference(&plant.twin).len();
    let constant = |v: [f64; 3]| vec![DVector::from_column_slice(&v); samples];

    // τy = 0.09 N·m (+1e-15) rests tendon 3 on its 0.1 N limit (clamped by ~1e-14 N): the
    // wrench is met, nothing is saturated.
    let trial = plant
        .trial(0, &constant([0.0, 0.09 + 1e-15, 0.0]), None)
        .expect("trial");
    assert_eq!(trial.saturated_samples, 0);
    assert!(trial.shortfall.max < 1e-12, "{:?}", trial.shortfall);

    // fz = −440 N asks 111 N of every tendon, 11 N over the 100 N limit: every sample falls
    // short by 4 · 11 = 44 N in fz and nothing in the moments.
    let trial = plant
        .trial(1, &constant([0.0, 0.0, -440.0]), None)
        .expect("trial");
    assert_eq!(trial.saturated_samples, samples);
    let f = &trial.shortfall;
    assert!(
        (f.max - 44.0).abs() < 1e-9 && (f.rms - 44.0).abs() < 1e-9,
        "{f:?}"
    );
    assert!(f.max_component[0] < 1e-9 && f.max_component[1] < 1e-9);
    assert!((f.max_component[2] - 44.0).abs() < 1e-9, "{f:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_reference_beyond_the_tension_limits_says_so_in_one_line() {
    // Track's bends need ≈ 50 N tension differences; with at most 20 N per tendon they are out
    // of reach, the learning stalls and the run says why.
    let dir = temp_dir("out-of-reach");
    let file = minimal(&dir, 2.0);
    let text = std::fs::read_to_string(&file).expect("read").replace(
        "\n)\n",
        "\n    controller: (tension_limits: (0.1, 20.0)),\n    stop: (max_iterations: 2),\n)\n",
    );
    std::fs::write(&file, text).expect("write");
    let out = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_softilc"))
        .args(["run", file.to_str().expect("utf-8"), "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    // Every trial ran and the learning stalled: finished, not converged.
    assert_eq!(run.status.code(), Some(3));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
            .expect("JSON");
    assert_eq!(summary["runs"][0]["converged"], false);
    let line = summary["runs"][0]["out_of_reach"]
        .as_str()
        .expect("the out-of-reach line");
    // The bends need more than 20 N: every component misses, and the line says where and why.
    assert!(
        line.starts_with("reference out of reach for Δx (")
            && line.contains("beyond the tendons on 201 of 201 samples")
            && line.contains("tensions within [0.100, 20.0] N give at best"),
        "{line}"
    );
    // The learning asked for more than the tendons give, and was cut to what they give.
    let first = &summary["runs"][0]["per_iteration"][0];
    assert!(first["projected_samples"].as_u64().expect("count") > 10);
    let last = &summary["runs"][0]["per_iteration"][1];
    assert_eq!(last["saturated_samples"].as_u64(), Some(0));
    let printed = String::from_utf8_lossy(&run.stderr);
    assert_eq!(
        printed.matches("reference out of reach").count(),
        1,
        "{printed}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
