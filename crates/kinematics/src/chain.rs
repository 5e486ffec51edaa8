//! A chain of segments on the robot base frame, and the allocation-free pass that evaluates
//! poses, geometric Jacobians, velocities and bias accelerations at chosen points.

use crate::pose::Pose;
use crate::scalar::{Real, angular_from_rotation_rate};
use crate::segment::Segment;
use nalgebra::{Const, U1};
use nalgebra::{DMatrix, Matrix3, Vector3};
use num_dual::{Derivative, Dual, Dual2, DualVec};
use std::ops::Range;

/// Segments in series: segment `i` starts at the tip frame of segment `i − 1`, segment 0 at the
/// base frame, whose z axis is the straight robot's axis. Everything is in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    segments: Vec<Segment>,
    offsets: Vec<usize>,
    dof: usize,
}

impl Chain {
    /// A chain of the given segments (base first). An empty chain has no coordinates.
    pub fn new(segments: Vec<Segment>) -> Self {
        let mut offsets = Vec::with_capacity(segments.len());
        let mut dof = 0;
        for seg in &segments {
            offsets.push(dof);
            dof += seg.dof();
        }
        Self {
            segments,
            offsets,
            dof,
        }
    }

    /// Panics with a message naming `what` unless `len` equals the number of coordinates.
    pub fn assert_coordinates(&self, what: &str, len: usize) {
        assert_eq!(
            len, self.dof,
            "{what} has {len} entries, the chain has {} coordinates",
            self.dof
        );
    }

    /// Total number of configuration coordinates `n`.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The segments, base first.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Indices of segment `i`'s coordinates in `q`.
    pub fn coordinates(&self, segment: usize) -> Range<usize> {
        let start = self.offsets[segment];
        start..start + self.segments[segment].dof()
    }

    /// Pose of the frame at arc length `s ∈ [0, 1]` of `segment`, in the base frame.
    ///
    /// # Panics
    /// If `q.len() != self.dof()` or `segment` is out of range.
    pub fn pose<T: Real>(&self, q: &[T], segment: usize, s: f64) -> Pose<T> {
        self.assert_coordinates("q", q.len());
        let mut frame = Pose::identity();
        for i in 0..segment {
            frame = frame.compose(&self.segments[i].local_pose(&q[self.coordinates(i)], 1.0));
        }
        frame.compose(&self.segments[segment].local_pose(&q[self.coordinates(segment)], s))
    }

    /// Pose of the last segment's tip frame (the base frame itself for an empty chain).
    pub fn tip_pose<T: Real>(&self, q: &[T]) -> Pose<T> {
        match self.segments.len() {
            0 => Pose::identity(),
            k => self.pose(q, k - 1, 1.0),
        }
    }

    /// Geometric Jacobian (6 × n, linear rows first, base frame) of the frame at `(segment, s)`:
    /// `[v; ω] = J q̇`. By forward-mode autodiff, one dual pass per coordinate; allocates.
    pub fn jacobian<T: Real>(&self, q: &[T], segment: usize, s: f64) -> DMatrix<T> {
        let mut jac = DMatrix::from_element(6, self.dof, T::from(0.0));
        let mut seeded: Vec<Dual<T>> = q.iter().map(|&x| Dual::from_re(x)).collect();
        for k in 0..self.dof {
            seeded[k].eps = T::from(1.0);
            let pose = self.pose(&seeded, segment, s);
            seeded[k].eps = T::from(0.0);
            let rotation = pose.rotation.map(|x| x.re);
            let omega = angular_from_rotation_rate(&pose.rotation.map(|x| x.eps), &rotation);
            for r in 0..3 {
                jac[(r, k)] = pose.position[r].eps;
                jac[(r + 3, k)] = omega[r];
            }
        }
        jac
    }

    /// The backbone as a polyline in the base frame: the base origin, then `points_per_segment`
    /// evenly spaced points along each segment ending at its tip (m).
    pub fn backbone(&self, q: &[f64], points_per_segment: usize) -> Vec<Vector3<f64>> {
        let per = points_per_segment.max(1);
        let mut points = vec![Vector3::zeros()];
        let mut base = Pose::identity();
        for (i, seg) in self.segments.iter().enumerate() {
            let qi = &q[self.coordinates(i)];
            for k in 1..=per {
                points.push(
                    base.compose(&seg.local_pose(qi, k as f64 / per as f64))
                        .position,
                );
            }
            base = base.compose(&seg.local_pose(qi, 1.0));
        }
        points
    }

    /// A workspace for [`Chain::update_frames`] evaluating the frames at `points`.
    pub fn frames_data<T: Real>(&self, points: &[FramePoint]) -> FramesData<T> {
        FramesData::new(self, points)
    }

    /// Evaluates pose, Jacobian and (when `qdot` is given) velocity and bias acceleration of
    /// every frame of `data`, without allocating.
    ///
    /// # Panics
    /// If `q` (or `qdot`) does not have `dof()` entries, or `data` was made for another chain.
    pub fn update_frames<T: Real>(&self, data: &mut FramesData<T>, q: &[T], qdot: Option<&[T]>) {
        self.assert_coordinates("q", q.len());
        if let Some(v) = qdot {
            self.assert_coordinates("q̇", v.len());
        }
        assert_eq!(
            data.tips.len(),
            self.segments.len(),
            "frames data made for another chain"
        );
        let FramesData {
            frames,
            tips,
            by_segment,
            scratch,
            locals,
            base,
            arcs,
            ..
        } = data;
        for (i, seg) in self.segments.iter().enumerate() {
            let range = self.coordinates(i);
            let qi = &q[range.clone()];
            let qdi = qdot.map(|v| &v[range.clone()]);
            // Every point of the segment from one shape per pass; the tip (s = 1) comes last.
            let along = &arcs[i];
            let points = &mut locals[..along.len()];
            scratch.evaluate_segment(seg, qi, qdi, along, points);
            let base_ref = if i == 0 { &*base } else { &tips[i - 1] };
            for (local, &f) in points[..along.len() - 1].iter().zip(&by_segment[i]) {
                local.compose(base_ref, range.start, seg.dof(), &mut frames[f]);
            }
            let (done, rest) = tips.split_at_mut(i);
            let base_ref: &FrameState<T> = if i == 0 { base } else { &done[i - 1] };
            points[along.len() - 1].compose(base_ref, range.start, seg.dof(), &mut rest[0]);
            // Frames at the tip are the tip frame: copied, not evaluated twice.
            for &f in &by_segment[i][along.len() - 1..] {
                frames[f].copy_from(&rest[0]);
            }
        }
    }
}

/// Where a frame sits: arc length `s ∈ [0, 1]` of a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePoint {
    /// Segment index, base first.
    pub segment: usize,
    /// Normalised arc length.
    pub s: f64,
}

/// One frame's kinematic state, base frame: pose, Jacobian `[J_v; J_ω]` (columns past `active`
/// are zero), and for a given `q̇` the velocities `J q̇` and bias accelerations `J̇ q̇`.
#[derive(Debug, Clone)]
pub struct FrameState<T: Real> {
    /// Pose in the base frame.
    pub pose: Pose<T>,
    /// Linear Jacobian columns `∂p/∂q_k` (m per unit of q_k).
    pub jacobian_linear: Vec<Vector3<T>>,
    /// Angular Jacobian columns (base frame, rad per unit of q_k).
    pub jacobian_angular: Vec<Vector3<T>>,
    /// Columns `0..active` may be non-zero (the coordinates of this and earlier segments).
    pub active: usize,
    /// `ṗ` (m/s), zero unless `q̇` was given.
    pub linear_velocity: Vector3<T>,
    /// `ω` (rad/s, base frame).
    pub angular_velocity: Vector3<T>,
    /// `J̇_v q̇`: the acceleration at `q̈ = 0` (m/s²).
    pub linear_bias: Vector3<T>,
    /// `J̇_ω q̇` (rad/s², base frame).
    pub angular_bias: Vector3<T>,
}

impl<T: Real> FrameState<T> {
    /// The robot base's state: at the origin, at rest, with `dof` zero Jacobian columns.
    pub fn at_base(dof: usize) -> Self {
        let z = Vector3::zeros();
        Self {
            pose: Pose::identity(),
            jacobian_linear: vec![z; dof],
            jacobian_angular: vec![z; dof],
            active: 0,
            linear_velocity: z,
            angular_velocity: z,
            linear_bias: z,
            angular_bias: z,
        }
    }

    /// Copies `other` into `self` without allocating (both made for the same chain).
    fn copy_from(&mut self, other: &Self) {
        self.pose = other.pose;
        self.jacobian_linear.copy_from_slice(&other.jacobian_linear);
        self.jacobian_angular
            .copy_from_slice(&other.jacobian_angular);
        self.active = other.active;
        self.linear_velocity = other.linear_velocity;
        self.angular_velocity = other.angular_velocity;
        self.linear_bias = other.linear_bias;
        self.angular_bias = other.angular_bias;
    }

    /// `J_vᵀ f + J_ωᵀ τ` added into `out` (n entries): the generalised force of a wrench
    /// (force `f`, N, and moment `τ`, N·m, both base frame) acting at this frame.
    pub fn add_wrench_transpose(&self, force: &Vector3<T>, moment: &Vector3<T>, out: &mut [T]) {
        for k in 0..self.active {
            out[k] += self.jacobian_linear[k].dot(force) + self.jacobian_angular[k].dot(moment);
        }
    }
}

/// Workspace of [`Chain::update_frames`]: the requested frames, every segment's tip frame, and
/// scratch for the local dual-number passes.
#[derive(Debug, Clone)]
pub struct FramesData<T: Real> {
    frames: Vec<FrameState<T>>,
    tips: Vec<FrameState<T>>,
    by_segment: Vec<Vec<usize>>,
    points: Vec<FramePoint>,
    scratch: LocalScratch<T>,
    locals: Vec<LocalPoint<T>>,
    /// The robot base: fixed, at the origin.
    base: FrameState<T>,
    /// Per segment, the arc lengths evaluated: off-tip frames, then 1.
    arcs: Vec<Vec<f64>>,
}

impl<T: Real> FramesData<T> {
    /// # Panics
    /// If a point names a segment the chain does not have.
    fn new(chain: &Chain, points: &[FramePoint]) -> Self {
        let nseg = chain.segments.len();
        let mut by_segment = vec![Vec::new(); nseg];
        for (f, p) in points.iter().enumerate() {
            assert!(
                p.segment < nseg,
                "frame point on segment {} of a {nseg}-segment chain",
                p.segment
            );
            by_segment[p.segment].push(f);
        }
        // Per segment: frames off the tip first (their s in `arcs`, then s = 1 for the tip
        // itself), frames at the tip after.
        let mut arcs = Vec::with_capacity(nseg);
        for frames in &mut by_segment {
            frames.sort_by_key(|&f| points[f].s == 1.0);
            let mut along: Vec<f64> = frames
                .iter()
                .map(|&f| points[f].s)
                .filter(|&s| s != 1.0)
                .collect();
            along.push(1.0);
            arcs.push(along);
        }
        let max_local = chain.segments.iter().map(Segment::dof).max().unwrap_or(0);
        let max_points = arcs.iter().map(Vec::len).max().unwrap_or(0);
        Self {
            frames: vec![FrameState::at_base(chain.dof); points.len()],
            tips: vec![FrameState::at_base(chain.dof); nseg],
            by_segment,
            points: points.to_vec(),
            scratch: LocalScratch::new(max_local),
            locals: vec![LocalPoint::new(max_local); max_points],
            base: FrameState::at_base(chain.dof),
            arcs,
        }
    }

    /// The requested frames, in the order given.
    pub fn frames(&self) -> &[FrameState<T>] {
        &self.frames
    }

    /// The tip frame of each segment.
    pub fn tips(&self) -> &[FrameState<T>] {
        &self.tips
    }

    /// Where each requested frame sits.
    pub fn points(&self) -> &[FramePoint] {
        &self.points
    }
}

/// One point of a segment in the segment's base frame (the previous segment's tip frame):
/// pose, derivatives along the segment's own coordinates, and, when `q̇` was given, the motion
/// along `q̇_i` relative to that frame. Recursive algorithms move these through the chain.
#[derive(Debug, Clone)]
pub struct LocalPoint<T: Real> {
    /// Orientation of the point's frame in the segment's base frame.
    pub rotation: Matrix3<T>,
    /// Position (m, segment base frame).
    pub position: Vector3<T>,
    /// `∂p/∂q_i,k`, one per local coordinate (m per unit).
    pub dp: Vec<Vector3<T>>,
    /// Angular Jacobian columns (rad per unit, segment base frame).
    pub domega: Vec<Vector3<T>>,
    /// Whether the motion fields below were evaluated.
    pub with_velocity: bool,
    /// `Σ_k ∂p/∂q_k q̇_k` (m/s).
    pub velocity: Vector3<T>,
    /// Relative angular velocity (rad/s).
    pub omega: Vector3<T>,
    /// `d/dt(∂p/∂q) q̇` at `q̈ = 0` (m/s²).
    pub acceleration: Vector3<T>,
    /// Relative angular acceleration at `q̈ = 0` (rad/s²).
    pub angular_acceleration: Vector3<T>,
}

impl<T: Real> LocalPoint<T> {
    fn new(max_local: usize) -> Self {
        let z = Vector3::zeros();
        Self {
            rotation: Matrix3::identity(),
            position: z,
            dp: vec![z; max_local],
            domega: vec![z; max_local],
            with_velocity: false,
            velocity: z,
            omega: z,
            acceleration: z,
            angular_acceleration: z,
        }
    }
}

/// Workspace of [`Chain::update_local_frames`]: per segment, its points at chosen arc lengths
/// (the last one the tip, `s = 1`) in that segment's base frame.
#[derive(Debug, Clone)]
pub struct LocalFramesData<T: Real> {
    arcs: Vec<Vec<f64>>,
    points: Vec<Vec<LocalPoint<T>>>,
    scratch: LocalScratch<T>,
}

impl<T: Real> LocalFramesData<T> {
    /// Segment `i`'s points, in the order of its arcs; the last is its tip.
    pub fn segment(&self, i: usize) -> &[LocalPoint<T>] {
        &self.points[i]
    }

    /// Segment `i`'s arc lengths (the last is 1).
    pub fn arcs(&self, i: usize) -> &[f64] {
        &self.arcs[i]
    }
}

impl Chain {
    /// A workspace for [`Chain::update_local_frames`]: `arcs[i]` lists segment `i`'s arc
    /// lengths in `[0, 1)`; its tip (`s = 1`) is appended as the last point.
    ///
    /// # Panics
    /// If `arcs` does not have one entry per segment or an arc length is outside `[0, 1)`.
    pub fn local_frames_data<T: Real>(&self, arcs: &[Vec<f64>]) -> LocalFramesData<T> {
        assert_eq!(arcs.len(), self.segments.len(), "one arc list per segment");
        let max_local = self.segments.iter().map(Segment::dof).max().unwrap_or(0);
        let arcs: Vec<Vec<f64>> = arcs
            .iter()
            .map(|a| {
                assert!(
                    a.iter().all(|s| (0.0..1.0).contains(s)),
                    "arc lengths must be in [0, 1)"
                );
                a.iter().copied().chain([1.0]).collect()
            })
            .collect();
        let points = arcs
            .iter()
            .map(|a| vec![LocalPoint::new(max_local); a.len()])
            .collect();
        LocalFramesData {
            arcs,
            points,
            scratch: LocalScratch::new(max_local),
        }
    }

    /// Evaluates every segment's points in its own base frame: O(points), no chain products,
    /// no allocation. With `q̇` also their motion relative to that frame.
    ///
    /// # Panics
    /// If `q` (or `q̇`) does not have `dof()` entries, or `data` was made for another chain.
    pub fn update_local_frames<T: Real>(
        &self,
        data: &mut LocalFramesData<T>,
        q: &[T],
        qdot: Option<&[T]>,
    ) {
        self.assert_coordinates("q", q.len());
        if let Some(v) = qdot {
            self.assert_coordinates("q̇", v.len());
        }
        assert_eq!(
            data.arcs.len(),
            self.segments.len(),
            "local frames data made for another chain"
        );
        for (i, seg) in self.segments.iter().enumerate() {
            let range = self.coordinates(i);
            data.scratch.evaluate_segment(
                seg,
                &q[range.clone()],
                qdot.map(|v| &v[range]),
                &data.arcs[i],
                &mut data.points[i],
            );
        }
    }
}

/// Local derivatives of all points of one segment: one multi-direction dual pass (one `Dual`
/// pass per direction for segments of more than 6 coordinates) and one second-order `Dual2`
/// pass along `q̇_i`, each evaluating the segment's shape once.
#[derive(Debug, Clone)]
struct LocalScratch<T: Real> {
    dual: Vec<Dual<T>>,
    dual2: Vec<Dual2<T>>,
}

impl<T: Real> LocalScratch<T> {
    fn new(max_local: usize) -> Self {
        Self {
            dual: vec![Dual::from_re(T::from(0.0)); max_local],
            dual2: vec![Dual2::from_re(T::from(0.0)); max_local],
        }
    }

    /// Fills `points` (one per entry of `along`).
    fn evaluate_segment(
        &mut self,
        seg: &Segment,
        q: &[T],
        qdot: Option<&[T]>,
        along: &[f64],
        points: &mut [LocalPoint<T>],
    ) {
        match q.len() {
            3 => jacobian_in_one_pass::<3, T>(seg, q, along, points),
            4 => jacobian_in_one_pass::<4, T>(seg, q, along, points),
            5 => jacobian_in_one_pass::<5, T>(seg, q, along, points),
            6 => jacobian_in_one_pass::<6, T>(seg, q, along, points),
            _ => self.jacobian_by_directions(seg, q, along, points),
        }
        match qdot {
            Some(qd) => {
                for ((d, &x), &v) in self.dual2.iter_mut().zip(q).zip(qd) {
                    *d = Dual2::new(x, v, T::from(0.0));
                }
                let shape = seg.shape(&self.dual2[..q.len()]);
                for (point, &s) in points.iter_mut().zip(along) {
                    let pose = shape.pose_at(s);
                    let r = point.rotation;
                    point.with_velocity = true;
                    point.velocity = pose.position.map(|x| x.v1);
                    point.acceleration = pose.position.map(|x| x.v2);
                    point.omega = angular_from_rotation_rate(&pose.rotation.map(|x| x.v1), &r);
                    // R̈ Rᵀ = [ω̇]× + [ω]×², whose skew part is [ω̇]×.
                    point.angular_acceleration =
                        angular_from_rotation_rate(&pose.rotation.map(|x| x.v2), &r);
                }
            }
            None => points.iter_mut().for_each(|p| p.with_velocity = false),
        }
    }

    fn jacobian_by_directions(
        &mut self,
        seg: &Segment,
        q: &[T],
        along: &[f64],
        points: &mut [LocalPoint<T>],
    ) {
        let n = q.len();
        for (d, &x) in self.dual.iter_mut().zip(q) {
            *d = Dual::from_re(x);
        }
        for (point, &s) in points.iter_mut().zip(along) {
            let pose = seg.local_pose(q, s);
            (point.rotation, point.position) = (pose.rotation, pose.position);
        }
        for k in 0..n {
            self.dual[k].eps = T::from(1.0);
            let shape = seg.shape(&self.dual[..n]);
            for (point, &s) in points.iter_mut().zip(along) {
                let pose = shape.pose_at(s);
                point.dp[k] = pose.position.map(|x| x.eps);
                point.domega[k] =
                    angular_from_rotation_rate(&pose.rotation.map(|x| x.eps), &point.rotation);
            }
            self.dual[k].eps = T::from(0.0);
        }
    }
}

fn jacobian_in_one_pass<const N: usize, T: Real>(
    seg: &Segment,
    q: &[T],
    along: &[f64],
    points: &mut [LocalPoint<T>],
) {
    let seeded: [DualVec<T, Const<N>>; N] = std::array::from_fn(|j| {
        DualVec::new(q[j], Derivative::derivative_generic(Const::<N>, U1, j))
    });
    let shape = seg.shape(&seeded);
    let grad = |x: &DualVec<T, Const<N>>| x.eps.unwrap_generic(Const::<N>, U1);
    for (point, &s) in points.iter_mut().zip(along) {
        let pose = shape.pose_at(s);
        point.rotation = pose.rotation.map(|x| x.re);
        point.position = pose.position.map(|x| x.re);
        let dp: [_; 3] = std::array::from_fn(|r| grad(&pose.position[r]));
        let dr: [_; 9] = std::array::from_fn(|i| grad(&pose.rotation[i]));
        for k in 0..N {
            point.dp[k] = Vector3::new(dp[0][k], dp[1][k], dp[2][k]);
            let drk = Matrix3::from_fn(|r, c| dr[r + 3 * c][k]);
            point.domega[k] = angular_from_rotation_rate(&drk, &point.rotation);
        }
    }
}

impl<T: Real> LocalPoint<T> {
    /// Moves the local state through the base frame's state into `out`; the segment's
    /// coordinates are `offset..offset + dof`.
    fn compose(&self, base: &FrameState<T>, offset: usize, dof: usize, out: &mut FrameState<T>) {
        let rb = base.pose.rotation;
        let r = rb * self.position;
        out.pose = Pose {
            rotation: rb * self.rotation,
            position: base.pose.position + r,
        };
        for c in 0..base.active {
            out.jacobian_linear[c] = base.jacobian_linear[c] + base.jacobian_angular[c].cross(&r);
            out.jacobian_angular[c] = base.jacobian_angular[c];
        }
        for k in 0..dof {
            out.jacobian_linear[offset + k] = rb * self.dp[k];
            out.jacobian_angular[offset + k] = rb * self.domega[k];
        }
        out.active = offset + dof;
        if self.with_velocity {
            let wb = base.angular_velocity;
            let rel_v = rb * self.velocity;
            let rel_w = rb * self.omega;
            out.linear_velocity = base.linear_velocity + wb.cross(&r) + rel_v;
            out.angular_velocity = wb + rel_w;
            out.linear_bias = base.linear_bias
                + base.angular_bias.cross(&r)
                + wb.cross(&wb.cross(&r))
                + wb.cross(&rel_v) * T::from(2.0)
                + rb * self.acceleration;
            out.angular_bias =
                base.angular_bias + wb.cross(&rel_w) + rb * self.angular_acceleration;
        } else {
            let z = Vector3::zeros();
            (
                out.linear_velocity,
                out.angular_velocity,
                out.linear_bias,
                out.angular_bias,
            ) = (z, z, z, z);
        }
    }
}
