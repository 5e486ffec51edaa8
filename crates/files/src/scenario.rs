//! Scenario files: a robot, how the true plant differs, the reference, the controller, the
//! stopping rule and the baseline (schema in `docs/scenarios.md`).

use crate::robot::{FileKind, PayloadSpec, RobotFileError, parse_ron, read_text};
use crate::spans::FieldSpans;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A scenario file as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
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
    /// Where the file writes each field (empty for a spec not read from a file); an edit
    /// forgets the fields it changes.
    #[serde(skip)]
    pub spans: FieldSpans,
}

/// A failed check of a scenario: what is wrong and, when one field holds the value at fault,
/// that field's path (`plant.measurement_noise`, `variants[1].kp`), to locate the error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckError {
    /// The field at fault, if one is.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl CheckError {
    /// `message` about `field` (a path, relative to the spec that checks it).
    pub fn at(field: impl Into<String>, message: impl Into<String>) -> CheckError {
        CheckError {
            field: Some(field.into()),
            message: message.into(),
        }
    }

    /// The same error with its field's path made relative to `parent` (`kp` in
    /// `controller`: `controller.kp`).
    pub fn within(self, parent: &str) -> CheckError {
        CheckError {
            field: self.field.map(|f| match f.starts_with('[') {
                true => format!("{parent}{f}"),
                false => format!("{parent}.{f}"),
            }),
            message: self.message,
        }
    }
}

impl From<String> for CheckError {
    fn from(message: String) -> CheckError {
        CheckError {
            field: None,
            message,
        }
    }
}

impl From<&str> for CheckError {
    fn from(message: &str) -> CheckError {
        message.to_owned().into()
    }
}

impl std::fmt::Display for CheckError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// Locates a message from a check of `field` (for `map_err`).
fn at(field: &str) -> impl FnOnce(String) -> CheckError + '_ {
    move |message| CheckError::at(field, message)
}

impl ScenarioSpec {
    /// The speed series' durations: each finite, longer than the sample period, once.
    pub fn check_speed_series(&self) -> Result<(), CheckError> {
        let period = self.simulation.sample_period;
        if let Some((i, d)) =
            (self.speed_series.iter().enumerate()).find(|(_, d)| !(d.is_finite() && **d > period))
        {
            return Err(CheckError::at(
                format!("speed_series[{i}]"),
                format!(
                    "speed_series durations must be finite and longer than sample_period (got {d})"
                ),
            ));
        }
        let mut durations = self.speed_series.clone();
        durations.sort_by(f64::total_cmp);
        match durations.windows(2).find(|w| w[0] == w[1]) {
            Some(w) => Err(CheckError::at(
                "speed_series",
                format!("speed_series lists {} s twice", w[0]),
            )),
            None => Ok(()),
        }
    }

    /// The variants' names: plain folder names, each once, neither `ilc` nor `pd`.
    pub fn check_variant_names(&self) -> Result<(), CheckError> {
        let mut names = vec!["ilc"];
        for (i, v) in self.variants.iter().enumerate() {
            let field = format!("variants[{i}].name");
            let plain = !v.name.is_empty()
                && v.name != "."
                && v.name != ".."
                && !v.name.contains(['/', '\\']);
            if !plain {
                return Err(CheckError::at(
                    field,
                    format!(
                        "variant name {:?} must be a plain folder name (it names traces/NAME/)",
                        v.name
                    ),
                ));
            }
            if names.contains(&v.name.as_str()) || v.name == "pd" {
                return Err(CheckError::at(
                    field,
                    format!(
                        "variant name {:?} is used twice (\"ilc\" and \"pd\" are taken)",
                        v.name
                    ),
                ));
            }
            names.push(&v.name);
        }
        Ok(())
    }

    /// `initial_q` against the robot's `dof` coordinates.
    pub fn check_initial_q(&self, dof: usize) -> Result<(), CheckError> {
        match &self.initial_q {
            Some(q) if q.len() != dof => Err(CheckError::at(
                "initial_q",
                format!(
                    "initial_q has {} values, the robot has {dof} coordinates",
                    q.len()
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// The true plant: its own robot (or the learning model's), scaled, plus what the learning
/// does not know about.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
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

impl PlantSpec {
    /// The noise levels against the robot's output (`outputs` components) and the initial
    /// error against the plant's `dof` coordinates.
    pub fn check(&self, outputs: usize, dof: usize) -> Result<(), CheckError> {
        let noise = &self.measurement_noise;
        noise
            .check("plant.measurement_noise", outputs)
            .map_err(at("measurement_noise"))?;
        let levels = "plant noise levels must be >= 0";
        if (0..outputs).any(|i| noise.component(i) < 0.0) {
            return Err(CheckError::at("measurement_noise", levels));
        }
        if self.actuator_noise < 0.0 {
            return Err(CheckError::at("actuator_noise", levels));
        }
        if self.initial_error.len() > dof {
            return Err(CheckError::at(
                "initial_error",
                format!(
                    "plant.initial_error has {} values, the plant has {dof} coordinates",
                    self.initial_error.len()
                ),
            ));
        }
        Ok(())
    }
}

/// Multiplicative errors of the true plant (every factor > 0, default 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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

impl Serialize for Factor {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_f64(self.0)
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
#[derive(Debug, Clone, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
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

impl ReferenceSpec {
    /// How long the reference lasts (s).
    pub fn duration(&self) -> f64 {
        match self {
            ReferenceSpec::MinimumJerk { duration, .. }
            | ReferenceSpec::Waypoints { duration, .. }
            | ReferenceSpec::Constant { duration, .. }
            | ReferenceSpec::Lissajous { duration, .. } => *duration,
        }
    }

    /// Its points against the robot's output (`outputs` components), its duration, and a
    /// Lissajous reference's ramp and values.
    pub fn check(&self, outputs: usize) -> Result<(), CheckError> {
        let vectors = self.vectors();
        if let Some((field, v)) = vectors.iter().find(|(_, v)| v.len() != outputs) {
            return Err(CheckError::at(
                field,
                format!(
                    "reference points have {} values, the robot's output has {outputs}",
                    v.len()
                ),
            ));
        }
        if let ReferenceSpec::Waypoints { points, .. } = self
            && points.len() < 2
        {
            return Err(CheckError::at(
                "points",
                "a Waypoints reference needs at least two points",
            ));
        }
        let duration = self.duration();
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(CheckError::at(
                "duration",
                format!("reference duration must be > 0 (got {duration})"),
            ));
        }
        if let ReferenceSpec::Lissajous { ramp, .. } = self {
            if !(*ramp > 0.0 && *ramp <= duration) {
                return Err(CheckError::at(
                    "ramp",
                    format!("a Lissajous reference's ramp must be in (0, duration] (got {ramp})"),
                ));
            }
            if let Some((field, _)) = vectors
                .iter()
                .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
            {
                return Err(CheckError::at(
                    field,
                    "a Lissajous reference's values must be finite",
                ));
            }
        }
        Ok(())
    }

    /// Its vectors, each with its field's path.
    fn vectors(&self) -> Vec<(String, &[f64])> {
        fn named<'a>(fields: &[(&str, &'a Vec<f64>)]) -> Vec<(String, &'a [f64])> {
            (fields.iter())
                .map(|(f, v)| (f.to_string(), v.as_slice()))
                .collect()
        }
        match self {
            ReferenceSpec::MinimumJerk { from, to, .. } => named(&[("from", from), ("to", to)]),
            ReferenceSpec::Waypoints { points, .. } => (points.iter().enumerate())
                .map(|(i, p)| (format!("points[{i}]"), p.as_slice()))
                .collect(),
            ReferenceSpec::Constant { from, value, .. } => {
                named(&[("from", from), ("value", value)])
            }
            ReferenceSpec::Lissajous {
                start,
                centre,
                amplitude,
                frequency,
                phase,
                ..
            } => named(&[
                ("start", start),
                ("centre", centre),
                ("amplitude", amplitude),
                ("frequency", frequency),
                ("phase", phase),
            ]),
        }
    }
}

/// Learning gain keyword.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GainSpec {
    /// Eq. (34).
    Paper {
        /// ζ.
        zeta: f64,
        /// b_M (default: λ_max(M) on the desired trajectory).
        #[serde(
            default,
            skip_serializing_if = "Option::is_none",
            serialize_with = "bare_some"
        )]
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
        /// R: one weight per controller input, or one for all (default 1e-5).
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

/// An option written as its value, as a scenario writes it (`inertia_bound: 2.0`; `None` is
/// skipped).
fn bare_some<S: serde::Serializer>(value: &Option<f64>, serializer: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(x) => serializer.serialize_f64(*x),
        None => serializer.serialize_none(),
    }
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
/// unit²): docs/learning.md, "Norm-optimal ILC", gives how it was chosen. 1e-5 since the
/// learned inputs are realisable (issue 18): at 1e-4 Regulation then stalled at ‖e(t_f)‖ 0.032;
/// at 1e-5 every shipped case converges, 2PCC too.
pub const DEFAULT_INPUT_WEIGHT: f64 = 1e-5;

impl GainSpec {
    /// The gain's weights against the sizes of the output (`outputs`) and input (`controls`).
    pub fn check(&self, what: &str, outputs: usize, controls: usize) -> Result<(), String> {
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
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TermsSpec {
    /// Through Υ (the paper).
    ThroughGain,
    /// Directly (split gain).
    Direct,
}

/// The learning controller. Every optional field's default is the value the shipped
/// scenarios use; the defaults, and why, are tabled once in `docs/scenarios.md`
/// ("Controller defaults"). A controller written as `()` is the shipped law on the rig twin.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Υ; when not given, the robot's output map picks it (`docs/scenarios.md`, "Controller
    /// defaults"): `InputInverse`, or `NormOptimal` for the tip position.
    #[serde(default)]
    pub gain: Option<GainSpec>,
    /// K_P: one value, or one per output component (default 10).
    #[serde(default = "default_kp")]
    pub kp: GainValue,
    /// K_V: one value, or one per output component (default 2).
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
            gain: None,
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
fn default_kp() -> GainValue {
    GainValue::Uniform(10.0)
}
fn default_kv() -> GainValue {
    GainValue::Uniform(2.0)
}
fn default_guess() -> GuessSpec {
    GuessSpec::ModelBased
}
/// Default tendon pre-tension ū (N).
pub const DEFAULT_PRETENSION: f64 = 1.0;
/// Default tendon tension bounds (N).
pub const DEFAULT_TENSION_LIMITS: (f64, f64) = (0.1, 100.0);

impl ControllerSpec {
    /// The law against the sizes of the output (`outputs`) and the controller input
    /// (`controls`); `initial_guess: Baseline` needs the scenario's `baseline`.
    pub fn check(
        &self,
        outputs: usize,
        controls: usize,
        has_baseline: bool,
    ) -> Result<(), CheckError> {
        check_damping(self.inverse_damping)?;
        if matches!(self.initial_guess, GuessSpec::Baseline) && !has_baseline {
            return Err(no_baseline("the controller"));
        }
        self.kp.check("controller kp", outputs).map_err(at("kp"))?;
        self.kv.check("controller kv", outputs).map_err(at("kv"))?;
        match &self.gain {
            Some(gain) => gain
                .check("controller gain", outputs, controls)
                .map_err(at("gain")),
            None => Ok(()),
        }
    }
}

/// A controller's learning law in the scenario file's words: the controller's fields, a
/// variant's changes applied and every default filled in (`summary.json`'s `law`; as JSON,
/// `{"gain": {"NormOptimal": {"q": 1.0, "r": 0.0001}}, "kp": 15.0, …}`, a unit gain a
/// string: `"gain": "InputInverse"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawSpec {
    /// Υ.
    pub gain: GainSpec,
    /// K_P.
    pub kp: GainValue,
    /// K_V.
    pub kv: GainValue,
    /// Weight of the acceleration term.
    pub acceleration_weight: f64,
    /// Where `K_P e + K_V ė` enter.
    pub feedback_terms: TermsSpec,
    /// Damping of the inverse in Υ (the model's default where the file gives none).
    pub inverse_damping: f64,
}

impl LawSpec {
    /// The law as a scenario's `controller` writes it, on one line:
    /// `gain: NormOptimal(q: 1.0, r: 0.0001), kp: 15.0, …`.
    pub fn to_ron(&self) -> String {
        let config = ron::ser::PrettyConfig::new()
            .compact_structs(true)
            .compact_arrays(true)
            .separator(" ".to_owned());
        let text = ron::ser::to_string_pretty(self, config).unwrap_or_else(|e| e.to_string());
        // The outer `( … )` is the controller's own: a scenario writes `controller: (…)`.
        match text.strip_prefix('(').and_then(|t| t.strip_suffix(')')) {
            Some(inner) => inner.trim().to_owned(),
            None => text,
        }
    }
}

impl ControllerSpec {
    /// The controller's law, `default_damping` where it gives no `inverse_damping`.
    pub fn law(&self, default_damping: f64, default_gain: &GainSpec) -> LawSpec {
        LawSpec {
            gain: self.gain.clone().unwrap_or_else(|| default_gain.clone()),
            kp: self.kp.clone(),
            kv: self.kv.clone(),
            acceleration_weight: self.acceleration_weight,
            feedback_terms: self.feedback_terms.unwrap_or(TermsSpec::ThroughGain),
            inverse_damping: self.inverse_damping.unwrap_or(default_damping),
        }
    }
}

impl VariantSpec {
    /// The variant's law: `controller`'s with the fields it changes.
    pub fn law(
        &self,
        controller: &ControllerSpec,
        default_damping: f64,
        default_gain: &GainSpec,
    ) -> LawSpec {
        let base = controller.law(default_damping, default_gain);
        LawSpec {
            gain: self.gain.clone().unwrap_or(base.gain),
            kp: self.kp.clone().unwrap_or(base.kp),
            kv: self.kv.clone().unwrap_or(base.kv),
            acceleration_weight: self.acceleration_weight.unwrap_or(base.acceleration_weight),
            feedback_terms: self.feedback_terms.unwrap_or(base.feedback_terms),
            inverse_damping: self.inverse_damping.unwrap_or(base.inverse_damping),
        }
    }
}

/// `inverse_damping` finite and >= 0, if given.
fn check_damping(damping: Option<f64>) -> Result<(), CheckError> {
    match damping {
        Some(d) if !(d.is_finite() && d >= 0.0) => Err(CheckError::at(
            "inverse_damping",
            format!("inverse_damping must be finite and >= 0 (got {d})"),
        )),
        _ => Ok(()),
    }
}

/// `initial_guess: Baseline` in a scenario without a baseline.
fn no_baseline(whom: &str) -> CheckError {
    CheckError::at(
        "initial_guess",
        format!(
            "{whom} has initial_guess: Baseline, but the scenario has no baseline (add `baseline: (kp: …, kv: …)`: the PD trial whose input it starts from)"
        ),
    )
}

/// A per-output value as written: `10.0`, or `[10.0, 10.0, 500.0]` (one per output component).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    pub fn weights(&self, len: usize) -> DVector<f64> {
        DVector::from_fn(len, |i, _| self.component(i))
    }

    /// Weights: one value or one per component of `of` (`len` of them), each finite and > 0.
    pub fn check_weights(&self, what: &str, len: usize, of: &str) -> Result<(), String> {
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

    /// Gains: one value or one per output component (`outputs`), each finite.
    pub fn check(&self, what: &str, outputs: usize) -> Result<(), String> {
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
#[derive(Debug, Clone, Serialize, Deserialize)]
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

impl VariantSpec {
    /// The fields it changes, as [`ControllerSpec::check`] checks them (its name is checked
    /// with the others', [`ScenarioSpec::check_variant_names`]).
    pub fn check(
        &self,
        outputs: usize,
        controls: usize,
        has_baseline: bool,
    ) -> Result<(), CheckError> {
        let who = format!("variant {:?}", self.name);
        check_damping(self.inverse_damping)?;
        if matches!(self.initial_guess, Some(GuessSpec::Baseline)) && !has_baseline {
            return Err(no_baseline(&who));
        }
        if let Some(g) = &self.gain {
            g.check(&format!("{who} gain"), outputs, controls)
                .map_err(at("gain"))?;
        }
        if let Some(kp) = &self.kp {
            kp.check(&format!("{who} kp"), outputs).map_err(at("kp"))?;
        }
        if let Some(kv) = &self.kv {
            kv.check(&format!("{who} kv"), outputs).map_err(at("kv"))?;
        }
        Ok(())
    }
}

/// Stopping rule (defaults in `docs/scenarios.md`, "Controller defaults").
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// Tolerance: one bound on the aggregate measure (default 0.005, the paper's), or one per
    /// output component, each in its unit (`[0.005, 0.005, 0.0005]`: met when every
    /// component's measure is below its own).
    #[serde(default = "default_tolerance")]
    pub tolerance: GainValue,
    /// `Rms` (default) or `FinalError`.
    #[serde(default)]
    pub measure: Option<MeasureSpec>,
    /// Trials at most (default 10).
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Trials at least, met tolerance or not (default 1; never more than `max_iterations`): a
    /// scenario that plans disturbances for later trials runs through them.
    #[serde(default = "default_min_iterations")]
    pub min_iterations: usize,
}

impl Default for StopSpec {
    fn default() -> Self {
        Self {
            tolerance: default_tolerance(),
            measure: None,
            max_iterations: default_max_iterations(),
            min_iterations: default_min_iterations(),
        }
    }
}

impl StopSpec {
    /// At least one trial; the tolerance one number or one per output component (`outputs`),
    /// each finite and > 0.
    pub fn check(&self, outputs: usize) -> Result<(), CheckError> {
        let tolerance = &self.tolerance;
        tolerance
            .check("stop.tolerance", outputs)
            .map_err(at("tolerance"))?;
        if let Some(t) = (0..outputs)
            .map(|i| tolerance.component(i))
            .find(|t| *t <= 0.0)
        {
            return Err(CheckError::at(
                "tolerance",
                format!("stop.tolerance must be > 0 (got {t})"),
            ));
        }
        if self.max_iterations == 0 {
            return Err(CheckError::at(
                "max_iterations",
                "stop.max_iterations must be at least 1",
            ));
        }
        Ok(())
    }
}

fn default_tolerance() -> GainValue {
    GainValue::Uniform(0.005)
}
fn default_max_iterations() -> usize {
    10
}
fn default_min_iterations() -> usize {
    1
}

/// Stop measure keyword.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub enum MeasureSpec {
    /// RMS.
    Rms,
    /// Final-time error.
    FinalError,
}

/// PD gains.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    /// K_P.
    pub kp: f64,
    /// K_V.
    pub kv: f64,
}

/// Sampling and integration.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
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

impl SimulationSpec {
    /// The sample period against the reference's `duration` (s), the tolerances and the
    /// fixed step.
    pub fn check(&self, duration: f64) -> Result<(), CheckError> {
        if !(self.sample_period > 0.0 && self.sample_period < duration) {
            return Err(CheckError::at(
                "sample_period",
                format!(
                    "sample_period must be in (0, duration) (got {})",
                    self.sample_period
                ),
            ));
        }
        if !(self.rtol > 0.0 && self.atol > 0.0) {
            return Err(CheckError::at(
                if self.rtol > 0.0 { "atol" } else { "rtol" },
                format!(
                    "simulation tolerances must be > 0 (got rtol {}, atol {})",
                    self.rtol, self.atol
                ),
            ));
        }
        if let MethodSpec::Rk4 { dt } = self.method
            && !(dt > 0.0 && dt <= self.sample_period)
        {
            return Err(CheckError::at(
                "method.dt",
                format!("Rk4 step dt must be in (0, sample_period] (got {dt})"),
            ));
        }
        Ok(())
    }
}

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Reading or parsing failed.
    #[error(transparent)]
    File(#[from] RobotFileError),
    /// The robot named by the scenario failed: the cause names the robot file (with its
    /// path from here), so the message holds it and it is not also the `source`.
    #[error("{path}: {cause}")]
    Robot {
        /// Scenario file.
        path: PathBuf,
        /// Robot file, as the scenario writes it.
        robot: String,
        /// Cause.
        cause: RobotFileError,
    },
    /// The contents are inconsistent.
    #[error("{path}: {message}")]
    Invalid {
        /// Scenario file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The contents are inconsistent at a field the file writes (`file:line:column`, as the
    /// parser's errors).
    #[error("{path}:{line}:{column}: {message}")]
    InvalidAt {
        /// Scenario file.
        path: PathBuf,
        /// Line of the field (1-based).
        line: usize,
        /// Column of the field (1-based).
        column: usize,
        /// What is wrong.
        message: String,
    },
}

impl ScenarioError {
    /// A failed check of the scenario read from `path`: at its field when `spans` knows where
    /// the field is written, else at the file.
    pub fn invalid(path: &Path, spans: &FieldSpans, error: CheckError) -> ScenarioError {
        let path = path.to_owned();
        match error.field.as_deref().and_then(|f| spans.get(f)) {
            Some(at) => ScenarioError::InvalidAt {
                path,
                line: at.line,
                column: at.column,
                message: error.message,
            },
            None => ScenarioError::Invalid {
                path,
                message: error.message,
            },
        }
    }
}

/// Reads a scenario file into its spec, with where its fields are (robots are not loaded:
/// see `softilc-experiment`).
pub fn read_scenario_spec(path: &Path) -> Result<ScenarioSpec, RobotFileError> {
    parse_scenario_spec(&read_text(path, FileKind::Scenario)?, path)
}

/// Parses a scenario file's text, as if read from `path`, with where its fields are.
pub fn parse_scenario_spec(text: &str, path: &Path) -> Result<ScenarioSpec, RobotFileError> {
    let mut spec: ScenarioSpec = parse_ron(text, path)?;
    spec.spans = FieldSpans::of_ron(text);
    Ok(spec)
}

/// A scenario as a scenario file's text, which [`parse_scenario_spec`] reads back to the same
/// spec (every number exactly: RON writes an `f64` as its shortest round-trip form): a sweep
/// cell's own file. Where the file had a field it did not need, the text has its default.
pub fn scenario_text(spec: &ScenarioSpec) -> Result<String, String> {
    use ron::extensions::Extensions;
    let config = ron::ser::PrettyConfig::new()
        .extensions(Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES);
    let text = ron::ser::to_string_pretty(spec, config)
        .map_err(|e| format!("writing scenario {:?}: {e}", spec.name))?;
    // Nested structs unnamed, as a scenario file writes them; the whole one named.
    match text.split_once("\n(\n") {
        Some((attributes, body)) => Ok(format!("{attributes}\nScenario(\n{body}\n")),
        None => Err(format!(
            "writing scenario {:?}: no struct in {text:?}",
            spec.name
        )),
    }
}

#[cfg(test)]
mod text_tests {
    use super::*;

    /// Every shipped scenario, written out and read back, is the same spec: its text a
    /// fixed point, and every field the same (by `Debug`, which shows every digit).
    #[test]
    fn a_scenario_written_as_text_reads_back_the_same() {
        let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut files = crate::ron_files(&folder).expect("scenarios");
        files.extend(crate::ron_files(&folder.join("identify")).expect("identify"));
        assert!(files.len() > 10, "{files:?}");
        let without_spans = |s: &ScenarioSpec| {
            let mut s = s.clone();
            s.spans = FieldSpans::default();
            format!("{s:?}")
        };
        for file in files {
            let spec = read_scenario_spec(&file).expect("shipped scenario");
            let text = scenario_text(&spec).expect("text");
            let back = parse_scenario_spec(&text, &file)
                .unwrap_or_else(|e| panic!("{}: {e}\n{text}", file.display()));
            assert_eq!(
                without_spans(&back),
                without_spans(&spec),
                "{}",
                file.display()
            );
            assert_eq!(scenario_text(&back).expect("text"), text);
        }
    }
}
