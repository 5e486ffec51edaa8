//! Parameter sweeps: scenario files run over a grid of overrides (the cartesian product of
//! axes) or over named cases, each cell a normal run of the scenario's own controller in its
//! own folder, cells side by side on all cores (schema in `docs/scenarios.md`, "Sweeps").

pub use crate::field_map::FieldMap;
use crate::samples::SamplesSpec;
use crate::scenario::{Factor, GainValue, ScaleSpec, ScenarioSpec};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;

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
    /// A grid: every combination of the axes' values (exactly one of `axes`, `cases` and
    /// `samples`).
    #[serde(default)]
    pub axes: Option<Vec<AxisSpec>>,
    /// Named cases, each a set of overrides.
    #[serde(default)]
    pub cases: Option<Vec<CaseSpec>>,
    /// A Monte Carlo sweep: `n` samples of fields drawn from distributions.
    #[serde(default)]
    pub samples: Option<SamplesSpec>,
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

/// Field → value, as a sweep sets them.
pub type Overrides = FieldMap<SweepValue>;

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
    ("stop.min_iterations", "a whole number >= 0"),
    (
        "stop.tolerance",
        "a number > 0, or a list of numbers > 0 (one per output component)",
    ),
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

/// Fields whose value is a name or a list, never a drawn number.
const NOT_DRAWN: &[&str] = &["law", "controller.gain", "plant.initial_error"];

/// A Monte Carlo sweep's samples: their count and distributions ([`SamplesSpec::check`]), and
/// each field one a sweep can set to a number.
pub fn check_samples(samples: &SamplesSpec) -> Result<(), String> {
    for (field, _) in &samples.draw.0 {
        if !SWEEP_FIELDS.iter().any(|(f, _)| f == field) {
            let known: Vec<&str> = SWEEP_FIELDS.iter().map(|(f, _)| *f).collect();
            return Err(format!(
                "samples.draw: unknown field {field:?} (a sweep can set: {})",
                known.join(", ")
            ));
        }
        if NOT_DRAWN.contains(&field.as_str()) {
            return Err(format!(
                "samples.draw: {field} takes no single number, so it cannot be drawn"
            ));
        }
    }
    samples.check()
}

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
                spec.controller.gain = Some(
                    ron::Options::default()
                        .with_default_extension(
                            Extensions::IMPLICIT_SOME | Extensions::UNWRAP_VARIANT_NEWTYPES,
                        )
                        .from_str(text)
                        .map_err(|e| format!("{field} {text:?}: {}", e.code))?,
                );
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
        "stop.min_iterations" => spec.stop.min_iterations = whole(field, value, 0.0)? as usize,
        "stop.tolerance" => spec.stop.tolerance = gain(field, value, positive)?,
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
    // The file no longer holds the value: an error about it must not point there.
    if field != "law" {
        spec.spans.forget(field);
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
    let mut changed = Vec::new();
    if let Some(g) = v.gain {
        c.gain = Some(g);
        changed.push("gain");
    }
    if let Some(kp) = v.kp {
        c.kp = kp;
        changed.push("kp");
    }
    if let Some(kv) = v.kv {
        c.kv = kv;
        changed.push("kv");
    }
    if let Some(w) = v.acceleration_weight {
        c.acceleration_weight = w;
        changed.push("acceleration_weight");
    }
    if v.feedback_terms.is_some() {
        c.feedback_terms = v.feedback_terms;
        changed.push("feedback_terms");
    }
    if let Some(g) = v.initial_guess {
        c.initial_guess = g;
        changed.push("initial_guess");
    }
    if v.inverse_damping.is_some() {
        c.inverse_damping = v.inverse_damping;
        changed.push("inverse_damping");
    }
    for field in changed {
        spec.spans.forget(&format!("controller.{field}"));
    }
    Ok(())
}

/// Whether `name` can name a folder on its own (and a line of a file list: no control
/// characters, line breaks among them).
pub fn plain(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains(['/', '\\'])
        && !name.chars().any(char::is_control)
}

/// `field = value, …`, or `no overrides`.
pub fn describe_overrides(overrides: &Overrides) -> String {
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
pub fn cell_spec(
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
    for field in ["variants", "baseline", "speed_series"] {
        spec.spans.forget(field);
    }
    Ok(spec)
}

/// The cartesian product of the axes (last axis fastest), named `kp=10_kv=0.5`: each
/// combination's name, overrides and index of each axis' value.
pub fn grid(axes: &[AxisSpec]) -> Result<Vec<(String, Overrides, Vec<usize>)>, String> {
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
        let overrides = FieldMap(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::parse_scenario_spec;
    use std::path::Path;

    #[test]
    fn an_override_forgets_where_the_file_had_the_field() {
        let text = "Scenario(\n  name: \"s\",\n  robot: \"r.ron\",\n  plant: (scale: (kappa: 0.5), seed: 2),\n  reference: Constant(from: [0.0], value: [1.0], duration: 1.0),\n  controller: (kp: 1.0, kv: 0.5),\n  variants: [(name: \"v\", kv: 2.0)],\n)";
        let mut spec = parse_scenario_spec(text, Path::new("s.ron")).expect("parses");
        for field in [
            "controller.kp",
            "controller.kv",
            "plant.scale",
            "plant.seed",
        ] {
            assert!(spec.spans.get(field).is_some(), "{field}");
        }
        apply_override(&mut spec, "plant.scale.mass", &SweepValue::Number(2.0)).expect("mass");
        apply_override(&mut spec, "law", &SweepValue::Name("v".into())).expect("law");
        assert!(
            spec.spans.get("plant.scale").is_none(),
            "holds the changed factor"
        );
        assert!(spec.spans.get("plant.scale.kappa").is_some(), "unchanged");
        assert!(
            spec.spans.get("controller.kv").is_none(),
            "the variant's kv"
        );
        assert!(spec.spans.get("controller.kp").is_some(), "unchanged");
        // A failed override changes nothing, its span included.
        assert!(apply_override(&mut spec, "plant.seed", &SweepValue::Number(-1.0)).is_err());
        assert!(spec.spans.get("plant.seed").is_some());
        let cell = cell_spec(&spec, &Overrides::default(), &Overrides::default()).expect("cell");
        assert!(cell.spans.get("variants[0].kv").is_none());
    }
}
