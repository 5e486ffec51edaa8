//! Hot paths of the model: M, the bias n, forward dynamics, and the Christoffel-tensor route;
//! the recursive algorithms against the direct reference on chains of 1 to 16 segments.

use criterion::{Criterion, criterion_group, criterion_main};
use dynamics::{Data, bias, coriolis_matrix, forward_dynamics, mass_matrix, reference};
use nalgebra::DVector;
use softilc_benches::{chains, robots};
use std::hint::black_box;

fn model_benches(c: &mut Criterion) {
    for r in robots() {
        let model = &r.robot.model;
        let mut data = Data::<f64>::new(model);
        c.bench_function(&format!("mass_matrix/{}", r.id), |b| {
            b.iter(|| mass_matrix(model, &mut data, black_box(&r.q))[(0, 0)])
        });
        c.bench_function(&format!("bias/{}", r.id), |b| {
            b.iter(|| bias(model, &mut data, black_box(&r.q), black_box(&r.qdot))[0])
        });
        c.bench_function(&format!("forward_dynamics/{}", r.id), |b| {
            b.iter(|| {
                forward_dynamics(
                    model,
                    &mut data,
                    black_box(&r.q),
                    black_box(&r.qdot),
                    black_box(&r.u),
                    None,
                )
                .map(|a| a[0])
            })
        });
        c.bench_function(&format!("forward_dynamics_reference/{}", r.id), |b| {
            b.iter(|| {
                reference::forward_dynamics(
                    model,
                    &mut data,
                    black_box(&r.q),
                    black_box(&r.qdot),
                    black_box(&r.u),
                    None,
                )
                .map(|a| a[0])
            })
        });
        // For comparison: C q̇ through the full Christoffel tensor (n dual passes of M).
        let qdot = DVector::from_column_slice(&r.qdot);
        c.bench_function(&format!("coriolis_christoffel/{}", r.id), |b| {
            b.iter(|| (coriolis_matrix(model, black_box(&r.q), black_box(&r.qdot)) * &qdot)[0])
        });
    }
}

/// How the cost grows with the chain: recursive (O(N) forward dynamics and bias, O(N²) M)
/// against the direct reference (O(N³)), in the same run.
fn chain_benches(c: &mut Criterion) {
    for ch in chains() {
        let model = &ch.model;
        let mut data = Data::<f64>::new(model);
        let (q, qdot, u) = (&ch.q, &ch.qdot, &ch.u);
        c.bench_function(&format!("forward_dynamics/{}", ch.id), |b| {
            b.iter(|| {
                forward_dynamics(model, &mut data, black_box(q), black_box(qdot), u, None)
                    .map(|a| a[0])
            })
        });
        c.bench_function(&format!("forward_dynamics_reference/{}", ch.id), |b| {
            b.iter(|| {
                reference::forward_dynamics(
                    model,
                    &mut data,
                    black_box(q),
                    black_box(qdot),
                    u,
                    None,
                )
                .map(|a| a[0])
            })
        });
        c.bench_function(&format!("mass_matrix/{}", ch.id), |b| {
            b.iter(|| mass_matrix(model, &mut data, black_box(q))[(0, 0)])
        });
        c.bench_function(&format!("mass_matrix_reference/{}", ch.id), |b| {
            b.iter(|| reference::mass_matrix(model, &mut data, black_box(q))[(0, 0)])
        });
        c.bench_function(&format!("bias/{}", ch.id), |b| {
            b.iter(|| bias(model, &mut data, black_box(q), black_box(qdot))[0])
        });
        // The share of the segments' own kinematics (every quadrature point, two dual passes).
        let arcs: Vec<Vec<f64>> = (0..model.chain().segments().len())
            .map(|_| {
                kinematics::UnitQuadrature::new(std::num::NonZeroUsize::MIN.saturating_add(7))
                    .nodes()
                    .to_vec()
            })
            .collect();
        let mut local = model.chain().local_frames_data::<f64>(&arcs);
        c.bench_function(&format!("local_frames/{}", ch.id), |b| {
            b.iter(|| {
                model
                    .chain()
                    .update_local_frames(&mut local, black_box(q), Some(black_box(qdot)));
                local.segment(0)[0].position.x
            })
        });
    }
}

criterion_group!(benches, model_benches, chain_benches);
criterion_main!(benches);
