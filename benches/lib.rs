//! Shared set-up of the benches: the shipped robots at representative states.

use std::path::PathBuf;

/// A shipped robot with a state on the paper's trajectories (away from the Pcc singularity).
pub struct BenchRobot {
    /// Bench id suffix.
    pub id: &'static str,
    /// The loaded robot.
    pub robot: softilc::Robot,
    /// Configuration.
    pub q: Vec<f64>,
    /// Velocity.
    pub qdot: Vec<f64>,
    /// Inputs.
    pub u: Vec<f64>,
}

/// The 2PCC robot (n = 6) and the Poly o = 2 robot (n = 5).
pub fn robots() -> Vec<BenchRobot> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/robots");
    let load = |name: &str| softilc::load_robot(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
    vec![
        BenchRobot {
            id: "2pcc",
            robot: load("two-pcc-upright.ron"),
            q: vec![0.5, 1.2, -0.02, 0.5, 1.2, -0.02],
            qdot: vec![0.1, 0.4, -0.01, 0.1, 0.4, -0.01],
            u: vec![0.3, 1.5, -2.0],
        },
        BenchRobot {
            id: "poly2",
            robot: load("poly2-tip-tendons.ron"),
            q: vec![0.4, 0.9, 0.2, -0.1, -0.002],
            qdot: vec![0.1, 0.3, 0.05, -0.02, -0.001],
            u: vec![1.0, 2.0, 0.5, 1.5],
        },
    ]
}

/// A chain of `segments` equal ΔPCC segments with distributed mass, 0.6 m and 0.5 kg in all,
/// standing up, every segment driven by the same three inputs (`A = [I₃; …; I₃]`), at a
/// state with every segment bent a little differently.
pub struct BenchChain {
    /// Bench id suffix, `chainN`.
    pub id: String,
    /// The model.
    pub model: dynamics::Model,
    /// Configuration.
    pub q: Vec<f64>,
    /// Velocity.
    pub qdot: Vec<f64>,
    /// Inputs.
    pub u: Vec<f64>,
}

/// The chains of the scaling benches: 1, 2, 4, 8 and 16 segments.
pub fn chains() -> Vec<BenchChain> {
    [1, 2, 4, 8, 16].into_iter().map(chain).collect()
}

fn chain(segments: usize) -> BenchChain {
    use dynamics::{Elasticity, MassModel, Model, SegmentModel};
    use kinematics::{Parametrization, Segment};
    let share = 1.0 / segments as f64;
    let segment = SegmentModel {
        segment: Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.6 * share),
        mass_model: MassModel::Distributed,
        mass: 0.5 * share,
        inertia: nalgebra::Vector3::new(5e-3, 5e-3, 0.0) * share,
        elasticity: Elasticity {
            kappa: 10.0,
            kappa_phi: 10.0,
            kappa_dl: 1000.0,
            d: 5.0,
            d_phi: 5.0,
            d_dl: 10.0,
        },
    };
    let n = 3 * segments;
    let direct = nalgebra::DMatrix::from_fn(n, 3, |r, c| if r % 3 == c { 1.0 } else { 0.0 });
    let model = Model::new(
        vec![segment; segments],
        vec![],
        nalgebra::Vector3::new(0.0, 0.0, -9.81),
        Some(actuation::Actuation::Direct(direct)),
        dynamics::DEFAULT_QUADRATURE_POINTS,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let wave = |i: usize, scale: f64| scale * (1.0 + i as f64).sin();
    let q = (0..n)
        .map(|i| {
            if i % 3 == 2 {
                -0.01
            } else {
                wave(i, 0.6) * share
            }
        })
        .collect();
    let qdot = (0..n).map(|i| wave(i + 7, 0.3)).collect();
    BenchChain {
        id: format!("chain{segments}"),
        model,
        q,
        qdot,
        u: vec![0.3, 1.5, -2.0],
    }
}
