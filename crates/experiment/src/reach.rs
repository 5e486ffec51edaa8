//! When the tension limits, not the learning, decide a run: the out-of-reach line.

use crate::plan::Scenario;
use ilc::{IterationReport, Reference, initial_guess_from};
use nalgebra::DVector;

/// A last trial with a wrench shortfall on more than this fraction of its samples means the
/// limits, not the learning, decide the result: the run says "reference out of reach".
pub const OUT_OF_REACH_FRACTION: f64 = 0.05;

/// The one line a run prints (and `summary.json` holds as `out_of_reach`) when the tension
/// limits, not the learning, decided it: the run did not reach its tolerance, its last trial
/// (of `samples`) still fell short of the requested input on more than
/// [`OUT_OF_REACH_FRACTION`] of the samples, and so does the wrench the model needs along the
/// reference (`reference_beyond`: samples where eq. 25's wrench is beyond any tensions within
/// the limits, [`reference_beyond_limits`]). A converged run never gets the line; a law that
/// diverges on such a reference does (its requests grow without bound). `None` otherwise.
pub fn out_of_reach(
    last: &IterationReport,
    samples: usize,
    converged: bool,
    reference_beyond: usize,
) -> Option<String> {
    let k = last.saturated_samples;
    let many = |count: usize| count as f64 > OUT_OF_REACH_FRACTION * samples as f64;
    (!converged && samples > 0 && many(k) && many(reference_beyond)).then(|| {
        let max = last.shortfall.max;
        // A diverging law's requests reach 1e20 and more: those in exponent form.
        let max = if max < 1e4 {
            format!("{max:.3}")
        } else {
            format!("{max:.3e}")
        };
        format!(
            "reference out of reach: tendons fall short of the requested wrench by up to {max} N·m/N on {k} of {samples} samples in the last trial"
        )
    })
}

/// Samples of `reference` at which the wrench the learning model needs to follow it (eq. 25's
/// `v₀`, plus the pre-tension's `W ū 1`) is beyond every tension distribution within the
/// scenario's limits (`actuation`'s bounded QP); 0 for direct actuation, or when the model
/// cannot give `v₀`.
pub fn reference_beyond_limits(
    scenario: &Scenario,
    model: &ilc::LearningModel,
    reference: &Reference,
) -> usize {
    let sim::InputMap::Tendons {
        pretension, limits, ..
    } = scenario.input_map()
    else {
        return 0;
    };
    let (Some(actuation), Some(w)) = (
        scenario.robot.model.actuation(),
        scenario.input_map().wrench_map(),
    ) else {
        return 0;
    };
    let Ok(start) = scenario.model_initial_q() else {
        return 0;
    };
    let Ok(v0) = initial_guess_from(ilc::InitialGuess::ModelBased, model, reference, &start) else {
        return 0;
    };
    let offset = &w * DVector::from_element(w.ncols(), pretension);
    v0.iter()
        .filter(|v| {
            let wrench = *v + &offset;
            actuation
                .distribute(wrench.as_slice(), limits)
                .is_ok_and(|d| d.saturated())
        })
        .count()
}
