//! The pre-flight certificate of a scenario's own controller and of each variant: the paper's
//! conditions on the learning model along the reference (eq. 25's inverse solution), each with
//! a verdict. They are sufficient, not necessary: a failing one warns (or, with `--strict`,
//! refuses the run, as does one that could not be evaluated; the own controller's only).

use crate::plan::{Plan, Scenario};
use crate::reach::{ReferenceReach, reach_along};
use nalgebra::{DMatrix, DVector};
use softilc_files::{CertificateSummary, ConditionSummary, TendonMargin, Verdict, short_number};

/// Below this, relative to the largest singular value at the same sample, `∂h M⁻¹ A P` has
/// lost rank (Assumption 1): a millionth is far below any gain the learning can use, far
/// above rounding. (The ratio depends on the output's units; the shipped ones are rad and m.)
const RANK_LOSS: f64 = 1e-6;

/// A stiffness eigenvalue at most this, relative to `K`'s largest entry, is not positive.
const NOT_POSITIVE: f64 = 1e-9;

/// Each condition: its name, where the paper states it, and what is measured.
type Named = (&'static str, &'static str, &'static str);
const REST: Named = ("stability at rest", "Prop. 1, eq. (6)", "λ_min ∂q(Kq + G)");
const ALONG: Named = (
    "stability along the reference",
    "Prop. 2",
    "λ_min ∂q(Kq + G)",
);
const RANK: Named = (
    "relative degree 2",
    "Assumption 1",
    "σ_min/σ_max ∂h M⁻¹ A P",
);
const FEASIBLE: Named = (
    "feasible input",
    "Assumption 2",
    "share of samples beyond the tendons",
);
const ON_MODEL: Named = (
    "contraction on the model",
    "eq. (27)",
    "σ̄ = sup ‖I − w Υ ∂h M⁻¹ A P‖",
);
const ON_PLANT: Named = (
    "contraction on the true plant",
    "eq. (27)",
    "σ̄ = sup ‖I − w Υ ∂h M⁻¹ A P‖",
);

fn condition(
    (name, source, measure): Named,
    verdict: Verdict,
    worst: Option<(f64, Option<f64>)>,
    detail: String,
) -> ConditionSummary {
    ConditionSummary {
        name: name.into(),
        source: source.into(),
        measure: measure.into(),
        verdict,
        value: worst.map(|(v, _)| v),
        time: worst.and_then(|(_, t)| t),
        detail,
    }
}

fn without_value(named: Named, verdict: Verdict, why: String) -> ConditionSummary {
    condition(named, verdict, None, why)
}

/// The smallest (or, with `largest`, the largest) value of `values` with its sample (the
/// first, on a tie), and how many evaluated values were not finite.
fn extreme(values: &[Option<f64>], largest: bool) -> (Option<(f64, usize)>, usize) {
    let mut best: Option<(f64, usize)> = None;
    let mut not_finite = 0;
    for (k, v) in values.iter().enumerate() {
        let Some(v) = *v else {
            continue;
        };
        if !v.is_finite() {
            not_finite += 1;
            continue;
        }
        if best.is_none_or(|(b, _)| if largest { v > b } else { v < b }) {
            best = Some((v, k));
        }
    }
    (best, not_finite)
}

/// A condition's worst value and its time: sample `k` of `time`.
fn at(time: &[f64], (v, k): (f64, usize)) -> Option<(f64, Option<f64>)> {
    Some((v, time.get(k).copied()))
}

/// The certificate of controller 0 (the scenario's own) of `plan`.
pub fn certify(scenario: &Scenario, plan: &Plan) -> CertificateSummary {
    certify_controllers(scenario, plan, 0..1).0.remove(0)
}

/// The certificate of every variant of `plan` (controllers 1…), each for its own law: only
/// eq. (27) depends on the law, and the scenario's own certificate is [`certify`]'s.
pub fn certify_variants(scenario: &Scenario, plan: &Plan) -> Vec<CertificateSummary> {
    certify_controllers(scenario, plan, 1..plan.controllers.len()).0
}

/// The certificates of every controller of `plan`, its own first, and the out-of-reach
/// analysis (eq. 25 along `q_d`: a run needs it too): the model evaluated once along the path
/// for all of them.
pub fn certify_all(scenario: &Scenario, plan: &Plan) -> (Vec<CertificateSummary>, ReferenceReach) {
    certify_controllers(scenario, plan, 0..plan.controllers.len())
}

/// The certificates of controllers `indices` of `plan` (each its law and inertia bound), and
/// the out-of-reach analysis. Everything but eq. (27) is the law's own only in name: computed
/// once and given to each.
fn certify_controllers(
    scenario: &Scenario,
    plan: &Plan,
    indices: std::ops::Range<usize>,
) -> (Vec<CertificateSummary>, ReferenceReach) {
    let model = &plan.model;
    let laws: Vec<(&ilc::LearningLaw, f64)> = (indices.clone())
        .map(|i| (&plan.controllers[i].law, plan.inertia_bounds[i]))
        .collect();
    let names: Vec<String> = (indices.clone())
        .map(|i| plan.controllers[i].name.clone())
        .collect();
    let k_scale = model.model.stiffness().amax().max(1e-12);
    let mut shared = Vec::new();
    shared.push(match ilc::rest_stiffness(model) {
        Some((_, lambda)) if lambda > NOT_POSITIVE * k_scale => condition(
            REST,
            Verdict::Holds,
            Some((lambda, None)),
            "the stiffness beats gravity at the arm's equilibrium with no input".into(),
        ),
        Some((_, lambda)) => condition(
            REST,
            Verdict::Fails,
            Some((lambda, None)),
            "gravity beats the stiffness at the equilibrium with no input: it is unstable, the arm falls away from it".into(),
        ),
        None => without_value(
            REST,
            Verdict::Unknown,
            "no equilibrium with no input found near straight (Newton's method from q = 0 did not converge)".into(),
        ),
    });
    // q_d, the model along it (eq. 25's inputs among it) and where they are beyond the
    // tendons, once.
    let desired = model.desired_configurations_from(&plan.reference, &plan.start);
    let found = desired.and_then(|desired| {
        // The true plant's ∂h M⁻¹ A P at q_d, where the plant has the model's coordinates
        // and some law has an eq. (27).
        let plant = plant_gains(scenario, plan, &laws, &desired);
        let path = ilc::path_conditions(
            model,
            &laws,
            &plan.reference,
            &desired,
            plant.as_ref().ok().map(Vec::as_slice),
        )?;
        let reach = reach_along(model, &plan.reference, &path.inputs);
        Ok((path, plant, reach))
    });
    let (path, plant, reach) = match found {
        Ok(found) => found,
        Err(e) => {
            let why = format!("the model along the reference could not be evaluated: {e}");
            for named in [ALONG, RANK, FEASIBLE, ON_MODEL, ON_PLANT] {
                shared.push(without_value(named, Verdict::Unknown, why.clone()));
            }
            let reach = ReferenceReach {
                samples: plan.reference.len(),
                ..ReferenceReach::default()
            };
            let certificates = (names.into_iter())
                .map(|controller| CertificateSummary {
                    controller,
                    conditions: shared.clone(),
                    tendons: Vec::new(),
                })
                .collect();
            return (certificates, reach);
        }
    };
    let time = &path.time;

    let (worst, _) = extreme(&path.stiffness, false);
    shared.push(match worst {
        Some(w) if w.0 > NOT_POSITIVE * k_scale => condition(
            ALONG,
            Verdict::Holds,
            at(time, w),
            "the stiffness beats gravity at every q_d(t)".into(),
        ),
        Some(w) => condition(
            ALONG,
            Verdict::Fails,
            at(time, w),
            "∂q(Kq + G) is not positive definite somewhere along q_d(t) (the input's own stiffness ∂q(A u) not counted)".into(),
        ),
        None => without_value(ALONG, Verdict::Unknown, "no sample evaluated".into()),
    });

    let ratios: Vec<Option<f64>> = (path.input_gain.iter().zip(&path.input_gain_largest))
        .map(|(&low, &high)| Some(if high > 0.0 { low / high } else { 0.0 }))
        .collect();
    let (worst, _) = extreme(&ratios, false);
    shared.push(match worst {
        Some(w) if w.0 > RANK_LOSS => condition(
            RANK,
            Verdict::Holds,
            at(time, w),
            format!(
                "the input moves every output component's acceleration (σ_min {} there)",
                short_number(path.input_gain[w.1])
            ),
        ),
        Some(w) => condition(
            RANK,
            Verdict::Fails,
            at(time, w),
            "some output component's acceleration does not depend on the input: no learning moves it".into(),
        ),
        None => without_value(RANK, Verdict::Unknown, "no sample evaluated".into()),
    });

    let (feasible, tendons) = feasibility(plan, &path.inputs, &reach);
    shared.push(feasible);

    let certificates = (names.into_iter().enumerate())
        .map(|(l, controller)| {
            let law = laws[l].0;
            let w = law.acceleration_weight;
            // The law's own reason first, on the model and the plant alike.
            let (on_model, on_plant) = match law_without_contraction(law) {
                Some(why) => {
                    let not_applicable = Err((Verdict::NotApplicable, why.to_owned()));
                    (not_applicable.clone(), not_applicable)
                }
                None => (Ok(()), plant.as_ref().map(|_| ()).map_err(Clone::clone)),
            };
            let mut conditions = shared.clone();
            conditions.push(contraction(
                ON_MODEL,
                extreme(&path.contraction[l], true),
                time,
                w,
                on_model,
            ));
            conditions.push(contraction(
                ON_PLANT,
                extreme(&path.plant_contraction[l], true),
                time,
                w,
                on_plant,
            ));
            CertificateSummary {
                controller,
                conditions,
                tendons: tendons.clone(),
            }
        })
        .collect();
    (certificates, reach)
}

/// Why eq. (27) does not apply to `law` whatever the plant, if it does not.
fn law_without_contraction(law: &ilc::LearningLaw) -> Option<&'static str> {
    match law.gain {
        ilc::LearningGain::TrialDomain(_) => Some(TRIAL_DOMAIN),
        _ if law.acceleration_weight == 0.0 => Some(NO_ACCELERATION_TERM),
        _ => None,
    }
}

/// Why eq. (27) does not apply to a trial-domain law.
const TRIAL_DOMAIN: &str = "a trial-domain law: its step minimises the trial's linearised cost, it has no pointwise Υ for eq. (27)";
/// Why eq. (27) does not apply to a law with `w = 0`.
const NO_ACCELERATION_TERM: &str = "the law has no acceleration term (w = 0): σ̄ = ‖I − 0‖ = 1 whatever Υ, so eq. (27) cannot hold; this law converges through its feedback terms, not eq. (27)";

/// Eq. (27) of a law it applies to (`w ≠ 0`, pointwise) from its largest σ̄ (and the samples
/// where it was not finite); `gains` says why there is nothing to evaluate it on (the law has
/// no eq. (27), the plant's gain does not apply or was not computed).
fn contraction(
    named: Named,
    (sigma, not_finite): (Option<(f64, usize)>, usize),
    time: &[f64],
    w: f64,
    gains: Result<(), (Verdict, String)>,
) -> ConditionSummary {
    if let Err((verdict, why)) = gains {
        return without_value(named, verdict, why);
    }
    if not_finite > 0 {
        return without_value(
            named,
            Verdict::Unknown,
            format!(
                "Υ is undefined at {not_finite} sample(s) along q_d: σ̄ could not be evaluated there"
            ),
        );
    }
    match sigma {
        None => without_value(named, Verdict::Unknown, "no sample evaluated".into()),
        Some(s) if s.0 < 1.0 => condition(
            named,
            Verdict::Holds,
            at(time, s),
            format!("every update contracts the error at q_d (w = {w}, Υ from the model)"),
        ),
        Some(s) => condition(
            named,
            Verdict::Fails,
            at(time, s),
            format!("Υ over-reaches somewhere along q_d (w = {w}): eq. (27) gives no guarantee"),
        ),
    }
}

/// The true plant's `∂h M⁻¹ A P` at each `q_d`, or why there is none: not applicable (none of
/// `laws` has an eq. (27), or the plant is the model or has its own coordinates) or not
/// computed (its mass matrix).
fn plant_gains(
    scenario: &Scenario,
    plan: &Plan,
    laws: &[(&ilc::LearningLaw, f64)],
    [qd, qdot_d, _]: &[Vec<DVector<f64>>; 3],
) -> Result<Vec<DMatrix<f64>>, (Verdict, String)> {
    let not_applicable = |why: &str| Err((Verdict::NotApplicable, why.to_owned()));
    // Each law without an eq. (27) says so itself; the gain is needed if any has one.
    if (laws.iter()).all(|(law, _)| law_without_contraction(law).is_some()) {
        return not_applicable("no controller here has an eq. (27)");
    }
    if scenario.plant_is_model() {
        return not_applicable("the true plant is the model (no plant.scale, robot or payload)");
    }
    if plan.twin.view.is_some() {
        return not_applicable(
            "the true plant is another robot with its own coordinates: its σ̄ is measured on each trial",
        );
    }
    let mut data = dynamics::Data::<f64>::new(&plan.twin.model);
    (qd.iter().zip(qdot_d))
        .map(|(q, qdot)| {
            // Where the model is evaluated: a straight PCC bend floored as the model's.
            let q = plan.model.away_from_singularity(q.as_slice());
            plan.twin
                .input_gain_at(&mut data, (&q, qdot.as_slice()), &q)
        })
        .collect::<Result<_, _>>()
        .map_err(|e| {
            (
                Verdict::Unknown,
                format!("the true plant's gain at q_d: {e}"),
            )
        })
}

/// Assumption 2: whether tensions within the bounds give the wrench eq. (25) asks for at
/// every sample (the out-of-reach analysis, `reach.rs`, of any sample: the run's line speaks
/// only past 5 % of them), and each tendon's margin to its bounds over the tensions that give
/// it (or come nearest).
fn feasibility(
    plan: &Plan,
    samples: &[ilc::ModelBasedSample],
    reach: &ReferenceReach,
) -> (ConditionSummary, Vec<TendonMargin>) {
    let time = &plan.reference.time;
    let Some((low, high)) = plan.model.tension_limits else {
        let largest = (samples.iter().zip(time))
            .map(|(s, &t)| (s.actuators.norm(), t))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let why = format!(
            "direct actuation has no bounds in the scenario: sup ‖u_d‖ = {} at {:.2} s",
            short_number(largest.0),
            largest.1
        );
        return (
            without_value(FEASIBLE, Verdict::NotApplicable, why),
            Vec::new(),
        );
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
    let share = reach.beyond as f64 / reach.samples.max(1) as f64;
    let summary = match (&reach.worst, nearest) {
        (Some(w), _) => condition(
            FEASIBLE,
            Verdict::Fails,
            Some((share, Some(w.time))),
            format!(
                "{} of {} samples need a wrench no tensions in [{low}, {high}] N give, the furthest at {:.2} s (needed {}, nearest {}): the reference is out of the tendons' reach there",
                reach.beyond,
                reach.samples,
                w.time,
                vector_text(&w.needed),
                vector_text(&w.delivered)
            ),
        ),
        (None, Some(t)) => condition(
            FEASIBLE,
            Verdict::Holds,
            Some((0.0, None)),
            format!(
                "tensions within [{low}, {high}] N give eq. (25)'s wrench at every sample; the nearest to a bound: tendon {} at {} N ({:.2} s)",
                t.tendon,
                short_number(t.tension),
                t.time
            ),
        ),
        (None, None) => without_value(FEASIBLE, Verdict::NotApplicable, "no tendon".into()),
    };
    (summary, tendons)
}

fn vector_text(v: &[f64; 3]) -> String {
    format!("[{}]", v.map(short_number).join(", "))
}
