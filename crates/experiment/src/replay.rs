//! Recorded tensions replayed on a model: the twin driven by the tendons' tensions directly,
//! a held input replayed as held (identification's validation and output error).

use anyhow::{Result, anyhow, bail};
use identify::Trial;
use nalgebra::DVector;
use sim::{InputMap, Integrator, PlantDifferences, SimSettings, Twin};

/// Sub-samples per period on which [`replay`] replays a held input.
const HELD_REPLAY: usize = 10;

/// The twin of `model` driven by tendon tensions directly (`u = v`, no tension map), from
/// rest at `initial_q`, sampled every `sample_period`.
pub(crate) fn tension_driven(
    model: &dynamics::Model,
    sample_period: f64,
    integrator: Integrator,
    max_steps: usize,
    initial_q: Vec<f64>,
) -> Twin {
    Twin {
        model: model.clone(),
        output: kinematics::OutputMap::Identity,
        view: None,
        inputs: InputMap::Direct,
        differences: PlantDifferences::default(),
        settings: SimSettings {
            sample_period,
            integrator,
            max_steps,
            ..SimSettings::default()
        },
        initial_q,
    }
}

/// Configurations and velocities at a trial's samples.
pub(crate) type Replayed = (Vec<DVector<f64>>, Vec<DVector<f64>>);

/// `trial`'s recorded inputs replayed on `model` from rest at `initial_q`: `q` and `q̇` at the
/// trial's samples.
pub(crate) fn replay(
    model: &dynamics::Model,
    trial: &Trial,
    initial_q: &[f64],
) -> Result<Replayed> {
    let Some(dt) = trial.sample_period() else {
        bail!("{}: one sample cannot be simulated", trial.name);
    };
    // A held input is replayed as held: on a grid HELD_REPLAY times finer, each period's
    // tensions from its delay on (the twin ramps linearly between its samples, so an edge
    // spreads over dt / HELD_REPLAY).
    let (fine, inputs) = match trial.hold {
        identify::Hold::Linear => (1, trial.u.clone()),
        hold @ identify::Hold::ZeroOrder { .. } => {
            let steps = HELD_REPLAY;
            let inputs = (0..(trial.u.len() - 1) * steps + 1)
                .map(|i| {
                    let (k, offset) = (i / steps, (i % steps) as f64 * dt / steps as f64);
                    trial.u[hold.input_index(k, offset).min(trial.u.len() - 1)].clone()
                })
                .collect::<Vec<_>>();
            (steps, inputs)
        }
    };
    let twin = tension_driven(
        model,
        dt / fine as f64,
        Integrator::default(),
        SimSettings::default().max_steps * fine,
        initial_q.to_vec(),
    );
    let record = twin
        .run_trial(0, &inputs, None)
        .map_err(|e| anyhow!("simulating {} with the model: {e}", trial.name))?;
    Ok((
        record.q.into_iter().step_by(fine).collect(),
        record.qdot.into_iter().step_by(fine).collect(),
    ))
}
