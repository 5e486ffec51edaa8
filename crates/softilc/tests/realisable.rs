//! The learned input is one the tendons can give (docs/learning.md, "Inputs the tendons can
//! give"): on the shipped Track the final trial requests what the tendons deliver, the
//! bending components end closer than with the clamped map of 27e8bad, and the component the
//! tendons cannot reach (δL: bending compresses the arm) is named with how far it stays.

use softilc::{RunOptions, load_scenario, run_scenario};
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Per-component RMS over the last trial's trace (output units).
fn component_rms(trace: &std::path::Path) -> Vec<f64> {
    let text = std::fs::read_to_string(trace).expect("trace");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let columns: Vec<usize> = (0..3)
        .map(|i| {
            let name = format!("e{i}");
            header.iter().position(|h| *h == name).expect("e column")
        })
        .collect();
    let mut sums = [0.0; 3];
    let mut n = 0.0;
    for line in lines {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().expect("number"))
            .collect();
        for (s, &c) in sums.iter_mut().zip(&columns) {
            *s += cells[c] * cells[c];
        }
        n += 1.0;
    }
    sums.iter().map(|s| (s / n).sqrt()).collect()
}

#[test]
fn track_learns_an_input_the_tendons_deliver() {
    let dir = temp_dir("realisable-track");
    let s = load_scenario(&repo().join("scenarios/track.ron")).expect("track");
    let out = dir.join("out");
    let summary = run_scenario(&s, &RunOptions::simulated(out.clone(), true)).expect("runs");
    let run = &summary.runs[0];
    assert!(run.converged, "{:?}", run.error);
    let samples = 501;
    // 27e8bad: 500 of 501 samples of every trial after the first fell short of the request
    // (the clamp turned bending into an axial force the request left out). Now at most 1 %.
    for r in &run.per_iteration {
        assert!(
            r.saturated_samples * 100 <= samples,
            "iteration {}: {} saturated samples",
            r.iteration,
            r.saturated_samples
        );
    }
    // The first update asked for bending whose compression the request left out: the
    // projection made it realisable there.
    assert!(run.per_iteration[0].projected_samples > samples / 2);
    // The bending components end below 27e8bad's final trial at the same trial count or
    // earlier (3.17e-3 and 3.32e-3 rad RMS, trial 4), 10 % margin for integrator tolerance.
    let last = run.per_iteration.last().expect("a trial");
    assert!(last.iteration <= 4, "took {} trials", last.iteration + 1);
    let trace = out.join(format!("traces/ilc/iteration-{:02}.csv", last.iteration));
    let rms = component_rms(&trace);
    let bending = (rms[0] * rms[0] + rms[1] * rms[1]).sqrt();
    let before = (3.17e-3f64.powi(2) + 3.32e-3f64.powi(2)).sqrt();
    assert!(bending <= before * 1.1, "bending RMS {rms:?}");
    // δL cannot reach its target: the run says which component, how far and why.
    let line = run.out_of_reach.as_deref().expect("δL is out of reach");
    assert!(line.contains("for δL (RMS "), "{line}");
    assert!(!line.contains("Δx") && !line.contains("Δy"), "{line}");
    assert!(line.contains("tendons only pull"), "{line}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reference every component of which the tendons reach gets no out-of-reach line, and its
/// updates are never projected.
#[test]
fn a_reachable_reference_is_never_projected() {
    let dir = temp_dir("realisable-small");
    let robot = repo().join("scenarios/robots/rig-delta-pcc.ron");
    // Small bends and the compression they need (δL ≈ −(|τx| + |τy|)/ρ/κ_δL ≈ −0.5 mm).
    let text = format!(
        "Scenario(\n    name: \"small\",\n    robot: {:?},\n    reference: MinimumJerk(from: [0.0, 0.0, 0.0], to: [0.02, 0.01, -1e-3], duration: 2.0),\n    stop: (tolerance: 1e-4, max_iterations: 4),\n)\n",
        robot.to_str().expect("utf-8")
    );
    let file = dir.join("small.ron");
    std::fs::write(&file, text).expect("write");
    let s = load_scenario(&file).expect("scenario");
    let summary = run_scenario(&s, &RunOptions::simulated(dir.join("out"), true)).expect("runs");
    let run = &summary.runs[0];
    assert!(run.out_of_reach.is_none(), "{:?}", run.out_of_reach);
    for r in &run.per_iteration {
        assert_eq!((r.saturated_samples, r.projected_samples), (0, 0), "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
