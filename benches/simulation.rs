//! Trials and learning runs: one 5 s 2PCC trial, the true plant's gain along it, and the whole
//! `sim-2pcc` scenario.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DVector;
use std::hint::black_box;
use std::path::PathBuf;

fn scenario(name: &str) -> softilc::Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.ron"));
    softilc::load_scenario(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn simulation_benches(c: &mut Criterion) {
    // One 5 s trial of the 2PCC twin under its model-based input (the learning's best guess).
    let s = scenario("sim-2pcc");
    let twin = s.twin().expect("twin");
    let reference = s.sampled_reference(&twin);
    let samples = reference.len();
    let input = ilc::initial_guess(
        ilc::InitialGuess::ModelBased,
        &s.learning_model(),
        &reference,
    )
    .expect("eq. 25");
    c.bench_function("trial/2pcc", |b| {
        b.iter(|| {
            twin.run_trial(0, black_box(&input), None)
                .map(|r| r.q.len())
        })
    });

    // The same trial on the integrator this replaced (BDF at 1e-6 / 1e-8, equal accuracy), as
    // the baseline of the speed-up.
    let mut bdf = twin.clone();
    bdf.settings.integrator = sim::Integrator::Bdf {
        rtol: 1e-6,
        atol: 1e-8,
    };
    c.bench_function("trial/2pcc-bdf-baseline", |b| {
        b.iter(|| bdf.run_trial(0, black_box(&input), None).map(|r| r.q.len()))
    });

    // The true plant's ∂ÿ/∂v along that trial (σ̄ on the plant): a cost every twin trial adds.
    let record = twin.run_trial(0, &input, None).expect("trial");
    c.bench_function("true_input_gain/2pcc", |b| {
        b.iter(|| twin.input_gains(black_box(&record)).map(|g| g.len()))
    });

    let zero = vec![DVector::zeros(3); samples];
    c.bench_function("trial/2pcc-from-rest", |b| {
        b.iter(|| twin.run_trial(0, black_box(&zero), None).map(|r| r.q.len()))
    });

    // Issue 9's speed target: one norm-optimal update for the 10 s Poly trial (1001 samples:
    // linearisation along the trial + Riccati sweep + forward pass) against simulating it.
    let poly = scenario("sim-poly");
    let poly_twin = poly.twin().expect("twin");
    let poly_reference = poly.sampled_reference(&poly_twin);
    let poly_model = poly.learning_model();
    let poly_input =
        ilc::initial_guess(ilc::InitialGuess::ModelBased, &poly_model, &poly_reference)
            .expect("eq. 25");
    let mut group = c.benchmark_group("norm_optimal");
    group.sample_size(10);
    group.bench_function("trial/poly", |b| {
        b.iter(|| {
            poly_twin
                .run_trial(0, black_box(&poly_input), None)
                .map(|r| r.q.len())
        })
    });
    let record = poly_twin.run_trial(0, &poly_input, None).expect("trial");
    let trial = ilc::TrialData {
        time: record.time.clone(),
        q: record.q.clone(),
        qdot: record.qdot.clone(),
        y: record.y.clone(),
        ydot: record.ydot.clone(),
        input: record.v.clone(),
        saturated_samples: 0,
        shortfall: ilc::Shortfall::default(),
        true_input_gain: None,
        applied: None,
    };
    let norm_optimal = poly
        .controllers()
        .into_iter()
        .find(|c| c.name == "norm-optimal")
        .expect("sim-poly's norm-optimal variant")
        .law;
    group.bench_function("update/poly", |b| {
        b.iter(|| {
            norm_optimal
                .update(
                    &poly_model,
                    &poly_reference,
                    black_box(&poly_input),
                    &trial,
                    1.0,
                )
                .map(|u| u.input.len())
        })
    });
    group.bench_function("linearise/poly", |b| {
        b.iter(|| {
            poly_model
                .linearise(
                    &poly_reference.time,
                    &trial,
                    black_box(&poly_input),
                    ilc::InputHold::Linear,
                )
                .map(|l| l.samples())
        })
    });
    group.finish();

    let mut group = c.benchmark_group("learning_run");
    group.sample_size(10);
    let dir = std::env::temp_dir().join("softilc-bench-run");
    group.bench_function("sim-2pcc", |b| {
        b.iter(|| {
            softilc::run_scenario(&s, &softilc::RunOptions::simulated(dir.clone(), true))
                .map(|r| r.iterations())
        })
    });
    group.finish();

    // The pre-flight certificate of the longest shipped scenario (Back&ForthX2, 30 s) against
    // one trial of it under its first input: the certificate must cost less than a trial.
    let s = scenario("back-and-forth");
    let plan = s.plan(softilc::Target::Twin).expect("plan");
    let input = plan.first_inputs[0].clone().expect("u0");
    let mut group = c.benchmark_group("certificate");
    group.sample_size(10);
    group.bench_function("certify/back-and-forth", |b| {
        b.iter(|| softilc::certify(black_box(&s), &plan).conditions.len())
    });
    group.bench_function("trial/back-and-forth", |b| {
        b.iter(|| {
            plan.twin
                .run_trial(0, black_box(&input), None)
                .map(|r| r.q.len())
        })
    });
    // Poly with its four variants: every controller's certificate from one pass along the
    // path, against the scenario's own alone.
    let poly = scenario("sim-poly");
    let poly_plan = poly.plan(softilc::Target::Twin).expect("plan");
    group.bench_function("certify/sim-poly", |b| {
        b.iter(|| {
            softilc::certify(black_box(&poly), &poly_plan)
                .conditions
                .len()
        })
    });
    group.bench_function("certify_all/sim-poly", |b| {
        b.iter(|| softilc::certify_all(black_box(&poly), &poly_plan).0.len())
    });
    group.finish();
}

criterion_group!(benches, simulation_benches);
criterion_main!(benches);
