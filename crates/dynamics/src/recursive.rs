//! Recursive dynamics over the segments: Featherstone's articulated-body (forward dynamics),
//! composite-rigid-body (`M`) and Newton–Euler (`n`) algorithms, for segments that deform.
//!
//! Each segment is a set of rigid bodies (its quadrature slices, tip body, payloads) whose
//! poses in the segment's base frame (the previous tip frame) depend on that segment's `q_i`
//! only, so its terms are computed locally and only 6 × 6 inertias travel along the chain:
//! O(N) for `q̈` and `n`, O(N²) for `M` (it has N² blocks), against O(N³) for the reference.
//!
//! Conventions: 6-vectors are `[linear; angular]` in a segment's base frame, referred to its
//! origin. Accelerations are classical (`a` of the point, `α`); wrenches are `[f; n]`, the
//! moment about the point. Moving the reference point by `r`: `a' = a + α × r`, `n = n' + r × f`.

use crate::data::Data;
use crate::error::DynamicsError;
use crate::model::{Body, Model};
use crate::workspace::{M6, SegmentTerms, V6, Workspace};
use crate::wrench::TipWrench;
use kinematics::{LocalPoint, Pose, Real, lift3, skew};
use nalgebra::{Matrix3, Vector3};

fn join<T: Real>(linear: Vector3<T>, angular: Vector3<T>) -> V6<T> {
    V6::new(
        linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
    )
}

fn linear<T: Real>(v: &V6<T>) -> Vector3<T> {
    Vector3::new(v[0], v[1], v[2])
}

fn angular<T: Real>(v: &V6<T>) -> Vector3<T> {
    Vector3::new(v[3], v[4], v[5])
}

/// A wrench referred to `r` re-referred to the origin: `[f; n + r × f]` (`X_rᵀ w`).
fn wrench_to_origin<T: Real>(r: &Vector3<T>, w: &V6<T>) -> V6<T> {
    let f = linear(w);
    join(f, angular(w) + r.cross(&f))
}

/// An acceleration at the origin re-referred to `r`: `[a + α × r; α]` (`X_r a`).
fn acceleration_at<T: Real>(r: &Vector3<T>, a: &V6<T>) -> V6<T> {
    let alpha = angular(a);
    join(linear(a) + alpha.cross(r), alpha)
}

/// Both halves of a 6-vector rotated by `rot`.
fn rotate<T: Real>(rot: &Matrix3<T>, v: &V6<T>) -> V6<T> {
    join(rot * linear(v), rot * angular(v))
}

fn block<T: Real>(m: &M6<T>, r: usize, c: usize) -> Matrix3<T> {
    m.fixed_view::<3, 3>(r, c).into_owned()
}

fn from_blocks<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>, c: &Matrix3<T>) -> M6<T> {
    let mut m = M6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(b);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&b.transpose());
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(c);
    m
}

/// A symmetric spatial inertia expressed in axes rotated by `rot`: `R̂ I R̂ᵀ`.
fn rotate_inertia<T: Real>(rot: &Matrix3<T>, i: &M6<T>) -> M6<T> {
    let rt = rot.transpose();
    from_blocks(
        &(rot * block(i, 0, 0) * rt),
        &(rot * block(i, 0, 3) * rt),
        &(rot * block(i, 3, 3) * rt),
    )
}

/// A symmetric spatial inertia referred to `r` re-referred to the origin: `X_rᵀ I X_r`.
fn inertia_to_origin<T: Real>(r: &Vector3<T>, i: &M6<T>) -> M6<T> {
    let (a, b, c) = (block(i, 0, 0), block(i, 0, 3), block(i, 3, 3));
    let x = skew(r);
    // X_r = [1, −[r]×; 0, 1]: [[A, B − A X], [Bᵀ + X A, C + X B − (Bᵀ + X A) X]].
    let upper = b - a * x;
    let lower = b.transpose() + x * a;
    from_blocks(&a, &upper, &(c + x * b - lower * x))
}

/// Evaluates every segment's local points and its own terms, and walks the chain forward for
/// the base poses (and with `q̇` the angular velocities and bias accelerations).
fn evaluate_segments<T: Real>(
    model: &Model,
    ws: &mut Workspace<T>,
    q: &[T],
    qdot: Option<&[T]>,
    inertia: bool,
) {
    model.chain.update_local_frames(&mut ws.locals, q, qdot);
    let count = ws.segments.len();
    for k in 0..count {
        let points = ws.locals.segment(k);
        let seg = &mut ws.segments[k];
        let tip = &points[points.len() - 1];
        seg.tip_rotation = tip.rotation;
        seg.tip_position = tip.position;
        for (c, column) in seg.tip_columns.iter_mut().enumerate() {
            *column = join(tip.dp[c], tip.domega[c]);
        }
        let omega = seg.omega;
        if qdot.is_some() {
            seg.tip_bias = bias_acceleration(&omega, tip);
        }
        if inertia {
            own_terms(seg, points, &model.segment_bodies[k], qdot.is_some());
        }
        if k + 1 < count {
            let (rotation, position) = (
                seg.rotation * tip.rotation,
                seg.position + seg.rotation * tip.position,
            );
            let next_omega = tip.rotation.transpose() * (omega + tip.omega);
            let next = &mut ws.segments[k + 1];
            (next.rotation, next.position) = (rotation, position);
            next.omega = if qdot.is_some() {
                next_omega
            } else {
                Vector3::zeros()
            };
        }
    }
}

/// A point's acceleration at `q̈ = 0` relative to its segment's base frame turning at `ω`
/// (that frame's own acceleration excluded): `[ω × (ω × r) + 2 ω × v + a; ω × ω_rel + α_rel]`.
fn bias_acceleration<T: Real>(omega: &Vector3<T>, p: &LocalPoint<T>) -> V6<T> {
    join(
        omega.cross(&omega.cross(&p.position))
            + omega.cross(&p.velocity) * T::from(2.0)
            + p.acceleration,
        omega.cross(&p.omega) + p.angular_acceleration,
    )
}

/// Sums the segment's bodies into its own inertia, coupling, mass block and (with `q̇`)
/// velocity-product forces.
fn own_terms<T: Real>(
    seg: &mut SegmentTerms<T>,
    points: &[LocalPoint<T>],
    bodies: &[Body],
    with_velocity: bool,
) {
    let zero = T::from(0.0);
    let k = seg.dof;
    let mut mass = zero;
    let mut first_moment = Vector3::zeros();
    let mut rotational = Matrix3::zeros();
    seg.own_coupling.iter_mut().for_each(|c| *c = V6::zeros());
    seg.own_mass.fill(zero);
    seg.own_joint_bias.fill(zero);
    seg.own_bias = V6::zeros();
    let omega = seg.omega;
    for body in bodies {
        let p = &points[body.point];
        let m = T::from(body.mass);
        let r = p.position;
        // I_c = R diag(I) Rᵀ in the segment's base axes.
        let inertia = lift3::<T>(&body.inertia);
        let rot = p.rotation;
        let ic = Matrix3::from_fn(|a, b| {
            rot[(a, 0)] * inertia.x * rot[(b, 0)]
                + rot[(a, 1)] * inertia.y * rot[(b, 1)]
                + rot[(a, 2)] * inertia.z * rot[(b, 2)]
        });
        mass += m;
        first_moment += r * m;
        // I_c − m [r]×² = I_c + m (|r|² 1 − r rᵀ).
        rotational += ic + (Matrix3::identity() * r.dot(&r) - r * r.transpose()) * m;
        for c in 0..k {
            let force = p.dp[c] * m;
            let moment = ic * p.domega[c];
            seg.own_coupling[c] += join(force, moment + r.cross(&force));
            for a in 0..=c {
                seg.own_mass[(a, c)] += p.dp[a].dot(&force) + p.domega[a].dot(&moment);
            }
        }
        if with_velocity {
            let w = omega + p.omega;
            let beta = bias_acceleration(&omega, p);
            let force = linear(&beta) * m;
            let moment = ic * angular(&beta) + w.cross(&(ic * w));
            for a in 0..k {
                seg.own_joint_bias[a] += p.dp[a].dot(&force) + p.domega[a].dot(&moment);
            }
            seg.own_bias += join(force, moment + r.cross(&force));
        }
    }
    for c in 0..k {
        for a in 0..c {
            seg.own_mass[(c, a)] = seg.own_mass[(a, c)];
        }
    }
    let one = Matrix3::identity() * mass;
    seg.own_inertia = from_blocks(&one, &-skew(&first_moment), &rotational);
}

/// `τ = A u + ξ − K q − D q̇` into `data.force`, and `A(q)` into `data.actuation`.
fn generalized_force<T: Real>(
    model: &Model,
    data: &mut Data<T>,
    q: &[T],
    qdot: &[T],
    u: &[T],
    generalized: Option<&[T]>,
) {
    fill_actuation(model, data, q);
    for r in 0..model.dof() {
        let mut v = -model.elastic_force(q, qdot, r);
        for (j, &uj) in u.iter().enumerate() {
            v += data.actuation[(r, j)] * uj;
        }
        data.force[r] = v;
    }
    if let Some(xi) = generalized {
        for (f, &x) in data.force.iter_mut().zip(xi) {
            *f += x;
        }
    }
}

/// `A(q)` into `data.actuation` from the segments already evaluated.
pub(crate) fn fill_actuation<T: Real>(model: &Model, data: &mut Data<T>, q: &[T]) {
    let Some(act) = &model.actuation else {
        return;
    };
    let frame = match act.frame_point() {
        Some(point) => {
            build_tip_frame(&mut data.recursive, point.segment);
            Some(&data.recursive.actuation_frame)
        }
        None => None,
    };
    act.matrix_into(&model.chain, q, frame, &mut data.actuation);
}

/// The tip frame of segment `last` with its full Jacobian (base frame), in O(n).
fn build_tip_frame<T: Real>(ws: &mut Workspace<T>, last: usize) {
    let end = &ws.segments[last];
    let rotation = end.rotation * end.tip_rotation;
    let position = end.position + end.rotation * end.tip_position;
    let frame = &mut ws.actuation_frame;
    frame.pose = Pose { rotation, position };
    frame.active = end.offset + end.dof;
    for seg in &ws.segments[..=last] {
        let tip = seg.position + seg.rotation * seg.tip_position;
        let lever = position - tip;
        for (c, column) in seg.tip_columns.iter().enumerate() {
            let w = seg.rotation * angular(column);
            frame.jacobian_angular[seg.offset + c] = w;
            frame.jacobian_linear[seg.offset + c] = seg.rotation * linear(column) + w.cross(&lever);
        }
    }
}

/// The articulated-body algorithm: `q̈` into `data.acceleration`, `A(q)` into `data.actuation`.
pub(crate) fn articulated_body<T: Real>(
    model: &Model,
    data: &mut Data<T>,
    q: &[T],
    qdot: &[T],
    u: &[T],
    external: Option<&TipWrench<T>>,
    generalized: Option<&[T]>,
) -> Result<(), DynamicsError> {
    evaluate_segments(model, &mut data.recursive, q, Some(qdot), true);
    generalized_force(model, data, q, qdot, u, generalized);
    let force = &data.force;
    let ws = &mut data.recursive;
    let count = ws.segments.len();
    // What the part after the last tip asks of it: minus the external wrench, tip axes.
    let mut child_inertia = M6::zeros();
    let mut child_bias = V6::zeros();
    if let Some(w) = external {
        let end = &ws.segments[count - 1];
        let back = (end.rotation * end.tip_rotation).transpose();
        child_bias = -join(back * w.force, back * w.moment);
    }
    for k in (0..count).rev() {
        let seg = &mut ws.segments[k];
        let ip = rotate_inertia(&seg.tip_rotation, &child_inertia);
        let pp = rotate(&seg.tip_rotation, &child_bias);
        let tip_force = ip * seg.tip_bias + pp;
        let r = seg.tip_position;
        for c in 0..seg.dof {
            let is = ip * seg.tip_columns[c];
            seg.coupling[c] = seg.own_coupling[c] + wrench_to_origin(&r, &is);
            for a in 0..seg.dof {
                seg.joint_mass[(a, c)] = seg.own_mass[(a, c)] + seg.tip_columns[a].dot(&is);
            }
        }
        for a in 0..seg.dof {
            let e = seg.own_joint_bias[a] + seg.tip_columns[a].dot(&tip_force);
            seg.reduced[a] = force[seg.offset + a] - e;
        }
        seg.factor
            .factor(&seg.joint_mass)
            .map_err(|e| DynamicsError::SingularMass {
                index: seg.offset + e.index,
                pivot: e.pivot,
            })?;
        // D⁻¹(τ − e), and D⁻¹ Uᵀ with its rows as 6-vectors: all six columns in one solve.
        seg.factor.solve_in_place(&mut seg.reduced);
        seg.gain.copy_from_slice(&seg.coupling);
        seg.factor.solve_rows(&mut seg.gain);
        if k == 0 {
            break;
        }
        let mut inertia = seg.own_inertia + inertia_to_origin(&r, &ip);
        let mut bias = seg.own_bias + wrench_to_origin(&r, &tip_force);
        for c in 0..seg.dof {
            inertia -= seg.coupling[c] * seg.gain[c].transpose();
            bias += seg.coupling[c] * seg.reduced[c];
        }
        child_inertia = inertia;
        child_bias = bias;
    }
    // Forward: gravity as the base's upward acceleration.
    let mut acceleration = join(-lift3::<T>(&model.gravity), Vector3::zeros());
    for seg in &ws.segments {
        let mut tip = acceleration_at(&seg.tip_position, &acceleration) + seg.tip_bias;
        for c in 0..seg.dof {
            let qddot = seg.reduced[c] - seg.gain[c].dot(&acceleration);
            data.acceleration[seg.offset + c] = qddot;
            tip += seg.tip_columns[c] * qddot;
        }
        acceleration = rotate(&seg.tip_rotation.transpose(), &tip);
    }
    Ok(())
}

/// The composite-rigid-body algorithm: `M(q)` into `data.mass_matrix`.
pub(crate) fn composite_mass_matrix<T: Real>(model: &Model, data: &mut Data<T>, q: &[T]) {
    evaluate_segments(model, &mut data.recursive, q, None, true);
    composite_from_segments(data);
}

/// `M` from segments already evaluated.
fn composite_from_segments<T: Real>(data: &mut Data<T>) {
    let ws = &mut data.recursive;
    let m = &mut data.mass_matrix;
    let count = ws.segments.len();
    let mut child = M6::zeros();
    for k in (0..count).rev() {
        let (before, rest) = ws.segments.split_at_mut(k);
        let seg = &mut rest[0];
        let ic = rotate_inertia(&seg.tip_rotation, &child);
        let r = seg.tip_position;
        for c in 0..seg.dof {
            let is = ic * seg.tip_columns[c];
            seg.coupling[c] = seg.own_coupling[c] + wrench_to_origin(&r, &is);
            for a in 0..seg.dof {
                m[(seg.offset + a, seg.offset + c)] =
                    seg.own_mass[(a, c)] + seg.tip_columns[a].dot(&is);
            }
        }
        child = seg.own_inertia + inertia_to_origin(&r, &ic);
        // The force columns travel towards the base, giving the blocks above the diagonal.
        for parent in before.iter().rev() {
            for c in 0..seg.dof {
                let f = rotate(&parent.tip_rotation, &seg.coupling[c]);
                for a in 0..parent.dof {
                    let entry = parent.tip_columns[a].dot(&f);
                    m[(parent.offset + a, seg.offset + c)] = entry;
                    m[(seg.offset + c, parent.offset + a)] = entry;
                }
                seg.coupling[c] = wrench_to_origin(&parent.tip_position, &f);
            }
        }
    }
}

/// Recursive Newton–Euler at `q̈ = 0`: `G(q)` into `data.gravity` and, with `q̇`, `C(q, q̇) q̇`
/// into `data.coriolis`.
pub(crate) fn newton_euler<T: Real>(
    model: &Model,
    data: &mut Data<T>,
    q: &[T],
    qdot: Option<&[T]>,
) {
    evaluate_segments(model, &mut data.recursive, q, qdot, true);
    newton_euler_from_segments(model, data, qdot.is_some());
}

/// `M`, `C q̇`, `G` and `A` at `(q, q̇)` from one evaluation of the segments.
pub(crate) fn terms<T: Real>(model: &Model, data: &mut Data<T>, q: &[T], qdot: &[T]) {
    evaluate_segments(model, &mut data.recursive, q, Some(qdot), true);
    composite_from_segments(data);
    newton_euler_from_segments(model, data, true);
    fill_actuation(model, data, q);
}

/// `G` and (`with_velocity`) `C q̇` from segments already evaluated.
fn newton_euler_from_segments<T: Real>(model: &Model, data: &mut Data<T>, with_velocity: bool) {
    let ws = &mut data.recursive;
    let mut gravity = join(-lift3::<T>(&model.gravity), Vector3::zeros());
    let mut velocity = V6::zeros();
    for seg in ws.segments.iter_mut() {
        seg.gravity_acceleration = gravity;
        seg.velocity_acceleration = velocity;
        let back = seg.tip_rotation.transpose();
        gravity = rotate(&back, &acceleration_at(&seg.tip_position, &gravity));
        if with_velocity {
            velocity = rotate(
                &back,
                &(acceleration_at(&seg.tip_position, &velocity) + seg.tip_bias),
            );
        }
    }
    let mut child_gravity = V6::zeros();
    let mut child_velocity = V6::zeros();
    for seg in ws.segments.iter_mut().rev() {
        let r = seg.tip_position;
        let wg = rotate(&seg.tip_rotation, &child_gravity);
        let wv = rotate(&seg.tip_rotation, &child_velocity);
        for a in 0..seg.dof {
            let at = seg.offset + a;
            data.gravity[at] =
                seg.own_coupling[a].dot(&seg.gravity_acceleration) + seg.tip_columns[a].dot(&wg);
            data.coriolis[at] = if with_velocity {
                seg.own_coupling[a].dot(&seg.velocity_acceleration)
                    + seg.own_joint_bias[a]
                    + seg.tip_columns[a].dot(&wv)
            } else {
                T::from(0.0)
            };
        }
        child_gravity = seg.own_inertia * seg.gravity_acceleration + wrench_to_origin(&r, &wg);
        if with_velocity {
            child_velocity = seg.own_inertia * seg.velocity_acceleration
                + seg.own_bias
                + wrench_to_origin(&r, &wv);
        }
    }
}

/// `A(q)` alone: the local points and the chain walk, no inertia.
pub(crate) fn actuation_only<T: Real>(model: &Model, data: &mut Data<T>, q: &[T]) {
    evaluate_segments(model, &mut data.recursive, q, None, false);
    fill_actuation(model, data, q);
}
