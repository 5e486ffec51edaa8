//! Scenario files: a robot, how the true plant differs, the reference, the controller, the
//! stopping rule and the baseline (schema in `docs/scenarios.md`).

use crate::robot_file::{
    ActuationSpec, PayloadSpec, Robot, RobotFileError, RobotSpec, load_robot, read_ron,
};
use actuation::{Actuation, TensionLimits};
use dynamics::Payload;
use ilc::{
    FeedbackTerms, InitialGuess, LearningGain, LearningLaw, LearningModel, OutputGain, PdGains,
    PointwiseGain, StopMeasure, StopRule, TrialDomainGain,
};
use kinematics::CoordinateMap;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Deserialize;
use sim::{Hit, InputMap, Integrator, ModelView, PlantDifferences, SimSettings, Trajectory, Twin};
use std::path::{Path, PathBuf};

/// A scenario file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Scenario")]
pub struct ScenarioSpec {
    /// Scenario name (the file is named after it).
    pub name: String,
    /// What the paper case is, in a line.
    #[serde(default)]
    pub description: String,
    /// Robot file, relative to the scenario file.
    pub robot: String,
    /// Differences of the true plant.
    #[serde(default)]
    pub plant: PlantSpec,
    /// The desired output.
    pub reference: ReferenceSpec,
    /// Initial configuration; default: the reference's start through the inverse of `h`.
    #[serde(default)]
    pub initial_q: Option<Vec<f64>>,
    /// The learning controller (default: every field at its default).
    #[serde(default)]
    pub controller: ControllerSpec,
    /// Algorithm 1's stopping rule (default: RMS < 0.005 within 10 trials).
    #[serde(default)]
    pub stop: StopSpec,
    /// PD baseline gains, when the case compares with PD.
    #[serde(default)]
    pub baseline: Option<GainsSpec>,
    /// Controllers run alongside on the same plant (e.g. u₀ = 0 against eq. 25).
    #[serde(default)]
    pub variants: Vec<VariantSpec>,
    /// Sampling and integration.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Durations (s) to replay the whole scenario at, a speed series: each is a full run
    /// with the reference retimed (hit windows keep their times). Empty: one run.
    #[serde(default)]
    pub speed_series: Vec<f64>,
}

/// The true plant: its own robot (or the learning model's), scaled, plus what the learning
/// does not know about.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Robot file of the true plant, relative to the scenario (default: the scenario's robot).
    #[serde(default)]
    pub robot: Option<String>,
    /// Multiplicative errors applied to the plant only (default: all 1).
    #[serde(default)]
    pub scale: Option<ScaleSpec>,
    /// Payloads unknown to the learning model (the robot file's payload syntax).
    #[serde(default)]
    pub payloads: Vec<PayloadSpec>,
    /// Tip hits.
    #[serde(default)]
    pub hits: Vec<HitSpec>,
    /// σ of the noise on `y`, `ẏ` (output units): one value, or one per output component.
    #[serde(default)]
    pub measurement_noise: GainValue,
    /// σ of the generalised actuator noise ξ.
    #[serde(default)]
    pub actuator_noise: f64,
    /// Added to the initial configuration.
    #[serde(default)]
    pub initial_error: Vec<f64>,
    /// Seed of the random draws.
    #[serde(default)]
    pub seed: u64,
}

/// Multiplicative errors of the true plant (every factor > 0, default 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleSpec {
    /// Bending stiffness `κ` and `κ_φ`.
    #[serde(default)]
    pub kappa: Factor,
    /// Mass and rotational inertia of every segment (payloads excepted).
    #[serde(default)]
    pub mass: Factor,
    /// Every damping coefficient (`d`, `d_φ`, `d_δL`).
    #[serde(default)]
    pub damping: Factor,
    /// Axial stiffness `κ_δL`.
    #[serde(default)]
    pub kappa_dl: Factor,
    /// Tendon distance from the backbone `ρ`.
    #[serde(default)]
    pub tendon_radius: Factor,
}

/// A scale factor: a finite number > 0, checked as the file is read (the error has its line).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factor(pub f64);

impl Default for Factor {
    fn default() -> Self {
        Factor(1.0)
    }
}

impl<'de> Deserialize<'de> for Factor {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let x = f64::deserialize(deserializer)?;
        if x.is_finite() && x > 0.0 {
            Ok(Factor(x))
        } else {
            Err(serde::de::Error::custom(format!(
                "a scale factor must be a finite number > 0 (got {x})"
            )))
        }
    }
}

/// A hit.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HitSpec {
    /// Iterations (0-based).
    pub iterations: Vec<usize>,
    /// Start (s).
    pub start: f64,
    /// End (s).
    pub end: f64,
    /// Tip force (N, base frame).
    pub force: (f64, f64, f64),
}

/// Reference keyword.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ReferenceSpec {
    /// Minimum jerk.
    MinimumJerk {
        /// Start output.
        from: Vec<f64>,
        /// End output.
        to: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// Minimum-jerk legs through points.
    Waypoints {
        /// Points, start first.
        points: Vec<Vec<f64>>,
        /// s.
        duration: f64,
    },
    /// Constant output from an initial output.
    Constant {
        /// Where the robot starts (output).
        from: Vec<f64>,
        /// The held output.
        value: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// A closed periodic path from rest: `start + a(t) (centre + amplitude ⊙ sin(2π f t + φ))`.
    Lissajous {
        /// Where the robot starts (output).
        start: Vec<f64>,
        /// The path's centre, relative to `start`.
        centre: Vec<f64>,
        /// Amplitude per component.
        amplitude: Vec<f64>,
        /// Hz, per component.
        frequency: Vec<f64>,
        /// rad, per component.
        phase: Vec<f64>,
        /// s: the minimum-jerk envelope's ramp from 0 to 1, in (0, duration].
        ramp: f64,
        /// s.
        duration: f64,
    },
}

/// Learning gain keyword.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GainSpec {
    /// Eq. (34).
    Paper {
        /// ζ.
        zeta: f64,
        /// b_M (default: λ_max(M) on the desired trajectory).
        #[serde(default)]
        inertia_bound: Option<f64>,
    },
    /// ζ (∂h M⁻¹ A)⁺.
    ModelInverse {
        /// ζ.
        zeta: f64,
    },
    /// `(∂h A)⁺`: the static input inverse (eq. 34 with ζ = b_M = 1).
    InputInverse,

    /// Υ = I.
    Identity,
    /// Norm-optimal ILC on the trial linearisation (docs/learning.md, "Norm-optimal ILC").
    NormOptimal {
        /// Q: one weight per output component, or one for all (default 1).
        #[serde(default = "unit_weight")]
        q: GainValue,
        /// R: one weight per controller input, or one for all (default 1e-4).
        #[serde(default = "default_input_weight")]
        r: GainValue,
    },
    /// Gradient ILC `β Gᵀ Q e` with `β = step / λ_max(GᵀQG)`.
    Gradient {
        /// Relative step, in (0, 2) (default 1).
        #[serde(default = "unit_step")]
        step: f64,
        /// Q: one weight per output component, or one for all (default 1).
        #[serde(default = "unit_weight")]
        q: GainValue,
    },
}

fn unit_weight() -> GainValue {
    GainValue::Uniform(1.0)
}

fn default_input_weight() -> GainValue {
    GainValue::Uniform(DEFAULT_INPUT_WEIGHT)
}

fn unit_step() -> f64 {
    1.0
}

/// `NormOptimal`'s default R weight (per controller input unit², against Q = 1 per output
/// unit²): docs/learning.md, "Norm-optimal ILC", gives how it was chosen.
pub const DEFAULT_INPUT_WEIGHT: f64 = 1e-4;

impl GainSpec {
    fn check(&self, what: &str, outputs: usize, controls: usize) -> Result<(), String> {
        match self {
            GainSpec::NormOptimal { q, r } => {
                q.check_weights(&format!("{what} NormOptimal q"), outputs, "output")?;
                r.check_weights(
                    &format!("{what} NormOptimal r"),
                    controls,
                    "controller input",
                )
            }
            GainSpec::Gradient { step, q } => {
                if !(step.is_finite() && *step > 0.0 && *step < 2.0) {
                    return Err(format!(
                        "{what} Gradient step must be in (0, 2) (got {step})"
                    ));
                }
                q.check_weights(&format!("{what} Gradient q"), outputs, "output")
            }
            _ => Ok(()),
        }
    }
}

/// Initial guess keyword.
#[derive(Debug, Clone, Copy, Deserialize)]
pub enum GuessSpec {
    /// u₀ = 0.
    Zero,
    /// Eq. (25).
    ModelBased,
    /// The input the scenario's PD baseline applied (its feedback, sampled): learning starts
    /// from the recorded feedback trial. Needs `baseline`.
    Baseline,
}

/// Where the PD terms enter.
#[derive(Debug, Clone, Copy, Deserialize)]
pub enum TermsSpec {
    /// Through Υ (the paper).
    ThroughGain,
    /// Directly (split gain).
    Direct,
}

/// The learning controller. Every optional field's default is the value the shipped
/// scenarios use; the defaults, and why, are tabled once in `docs/scenarios.md`
/// ("Controller defaults"). A controller written as `()` is the shipped law on the rig twin.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Υ (default `InputInverse`).
    #[serde(default = "default_gain")]
    pub gain: GainSpec,
    /// K_P: one value, or one per output component (default 15).
    #[serde(default = "default_kp")]
    pub kp: GainValue,
    /// K_V: one value, or one per output component (default 0.5).
    #[serde(default = "default_kv")]
    pub kv: GainValue,
    /// Weight of the acceleration term (default 0; 1 is the paper's law).
    #[serde(default)]
    pub acceleration_weight: f64,
    /// Where `K_P e + K_V ė` enter (default ThroughGain).
    #[serde(default)]
    pub feedback_terms: Option<TermsSpec>,
    /// u₀ (default `ModelBased`, eq. 25).
    #[serde(default = "default_guess")]
    pub initial_guess: GuessSpec,
    /// Damping of the inverse in Υ, relative to its largest singular value (default: the
    /// model's, 0.3 with a Pcc or Poly segment, else 0); bounds the gain where the model is
    /// nearly singular (PCC near straight).
    #[serde(default)]
    pub inverse_damping: Option<f64>,
    /// Zero-phase Q-filter cut-off (Hz), off by default.
    #[serde(default)]
    pub q_filter_hz: Option<f64>,
    /// Tendon pre-tension ū (N), tendon robots only (default 1).
    #[serde(default)]
    pub pretension: Option<f64>,
    /// Tendon tension bounds (N) (default 0.1 … 100).
    #[serde(default)]
    pub tension_limits: Option<(f64, f64)>,
    /// λ of the λ-norm (1/s, default 1).
    #[serde(default)]
    pub lambda: Option<f64>,
}

impl Default for ControllerSpec {
    /// Every field at its default (`docs/scenarios.md`, "Controller defaults").
    fn default() -> Self {
        Self {
            gain: default_gain(),
            kp: default_kp(),
            kv: default_kv(),
            acceleration_weight: 0.0,
            feedback_terms: None,
            initial_guess: default_guess(),
            inverse_damping: None,
            q_filter_hz: None,
            pretension: None,
            tension_limits: None,
            lambda: None,
        }
    }
}

// Controller defaults (docs/scenarios.md, "Controller defaults"): change them there too.
fn default_gain() -> GainSpec {
    GainSpec::InputInverse
}
fn default_kp() -> GainValue {
    GainValue::Uniform(15.0)
}
fn default_kv() -> GainValue {
    GainValue::Uniform(0.5)
}
fn default_guess() -> GuessSpec {
    GuessSpec::ModelBased
}
/// Default tendon pre-tension ū (N).
pub const DEFAULT_PRETENSION: f64 = 1.0;
/// Default tendon tension bounds (N).
pub const DEFAULT_TENSION_LIMITS: (f64, f64) = (0.1, 100.0);

/// A per-output value as written: `10.0`, or `[10.0, 10.0, 500.0]` (one per output component).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum GainValue {
    /// The same gain on every component.
    Uniform(f64),
    /// One gain per output component.
    PerOutput(Vec<f64>),
}

impl Default for GainValue {
    fn default() -> Self {
        GainValue::Uniform(0.0)
    }
}

impl GainValue {
    /// The value of component `i` of `outputs`.
    pub fn component(&self, i: usize) -> f64 {
        match self {
            GainValue::Uniform(k) => *k,
            GainValue::PerOutput(k) => k.get(i).copied().unwrap_or(0.0),
        }
    }

    /// One weight per component of `len` (checked by `check_weights` first).
    fn weights(&self, len: usize) -> DVector<f64> {
        DVector::from_fn(len, |i, _| self.component(i))
    }

    fn check_weights(&self, what: &str, len: usize, of: &str) -> Result<(), String> {
        let values: Vec<f64> = match self {
            GainValue::Uniform(k) => vec![*k],
            GainValue::PerOutput(k) if k.len() != len => {
                return Err(format!(
                    "{what} has {} weights, the {of} has {len} components",
                    k.len()
                ));
            }
            GainValue::PerOutput(k) => k.clone(),
        };
        match values.iter().find(|w| !(w.is_finite() && **w > 0.0)) {
            Some(w) => Err(format!("{what} weights must be finite and > 0 (got {w})")),
            None => Ok(()),
        }
    }

    fn to_gain(&self) -> OutputGain {
        match self {
            GainValue::Uniform(k) => OutputGain::Uniform(*k),
            GainValue::PerOutput(k) => OutputGain::PerOutput(DVector::from_column_slice(k)),
        }
    }

    fn check(&self, what: &str, outputs: usize) -> Result<(), String> {
        match self {
            GainValue::PerOutput(k) if k.len() != outputs => Err(format!(
                "{what} has {} entries, the robot's output has {outputs} components",
                k.len()
            )),
            GainValue::Uniform(k) if !k.is_finite() => Err(format!("{what} must be finite")),
            GainValue::PerOutput(k) if k.iter().any(|g| !g.is_finite()) => {
                Err(format!("{what} must be finite"))
            }
            _ => Ok(()),
        }
    }
}

/// A variant: a name and the controller fields it changes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    /// Variant name.
    pub name: String,
    /// Changed gain.
    #[serde(default)]
    pub gain: Option<GainSpec>,
    /// Changed K_P.
    #[serde(default)]
    pub kp: Option<GainValue>,
    /// Changed K_V.
    #[serde(default)]
    pub kv: Option<GainValue>,
    /// Changed acceleration weight.
    #[serde(default)]
    pub acceleration_weight: Option<f64>,
    /// Changed PD-term placement.
    #[serde(default)]
    pub feedback_terms: Option<TermsSpec>,
    /// Changed initial guess.
    #[serde(default)]
    pub initial_guess: Option<GuessSpec>,
    /// Changed damping of the inverse.
    #[serde(default)]
    pub inverse_damping: Option<f64>,
}

/// Stopping rule (defaults in `docs/scenarios.md`, "Controller defaults").
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// Tolerance (default 0.005).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// `Rms` (default) or `FinalError`.
    #[serde(default)]
    pub measure: Option<MeasureSpec>,
    /// Trials at most (default 10).
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
}

impl Default for StopSpec {
    fn default() -> Self {
        Self {
            tolerance: default_tolerance(),
            measure: None,
            max_iterations: default_max_iterations(),
        }
    }
}

fn default_tolerance() -> f64 {
    0.005
}
fn default_max_iterations() -> usize {
    10
}

/// Stop measure keyword.
#[derive(Debug, Clone, Copy, Deserialize)]
pub enum MeasureSpec {
    /// RMS.
    Rms,
    /// Final-time error.
    FinalError,
}

/// PD gains.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// K_P.
    pub kp: f64,
    /// K_V.
    pub kv: f64,
}

/// Sampling and integration.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Control period (s, default 0.01).
    #[serde(default = "period")]
    pub sample_period: f64,
    /// Integration method (default `Esdirk34`).
    #[serde(default)]
    pub method: MethodSpec,
    /// Relative tolerance of `Esdirk34` / `Bdf` (default 1e-4).
    #[serde(default = "rtol")]
    pub rtol: f64,
    /// Absolute tolerance of `Esdirk34` / `Bdf` (default 1e-6).
    #[serde(default = "atol")]
    pub atol: f64,
    /// A `Pcc` bend below this ends a trial (rad, default 1e-4): the model is singular at 0.
    #[serde(default = "pcc_min_bend")]
    pub pcc_min_bend: f64,
}

fn pcc_min_bend() -> f64 {
    1e-4
}

fn period() -> f64 {
    0.01
}
fn rtol() -> f64 {
    1e-4
}
fn atol() -> f64 {
    1e-6
}

/// The integrator of a scenario's trials.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum MethodSpec {
    /// ESDIRK3(4), error-controlled (the default).
    #[default]
    Esdirk34,
    /// Variable-order BDF, error-controlled (needs ~100× tighter tolerances for the same accuracy).
    Bdf,
    /// Fixed-step RK4 with step `dt` (s), for comparison only.
    Rk4 {
        /// Step (s).
        dt: f64,
    },
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            sample_period: period(),
            method: MethodSpec::default(),
            rtol: rtol(),
            atol: atol(),
            pcc_min_bend: pcc_min_bend(),
        }
    }
}

/// A loaded, checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file as written.
    pub spec: ScenarioSpec,
    /// The robot (the learning model's).
    pub robot: Robot,
    /// The true plant's own robot (`plant.robot`), if it has one.
    pub plant_robot: Option<Robot>,
    /// Where the file was.
    pub path: PathBuf,
}

/// One controller configuration to run: the scenario's own or a variant.
#[derive(Debug, Clone)]
pub struct ControllerSetup {
    /// "ilc" for the scenario's controller, else the variant's name.
    pub name: String,
    /// The law.
    pub law: LearningLaw,
    /// u₀.
    pub initial_guess: InitialInput,
}

/// Where a controller's first input `u₀` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialInput {
    /// From the learning model ([`ilc::initial_guess`]).
    Model(InitialGuess),
    /// The controller input the PD baseline trial applied (`TrialData::input`: its feedback,
    /// sampled): the learning starts from the recorded feedback trial, so trial 0 replays it
    /// open loop.
    Baseline,
}

impl InitialInput {
    /// The keyword as written in the scenario (`Zero`, `ModelBased`, `Baseline`).
    pub fn keyword(self) -> &'static str {
        match self {
            InitialInput::Model(InitialGuess::Zero) => "Zero",
            InitialInput::Model(InitialGuess::ModelBased) => "ModelBased",
            InitialInput::Baseline => "Baseline",
        }
    }
}

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Reading or parsing failed.
    #[error(transparent)]
    File(#[from] RobotFileError),
    /// The robot named by the scenario failed.
    #[error("{path}: robot {robot}: {source}")]
    Robot {
        /// Scenario file.
        path: PathBuf,
        /// Robot file.
        robot: String,
        /// Cause.
        source: RobotFileError,
    },
    /// The contents are inconsistent.
    #[error("{path}: {message}")]
    Invalid {
        /// Scenario file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Reads and checks a scenario file.
pub fn load_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let spec: ScenarioSpec = read_ron(path)?;
    Scenario::from_spec(spec, path)
}

impl Scenario {
    /// A scenario from its (possibly edited) spec, as if read from `path`: loads the robots
    /// relative to `path` and makes the checks of [`load_scenario`].
    pub fn from_spec(spec: ScenarioSpec, path: &Path) -> Result<Scenario, ScenarioError> {
        let load = |file: &str| {
            let robot_path = path.parent().unwrap_or(Path::new(".")).join(file);
            load_robot(&robot_path).map_err(|source| ScenarioError::Robot {
                path: path.to_owned(),
                robot: file.to_owned(),
                source,
            })
        };
        let robot = load(&spec.robot)?;
        let plant_robot = spec.plant.robot.as_deref().map(load).transpose()?;
        let scenario = Scenario {
            spec,
            robot,
            plant_robot,
            path: path.to_owned(),
        };
        scenario.check().map_err(|message| ScenarioError::Invalid {
            path: path.to_owned(),
            message,
        })?;
        Ok(scenario)
    }
}

/// `line N: ` of the first line of `path` holding `key:` after one holding `within:` (for
/// errors found after parsing); empty if the file or the keys are not found.
fn line_of(path: &Path, within: &str, key: &str) -> String {
    let Ok(text) = std::fs::read_to_string(path) else {
        return String::new();
    };
    let mut inside = false;
    for (i, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        inside |= code.contains(&format!("{within}:"));
        if inside && code.contains(&format!("{key}:")) {
            return format!("line {}: ", i + 1);
        }
    }
    String::new()
}

/// `robot` with the scenario's multiplicative plant errors applied (exact for factors of 1).
fn scaled(robot: &RobotSpec, scale: &ScaleSpec) -> Result<RobotSpec, String> {
    let mut out = robot.clone();
    for s in &mut out.segments {
        s.kappa *= scale.kappa.0;
        s.kappa_phi = s.kappa_phi.map(|k| k * scale.kappa.0);
        s.kappa_dl *= scale.kappa_dl.0;
        s.mass *= scale.mass.0;
        s.inertia = (
            s.inertia.0 * scale.mass.0,
            s.inertia.1 * scale.mass.0,
            s.inertia.2 * scale.mass.0,
        );
        s.d *= scale.damping.0;
        s.d_phi = s.d_phi.map(|d| d * scale.damping.0);
        s.d_dl *= scale.damping.0;
    }
    match &mut out.actuation {
        Some(ActuationSpec::TipTendons(t) | ActuationSpec::RoutedTendons(t)) => {
            t.radius *= scale.tendon_radius.0;
        }
        Some(ActuationSpec::Direct { .. }) | None if scale.tendon_radius.0 != 1.0 => {
            return Err(format!(
                "tendon_radius is {} but robot {:?} has no tendons",
                scale.tendon_radius.0, robot.name
            ));
        }
        Some(ActuationSpec::Direct { .. }) | None => {}
    }
    Ok(out)
}

/// `(outputs, controls)`: the sizes of Q and R.
fn law_of(
    gain: &GainSpec,
    (outputs, controls): (usize, usize),
    kp: &GainValue,
    kv: &GainValue,
    w: f64,
    terms: Option<TermsSpec>,
    inverse_damping: f64,
) -> LearningLaw {
    LearningLaw {
        gain: match gain {
            GainSpec::Paper {
                zeta,
                inertia_bound,
            } => LearningGain::Pointwise(PointwiseGain::Paper {
                zeta: *zeta,
                inertia_bound: *inertia_bound,
            }),
            GainSpec::ModelInverse { zeta } => {
                LearningGain::Pointwise(PointwiseGain::ModelInverse { zeta: *zeta })
            }
            GainSpec::InputInverse => LearningGain::Pointwise(PointwiseGain::Paper {
                zeta: 1.0,
                inertia_bound: Some(1.0),
            }),
            GainSpec::Identity => LearningGain::Pointwise(PointwiseGain::Identity),
            GainSpec::NormOptimal { q, r } => {
                LearningGain::TrialDomain(TrialDomainGain::NormOptimal {
                    output_weights: q.weights(outputs),
                    input_weights: r.weights(controls),
                })
            }
            GainSpec::Gradient { step, q } => {
                LearningGain::TrialDomain(TrialDomainGain::Gradient {
                    step: *step,
                    output_weights: q.weights(outputs),
                })
            }
        },
        kp: kp.to_gain(),
        kv: kv.to_gain(),
        acceleration_weight: w,
        feedback_terms: match terms {
            Some(TermsSpec::Direct) => FeedbackTerms::Direct,
            _ => FeedbackTerms::ThroughGain,
        },
        inverse_damping,
    }
}

fn guess_of(g: GuessSpec) -> InitialInput {
    match g {
        GuessSpec::Zero => InitialInput::Model(InitialGuess::Zero),
        GuessSpec::ModelBased => InitialInput::Model(InitialGuess::ModelBased),
        GuessSpec::Baseline => InitialInput::Baseline,
    }
}

impl Scenario {
    fn check(&self) -> Result<(), String> {
        let p = self.robot.output.dim(self.robot.model.chain());
        let dims: Vec<usize> = match &self.spec.reference {
            ReferenceSpec::MinimumJerk { from, to, .. } => vec![from.len(), to.len()],
            ReferenceSpec::Waypoints { points, .. } => points.iter().map(Vec::len).collect(),
            ReferenceSpec::Constant { from, value, .. } => vec![from.len(), value.len()],
            ReferenceSpec::Lissajous {
                start,
                centre,
                amplitude,
                frequency,
                phase,
                ..
            } => [start, centre, amplitude, frequency, phase]
                .iter()
                .map(|v| v.len())
                .collect(),
        };
        if let Some(d) = dims.iter().find(|&&d| d != p) {
            return Err(format!(
                "reference points have {d} values, the robot's output has {p}"
            ));
        }
        if matches!(&self.spec.reference, ReferenceSpec::Waypoints { points, .. } if points.len() < 2)
        {
            return Err("a Waypoints reference needs at least two points".into());
        }
        let duration = self.trajectory().duration();
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(format!("reference duration must be > 0 (got {duration})"));
        }
        if let ReferenceSpec::Lissajous {
            start,
            centre,
            amplitude,
            frequency,
            phase,
            ramp,
            ..
        } = &self.spec.reference
        {
            if !(*ramp > 0.0 && *ramp <= duration) {
                return Err(format!(
                    "a Lissajous reference's ramp must be in (0, duration] (got {ramp})"
                ));
            }
            let values = [start, centre, amplitude, frequency, phase];
            if values.iter().flat_map(|v| v.iter()).any(|x| !x.is_finite()) {
                return Err("a Lissajous reference's values must be finite".into());
            }
        }
        let sim = &self.spec.simulation;
        if !(sim.sample_period > 0.0 && sim.sample_period < duration) {
            return Err(format!(
                "sample_period must be in (0, duration) (got {})",
                sim.sample_period
            ));
        }
        if let Some(d) = self
            .spec
            .speed_series
            .iter()
            .find(|&&d| !(d.is_finite() && d > sim.sample_period))
        {
            return Err(format!(
                "speed_series durations must be finite and longer than sample_period (got {d})"
            ));
        }
        let mut durations = self.spec.speed_series.clone();
        durations.sort_by(f64::total_cmp);
        if let Some(w) = durations.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("speed_series lists {} s twice", w[0]));
        }
        let mut names = vec!["ilc"];
        for v in &self.spec.variants {
            let plain = !v.name.is_empty()
                && v.name != "."
                && v.name != ".."
                && !v.name.contains(['/', '\\']);
            if !plain {
                return Err(format!(
                    "variant name {:?} must be a plain folder name (it names traces/NAME/)",
                    v.name
                ));
            }
            if names.contains(&v.name.as_str()) || v.name == "pd" {
                return Err(format!(
                    "variant name {:?} is used twice (\"ilc\" and \"pd\" are taken)",
                    v.name
                ));
            }
            names.push(&v.name);
        }
        let c = &self.spec.controller;
        let dampings = std::iter::once(c.inverse_damping)
            .chain(self.spec.variants.iter().map(|v| v.inverse_damping));
        if let Some(d) = dampings.flatten().find(|d| !(d.is_finite() && *d >= 0.0)) {
            return Err(format!("inverse_damping must be finite and >= 0 (got {d})"));
        }
        let guesses = std::iter::once(("controller", c.initial_guess)).chain(
            self.spec
                .variants
                .iter()
                .filter_map(|v| v.initial_guess.map(|g| (v.name.as_str(), g))),
        );
        for (who, guess) in guesses {
            if matches!(guess, GuessSpec::Baseline) && self.spec.baseline.is_none() {
                let whom = if who == "controller" {
                    format!(
                        "{}the controller",
                        line_of(&self.path, "controller", "initial_guess")
                    )
                } else {
                    format!("variant {who:?}")
                };
                return Err(format!(
                    "{whom} has initial_guess: Baseline, but the scenario has no baseline (add `baseline: (kp: …, kv: …)`: the PD trial whose input it starts from)"
                ));
            }
        }
        c.kp.check("controller kp", p)?;
        c.kv.check("controller kv", p)?;
        let controls = self.input_map().controls(self.robot.model.inputs());
        c.gain.check("controller gain", p, controls)?;
        for v in &self.spec.variants {
            if let Some(g) = &v.gain {
                g.check(&format!("variant {:?} gain", v.name), p, controls)?;
            }
        }
        for v in &self.spec.variants {
            if let Some(kp) = &v.kp {
                kp.check(&format!("variant {:?} kp", v.name), p)?;
            }
            if let Some(kv) = &v.kv {
                kv.check(&format!("variant {:?} kv", v.name), p)?;
            }
        }
        if !(sim.rtol > 0.0 && sim.atol > 0.0) {
            return Err(format!(
                "simulation tolerances must be > 0 (got rtol {}, atol {})",
                sim.rtol, sim.atol
            ));
        }
        if let MethodSpec::Rk4 { dt } = sim.method
            && !(dt > 0.0 && dt <= sim.sample_period)
        {
            return Err(format!(
                "Rk4 step dt must be in (0, sample_period] (got {dt})"
            ));
        }
        if self.robot.model.actuation().is_none() {
            return Err("the robot has no actuation to learn".into());
        }
        if let Some(q) = &self.spec.initial_q
            && q.len() != self.robot.model.dof()
        {
            return Err(format!(
                "initial_q has {} values, the robot has {} coordinates",
                q.len(),
                self.robot.model.dof()
            ));
        }
        if self.spec.stop.max_iterations == 0 {
            return Err("stop.max_iterations must be at least 1".into());
        }
        let plant = &self.spec.plant;
        plant
            .measurement_noise
            .check("plant.measurement_noise", p)
            .map_err(|e| format!("{}{e}", line_of(&self.path, "plant", "measurement_noise")))?;
        if (0..p).any(|i| plant.measurement_noise.component(i) < 0.0) || plant.actuator_noise < 0.0
        {
            return Err("plant noise levels must be >= 0".into());
        }
        let twin = self.twin()?;
        if plant.initial_error.len() > twin.model.dof() {
            return Err(format!(
                "{}plant.initial_error has {} values, the plant has {} coordinates",
                line_of(&self.path, "plant", "initial_error"),
                plant.initial_error.len(),
                twin.model.dof()
            ));
        }
        Ok(())
    }

    /// The reference sampled at `twin`'s control period, one sample per trial sample.
    pub fn sampled_reference(&self, twin: &Twin) -> ilc::Reference {
        let trajectory = self.trajectory();
        let samples = twin.samples(trajectory.duration());
        ilc::Reference::sample(samples, twin.settings.sample_period, |t| {
            trajectory.sample(t)
        })
    }

    /// The reference trajectory.
    pub fn trajectory(&self) -> Trajectory {
        let v = |x: &[f64]| DVector::from_column_slice(x);
        match &self.spec.reference {
            ReferenceSpec::MinimumJerk { from, to, duration } => Trajectory::MinimumJerk {
                from: v(from),
                to: v(to),
                duration: *duration,
            },
            ReferenceSpec::Waypoints { points, duration } => Trajectory::Waypoints {
                points: points.iter().map(|p| v(p)).collect(),
                duration: *duration,
            },
            ReferenceSpec::Constant {
                value, duration, ..
            } => Trajectory::Constant {
                value: v(value),
                duration: *duration,
            },
            ReferenceSpec::Lissajous {
                start,
                centre,
                amplitude,
                frequency,
                phase,
                ramp,
                duration,
            } => Trajectory::Lissajous {
                start: v(start),
                centre: v(centre),
                amplitude: v(amplitude),
                frequency: v(frequency),
                phase: v(phase),
                ramp: *ramp,
                duration: *duration,
            },
        }
    }

    /// This scenario with its reference retimed to last `duration` seconds (the same path at
    /// another speed) and no speed series of its own.
    pub fn with_duration(&self, duration: f64) -> Result<Scenario, ScenarioError> {
        let mut scenario = self.clone();
        scenario.spec.speed_series.clear();
        match &mut scenario.spec.reference {
            ReferenceSpec::MinimumJerk { duration: d, .. }
            | ReferenceSpec::Waypoints { duration: d, .. }
            | ReferenceSpec::Constant { duration: d, .. } => *d = duration,
            ReferenceSpec::Lissajous {
                frequency,
                ramp,
                duration: d,
                ..
            } => {
                // The same path at another speed: every time scales by duration / d.
                let speed = *d / duration;
                frequency.iter_mut().for_each(|f| *f *= speed);
                *ramp /= speed;
                *d = duration;
            }
        }
        scenario.check().map_err(|message| ScenarioError::Invalid {
            path: self.path.clone(),
            message: format!("speed series at {duration} s: {message}"),
        })?;
        Ok(scenario)
    }

    /// Where the output starts (the Constant reference's `from`, else the trajectory start).
    pub fn start_output(&self) -> DVector<f64> {
        match &self.spec.reference {
            ReferenceSpec::Constant { from, .. } => DVector::from_column_slice(from),
            _ => self.trajectory().start(),
        }
    }

    /// How `v` reaches the actuators.
    pub fn input_map(&self) -> InputMap {
        match self.robot.model.actuation() {
            Some(act @ (Actuation::TipTendons(_) | Actuation::RoutedTendons(_))) => {
                let (min, max) = self
                    .spec
                    .controller
                    .tension_limits
                    .unwrap_or(DEFAULT_TENSION_LIMITS);
                InputMap::Tendons {
                    p: act
                        .p_mapping()
                        .unwrap_or_else(|| DMatrix::zeros(act.inputs(), 3)),
                    pretension: self
                        .spec
                        .controller
                        .pretension
                        .unwrap_or(DEFAULT_PRETENSION),
                    limits: TensionLimits { min, max },
                }
            }
            _ => InputMap::Direct,
        }
    }

    /// The learning model.
    pub fn learning_model(&self) -> LearningModel {
        let map = self.input_map();
        let m = self.robot.model.inputs();
        LearningModel {
            model: self.robot.model.clone(),
            output: self.robot.output.clone(),
            input_gain: map.gain(m),
            input_offset: DVector::from_vec(map.offset(m)),
            tension_limits: match &map {
                InputMap::Tendons { limits, .. } => Some((limits.min, limits.max)),
                InputMap::Direct => None,
            },
            input_hold: ilc::InputHold::Linear,
        }
    }

    /// Whether the simulated plant's dynamics are the learning model's (no `plant.robot`,
    /// `plant.scale` or unmodelled payloads; hits and noise are not dynamics).
    pub fn plant_is_model(&self) -> bool {
        let plant = &self.spec.plant;
        plant.robot.is_none() && plant.scale.is_none() && plant.payloads.is_empty()
    }

    /// The true plant's robot: `plant.robot` or the scenario's, with `plant.scale` applied.
    pub fn true_robot(&self) -> Result<Robot, String> {
        let base = self.plant_robot.as_ref().unwrap_or(&self.robot);
        let Some(scale) = &self.spec.plant.scale else {
            return Ok(base.clone());
        };
        scaled(&base.spec, scale)
            .and_then(|spec| spec.build())
            .map_err(|e| format!("{}plant.scale: {e}", line_of(&self.path, "plant", "scale")))
    }

    /// How the learning model reads the true plant, `None` when their coordinates agree.
    fn model_view(&self, plant: &Robot) -> Result<Option<ModelView>, String> {
        let field = || {
            format!(
                "{}plant.robot {:?}",
                line_of(&self.path, "plant", "robot"),
                self.spec.plant.robot.as_deref().unwrap_or(&self.spec.robot)
            )
        };
        let (model, true_model) = (&self.robot.model, &plant.model);
        if true_model.inputs() != model.inputs() {
            return Err(format!(
                "{}: the plant has {} actuators, the learning model {}: the input cannot be shared",
                field(),
                true_model.inputs(),
                model.inputs()
            ));
        }
        let map = CoordinateMap::new(true_model.chain(), model.chain()).map_err(|e| {
            format!(
                "{}: its outputs cannot be mapped into the model's: {e}",
                field()
            )
        })?;
        if map.is_identity() {
            return Ok(None);
        }
        Ok(Some(ModelView {
            chain: model.chain().clone(),
            map,
            start: self.model_initial_q()?,
        }))
    }

    /// The initial configuration in the learning model's coordinates.
    fn model_initial_q(&self) -> Result<Vec<f64>, String> {
        match &self.spec.initial_q {
            Some(q) => Ok(q.clone()),
            None => {
                let lm = self.learning_model();
                let start = self.start_output();
                let reference = ilc::Reference {
                    time: vec![0.0],
                    y: vec![start.clone()],
                    ydot: vec![start.clone() * 0.0],
                    yddot: vec![start * 0.0],
                };
                let [q, _, _] = lm
                    .desired_configurations(&reference)
                    .map_err(|e| format!("initial_q: {e}"))?;
                Ok(q[0].iter().copied().collect())
            }
        }
    }

    /// The simulated plant (the true robot plus the scenario's differences).
    pub fn twin(&self) -> Result<Twin, String> {
        let spec = &self.spec;
        let plant = self.true_robot()?;
        let view = self.model_view(&plant)?;
        let last = plant.model.segments().len() - 1;
        let extra: Vec<Payload> = spec
            .plant
            .payloads
            .iter()
            .map(|p| Payload {
                mass: p.mass,
                segment: p.segment.unwrap_or(last),
                s: p.s,
            })
            .collect();
        let mut payloads = plant.model.payloads().to_vec();
        payloads.extend(extra.iter().copied());
        let model = plant
            .model
            .with_payloads(payloads)
            .map_err(|e| format!("plant.payloads: {e}"))?;
        let differences = PlantDifferences {
            extra_payloads: extra,
            hits: spec
                .plant
                .hits
                .iter()
                .map(|h| Hit {
                    iterations: h.iterations.clone(),
                    start: h.start,
                    end: h.end,
                    force: Vector3::new(h.force.0, h.force.1, h.force.2),
                })
                .collect(),
            measurement_noise: (0..self.robot.output.dim(self.robot.model.chain()))
                .map(|i| spec.plant.measurement_noise.component(i))
                .collect(),
            actuator_noise: spec.plant.actuator_noise,
            initial_error: spec.plant.initial_error.clone(),
            seed: spec.plant.seed,
        };
        let sim = &spec.simulation;
        let settings = SimSettings {
            sample_period: sim.sample_period,
            integrator: match sim.method {
                MethodSpec::Esdirk34 => Integrator::Esdirk34 {
                    rtol: sim.rtol,
                    atol: sim.atol,
                },
                MethodSpec::Bdf => Integrator::Bdf {
                    rtol: sim.rtol,
                    atol: sim.atol,
                },
                MethodSpec::Rk4 { dt } => Integrator::Rk4 { dt },
            },
            pcc_min_bend: sim.pcc_min_bend,
            ..SimSettings::default()
        };
        let model_q = self.model_initial_q()?;
        // The same physical start in the plant's coordinates.
        let initial_q = match &view {
            Some(_) => CoordinateMap::new(self.robot.model.chain(), model.chain())
                .map_err(|e| format!("initial_q: {e}"))?
                .apply(&model_q, &[]),
            None => model_q,
        };
        Ok(Twin {
            model,
            output: self.robot.output.clone(),
            view,
            inputs: self.input_map(),
            differences,
            settings,
            initial_q,
        })
    }

    /// The scenario's controller and its variants.
    pub fn controllers(&self) -> Vec<ControllerSetup> {
        let c = &self.spec.controller;
        let default_damping = self.learning_model().default_inverse_damping();
        let outputs = self.robot.output.dim(self.robot.model.chain());
        let controls = self.input_map().controls(self.robot.model.inputs());
        let mut out = vec![ControllerSetup {
            name: "ilc".into(),
            law: law_of(
                &c.gain,
                (outputs, controls),
                &c.kp,
                &c.kv,
                c.acceleration_weight,
                c.feedback_terms,
                c.inverse_damping.unwrap_or(default_damping),
            ),
            initial_guess: guess_of(c.initial_guess),
        }];
        for v in &self.spec.variants {
            out.push(ControllerSetup {
                name: v.name.clone(),
                law: law_of(
                    v.gain.as_ref().unwrap_or(&c.gain),
                    (outputs, controls),
                    v.kp.as_ref().unwrap_or(&c.kp),
                    v.kv.as_ref().unwrap_or(&c.kv),
                    v.acceleration_weight.unwrap_or(c.acceleration_weight),
                    v.feedback_terms.or(c.feedback_terms),
                    v.inverse_damping
                        .or(c.inverse_damping)
                        .unwrap_or(default_damping),
                ),
                initial_guess: guess_of(v.initial_guess.unwrap_or(c.initial_guess)),
            });
        }
        out
    }

    /// Algorithm 1's stopping rule.
    pub fn stop_rule(&self) -> StopRule {
        let s = &self.spec.stop;
        StopRule {
            tolerance: s.tolerance,
            measure: match s.measure {
                Some(MeasureSpec::FinalError) => StopMeasure::FinalError,
                _ => StopMeasure::Rms,
            },
            max_iterations: s.max_iterations,
        }
    }

    /// PD baseline gains, if any.
    pub fn baseline(&self) -> Option<PdGains> {
        self.spec.baseline.map(|g| PdGains { kp: g.kp, kv: g.kv })
    }
}
