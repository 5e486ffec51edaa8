//! The chain table of docs/model.md: forward dynamics per call, recursive against the direct
//! reference, on chains of 1–16 ΔPCC segments and the shipped 2PCC, in one run.
//! `cargo run --release -p softilc-benches --example chain_scaling`
//!
//! This machine's speed drifts by up to 2× within seconds, so the two algorithms are timed
//! in alternating bursts of about 2 ms and each is reported by its fastest burst (the least
//! disturbed) and its median burst; the criterion benches `forward_dynamics/chainN` measure
//! the same calls.

use dynamics::{Data, Model, forward_dynamics, reference};
use std::hint::black_box;
use std::time::Instant;

type Call<'a> = Box<dyn FnMut() -> f64 + 'a>;

/// Per-call seconds of each burst, `rounds` alternating bursts per function.
fn alternate(calls: &mut [Call<'_>], rounds: usize) -> Vec<Vec<f64>> {
    let per_burst: Vec<usize> = calls
        .iter_mut()
        .map(|f| {
            let start = Instant::now();
            let mut n = 0;
            while start.elapsed().as_secs_f64() < 2e-3 {
                black_box(f());
                n += 1;
            }
            n.max(1)
        })
        .collect();
    let mut times = vec![Vec::with_capacity(rounds); calls.len()];
    for _ in 0..rounds {
        for (i, f) in calls.iter_mut().enumerate() {
            let start = Instant::now();
            for _ in 0..per_burst[i] {
                black_box(f());
            }
            times[i].push(start.elapsed().as_secs_f64() / per_burst[i] as f64);
        }
    }
    times
}

fn summary(times: &mut [f64]) -> (f64, f64) {
    times.sort_by(f64::total_cmp);
    (times[0] * 1e6, times[times.len() / 2] * 1e6)
}

fn row(id: &str, model: &Model, q: &[f64], qdot: &[f64], u: &[f64]) -> (f64, f64) {
    let (mut fast, mut slow) = (Data::<f64>::new(model), Data::<f64>::new(model));
    let mut calls: Vec<Call<'_>> = vec![
        Box::new(|| {
            forward_dynamics(model, &mut fast, black_box(q), black_box(qdot), u, None)
                .expect("regular")[0]
        }),
        Box::new(|| {
            reference::forward_dynamics(model, &mut slow, black_box(q), black_box(qdot), u, None)
                .expect("regular")[0]
        }),
    ];
    let mut times = alternate(&mut calls, 300);
    let (fast_min, fast_median) = summary(&mut times[0]);
    let (slow_min, slow_median) = summary(&mut times[1]);
    println!(
        "| {id} | {} | {fast_min:.2} ({fast_median:.2}) | {slow_min:.2} ({slow_median:.2}) | {:.2}× |",
        model.dof(),
        slow_min / fast_min
    );
    (fast_min, slow_min)
}

fn main() {
    println!(
        "| robot | dof | recursive µs, fastest (median) | reference µs | reference / recursive |"
    );
    println!("|---|---|---|---|---|");
    let r = &softilc_benches::robots()[0];
    row("2pcc", &r.robot.model, &r.q, &r.qdot, &r.u);
    let mut costs = Vec::new();
    for ch in softilc_benches::chains() {
        costs.push((
            ch.id.clone(),
            row(&ch.id, &ch.model, &ch.q, &ch.qdot, &ch.u),
        ));
    }
    let cost = |id: &str| {
        costs
            .iter()
            .find(|c| c.0 == id)
            .map(|c| c.1)
            .expect("chain")
    };
    let (c4, c16) = (cost("chain4"), cost("chain16"));
    println!(
        "16 segments / 4 segments: recursive {:.2}×, reference {:.2}×",
        c16.0 / c4.0,
        c16.1 / c4.1
    );
}
