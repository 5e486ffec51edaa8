//! The learned input is one the tendons can give (docs/learning.md, "Inputs the tendons can
//! give"): on the shipped Track the final trial requests what the tendons deliver, the
//! bending components end closer than with the clamped map of 27e8bad, and the component the
//! tendons cannot reach (δL: bending compresses the arm) is named with how far it stays.

use nalgebra::DVector;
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

/// Eq. (25) on tendons where the reference asks for more than the tendons give (bending with
/// less compression than bending costs: tendons only pull): the tensions are chosen for the
/// output acceleration they leave, `∂h M⁻¹ (A u − force)`, the metric the learning projects in,
/// not for the tension metric of the straight arm's `W`, which gave up bend to keep compression.
/// On static poses of the rig twin (`y = q`, so that metric is `|q̈|` at rest): never worse than
/// the plain `(A P)⁺` guess, exact where the tendons can give the force, several times better
/// where they cannot, and no tension set within the limits near it does better.
#[test]
fn the_model_based_guess_keeps_the_bend_the_tendons_can_give() {
    let s = load_scenario(&repo().join("scenarios/track.ron")).expect("track");
    let model = s.learning_model();
    let map = model.tension_map().expect("tendons");
    let limits = map.limits();
    let mut data = dynamics::Data::<f64>::new(&model.model);
    // |q̈| (rad/s², m/s²) at rest at `q` under tensions `u` (N).
    let mut acceleration = |q: &[f64], u: &[f64]| {
        dynamics::forward_dynamics(&model.model, &mut data, q, &[0.0; 3], u, None)
            .expect("dynamics")
            .norm()
    };
    let tensions = |v: &DVector<f64>| {
        let mut u = vec![0.0; map.tendons()];
        map.tensions(v.as_slice(), &mut u);
        u
    };
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut beyond, mut exact) = (0, 0);
    for bend in [0.05, 0.1, 0.15] {
        for plane in [0.0, 0.7, 2.0, -2.5] {
            for dl in [-1e-3, -2e-3, -3e-3, -4e-3, -6e-3] {
                let q = [bend * f64::cos(plane), bend * f64::sin(plane), dl];
                let reference = ilc::Reference::sample(2, 0.01, |_| {
                    (
                        DVector::from_column_slice(&q),
                        DVector::zeros(3),
                        DVector::zeros(3),
                    )
                });
                let sample =
                    ilc::model_based_inputs(&model, &reference, &q).expect("eq. (25)")[0].clone();
                let chosen = tensions(&sample.input);
                let guess = acceleration(&q, &chosen);
                let plain = acceleration(&q, &tensions(&sample.needed));
                // Never worse: the plain guess is where the search starts.
                assert!(
                    guess <= plain * (1.0 + 1e-9) + 1e-9,
                    "{q:?}: {guess} > {plain}"
                );
                let miss = (&sample.needed - &sample.delivered).norm();
                if miss <= 1e-9 * (1.0 + sample.needed.norm()) {
                    // The tendons give the force: held still to rounding, by the plain guess
                    // too (W's null space, along which the map moves tensions, is A(q)'s on
                    // these four tendons).
                    assert!(guess < 1e-6, "{q:?}: q̈ {guess}");
                    assert!(plain < 1e-6, "{q:?}: the plain guess's q̈ {plain}");
                    exact += 1;
                    continue;
                }
                beyond += 1;
                assert!(
                    guess * 3.0 < plain,
                    "{q:?}: {guess} against the plain {plain}"
                );
                // Near the optimum of a convex problem (q̈ is affine in u, the limits a box):
                // no tensions within ±5 N of the chosen ones leave less.
                for _ in 0..300 {
                    let other: Vec<f64> = (chosen.iter())
                        .map(|u| (u + 10.0 * (uniform() - 0.5)).clamp(limits.min, limits.max))
                        .collect();
                    let a = acceleration(&q, &other);
                    assert!(
                        a >= guess * (1.0 - 1e-6),
                        "{q:?}: {other:?} leaves {a} < {guess}"
                    );
                }
            }
        }
    }
    assert!(
        beyond >= 20 && exact >= 20,
        "{beyond} poses beyond the tendons, {exact} within"
    );
}
