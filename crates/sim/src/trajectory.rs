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
        match self {
            Trajectory::MinimumJerk { from, to, duration } => {
                leg(from, to, t / duration, *duration)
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
                )
            }
            Trajectory::Constant { value, .. } => {
                let z = DVector::zeros(value.len());
                (value.clone(), z.clone(), z)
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
                let n = start.len();
                let (mut y, mut v, mut acc) = (start.clone(), DVector::zeros(n), DVector::zeros(n));
                for i in 0..n {
                    let w = 2.0 * std::f64::consts::PI * frequency[i];
                    let (sin, cos) = (w * t + phase[i]).sin_cos();
                    let g = centre[i] + amplitude[i] * sin;
                    let dg = amplitude[i] * w * cos;
                    let ddg = -amplitude[i] * w * w * sin;
                    y[i] += a * g;
                    v[i] = da * g + a * dg;
                    acc[i] = dda * g + 2.0 * da * dg + a * ddg;
                }
                (y, v, acc)
            }
        }
    }

    /// The output at `t = 0`.
    pub fn start(&self) -> DVector<f64> {
        self.sample(0.0).0
    }
}

fn leg(
    from: &DVector<f64>,
    to: &DVector<f64>,
    tau: f64,
    tf: f64,
) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
    let (s, ds, dds) = min_jerk_profile(tau, tf);
    let delta = to - from;
    (from + &delta * s, &delta * ds, &delta * dds)
}

#[cfg(test)]
mod tests {
    use super::*;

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
