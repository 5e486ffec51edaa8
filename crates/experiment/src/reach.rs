//! When the tension limits, not the learning, decide a component: the out-of-reach line.

use crate::plan::Scenario;
use ilc::{Reference, model_based_inputs_along};
use nalgebra::DVector;

/// A fraction that counts: more than 5 % of the samples beyond the tendons, a component's error
/// above 5 % of its scale. Far above rounding and the linearisation's error, well below what a
/// user would call "tracked".
pub const OUT_OF_REACH_FRACTION: f64 = 0.05;

/// Where the wrench the model needs along the reference (eq. 25's `v_d`) is beyond every
/// tension set within the limits.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReferenceReach {
    /// Samples of the reference.
    pub samples: usize,
    /// Samples at which `v_d` is beyond the tendons.
    pub beyond: usize,
    /// The sample where it is furthest beyond (in the tension metric).
    pub worst: Option<BeyondSample>,
    /// Per output component, the largest `|G (v_d − v')|_i / scale_i` over the samples beyond
    /// (`G = ∂h M⁻¹ A P` at `q_d`, `v'` what the tendons deliver of `v_d`, `scale_i` the
    /// component's [`component_scale`]): which outputs the missing wrench would move.
    pub output_share: Vec<f64>,
}

/// One sample of the reference beyond the tendons.
#[derive(Debug, Clone, PartialEq)]
pub struct BeyondSample {
    /// Time (s).
    pub time: f64,
    /// `v_d` (N·m, N·m, N).
    pub needed: [f64; 3],
    /// What the nearest tensions within the limits give the arm through `A(q_d)`, in `v_d`'s
    /// coordinates (nearest in the output acceleration it causes).
    pub delivered: [f64; 3],
}

/// `max(max_k |y_d,i(t_k) − y_d,i(0)|, max_k |y_d,i(t_k)|)`, at least 1e-12: the size of
/// component `i` of the reference (output units).
pub fn component_scale(reference: &Reference, i: usize) -> f64 {
    let start = reference.y.first().map_or(0.0, |y| y[i]);
    (reference.y.iter())
        .map(|y| (y[i] - start).abs().max(y[i].abs()))
        .fold(1e-12, f64::max)
}

/// [`ReferenceReach`] of the scenario's tendons along `reference` on the learning model,
/// `q_d` continued from `start`. Nothing is beyond for direct actuation, or where the model
/// cannot give eq. (25) (then the learning finds out by trials).
pub fn reference_reach(
    model: &ilc::LearningModel,
    reference: &Reference,
    start: &[f64],
) -> ReferenceReach {
    let guess = (model.desired_configurations_from(reference, start).ok())
        .and_then(|d| model_based_inputs_along(model, reference, &d).ok());
    match guess {
        Some(guess) => reach_along(model, reference, &guess),
        None => ReferenceReach {
            samples: reference.len(),
            ..ReferenceReach::default()
        },
    }
}

/// [`reference_reach`] from eq. (25)'s `guess` along `q_d` (each sample's output gain with
/// it), computed once by a caller that needs it too.
pub fn reach_along(
    model: &ilc::LearningModel,
    reference: &Reference,
    guess: &[ilc::ModelBasedSample],
) -> ReferenceReach {
    let mut reach = ReferenceReach {
        samples: reference.len(),
        ..ReferenceReach::default()
    };
    let Some(map) = model.tension_map() else {
        return reach;
    };
    let outputs = reference.y.first().map_or(0, DVector::len);
    let scales: Vec<f64> = (0..outputs)
        .map(|i| component_scale(reference, i))
        .collect();
    reach.output_share = vec![0.0; outputs];
    let metric = (map.wrench_map() * map.wrench_map().transpose())
        .try_inverse()
        .unwrap_or_else(|| nalgebra::DMatrix::identity(3, 3));
    let mut furthest = 0.0;
    for (k, sample) in guess.iter().enumerate() {
        // What the tendons could give of it through A(q_d): the force nearest in the output
        // acceleration it causes (tendons only pull, so bending takes its compression along).
        let (v, delivered) = (&sample.needed, &sample.delivered);
        let cut = v - delivered;
        if !sim::InputMap::falls_short(&cut, v.as_slice()) {
            continue;
        }
        reach.beyond += 1;
        let size = (cut.transpose() * &metric * &cut)[0];
        if size > furthest {
            furthest = size;
            reach.worst = Some(BeyondSample {
                time: reference.time[k],
                needed: [v[0], v[1], v[2]],
                delivered: [delivered[0], delivered[1], delivered[2]],
            });
        }
        for (i, x) in (&sample.output_gain * &cut).iter().enumerate() {
            reach.output_share[i] = reach.output_share[i].max(x.abs() / scales[i]);
        }
    }
    let top = reach.output_share.iter().copied().fold(0.0, f64::max);
    if top > 0.0 {
        for s in &mut reach.output_share {
            *s /= top;
        }
    }
    reach
}

/// What the last trial of a run left per output component (output units), and which of the two
/// the stop rule measures.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentErrors {
    /// RMS over the trial.
    pub rms: Vec<f64>,
    /// At the final sample.
    pub last: Vec<f64>,
    /// The stop rule measures the final error (`last`), not the RMS.
    pub final_measure: bool,
}

impl ComponentErrors {
    /// Of `error` (one vector per sample).
    pub fn of(error: &[DVector<f64>], final_measure: bool) -> Self {
        let p = error.first().map_or(0, DVector::len);
        let n = error.len().max(1) as f64;
        let rms = (0..p)
            .map(|i| (error.iter().map(|e| e[i] * e[i]).sum::<f64>() / n).sqrt())
            .collect();
        let last = error
            .last()
            .map_or_else(|| vec![0.0; p], |e| e.iter().map(|x| x.abs()).collect());
        Self {
            rms,
            last,
            final_measure,
        }
    }
}

/// The one line a run prints (and `summary.json` holds as `out_of_reach`) when the tension
/// limits, not the learning, decided some output component, whether or not the run converged
/// on the others: the reference's wrench is beyond the tendons on more than
/// [`OUT_OF_REACH_FRACTION`] of its samples, and a component that missing wrench moves
/// (output share ≥ 0.1) still misses its reference in the last trial by more than that
/// fraction of its scale. It names the components, how far each stayed, and why (the
/// wrench needed against the nearest the tendons give). `None` otherwise.
pub fn out_of_reach(
    scenario: &Scenario,
    reference: &Reference,
    reach: &ReferenceReach,
    last: &ComponentErrors,
) -> Option<String> {
    let many = reach.beyond as f64 > OUT_OF_REACH_FRACTION * reach.samples as f64;
    let worst = reach.worst.as_ref().filter(|_| many)?;
    let labels = (scenario.robot.output).components(scenario.robot.model.chain());
    let components: Vec<String> = (0..last.rms.len())
        .filter(|&i| {
            let error = if last.final_measure {
                last.last[i]
            } else {
                last.rms[i]
            };
            reach.output_share.get(i).is_some_and(|&s| s >= 0.1)
                && error > OUT_OF_REACH_FRACTION * component_scale(reference, i)
        })
        .map(|i| {
            let (name, unit) = labels
                .get(i)
                .map_or((format!("y{i}"), ""), |c| (c.name.clone(), c.unit));
            format!(
                "{name} (RMS {} {unit}, {} {unit} at the end)",
                short(last.rms[i]),
                short(last.last[i])
            )
        })
        .collect();
    if components.is_empty() {
        return None;
    }
    let map = scenario.input_map();
    let map = map.tension_map();
    let limits = map
        .map(|m| m.limits())
        .unwrap_or(actuation::TensionLimits { min: 0.0, max: 0.0 });
    // Its moments alone need more compression than it asks (the least compression of those
    // moments is below its fz), by more than rounding.
    let compressed = map.is_some_and(|m| {
        let least = m.least_compression([worst.needed[0], worst.needed[1]]);
        worst.needed[2] > least + 1e-6 * (1.0 + least.abs())
    });
    let why = if compressed {
        " (tendons only pull: its bending moments alone compress the arm that much)"
    } else {
        ""
    };
    Some(format!(
        "reference out of reach for {}: the wrench it needs is beyond the tendons on {} of {} samples; at t = {:.2} s it needs [τx, τy, fz] = {}, tensions within [{}, {}] N give at best {}{why}",
        components.join(", "),
        reach.beyond,
        reach.samples,
        worst.time,
        wrench(&worst.needed),
        short(limits.min),
        short(limits.max),
        wrench(&worst.delivered),
    ))
}

/// `[a N·m, b N·m, c N]` to 3 significant digits.
fn wrench(v: &[f64; 3]) -> String {
    format!(
        "[{} N·m, {} N·m, {} N]",
        short(v[0]),
        short(v[1]),
        short(v[2])
    )
}

/// A number to 3 significant digits (exponent form outside 1e-3…1e5).
fn short(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{x:.2e}")
    } else {
        let digits = if a == 0.0 {
            0
        } else {
            (2 - a.log10().floor() as i32).max(0) as usize
        };
        format!("{x:.digits$}")
    }
}
