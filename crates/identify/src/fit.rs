//! Equation error: the physical parameters that make `M q̈ + C q̇ + G + D q̇ + K q − A(q) u`
//! smallest over the recorded samples, by weighted linear least squares, with standard errors,
//! the condition number, and the directions the data cannot separate (docs/identify.md).

use crate::smooth::SavitzkyGolay;
use dynamics::{Data, Model, actuation_matrix, bias, mass_matrix};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// One recorded trial, uniformly sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Where it came from (for messages).
    pub name: String,
    /// Sample times (s), uniform.
    pub time: Vec<f64>,
    /// Measured configurations.
    pub q: Vec<DVector<f64>>,
    /// Applied actuator inputs (tendon tensions, N).
    pub u: Vec<DVector<f64>>,
    /// How the input went from one sample to the next.
    pub hold: Hold,
}

impl Trial {
    /// The mean sample period (s), from the first and last sample times; `None` below two
    /// samples.
    pub fn sample_period(&self) -> Option<f64> {
        let len = self.time.len();
        (len > 1).then(|| (self.time[len - 1] - self.time[0]) / (len - 1) as f64)
    }
}

/// How a recorded input went between samples.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum Hold {
    /// Linearly to the next sample's (the twin's trials).
    #[default]
    Linear,
    /// Held until the next sample's (a rig: each period's currents stay until the next),
    /// starting `delay` (s, `0 ≤ delay < dt`) after the sample's configuration was read: the
    /// time a rig's period spends between reading the encoders and writing the command.
    ZeroOrder {
        /// Seconds from the configuration's sample to the input taking effect.
        delay: f64,
    },
}

impl Hold {
    /// Which sample's input is in effect `offset` (s, `0 ≤ offset < dt`) after sample `k`:
    /// its own, or for a delayed hold the one before it until `delay` has passed (a linear
    /// hold is taken at its sample).
    pub fn input_index(self, k: usize, offset: f64) -> usize {
        match self {
            Hold::ZeroOrder { delay } if offset < delay => k.saturating_sub(1),
            _ => k,
        }
    }

    /// The input in effect at sample `k` of a trial whose inputs are `u` (sample `k`'s own
    /// one, or for a delayed hold, the one before it until `delay` has passed): the weights of
    /// `(u_k, u_{k−1})` averaged over the interval `[t_k, t_k+1]`.
    fn interval_weights(self, dt: f64) -> (f64, f64) {
        match self {
            Hold::Linear => (1.0, 0.0),
            Hold::ZeroOrder { delay } => {
                let late = (delay / dt).clamp(0.0, 1.0);
                (1.0 - late, late)
            }
        }
    }
}

/// The samples the regression uses: `q`, `q̇`, `q̈` from smoothing, `u` as applied; trial
/// after trial.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Samples {
    /// Where each trial's samples start, its sample period (s) and its input's hold.
    pub trials: Vec<(usize, f64, Hold)>,
    /// Configurations.
    pub q: Vec<DVector<f64>>,
    /// Velocities.
    pub qdot: Vec<DVector<f64>>,
    /// Accelerations.
    pub qddot: Vec<DVector<f64>>,
    /// Actuator inputs.
    pub u: Vec<DVector<f64>>,
}

/// A parameter to fit: its name and the value the fit starts from (and linearises about).
#[derive(Debug, Clone, PartialEq)]
pub struct Free {
    /// Name (`kappa`, `mass`, …).
    pub name: String,
    /// Starting value.
    pub start: f64,
}

/// The fitted parameters and what the data says about them.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Names, in the order given.
    pub names: Vec<String>,
    /// Fitted values.
    pub values: Vec<f64>,
    /// Standard errors (from the residual and the regressor at the optimum).
    pub std_errors: Vec<f64>,
    /// Condition number of the column-scaled, weighted regressor.
    pub condition: f64,
    /// Equations used (samples × coordinates).
    pub rows: usize,
    /// RMS equation residual per coordinate (N·m or N), at the fitted values.
    pub residual_rms: Vec<f64>,
    /// Singular values of the column-scaled, weighted regressor, largest first.
    pub singular_values: Vec<f64>,
    /// The fraction of the weighted equations the fit leaves unexplained, `‖W r‖ / ‖W b‖`.
    pub unexplained: f64,
    /// How much the standard errors were widened for residuals that are not white.
    pub inflation: f64,
}

/// Why no fit came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// A trial is too short, or samples are not uniform, or not finite.
    #[error("{0}")]
    Data(String),
    /// The start values do not make a model, or the model cannot be evaluated.
    #[error("model: {0}")]
    Model(String),
    /// A parameter does not enter the equations linearly (equation error cannot fit it).
    #[error(
        "{name} does not enter the equations linearly for this robot (curvature {deviation:.1e} of its effect): fit it by output error, or fix it"
    )]
    Nonlinear {
        /// The parameter.
        name: String,
        /// Relative second difference of the residuals along it.
        deviation: f64,
    },
    /// Directions of the parameters the data cannot separate.
    #[error("{}", unidentifiable_message(.groups, *.condition))]
    Unidentifiable {
        /// Each group: the parameters (with their weights) that move together unseen.
        groups: Vec<Vec<(String, f64)>>,
        /// The regressor's condition number.
        condition: f64,
    },
    /// Parameters the data determine only loosely: each with its relative standard error,
    /// and the weakest direction of the data.
    #[error("{}", undetermined_message(.loose, .direction, *.limit))]
    Undetermined {
        /// Parameter and relative standard error.
        loose: Vec<(String, f64)>,
        /// The direction (parameter and weight) along which the data say least.
        direction: Vec<(String, f64)>,
        /// The largest relative standard error accepted.
        limit: f64,
    },
    /// The fit came out with a value no arm has.
    #[error(
        "the fit gives {name} = {value:.4e}, which is not > 0: the data do not determine it (too little excitation, or a model that does not describe the arm)"
    )]
    Nonphysical {
        /// The parameter.
        name: String,
        /// Its fitted value.
        value: f64,
    },
}

fn unidentifiable_message(groups: &[Vec<(String, f64)>], condition: f64) -> String {
    let described: Vec<String> = groups
        .iter()
        .map(|g| {
            let names: Vec<String> = g.iter().map(|(n, w)| format!("{n} ({w:+.2})")).collect();
            names.join(", ")
        })
        .collect();
    format!(
        "the data cannot separate {} (condition number {condition:.1e}): they change the equations together; fix one (leave it out of --free) or record data that moves them apart (static holds at several tensions separate mass from stiffness)",
        described.join("; and ")
    )
}

fn undetermined_message(
    loose: &[(String, f64)],
    direction: &[(String, f64)],
    limit: f64,
) -> String {
    let loose: Vec<String> = loose
        .iter()
        .map(|(n, e)| format!("{n} to ±{:.0} %", 100.0 * e))
        .collect();
    let direction: Vec<String> = direction
        .iter()
        .map(|(n, w)| format!("{n} {w:+.2}"))
        .collect();
    format!(
        "the data determine {} only (more than ±{:.0} %); they move together along {}, the direction the data say least about: fix one of them (leave it out of --free, e.g. a tendon radius measured on the arm) or record data that separates them",
        loose.join(", "),
        100.0 * limit,
        direction.join(", ")
    )
}

/// A direction whose singular value is below this fraction of the largest is not in the data.
pub const RANK_TOLERANCE: f64 = 1e-7;
/// Largest relative curvature along a parameter still taken as linear.
pub const LINEARITY_TOLERANCE: f64 = 1e-6;

/// `q`, `q̇`, `q̈` of every trial by `filter`, its ends dropped; `u` at the same samples.
pub fn differentiate(trials: &[Trial], filter: &SavitzkyGolay) -> Result<Samples, FitError> {
    let mut out = Samples::default();
    let m = filter.half_width();
    for trial in trials {
        let len = trial.time.len();
        if len < 2 * m + 2 || trial.q.len() != len || trial.u.len() != len {
            return Err(FitError::Data(format!(
                "{}: {len} samples; smoothing needs more than {}",
                trial.name,
                2 * m + 1
            )));
        }
        let dt = trial.sample_period().unwrap_or(f64::NAN);
        if dt.is_nan() || dt <= 0.0 {
            return Err(FitError::Data(format!(
                "{}: the time column does not increase",
                trial.name
            )));
        }
        for (k, w) in trial.time.windows(2).enumerate() {
            if ((w[1] - w[0]) - dt).abs() > 1e-6 * dt.max(1e-3) {
                return Err(FitError::Data(format!(
                    "{}: samples {k} and {} are {:.6} s apart, not the trial's {dt:.6} s: identification needs uniform samples",
                    trial.name,
                    k + 1,
                    w[1] - w[0]
                )));
            }
        }
        let n = trial.q[0].len();
        let kept = len - 2 * m;
        out.trials.push((out.q.len(), dt, trial.hold));
        let mut columns = Vec::with_capacity(n);
        for i in 0..n {
            let signal: Vec<f64> = trial.q.iter().map(|q| q[i]).collect();
            columns.push(filter.apply(&signal, dt));
        }
        for k in 0..kept {
            let pick = |d: usize| DVector::from_fn(n, |i, _| columns[i][d][k]);
            out.q.push(pick(0));
            out.qdot.push(pick(1));
            out.qddot.push(pick(2));
            out.u.push(trial.u[k + m].clone());
        }
    }
    Ok(out)
}

/// How the equations are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// `M q̈ + C q̇ + G + D q̇ + K q − A u = 0` at every sample (needs `q̈`).
    Pointwise,
    /// The same integrated over windows of `window` sample periods, one every `stride`
    /// samples: `[M q̇]ₐᵇ + ∫ₐᵇ (C q̇ − Ṁ q̇ + G + K q − A u) dt + D (q_b − q_a) = 0`
    /// (trapezoid rule). No `q̈`; damping from `Δq` alone; noise averaged over the window.
    Integrated {
        /// Window (samples).
        window: usize,
        /// Samples between windows.
        stride: usize,
    },
}

impl Default for Form {
    /// Integrated over 1 s at 100 Hz, a window every 0.1 s: long enough that the noise on
    /// `Δq` stays well below its signal, the bias of errors in the variables small.
    fn default() -> Self {
        Form::Integrated {
            window: 100,
            stride: 10,
        }
    }
}

/// Where each trial's samples end.
/// The trial (index into `s.trials`) sample `k` belongs to.
fn trial_of(s: &Samples, k: usize) -> usize {
    s.trials
        .iter()
        .rposition(|&(start, _, _)| start <= k)
        .unwrap_or(0)
}

fn trial_ends(s: &Samples) -> Vec<usize> {
    (s.trials.iter().skip(1).map(|t| t.0))
        .chain(std::iter::once(s.q.len()))
        .collect()
}

/// The windows `(a, b)` (sample indices within a trial of `len`) of the integrated form.
fn windows(len: usize, window: usize, stride: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..len)
        .step_by(stride.max(1))
        .take_while(move |a| a + window < len)
        .map(move |a| (a, a + window))
}

/// Each row's weight of a constant generalised force: 1 per sample (pointwise), the
/// window's duration (integrated).
fn constant_force_weights(s: &Samples, form: Form) -> Vec<f64> {
    match form {
        Form::Pointwise => vec![1.0; s.q.len()],
        Form::Integrated { window, stride } => (s.trials.iter().zip(trial_ends(s)))
            .flat_map(|(&(start, dt, _), end)| {
                windows(end - start, window, stride).map(move |(a, b)| (b - a) as f64 * dt)
            })
            .collect(),
    }
}

/// The equation error of `model` on the samples, stacked (`form`'s rows, `n` per row).
pub fn residuals(model: &Model, s: &Samples, form: Form) -> Result<DVector<f64>, FitError> {
    let n = model.dof();
    let mut data = Data::<f64>::new(model);
    let out = match form {
        Form::Pointwise => {
            let mut out = DVector::zeros(s.q.len() * n);
            for k in 0..s.q.len() {
                let (q, qd, qdd) = (s.q[k].as_slice(), s.qdot[k].as_slice(), &s.qddot[k]);
                // A delayed hold still applies part of the previous sample's input at t_k.
                let (start, dt, hold) = s.trials[trial_of(s, k)];
                let late = match hold {
                    Hold::ZeroOrder { delay } if k > start => (delay / dt).clamp(0.0, 1.0),
                    _ => 0.0,
                };
                let u = if late > 0.0 {
                    &s.u[k] * (1.0 - late) + &s.u[k - 1] * late
                } else {
                    s.u[k].clone()
                };
                let mut r = mass_matrix(model, &mut data, q) * qdd;
                r += bias(model, &mut data, q, qd);
                r -= actuation_matrix(model, &mut data, q) * &u;
                out.rows_mut(k * n, n).copy_from(&r);
            }
            out
        }
        Form::Integrated { window, stride } => {
            let mut dual = Data::<Dual64>::new(model);
            let damping = model.damping().clone();
            // Momentum p = M q̇, integrand f = C q̇ − Ṁ q̇ + G + K q and A u per sample.
            let mut p = Vec::with_capacity(s.q.len());
            let mut f = Vec::with_capacity(s.q.len());
            let mut actuation = Vec::with_capacity(s.q.len());
            for k in 0..s.q.len() {
                let (q, qd) = (s.q[k].as_slice(), &s.qdot[k]);
                p.push(mass_matrix(model, &mut data, q) * qd);
                let seeded: Vec<Dual64> = q
                    .iter()
                    .zip(qd.iter())
                    .map(|(&x, &v)| Dual64::new(x, v))
                    .collect();
                let m_rate = mass_matrix(model, &mut dual, &seeded).map(|x| x.eps);
                let mut r = bias(model, &mut data, q, qd.as_slice()) - &damping * qd;
                r -= m_rate * qd;
                f.push(r);
                actuation.push(actuation_matrix(model, &mut data, q).clone());
            }
            let mut rows: Vec<DVector<f64>> = Vec::new();
            for (&(start, dt, hold), end) in s.trials.iter().zip(trial_ends(s)) {
                // Cumulative trapezoid of f − A u over the trial; a held input is the one of
                // the interval's start: ∫ A(q) u_k dt ≈ (A_k + A_k+1)/2 u_k dt, the previous
                // one for the first `delay` of it.
                let mut integral = vec![DVector::zeros(n); end - start];
                let (own, before) = hold.interval_weights(dt);
                for k in 1..end - start {
                    let (a, b) = (start + k - 1, start + k);
                    let input = match hold {
                        Hold::Linear => &actuation[a] * &s.u[a] + &actuation[b] * &s.u[b],
                        Hold::ZeroOrder { .. } => {
                            let previous = &s.u[a.saturating_sub(1).max(start)];
                            (&actuation[a] + &actuation[b]) * (&s.u[a] * own + previous * before)
                        }
                    };
                    integral[k] = &integral[k - 1] + (&f[a] + &f[b] - input) * (dt / 2.0);
                }
                for (a, b) in windows(end - start, window, stride) {
                    let r = &p[start + b] - &p[start + a]
                        + (&integral[b] - &integral[a])
                        + &damping * (&s.q[start + b] - &s.q[start + a]);
                    rows.push(r);
                }
            }
            let mut out = DVector::zeros(rows.len() * n);
            for (k, r) in rows.iter().enumerate() {
                out.rows_mut(k * n, n).copy_from(r);
            }
            out
        }
    };
    if out.iter().any(|x| !x.is_finite()) {
        return Err(FitError::Data(
            "the equations are not finite at some sample (a configuration the model cannot evaluate)".into(),
        ));
    }
    Ok(out)
}

/// How to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// How the equations are written.
    pub form: Form,
    /// A parameter whose relative standard error exceeds this is not reported as fitted.
    pub max_relative_error: f64,
    /// Coordinates that get an unknown constant generalised force (index, name), fitted
    /// alongside: on the rig, `δL` is measured from a calibration that itself rests on the
    /// model, so its offset `c` is unknown and `κ_δL c` a constant force on its row.
    pub constant_forces: Vec<(usize, String)>,
    /// Fit the held input's delay ([`Hold::ZeroOrder`]'s `delay`, s) alongside, as
    /// [`INPUT_DELAY`], where the data's input is held (a rig's): the time from a period's
    /// sample to its command taking effect, which the host measures only in part (the
    /// devices' own latency is not in its clock) and which otherwise reads as damping
    /// (`κ τ` on each row: 2 ms is +14 N·s/m on the rig's δL).
    pub fit_input_delay: bool,
}

/// The name [`FitOptions::fit_input_delay`] reports the delay under (s).
pub const INPUT_DELAY: &str = "input_delay";

impl Default for FitOptions {
    /// Integrated equations; parameters known to ±10 %; a held input's delay fitted.
    fn default() -> Self {
        Self {
            form: Form::default(),
            max_relative_error: 0.1,
            constant_forces: Vec::new(),
            fit_input_delay: true,
        }
    }
}

/// Fits `free` by equation error on `samples`: `build` makes the model of a parameter vector
/// (in `free`'s order; the others as the robot file has them). Errors name what the data
/// cannot determine.
pub fn equation_error(
    samples: &Samples,
    free: &[Free],
    build: &(dyn Fn(&[f64]) -> Result<Model, String> + Sync),
    options: &FitOptions,
) -> Result<Fit, FitError> {
    let form = options.form;
    let p = free.len();
    let theta0: Vec<f64> = free.iter().map(|f| f.start).collect();
    let model0 = build(&theta0).map_err(FitError::Model)?;
    let n = model0.dof();
    let rows = residuals(&model0, samples, form)?.len();
    if rows < 10 * p.max(1) {
        return Err(FitError::Data(format!(
            "{} samples give {rows} equations for {p} parameters: record more",
            samples.q.len()
        )));
    }
    // The residuals at θ₀ and at θ₀ ± h eᵢ: each parameter's column (exact where the
    // equations are linear in it, which the second difference checks).
    let steps: Vec<f64> = theta0.iter().map(|t| 1e-3 * t.abs().max(1e-9)).collect();
    let shifted = |i: usize, sign: f64| {
        let mut t = theta0.clone();
        t[i] += sign * steps[i];
        t
    };
    let mut points = vec![theta0.clone()];
    for i in 0..p {
        points.push(shifted(i, 1.0));
        points.push(shifted(i, -1.0));
    }
    let evaluated: Vec<Result<DVector<f64>, FitError>> = std::thread::scope(|scope| {
        let workers = std::thread::available_parallelism().map_or(1, usize::from);
        let chunk = points.len().div_ceil(workers);
        let handles: Vec<_> = points
            .chunks(chunk)
            .map(|group| {
                scope.spawn(move || {
                    group
                        .iter()
                        .map(|t| {
                            let model = build(t).map_err(FitError::Model)?;
                            residuals(&model, samples, form)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join()
                    .unwrap_or_else(|_| vec![Err(FitError::Model("a worker panicked".into()))])
            })
            .collect()
    });
    let evaluated = evaluated.into_iter().collect::<Result<Vec<_>, _>>()?;
    let r0 = &evaluated[0];
    let mut y = DMatrix::zeros(rows, p);
    for i in 0..p {
        let (plus, minus) = (&evaluated[1 + 2 * i], &evaluated[2 + 2 * i]);
        let column = (plus - minus) / (2.0 * steps[i]);
        let effect = (plus - minus).norm();
        let curvature = (plus + minus - r0 * 2.0).norm();
        let deviation = curvature / effect.max(1e-300);
        if effect == 0.0 {
            return Err(FitError::Unidentifiable {
                groups: vec![vec![(free[i].name.clone(), 1.0)]],
                condition: f64::INFINITY,
            });
        }
        if deviation > LINEARITY_TOLERANCE {
            return Err(FitError::Nonlinear {
                name: free[i].name.clone(),
                deviation,
            });
        }
        y.set_column(i, &column);
    }
    // r(θ) = Y θ + c: the equations say Y θ = −c.
    let c = r0 - &y * DVector::from_column_slice(&theta0);
    let b = -c;
    // The constant forces: their own columns, the model does not see them.
    let forces = &options.constant_forces;
    let y = if forces.is_empty() {
        y
    } else {
        let per_row = constant_force_weights(samples, form);
        let mut wide = DMatrix::zeros(rows, p + forces.len());
        wide.columns_mut(0, p).copy_from(&y);
        for (j, (coordinate, _)) in forces.iter().enumerate() {
            if *coordinate >= n {
                return Err(FitError::Data(format!(
                    "a constant force on coordinate {coordinate}: the robot has {n}"
                )));
            }
            for (k, w) in per_row.iter().enumerate() {
                wide[(k * n + coordinate, p + j)] = *w;
            }
        }
        wide
    };
    let mut all: Vec<Free> = free
        .iter()
        .cloned()
        .chain(forces.iter().map(|(_, name)| Free {
            name: name.clone(),
            start: 0.0,
        }))
        .collect();
    // A held input's delay: the equations are linear in it (each interval's integral blends
    // u_k and u_k−1 by it), so its column is a difference of two delays at θ₀ (exact unless
    // the tendon radius, which scales A, is free too: then to first order).
    let held = |hold: &Hold| matches!(hold, Hold::ZeroOrder { .. });
    let (y, b) = if options.fit_input_delay && samples.trials.iter().any(|t| held(&t.2)) {
        let start = samples
            .trials
            .iter()
            .find_map(|t| match t.2 {
                Hold::ZeroOrder { delay } => Some(delay),
                Hold::Linear => None,
            })
            .unwrap_or(0.0);
        let step = 1e-3;
        let mut later = samples.clone();
        for (_, _, hold) in &mut later.trials {
            if let Hold::ZeroOrder { delay } = hold {
                *delay += step;
            }
        }
        let column = (residuals(&model0, &later, form)? - r0) / step;
        let mut wide = DMatrix::zeros(rows, y.ncols() + 1);
        wide.columns_mut(0, y.ncols()).copy_from(&y);
        wide.set_column(y.ncols(), &column);
        all.push(Free {
            name: INPUT_DELAY.to_string(),
            start,
        });
        // r(θ, τ) = Y θ + c + (τ − τ₀) column.
        (wide, b + column * start)
    } else {
        (y, b)
    };
    let free = &all[..];
    let p_all = free.len();
    // Weights: one per coordinate, from an unweighted pass's residuals (N·m and N rows meet).
    let ones = vec![1.0; n];
    let theta1 = solve(&y, &b, &ones, free)?.theta;
    let sigma = rms_per_coordinate(&(&y * &theta1 - &b), n);
    let weights: Vec<f64> = sigma.iter().map(|s| 1.0 / s.max(1e-12)).collect();
    let Solution {
        theta,
        cov: cov_unit,
        condition,
        singular_values,
        weakest,
    } = solve(&y, &b, &weights, free)?;
    let residual = &y * &theta - &b;
    let weighted: f64 = residual
        .iter()
        .enumerate()
        .map(|(k, r)| (r * weights[k % n]).powi(2))
        .sum();
    let s2 = weighted / (rows - p_all).max(1) as f64;
    let explained: f64 = b
        .iter()
        .enumerate()
        .map(|(k, x)| (x * weights[k % n]).powi(2))
        .sum();
    let unexplained = (weighted / explained.max(1e-300)).sqrt();
    let inflation = correlation_inflation(&residual, n);
    let _ = weights.len();
    let std_errors: Vec<f64> = (0..p_all)
        .map(|i| (cov_unit[(i, i)] * s2 * inflation).sqrt())
        .collect();
    // The physical parameters only: a constant force may rightly be about 0.
    let loose: Vec<(String, f64)> = (free.iter().zip(&std_errors).zip(theta.iter()))
        .take(p)
        .map(|((f, e), v)| (f.name.clone(), e / v.abs().max(1e-300)))
        .filter(|(_, rel)| rel.is_nan() || *rel > options.max_relative_error)
        .collect();
    if !loose.is_empty() {
        let direction = (free.iter().zip(&weakest))
            .filter(|(_, w)| w.abs() > 0.2)
            .map(|(f, w)| (f.name.clone(), *w))
            .collect();
        return Err(FitError::Undetermined {
            loose,
            direction,
            limit: options.max_relative_error,
        });
    }
    for (i, f) in free.iter().enumerate().take(p) {
        if theta[i].is_nan() || theta[i] <= 0.0 {
            return Err(FitError::Nonphysical {
                name: f.name.clone(),
                value: theta[i],
            });
        }
    }
    Ok(Fit {
        names: free.iter().map(|f| f.name.clone()).collect(),
        values: theta.iter().copied().collect(),
        std_errors,
        condition,
        rows,
        residual_rms: rms_per_coordinate(&residual, n),
        singular_values,
        unexplained,
        inflation,
    })
}

/// The variance inflation of residuals `r` (`n` coordinates interleaved) that are not white
/// (smoothing, windows that overlap, model error): they carry fewer independent equations
/// than rows, so the AR(1) factor `(1 + ρ₁)/(1 − ρ₁)` of the worst coordinate, `ρ₁` the lag-1
/// autocorrelation of its residuals, at most the samples per coordinate.
pub fn correlation_inflation(r: &DVector<f64>, n: usize) -> f64 {
    let n = n.max(1);
    (0..n)
        .map(|c| {
            let series: Vec<f64> = r.iter().skip(c).step_by(n).copied().collect();
            let energy: f64 = series.iter().map(|x| x * x).sum();
            let lag: f64 = series.windows(2).map(|w| w[0] * w[1]).sum();
            let rho = (lag / energy.max(1e-300)).clamp(0.0, 0.9999);
            (1.0 + rho) / (1.0 - rho)
        })
        .fold(1.0, f64::max)
        .min((r.len() / n) as f64)
}

/// The RMS of residuals `r` per coordinate (`n` interleaved).
pub fn rms_per_coordinate(r: &DVector<f64>, n: usize) -> Vec<f64> {
    let count = (r.len() / n).max(1) as f64;
    (0..n)
        .map(|i| (r.iter().skip(i).step_by(n).map(|x| x * x).sum::<f64>() / count).sqrt())
        .collect()
}

/// What [`solve`] finds.
struct Solution {
    theta: DVector<f64>,
    /// `(YᵀW²Y)⁻¹`.
    cov: DMatrix<f64>,
    condition: f64,
    /// Largest first.
    singular_values: Vec<f64>,
    /// The weakest direction in the scaled parameters.
    weakest: Vec<f64>,
}

/// Weighted least squares `min ‖W (Y θ − b)‖` by the SVD of the column-scaled `W Y`: the
/// solution, `(YᵀW²Y)⁻¹`, and the condition number; a direction below [`RANK_TOLERANCE`] is
/// an error naming the parameters in it.
fn solve(
    y: &DMatrix<f64>,
    b: &DVector<f64>,
    weights: &[f64],
    free: &[Free],
) -> Result<Solution, FitError> {
    let n = weights.len();
    let p = y.ncols();
    let mut wy = y.clone();
    let mut wb = b.clone();
    for k in 0..y.nrows() {
        let w = weights[k % n];
        wy.row_mut(k).scale_mut(w);
        wb[k] *= w;
    }
    let scale: Vec<f64> = (0..p).map(|i| wy.column(i).norm().max(1e-300)).collect();
    for (i, s) in scale.iter().enumerate() {
        wy.column_mut(i).scale_mut(1.0 / s);
    }
    let svd = wy.svd(true, true);
    let (Some(u), Some(v_t)) = (&svd.u, &svd.v_t) else {
        return Err(FitError::Model("the SVD did not converge".into()));
    };
    let sv = &svd.singular_values;
    let largest = sv.max();
    let smallest = sv.min();
    let condition = largest / smallest.max(1e-300);
    let null: Vec<usize> = (0..p)
        .filter(|&j| sv[j] < RANK_TOLERANCE * largest)
        .collect();
    if !null.is_empty() {
        let groups = null
            .iter()
            .map(|&j| {
                (0..p)
                    .filter(|&i| v_t[(j, i)].abs() > 0.2)
                    .map(|i| (free[i].name.clone(), v_t[(j, i)]))
                    .collect()
            })
            .collect();
        return Err(FitError::Unidentifiable { groups, condition });
    }
    let utb = u.transpose() * &wb;
    let mut scaled = DVector::zeros(p);
    for j in 0..p {
        scaled += v_t.row(j).transpose() * (utb[j] / sv[j]);
    }
    let theta = DVector::from_fn(p, |i, _| scaled[i] / scale[i]);
    // (YᵀW²Y)⁻¹ = S⁻¹ V Σ⁻² Vᵀ S⁻¹.
    let cov = DMatrix::from_fn(p, p, |a, c| {
        (0..p)
            .map(|j| v_t[(j, a)] * v_t[(j, c)] / (sv[j] * sv[j]))
            .sum::<f64>()
            / (scale[a] * scale[c])
    });
    let mut values: Vec<f64> = sv.iter().copied().collect();
    values.sort_by(|a, b| b.total_cmp(a));
    // The weakest direction in the scaled parameters (each parameter by its effect).
    let j = (0..p).min_by(|&a, &b| sv[a].total_cmp(&sv[b])).unwrap_or(0);
    let weakest: Vec<f64> = (0..p).map(|i| v_t[(j, i)]).collect();
    Ok(Solution {
        theta,
        cov,
        condition,
        singular_values: values,
        weakest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::excitation::tests::rig;

    /// Samples at arbitrary states: the equations need not hold for the structure checks.
    fn samples() -> Samples {
        let n = 200;
        let wave = |k: usize, f: f64, a: f64| a * (f * k as f64 * 0.01).sin();
        Samples {
            trials: vec![(0, 0.01, Hold::Linear)],
            q: (0..n)
                .map(|k| {
                    DVector::from_vec(vec![
                        wave(k, 3.0, 0.1),
                        wave(k, 2.0, 0.1),
                        wave(k, 5.0, 1e-3),
                    ])
                })
                .collect(),
            qdot: (0..n)
                .map(|k| {
                    DVector::from_vec(vec![
                        wave(k, 3.3, 0.3),
                        wave(k, 2.2, 0.2),
                        wave(k, 5.5, 5e-3),
                    ])
                })
                .collect(),
            qddot: (0..n)
                .map(|k| {
                    DVector::from_vec(vec![
                        wave(k, 1.3, 1.0),
                        wave(k, 1.7, 1.0),
                        wave(k, 2.5, 0.1),
                    ])
                })
                .collect(),
            u: (0..n)
                .map(|k| DVector::from_fn(4, |i, _| 5.0 + wave(k, 1.0 + i as f64, 3.0)))
                .collect(),
        }
    }

    fn with(
        build: impl Fn(&mut dynamics::Elasticity, &[f64]),
    ) -> impl Fn(&[f64]) -> Result<Model, String> {
        move |theta: &[f64]| {
            let base = rig();
            let mut segments = base.segments().to_vec();
            build(&mut segments[0].elasticity, theta);
            Model::new(
                segments,
                vec![],
                base.gravity(),
                base.actuation().cloned(),
                8,
            )
            .map_err(|e| e.to_string())
        }
    }

    fn free(names: &[(&str, f64)]) -> Vec<Free> {
        names
            .iter()
            .map(|(n, s)| Free {
                name: (*n).into(),
                start: *s,
            })
            .collect()
    }

    #[test]
    fn two_parameters_with_one_effect_are_named_as_inseparable() {
        // κ = a + b: the data see only the sum.
        let build = with(|e, t| e.kappa = t[0] + t[1]);
        let err = equation_error(
            &samples(),
            &free(&[("a", 4.0), ("b", 6.0)]),
            &build,
            &FitOptions::default(),
        )
        .expect_err("inseparable");
        match &err {
            FitError::Unidentifiable { groups, .. } => {
                let names: Vec<&str> = groups[0].iter().map(|(n, _)| n.as_str()).collect();
                assert_eq!(names, ["a", "b"], "{err}");
            }
            other => panic!("{other}"),
        }
        assert!(
            err.to_string()
                .contains("cannot separate a (+0.71), b (-0.71)")
                || err
                    .to_string()
                    .contains("cannot separate a (-0.71), b (+0.71)"),
            "{err}"
        );
    }

    #[test]
    fn a_parameter_that_enters_nonlinearly_is_refused() {
        let build = with(|e, t| e.kappa = t[0] * t[0]);
        let err = equation_error(
            &samples(),
            &free(&[("root_kappa", 3.0)]),
            &build,
            &FitOptions::default(),
        )
        .expect_err("κ = s² is not linear in s");
        assert!(matches!(err, FitError::Nonlinear { .. }), "{err}");
        assert!(
            err.to_string()
                .starts_with("root_kappa does not enter the equations linearly"),
            "{err}"
        );
    }

    #[test]
    fn a_parameter_with_no_effect_is_named() {
        // κ_φ does not exist in ΔPCC's equations.
        let build = with(|e, t| e.kappa_phi = t[0]);
        let err = equation_error(
            &samples(),
            &free(&[("kappa_phi", 1.0)]),
            &build,
            &FitOptions::default(),
        );
        assert!(
            err.is_err(),
            "a parameter the equations do not contain cannot be fitted"
        );
    }

    /// A held input that takes effect `τ` after its sample reads as damping unless fitted:
    /// data made exact for `κ, d, κ_δL, d_δL` and a delay of 3 ms (the pointwise equations,
    /// `u` solved so that each sample's blend of `u_k` and `u_k−1` gives the model's force),
    /// recorded as undelayed, give back all five from starts 20 % off; with the delay left out
    /// the damping comes out wrong.
    #[test]
    fn a_held_inputs_delay_is_fitted_and_otherwise_reads_as_damping() {
        let truth = [7.0, 7.5, 7000.0, 150.0];
        let build = with(|e, t| {
            (e.kappa, e.d, e.kappa_dl, e.d_dl) = (t[0], t[1], t[2], t[3]);
        });
        let model = build(&truth).expect("model");
        let (dt, delay) = (0.01, 3e-3);
        let late = delay / dt;
        let mut s = samples();
        let mut data = Data::<f64>::new(&model);
        let mut previous: Option<DVector<f64>> = None;
        for k in 0..s.q.len() {
            let (q, qd) = (s.q[k].as_slice(), s.qdot[k].as_slice());
            let force =
                mass_matrix(&model, &mut data, q) * &s.qddot[k] + bias(&model, &mut data, q, qd);
            let a = actuation_matrix(&model, &mut data, q).clone();
            let effective = a.pseudo_inverse(1e-12).expect("A⁺") * force;
            // (1 − λ) u_k + λ u_k−1 = effective (λ < ½: the recursion is stable).
            let u = match &previous {
                None => effective,
                Some(p) => (effective - p * late) / (1.0 - late),
            };
            s.u[k] = u.clone();
            previous = Some(u);
        }
        s.trials = vec![(0, dt, Hold::ZeroOrder { delay: 0.0 })];
        let starts = free(&[
            ("kappa", 0.8 * truth[0]),
            ("d", 1.2 * truth[1]),
            ("kappa_dl", 0.8 * truth[2]),
            ("d_dl", 1.2 * truth[3]),
        ]);
        let options = FitOptions {
            form: Form::Pointwise,
            max_relative_error: 1.0,
            ..FitOptions::default()
        };
        let fit = equation_error(&s, &starts, &build, &options).expect("a fit");
        assert_eq!(fit.names.last().map(String::as_str), Some(INPUT_DELAY));
        for (i, t) in truth.iter().enumerate() {
            assert!(
                (fit.values[i] / t - 1.0).abs() < 1e-6,
                "{}: {}",
                fit.names[i],
                fit.values[i]
            );
        }
        assert!(
            (fit.values[4] - delay).abs() < 1e-9,
            "delay {}",
            fit.values[4]
        );
        // Left out, the delay is taken as recorded (0): the damping absorbs it.
        let fixed = FitOptions {
            fit_input_delay: false,
            ..options
        };
        let wrong = equation_error(&s, &starts, &build, &fixed).expect("a fit");
        let d_dl = wrong.values[3] / truth[3] - 1.0;
        assert!(
            d_dl.abs() > 0.05,
            "d_δL {:+.3} % without the delay",
            100.0 * d_dl
        );
    }
}
