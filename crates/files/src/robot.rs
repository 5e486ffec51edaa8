//! Robot files: the RON description of a robot (schema in `docs/scenarios.md`).

use actuation::{Actuation, Tendons};
use dynamics::{
    DEFAULT_QUADRATURE_POINTS, Elasticity, MassModel, Model, ModelError, Payload, SegmentModel,
};
use kinematics::{OutputMap, Parametrization, Segment};
use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A robot file as written (field names are the file's keys).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Robot")]
pub struct RobotSpec {
    /// Name of the robot (the file is named after it).
    pub name: String,
    /// Gravity in the base frame (m/s²): `(0, 0, -9.81)` standing up, `(0, 0, 9.81)` hanging.
    pub gravity: (f64, f64, f64),
    /// Segments, base first.
    pub segments: Vec<SegmentSpec>,
    /// Point masses attached to the robot.
    #[serde(default)]
    pub payloads: Vec<PayloadSpec>,
    /// How the robot is driven; absent for an unactuated robot.
    #[serde(default)]
    pub actuation: Option<ActuationSpec>,
    /// What the controller tracks (default `Identity`).
    #[serde(default)]
    pub output: OutputSpec,
    /// Gauss–Legendre points per distributed segment (default 8).
    #[serde(default)]
    pub quadrature_points: Option<usize>,
}

/// One segment of a robot file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// `Pcc`, `Poly(order: o)` or `DeltaPcc(d_delta: 1.0)`.
    pub parametrization: ParametrizationSpec,
    /// `Distributed` (default) or `Tip`.
    #[serde(default)]
    pub mass_model: MassModelSpec,
    /// Rest length `L` (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Body-frame inertia `(I_xx, I_yy, I_zz)` (kg·m²).
    pub inertia: (f64, f64, f64),
    /// Bending stiffness `κ` (N·m/rad).
    pub kappa: f64,
    /// Stiffness on `φ` (N·m/rad); required for `Pcc`/`Poly`, not allowed for `DeltaPcc`.
    #[serde(default)]
    pub kappa_phi: Option<f64>,
    /// Axial stiffness `κ_δL` (N/m).
    pub kappa_dl: f64,
    /// Bending damping `d` (N·m·s/rad).
    pub d: f64,
    /// Damping on `φ`; required for `Pcc`/`Poly`, not allowed for `DeltaPcc`.
    #[serde(default)]
    pub d_phi: Option<f64>,
    /// Axial damping `d_δL` (N·s/m).
    pub d_dl: f64,
}

/// Parametrisation keyword.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ParametrizationSpec {
    /// `[φ, θ, δL]`.
    Pcc,
    /// `[φ, θ_0 … θ_o, δL]`.
    Poly {
        /// Order `o ≥ 0`.
        order: usize,
    },
    /// `[Δx, Δy, δL]`.
    DeltaPcc {
        /// Scale `d_Δ` (default 1).
        #[serde(default = "one")]
        d_delta: f64,
    },
}

pub(crate) fn one() -> f64 {
    1.0
}

/// Mass model keyword.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub enum MassModelSpec {
    /// Spread over the segment.
    #[default]
    Distributed,
    /// Lumped at the tip.
    Tip,
}

/// A point payload.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// Mass (kg).
    pub mass: f64,
    /// Segment index (default: the last segment).
    #[serde(default)]
    pub segment: Option<usize>,
    /// Arc length on that segment (default 1, the tip).
    #[serde(default = "one")]
    pub s: f64,
}

/// Actuation keyword.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ActuationSpec {
    /// A constant `n × m` matrix, row by row.
    Direct {
        /// Rows of `A`.
        matrix: Vec<Vec<f64>>,
    },
    /// Tendons ending at a segment tip (paper Sec. V-a).
    TipTendons(TendonSpec),
    /// Tendons routed along the segments (virtual work of their length).
    RoutedTendons(TendonSpec),
}

/// Tendon geometry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TendonSpec {
    /// Distance from the backbone `ρ` (m).
    pub radius: f64,
    /// Tendon angles `β_j` (degrees from the segment x axis; default 0, 90, 180, 270).
    #[serde(default = "four_tendons")]
    pub angles_deg: Vec<f64>,
    /// Segment whose tip the tendons reach (default: the last segment).
    #[serde(default)]
    pub segment: Option<usize>,
}

fn four_tendons() -> Vec<f64> {
    vec![0.0, 90.0, 180.0, 270.0]
}

/// Output map keyword.
#[derive(Debug, Clone, Default, Deserialize)]
pub enum OutputSpec {
    /// `Σ_i [φ_i, Σ_k θ_k,i, δL_i]`.
    Sum,
    /// `y = q`.
    #[default]
    Identity,
    /// `y = C q`.
    Linear {
        /// Rows of `C`.
        matrix: Vec<Vec<f64>>,
    },
    /// Tip position (m).
    TipPosition,
}

/// A loaded robot: its model and its output map.
#[derive(Debug, Clone)]
pub struct Robot {
    /// Name from the file.
    pub name: String,
    /// The dynamics model.
    pub model: Model,
    /// `y = h(q)`.
    pub output: OutputMap,
    /// The file as written (to derive variants of the robot, e.g. a scaled true plant).
    pub spec: RobotSpec,
}

/// The kinds of softilc file, as errors name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A robot file.
    Robot,
    /// A scenario file.
    Scenario,
    /// A sweep file.
    Sweep,
    /// A rig file.
    Rig,
}

impl std::fmt::Display for FileKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FileKind::Robot => "robot",
            FileKind::Scenario => "scenario",
            FileKind::Sweep => "sweep",
            FileKind::Rig => "rig",
        })
    }
}

/// Why a robot, scenario or sweep file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RobotFileError {
    /// The file could not be read. The message holds the cause, which is therefore not also
    /// the error's `source` (a `{:#}` chain would say it twice).
    #[error("cannot read {kind} file {path}: {cause}")]
    Io {
        /// What the file was to be.
        kind: FileKind,
        /// File path.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// The file is not valid RON for the schema.
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// File path.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The file parses but describes no valid robot.
    #[error("{path}: {message}")]
    Invalid {
        /// File path.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Reads and checks a robot file.
pub fn load_robot(path: &Path) -> Result<Robot, RobotFileError> {
    let spec: RobotSpec = read_ron(path, FileKind::Robot)?;
    spec.build().map_err(|message| RobotFileError::Invalid {
        path: path.to_owned(),
        message,
    })
}

/// Parses robot-file text; `path` names the source in errors.
pub fn parse_robot(text: &str, path: &Path) -> Result<Robot, RobotFileError> {
    let spec: RobotSpec = parse_ron(text, path)?;
    spec.build().map_err(|message| RobotFileError::Invalid {
        path: path.to_owned(),
        message,
    })
}

/// Reads and parses a RON file of any schema (errors name the file, its `kind`, line and
/// column).
pub fn read_ron<T: serde::de::DeserializeOwned>(
    path: &Path,
    kind: FileKind,
) -> Result<T, RobotFileError> {
    parse_ron(&read_text(path, kind)?, path)
}

/// A file's text.
pub(crate) fn read_text(path: &Path, kind: FileKind) -> Result<String, RobotFileError> {
    std::fs::read_to_string(path).map_err(|cause| RobotFileError::Io {
        kind,
        path: path.to_owned(),
        cause,
    })
}

/// Parses RON with bare optional values and newtype variants; errors carry line and column.
pub fn parse_ron<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &Path,
) -> Result<T, RobotFileError> {
    use ron::extensions::Extensions;
    let options = ron::Options::default()
        .with_default_extension(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES);
    options.from_str(text).map_err(|e| RobotFileError::Syntax {
        path: path.to_owned(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

impl RobotSpec {
    /// Checks the description and builds the model.
    pub fn build(&self) -> Result<Robot, String> {
        let mut segments = Vec::with_capacity(self.segments.len());
        for (i, s) in self.segments.iter().enumerate() {
            let parametrization = match s.parametrization {
                ParametrizationSpec::Pcc => Parametrization::Pcc,
                ParametrizationSpec::Poly { order } => Parametrization::Poly { order },
                ParametrizationSpec::DeltaPcc { d_delta } => Parametrization::DeltaPcc { d_delta },
            };
            let is_delta = matches!(parametrization, Parametrization::DeltaPcc { .. });
            let angle_term = |name: &str, v: Option<f64>| match (is_delta, v) {
                (false, Some(x)) => Ok(x),
                (false, None) => Err(format!(
                    "segment {i}: {name} is required for a {:?} segment",
                    s.parametrization
                )),
                (true, None) => Ok(0.0),
                (true, Some(_)) => Err(format!(
                    "segment {i}: {name} has no meaning for a DeltaPcc segment (it has no φ coordinate)"
                )),
            };
            let elasticity = Elasticity {
                kappa: s.kappa,
                kappa_phi: angle_term("kappa_phi", s.kappa_phi)?,
                kappa_dl: s.kappa_dl,
                d: s.d,
                d_phi: angle_term("d_phi", s.d_phi)?,
                d_dl: s.d_dl,
            };
            segments.push(SegmentModel {
                segment: Segment::new(parametrization, s.length),
                mass_model: match s.mass_model {
                    MassModelSpec::Distributed => MassModel::Distributed,
                    MassModelSpec::Tip => MassModel::Tip,
                },
                mass: s.mass,
                inertia: Vector3::new(s.inertia.0, s.inertia.1, s.inertia.2),
                elasticity,
            });
        }
        let last = self.segments.len().saturating_sub(1);
        let payloads = self
            .payloads
            .iter()
            .map(|p| Payload {
                mass: p.mass,
                segment: p.segment.unwrap_or(last),
                s: p.s,
            })
            .collect();
        let actuation = match &self.actuation {
            None => None,
            Some(ActuationSpec::Direct { matrix }) => Some(Actuation::Direct(rows_to_matrix(
                matrix,
                "actuation matrix",
            )?)),
            Some(ActuationSpec::TipTendons(t)) => Some(Actuation::TipTendons(tendons(t, last))),
            Some(ActuationSpec::RoutedTendons(t)) => {
                Some(Actuation::RoutedTendons(tendons(t, last)))
            }
        };
        let (gx, gy, gz) = self.gravity;
        let model = Model::new(
            segments,
            payloads,
            Vector3::new(gx, gy, gz),
            actuation,
            self.quadrature_points.unwrap_or(DEFAULT_QUADRATURE_POINTS),
        )
        .map_err(|e: ModelError| e.to_string())?;
        let output = match &self.output {
            OutputSpec::Sum => OutputMap::Sum,
            OutputSpec::Identity => OutputMap::Identity,
            OutputSpec::TipPosition => OutputMap::TipPosition,
            OutputSpec::Linear { matrix } => {
                let c = rows_to_matrix(matrix, "output matrix")?;
                if c.ncols() != model.dof() {
                    return Err(format!(
                        "output matrix has {} columns, the robot has {} coordinates",
                        c.ncols(),
                        model.dof()
                    ));
                }
                OutputMap::Linear(c)
            }
        };
        Ok(Robot {
            name: self.name.clone(),
            model,
            output,
            spec: self.clone(),
        })
    }
}

fn tendons(t: &TendonSpec, last: usize) -> Tendons {
    Tendons {
        radius: t.radius,
        angles: t.angles_deg.iter().map(|a| a.to_radians()).collect(),
        segment: t.segment.unwrap_or(last),
    }
}

fn rows_to_matrix(rows: &[Vec<f64>], what: &str) -> Result<DMatrix<f64>, String> {
    let cols = rows.first().map_or(0, Vec::len);
    if rows.is_empty() || cols == 0 {
        return Err(format!("{what} is empty"));
    }
    if let Some(r) = rows.iter().position(|r| r.len() != cols) {
        return Err(format!(
            "{what}: row {r} has {} entries, row 0 has {cols}",
            rows[r].len()
        ));
    }
    Ok(DMatrix::from_fn(rows.len(), cols, |r, c| rows[r][c]))
}

/// Names of the coordinates of `q`, e.g. `φ1, θ1, δL1, …`, for messages and tables.
pub fn coordinate_names(model: &Model) -> Vec<String> {
    let mut names = Vec::with_capacity(model.dof());
    for (i, seg) in model.segments().iter().enumerate() {
        let k = i + 1;
        match seg.segment.parametrization() {
            Parametrization::Pcc => {
                names.extend([format!("φ{k}"), format!("θ{k}"), format!("δL{k}")])
            }
            Parametrization::Poly { order } => {
                names.push(format!("φ{k}"));
                names.extend((0..=order).map(|o| format!("θ{o},{k}")));
                names.push(format!("δL{k}"));
            }
            Parametrization::DeltaPcc { .. } => {
                names.extend([format!("Δx{k}"), format!("Δy{k}"), format!("δL{k}")])
            }
        }
    }
    names
}
