//! The simulator's parts through its public API: the input map from controller input to
//! actuators (tendon clamp and shortfall), the real-time `Stepper`, and the reference
//! trajectories' analytic derivatives. (Integration tests, not unit tests: a unit-test build
//! recompiles the whole crate at opt-level 3 with `cfg(test)`, 13 s of a cold `cargo test`.)

mod input_map {
    use actuation::TensionLimits;
    use nalgebra::{DMatrix, DVector};
    use sim::InputMap;

    /// The rig twin's tendons: four at ρ = 5 cm, 0°, 90°, 180°, 270°, so `W` has columns
    /// `[−ρ sin β, ρ cos β, −1]` and `P = W⁺` is written out by hand.
    fn rig_tendons(max: f64) -> InputMap {
        let r = 0.05;
        let k = 1.0 / (2.0 * r);
        #[rustfmt::skip]
        let p = DMatrix::from_row_slice(4, 3, &[
            0.0, k, -0.25,
            -k, 0.0, -0.25,
            0.0, -k, -0.25,
            k, 0.0, -0.25,
        ]);
        InputMap::tendons(p, 1.0, TensionLimits { min: 0.1, max }).expect("a valid tendon map")
    }

    #[test]
    fn the_wrench_map_inverts_p() {
        let map = rig_tendons(100.0);
        let w = map.wrench_map().expect("tendons");
        let r = 0.05;
        #[rustfmt::skip]
        let expected = DMatrix::from_row_slice(3, 4, &[
            0.0, -r, 0.0, r,
            r, 0.0, -r, 0.0,
            -1.0, -1.0, -1.0, -1.0,
        ]);
        assert!((&w - expected).norm() < 1e-12, "{w}");
        assert!((w * map.gain(4) - DMatrix::identity(3, 3)).norm() < 1e-12);
        assert!(InputMap::Direct.wrench_map().is_none());
    }

    #[test]
    fn a_tendon_resting_at_its_limit_costs_nothing() {
        // τy = 0.09 N·m takes tendon 3 (180°) from ū = 1 N down to 1 − 0.09/0.1 = 0.1 N, the
        // lower limit; 1e-15 more puts it a hair below, so the clamp acts (by ~1e-14 N).
        let map = rig_tendons(100.0);
        let v = [0.0, 0.09 + 1e-15, 0.0];
        let mut u = [0.0; 4];
        assert!(map.apply(&v, &mut u), "the clamp acts");
        assert_eq!(u[2], 0.1);
        let s = map.shortfall(&v, &u);
        assert!(s.norm() < 1e-12, "{s}");
        assert!(!InputMap::falls_short(&s, &v));
        // Well inside the limits: nothing either.
        let v = [0.01, -0.02, -3.0];
        map.apply(&v, &mut u);
        assert!(!InputMap::falls_short(&map.shortfall(&v, &u), &v));
    }

    #[test]
    fn a_request_beyond_the_limits_falls_short_by_what_the_clamp_removed() {
        let map = rig_tendons(100.0);
        let mut u = [0.0; 4];
        // fz = −440 N asks 1 + 110 = 111 N of every tendon; each gets 100, so the delivered
        // W (u − ū) = [0, 0, −4 · 99] and the shortfall is [0, 0, −440 + 396] = [0, 0, −44].
        let v = [0.0, 0.0, -440.0];
        map.apply(&v, &mut u);
        assert_eq!(u, [100.0; 4]);
        let s = map.shortfall(&v, &u);
        assert!((s - DVector::from_column_slice(&[0.0, 0.0, -44.0])).norm() < 1e-9);
        assert!(InputMap::falls_short(&map.shortfall(&v, &u), &v));
        // τx = 20 N·m asks ±200 N of tendons 2 and 4. The saturated drive of the PD baseline
        // clamps: u = [1, 0.1, 1, 100], so u − ū = [0, −0.9, 0, 99], W (u − ū) =
        // [0.05 · 99.9, 0, −98.1] and the shortfall is [20 − 4.995, 0, 98.1].
        let v = [20.0, 0.0, 0.0];
        map.apply_saturating(&v, &mut u);
        assert_eq!(u, [1.0, 0.1, 1.0, 100.0]);
        let clamped = map.shortfall(&v, &u);
        let expected = DVector::from_column_slice(&[15.005, 0.0, 98.1]);
        assert!((&clamped - &expected).norm() < 1e-9, "{clamped}");
        // The learning's map gives the most moment the limits allow, tendon 4 at 100 N and
        // the others at their minimum (τx = 0.05 · 99.9), and falls short by less in the
        // tension metric (W Wᵀ)⁻¹ = diag(200, 200, 1/4).
        map.apply(&v, &mut u);
        assert_eq!(u, [0.1, 0.1, 0.1, 100.0]);
        let s = map.shortfall(&v, &u);
        assert!(InputMap::falls_short(&s, &v));
        let metric = |s: &DVector<f64>| 200.0 * (s[0] * s[0] + s[1] * s[1]) + s[2] * s[2] / 4.0;
        assert!(metric(&s) < metric(&clamped), "{s} vs {clamped}");
    }

    #[test]
    fn direct_actuation_never_falls_short() {
        let v = [1e6, -1e6, 3.0];
        let mut u = [0.0; 3];
        assert!(!InputMap::Direct.apply(&v, &mut u));
        let s = InputMap::Direct.shortfall(&v, &u);
        assert_eq!(s.norm(), 0.0);
        assert!(!InputMap::falls_short(&s, &v));
    }
}

mod stepper {
    use actuation::Actuation;
    use dynamics::{Elasticity, MassModel, Model, SegmentModel};
    use kinematics::{Parametrization, Segment};
    use nalgebra::{DMatrix, Vector3};
    use sim::{StepSettings, Stepper};

    fn arm() -> Model {
        let e = Elasticity {
            kappa: 10.0,
            kappa_phi: 0.0,
            kappa_dl: 1e4,
            d: 5.0,
            d_phi: 0.0,
            d_dl: 100.0,
        };
        let seg = SegmentModel {
            segment: Segment::new(Parametrization::DeltaPcc { d_delta: 1.0 }, 0.098),
            mass_model: MassModel::Distributed,
            mass: 1.0,
            inertia: Vector3::new(3e-4, 3e-4, 0.0),
            elasticity: e,
        };
        let act = Actuation::Direct(DMatrix::identity(3, 3));
        Model::new(
            vec![seg],
            vec![],
            Vector3::new(0.0, 0.0, 9.81),
            Some(act),
            8,
        )
        .expect("valid")
    }

    /// Many short steps reach the same state as one long one (the emulator's chunking does not
    /// change the physics), and a constant torque settles at the static bend τ/κ.
    #[test]
    fn short_steps_equal_one_long_step_and_settle_statically() {
        let u = [0.5, 0.0, 0.0];
        let mut one = Stepper::new(arm(), &[0.0; 3], StepSettings::default());
        let mut many = one.clone();
        one.advance(2.0, &u, Vector3::zeros()).expect("regular");
        for _ in 0..1000 {
            many.advance(2e-3, &u, Vector3::zeros()).expect("regular");
        }
        for (a, b) in one.q().iter().zip(many.q()) {
            assert!((a - b).abs() < 1e-5, "{:?} vs {:?}", one.q(), many.q());
        }
        let mut settled = one.clone();
        settled.advance(8.0, &u, Vector3::zeros()).expect("regular");
        // Δx = τ/κ up to gravity's small share at this bend (hanging: gravity straightens).
        assert!((settled.q()[0] - 0.05).abs() < 0.01, "{:?}", settled.q());
        assert!((many.time() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn wrong_input_count_is_an_error_and_keeps_the_state() {
        let mut s = Stepper::new(arm(), &[0.01, 0.0, 0.0], StepSettings::default());
        let before = s.q().to_vec();
        assert!(s.advance(0.01, &[1.0], Vector3::zeros()).is_err());
        assert_eq!(s.q(), &before[..]);
    }
}

mod trajectory {
    use nalgebra::DVector;
    use sim::Trajectory;

    fn lissajous() -> Trajectory {
        let v = |x: [f64; 3]| DVector::from_column_slice(&x);
        Trajectory::Lissajous {
            start: v([0.01, -0.02, 0.1]),
            centre: v([0.0, 0.0, -0.01]),
            amplitude: v([0.025, 0.025, 0.004]),
            frequency: v([0.5, 0.5, 1.0]),
            phase: v([0.0, std::f64::consts::FRAC_PI_2, 0.3]),
            ramp: 1.5,
            duration: 7.5,
        }
    }

    #[test]
    fn lissajous_derivatives_are_the_derivatives() {
        let traj = lissajous();
        let h = 1e-5;
        // Inside the ramp (0 … 1.5 s), at its end, and on the periodic part.
        for k in 1..60 {
            let t = 0.123 * f64::from(k);
            let (_, v, a) = traj.sample(t);
            let (yp, vp, _) = traj.sample(t + h);
            let (ym, vm, _) = traj.sample(t - h);
            let dv = ((&yp - &ym) / (2.0 * h) - &v).amax();
            let da = ((&vp - &vm) / (2.0 * h) - &a).amax();
            assert!(dv < 1e-9, "t = {t}: ẏ off by {dv}");
            assert!(da < 1e-7, "t = {t}: ÿ off by {da}");
        }
    }

    #[test]
    fn lissajous_starts_at_rest_on_start_and_closes_after_the_ramp() {
        let traj = lissajous();
        let (y0, v0, a0) = traj.sample(0.0);
        assert_eq!(y0, DVector::from_column_slice(&[0.01, -0.02, 0.1]));
        assert!(v0.amax() + a0.amax() < 1e-15, "from rest");
        assert_eq!(traj.start(), y0);
        assert_eq!(traj.dim(), 3);
        // Base frequency 0.5 Hz: the path repeats every 2 s once the ramp is over.
        for k in 0..40 {
            let t = 1.5 + 0.1 * f64::from(k);
            let (y, v, a) = traj.sample(t);
            let (y2, v2, a2) = traj.sample(t + 2.0);
            assert!((&y2 - &y).amax() < 1e-12, "t = {t}");
            assert!((&v2 - &v).amax() < 1e-11 && (&a2 - &a).amax() < 1e-10);
        }
        // A circle of radius 25 mm in x–y around start + centre.
        let (y, _, _) = traj.sample(4.2);
        let r = ((y[0] - 0.01).powi(2) + (y[1] + 0.02).powi(2)).sqrt();
        assert!((r - 0.025).abs() < 1e-12);
    }

    #[test]
    fn minimum_jerk_derivatives_are_the_derivatives() {
        let traj = Trajectory::MinimumJerk {
            from: DVector::from_vec(vec![0.0, 0.02, 0.0]),
            to: DVector::from_vec(vec![1.0, 3.1, -0.05]),
            duration: 5.0,
        };
        let h = 1e-5;
        for t in [0.3, 1.7, 2.5, 4.9] {
            let (_, v, a) = traj.sample(t);
            let (yp, vp, _) = traj.sample(t + h);
            let (ym, vm, _) = traj.sample(t - h);
            assert!(((&yp - &ym) / (2.0 * h) - &v).amax() < 1e-8);
            assert!(((&vp - &vm) / (2.0 * h) - &a).amax() < 1e-7);
        }
        let (y0, v0, a0) = traj.sample(0.0);
        let (yf, vf, af) = traj.sample(5.0);
        assert!((y0[1] - 0.02).abs() < 1e-15 && (yf[1] - 3.1).abs() < 1e-15);
        assert!(
            v0.amax() + a0.amax() + vf.amax() + af.amax() < 1e-12,
            "rest to rest"
        );
    }

    #[test]
    fn waypoints_pass_every_point_at_rest() {
        let p = |a: f64| DVector::from_vec(vec![a, -a]);
        let traj = Trajectory::Waypoints {
            points: vec![p(0.0), p(1.0), p(0.0), p(-2.0), p(0.0)],
            duration: 30.0,
        };
        for (k, want) in [
            (0.0, 0.0),
            (7.5, 1.0),
            (15.0, 0.0),
            (22.5, -2.0),
            (30.0, 0.0),
        ] {
            let (y, v, _) = traj.sample(k);
            assert!((y[0] - want).abs() < 1e-12 && v.amax() < 1e-12, "t = {k}");
        }
    }
}
