//! Accuracy against cost of the integrators on a shipped scenario's first trial (its
//! model-based input): the largest sampled-output deviation from an `rtol = 1e-11` ESDIRK
//! solution, with steps, evaluations and wall time. Backs the default in docs/model.md:
//! `cargo run --release -p softilc-benches --example integrator_accuracy -- sim-2pcc`.

use sim::Integrator;
use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "sim-2pcc".into());
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.ron"));
    let scenario = softilc::load_scenario(&path)?;
    let mut twin = scenario.twin().map_err(anyhow::Error::msg)?;
    let reference = scenario.sampled_reference(&twin);
    let samples = reference.len();
    let input = ilc::initial_guess(
        ilc::InitialGuess::ModelBased,
        &scenario.learning_model(),
        &reference,
    )?;
    twin.settings.max_steps = 2_000_000;
    twin.settings.integrator = Integrator::Esdirk34 {
        rtol: 1e-11,
        atol: 1e-13,
    };
    let exact = twin.run_trial(0, &input, None)?;
    println!("{name}: {samples} samples; deviation from an rtol 1e-11 ESDIRK3(4) solution");
    for (rtol, atol) in [(1e-6, 1e-8), (1e-5, 1e-7), (1e-4, 1e-6), (1e-3, 1e-5)] {
        for integrator in [
            Integrator::Esdirk34 { rtol, atol },
            Integrator::Bdf { rtol, atol },
        ] {
            twin.settings.integrator = integrator;
            let start = Instant::now();
            let run = twin.run_trial(0, &input, None);
            let elapsed = start.elapsed();
            match run {
                Ok(r) => {
                    let deviation =
                        r.y.iter()
                            .zip(&exact.y)
                            .map(|(a, b)| (a - b).amax())
                            .fold(0.0, f64::max);
                    println!(
                        "{integrator:?}: max |Δy| {deviation:.2e}, {} steps, {} f, {} J·v, {:.1} ms",
                        r.stats.steps,
                        r.stats.rhs_evaluations,
                        r.stats.jacobian_products,
                        elapsed.as_secs_f64() * 1e3
                    );
                }
                Err(e) => println!("{integrator:?}: {e}"),
            }
        }
    }
    Ok(())
}
