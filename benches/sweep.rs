//! A sweep's cost beyond its cells' simulations: one Track cell run through the sweep (its
//! scenario file written, its folder emptied, the summary recorded) against the same run
//! alone, and loading the shipped 10,000-sample Monte Carlo sweep (every cell drawn, built and
//! checked before any runs).

use criterion::{Criterion, criterion_group, criterion_main};
use softilc_experiment::{
    RunObserver, RunOptions, Silent, SweepObserver, SweepOptions, load_sweep, run_scenario,
    run_sweep,
};
use std::hint::black_box;
use std::path::PathBuf;

/// Tells nothing, draws nothing: the sweep's own cost alone.
struct Quiet;

impl SweepObserver for Quiet {
    fn cell_observer(&self) -> Box<dyn RunObserver + '_> {
        Box::new(Silent)
    }
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn sweep_benches(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("softilc-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("one.ron");
    std::fs::write(
        &file,
        format!(
            "Sweep(name: \"one\", scenarios: [{:?}], samples: (n: 1, seed: 1, draw: {{\"plant.scale.kappa\": Uniform(0.9, 1.1)}}))",
            repo().join("scenarios/track.ron")
        ),
    )
    .expect("write sweep");
    let sweep = load_sweep(&file).unwrap_or_else(|e| panic!("{e}"));
    let mut group = c.benchmark_group("sweep");
    group.sample_size(20);
    let options = SweepOptions {
        jobs: 1,
        ..SweepOptions::new(dir.join("sweep"))
    };
    group.bench_function("one_cell/track", |b| {
        b.iter(|| run_sweep(black_box(&sweep), &options, &Quiet).map(|s| s.cells.len()))
    });
    // The same cell's run alone, no traces (as a sweep cell writes none).
    let cell = &sweep.cells[0].scenario_run;
    let alone = RunOptions {
        traces: false,
        ..RunOptions::simulated(dir.join("alone"))
    };
    group.bench_function("run_alone/track", |b| {
        b.iter(|| run_scenario(black_box(cell), &alone, &Silent).map(|s| s.iterations()))
    });
    group.sample_size(10);
    let monte_carlo = repo().join("scenarios/sweeps/track-monte-carlo.ron");
    group.bench_function("load/track-monte-carlo", |b| {
        b.iter(|| load_sweep(black_box(&monte_carlo)).map(|s| s.cells.len()))
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, sweep_benches);
criterion_main!(benches);
