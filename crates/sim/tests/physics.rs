//! The simulator against physics: energy is conserved without damping, lost exactly to damping
//! with it, and a constant input settles at the static equilibrium `K q + G(q) = A u`.

use actuation::Actuation;
use dynamics::{
    Data, Elasticity, MassModel, Model, SegmentModel, actuation_matrix, energy, gravity_force,
};
use kinematics::{OutputMap, Parametrization, Segment};
use nalgebra::{DMatrix, DVector, Vector3};
use sim::{Hit, InputMap, Integrator, PlantDifferences, SimSettings, TrialError, Twin};

fn rig(d: f64, d_dl: f64) -> Model {
    let e = Elasticity {
        kappa: 10.0,
        kappa_phi: 0.0,
        kappa_dl: 2000.0,
        d,
        d_phi: 0.0,
        d_dl,
    };
    let seg = SegmentModel {
        segment: Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.098),
        mass_model: MassModel::Distributed,
        mass: 1.0,
        inertia: Vector3::new(3e-4, 3e-4, 0.0),
        elasticity: e,
    };
    Model::new(
        vec![seg],
        vec![],
        Vector3::new(0.0, 0.0, -9.81),
        Some(Actuation::Direct(DMatrix::identity(3, 3))),
        8,
    )
    .expect("valid")
}

fn twin(model: Model, q0: Vec<f64>, settings: SimSettings) -> Twin {
    Twin {
        model,
        output: OutputMap::Identity,
        view: None,
        inputs: InputMap::Direct,
        differences: PlantDifferences::default(),
        settings,
        initial_q: q0,
    }
}

fn total_energy(model: &Model, q: &DVector<f64>, qdot: &DVector<f64>) -> f64 {
    energy(model, &mut Data::new(model), q.as_slice(), qdot.as_slice()).total()
}

#[test]
fn undamped_unforced_motion_conserves_energy() {
    let settings = SimSettings {
        integrator: Integrator::Bdf {
            rtol: 1e-11,
            atol: 1e-13,
        },
        ..SimSettings::default()
    };
    let t = twin(rig(0.0, 0.0), vec![0.3, -0.2, 0.001], settings);
    let record = t
        .run_trial(0, &vec![DVector::zeros(3); t.samples(5.0)], None)
        .expect("regular");
    let e0 = total_energy(&t.model, &record.q[0], &record.qdot[0]);
    let worst = record
        .q
        .iter()
        .zip(&record.qdot)
        .map(|(q, v)| ((total_energy(&t.model, q, v) - e0) / e0).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-7, "relative energy drift {worst:e} over 5 s");
    // It really moved: the arm swings through straight.
    assert!(record.q.iter().any(|q| q[0] < 0.0));
}

#[test]
fn damping_removes_exactly_the_dissipated_energy() {
    let settings = SimSettings {
        sample_period: 1e-3,
        integrator: Integrator::Bdf {
            rtol: 1e-10,
            atol: 1e-12,
        },
        ..SimSettings::default()
    };
    let t = twin(rig(0.02, 0.5), vec![0.3, -0.2, 0.001], settings);
    let record = t
        .run_trial(0, &vec![DVector::zeros(3); t.samples(2.0)], None)
        .expect("regular");
    let power: Vec<f64> = record
        .qdot
        .iter()
        .map(|v| v.dot(&(t.model.damping() * v)))
        .collect();
    // Composite Simpson over the 1 ms samples (2000 intervals, even).
    let h = 1e-3;
    let dissipated: f64 = (0..power.len() - 1)
        .step_by(2)
        .map(|k| h / 3.0 * (power[k] + 4.0 * power[k + 1] + power[k + 2]))
        .sum();
    let last = record.q.len() - 1;
    let lost = total_energy(&t.model, &record.q[0], &record.qdot[0])
        - total_energy(&t.model, &record.q[last], &record.qdot[last]);
    assert!(lost > 0.0);
    assert!(
        ((lost - dissipated) / lost).abs() < 1e-5,
        "lost {lost}, dissipated {dissipated}"
    );
}

#[test]
fn a_constant_input_settles_at_the_static_equilibrium() {
    let t = twin(rig(5.0, 20.0), vec![0.0, 0.0, 0.0], SimSettings::default());
    let u = DVector::from_vec(vec![0.4, -0.25, -3.0]);
    let record = t
        .run_trial(0, &vec![u.clone(); t.samples(8.0)], None)
        .expect("regular");
    let q = record.q.last().expect("samples").clone();
    let mut data = Data::new(&t.model);
    let g = gravity_force(&t.model, &mut data, q.as_slice()).clone();
    let a = actuation_matrix(&t.model, &mut data, q.as_slice()).clone();
    let residual = t.model.stiffness() * &q + g - &a * &u;
    assert!(
        residual.amax() < 1e-6 * (&a * &u).amax(),
        "residual {residual}"
    );
    assert!(record.qdot.last().expect("samples").amax() < 1e-6);
}

#[test]
fn implicit_methods_agree_with_small_step_rk4() {
    let q0 = vec![0.2, 0.1, 0.0];
    let input: Vec<DVector<f64>> = (0..101)
        .map(|k| DVector::from_vec(vec![0.3 * (k as f64 * 0.05).sin(), 0.1, -1.0]))
        .collect();
    let run = |integrator| {
        twin(
            rig(5.0, 20.0),
            q0.clone(),
            SimSettings {
                integrator,
                ..SimSettings::default()
            },
        )
        .run_trial(0, &input, None)
        .expect("trial")
    };
    let rk4 = run(Integrator::Rk4 { dt: 5e-5 });
    let worst = |a: &sim::TrialRecord| {
        assert_eq!(a.q.len(), rk4.q.len(), "every sample recorded");
        a.q.iter()
            .zip(&rk4.q)
            .map(|(x, y)| (x - y).amax())
            .fold(0.0, f64::max)
    };
    // Tight tolerances: both methods meet RK4's own accuracy.
    for integrator in [
        Integrator::Bdf {
            rtol: 1e-9,
            atol: 1e-11,
        },
        Integrator::Esdirk34 {
            rtol: 1e-9,
            atol: 1e-11,
        },
    ] {
        let w = worst(&run(integrator));
        assert!(w < 1e-6, "{integrator:?} and RK4 differ by {w:e}");
    }
    // The default (ESDIRK3(4) at 1e-4 / 1e-6); measured 5.4e-7.
    let default = run(Integrator::default());
    let w = worst(&default);
    assert!(w < 1e-5, "default and RK4 differ by {w:e}");
}

#[test]
fn pcc_singularity_and_bad_input_are_named_errors() {
    let e = Elasticity {
        kappa: 10.0,
        kappa_phi: 10.0,
        kappa_dl: 2000.0,
        d: 5.0,
        d_phi: 5.0,
        d_dl: 20.0,
    };
    let seg = SegmentModel {
        segment: Segment::new(Parametrization::Pcc, 0.098),
        mass_model: MassModel::Distributed,
        mass: 1.0,
        inertia: Vector3::new(3e-4, 3e-4, 0.0),
        elasticity: e,
    };
    let model = Model::new(
        vec![seg],
        vec![],
        Vector3::new(0.0, 0.0, -9.81),
        Some(Actuation::Direct(DMatrix::identity(3, 3))),
        8,
    )
    .expect("valid");
    // Released at a small bend with no input, the arm straightens towards θ = 0.
    let t = twin(model, vec![0.3, 0.01, 0.0], SimSettings::default());
    let err = t
        .run_trial(3, &vec![DVector::zeros(3); t.samples(3.0)], None)
        .expect_err("reaches θ = 0");
    match &err {
        TrialError::PccSingularity {
            iteration,
            segment,
            time,
            ..
        } => assert!(*iteration == 3 && *segment == 0 && *time > 0.0),
        TrialError::Dynamics { iteration, .. } => assert_eq!(*iteration, 3),
        other => panic!("unexpected {other}"),
    }
    assert!(err.to_string().contains("iteration 3"));
    let bad = t
        .run_trial(0, &[DVector::zeros(2)], None)
        .expect_err("wrong input length");
    assert!(
        matches!(
            bad,
            TrialError::InputShape {
                expected_dim: 3,
                ..
            }
        ),
        "{bad}"
    );
}

#[test]
fn noise_and_hits_are_seeded_and_per_iteration() {
    let mut t = twin(rig(5.0, 20.0), vec![0.0; 3], SimSettings::default());
    t.differences = PlantDifferences {
        measurement_noise: vec![1e-3; 3],
        actuator_noise: 1e-2,
        seed: 7,
        hits: vec![Hit {
            iterations: vec![2],
            start: 0.5,
            end: 0.6,
            force: Vector3::new(2.0, 0.0, 0.0),
        }],
        ..PlantDifferences::default()
    };
    let input = vec![DVector::zeros(3); t.samples(1.0)];
    let a = t.run_trial(1, &input, None).expect("trial");
    let b = t.run_trial(1, &input, None).expect("trial");
    let c = t.run_trial(2, &input, None).expect("trial");
    assert_eq!(a, b, "same seed and iteration, same record");
    assert!(a.y != c.y);
    // The hit pushes the tip towards +x in iteration 2 only.
    let k = 60;
    assert!(
        c.q[k][0] - a.q[k][0] > 1e-3,
        "hit moved Δx by {}",
        c.q[k][0] - a.q[k][0]
    );
}
