//! Evaluating the dynamics in a loop allocates nothing once `Data` exists.
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`

use actuation::{Actuation, Tendons};
use dynamics::{
    Data, Elasticity, MassModel, Model, SegmentModel, TipWrench, actuation_matrix, bias,
    forward_dynamics, gravity_force, mass_matrix,
};
use kinematics::{Parametrization, Segment};
use nalgebra::Vector3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations by this thread (the test harness's own threads allocate when they like:
    /// under load a process-wide count saw 4 of theirs in the loop).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: allocations while the thread's locals are torn down are not counted.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn forward_dynamics_loop_does_not_allocate() {
    let seg = |p| SegmentModel {
        segment: Segment::new(p, 0.2),
        mass_model: MassModel::Distributed,
        mass: 0.3,
        inertia: Vector3::new(1e-3, 1e-3, 1e-4),
        elasticity: Elasticity {
            kappa: 10.0,
            kappa_phi: 10.0,
            kappa_dl: 1000.0,
            d: 5.0,
            d_phi: 5.0,
            d_dl: 10.0,
        },
    };
    let segments = vec![
        seg(Parametrization::Pcc),
        seg(Parametrization::Poly { order: 2 }),
        seg(Parametrization::DeltaPcc { d_delta: 1.0 }),
    ];
    let model = Model::new(
        segments,
        vec![],
        Vector3::new(0.0, 0.0, -9.81),
        Some(Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 2))),
        8,
    )
    .expect("valid");
    let mut data = Data::<f64>::new(&model);
    let n = model.dof();
    let mut q: Vec<f64> = (0..n).map(|k| 0.1 + 0.05 * k as f64).collect();
    let qdot: Vec<f64> = (0..n).map(|k| 0.2 - 0.03 * k as f64).collect();
    let u = [1.0, 2.0, 0.5, 1.5];
    let hit = TipWrench {
        force: Vector3::new(0.1, 0.0, 0.0),
        moment: Vector3::zeros(),
    };
    let before = ALLOCATIONS.with(Cell::get);
    let mut checksum = 0.0;
    for step in 0..100 {
        q[1] += 1e-3 * step as f64;
        checksum += mass_matrix(&model, &mut data, &q)[(0, 0)];
        checksum += bias(&model, &mut data, &q, &qdot)[0];
        checksum +=
            forward_dynamics(&model, &mut data, &q, &qdot, &u, Some(&hit)).expect("regular")[0];
        checksum += actuation_matrix(&model, &mut data, &q)[(0, 0)];
        checksum += gravity_force(&model, &mut data, &q)[0];
        dynamics::terms(&model, &mut data, &q, &qdot);
        checksum += data.mass_matrix[(1, 1)] + data.bias[1];
        // The direct reference algorithms too.
        checksum += dynamics::reference::forward_dynamics(&model, &mut data, &q, &qdot, &u, None)
            .expect("regular")[0];
    }
    let after = ALLOCATIONS.with(Cell::get);
    assert!(checksum.is_finite());
    assert_eq!(
        after - before,
        0,
        "the dynamics loop allocated {} times",
        after - before
    );
}
