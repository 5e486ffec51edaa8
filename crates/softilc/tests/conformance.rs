//! Conformance: every case of the reference vectors (an independent implementation of
//! model-spec, copied from shared/conformance) matches to 1e-9 relative, per quantity against
//! its largest entry; and the shipped robot files describe exactly the reference robots.

use serde_json::Value;
use softilc::{Robot, evaluate, load_robot};
use std::path::PathBuf;

const TOLERANCE: f64 = 1e-9;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn vectors() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/model-vectors.json");
    let text =
        std::fs::read_to_string(&path).expect("reference vectors are shipped with the tests");
    serde_json::from_str(&text).expect("reference vectors are JSON")
}

fn flatten(v: &Value) -> Vec<f64> {
    match v {
        Value::Number(x) => vec![x.as_f64().expect("finite number")],
        Value::Array(items) => items.iter().flat_map(flatten).collect(),
        other => panic!("not numeric: {other}"),
    }
}

/// Largest absolute difference over the largest reference entry.
fn relative_error(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "shape differs");
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let diff = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    if scale == 0.0 { diff } else { diff / scale }
}

fn check_robot_matches_reference(robot: &Robot, spec: &Value) {
    let model = &robot.model;
    let g = flatten(&spec["gravity"]);
    assert_eq!(
        model.gravity().as_slice(),
        g.as_slice(),
        "gravity of {}",
        robot.name
    );
    let segs = spec["segments"].as_array().expect("segments");
    assert_eq!(model.segments().len(), segs.len());
    for (seg, want) in model.segments().iter().zip(segs) {
        assert_eq!(seg.segment.length(), want["L"].as_f64().expect("L"));
        assert_eq!(seg.mass, want["m"].as_f64().expect("m"));
        assert_eq!(seg.inertia.as_slice(), flatten(&want["I"]).as_slice());
        assert_eq!(
            format!("{:?}", seg.mass_model),
            want["mass_model"].as_str().expect("mass model")
        );
        assert_eq!(
            seg.elasticity.kappa_dl,
            want["kappa_dl"].as_f64().expect("kappa_dl")
        );
    }
    let payload: f64 = model.payloads().iter().map(|p| p.mass).sum();
    assert_eq!(payload, spec["payload_kg"].as_f64().expect("payload"));
}

#[test]
fn every_reference_case_matches() {
    let vectors = vectors();
    let mut worst = (0.0f64, String::new());
    let mut cases = 0;
    for entry in vectors["robots"].as_array().expect("robots") {
        let name = entry["name"].as_str().expect("name");
        let robot = load_robot(&repo().join(format!("scenarios/robots/{name}.ron")))
            .expect("shipped robot loads");
        check_robot_matches_reference(&robot, &entry["robot"]);
        for (i, case) in entry["cases"].as_array().expect("cases").iter().enumerate() {
            let q = flatten(&case["q"]);
            let qdot = flatten(&case["qdot"]);
            let report =
                evaluate(&robot, &q, Some(&qdot), None).expect("reference states are regular");
            let got = serde_json::to_value(&report).expect("report serialises");
            for key in [
                "M",
                "C",
                "C_qdot",
                "G",
                "K",
                "D",
                "A",
                "tip_position",
                "tip_rotation",
                "tip_jacobian",
            ] {
                if case.get(key).is_none() {
                    continue;
                }
                let err = relative_error(&flatten(&got[key]), &flatten(&case[key]));
                assert!(
                    err <= TOLERANCE,
                    "{name} case {i}: {key} off by {err:e} relative"
                );
                if err > worst.0 {
                    worst = (err, format!("{name} case {i} {key}"));
                }
            }
            for key in ["kinetic", "gravity", "elastic"] {
                let err = relative_error(
                    &flatten(&got["energy"][key]),
                    &flatten(&case["energy"][key]),
                );
                assert!(
                    err <= TOLERANCE,
                    "{name} case {i}: {key} energy off by {err:e} relative"
                );
            }
            cases += 1;
        }
    }
    assert_eq!(cases, 9, "three robots with three cases each");
    eprintln!(
        "conformance: {cases} cases, worst {:.2e} relative ({})",
        worst.0, worst.1
    );
}
