//! Algorithm 1 one trial at a time (`ilc::Session`, what the Python `Learner` steps) learns
//! exactly as `Learner::run` does, and refuses steps out of turn.

use ilc::{LearnError, Learner, Plant, TrialData};
use softilc_experiment::{Target, TwinPlant, load_scenario, trial_data};
use std::path::Path;

fn track() -> (Learner, TwinPlant, Vec<nalgebra::DVector<f64>>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/track.ron");
    let scenario = load_scenario(&path).expect("the shipped Track");
    let plan = scenario.plan(Target::Twin).expect("a plan");
    let learner = plan.learner(&scenario, 0);
    let plant = TwinPlant {
        twin: plan.twin.clone(),
        reference: plan.trajectory.clone(),
        report_true_gain: false,
    };
    let u0 = plan.first_inputs[0]
        .clone()
        .expect("Track starts from zero");
    (learner, plant, u0)
}

/// A trial from the twin's own start through `run_trial_from`, as a caller's plant would.
fn trial_from_start(plant: &TwinPlant, j: usize, input: &[nalgebra::DVector<f64>]) -> TrialData {
    let twin = &plant.twin;
    let qdot0 = vec![0.0; twin.model.dof()];
    let r = (twin.run_trial_from(j, (&twin.rest_start(), &qdot0), input, None)).expect("a trial");
    trial_data(r, None)
}

#[test]
fn stepping_a_session_learns_exactly_as_run() {
    let (learner, mut plant, u0) = track();
    let mut observed = Vec::new();
    let outcome = learner
        .run(&mut plant, u0.clone(), |report, _, input| {
            observed.push((report.clone(), input.to_vec()));
            Ok(())
        })
        .expect("Track learns");
    assert!(outcome.converged && outcome.iterations.len() >= 3);

    let mut session = learner.start(u0);
    while !session.is_done() {
        let j = session.iteration();
        let trial = trial_from_start(&plant, j, session.input());
        assert_eq!(
            trial,
            plant.trial(j, session.input(), None).expect("a trial")
        );
        let report = session.measure(&trial).expect("measured");
        assert_eq!(
            (&report, session.input()),
            (&observed[j].0, &observed[j].1[..])
        );
        session.advance().expect("applied");
    }
    let stepped = session.finish();
    assert_eq!(stepped, outcome);
}

#[test]
fn a_session_refuses_steps_out_of_turn() {
    let (learner, mut plant, u0) = track();
    let mut session = learner.clone().into_session(u0);
    assert!(matches!(
        session.advance(),
        Err(LearnError::OutOfTurn { iteration: 0, .. })
    ));
    let trial = plant.trial(0, session.input(), None).expect("a trial");
    session.measure(&trial).expect("measured");
    let twice = session.measure(&trial);
    assert!(
        matches!(&twice, Err(LearnError::OutOfTurn { message, .. }) if message.contains("not applied yet")),
        "{twice:?}"
    );
    // A trial of the wrong length is the plant's error, and ends the session.
    let mut fresh = learner.start(
        plant
            .trial(0, session.input(), None)
            .expect("a trial")
            .input,
    );
    let mut short = trial.clone();
    short.time.pop();
    let refused = fresh.measure(&short);
    assert!(
        matches!(&refused, Err(LearnError::Plant { source, .. }) if source.0.contains("recorded 500 samples, the reference has 501")),
        "{refused:?}"
    );
    assert!(fresh.is_done());
}
