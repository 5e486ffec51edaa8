//! Physics invariants over random robots and configurations (proptest).

use actuation::{Actuation, Tendons};
use dynamics::{
    Data, Elasticity, MassModel, Model, Payload, SegmentModel, actuation_matrix, bias,
    coriolis_matrix, energy, forward_dynamics, gravity_energy, gravity_force, mass_matrix,
    mass_matrix_rate,
};
use kinematics::{FramePoint, Parametrization, Segment};
use nalgebra::{DMatrix, DVector, Vector3};
use num_dual::Dual64;
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    model: Model,
    q: Vec<f64>,
    qdot: Vec<f64>,
    u: Vec<f64>,
}

fn parametrization() -> impl Strategy<Value = Parametrization> {
    prop_oneof![
        Just(Parametrization::Pcc),
        (0usize..=5).prop_map(|order| Parametrization::Poly { order }),
        (0.5..2.0f64).prop_map(|d_delta| Parametrization::DeltaPcc { d_delta }),
    ]
}

fn segment() -> impl Strategy<Value = SegmentModel> {
    (
        parametrization(),
        prop_oneof![Just(MassModel::Distributed), Just(MassModel::Tip)],
        0.05..0.5f64,
        0.1..2.0f64,
        (1e-5..1e-2f64, 1e-5..1e-2f64, 0.0..1e-3f64),
        (1.0..20.0f64, 1.0..20.0f64, 500.0..3000.0f64),
        (0.5..10.0f64, 0.5..10.0f64, 5.0..30.0f64),
    )
        // One rigid tip body cannot give inertia to every mode of a Poly segment of order ≥ 2
        // (M is then singular, as physics says), so tip masses go on 3-coordinate segments.
        .prop_map(
            |(
                p,
                mass_model,
                length,
                mass,
                (ixx, iyy, izz),
                (kappa, kappa_phi, kappa_dl),
                (d, d_phi, d_dl),
            )| SegmentModel {
                segment: Segment::new(p, length),
                mass_model: if p.dof() > 3 {
                    MassModel::Distributed
                } else {
                    mass_model
                },
                mass,
                inertia: Vector3::new(ixx, iyy, izz),
                elasticity: Elasticity {
                    kappa,
                    kappa_phi,
                    kappa_dl,
                    d,
                    d_phi,
                    d_dl,
                },
            },
        )
}

/// A coordinate value away from the Pcc singularity: bends have |θ| ≥ 0.2 rad.
fn coordinate(p: Parametrization, k: usize, n: usize) -> BoxedStrategy<f64> {
    let last = k + 1 == n;
    match p {
        _ if last => (-0.02..0.02f64).boxed(),
        Parametrization::Pcc | Parametrization::Poly { .. } if k == 0 => (-3.0..3.0f64).boxed(),
        Parametrization::Pcc => prop_oneof![(-2.0..-0.2f64), (0.2..2.0f64)].boxed(),
        Parametrization::Poly { .. } if k == 1 => {
            prop_oneof![(-2.0..-0.2f64), (0.2..2.0f64)].boxed()
        }
        Parametrization::Poly { .. } => (-0.5..0.5f64).boxed(),
        Parametrization::DeltaPcc { .. } => (-1.5..1.5f64).boxed(),
    }
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(segment(), 1..=3),
        (-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64),
        0.0..0.3f64,
        any::<bool>(),
    )
        .prop_flat_map(|(segments, (gx, gy, gz), payload, tendons)| {
            let nseg = segments.len();
            let actuation = if tendons {
                Some(Actuation::TipTendons(Tendons::evenly_spaced(
                    4,
                    0.02,
                    nseg - 1,
                )))
            } else {
                None
            };
            let payloads = vec![Payload {
                mass: payload,
                segment: nseg - 1,
                s: 1.0,
            }];
            let model = Model::new(
                segments.clone(),
                payloads,
                Vector3::new(gx, gy, gz),
                actuation,
                8,
            )
            .expect("valid random robot");
            let q: Vec<BoxedStrategy<f64>> = segments
                .iter()
                .flat_map(|s| {
                    let p = s.segment.parametrization();
                    let n = p.dof();
                    (0..n).map(move |k| coordinate(p, k, n))
                })
                .collect();
            let n = model.dof();
            let m = model.inputs();
            (
                Just(model),
                q,
                prop::collection::vec(-2.0..2.0f64, n),
                prop::collection::vec(0.0..5.0f64, m),
            )
        })
        .prop_map(|(model, q, qdot, u)| Case { model, q, qdot, u })
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / a.amax().max(b.amax()).max(1e-300)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite(c in case()) {
        let mut data = Data::<f64>::new(&c.model);
        let m = mass_matrix(&c.model, &mut data, &c.q).clone();
        prop_assert!(rel(&m, &m.transpose()) < 1e-15);
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
    }

    #[test]
    fn mdot_minus_two_c_is_skew(c in case()) {
        let mdot = mass_matrix_rate(&c.model, &c.q, &c.qdot);
        let cm = coriolis_matrix(&c.model, &c.q, &c.qdot);
        let n = &mdot - &cm * 2.0;
        let scale = mdot.amax().max(cm.amax()).max(1e-300);
        // Round-off: typically 1e-14, worst 1.2e-12 seen in 6·10⁴ random robots (both Ṁ and C sum
        // dual-number derivatives of M over every body); one wrong Christoffel term gives O(1).
        let asymmetry = (&n + n.transpose()).amax() / scale;
        prop_assert!(asymmetry < 1e-11, "‖N + Nᵀ‖/scale = {asymmetry:e}, scale {scale:e}");
    }

    #[test]
    fn direct_coriolis_product_equals_christoffel_matrix_times_velocity(c in case()) {
        let mut data = Data::<f64>::new(&c.model);
        bias(&c.model, &mut data, &c.q, &c.qdot);
        let direct = data.coriolis.clone();
        let christoffel = coriolis_matrix(&c.model, &c.q, &c.qdot) * DVector::from_column_slice(&c.qdot);
        let scale = direct.amax().max(christoffel.amax()).max(1e-300);
        prop_assert!((&direct - &christoffel).amax() / scale < 1e-10, "{direct} vs {christoffel}");
    }

    #[test]
    fn gravity_is_the_gradient_of_the_gravity_energy(c in case()) {
        let mut data = Data::<f64>::new(&c.model);
        let g = gravity_force(&c.model, &mut data, &c.q).clone();
        let mut dual_data = Data::<Dual64>::new(&c.model);
        let n = c.q.len();
        let grad = DVector::from_fn(n, |k, _| {
            let q: Vec<Dual64> = c.q.iter().enumerate().map(|(i, &x)| if i == k { Dual64::from(x).derivative() } else { Dual64::from(x) }).collect();
            gravity_energy(&c.model, &mut dual_data, &q).eps
        });
        prop_assert!((&g - &grad).amax() / g.amax().max(1e-12) < 1e-12);
    }

    #[test]
    fn jacobians_equal_central_differences_of_the_pose(c in case()) {
        let chain = c.model.chain();
        let last = chain.segments().len() - 1;
        for (segment, s) in [(0, 0.37), (last, 1.0)] {
            let jac = chain.jacobian(&c.q, segment, s);
            let h = 1e-6;
            for k in 0..c.q.len() {
                let (mut qp, mut qm) = (c.q.clone(), c.q.clone());
                qp[k] += h;
                qm[k] -= h;
                let (pp, pm) = (chain.pose(&qp, segment, s), chain.pose(&qm, segment, s));
                let dp = (pp.position - pm.position) / (2.0 * h);
                let dr = (pp.rotation - pm.rotation) / (2.0 * h);
                let omega = kinematics::vee_of_skew_part(&(dr * chain.pose(&c.q, segment, s).rotation.transpose()));
                for r in 0..3 {
                    prop_assert!((jac[(r, k)] - dp[r]).abs() < 1e-7, "linear ({r},{k})");
                    prop_assert!((jac[(r + 3, k)] - omega[r]).abs() < 1e-7, "angular ({r},{k})");
                }
            }
        }
    }

    #[test]
    fn frame_pass_agrees_with_the_jacobian_and_its_rate(c in case()) {
        // The allocation-free pass: same J as the autodiff Jacobian, J q̇ as velocity, and a bias
        // acceleration equal to the central difference of J(q) q̇ along q̇.
        let chain = c.model.chain();
        let last = chain.segments().len() - 1;
        let point = FramePoint { segment: last, s: 0.8 };
        let mut data = chain.frames_data::<f64>(&[point]);
        chain.update_frames(&mut data, &c.q, Some(&c.qdot));
        let f = &data.frames()[0];
        let jac = chain.jacobian(&c.q, last, 0.8);
        let qd = DVector::from_column_slice(&c.qdot);
        let v = &jac * &qd;
        let h = 1e-6;
        let shifted = |sign: f64| {
            let q: Vec<f64> = c.q.iter().zip(&c.qdot).map(|(x, v)| x + sign * h * v).collect();
            chain.jacobian(&q, last, 0.8) * &qd
        };
        let jdot_qdot = (shifted(1.0) - shifted(-1.0)) / (2.0 * h);
        for r in 0..3 {
            for k in 0..c.q.len() {
                prop_assert!((f.jacobian_linear[k][r] - jac[(r, k)]).abs() < 1e-13);
                prop_assert!((f.jacobian_angular[k][r] - jac[(r + 3, k)]).abs() < 1e-13);
            }
            prop_assert!((f.linear_velocity[r] - v[r]).abs() < 1e-12 * (1.0 + v.amax()));
            prop_assert!((f.angular_velocity[r] - v[r + 3]).abs() < 1e-12 * (1.0 + v.amax()));
            let scale = 1.0 + jdot_qdot.amax();
            prop_assert!((f.linear_bias[r] - jdot_qdot[r]).abs() < 1e-6 * scale);
            prop_assert!((f.angular_bias[r] - jdot_qdot[r + 3]).abs() < 1e-6 * scale);
        }
    }

    #[test]
    fn recursive_algorithms_equal_the_reference(
        c in case(),
        wrench in prop::array::uniform6(-3.0..3.0f64),
        xi_scale in -1.0..1.0f64,
    ) {
        let model = &c.model;
        let n = model.dof();
        let (mut data, mut reference) = (Data::<f64>::new(model), Data::<f64>::new(model));
        let m = mass_matrix(model, &mut data, &c.q).clone();
        // Both are backward stable: a solve with M may differ by cond(M) ε between them.
        let eigen = m.clone().symmetric_eigenvalues();
        let condition = eigen.max() / eigen.min();
        let close = |a: &DMatrix<f64>, b: &DMatrix<f64>, what: &str| {
            let r = rel(a, b);
            let solved = what.contains('̈');
            let tolerance = if solved { 1e-12f64.max(condition * 1e-15) } else { 1e-12 };
            prop_assert!(r < tolerance, "{what}: relative difference {r:e}, cond(M) {condition:e}\n{a}{b}");
            Ok(())
        };
        close(&m, dynamics::reference::mass_matrix(model, &mut reference, &c.q), "M")?;
        let nb = DMatrix::from_column_slice(n, 1, bias(model, &mut data, &c.q, &c.qdot).as_slice());
        let nr = DMatrix::from_column_slice(n, 1, dynamics::reference::bias(model, &mut reference, &c.q, &c.qdot).as_slice());
        close(&nb, &nr, "n")?;
        let as_col = |v: &DVector<f64>| DMatrix::from_column_slice(v.len(), 1, v.as_slice());
        close(&as_col(&data.coriolis), &as_col(&reference.coriolis), "C q̇")?;
        close(&as_col(&data.gravity), &as_col(&reference.gravity), "G")?;
        let g = as_col(gravity_force(model, &mut data, &c.q));
        close(&g, &as_col(dynamics::reference::gravity_force(model, &mut reference, &c.q)), "G alone")?;
        let a = actuation_matrix(model, &mut data, &c.q).clone();
        close(&a, dynamics::reference::actuation_matrix(model, &mut reference, &c.q), "A")?;
        dynamics::terms(model, &mut data, &c.q, &c.qdot);
        close(&data.mass_matrix, &m, "M of terms")?;
        close(&as_col(&data.bias), &nr, "n of terms")?;
        let tip = dynamics::TipWrench {
            force: Vector3::new(wrench[0], wrench[1], wrench[2]),
            moment: Vector3::new(wrench[3], wrench[4], wrench[5]) * 0.1,
        };
        let xi: Vec<f64> = (0..n).map(|i| xi_scale * (i as f64 + 1.0).sin()).collect();
        let fast = dynamics::forward_dynamics_forced(model, &mut data, &c.q, &c.qdot, &c.u, Some(&tip), Some(&xi));
        let slow = dynamics::reference::forward_dynamics_forced(model, &mut reference, &c.q, &c.qdot, &c.u, Some(&tip), Some(&xi));
        match (fast, slow) {
            (Ok(x), Ok(y)) => close(&as_col(x), &as_col(y), "q̈")?,
            (x, y) => prop_assert!(false, "{x:?} vs {y:?}"),
        }
        // Through a dual number as well: ∂q̈/∂q along a direction.
        let (mut dual, mut dual_reference) = (Data::<Dual64>::new(model), Data::<Dual64>::new(model));
        let qd: Vec<Dual64> = c.q.iter().enumerate().map(|(i, &x)| Dual64::new(x, (i as f64 * 0.7).cos())).collect();
        let vd: Vec<Dual64> = c.qdot.iter().map(|&x| Dual64::from(x)).collect();
        let ud: Vec<Dual64> = c.u.iter().map(|&x| Dual64::from(x)).collect();
        let x = forward_dynamics(model, &mut dual, &qd, &vd, &ud, None).map(|a| a.map(|x| x.eps));
        let y = dynamics::reference::forward_dynamics(model, &mut dual_reference, &qd, &vd, &ud, None).map(|a| a.map(|x| x.eps));
        match (x, y) {
            (Ok(x), Ok(y)) => close(&as_col(&x), &as_col(&y), "∂q̈")?,
            (x, y) => prop_assert!(false, "{x:?} vs {y:?}"),
        }
    }

    #[test]
    fn power_balance_of_forward_dynamics(c in case()) {
        // Along the motion q̈ = FD(q, q̇, u): dE/dt = q̇ᵀ (A u − D q̇), E = T + U_g + U_e.
        let model = &c.model;
        let mut data = Data::<f64>::new(model);
        let qddot = match forward_dynamics(model, &mut data, &c.q, &c.qdot, &c.u, None) {
            Ok(a) => a.clone(),
            Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
        };
        let a = actuation_matrix(model, &mut data, &c.q).clone();
        let qd = DVector::from_column_slice(&c.qdot);
        let u = DVector::from_column_slice(&c.u);
        let supplied = if c.u.is_empty() { 0.0 } else { qd.dot(&(&a * &u)) };
        let dissipated = qd.dot(&(model.damping() * &qd));
        let mut dual = Data::<Dual64>::new(model);
        let q: Vec<Dual64> = c.q.iter().zip(&c.qdot).map(|(&x, &v)| Dual64::new(x, v)).collect();
        let v: Vec<Dual64> = c.qdot.iter().zip(qddot.iter()).map(|(&x, &acc)| Dual64::new(x, acc)).collect();
        let de_dt = energy(model, &mut dual, &q, &v).total().eps;
        let scale = supplied.abs() + dissipated.abs() + 1e-9;
        prop_assert!((de_dt - (supplied - dissipated)).abs() / scale < 1e-8, "dE/dt {de_dt} vs {}", supplied - dissipated);
    }
}

/// ΔPCC equals PCC through `Δx = θ d cos φ`, `Δy = θ d sin φ` (θ ≠ 0): same poses, and the
/// PCC mass matrix is the pull-back `Fᵀ M_Δ F` of the ΔPCC one, `F = ∂(Δx, Δy, δL)/∂(φ, θ, δL)`.
#[test]
fn delta_pcc_is_pcc_through_the_coordinate_map() {
    let build = |p| {
        upright_chain(
            p,
            0.098,
            1.0,
            Vector3::new(3e-4, 2e-4, 1e-5),
            elastic(10.0, 0.0, 2000.0, 5.0, 0.0, 20.0),
            1,
        )
    };
    let d = 1.7;
    let pcc = build(Parametrization::Pcc);
    let delta = build(Parametrization::DeltaPcc { d_delta: d });
    for &(phi, theta, dl) in &[(0.3, 0.9, 0.001), (-2.0, 0.2, -0.003), (2.8, 1.4, 0.0)] {
        let qp = [phi, theta, dl];
        let qd = [theta * d * f64::cos(phi), theta * d * f64::sin(phi), dl];
        let f = DMatrix::from_row_slice(
            3,
            3,
            &[
                -theta * d * f64::sin(phi),
                d * f64::cos(phi),
                0.0,
                theta * d * f64::cos(phi),
                d * f64::sin(phi),
                0.0,
                0.0,
                0.0,
                1.0,
            ],
        );
        let (a, b) = (pcc.chain().tip_pose(&qp), delta.chain().tip_pose(&qd));
        assert!(
            (a.position - b.position).norm() < 1e-15 && (a.rotation - b.rotation).norm() < 1e-15
        );
        let mp = mass_matrix(&pcc, &mut Data::new(&pcc), &qp).clone();
        let md = mass_matrix(&delta, &mut Data::new(&delta), &qd).clone();
        assert!(rel(&mp, &(f.transpose() * md * &f)) < 1e-13);
        let gp = gravity_energy(&pcc, &mut Data::new(&pcc), &qp);
        let gd = gravity_energy(&delta, &mut Data::new(&delta), &qd);
        assert!((gp - gd).abs() < 1e-15);
    }
}

/// The closed-form PCC segment and the same segment as `Poly { order: 0 }` (whose position is a
/// Gauss–Legendre quadrature of the tangent) give the same dynamics.
#[test]
fn pcc_closed_form_and_poly0_quadrature_give_the_same_dynamics() {
    let build = |p| {
        upright_chain(
            p,
            0.3,
            0.25,
            Vector3::new(5e-3, 5e-3, 0.0),
            elastic(10.0, 10.0, 1000.0, 5.0, 5.0, 10.0),
            2,
        )
    };
    let (a, b) = (
        build(Parametrization::Pcc),
        build(Parametrization::Poly { order: 0 }),
    );
    let q = [0.7, 1.9, 0.004, -1.2, 0.6, -0.01];
    let qd = [0.3, -0.8, 0.1, 1.1, 0.4, -0.2];
    let (mut da, mut db) = (Data::new(&a), Data::new(&b));
    let (na, nb) = (
        bias(&a, &mut da, &q, &qd).clone(),
        bias(&b, &mut db, &q, &qd).clone(),
    );
    assert!((&na - &nb).amax() / na.amax() < 1e-13);
    let (ma, mb) = (
        mass_matrix(&a, &mut da, &q).clone(),
        mass_matrix(&b, &mut db, &q).clone(),
    );
    assert!(rel(&ma, &mb) < 1e-13);
}

/// Straight `Pcc` has no inertia in φ: forward dynamics reports the singularity, and ΔPCC at
/// the same straight pose is regular and finite.
#[test]
fn pcc_singularity_is_reported_and_delta_pcc_is_regular_through_it() {
    let build = |p| {
        upright_chain(
            p,
            0.098,
            1.0,
            Vector3::new(3e-4, 3e-4, 0.0),
            elastic(10.0, 10.0, 2000.0, 5.0, 5.0, 20.0),
            1,
        )
    };
    let pcc = build(Parametrization::Pcc);
    let err = forward_dynamics(&pcc, &mut Data::new(&pcc), &[0.0; 3], &[0.0; 3], &[], None)
        .expect_err("singular");
    assert!(matches!(err, dynamics::DynamicsError::SingularMass { .. }));
    let delta = build(Parametrization::DeltaPcc { d_delta: 1.0 });
    let mut data = Data::<f64>::new(&delta);
    for q in [[0.0, 0.0, 0.0], [1e-9, -1e-9, 0.0], [1e-4, 0.0, 0.0]] {
        let a =
            forward_dynamics(&delta, &mut data, &q, &[0.1, -0.2, 0.0], &[], None).expect("regular");
        assert!(a.iter().all(|x| x.is_finite()));
    }
    // And smooth: a 1e-7 step off straight changes q̈ (≈ 10³ here, stiff damping) by a relative
    // amount of the order of the step times the Lipschitz constant, not by a jump.
    let a0 = forward_dynamics(&delta, &mut data, &[0.0; 3], &[0.1, -0.2, 0.0], &[], None)
        .expect("regular")
        .clone();
    let a1 = forward_dynamics(
        &delta,
        &mut data,
        &[1e-7, 0.0, 0.0],
        &[0.1, -0.2, 0.0],
        &[],
        None,
    )
    .expect("regular")
    .clone();
    assert!((&a0 - &a1).amax() < 1e-5 * a0.amax(), "{a0} {a1}");
}

/// `count` identical distributed-mass segments standing up, unactuated.
fn upright_chain(
    p: Parametrization,
    length: f64,
    mass: f64,
    inertia: Vector3<f64>,
    elasticity: Elasticity,
    count: usize,
) -> Model {
    let seg = SegmentModel {
        segment: Segment::new(p, length),
        mass_model: MassModel::Distributed,
        mass,
        inertia,
        elasticity,
    };
    Model::new(
        vec![seg; count],
        vec![],
        Vector3::new(0.0, 0.0, -9.81),
        None,
        8,
    )
    .expect("valid")
}

fn elastic(kappa: f64, kappa_phi: f64, kappa_dl: f64, d: f64, d_phi: f64, d_dl: f64) -> Elasticity {
    Elasticity {
        kappa,
        kappa_phi,
        kappa_dl,
        d,
        d_phi,
        d_dl,
    }
}

/// A long mixed chain (12 segments: Pcc, ΔPCC, Poly, tip masses, payloads mid-segment and at a
/// tip, tendons ending mid-chain): the recursive algorithms equal the reference, and their
/// q̈ solves the reference's `M q̈ = f` to round-off.
#[test]
fn recursive_algorithms_equal_the_reference_on_a_long_mixed_chain() {
    let kinds = [
        (Parametrization::Pcc, MassModel::Distributed),
        (
            Parametrization::DeltaPcc { d_delta: 1.0 },
            MassModel::Distributed,
        ),
        (Parametrization::Poly { order: 1 }, MassModel::Distributed),
        (Parametrization::DeltaPcc { d_delta: 0.7 }, MassModel::Tip),
    ];
    let segments: Vec<SegmentModel> = (0..12)
        .map(|i| {
            let (p, mass_model) = kinds[i % kinds.len()];
            SegmentModel {
                segment: Segment::new(p, 0.05 + 0.01 * (i % 3) as f64),
                mass_model,
                mass: 0.05 + 0.01 * i as f64,
                inertia: Vector3::new(2e-4, 3e-4, 1e-5),
                elasticity: elastic(10.0, 8.0, 1500.0, 3.0, 2.0, 15.0),
            }
        })
        .collect();
    let payloads = vec![
        Payload {
            mass: 0.1,
            segment: 3,
            s: 0.5,
        },
        Payload {
            mass: 0.2,
            segment: 11,
            s: 1.0,
        },
    ];
    let model = Model::new(
        segments,
        payloads,
        Vector3::new(1.0, -2.0, -9.5),
        Some(Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 7))),
        8,
    )
    .expect("valid chain");
    let n = model.dof();
    let mut q = Vec::with_capacity(n);
    for (i, seg) in model.chain().segments().iter().enumerate() {
        let k = seg.dof();
        for c in 0..k {
            let phase = (3 * i + c) as f64;
            q.push(match seg.parametrization() {
                _ if c + 1 == k => 0.004 * phase.cos(),
                Parametrization::Pcc if c == 1 => 0.4 + 0.3 * phase.sin().abs(),
                Parametrization::Poly { .. } if c == 1 => 0.5 + 0.2 * phase.sin().abs(),
                _ => 0.6 * phase.sin(),
            });
        }
    }
    let qdot: Vec<f64> = (0..n).map(|i| 0.8 * (0.3 * i as f64).cos()).collect();
    let u = [1.0, 0.5, 2.0, 0.2];
    let (mut fast, mut slow) = (Data::<f64>::new(&model), Data::<f64>::new(&model));
    let m = mass_matrix(&model, &mut fast, &q).clone();
    assert!(rel(&m, dynamics::reference::mass_matrix(&model, &mut slow, &q)) < 1e-12);
    let nb = bias(&model, &mut fast, &q, &qdot).clone();
    let nr = dynamics::reference::bias(&model, &mut slow, &q, &qdot).clone();
    assert!((&nb - &nr).amax() / nr.amax() < 1e-12, "{nb} {nr}");
    let a = actuation_matrix(&model, &mut fast, &q).clone();
    assert!(
        rel(
            &a,
            dynamics::reference::actuation_matrix(&model, &mut slow, &q)
        ) < 1e-12
    );
    let tip = dynamics::TipWrench {
        force: Vector3::new(0.3, -0.1, 0.5),
        moment: Vector3::new(0.01, 0.02, -0.01),
    };
    let x = forward_dynamics(&model, &mut fast, &q, &qdot, &u, Some(&tip))
        .expect("regular")
        .clone();
    let y = dynamics::reference::forward_dynamics(&model, &mut slow, &q, &qdot, &u, Some(&tip))
        .expect("regular")
        .clone();
    let f = &slow.mass_matrix * &y;
    let residual = (&slow.mass_matrix * &x - &f).amax() / f.amax();
    assert!(residual < 1e-12, "residual {residual:e}");
    let eigen = slow.mass_matrix.clone().symmetric_eigenvalues();
    let condition = eigen.max() / eigen.min();
    let e = (&x - &y).amax() / y.amax();
    assert!(
        e < 1e-12f64.max(condition * 1e-15),
        "q̈ differs by {e:e}, cond(M) {condition:e}"
    );
}
