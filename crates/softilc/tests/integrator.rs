//! The default integrator's accuracy on shipped twins: the sampled output of one trial
//! against a solution at tolerances 10⁵ times tighter.

use sim::Integrator;
use std::path::PathBuf;

fn deviation_from_a_tight_solution(name: &str) -> f64 {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.ron"));
    let scenario = softilc::load_scenario(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut twin = scenario.twin().expect("twin");
    assert_eq!(twin.settings.integrator, Integrator::default());
    let reference = scenario.sampled_reference(&twin);
    let input = ilc::initial_guess(
        ilc::InitialGuess::ModelBased,
        &scenario.learning_model(),
        &reference,
    )
    .expect("eq. (25)");
    let default = twin.run_trial(0, &input, None).expect("default trial");
    twin.settings.integrator = Integrator::Esdirk34 {
        rtol: 1e-9,
        atol: 1e-11,
    };
    twin.settings.max_steps = 1_000_000;
    let tight = twin.run_trial(0, &input, None).expect("tight trial");
    default
        .y
        .iter()
        .zip(&tight.y)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max)
}

// Measured 4.5e-6 (2PCC) and 1.5e-7 (Track); the learning tolerances are 1e-2 and 5e-3, so
// 2e-5 leaves the integration error 250× below what the learning resolves.
#[test]
fn the_default_integrator_is_accurate_on_the_2pcc_twin() {
    let d = deviation_from_a_tight_solution("sim-2pcc");
    assert!(d < 2e-5, "max |Δy| = {d:e}");
}

#[test]
fn the_default_integrator_is_accurate_on_the_rig_twin() {
    let d = deviation_from_a_tight_solution("track");
    assert!(d < 2e-5, "max |Δy| = {d:e}");
}
