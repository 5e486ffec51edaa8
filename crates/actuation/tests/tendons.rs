//! Tendon actuation through the public API: `P` inverts the wrench map, tip and routed tendons
//! agree where they must, the tension distribution meets what it can within the limits and
//! reports what it cannot, and `A(q)` is the virtual work of the tip forces. (Integration
//! tests: a unit-test build would compile the crate again at opt-level 3.)

use actuation::{Actuation, ActuationError, Tendons, TensionLimits};
use kinematics::{Chain, Parametrization, Segment};
use nalgebra::DMatrix;
use proptest::prelude::*;

fn one_segment(p: Parametrization) -> Chain {
    Chain::new(vec![Segment::new(p, 0.098)])
}

#[test]
fn p_mapping_inverts_the_wrench_map() {
    let act = Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 0));
    let p = act.p_mapping().expect("tendons have P");
    let Actuation::TipTendons(t) = &act else {
        unreachable!()
    };
    let wp = t.wrench_map() * p;
    assert!((wp - DMatrix::<f64>::identity(3, 3)).norm() < 1e-12);
}

#[test]
fn tip_tendons_at_the_straight_pose_match_routed_tendons() {
    // Straight ΔPCC: a tendon's tip force and its routed length give the same bending action.
    let chain = one_segment(Parametrization::DeltaPcc { d_delta: 1.0 });
    let t = Tendons::evenly_spaced(4, 0.02, 0);
    let tip = Actuation::TipTendons(t.clone()).matrix(&chain, &[0.0, 0.0, 0.0]);
    let routed = Actuation::RoutedTendons(t).matrix(&chain, &[0.0, 0.0, 0.0]);
    assert!((tip - routed).norm() < 1e-12);
}

#[test]
fn tendon_on_plus_x_bends_towards_plus_x_and_compresses() {
    let chain = one_segment(Parametrization::DeltaPcc { d_delta: 1.0 });
    let a =
        Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 0)).matrix(&chain, &[0.0, 0.0, 0.0]);
    assert!(a[(0, 0)] > 0.0, "pull at β = 0 drives Δx up");
    assert!(a[(2, 0)] < 0.0, "every pull shortens the segment");
}

#[test]
fn bad_set_ups_are_rejected() {
    let chain = one_segment(Parametrization::Pcc);
    assert!(
        Actuation::TipTendons(Tendons::evenly_spaced(2, 0.02, 0))
            .validate(&chain)
            .is_err()
    );
    assert!(
        Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 3))
            .validate(&chain)
            .is_err()
    );
    assert!(
        Actuation::TipTendons(Tendons::evenly_spaced(4, 0.0, 0))
            .validate(&chain)
            .is_err()
    );
    assert!(
        Actuation::Direct(DMatrix::zeros(2, 3))
            .validate(&chain)
            .is_err()
    );
    let act = Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 0));
    assert!(matches!(
        act.distribute(&[0.0, 0.0], TensionLimits { min: 0.1, max: 1.0 }),
        Err(ActuationError::RequestLength { .. })
    ));
    assert!(matches!(
        act.distribute(&[0.0; 3], TensionLimits { min: 2.0, max: 1.0 }),
        Err(ActuationError::Limits { .. })
    ));
}

#[test]
fn an_unreachable_request_is_saturated_and_reported() {
    let act = Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 0));
    let limits = TensionLimits { min: 0.5, max: 5.0 };
    // Pushing (fz > 0) is impossible for tendons that only pull.
    let out = act
        .distribute(&[0.0, 0.0, 3.0], limits)
        .expect("valid request");
    assert!(out.saturated());
    assert!(out.tensions.iter().all(|&u| (0.5..=5.0).contains(&u)));
    assert!(out.at_min.iter().all(|&b| b));
    // A bending moment above 2·ρ·u_max cannot be met either.
    let out = act
        .distribute(&[0.0, 0.5, -10.0], limits)
        .expect("valid request");
    assert!(out.saturated() && out.at_max.iter().any(|&b| b));
}

proptest! {
    #[test]
    fn reachable_requests_are_met_within_bounds(tau_x in -0.05..0.05f64, tau_y in -0.05..0.05f64, extra in 0.0..8.0f64) {
        let act = Actuation::TipTendons(Tendons::evenly_spaced(4, 0.02, 0));
        let limits = TensionLimits { min: 0.5, max: 20.0 };
        // |τ| ≤ 0.05 needs ≤ 2.5 N of differential tension per pair: reachable with this compression.
        let fz = -(4.0 * 0.5 + 2.0 * 2.5 + extra);
        let out = act.distribute(&[tau_x, tau_y, fz], limits).expect("valid request");
        prop_assert!(out.met, "{out:?}");
        prop_assert!((out.achieved[0] - tau_x).abs() < 1e-9 && (out.achieved[1] - tau_y).abs() < 1e-9);
        prop_assert!(out.tensions.iter().all(|&u| (0.5 - 1e-12..=20.0 + 1e-12).contains(&u)));
    }

    #[test]
    fn tip_tendon_matrix_is_the_virtual_work_of_the_tip_force(dx in -0.8..0.8f64, dy in -0.8..0.8f64, dl in -0.01..0.01f64) {
        // δW = f · δp_T: A_j · δq equals the tendon force times the attachment point's displacement.
        let chain = one_segment(Parametrization::DeltaPcc { d_delta: 1.0 });
        let t = Tendons::evenly_spaced(4, 0.02, 0);
        let q = [dx, dy, dl];
        let a = Actuation::TipTendons(t.clone()).matrix(&chain, &q);
        for j in 0..4 {
            let r = t.attachment(j);
            for k in 0..3 {
                let h = 1e-6;
                let mut qp = q; qp[k] += h;
                let mut qm = q; qm[k] -= h;
                let point = |qq: &[f64; 3]| { let p = chain.tip_pose(qq); p.position + p.rotation * r };
                let dp = (point(&qp) - point(&qm)) / (2.0 * h);
                let f = -chain.tip_pose(&q).rotation.column(2).into_owned();
                prop_assert!((a[(k, j)] - f.dot(&dp)).abs() < 1e-7);
            }
        }
    }
}
