//! Parameter sweeps: scenario files run over a grid of overrides (the cartesian product of
//! axes) or over named cases, each cell a normal run of the scenario's own controller in its
//! own folder, cells side by side on all cores (schema in `docs/scenarios.md`, "Sweeps").

use crate::figures::{HeatCell, HeatMap, heatmap_figure};
use crate::robot_file::{RobotFileError, read_ron};
use crate::run::{
    RunOptions, Summary, panic_message, run_scenario, write_atomically, write_json_atomically,
};
use crate::scenario::{Factor, GainValue, ScaleSpec, Scenario, ScenarioError, ScenarioSpec};
use anyhow::{Context, Result};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// A sweep file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Sweep")]
pub struct SweepSpec {
    /// Sweep name (the file is named after it).
    pub name: String,
    /// What the sweep asks, in a line.
    #[serde(default)]
    pub description: String,
    /// Scenario files, relative to the sweep file; every cell is run on each.
    pub scenarios: Vec<String>,
    /// Overrides applied to every cell before its own (e.g. a short `stop.max_iterations`).
    #[serde(default)]
    pub set: Overrides,
    /// A grid: every combination of the axes' values (exactly one of `axes` and `cases`).
    #[serde(default)]
    pub axes: Option<Vec<AxisSpec>>,
    /// Named cases, each a set of overrides (exactly one of `axes` and `cases`).
    #[serde(default)]
    pub cases: Option<Vec<CaseSpec>>,
    /// What the table leads with and the heat map shows (default `FinalRms`).
    #[serde(default)]
    pub measure: SweepMeasure,
}

/// One axis of a grid: a field and the values it takes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// A supported field (see [`SWEEP_FIELDS`]).
    pub field: String,
    /// Its values, at least one, distinct.
    pub values: Vec<SweepValue>,
}

/// A named case: the overrides it applies.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Case name (a plain folder name: it names `cells/SCENARIO/NAME/`).
    pub name: String,
    /// Field → value; `{}` runs the scenario as it is.
    #[serde(default)]
    pub set: Overrides,
    /// The scenarios (by name) the case applies to; default: all. The others show `n/a`
    /// (e.g. a tendon radius on a directly actuated robot).
    #[serde(default)]
    pub only: Option<Vec<String>>,
}

/// What a sweep's table leads with and its heat map shows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
pub enum SweepMeasure {
    /// The last iteration's RMS error.
    #[default]
    FinalRms,
    /// The first iteration `j` whose stop measure is below the tolerance.
    Iterations,
}

/// An override's value as written: a number, a list of numbers, or a name.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SweepValue {
    /// `2.5`.
    Number(f64),
    /// `[10.0, 10.0, 500.0]`.
    List(Vec<f64>),
    /// `"paper"`.
    Name(String),
}

impl<'de> Deserialize<'de> for SweepValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ValueVisitor;
        impl<'de> Visitor<'de> for ValueVisitor {
            type Value = SweepValue;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number, a list of numbers or a name (\"text\")")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<SweepValue, E> {
                Ok(SweepValue::Name(v.to_owned()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<SweepValue, A::Error> {
                let mut list = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    list.push(x);
                }
                Ok(SweepValue::List(list))
            }
        }
        deserializer.deserialize_any(ValueVisitor)
    }
}

impl SweepValue {
    /// The value in a folder or column name: `2.5`, `10,10,500`, `paper`.
    pub fn label(&self) -> String {
        match self {
            SweepValue::Number(x) => format!("{x}"),
            SweepValue::List(v) => v
                .iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(","),
            SweepValue::Name(n) => n.clone(),
        }
    }

    /// What the value is, for messages: `the number 2.5`, `the name "paper"`.
    fn describe(&self) -> String {
        match self {
            SweepValue::Number(x) => format!("the number {x}"),
            SweepValue::List(_) => format!("the list [{}]", self.label()),
            SweepValue::Name(n) => format!("the name {n:?}"),
        }
    }
}

/// Field → value pairs in the order written (a RON map, each field at most once).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides(pub Vec<(String, SweepValue)>);

impl<'de> Deserialize<'de> for Overrides {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MapVisitor;
        impl<'de> Visitor<'de> for MapVisitor {
            type Value = Overrides;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a map of field names to values, e.g. {\"controller.kp\": 20.0}")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Overrides, A::Error> {
                let mut pairs: Vec<(String, SweepValue)> = Vec::new();
                while let Some((field, value)) = map.next_entry::<String, SweepValue>()? {
                    if pairs.iter().any(|(f, _)| *f == field) {
                        return Err(de::Error::custom(format!("{field:?} is set twice")));
                    }
                    pairs.push((field, value));
                }
                Ok(Overrides(pairs))
            }
        }
        deserializer.deserialize_map(MapVisitor)
    }
}

impl Serialize for Overrides {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (field, value) in &self.0 {
            map.serialize_entry(field, value)?;
        }
        map.end()
    }
}

/// The fields a sweep may set and what each takes (the fixed table of [`apply_override`]).
pub const SWEEP_FIELDS: &[(&str, &str)] = &[
    (
        "controller.kp",
        "a number or a list of numbers (one per output component)",
    ),
    (
        "controller.kv",
        "a number or a list of numbers (one per output component)",
    ),
    (
        "controller.gain",
        "a gain as a scenario writes it, in quotes, e.g. \"NormOptimal(r: 1e-4)\"",
    ),
    ("controller.acceleration_weight", "a finite number"),
    ("controller.q_filter_hz", "a number > 0 (Hz), or \"off\""),
    ("controller.pretension", "a number >= 0 (N)"),
    ("stop.max_iterations", "a whole number >= 1"),
    ("stop.tolerance", "a number > 0"),
    (
        "plant.measurement_noise",
        "a number >= 0 or a list of numbers >= 0 (one per output component)",
    ),
    ("plant.actuator_noise", "a number >= 0"),
    (
        "plant.initial_error",
        "a list of numbers (one per coordinate)",
    ),
    ("plant.seed", "a whole number >= 0"),
    ("plant.scale.kappa", "a number > 0"),
    ("plant.scale.mass", "a number > 0"),
    ("plant.scale.damping", "a number > 0"),
    ("plant.scale.kappa_dl", "a number > 0"),
    ("plant.scale.tendon_radius", "a number > 0"),
    (
        "law",
        "the name of one of the scenario's variants, or \"ilc\" (its own controller)",
    ),
];

/// What `field` takes, from [`SWEEP_FIELDS`].
fn takes(field: &str) -> &'static str {
    SWEEP_FIELDS
        .iter()
        .find(|(f, _)| *f == field)
        .map_or("?", |(_, t)| t)
}

fn wrong_kind(field: &str, value: &SweepValue) -> String {
    format!("{field} takes {}, not {}", takes(field), value.describe())
}

/// A number that satisfies `ok`.
fn number(field: &str, value: &SweepValue, ok: impl Fn(f64) -> bool) -> Result<f64, String> {
    match value {
        SweepValue::Number(x) if x.is_finite() && ok(*x) => Ok(*x),
        SweepValue::Number(x) => Err(format!("{field} takes {}, got {x}", takes(field))),
        other => Err(wrong_kind(field, other)),
    }
}

/// A whole number `>= min` (exactly representable).
fn whole(field: &str, value: &SweepValue, min: f64) -> Result<f64, String> {
    number(field, value, |x| {
        x >= min && x.fract() == 0.0 && x <= 9_007_199_254_740_992.0
    })
}

/// A number or a list of numbers, each satisfying `ok`.
fn gain(field: &str, value: &SweepValue, ok: impl Fn(f64) -> bool) -> Result<GainValue, String> {
    let bad = |x: &f64| !(x.is_finite() && ok(*x));
    match value {
        SweepValue::Number(x) if bad(x) => Err(format!("{field} takes {}, got {x}", takes(field))),
        SweepValue::Number(x) => Ok(GainValue::Uniform(*x)),
        SweepValue::List(v) if v.is_empty() || v.iter().any(bad) => Err(format!(
            "{field} takes {}, got [{}]",
            takes(field),
            value.label()
        )),
        SweepValue::List(v) => Ok(GainValue::PerOutput(v.clone())),
        other => Err(wrong_kind(field, other)),
    }
}

/// Sets `field` of `spec` to `value`: one of the fixed [`SWEEP_FIELDS`]. The value is checked
/// against what the field takes (its kind and range); what depends on the robot (list lengths)
/// is checked when the scenario is built ([`Scenario::from_spec`]). `law` needs the scenario's
/// variants: apply it before clearing them. A scale factor creates `plant.scale` (every factor
/// 1) when the scenario has none.
pub fn apply_override(
    spec: &mut ScenarioSpec,
    field: &str,
    value: &SweepValue,
) -> Result<(), String> {
    let any = |_: f64| true;
    let non_negative = |x: f64| x >= 0.0;
    let positive = |x: f64| x > 0.0;
    match field {
        "controller.kp" => spec.controller.kp = gain(field, value, any)?,
        "controller.kv" => spec.controller.kv = gain(field, value, any)?,
        "controller.gain" => match value {
            SweepValue::Name(text) => {
                use ron::extensions::Extensions;
                spec.controller.gain = ron::Options::default()
                    .with_default_extension(
                        Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES,
                    )
                    .from_str(text)
                    .map_err(|e| format!("{field} {text:?}: {}", e.code))?;
            }
            other => return Err(wrong_kind(field, other)),
        },
        "controller.acceleration_weight" => {
            spec.controller.acceleration_weight = number(field, value, any)?
        }
        "controller.q_filter_hz" => {
            spec.controller.q_filter_hz = match value {
                SweepValue::Name(n) if n == "off" => None,
                other => Some(number(field, other, positive)?),
            }
        }
        "controller.pretension" => {
            spec.controller.pretension = Some(number(field, value, non_negative)?)
        }
        "stop.max_iterations" => spec.stop.max_iterations = whole(field, value, 1.0)? as usize,
        "stop.tolerance" => spec.stop.tolerance = number(field, value, positive)?,
        "plant.measurement_noise" => {
            spec.plant.measurement_noise = gain(field, value, non_negative)?
        }
        "plant.actuator_noise" => spec.plant.actuator_noise = number(field, value, non_negative)?,
        "plant.initial_error" => match value {
            SweepValue::List(v) if v.iter().all(|x| x.is_finite()) => {
                spec.plant.initial_error = v.clone()
            }
            SweepValue::List(_) => {
                return Err(format!(
                    "{field} takes {}, got [{}]",
                    takes(field),
                    value.label()
                ));
            }
            other => return Err(wrong_kind(field, other)),
        },
        "plant.seed" => spec.plant.seed = whole(field, value, 0.0)? as u64,
        "plant.scale.kappa"
        | "plant.scale.mass"
        | "plant.scale.damping"
        | "plant.scale.kappa_dl"
        | "plant.scale.tendon_radius" => {
            let factor = Factor(number(field, value, positive)?);
            let scale = spec.plant.scale.get_or_insert(ScaleSpec {
                kappa: Factor(1.0),
                mass: Factor(1.0),
                damping: Factor(1.0),
                kappa_dl: Factor(1.0),
                tendon_radius: Factor(1.0),
            });
            match field {
                "plant.scale.kappa" => scale.kappa = factor,
                "plant.scale.mass" => scale.mass = factor,
                "plant.scale.damping" => scale.damping = factor,
                "plant.scale.kappa_dl" => scale.kappa_dl = factor,
                _ => scale.tendon_radius = factor,
            }
        }
        "law" => match value {
            SweepValue::Name(name) => apply_law(spec, name)?,
            other => return Err(wrong_kind(field, other)),
        },
        _ => {
            let known: Vec<&str> = SWEEP_FIELDS.iter().map(|(f, _)| *f).collect();
            return Err(format!(
                "unknown field {field:?} (a sweep can set: {})",
                known.join(", ")
            ));
        }
    }
    Ok(())
}

/// The controller becomes variant `name`'s (its fields override the controller's).
fn apply_law(spec: &mut ScenarioSpec, name: &str) -> Result<(), String> {
    if name == "ilc" {
        return Ok(());
    }
    let Some(v) = spec.variants.iter().find(|v| v.name == name).cloned() else {
        let names: Vec<String> = std::iter::once("\"ilc\"".to_owned())
            .chain(spec.variants.iter().map(|v| format!("{:?}", v.name)))
            .collect();
        return Err(format!(
            "law: scenario {:?} has no variant {name:?} (its laws: {})",
            spec.name,
            names.join(", ")
        ));
    };
    let c = &mut spec.controller;
    if let Some(g) = v.gain {
        c.gain = g;
    }
    if let Some(kp) = v.kp {
        c.kp = kp;
    }
    if let Some(kv) = v.kv {
        c.kv = kv;
    }
    if let Some(w) = v.acceleration_weight {
        c.acceleration_weight = w;
    }
    if v.feedback_terms.is_some() {
        c.feedback_terms = v.feedback_terms;
    }
    if let Some(g) = v.initial_guess {
        c.initial_guess = g;
    }
    if v.inverse_damping.is_some() {
        c.inverse_damping = v.inverse_damping;
    }
    Ok(())
}

/// The cells' indices, the expected longest first, so that no long cell starts last and leaves
/// the other cores idle (results do not depend on the order). The estimate is the trial time
/// times the iteration budget, ×3 with noise: measured, noisy learned inputs make the integrator
/// take 3–7× more steps (`robustness.ron`'s noise cells against its nominal ones).
fn longest_first(cells: &[SweepCell]) -> Vec<usize> {
    let cost = |c: &SweepCell| {
        let spec = &c.scenario_run.spec;
        let noisy = spec.plant.actuator_noise > 0.0
            || (0..c
                .scenario_run
                .robot
                .output
                .dim(c.scenario_run.robot.model.chain()))
                .any(|i| spec.plant.measurement_noise.component(i) > 0.0);
        c.scenario_run.trajectory().duration()
            * spec.stop.max_iterations as f64
            * if noisy { 3.0 } else { 1.0 }
    };
    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_by(|&a, &b| cost(&cells[b]).total_cmp(&cost(&cells[a])));
    order
}

/// One run of a sweep: a scenario with a set of overrides.
#[derive(Debug, Clone)]
pub struct SweepCell {
    /// The scenario's name (`cells/SCENARIO/`).
    pub scenario: String,
    /// The cell's name (`cells/SCENARIO/NAME/`): the case's, or `kp=10_kv=0.5` on a grid.
    pub name: String,
    /// The overrides, as written.
    pub overrides: Overrides,
    /// On a grid, the index of each axis' value; for cases, the case's index.
    pub index: Vec<usize>,
    /// The scenario with the overrides applied, checked, its controller alone.
    pub scenario_run: Scenario,
}

impl SweepCell {
    /// The cell's folder, relative to the output folder.
    pub fn folder(&self) -> PathBuf {
        Path::new("cells").join(&self.scenario).join(&self.name)
    }
}

/// A loaded, checked sweep: every cell built before any runs.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The file as written.
    pub spec: SweepSpec,
    /// Where it was.
    pub path: PathBuf,
    /// The scenarios' names, in the file's order.
    pub scenarios: Vec<String>,
    /// Every cell: scenario by scenario, then grid combinations (last axis fastest) or cases.
    pub cells: Vec<SweepCell>,
}

/// Why a sweep could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Reading or parsing the sweep file failed (with line and column).
    #[error(transparent)]
    File(#[from] RobotFileError),
    /// The file is inconsistent.
    #[error("{path}: {message}")]
    Invalid {
        /// Sweep file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A scenario it names could not be read.
    #[error("{path}: scenario {scenario}: {source}")]
    Scenario {
        /// Sweep file.
        path: PathBuf,
        /// The scenario, as written.
        scenario: String,
        /// Cause.
        source: Box<ScenarioError>,
    },
    /// A cell's overrides do not apply, or give no valid scenario.
    #[error("{path}: cell {cell:?} of scenario {scenario} ({overrides}): {message}")]
    Cell {
        /// Sweep file.
        path: PathBuf,
        /// Scenario name.
        scenario: String,
        /// Cell name.
        cell: String,
        /// The cell's overrides, `field = value, …`.
        overrides: String,
        /// What is wrong.
        message: String,
    },
}

/// Whether `name` can name a folder on its own.
fn plain(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0'])
}

/// Reads a sweep file, loads its scenarios, and applies and checks every cell's overrides.
pub fn load_sweep(path: &Path) -> Result<Sweep, SweepError> {
    let spec: SweepSpec = read_ron(path)?;
    let invalid = |message: String| SweepError::Invalid {
        path: path.to_owned(),
        message,
    };
    if spec.scenarios.is_empty() {
        return Err(invalid(
            "scenarios must name at least one scenario file".into(),
        ));
    }
    // Each combination: (name, overrides, index).
    let combinations: Vec<(String, Overrides, Vec<usize>)> = match (&spec.axes, &spec.cases) {
        (Some(_), Some(_)) | (None, None) => {
            return Err(invalid(
                "give exactly one of axes (a grid) and cases (named cases)".into(),
            ));
        }
        (Some(axes), None) => grid(axes).map_err(invalid)?,
        (None, Some(cases)) => {
            if cases.is_empty() {
                return Err(invalid("cases is empty".into()));
            }
            let mut names: Vec<&str> = Vec::new();
            for c in cases {
                if !plain(&c.name) {
                    return Err(invalid(format!(
                        "case name {:?} must be a plain folder name (it names cells/SCENARIO/NAME/)",
                        c.name
                    )));
                }
                if names.contains(&c.name.as_str()) {
                    return Err(invalid(format!("case name {:?} is used twice", c.name)));
                }
                names.push(&c.name);
            }
            cases
                .iter()
                .enumerate()
                .map(|(i, c)| (c.name.clone(), c.set.clone(), vec![i]))
                .collect()
        }
    };
    let base = path.parent().unwrap_or(Path::new("."));
    let mut scenarios: Vec<(String, Scenario)> = Vec::new();
    for file in &spec.scenarios {
        let scenario = crate::scenario::load_scenario(&base.join(file)).map_err(|source| {
            SweepError::Scenario {
                path: path.to_owned(),
                scenario: file.clone(),
                source: Box::new(source),
            }
        })?;
        if let Some((other, _)) = scenarios
            .iter()
            .find(|(_, s)| s.spec.name == scenario.spec.name)
        {
            return Err(invalid(format!(
                "scenarios {other} and {file} are both named {:?} (it names cells/{}/)",
                scenario.spec.name, scenario.spec.name
            )));
        }
        if !plain(&scenario.spec.name) {
            return Err(invalid(format!(
                "scenario {file}: its name {:?} is no plain folder name",
                scenario.spec.name
            )));
        }
        scenarios.push((file.clone(), scenario));
    }
    let applies = |index: &[usize], scenario: &str| match (&spec.cases, index) {
        (Some(cases), [k]) => cases[*k]
            .only
            .as_ref()
            .is_none_or(|names| names.iter().any(|n| n == scenario)),
        _ => true,
    };
    for case in spec.cases.iter().flatten() {
        if let Some(name) = case
            .only
            .iter()
            .flatten()
            .find(|n| !scenarios.iter().any(|(_, s)| &s.spec.name == *n))
        {
            return Err(invalid(format!(
                "case {:?}: only names {name:?}, which is none of the sweep's scenarios",
                case.name
            )));
        }
    }
    let mut cells = Vec::new();
    for (_, scenario) in &scenarios {
        for (name, overrides, index) in &combinations {
            if !applies(index, &scenario.spec.name) {
                continue;
            }
            let cell_error = |message: String| SweepError::Cell {
                path: path.to_owned(),
                scenario: scenario.spec.name.clone(),
                cell: name.clone(),
                overrides: describe_overrides(overrides),
                message,
            };
            let spec = cell_spec(&scenario.spec, &spec.set, overrides).map_err(&cell_error)?;
            // `from_spec` checks the scenario, its twin included.
            let built =
                Scenario::from_spec(spec, &scenario.path).map_err(|e| cell_error(e.to_string()))?;
            cells.push(SweepCell {
                scenario: scenario.spec.name.clone(),
                name: name.clone(),
                overrides: overrides.clone(),
                index: index.clone(),
                scenario_run: built,
            });
        }
    }
    Ok(Sweep {
        path: path.to_owned(),
        scenarios: scenarios.into_iter().map(|(_, s)| s.spec.name).collect(),
        spec,
        cells,
    })
}

fn describe_overrides(overrides: &Overrides) -> String {
    if overrides.0.is_empty() {
        return "no overrides".into();
    }
    overrides
        .0
        .iter()
        .map(|(f, v)| format!("{f} = {}", v.label()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The scenario of one cell: the sweep's `set` and then the cell's overrides (a field in both
/// takes the cell's value), `law` first (the other fields then override the variant's); then
/// only the controller is left (no variants, baseline or speed series).
fn cell_spec(
    base: &ScenarioSpec,
    common: &Overrides,
    overrides: &Overrides,
) -> Result<ScenarioSpec, String> {
    let mut merged = common.0.clone();
    for (field, value) in &overrides.0 {
        match merged.iter_mut().find(|(f, _)| f == field) {
            Some(entry) => entry.1 = value.clone(),
            None => merged.push((field.clone(), value.clone())),
        }
    }
    let mut spec = base.clone();
    let (law, rest): (Vec<_>, Vec<_>) = merged.iter().partition(|(f, _)| f == "law");
    for (field, value) in law.into_iter().chain(rest) {
        apply_override(&mut spec, field, value)?;
    }
    spec.variants.clear();
    spec.baseline = None;
    spec.speed_series.clear();
    Ok(spec)
}

/// The cartesian product of the axes (last axis fastest), named `kp=10_kv=0.5`.
fn grid(axes: &[AxisSpec]) -> Result<Vec<(String, Overrides, Vec<usize>)>, String> {
    if axes.is_empty() {
        return Err("axes is empty".into());
    }
    let short = |f: &str| f.rsplit('.').next().unwrap_or(f).to_owned();
    let mut labels = Vec::new();
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.field == a.field) {
            return Err(format!("axis {:?} is given twice", a.field));
        }
        if a.values.is_empty() {
            return Err(format!("axis {:?} has no values", a.field));
        }
        let values: Vec<String> = a.values.iter().map(SweepValue::label).collect();
        if let Some((j, v)) = values
            .iter()
            .enumerate()
            .find(|(j, v)| values[..*j].contains(v))
        {
            return Err(format!(
                "axis {:?} lists {v} twice (value {})",
                a.field,
                j + 1
            ));
        }
        // The short name (`kp`) unless two axes share it.
        let ambiguous = axes
            .iter()
            .filter(|b| short(&b.field) == short(&a.field))
            .count()
            > 1;
        labels.push(if ambiguous {
            a.field.clone()
        } else {
            short(&a.field)
        });
    }
    let mut out = Vec::new();
    let mut index = vec![0; axes.len()];
    loop {
        let name = axes
            .iter()
            .zip(&index)
            .zip(&labels)
            .map(|((a, &i), l)| format!("{l}={}", a.values[i].label()))
            .collect::<Vec<_>>()
            .join("_");
        if !plain(&name) {
            return Err(format!(
                "cell {name:?} is no plain folder name (a value has / or \\)"
            ));
        }
        let overrides = Overrides(
            axes.iter()
                .zip(&index)
                .map(|(a, &i)| (a.field.clone(), a.values[i].clone()))
                .collect(),
        );
        out.push((name, overrides, index.clone()));
        // Next combination, last axis fastest.
        let mut k = axes.len();
        loop {
            if k == 0 {
                return Ok(out);
            }
            k -= 1;
            index[k] += 1;
            if index[k] < axes[k].values.len() {
                break;
            }
            index[k] = 0;
        }
    }
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Cells run at once (at least 1).
    pub jobs: usize,
    /// No line per finished cell.
    pub quiet: bool,
}

impl SweepOptions {
    /// Into `out`, one cell per core.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            quiet: false,
        }
    }
}

/// One cell in a sweep's `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CellSummary {
    /// Scenario name.
    pub scenario: String,
    /// Cell name.
    pub cell: String,
    /// Its run's folder, relative to the sweep's output folder.
    pub folder: String,
    /// Field → value.
    pub overrides: Overrides,
    /// Whether the run has ended (false while pending or running).
    pub done: bool,
    /// Whether the stopping tolerance was met.
    pub converged: bool,
    /// Trials run.
    pub iterations: usize,
    /// The first `j` whose stop measure (RMS or final error) is below the tolerance.
    pub iterations_to_tolerance: Option<usize>,
    /// The last trial's RMS error.
    pub final_rms: Option<f64>,
    /// The last trial's final-time error.
    pub final_error: Option<f64>,
    /// Why the run stopped early (diverged, a trial failed) or failed.
    pub error: Option<String>,
    /// The cell's wall time (s).
    pub seconds: Option<f64>,
}

/// One axis in a sweep's `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct AxisSummary {
    /// The field.
    pub field: String,
    /// Its values.
    pub values: Vec<SweepValue>,
}

/// A sweep's `summary.json`, rewritten as each cell ends.
#[derive(Debug, Clone, Serialize)]
pub struct SweepSummary {
    /// Sweep name.
    pub sweep: String,
    /// Its description.
    pub description: String,
    /// The sweep file.
    pub file: String,
    /// What the table and heat map show.
    pub measure: SweepMeasure,
    /// The overrides of every cell.
    pub set: Overrides,
    /// The grid's axes (empty for cases).
    pub axes: Vec<AxisSummary>,
    /// The cases' names (empty for a grid).
    pub cases: Vec<String>,
    /// The scenarios' names.
    pub scenarios: Vec<String>,
    /// Every cell, in the sweep's order (not the order they finish).
    pub cells: Vec<CellSummary>,
    /// True once every cell has ended (false while running, or after an I/O failure).
    pub complete: bool,
    /// Cells run at once.
    pub jobs: usize,
    /// Wall time so far (s).
    pub wall_time: f64,
}

/// The figures of a finished run.
fn record(cell: &mut CellSummary, summary: &Summary, scenario: &Scenario) {
    let stop = scenario.stop_rule();
    let measure = |r: &crate::run::IterationSummary| match stop.measure {
        ilc::StopMeasure::Rms => r.rms,
        ilc::StopMeasure::FinalError => r.final_error,
    };
    cell.converged = summary.converged;
    cell.iterations = summary.iterations;
    cell.iterations_to_tolerance = summary
        .per_iteration
        .iter()
        .find(|r| measure(r) < stop.tolerance)
        .map(|r| r.iteration);
    cell.final_rms = summary.per_iteration.last().map(|r| r.rms);
    cell.final_error = summary.per_iteration.last().map(|r| r.final_error);
    cell.error = summary.runs.first().and_then(|r| r.error.clone());
}

/// Whether an error came from the file system (which aborts the sweep).
fn is_io(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<std::io::Error>())
}

fn save(out: &Path, summary: &SweepSummary) -> Result<()> {
    write_json_atomically(&out.join("summary.json"), summary)
}

/// Runs every cell of `sweep` (`options.jobs` at a time, each a normal quiet run of its
/// scenario's controller into `options.out/cells/SCENARIO/CELL/`), rewriting
/// `options.out/summary.json` as each ends, then writes `table.md` and, for a two-axis grid,
/// `heatmap-SCENARIO.{png,svg}`. A cell that fails (diverged, a trial failed, a panic) is
/// recorded and the sweep goes on; a file-system error stops it (the summary says
/// `complete: false`).
pub fn run_sweep(sweep: &Sweep, options: &SweepOptions) -> Result<SweepSummary> {
    let out = &options.out;
    let start = Instant::now();
    let cells_dir = out.join("cells");
    std::fs::create_dir_all(&cells_dir)
        .with_context(|| format!("creating {}", cells_dir.display()))?;
    let jobs = options.jobs.clamp(1, sweep.cells.len().max(1));
    let summary = SweepSummary {
        sweep: sweep.spec.name.clone(),
        description: sweep.spec.description.clone(),
        file: sweep.path.display().to_string(),
        measure: sweep.spec.measure,
        set: sweep.spec.set.clone(),
        axes: sweep
            .spec
            .axes
            .iter()
            .flatten()
            .map(|a| AxisSummary {
                field: a.field.clone(),
                values: a.values.clone(),
            })
            .collect(),
        cases: sweep
            .spec
            .cases
            .iter()
            .flatten()
            .map(|c| c.name.clone())
            .collect(),
        scenarios: sweep.scenarios.clone(),
        cells: sweep
            .cells
            .iter()
            .map(|c| CellSummary {
                scenario: c.scenario.clone(),
                cell: c.name.clone(),
                folder: c.folder().display().to_string(),
                overrides: c.overrides.clone(),
                done: false,
                converged: false,
                iterations: 0,
                iterations_to_tolerance: None,
                final_rms: None,
                final_error: None,
                error: None,
                seconds: None,
            })
            .collect(),
        complete: false,
        jobs,
        wall_time: 0.0,
    };
    save(out, &summary)?;
    let state = Mutex::new(summary);
    let lock = || {
        state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    };
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let fail = |e: anyhow::Error| {
        stop.store(true, Ordering::SeqCst);
        let mut f = failure
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if f.is_none() {
            *f = Some(e);
        }
    };
    let total = sweep.cells.len();
    let order = longest_first(&sweep.cells);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                while !stop.load(Ordering::SeqCst) {
                    let Some(&i) = order.get(next.fetch_add(1, Ordering::SeqCst)) else {
                        break;
                    };
                    let cell = &sweep.cells[i];
                    let began = Instant::now();
                    let run_options = RunOptions::simulated(out.join(cell.folder()), true);
                    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_scenario(&cell.scenario_run, &run_options)
                    }));
                    let mut s = lock();
                    let entry = &mut s.cells[i];
                    entry.done = true;
                    entry.seconds = Some(began.elapsed().as_secs_f64());
                    match run {
                        Ok(Ok(summary)) => record(entry, &summary, &cell.scenario_run),
                        Ok(Err(e)) => {
                            entry.error = Some(format!("run failed: {e:#}"));
                            if is_io(&e) {
                                fail(e.context(format!("cell {}", cell.folder().display())));
                            }
                        }
                        Err(panic) => {
                            entry.error =
                                Some(format!("the run panicked: {}", panic_message(&*panic)));
                        }
                    }
                    let done = finished.fetch_add(1, Ordering::SeqCst) + 1;
                    let line = format!(
                        "[{done:>w$}/{total}] {} {}: {} ({:.1} s)",
                        entry.scenario,
                        entry.cell,
                        cell_text(entry),
                        entry.seconds.unwrap_or(0.0),
                        w = total.to_string().len()
                    );
                    s.wall_time = start.elapsed().as_secs_f64();
                    if let Err(e) = save(out, &s) {
                        fail(e);
                    }
                    drop(s);
                    if !options.quiet {
                        eprintln!("{line}");
                    }
                }
            });
        }
    });
    let mut summary = state
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    summary.wall_time = start.elapsed().as_secs_f64();
    if let Some(e) = failure
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
    {
        // The summary says what finished; it may itself be what could not be written.
        let _ = save(out, &summary);
        return Err(e.context(format!("sweep {}", sweep.path.display())));
    }
    summary.complete = true;
    save(out, &summary)?;
    let table = out.join("table.md");
    write_atomically(&table, table_md(sweep, &summary).as_bytes())?;
    if let Some([rows, columns]) = sweep.spec.axes.as_deref() {
        for scenario in &sweep.scenarios {
            let stem = out.join(format!("heatmap-{scenario}"));
            // A figure that cannot be drawn is a warning: the numbers are on disk.
            if let Err(e) = draw_heatmap(&stem, sweep, &summary, scenario, rows, columns) {
                eprintln!("{} warning: {e:#}", sweep.spec.name);
            }
        }
    }
    Ok(summary)
}

/// A number in a table or heat map: four significant digits, scientific when tiny or huge.
fn short_number(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{x:.2e}")
    } else {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    }
}

/// A cell's outcome in a line: `✓ j=3, RMS 0.004123` (converged, `j` the first iteration
/// below the tolerance), `✗ RMS 0.02 after 10` (not converged in 10 iterations), `✗ (iteration
/// 3: …)` (stopped: its error, shortened).
pub fn cell_text(cell: &CellSummary) -> String {
    if !cell.done {
        return "not run".into();
    }
    let rms = cell.final_rms.map_or("—".to_owned(), short_number);
    match (&cell.error, cell.converged, cell.iterations_to_tolerance) {
        (Some(e), _, _) => {
            let mut text: String = e.chars().take(60).collect();
            if e.chars().count() > 60 {
                text.push('…');
            }
            format!("✗ ({text})")
        }
        (None, true, Some(j)) => format!("✓ j={j}, RMS {rms}"),
        (None, _, _) => format!("✗ RMS {rms} after {}", cell.iterations),
    }
}

/// Markdown table text: no `|` or line breaks.
fn escape(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// `table.md`: rows scenarios and columns cases; for a two-axis grid one table per scenario,
/// rows the first axis' values and columns the second's; else one row per cell.
fn table_md(sweep: &Sweep, summary: &SweepSummary) -> String {
    let mut md = format!("# Sweep {}\n\n", sweep.spec.name);
    if !sweep.spec.description.is_empty() {
        md.push_str(&format!("{}\n\n", sweep.spec.description));
    }
    md.push_str(&format!(
        "From `{}`. Each cell: `✓ j=N, RMS x`: converged, N the first iteration below the \
         tolerance, x the final RMS; `✗ RMS x after N`: not converged in N iterations; `✗ (…)`: \
         stopped (diverged, a trial failed; the whole error is in `summary.json`). Measure: {:?}. \
         Each run is in `cells/SCENARIO/CELL/`.\n\n",
        sweep.path.display(),
        sweep.spec.measure
    ));
    let find = |scenario: &str, index: &[usize]| {
        sweep
            .cells
            .iter()
            .position(|c| c.scenario == scenario && c.index == index)
            .map_or_else(|| "n/a".to_owned(), |i| cell_text(&summary.cells[i]))
    };
    let row = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
    let rule = |n: usize| format!("|{}\n", "---|".repeat(n));
    match (sweep.spec.axes.as_deref(), sweep.spec.cases.as_deref()) {
        (Some([a, b]), _) => {
            for scenario in &sweep.scenarios {
                md.push_str(&format!(
                    "## {scenario}\n\nRows: `{}`; columns: `{}`.\n\n",
                    a.field, b.field
                ));
                let mut head = vec![format!("{} ↓ {} →", escape(&a.field), escape(&b.field))];
                head.extend(b.values.iter().map(|v| escape(&v.label())));
                md.push_str(&row(head));
                md.push_str(&rule(b.values.len() + 1));
                for (i, va) in a.values.iter().enumerate() {
                    let mut cells = vec![escape(&va.label())];
                    cells.extend((0..b.values.len()).map(|j| escape(&find(scenario, &[i, j]))));
                    md.push_str(&row(cells));
                }
                md.push('\n');
            }
        }
        (Some(axes), _) => {
            for scenario in &sweep.scenarios {
                md.push_str(&format!("## {scenario}\n\n"));
                let mut head: Vec<String> = axes.iter().map(|a| escape(&a.field)).collect();
                head.push("result".into());
                md.push_str(&row(head));
                md.push_str(&rule(axes.len() + 1));
                for (c, s) in sweep.cells.iter().zip(&summary.cells) {
                    if c.scenario != *scenario {
                        continue;
                    }
                    let mut cells: Vec<String> = c
                        .overrides
                        .0
                        .iter()
                        .map(|(_, v)| escape(&v.label()))
                        .collect();
                    cells.push(escape(&cell_text(s)));
                    md.push_str(&row(cells));
                }
                md.push('\n');
            }
        }
        (None, cases) => {
            let cases = cases.unwrap_or_default();
            let mut head = vec!["scenario".to_owned()];
            head.extend(cases.iter().map(|c| escape(&c.name)));
            md.push_str(&row(head));
            md.push_str(&rule(cases.len() + 1));
            for scenario in &sweep.scenarios {
                let mut cells = vec![escape(scenario)];
                cells.extend((0..cases.len()).map(|k| escape(&find(scenario, &[k]))));
                md.push_str(&row(cells));
            }
            md.push('\n');
            md.push_str("Cases:\n\n");
            for c in cases {
                md.push_str(&format!(
                    "- {}: {}\n",
                    escape(&c.name),
                    describe_overrides(&c.set)
                ));
            }
        }
    }
    md
}

/// `heatmap-SCENARIO.{png,svg}` of a two-axis grid: rows the first axis (first value at the
/// bottom), columns the second.
fn draw_heatmap(
    stem: &Path,
    sweep: &Sweep,
    summary: &SweepSummary,
    scenario: &str,
    rows: &AxisSpec,
    columns: &AxisSpec,
) -> Result<()> {
    let iterations = sweep.spec.measure == SweepMeasure::Iterations;
    let cells: Vec<Vec<HeatCell>> = (0..rows.values.len())
        .map(|i| {
            (0..columns.values.len())
                .map(|j| {
                    let found = sweep
                        .cells
                        .iter()
                        .position(|c| c.scenario == scenario && c.index == [i, j])
                        .map(|k| &summary.cells[k]);
                    match found {
                        None => HeatCell::Mark("?".into()),
                        Some(c) if c.error.is_some() || !c.done => HeatCell::Mark("✗".into()),
                        Some(c) if iterations => match c.iterations_to_tolerance {
                            Some(j) => HeatCell::Value {
                                value: j as f64,
                                label: format!("j = {j}"),
                            },
                            None => HeatCell::Mark("—".into()),
                        },
                        // ✓: the run met its tolerance.
                        Some(c) => match c.final_rms {
                            Some(rms) => HeatCell::Value {
                                value: rms,
                                label: if c.converged {
                                    format!("✓ {}", short_number(rms))
                                } else {
                                    short_number(rms)
                                },
                            },
                            None => HeatCell::Mark("✗".into()),
                        },
                    }
                })
                .collect()
        })
        .collect();
    let labels = |a: &AxisSpec| a.values.iter().map(SweepValue::label).collect::<Vec<_>>();
    let (row_labels, column_labels) = (labels(rows), labels(columns));
    let title = format!(
        "{}: {scenario}, {}",
        sweep.spec.name,
        if iterations {
            "iterations to tolerance"
        } else {
            "final RMS error"
        }
    );
    // The marks that occur, with what they mean.
    let marks: Vec<(&str, &str)> = [
        ("✗", "stopped (error)"),
        ("—", "tolerance not met"),
        ("?", "no result"),
    ]
    .into_iter()
    .filter(|(m, _)| {
        cells
            .iter()
            .flatten()
            .any(|c| *c == HeatCell::Mark((*m).to_owned()))
    })
    .collect();
    heatmap_figure(
        stem,
        &HeatMap {
            title: &title,
            row_label: &rows.field,
            rows: &row_labels,
            column_label: &columns.field,
            columns: &column_labels,
            cells: &cells,
            scale_label: if iterations {
                "first j below tolerance"
            } else {
                "final RMS"
            },
            log_scale: !iterations,
            marks: &marks,
        },
    )
}
