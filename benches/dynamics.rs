//! Hot paths of the model: M, the bias n, forward dynamics, and the Christoffel-tensor route.

use criterion::{Criterion, criterion_group, criterion_main};
use dynamics::{Data, bias, coriolis_matrix, forward_dynamics, mass_matrix};
use nalgebra::DVector;
use softilc_benches::robots;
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
        // For comparison: C q̇ through the full Christoffel tensor (n dual passes of M).
        let qdot = DVector::from_column_slice(&r.qdot);
        c.bench_function(&format!("coriolis_christoffel/{}", r.id), |b| {
            b.iter(|| (coriolis_matrix(model, black_box(&r.q), black_box(&r.qdot)) * &qdot)[0])
        });
    }
}

criterion_group!(benches, model_benches);
criterion_main!(benches);
