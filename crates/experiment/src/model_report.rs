//! One evaluation of the model at `(q, q̇[, u])`: what `softilc model` prints.

use dynamics::{
    Data, actuation_matrix, bias, coriolis_matrix, energy, forward_dynamics, mass_matrix,
};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use softilc_files::{Robot, coordinate_names};

/// Every model quantity at one state; matrices row-major as nested arrays (JSON keys as the
/// `softilc model --json` contract names them).
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct ModelReport {
    /// Robot name.
    pub robot: String,
    /// Number of coordinates.
    pub dof: usize,
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// The bias `n = C q̇ + G + D q̇ + K q`.
    pub n: Vec<f64>,
    /// `M(q)`.
    pub M: Vec<Vec<f64>>,
    /// `C(q, q̇)` from Christoffel symbols.
    pub C: Vec<Vec<f64>>,
    /// `C(q, q̇) q̇`, computed directly.
    pub C_qdot: Vec<f64>,
    /// `G(q)`.
    pub G: Vec<f64>,
    /// `K`.
    pub K: Vec<Vec<f64>>,
    /// `D`.
    pub D: Vec<Vec<f64>>,
    /// `A(q)` (n × m), when the robot is actuated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub A: Option<Vec<Vec<f64>>>,
    /// Tip position, base frame (m).
    pub tip_position: Vec<f64>,
    /// Tip rotation (maps tip-frame vectors to the base frame).
    pub tip_rotation: Vec<Vec<f64>>,
    /// Tip geometric Jacobian, 6 × n, linear rows first.
    pub tip_jacobian: Vec<Vec<f64>>,
    /// Energies (J).
    pub energy: EnergyReport,
    /// `y = h(q)`.
    pub output: Vec<f64>,
    /// `q̈`, when inputs were given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qddot: Option<Vec<f64>>,
}

/// Energies (J).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EnergyReport {
    /// `½ q̇ᵀ M q̇`.
    pub kinetic: f64,
    /// `−Σ m gᵀ p`.
    pub gravity: f64,
    /// `½ qᵀ K q`.
    pub elastic: f64,
}

/// Why a state could not be evaluated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReportError {
    /// A vector has the wrong length.
    #[error("{what} has {got} values, robot {robot} expects {expected} ({names})")]
    Length {
        /// Which vector.
        what: &'static str,
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
        /// Robot name.
        robot: String,
        /// What the entries mean.
        names: String,
    },
    /// A value is NaN or infinite.
    #[error("{what}[{index}] is not finite")]
    NotFinite {
        /// Which vector.
        what: &'static str,
        /// Entry.
        index: usize,
    },
    /// `u` was given for a robot without actuation.
    #[error("robot {0} has no actuation, so --u cannot be applied")]
    NoActuation(String),
    /// Forward dynamics failed.
    #[error("forward dynamics: {0}")]
    Dynamics(#[from] dynamics::DynamicsError),
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

fn vec_of(v: &DVector<f64>) -> Vec<f64> {
    v.iter().copied().collect()
}

fn check(
    what: &'static str,
    v: &[f64],
    expected: usize,
    robot: &Robot,
    names: &[String],
) -> Result<(), ReportError> {
    if v.len() != expected {
        return Err(ReportError::Length {
            what,
            got: v.len(),
            expected,
            robot: robot.name.clone(),
            names: names.join(", "),
        });
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ReportError::NotFinite { what, index }),
        None => Ok(()),
    }
}

/// Evaluates every quantity of `robot` at `(q, q̇)`, and `q̈` for inputs `u` when given.
pub fn evaluate(
    robot: &Robot,
    q: &[f64],
    qdot: Option<&[f64]>,
    u: Option<&[f64]>,
) -> Result<ModelReport, ReportError> {
    let model = &robot.model;
    let n = model.dof();
    let names = coordinate_names(model);
    check("q", q, n, robot, &names)?;
    let zeros = vec![0.0; n];
    let qdot = qdot.unwrap_or(&zeros);
    check("qdot", qdot, n, robot, &names)?;
    if let Some(u) = u {
        if model.actuation().is_none() {
            return Err(ReportError::NoActuation(robot.name.clone()));
        }
        let inputs: Vec<String> = (1..=model.inputs()).map(|j| format!("u{j}")).collect();
        check("u", u, model.inputs(), robot, &inputs)?;
    }

    let mut data = Data::<f64>::new(model);
    let m = mass_matrix(model, &mut data, q).clone();
    let bias_vec = bias(model, &mut data, q, qdot).clone();
    let (c_qdot, g) = (data.coriolis.clone(), data.gravity.clone());
    dynamics::update_frames(model, &mut data, q, None);
    let tip = data.tip();
    let tip_position = tip.pose.position.iter().copied().collect();
    let tip_rotation = (0..3)
        .map(|r| tip.pose.rotation.row(r).iter().copied().collect())
        .collect();
    let tip_jacobian = (0..6)
        .map(|r| {
            (0..n)
                .map(|c| {
                    if r < 3 {
                        tip.jacobian_linear[c][r]
                    } else {
                        tip.jacobian_angular[c][r - 3]
                    }
                })
                .collect()
        })
        .collect();
    let a = model
        .actuation()
        .map(|_| rows(actuation_matrix(model, &mut data, q)));
    let e = energy(model, &mut data, q, qdot);
    let qddot = match u {
        Some(u) => Some(vec_of(forward_dynamics(
            model, &mut data, q, qdot, u, None,
        )?)),
        None => None,
    };
    Ok(ModelReport {
        robot: robot.name.clone(),
        dof: n,
        coordinates: names,
        n: vec_of(&bias_vec),
        M: rows(&m),
        C: rows(&coriolis_matrix(model, q, qdot)),
        C_qdot: vec_of(&c_qdot),
        G: vec_of(&g),
        K: rows(model.stiffness()),
        D: rows(model.damping()),
        A: a,
        tip_position,
        tip_rotation,
        tip_jacobian,
        energy: EnergyReport {
            kinetic: e.kinetic,
            gravity: e.gravity,
            elastic: e.elastic,
        },
        output: vec_of(&robot.output.evaluate(model.chain(), q)),
        qddot,
    })
}

impl ModelReport {
    /// A readable multi-line rendering of the report.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let vector = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:>13.6e}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            out,
            "robot {} ({} coordinates: {})",
            self.robot,
            self.dof,
            self.coordinates.join(", ")
        );
        let mut matrix = |name: &str, m: &[Vec<f64>]| {
            let _ = writeln!(out, "{name} =");
            for row in m {
                let _ = writeln!(out, "  {}", vector(row));
            }
        };
        matrix("M", &self.M);
        matrix("C", &self.C);
        matrix("K", &self.K);
        matrix("D", &self.D);
        if let Some(a) = &self.A {
            matrix("A", a);
        }
        matrix("tip rotation", &self.tip_rotation);
        matrix(
            "tip Jacobian (linear rows, then angular)",
            &self.tip_jacobian,
        );
        let _ = writeln!(out, "n (bias)       = {}", vector(&self.n));
        let _ = writeln!(out, "C q̇            = {}", vector(&self.C_qdot));
        let _ = writeln!(out, "G              = {}", vector(&self.G));
        let _ = writeln!(out, "tip position   = {} m", vector(&self.tip_position));
        let _ = writeln!(out, "output y       = {}", vector(&self.output));
        if let Some(a) = &self.qddot {
            let _ = writeln!(out, "q̈              = {}", vector(a));
        }
        let e = &self.energy;
        let _ = writeln!(
            out,
            "energy: kinetic {:.9e} J, gravity {:.9e} J, elastic {:.9e} J",
            e.kinetic, e.gravity, e.elastic
        );
        out
    }
}
