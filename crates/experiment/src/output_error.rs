//! Output error (`softilc identify --output-error`): the parameters whose simulation of the
//! recorded inputs comes nearest the recorded configurations, by Levenberg–Marquardt from the
//! equation-error fit (docs/identify.md, "Output error").
//!
//! The cost is exact: each candidate is simulated by the error-controlled twin, held inputs as
//! held. The Jacobian is the forward sensitivities `S = ∂x/∂θ`, integrated along the simulated
//! trajectory by implicit Euler on a grid four times finer than the samples:
//! `Ṡ = F S + G` with `F = ∂f/∂x` by dual passes of the forward dynamics and `G = −M⁻¹ ∂r/∂θ`
//! from the equations' linearity in θ (the equation-error residual of the models one step
//! either side). A Jacobian only steers the steps, so its discretisation costs iterations,
//! never accuracy.

use crate::replay::{Replayed, replay};
use anyhow::{Result, anyhow, bail};
use dynamics::{Data, Model, forward_dynamics};
use identify::{Fit, Free, Hold, Samples, Trial};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// Converged when no physical parameter moves by more than this, relative to its value.
const STEP_TOLERANCE: f64 = 1e-6;
/// Implicit-Euler sub-steps of the sensitivities per sample.
const SENSITIVITY_SUBSTEPS: usize = 4;

/// What the refinement found.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// The free parameters, then an offset (m) per `δL` coordinate of `--dl-offset`, with
    /// standard errors from the Jacobian at the optimum.
    pub fit: Fit,
    /// Iterations taken.
    pub iterations: usize,
    /// Simulation error RMS per coordinate at the equation-error estimate, and at the end.
    pub rms_start: Vec<f64>,
    /// At the end.
    pub rms: Vec<f64>,
}

/// Refines `fit` (equation error's, of `free`) on `trials` by output error; `offsets` are the
/// coordinates whose recorded value has an unknown constant offset (`--dl-offset`: the rig's
/// `δL` rests on a calibration), fitted alongside. Errors name a simulation that fails and a
/// refinement that does not converge within `max_iterations`.
pub(crate) fn refine(
    trials: &[Trial],
    free: &[Free],
    build: &(dyn Fn(&[f64]) -> Result<Model, String> + Sync),
    fit: &Fit,
    offsets: &[(usize, String)],
    max_relative_error: f64,
    max_iterations: usize,
) -> Result<Refinement> {
    let p = free.len();
    let params = p + offsets.len();
    let n = trials
        .first()
        .and_then(|t| t.q.first())
        .map_or(0, DVector::len);
    let rms = |error: &DVector<f64>| identify::fit::rms_per_coordinate(error, n.max(1));
    let mut theta: Vec<f64> = fit.values[..p].to_vec();
    theta.extend(std::iter::repeat_n(0.0, offsets.len()));
    let (mut error, paths) = simulate_all(trials, build, &theta, p, offsets)?;
    let mut jacobian = jacobian_all(trials, build, &theta, p, offsets, &paths)?;
    let rms_start = rms(&error);
    let weights: Vec<f64> = rms_start.iter().map(|s| 1.0 / s.max(1e-12)).collect();
    let cost = |e: &DVector<f64>| -> f64 {
        (e.iter().enumerate())
            .map(|(r, x)| (x * weights[r % n]).powi(2))
            .sum()
    };
    let weigh = |e: &DVector<f64>, j: &DMatrix<f64>| {
        let (mut e, mut j) = (e.clone(), j.clone());
        for r in 0..e.len() {
            e[r] *= weights[r % n];
            j.row_mut(r).scale_mut(weights[r % n]);
        }
        (e, j)
    };
    let mut current = cost(&error);
    let mut lambda = 1e-3;
    let (mut iterations, mut converged) = (0, false);
    while iterations < max_iterations && !converged {
        iterations += 1;
        let (we, wj) = weigh(&error, &jacobian);
        let normal = wj.transpose() * &wj;
        let gradient = wj.transpose() * &we;
        let mut accepted = None;
        for _ in 0..12 {
            let mut damped = normal.clone();
            for i in 0..params {
                damped[(i, i)] += lambda * normal[(i, i)].max(1e-300);
            }
            let Some(step) = damped.cholesky().map(|ch| -ch.solve(&gradient)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate: Vec<f64> = theta.iter().zip(step.iter()).map(|(t, s)| t + s).collect();
            match simulate_all(trials, build, &candidate, p, offsets) {
                Ok((e, paths)) if cost(&e) < current => {
                    accepted = Some((candidate, e, paths, step));
                    break;
                }
                // Worse, or a model the twin cannot run (a step too far): damp harder.
                _ => lambda *= 10.0,
            }
        }
        let Some((candidate, e, paths, step)) = accepted else {
            // No step lowers the cost: at the optimum, to the damping's resolution.
            converged = true;
            break;
        };
        let moved = (0..p)
            .map(|i| step[i].abs() / candidate[i].abs().max(1e-300))
            .fold(0.0, f64::max);
        converged = moved < STEP_TOLERANCE;
        (theta, current) = (candidate, cost(&e));
        error = e;
        // Along the trajectory the accepted step was simulated on: no second simulation.
        jacobian = jacobian_all(trials, build, &theta, p, offsets, &paths)?;
        lambda = (lambda / 10.0).max(1e-12);
    }
    if !converged {
        bail!(
            "output error did not converge in {max_iterations} iterations (a step still moved a parameter by more than {STEP_TOLERANCE:e} of its value)"
        );
    }
    let (we, wj) = weigh(&error, &jacobian);
    let rows = we.len();
    let s2 = we.norm_squared() / (rows - params).max(1) as f64;
    let cov = (wj.transpose() * &wj)
        .try_inverse()
        .ok_or_else(|| anyhow!("output error: the Jacobian at the optimum is singular"))?;
    // Residuals that are not white carry fewer independent rows, as in equation error.
    let inflation = identify::fit::correlation_inflation(&we, n);
    let std_errors: Vec<f64> = (0..params)
        .map(|i| (cov[(i, i)] * s2 * inflation).sqrt())
        .collect();
    let mut names: Vec<String> = free.iter().map(|f| f.name.clone()).collect();
    names.extend(offsets.iter().map(|(_, name)| name.clone()));
    for i in 0..p {
        if theta[i].is_nan() || theta[i] <= 0.0 {
            bail!("output error: {} came out {} (not > 0)", names[i], theta[i]);
        }
        let rel = std_errors[i] / theta[i];
        if rel.is_nan() || rel > max_relative_error {
            bail!(
                "output error: the data determine {} only to ±{:.0} % (limit {:.0} %)",
                names[i],
                100.0 * rel,
                100.0 * max_relative_error
            );
        }
    }
    let recorded: f64 = (trials.iter().flat_map(|t| t.q.iter()))
        .flat_map(|q| q.iter().enumerate())
        .map(|(c, x)| (x * weights[c]).powi(2))
        .sum();
    let singular = wj.clone().svd(false, false).singular_values;
    let largest = singular.max();
    Ok(Refinement {
        fit: Fit {
            names,
            values: theta,
            std_errors,
            condition: largest / singular.min().max(1e-300),
            rows,
            residual_rms: rms(&error),
            singular_values: singular.iter().copied().collect(),
            // The weighted simulation error against the weighted recorded signal.
            unexplained: (we.norm_squared() / recorded.max(1e-300)).sqrt(),
            inflation,
        },
        iterations,
        rms_start,
        rms: rms(&error),
    })
}

/// The simulation error (simulated less recorded `q`, sample after sample, trial after trial)
/// at `theta` (`p` physical parameters, then the offsets), and each trial's simulated `q`, `q̇`.
fn simulate_all(
    trials: &[Trial],
    build: &(dyn Fn(&[f64]) -> Result<Model, String> + Sync),
    theta: &[f64],
    p: usize,
    offsets: &[(usize, String)],
) -> Result<(DVector<f64>, Vec<Replayed>)> {
    let model = build(&theta[..p]).map_err(|e| anyhow!("output error: {e}"))?;
    let results = per_trial(trials, |k| {
        simulate_one(&trials[k], &model, theta, p, offsets)
    });
    let (mut errors, mut paths) = (Vec::new(), Vec::new());
    for (trial, r) in trials.iter().zip(results) {
        let (e, path) = r.map_err(|e| anyhow!("output error on {}: {e}", trial.name))?;
        errors.extend(e.iter().copied());
        paths.push(path);
    }
    Ok((DVector::from_vec(errors), paths))
}

/// The simulation error's Jacobian at `theta`, along the trajectories `paths` that
/// [`simulate_all`] gave there.
fn jacobian_all(
    trials: &[Trial],
    build: &(dyn Fn(&[f64]) -> Result<Model, String> + Sync),
    theta: &[f64],
    p: usize,
    offsets: &[(usize, String)],
    paths: &[Replayed],
) -> Result<DMatrix<f64>> {
    let model = build(&theta[..p]).map_err(|e| anyhow!("output error: {e}"))?;
    let sides: Vec<(Model, Model, f64)> = (0..p)
        .map(|i| {
            let h = 1e-3 * theta[i].abs().max(1e-9);
            let (mut plus, mut minus) = (theta[..p].to_vec(), theta[..p].to_vec());
            plus[i] += h;
            minus[i] -= h;
            Ok((build(&plus)?, build(&minus)?, h))
        })
        .collect::<Result<_, String>>()
        .map_err(|e| anyhow!("output error: {e}"))?;
    let results = per_trial(trials, |k| {
        jacobian_one(&trials[k], &model, &sides, &paths[k], p, offsets)
    });
    let cols = p + offsets.len();
    let rows = trials.iter().map(|t| t.q.len()).sum::<usize>() * model.dof();
    let mut out = DMatrix::zeros(rows, cols);
    let mut row = 0;
    for (trial, r) in trials.iter().zip(results) {
        let j = r.map_err(|e| anyhow!("output error on {}: {e}", trial.name))?;
        out.view_mut((row, 0), (j.nrows(), cols)).copy_from(&j);
        row += j.nrows();
    }
    Ok(out)
}

/// `work(k)` for every trial `k`, one thread per trial (the shipped excitations are two).
fn per_trial<T: Send>(
    trials: &[Trial],
    work: impl Fn(usize) -> Result<T> + Sync,
) -> Vec<Result<T>> {
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..trials.len())
            .map(|k| {
                let work = &work;
                s.spawn(move || work(k))
            })
            .collect();
        (handles.into_iter())
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow!("a worker panicked")))
            })
            .collect()
    })
}

/// One trial simulated at `theta`: its error and its simulated `q`, `q̇`.
fn simulate_one(
    trial: &Trial,
    model: &Model,
    theta: &[f64],
    p: usize,
    offsets: &[(usize, String)],
) -> Result<(DVector<f64>, Replayed)> {
    let n = model.dof();
    let len = trial.q.len();
    // Started at rest from the first recorded configuration, less the offsets.
    let mut q0 = trial.q[0].clone();
    for (j, &(c, _)) in offsets.iter().enumerate() {
        q0[c] -= theta[p + j];
    }
    let (q, qdot) = replay(model, trial, q0.as_slice())?;
    let mut error = DVector::zeros(len * n);
    for k in 0..len {
        let mut y = q[k].clone();
        for (j, &(c, _)) in offsets.iter().enumerate() {
            y[c] += theta[p + j];
        }
        error.rows_mut(k * n, n).copy_from(&(y - &trial.q[k]));
    }
    Ok((error, (q, qdot)))
}

/// One trial's Jacobian along its simulated trajectory `(q, qdot)`, with `sides` the models a
/// step either side in each physical parameter.
fn jacobian_one(
    trial: &Trial,
    model: &Model,
    sides: &[(Model, Model, f64)],
    (q, qdot): &Replayed,
    p: usize,
    offsets: &[(usize, String)],
) -> Result<DMatrix<f64>> {
    let n = model.dof();
    let len = trial.q.len();
    let params = p + offsets.len();
    let dt = trial.sample_period().unwrap_or(0.0);
    // The input in effect at sample k (a delayed hold still applies the one before).
    let input = |k: usize| &trial.u[trial.hold.input_index(k, 0.0)];
    // q̈, F = ∂f/∂x and G = ∂f/∂θ at every sample of the simulated trajectory.
    let mut data = Data::<f64>::new(model);
    let mut dual = Data::<Dual64>::new(model);
    let mut qddot = Vec::with_capacity(len);
    let mut mass = Vec::with_capacity(len);
    let mut f = Vec::with_capacity(len);
    for k in 0..len {
        let u = input(k);
        // M is needed too: both from one walk of the chain.
        let a = dynamics::forward_dynamics_with_terms(
            model,
            &mut data,
            q[k].as_slice(),
            qdot[k].as_slice(),
            u.as_slice(),
        )
        .map_err(|e| anyhow!("t = {:.3} s: {e}", k as f64 * dt))?
        .clone();
        qddot.push(a);
        let Some(ch) = data.mass_matrix.clone().cholesky() else {
            bail!("t = {:.3} s: M is not positive definite", k as f64 * dt);
        };
        mass.push(ch);
        let ud: Vec<Dual64> = u.iter().map(|&x| Dual64::from(x)).collect();
        let mut fk = DMatrix::zeros(2 * n, 2 * n);
        fk.view_mut((0, n), (n, n)).fill_with_identity();
        for d in 0..2 * n {
            let seed = |x: &DVector<f64>, offset: usize| -> Vec<Dual64> {
                (0..n)
                    .map(|i| Dual64::new(x[i], if i + offset == d { 1.0 } else { 0.0 }))
                    .collect()
            };
            let (qd, vd) = (seed(&q[k], 0), seed(&qdot[k], n));
            let a = forward_dynamics(model, &mut dual, &qd, &vd, &ud, None)
                .map_err(|e| anyhow!("t = {:.3} s: {e}", k as f64 * dt))?;
            for i in 0..n {
                fk[(n + i, d)] = a[i].eps;
            }
        }
        f.push(fk);
    }
    // ∂r/∂θ_i at every sample: the equation-error residual of the side models.
    let at = Samples {
        trials: vec![(0, dt, Hold::Linear)],
        q: q.clone(),
        qdot: qdot.clone(),
        qddot: qddot.clone(),
        u: (0..len).map(|k| input(k).clone()).collect(),
    };
    let mut g = vec![DMatrix::zeros(2 * n, params); len];
    for (i, (plus, minus, h)) in sides.iter().enumerate() {
        let form = identify::Form::Pointwise;
        let column = (identify::fit::residuals(plus, &at, form).map_err(|e| anyhow!("{e}"))?
            - identify::fit::residuals(minus, &at, form).map_err(|e| anyhow!("{e}"))?)
            / (2.0 * h);
        for (k, ch) in mass.iter().enumerate() {
            let rate = ch.solve(&column.rows(k * n, n).into_owned());
            for r in 0..n {
                g[k][(n + r, i)] = -rate[r];
            }
        }
    }
    // Ṡ = F S + G by implicit Euler, F and G linear between samples; an offset moves the
    // start (S(0) = −e_c in its column).
    let mut s = DMatrix::zeros(2 * n, params);
    for (j, &(c, _)) in offsets.iter().enumerate() {
        s[(c, p + j)] = -1.0;
    }
    let mut jac = DMatrix::zeros(len * n, params);
    let h = dt / SENSITIVITY_SUBSTEPS as f64;
    let identity = DMatrix::<f64>::identity(2 * n, 2 * n);
    let record = |jac: &mut DMatrix<f64>, k: usize, s: &DMatrix<f64>| {
        let mut rows = s.rows(0, n).into_owned();
        for (j, &(c, _)) in offsets.iter().enumerate() {
            rows[(c, p + j)] += 1.0;
        }
        jac.view_mut((k * n, 0), (n, params)).copy_from(&rows);
    };
    record(&mut jac, 0, &s);
    for k in 0..len - 1 {
        for sub in 1..=SENSITIVITY_SUBSTEPS {
            let w = sub as f64 / SENSITIVITY_SUBSTEPS as f64;
            let fw = &f[k] * (1.0 - w) + &f[k + 1] * w;
            let gw = &g[k] * (1.0 - w) + &g[k + 1] * w;
            let lu = (&identity - fw * h).lu();
            s = lu.solve(&(&s + gw * h)).ok_or_else(|| {
                anyhow!(
                    "t = {:.3} s: the sensitivity step is singular",
                    k as f64 * dt
                )
            })?;
        }
        record(&mut jac, k + 1, &s);
    }
    Ok(jac)
}
