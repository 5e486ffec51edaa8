//! Reference trajectories `y_d(t)` with analytic `ẏ_d`, `ÿ_d` (model-spec §6).

use nalgebra::DVector;

/// A desired output over `[0, duration]`.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// `y(τ) = y₀ + (y_f − y₀)(10τ³ − 15τ⁴ + 6τ⁵)`, `τ = t/t_f`; held at `y_f` after `t_f`.
    MinimumJerk {
        /// Start output.
        from: DVector<f64>,
        /// End output.
        to: DVector<f64>,
        /// `t_f` (s).
        duration: f64,
    },
    /// Minimum-jerk legs through `points`, each leg taking `duration / legs` (Back&ForthX2).
    Waypoints {
        /// At least two points, the first is the start.
        points: Vec<DVector<f64>>,
        /// Total time (s).
        duration: f64,
    },
    /// `y_d(t) = value` (Regulation).
    Constant {
        /// The held output.
        value: DVector<f64>,
        /// Trial length (s).
        duration: f64,
    },
    /// A closed periodic path entered smoothly from rest:
    /// `y(t) = y₀ + a(t) (c + A ⊙ sin(2π f t + φ))`, componentwise, with the minimum-jerk
    /// envelope `a(t) = 10τ³ − 15τ⁴ + 6τ⁵`, `τ = t/t_r` (held at 1 after the ramp `t_r`).
    /// `y(0) = y₀`, `ẏ(0) = ÿ(0) = 0`; after the ramp it is the Lissajous figure around
    /// `y₀ + c`, closed when the frequencies are integer multiples of one base frequency.
    Lissajous {
        /// `y₀`: where the robot starts (output).
        start: DVector<f64>,
        /// `c`: the path's centre, relative to `start`.
        centre: DVector<f64>,
        /// `A`: amplitude per component.
        amplitude: DVector<f64>,
        /// `f` per component (Hz).
        frequency: DVector<f64>,
        /// `φ` per component (rad).
        phase: DVector<f64>,
        /// `t_r`: length of the envelope's ramp from 0 to 1 (s, > 0).
        ramp: f64,
        /// Trial length (s).
        duration: f64,
    },
}

/// `(s, ṡ, s̈)` of the minimum-jerk profile at `τ ∈ [0, 1]` for a leg of length `tf` (s).
fn min_jerk_profile(tau: f64, tf: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    let s = t3 * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - 2.0 * t + t2) / tf;
    let dds = 60.0 * t * (1.0 - 3.0 * t + 2.0 * t2) / (tf * tf);
    if tau >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        (s, ds, dds)
    }
}

impl Trajectory {
    /// Output dimension.
    pub fn dim(&self) -> usize {
        match self {
            Trajectory::MinimumJerk { from, .. } => from.len(),
            Trajectory::Waypoints { points, .. } => points.first().map_or(0, DVector::len),
            Trajectory::Constant { value, .. } => value.len(),
            Trajectory::Lissajous { start, .. } => start.len(),
        }
    }

    /// Length of the task (s).
    pub fn duration(&self) -> f64 {
        match self {
            Trajectory::MinimumJerk { duration, .. }
            | Trajectory::Waypoints { duration, .. }
            | Trajectory::Constant { duration, .. }
            | Trajectory::Lissajous { duration, .. } => *duration,
        }
    }

    /// `(y_d, ẏ_d, ÿ_d)` at time `t` (s).
    pub fn sample(&self, t: f64) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let n = self.dim();
        let (mut y, mut v, mut a) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
        self.sample_into(t, &mut y, &mut v, &mut a);
        (y, v, a)
    }

    /// [`Trajectory::sample`] into `y`, `ydot`, `yddot` (`dim()` entries each), allocating
    /// nothing (for real-time loops).
    ///
    /// # Panics
    /// If a buffer does not have `dim()` entries.
    pub fn sample_into(
        &self,
        t: f64,
        y: &mut DVector<f64>,
        ydot: &mut DVector<f64>,
        yddot: &mut DVector<f64>,
    ) {
        let n = self.dim();
        assert!(
            y.len() == n && ydot.len() == n && yddot.len() == n,
            "buffers of {}, {}, {} for a trajectory of {n} outputs",
            y.len(),
            ydot.len(),
            yddot.len()
        );
        match self {
            Trajectory::MinimumJerk { from, to, duration } => {
                leg(from, to, t / duration, *duration, (y, ydot, yddot));
            }
            Trajectory::Waypoints { points, duration } => {
                let legs = points.len() - 1;
                let leg_time = duration / legs as f64;
                let k = ((t / leg_time).floor().max(0.0) as usize).min(legs - 1);
                leg(
                    &points[k],
                    &points[k + 1],
                    (t - k as f64 * leg_time) / leg_time,
                    leg_time,
                    (y, ydot, yddot),
                );
            }
            Trajectory::Constant { value, .. } => {
                y.copy_from(value);
                ydot.fill(0.0);
                yddot.fill(0.0);
            }
            Trajectory::Lissajous {
                start,
                centre,
                amplitude,
                frequency,
                phase,
                ramp,
                ..
            } => {
                let (a, da, dda) = min_jerk_profile(t / ramp, *ramp);
                y.copy_from(start);
                for i in 0..n {
                    let w = 2.0 * std::f64::consts::PI * frequency[i];
                    let (sin, cos) = (w * t + phase[i]).sin_cos();
                    let g = centre[i] + amplitude[i] * sin;
                    let dg = amplitude[i] * w * cos;
                    let ddg = -amplitude[i] * w * w * sin;
                    y[i] += a * g;
                    ydot[i] = da * g + a * dg;
                    yddot[i] = dda * g + 2.0 * da * dg + a * ddg;
                }
            }
        }
    }

    /// The output at `t = 0`.
    pub fn start(&self) -> DVector<f64> {
        self.sample(0.0).0
    }
}

/// One minimum-jerk leg from `from` to `to` at `τ` into `(y, ẏ, ÿ)`.
fn leg(
    from: &DVector<f64>,
    to: &DVector<f64>,
    tau: f64,
    tf: f64,
    (y, ydot, yddot): (&mut DVector<f64>, &mut DVector<f64>, &mut DVector<f64>),
) {
    let (s, ds, dds) = min_jerk_profile(tau, tf);
    for i in 0..from.len() {
        let delta = to[i] - from[i];
        y[i] = from[i] + delta * s;
        ydot[i] = delta * ds;
        yddot[i] = delta * dds;
    }
}
