//! The trial-domain laws (NormOptimal, Gradient) on the nonlinear twin: the linearisation along
//! a trial predicts a small step's effect to first order, tension limits hold, learning
//! converges on the rig twin, and bad weights are named.

use ilc::{InputHold, Plant, tracking_error};
use nalgebra::DVector;
use softilc::{RunOptions, TwinPlant, load_scenario, run_scenario};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn twin_plant(scenario: &softilc::Scenario) -> TwinPlant {
    TwinPlant {
        twin: scenario.twin().expect("twin"),
        reference: scenario.trajectory(),
        report_true_gain: false,
    }
}

fn distance(a: &[DVector<f64>], b: &[DVector<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm_squared())
        .sum::<f64>()
        .sqrt()
}

/// `e(u + ε δu) ≈ e(u) − ε G δu`: the linear model predicts a step's effect to within 1 %, and
/// its relative miss does not grow as the step shrinks. On 2PCC (direct actuation: no clamp)
/// from its model-based input.
#[test]
fn the_linearisation_predicts_a_small_step_to_first_order() {
    let s = load_scenario(&repo().join("scenarios/sim-2pcc.ron")).expect("scenario");
    let mut plant = twin_plant(&s);
    // The default tolerances leave ≈ 5e-6 of integration error, the size of the miss itself.
    plant.twin.settings.integrator = sim::Integrator::Esdirk34 {
        rtol: 1e-9,
        atol: 1e-11,
    };
    let reference = s.sampled_reference(&plant.twin);
    let model = s.learning_model();
    let u0 = ilc::initial_guess(ilc::InitialGuess::ModelBased, &model, &reference).expect("u0");
    let trial = plant.trial(0, &u0, None).expect("trial");
    let e0 = tracking_error(&reference, &trial);
    let lin = model
        .linearise(&reference.time, &trial, &u0, InputHold::Linear)
        .expect("linearisation");
    let q = DVector::from_vec(vec![1.0, 1.0, 100.0]);
    let r = DVector::from_element(3, 1e-4);
    let step = lin.norm_optimal(&q, &r, &e0).expect("step");
    let miss = |eps: f64, plant: &mut TwinPlant| {
        let du: Vec<DVector<f64>> = step.input_change.iter().map(|d| d * eps).collect();
        let u: Vec<DVector<f64>> = u0.iter().zip(&du).map(|(u, d)| u + d).collect();
        let measured = tracking_error(&reference, &plant.trial(1, &u, None).expect("trial"));
        let predicted: Vec<DVector<f64>> = e0
            .iter()
            .zip(lin.response(&du))
            .map(|(e, y)| e - y)
            .collect();
        (distance(&measured, &predicted), distance(&measured, &e0))
    };
    let (miss_big, change_big) = miss(0.5, &mut plant);
    let (miss_small, change_small) = miss(0.25, &mut plant);
    eprintln!(
        "ε = 0.5: miss {miss_big:.3e} of change {change_big:.3e}; ε = 0.25: miss {miss_small:.3e} of {change_small:.3e}"
    );
    // What is left besides O(ε²) is the frozen-Jacobian discretisation (O(T) per period) and
    // F's interpolation between knots: 1 % of the change bounds both, and the relative miss
    // must not grow as the step shrinks.
    for (miss, change) in [(miss_big, change_big), (miss_small, change_small)] {
        assert!(
            miss < 0.01 * change,
            "the linear model misses {miss:e} of a {change:e} change"
        );
    }
    assert!(
        miss_small / change_small <= 1.1 * miss_big / change_big,
        "the relative miss grows as the step shrinks: the linearisation is not first-order exact"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir.join("robots")).expect("dir");
    let robot = "rig-delta-pcc.ron";
    std::fs::copy(
        repo().join("scenarios/robots").join(robot),
        dir.join("robots").join(robot),
    )
    .expect("robot");
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).expect("write");
    path
}

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softilc-no-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn track_with(gain: &str, limits: (f64, f64), iterations: usize) -> String {
    format!(
        r#"Scenario(
    name: "track-no",
    robot: "robots/rig-delta-pcc.ron",
    reference: MinimumJerk(from: [-0.05, 0.01, 0.0], to: [0.15, 0.2, -5e-3], duration: 5.0),
    controller: (gain: {gain}, kp: 0.0, kv: 0.0, acceleration_weight: 0.0, initial_guess: Zero, pretension: 1.0, tension_limits: {limits:?}),
    stop: (tolerance: 0.005, max_iterations: {iterations}),
)"#
    )
}

/// The rig twin's Track learned by norm-optimal ILC: below the tolerance, every trial's
/// applied tension within the limits, the best trial's ‖e‖ never rising.
#[test]
fn norm_optimal_learns_track_within_the_tension_limits() {
    let dir = temp("track");
    let path = write(
        &dir,
        "track-no",
        &track_with("NormOptimal()", (0.1, 100.0), 6),
    );
    let s = load_scenario(&path).unwrap_or_else(|e| panic!("{e}"));
    let summary = run_scenario(&s, &RunOptions::simulated(dir.join("out"), true))
        .unwrap_or_else(|e| panic!("{e:#}"));
    let rms: Vec<f64> = summary.per_iteration().iter().map(|r| r.rms).collect();
    eprintln!("RMS {rms:?}");
    assert!(summary.converged(), "did not converge: {rms:?}");
    let mut best = f64::INFINITY;
    for r in summary.per_iteration() {
        if !r.rejected {
            assert!(
                r.rms <= best * 1.0001,
                "accepted trial worse than the best: {rms:?}"
            );
            best = best.min(r.rms);
        }
    }
    // Tensions as the twin applied them, from the recorded trial of the learned input.
    let mut plant = twin_plant(&s);
    let reference = s.sampled_reference(&plant.twin);
    let model = s.learning_model();
    let zero = vec![DVector::zeros(3); reference.len()];
    let trial = plant.trial(0, &zero, None).expect("trial");
    let lin = model
        .linearise(&reference.time, &trial, &zero, InputHold::Linear)
        .expect("lin");
    let e = tracking_error(&reference, &trial);
    let q = DVector::from_element(3, 1.0);
    let big = lin
        .norm_optimal(&q, &DVector::from_element(3, 1e-9), &e)
        .expect("step");
    // An aggressive step asks for more than the tendons give; the twin clamps every sample.
    let record = plant
        .twin
        .run_trial(1, &big.input_change, None)
        .expect("trial");
    let saturated = record.saturated.iter().filter(|&&s| s).count();
    assert!(saturated > 0, "the test step should reach a limit");
    for u in &record.u {
        assert!(
            u.iter().all(|&t| (0.1..=100.0).contains(&t)),
            "tension out of limits: {u}"
        );
    }
}

/// Bad weights and steps are named with the scenario file.
#[test]
fn bad_weights_are_clear_errors() {
    let dir = temp("bad");
    for (gain, expected) in [
        (
            "NormOptimal(q: [1.0, 1.0])",
            "q has 2 weights, the output has 3",
        ),
        (
            "NormOptimal(r: -1.0)",
            "r weights must be finite and > 0 (got -1)",
        ),
        (
            "NormOptimal(r: [1.0, 0.0, 1.0])",
            "r weights must be finite and > 0 (got 0)",
        ),
        (
            "NormOptimal(r: [1.0, 1.0])",
            "r has 2 weights, the controller input has 3",
        ),
        (
            "Gradient(step: 2.5)",
            "Gradient step must be in (0, 2) (got 2.5)",
        ),
        ("Gradient(q: 0.0)", "q weights must be finite and > 0"),
    ] {
        let path = write(&dir, "bad", &track_with(gain, (0.1, 100.0), 3));
        let err = match load_scenario(&path) {
            Ok(_) => panic!("{gain} was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(err.contains(expected), "{gain}: {err}");
        assert!(
            err.contains("bad.ron"),
            "{gain}: the error does not name the file: {err}"
        );
    }
}

/// Which outputs the trial-domain laws weigh in the bend's chart: a PCC segment's `(φ, θ)`
/// (Regulation's model), a one-segment Poly's `(φ, Σθ)`, and nothing on ΔPCC (already
/// Cartesian) or on 2PCC's sums (`Σφ` is no bending plane).
#[test]
fn the_bend_chart_applies_where_y_holds_a_bending_plane() {
    let planes = |file: &str| {
        load_scenario(&repo().join("scenarios").join(file))
            .expect("scenario")
            .learning_model()
            .bend_planes()
    };
    assert_eq!(planes("regulation.ron"), vec![(0, 1)]);
    assert_eq!(planes("sim-poly.ron"), vec![(0, 1)]);
    assert_eq!(planes("track.ron"), Vec::<(usize, usize)>::new());
    assert_eq!(planes("sim-2pcc.ron"), Vec::<(usize, usize)>::new());
}

/// Regulation (the PCC model over the ΔPCC arm, which relaxes through straight in trial 0)
/// learned by norm-optimal ILC, its shipped variant: ‖e(t_f)‖ below the 0.03 tolerance. In
/// PCC coordinates the law stalled at ‖e(t_f)‖ ≈ 1.05 (docs/learning.md, "Regulation").
#[test]
fn norm_optimal_regulates_through_straight() {
    let mut scenario = load_scenario(&repo().join("scenarios/regulation.ron")).expect("scenario");
    scenario.spec.variants.retain(|v| v.name == "norm-optimal");
    assert_eq!(scenario.spec.variants.len(), 1, "the shipped variant");
    let dir = temp("regulation");
    let summary = run_scenario(&scenario, &RunOptions::simulated(dir.clone(), true)).expect("run");
    let run = summary
        .runs
        .iter()
        .find(|r| r.controller == "norm-optimal")
        .expect("the variant ran");
    let finals: Vec<f64> = run.per_iteration.iter().map(|r| r.final_error).collect();
    assert!(run.converged, "‖e(t_f)‖ per trial: {finals:?}");
    assert!(*finals.last().expect("trials") < 0.03, "{finals:?}");
    assert!(finals.len() <= 10, "converged late: {finals:?}");
    let _ = std::fs::remove_dir_all(dir);
}

/// The update in the bend's chart is self-consistent: its prediction in `y` is `e − G δu` of
/// the linearisation in `y`, and its predicted cost is `Σ ‖ε − J G δu‖²_Q` with `ε` the chart
/// error and `J = ∂g/∂y` at the measured output (Regulation, from eq. 25: the arm is bent).
#[test]
fn the_chart_update_predicts_in_y_and_weighs_in_the_chart() {
    let s = load_scenario(&repo().join("scenarios/regulation.ron")).expect("scenario");
    let mut plant = twin_plant(&s);
    let reference = s.sampled_reference(&plant.twin);
    let model = s.learning_model();
    let u0 = ilc::initial_guess(ilc::InitialGuess::ModelBased, &model, &reference).expect("u0");
    let trial = plant.trial(0, &u0, None).expect("trial");
    let law = s
        .controllers()
        .into_iter()
        .find(|c| c.name == "norm-optimal")
        .expect("the shipped variant")
        .law;
    let q = law
        .gain
        .output_weights()
        .expect("a trial-domain law")
        .clone();
    let update = law
        .update(&model, &reference, &u0, &trial, 1.0)
        .expect("update");
    let du: Vec<DVector<f64>> = update.input.iter().zip(&u0).map(|(a, b)| a - b).collect();
    let lin = model
        .linearise(&reference.time, &trial, &u0, model.input_hold)
        .expect("linearisation");
    let response = lin.response(&du);
    let e = tracking_error(&reference, &trial);
    let predicted = update.predicted_error.expect("trial-domain prediction");
    let scale = e.iter().map(|v| v.amax()).fold(0.0, f64::max);
    for k in 0..e.len() {
        let miss = (&e[k] - &response[k] - &predicted[k]).amax();
        assert!(miss < 1e-9 * scale, "sample {k}: {miss:e}");
    }
    let chart = model.trial_cost_error(&reference, &trial);
    let mut cost = 0.0;
    for k in 0..e.len() {
        let (phi, theta) = (trial.y[k][0], trial.y[k][1].abs().max(ilc::MODEL_MIN_BEND));
        let theta = theta.copysign(if trial.y[k][1] == 0.0 {
            1.0
        } else {
            trial.y[k][1]
        });
        let dy = &response[k];
        let dz = DVector::from_vec(vec![
            -theta * phi.sin() * dy[0] + phi.cos() * dy[1],
            theta * phi.cos() * dy[0] + phi.sin() * dy[1],
            dy[2],
        ]);
        let r = &chart[k] - dz;
        cost += r.component_mul(&q).dot(&r);
    }
    let predicted_cost = update.predicted_cost.expect("trial-domain cost");
    assert!(
        (predicted_cost - cost).abs() <= 1e-9 * cost.max(1e-12),
        "predicted ‖ε‖²_Q {predicted_cost} against {cost}"
    );
    // The chart is not the identity here: ε differs from e.
    assert!((chart[0].clone() - &e[0]).amax() > 1e-3);
}
