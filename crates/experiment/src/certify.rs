//! The pre-flight certificate of a scenario's own controller: the paper's conditions on the
//! learning model along the reference (eq. 25's inverse solution), each with a verdict. They
//! are sufficient, not necessary: a failing one warns (or, with `--strict`, refuses the run).

use crate::plan::{Plan, Scenario};
use crate::reach::{ReferenceReach, reach_along};
use nalgebra::DMatrix;
use softilc_files::{CertificateSummary, ConditionSummary, TendonMargin, Verdict};

/// Below this, relative to the largest singular value at the same sample, `∂h M⁻¹ A P` has
/// lost rank (Assumption 1): a millionth is far below any gain the learning can use, far
/// above rounding.
const RANK_LOSS: f64 = 1e-6;

/// A stiffness eigenvalue at most this, relative to `K`'s largest entry, is not positive.
const NOT_POSITIVE: f64 = 1e-9;

fn condition(
    name: &str,
    source: &str,
    measure: &str,
    verdict: Verdict,
    worst: Option<(f64, f64)>,
    detail: String,
) -> ConditionSummary {
    ConditionSummary {
        name: name.into(),
        source: source.into(),
        measure: measure.into(),
        verdict,
        value: worst.map(|(v, _)| v),
        time: worst.map(|(_, t)| t),
        detail,
    }
}

/// A condition at one configuration (no time along the reference).
fn condition_at(
    (name, source, measure): (&str, &str, &str),
    verdict: Verdict,
    value: f64,
    detail: String,
) -> ConditionSummary {
    ConditionSummary {
        value: Some(value),
        ..condition(name, source, measure, verdict, None, detail)
    }
}

fn not_applicable(name: &str, source: &str, measure: &str, why: String) -> ConditionSummary {
    condition(name, source, measure, Verdict::NotApplicable, None, why)
}

/// The smallest (or, with `largest`, the largest) finite value of `values` and its time (the
/// first, on a tie).
fn extreme(values: &[Option<f64>], time: &[f64], largest: bool) -> Option<(f64, f64)> {
    let mut best: Option<(f64, f64)> = None;
    for (v, &t) in values.iter().zip(time) {
        let Some(v) = v.filter(|v| v.is_finite()) else {
            continue;
        };
        let better = best.is_none_or(|(b, _)| if largest { v > b } else { v < b });
        if better {
            best = Some((v, t));
        }
    }
    best
}

/// The certificate of controller 0 (the scenario's own) of `plan`.
pub fn certify(scenario: &Scenario, plan: &Plan) -> CertificateSummary {
    certify_with_reach(scenario, plan).0
}

/// [`certify`], and the out-of-reach analysis it makes on the way (eq. 25 along `q_d`, computed
/// once for both: a run needs it too).
pub fn certify_with_reach(
    scenario: &Scenario,
    plan: &Plan,
) -> (CertificateSummary, ReferenceReach) {
    let model = &plan.model;
    let law = &plan.controllers[0].law;
    let k_scale = model.model.stiffness().amax().max(1e-12);
    let mut conditions = Vec::new();

    let rest = ("stability at rest", "Prop. 1, eq. (6)", "λ_min ∂q(Kq + G)");
    conditions.push(match ilc::rest_stiffness(model) {
        Some((_, lambda)) => condition_at(
            rest,
            if lambda > NOT_POSITIVE * k_scale { Verdict::Holds } else { Verdict::Fails },
            lambda,
            if lambda > NOT_POSITIVE * k_scale {
                "the stiffness beats gravity at the arm's equilibrium with no input".into()
            } else {
                "gravity beats the stiffness at the equilibrium with no input: it is unstable, the arm falls away from it".into()
            },
        ),
        None => not_applicable(
            rest.0,
            rest.1,
            rest.2,
            "no equilibrium with no input near straight (Newton's method from q = 0 did not converge)".into(),
        ),
    });
    // q_d, eq. (25)'s inputs along it and where they are beyond the tendons, once.
    let desired = model.desired_configurations_from(&plan.reference, &plan.start);
    let path = desired.and_then(|desired| {
        // The true plant's ∂h M⁻¹ A P at q_d, where the plant has the model's coordinates.
        let plant = plant_gains(scenario, plan, &desired);
        let path = ilc::path_conditions(
            model,
            law,
            plan.inertia_bounds[0],
            &plan.reference,
            &desired,
            plant.as_ref().ok().map(Vec::as_slice),
        )?;
        let reach = reach_along(model, &plan.reference, &desired, &path.inputs);
        Ok((path, plant, reach))
    });
    let (path, plant, reach) = match path {
        Ok(found) => found,
        Err(e) => {
            let why = format!("eq. (25)'s inverse solution along the reference failed: {e}");
            for (name, source, measure) in [
                (
                    "stability along the reference",
                    "Prop. 2",
                    "λ_min ∂q(Kq + G)",
                ),
                ("relative degree 2", "Assumption 1", "σ_min ∂h M⁻¹ A P"),
                ("feasible input", "Assumption 2", "tension margin (N)"),
                ("contraction on the model", "eq. (27)", "σ̄"),
                ("contraction on the true plant", "eq. (27)", "σ̄"),
            ] {
                conditions.push(not_applicable(name, source, measure, why.clone()));
            }
            let reach = ReferenceReach {
                samples: plan.reference.len(),
                ..ReferenceReach::default()
            };
            let certificate = CertificateSummary {
                controller: plan.controllers[0].name.clone(),
                conditions,
                tendons: Vec::new(),
            };
            return (certificate, reach);
        }
    };
    let time = &path.time;

    let worst = extreme(&path.stiffness, time, false);
    let holds = worst.is_some_and(|(v, _)| v > NOT_POSITIVE * k_scale);
    conditions.push(condition(
        "stability along the reference",
        "Prop. 2",
        "λ_min ∂q(Kq + G)",
        if holds { Verdict::Holds } else { Verdict::Fails },
        worst,
        if holds {
            "the stiffness beats gravity at every q_d(t)".into()
        } else {
            "gravity beats the stiffness somewhere along q_d(t): the arm is unstable there without feedback".into()
        },
    ));

    let ratios: Vec<Option<f64>> = (path.input_gain.iter().zip(&path.input_gain_largest))
        .map(|(&low, &high)| Some(if high > 0.0 { low / high } else { 0.0 }))
        .collect();
    let worst_ratio = extreme(&ratios, time, false);
    let at = worst_ratio.and_then(|(_, t)| time.iter().position(|&s| s == t));
    let holds = worst_ratio.is_some_and(|(r, _)| r > RANK_LOSS);
    conditions.push(condition(
        "relative degree 2",
        "Assumption 1",
        "σ_min/σ_max ∂h M⁻¹ A P",
        if holds { Verdict::Holds } else { Verdict::Fails },
        worst_ratio,
        match (holds, at) {
            (true, Some(k)) => format!(
                "the input moves every output component's acceleration (σ_min {} there)",
                softilc_files::short_number(path.input_gain[k])
            ),
            _ => "some output component's acceleration does not depend on the input: no learning moves it".into(),
        },
    ));

    let (feasible, tendons) = feasibility(plan, &path.inputs, &reach);
    conditions.push(feasible);

    let sigma = extreme(&path.contraction, time, true);
    let w = law.acceleration_weight;
    let eq27 = (
        "contraction on the model",
        "eq. (27)",
        "σ̄ = sup ‖I − w Υ ∂h M⁻¹ A‖",
    );
    conditions.push(match sigma {
        None => not_applicable(
            eq27.0,
            eq27.1,
            eq27.2,
            "a trial-domain law: its step minimises the trial's linearised cost, it has no pointwise Υ for eq. (27)".into(),
        ),
        Some((s, t)) if w == 0.0 => condition(
            eq27.0,
            eq27.1,
            eq27.2,
            Verdict::NotApplicable,
            Some((s, t)),
            "the law has no acceleration term (w = 0): σ̄ = ‖I − 0‖ = 1 whatever Υ, so eq. (27) cannot hold; this law converges through its feedback terms, not eq. (27)".into(),
        ),
        Some((s, t)) => condition(
            eq27.0,
            eq27.1,
            eq27.2,
            if s < 1.0 { Verdict::Holds } else { Verdict::Fails },
            Some((s, t)),
            if s < 1.0 {
                format!("every update contracts the error on the model (w = {w})")
            } else {
                format!("Υ over-reaches somewhere along q_d (w = {w}): eq. (27) gives no guarantee")
            },
        ),
    });
    let plant_sigma = extreme(&path.plant_contraction, time, true);
    conditions.push(match (&plant, plant_sigma) {
        (Err(why), _) => not_applicable(
            "contraction on the true plant",
            "eq. (27)",
            "σ̄",
            why.clone(),
        ),
        (Ok(_), None) => not_applicable(
            "contraction on the true plant",
            "eq. (27)",
            "σ̄",
            "a trial-domain law: no pointwise Υ".into(),
        ),
        (Ok(_), Some((s, t))) if w == 0.0 => condition(
            "contraction on the true plant",
            "eq. (27)",
            "σ̄ = sup ‖I − w Υ ∂h M⁻¹ A‖",
            Verdict::NotApplicable,
            Some((s, t)),
            "no acceleration term (w = 0): σ̄ = 1 on any plant".into(),
        ),
        (Ok(_), Some((s, t))) => condition(
            "contraction on the true plant",
            "eq. (27)",
            "σ̄ = sup ‖I − w Υ ∂h M⁻¹ A‖",
            if s < 1.0 {
                Verdict::Holds
            } else {
                Verdict::Fails
            },
            Some((s, t)),
            "Υ from the model, the gain ∂h M⁻¹ A of the true plant at q_d".into(),
        ),
    });
    let certificate = CertificateSummary {
        controller: plan.controllers[0].name.clone(),
        conditions,
        tendons,
    };
    (certificate, reach)
}

/// The true plant's `∂h M⁻¹ A P` at each `q_d`, or why there is none to compare.
fn plant_gains(
    scenario: &Scenario,
    plan: &Plan,
    [qd, qdot_d, _]: &[Vec<nalgebra::DVector<f64>>; 3],
) -> Result<Vec<DMatrix<f64>>, String> {
    if scenario.plant_is_model() {
        return Err("the true plant is the model (no plant.scale, robot or payload)".into());
    }
    if plan.twin.view.is_some() {
        return Err("the true plant is another robot with its own coordinates: its σ̄ is measured on each trial".into());
    }
    let mut data = dynamics::Data::<f64>::new(&plan.twin.model);
    (qd.iter().zip(qdot_d))
        .map(|(q, qdot)| {
            plan.twin
                .input_gain_at(&mut data, (q.as_slice(), qdot.as_slice()), q.as_slice())
        })
        .collect()
}

/// Assumption 2: whether tensions within the bounds give the wrench eq. (25) asks for at
/// every sample (the out-of-reach analysis, `reach.rs`), and each tendon's margin to its bounds
/// over the tensions that give it (or come nearest).
fn feasibility(
    plan: &Plan,
    samples: &[ilc::ModelBasedSample],
    reach: &ReferenceReach,
) -> (ConditionSummary, Vec<TendonMargin>) {
    let name = (
        "feasible input",
        "Assumption 2",
        "share of samples beyond the tendons",
    );
    let model = &plan.model;
    let time = &plan.reference.time;
    let Some((low, high)) = model.tension_limits else {
        let largest = (samples.iter().zip(time))
            .map(|(s, &t)| (s.actuators.norm(), t))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let why = format!(
            "direct actuation has no bounds in the scenario (sup ‖u_d‖ = {} at {:.2} s)",
            softilc_files::short_number(largest.0),
            largest.1
        );
        return (not_applicable(name.0, name.1, name.2, why), Vec::new());
    };
    let m = samples.first().map_or(0, |s| s.actuators.len());
    let tendons: Vec<TendonMargin> = (0..m)
        .filter_map(|i| {
            (samples.iter().zip(time))
                .map(|(s, &t)| TendonMargin {
                    tendon: i,
                    margin: (s.actuators[i] - low).min(high - s.actuators[i]),
                    time: t,
                    tension: s.actuators[i],
                })
                .reduce(|a, b| if b.margin < a.margin { b } else { a })
        })
        .collect();
    let nearest = tendons.iter().min_by(|a, b| a.margin.total_cmp(&b.margin));
    let verdict = if reach.beyond == 0 {
        Verdict::Holds
    } else {
        Verdict::Fails
    };
    let detail = match (&reach.worst, nearest) {
        (Some(w), _) => format!(
            "{} of {} samples need a wrench no tensions in [{low}, {high}] N give, furthest at {:.2} s (needed {}, nearest {}): the reference is out of the tendons' reach there",
            reach.beyond,
            reach.samples,
            w.time,
            vector_text(&w.needed),
            vector_text(&w.delivered)
        ),
        (None, Some(t)) => format!(
            "tensions within [{low}, {high}] N give eq. (25)'s wrench at every sample; the nearest to a bound: tendon {} at {} N ({:.2} s)",
            t.tendon,
            softilc_files::short_number(t.tension),
            t.time
        ),
        (None, None) => "no tendon".into(),
    };
    let share = reach.beyond as f64 / reach.samples.max(1) as f64;
    let worst = reach.worst.as_ref().map(|w| (share, w.time));
    (
        condition(name.0, name.1, name.2, verdict, worst, detail),
        tendons,
    )
}

fn vector_text(v: &[f64; 3]) -> String {
    format!("[{}]", v.map(softilc_files::short_number).join(", "))
}
