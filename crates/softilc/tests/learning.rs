//! Learning on the rig's ΔPCC twin (Track task): the findings the ILC starts from.

use ilc::{
    FeedbackTerms, InitialGuess, Learner, LearningGain, LearningLaw, LearningModel, PointwiseGain,
    Reference, StopMeasure, StopRule, Tolerance, initial_guess,
};
use nalgebra::{DMatrix, DVector};
use sim::{InputMap, PlantDifferences, SimSettings, Trajectory, Twin};
use softilc::{TwinPlant, load_robot};
use std::path::PathBuf;

/// The rig twin with `A = I` on `v` (direct actuation of the three coordinates).
fn rig_direct() -> dynamics::Model {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots/rig-delta-pcc.ron");
    let robot = load_robot(&path).expect("shipped robot");
    let m = &robot.model;
    dynamics::Model::new(
        m.segments().to_vec(),
        vec![],
        m.gravity(),
        Some(actuation::Actuation::Direct(DMatrix::identity(3, 3))),
        8,
    )
    .expect("valid")
}

fn track() -> Trajectory {
    Trajectory::MinimumJerk {
        from: DVector::from_vec(vec![-0.05, 0.01, 0.0]),
        to: DVector::from_vec(vec![0.15, 0.2, -5e-3]),
        duration: 5.0,
    }
}

fn setup(law: LearningLaw, max_iterations: usize) -> (Learner, TwinPlant) {
    let model = rig_direct();
    let settings = SimSettings::default();
    let traj = track();
    let samples = (traj.duration() / settings.sample_period).round() as usize + 1;
    let reference = Reference::sample(samples, settings.sample_period, |t| traj.sample(t));
    let learning = LearningModel {
        model: model.clone(),
        output: kinematics::OutputMap::Identity,
        input_gain: DMatrix::identity(3, 3),
        input_offset: DVector::zeros(3),
        tension_limits: None,
        input_hold: ilc::InputHold::Linear,
    };
    let qd: Vec<DVector<f64>> = reference.y.clone();
    let inertia_bound = learning.inertia_bound(&qd);
    let learner = Learner {
        model: learning,
        law,
        reference,
        stop: StopRule {
            tolerance: Tolerance::Aggregate(1e-4),
            measure: StopMeasure::Rms,
            max_iterations,
            min_iterations: 1,
        },
        q_filter: None,
        lambda: 1.0,
        inertia_bound,
    };
    let twin = Twin {
        model,
        output: kinematics::OutputMap::Identity,
        view: None,
        inputs: InputMap::Direct,
        differences: PlantDifferences::default(),
        settings,
        initial_q: traj.start().iter().copied().collect(),
    };
    (
        learner,
        TwinPlant {
            twin,
            reference: traj,
            report_true_gain: false,
        },
    )
}

/// The position and velocity terms alone, applied directly with gains on the stiffness scale.
fn position_and_velocity_law() -> LearningLaw {
    LearningLaw {
        gain: LearningGain::Pointwise(PointwiseGain::Identity),
        kp: 10.0.into(),
        kv: 0.5.into(),
        acceleration_weight: 0.0,
        feedback_terms: FeedbackTerms::Direct,
        inverse_damping: 0.0,
    }
}

#[test]
fn position_and_velocity_terms_learn_monotonically() {
    let law = position_and_velocity_law();
    let (learner, mut plant) = setup(law, 6);
    let u0 = initial_guess(InitialGuess::Zero, &learner.model, &learner.reference).expect("zero");
    let out = learner
        .run(&mut plant, u0, |_, _, _| Ok(()))
        .expect("learns");
    let rms: Vec<f64> = out.iterations.iter().map(|r| r.metrics.rms).collect();
    assert!(rms.windows(2).all(|w| w[1] < w[0]), "monotone: {rms:?}");
    assert!(rms[5] < 0.1 * rms[0], "{rms:?}");
    // The finding this starts from: 0.155 at j = 0, 0.028 at j = 1 (RK4 twin).
    assert!(
        (rms[0] - 0.155).abs() < 0.01 && (rms[1] - 0.028).abs() < 0.005,
        "{rms:?}"
    );
}

#[test]
fn model_inverse_gain_meets_the_contraction_condition_and_the_papers_does_not() {
    let mi = LearningLaw {
        gain: LearningGain::Pointwise(PointwiseGain::ModelInverse { zeta: 0.5 }),
        kp: 25.0.into(),
        kv: 1.0.into(),
        acceleration_weight: 1.0,
        feedback_terms: FeedbackTerms::ThroughGain,
        inverse_damping: 0.0,
    };
    let (learner, mut plant) = setup(mi.clone(), 2);
    let u0 = initial_guess(InitialGuess::Zero, &learner.model, &learner.reference).expect("zero");
    let out = learner
        .run(&mut plant, u0.clone(), |_, _, _| Ok(()))
        .expect("runs");
    let sigma = out.iterations[0].contraction.expect("updated");
    assert!(
        (sigma - 0.5).abs() < 1e-9,
        "σ̄ = 1 − ζ for the nominal model, got {sigma}"
    );

    let paper = LearningLaw {
        gain: LearningGain::Pointwise(PointwiseGain::Paper {
            zeta: 0.5,
            inertia_bound: None,
        }),
        ..mi
    };
    let (learner, mut plant) = setup(paper, 2);
    let out = learner.run(&mut plant, u0, |_, _, _| Ok(())).expect("runs");
    let sigma = out.iterations[0].contraction.expect("updated");
    assert!(
        sigma > 100.0,
        "eq. (34) with b_M = λ_max(M) violates eq. (27): σ̄ = {sigma}"
    );
}

#[test]
fn model_based_initial_guess_lowers_the_first_error() {
    let law = position_and_velocity_law();
    let (learner, mut plant) = setup(law, 1);
    let zero = initial_guess(InitialGuess::Zero, &learner.model, &learner.reference).expect("zero");
    let mb = initial_guess(InitialGuess::ModelBased, &learner.model, &learner.reference)
        .expect("model based");
    let rms_zero = learner
        .run(&mut plant, zero, |_, _, _| Ok(()))
        .expect("runs")
        .iterations[0]
        .metrics
        .rms;
    let rms_mb = learner
        .run(&mut plant, mb, |_, _, _| Ok(()))
        .expect("runs")
        .iterations[0]
        .metrics
        .rms;
    assert!(
        rms_mb < 0.2 * rms_zero,
        "model-based {rms_mb} vs zero {rms_zero}"
    );
}

/// `stop.min_iterations`: a run whose first trial already meets the tolerance keeps learning
/// for the trials asked (Disturbance plans hits for later trials), never past
/// `max_iterations`, and is converged when its last trial meets the tolerance.
#[test]
fn a_run_keeps_learning_for_its_minimum_trials() {
    for (min, max, trials) in [(1, 5, 1), (3, 5, 3), (8, 2, 2)] {
        let (mut learner, mut plant) = setup(position_and_velocity_law(), max);
        // Met by the first trial (u₀ = 0 on Track is 0.155 RMS).
        learner.stop.tolerance = Tolerance::Aggregate(1.0);
        learner.stop.min_iterations = min;
        let u0 =
            initial_guess(InitialGuess::Zero, &learner.model, &learner.reference).expect("zero");
        let out = learner
            .run(&mut plant, u0, |_, _, _| Ok(()))
            .expect("learns");
        assert_eq!(out.iterations.len(), trials, "min {min}, max {max}");
        assert!(out.converged, "min {min}, max {max}");
        let rms: Vec<f64> = out.iterations.iter().map(|r| r.metrics.rms).collect();
        // The extra trials learned: the error fell from trial to trial.
        assert!(rms.windows(2).all(|w| w[1] < w[0]), "{rms:?}");
    }
}
