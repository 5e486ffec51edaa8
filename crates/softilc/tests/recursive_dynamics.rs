//! The recursive dynamics (articulated-body q̈, composite-inertia M, Newton–Euler n) equal
//! the direct reference algorithms on every shipped robot, the conformance robots among them,
//! at random states: 1e-12 relative per quantity against its largest entry.
//!
//! q̈ solves `M q̈ = f`, so two backward-stable algorithms differ by up to cond(M) ε in it (the
//! Poly robots reach cond(M) ≈ 4e6 on their range): the recursive q̈ must satisfy the
//! reference's own equation to 1e-12 (its residual), and equal the reference's q̈ to 1e-12 or
//! to cond(M) · 1e-15, whichever is larger.

use dynamics::{Data, TipWrench, reference};
use kinematics::Parametrization;
use nalgebra::{DMatrix, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use softilc::load_robot;
use std::path::PathBuf;

const TOLERANCE: f64 = 1e-12;
const STATES_PER_ROBOT: usize = 50;

fn relative(got: &[f64], want: &[f64]) -> f64 {
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let diff = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    diff / scale.max(f64::MIN_POSITIVE)
}

/// A state on the robot's working range: bends up to ~1.2 rad (Pcc and Poly kept 0.2 rad off
/// straight, where M is singular), elongations of ±2 cm, rates of ±2 per second.
fn random_state(model: &dynamics::Model, rng: &mut StdRng) -> (Vec<f64>, Vec<f64>) {
    let mut q = Vec::new();
    for seg in model.chain().segments() {
        let n = seg.dof();
        for k in 0..n {
            let x = match seg.parametrization() {
                _ if k + 1 == n => rng.random_range(-0.02..0.02),
                Parametrization::DeltaPcc { d_delta } => rng.random_range(-1.2..1.2) * d_delta,
                _ if k == 0 => rng.random_range(-3.0..3.0),
                _ if k == 1 => {
                    let bend: f64 = rng.random_range(0.2..1.2);
                    if rng.random_bool(0.5) { bend } else { -bend }
                }
                _ => rng.random_range(-0.5..0.5),
            };
            q.push(x);
        }
    }
    let qdot = (0..q.len()).map(|_| rng.random_range(-2.0..2.0)).collect();
    (q, qdot)
}

#[test]
fn recursive_dynamics_equals_the_reference_on_every_shipped_robot() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("shipped robots")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 9, "the shipped robots: {files:?}");
    let mut rng = StdRng::seed_from_u64(22);
    let mut worst = (0.0f64, String::new());
    let mut worst_acceleration = (0.0f64, 0.0f64, String::new());
    let mut worst_residual = 0.0f64;
    for file in &files {
        let robot = load_robot(file).unwrap_or_else(|e| panic!("{e}"));
        let model = &robot.model;
        let (mut fast, mut slow) = (Data::<f64>::new(model), Data::<f64>::new(model));
        for state in 0..STATES_PER_ROBOT {
            let (q, qdot) = random_state(model, &mut rng);
            let u: Vec<f64> = (0..model.inputs())
                .map(|_| rng.random_range(0.0..5.0))
                .collect();
            let wrench = TipWrench {
                force: Vector3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    -1.0,
                ),
                moment: Vector3::new(0.05, -0.02, rng.random_range(-0.1..0.1)),
            };
            let mut check = |what: &str, got: &[f64], want: &[f64]| {
                let e = relative(got, want);
                assert!(
                    e < TOLERANCE,
                    "{}: state {state}: {what} differs by {e:e} (q = {q:?}, q̇ = {qdot:?})",
                    robot.name
                );
                if e > worst.0 {
                    worst = (e, format!("{} {what}", robot.name));
                }
            };
            let m: DMatrix<f64> = dynamics::mass_matrix(model, &mut fast, &q).clone();
            check(
                "M",
                m.as_slice(),
                reference::mass_matrix(model, &mut slow, &q).as_slice(),
            );
            dynamics::bias(model, &mut fast, &q, &qdot);
            reference::bias(model, &mut slow, &q, &qdot);
            check("n", fast.bias.as_slice(), slow.bias.as_slice());
            check("C q̇", fast.coriolis.as_slice(), slow.coriolis.as_slice());
            check("G", fast.gravity.as_slice(), slow.gravity.as_slice());
            if model.inputs() > 0 {
                let a = dynamics::actuation_matrix(model, &mut fast, &q).clone();
                check(
                    "A",
                    a.as_slice(),
                    reference::actuation_matrix(model, &mut slow, &q).as_slice(),
                );
            }
            let got = dynamics::forward_dynamics(model, &mut fast, &q, &qdot, &u, Some(&wrench))
                .expect("regular state")
                .clone();
            let want = reference::forward_dynamics(model, &mut slow, &q, &qdot, &u, Some(&wrench))
                .expect("regular state")
                .clone();
            // The reference's M and f = A u + Jᵀ w − n, from the same call.
            let m = &slow.mass_matrix;
            let f = m * &want;
            let residual = relative((m * &got).as_slice(), f.as_slice());
            assert!(
                residual < TOLERANCE,
                "{}: state {state}: the recursive q̈ leaves a residual {residual:e} in M q̈ = f",
                robot.name
            );
            worst_residual = worst_residual.max(residual);
            let eigen = m.clone().symmetric_eigenvalues();
            let condition = eigen.max() / eigen.min();
            let e = relative(got.as_slice(), want.as_slice());
            assert!(
                e < TOLERANCE.max(condition * 1e-15),
                "{}: state {state}: q̈ differs by {e:e}, cond(M) {condition:e}",
                robot.name
            );
            if e > worst_acceleration.0 {
                worst_acceleration = (e, condition, robot.name.clone());
            }
        }
    }
    println!("worst relative difference {:.2e} ({})", worst.0, worst.1);
    println!("worst residual of the recursive q̈ in M q̈ = f {worst_residual:.2e}");
    println!(
        "worst q̈ difference {:.2e} at cond(M) {:.1e} ({})",
        worst_acceleration.0, worst_acceleration.1, worst_acceleration.2
    );
}
