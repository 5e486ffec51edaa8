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
