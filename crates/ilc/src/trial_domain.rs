//! Learning on the whole trial: the learning model linearised along a recorded trial (built by
//! `LearningModel::linearise`), and the two laws built on it, norm-optimal ILC (Amann, Owens
//! and Rogers 1996) solved by a backward Riccati sweep and a forward pass, and the gradient
//! (adjoint) law.
//!
//! The linear model is `δx_{k+1} = Φ_k δx_k + Γ⁰_k δu_k + Γ¹_k δu_{k+1}`, `δy_k = C_k δx_k`,
//! `δx_0 = 0`, with `x = (q, q̇)`: the learning model's dynamics frozen at sample k and
//! discretised exactly for the input the plant applies between samples (linear interpolation on
//! the twin: `Γ¹ ≠ 0`; sample-and-hold: `Γ¹ = 0`). docs/learning.md, "Norm-optimal ILC".

use crate::error::LawError;
use nalgebra::{DMatrix, DVector};

/// How the plant applies the controller input between two samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InputHold {
    /// Linear interpolation from `u_k` to `u_{k+1}` (the simulated twin).
    #[default]
    Linear,
    /// `u_k` held over the period (a real-time loop writing one command per period).
    Zero,
}

/// The lifted map `G` from input changes to output changes along one trial, as its samples'
/// matrices (`N` samples: `Φ`, `Γ⁰`, `Γ¹` have `N − 1` entries, `C` has `N`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialLinearisation {
    /// `Φ_k = ∂x_{k+1}/∂x_k` (2n × 2n).
    pub phi: Vec<DMatrix<f64>>,
    /// `Γ⁰_k = ∂x_{k+1}/∂u_k` (2n × p).
    pub gamma_now: Vec<DMatrix<f64>>,
    /// `Γ¹_k = ∂x_{k+1}/∂u_{k+1}` (2n × p; zero under sample-and-hold).
    pub gamma_next: Vec<DMatrix<f64>>,
    /// `C_k = ∂y_k/∂x_k` (outputs × 2n).
    pub c: Vec<DMatrix<f64>>,
}

/// What a trial-domain law computed besides the input change.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialStep {
    /// `δu_k` at every sample.
    pub input_change: Vec<DVector<f64>>,
    /// The linear model's error for the next trial, `e_j − G δu`.
    pub predicted_error: Vec<DVector<f64>>,
}

/// `‖e‖²_Q = Σ_k e_kᵀ diag(q) e_k` over a trial: what the trial-domain laws minimise.
pub(crate) fn q_norm_squared(q: &DVector<f64>, error: &[DVector<f64>]) -> f64 {
    error.iter().map(|e| e.component_mul(q).dot(e)).sum()
}

impl TrialLinearisation {
    /// Samples `N`.
    pub fn samples(&self) -> usize {
        self.c.len()
    }

    fn state_dim(&self) -> usize {
        self.c.first().map_or(0, DMatrix::ncols)
    }

    fn input_dim(&self) -> usize {
        self.gamma_now.first().map_or(0, DMatrix::ncols)
    }

    fn output_dim(&self) -> usize {
        self.c.first().map_or(0, DMatrix::nrows)
    }

    /// `G δu`: the output change of the linear model.
    pub fn response(&self, input_change: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let mut x = DVector::zeros(self.state_dim());
        let mut out = Vec::with_capacity(self.samples());
        for k in 0..self.samples() {
            out.push(&self.c[k] * &x);
            if k + 1 < self.samples() {
                x = &self.phi[k] * &x
                    + &self.gamma_now[k] * &input_change[k]
                    + &self.gamma_next[k] * &input_change[k + 1];
            }
        }
        out
    }

    /// `Gᵀ w` by one backward (adjoint) sweep.
    pub fn adjoint(&self, w: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let n = self.samples();
        let mut out = vec![DVector::zeros(self.input_dim()); n];
        if n == 0 {
            return out;
        }
        // λ_k = ∂(Σ w·δy)/∂δx_k.
        let mut lambda = self.c[n - 1].tr_mul(&w[n - 1]);
        for k in (0..n - 1).rev() {
            out[k] += self.gamma_now[k].tr_mul(&lambda);
            out[k + 1] += self.gamma_next[k].tr_mul(&lambda);
            lambda = self.c[k].tr_mul(&w[k]) + self.phi[k].tr_mul(&lambda);
        }
        out
    }

    /// The lifted `G` (N·outputs × N·p), sample-major; for tests and small problems only.
    pub fn lifted(&self) -> DMatrix<f64> {
        let (n, p, o) = (self.samples(), self.input_dim(), self.output_dim());
        let mut g = DMatrix::zeros(n * o, n * p);
        let mut unit = vec![DVector::zeros(p); n];
        for col in 0..n * p {
            unit[col / p][col % p] = 1.0;
            for (k, y) in self.response(&unit).iter().enumerate() {
                g.view_mut((k * o, col), (o, 1)).copy_from(y);
            }
            unit[col / p][col % p] = 0.0;
        }
        g
    }

    fn check_weights(&self, q: &DVector<f64>, r: Option<&DVector<f64>>) -> Result<(), LawError> {
        if q.len() != self.output_dim() {
            return Err(LawError::Shape(format!(
                "q has {} weights, the output has {} components",
                q.len(),
                self.output_dim()
            )));
        }
        if let Some(r) = r
            && r.len() != self.input_dim()
        {
            return Err(LawError::Shape(format!(
                "r has {} weights, the controller input has {} components",
                r.len(),
                self.input_dim()
            )));
        }
        Ok(())
    }

    /// Norm-optimal ILC: `δu = argmin ‖e − G δu‖²_Q + ‖δu‖²_R = (GᵀQG + R)⁻¹ GᵀQ e`, computed
    /// by a backward Riccati sweep on the augmented state `z_k = (δx_k, δu_k)` and a forward pass
    /// (O(N) in the samples), never forming `G`.
    pub fn norm_optimal(
        &self,
        q: &DVector<f64>,
        r: &DVector<f64>,
        error: &[DVector<f64>],
    ) -> Result<TrialStep, LawError> {
        self.check_weights(q, Some(r))?;
        let n = self.samples();
        let (s, p) = (self.state_dim(), self.input_dim());
        let dim = s + p;
        if n == 0 {
            return Ok(TrialStep {
                input_change: Vec::new(),
                predicted_error: Vec::new(),
            });
        }
        let q_mat = DMatrix::from_diagonal(q);
        let r_mat = DMatrix::from_diagonal(r);
        // C̄ᵀ Q C̄ and C̄ᵀ Q e on the augmented state (the δu block is not measured).
        let output_cost = |k: usize| {
            let mut m = DMatrix::zeros(dim, dim);
            m.view_mut((0, 0), (s, s))
                .copy_from(&(self.c[k].transpose() * &q_mat * &self.c[k]));
            m
        };
        let output_target = |k: usize| {
            let mut v = DVector::zeros(dim);
            v.rows_mut(0, s)
                .copy_from(&self.c[k].tr_mul(&error[k].component_mul(q)));
            v
        };
        let augmented = |k: usize| {
            let mut a = DMatrix::zeros(dim, dim);
            a.view_mut((0, 0), (s, s)).copy_from(&self.phi[k]);
            a.view_mut((0, s), (s, p)).copy_from(&self.gamma_now[k]);
            let mut b = DMatrix::zeros(dim, p);
            b.view_mut((0, 0), (s, p)).copy_from(&self.gamma_next[k]);
            b.view_mut((s, 0), (p, p)).fill_with_identity();
            (a, b)
        };
        // V_k(z) = zᵀ P z − 2 ξᵀ z + const.
        let mut big_p = output_cost(n - 1);
        let mut xi = output_target(n - 1);
        // Stage k chooses δu_{k+1} = −K_k z_k + g_k.
        let mut feedback = vec![DMatrix::zeros(p, dim); n - 1];
        let mut feedforward = vec![DVector::zeros(p); n - 1];
        for k in (0..n - 1).rev() {
            let (a, b) = augmented(k);
            let pb = &big_p * &b;
            let schur = &r_mat + b.tr_mul(&pb);
            let chol = schur.cholesky().ok_or(LawError::Singular {
                sample: k,
                what: "R + B̄ᵀPB̄ of the Riccati sweep",
            })?;
            let gain = chol.solve(&pb.tr_mul(&a));
            let g = chol.solve(&b.tr_mul(&xi));
            let closed = &a - &b * &gain;
            let next_p = output_cost(k) + a.tr_mul(&(&big_p * &closed));
            big_p = (&next_p + next_p.transpose()) * 0.5;
            xi = output_target(k) + closed.tr_mul(&xi);
            feedback[k] = gain;
            feedforward[k] = g;
        }
        // Stage −1: z_0 = (0, δu_0), so δu_0 minimises δu_0ᵀ(R + P_uu)δu_0 − 2 ξ_uᵀ δu_0.
        let schur = &r_mat + big_p.view((s, s), (p, p));
        let first = schur
            .cholesky()
            .ok_or(LawError::Singular {
                sample: 0,
                what: "R + P_uu of the Riccati sweep",
            })?
            .solve(&xi.rows(s, p).into_owned());
        let mut input_change = Vec::with_capacity(n);
        let mut predicted_error = Vec::with_capacity(n);
        let mut z = DVector::zeros(dim);
        z.rows_mut(s, p).copy_from(&first);
        input_change.push(first);
        for k in 0..n {
            predicted_error.push(&error[k] - &self.c[k] * z.rows(0, s));
            if k + 1 < n {
                let du = &feedforward[k] - &feedback[k] * &z;
                let (a, b) = augmented(k);
                z = a * &z + b * &du;
                input_change.push(du);
            }
        }
        Ok(TrialStep {
            input_change,
            predicted_error,
        })
    }

    /// The gradient law: `δu = β Gᵀ Q e` with `β = step / λ_max(GᵀQG)` (power iteration), so
    /// that `0 < step < 2` makes `‖e‖_Q` decrease monotonically on the linear model.
    pub fn gradient(
        &self,
        q: &DVector<f64>,
        step: f64,
        error: &[DVector<f64>],
    ) -> Result<TrialStep, LawError> {
        self.check_weights(q, None)?;
        let weighted =
            |e: &[DVector<f64>]| e.iter().map(|e| e.component_mul(q)).collect::<Vec<_>>();
        let direction = self.adjoint(&weighted(error));
        let norm = |v: &[DVector<f64>]| v.iter().map(DVector::norm_squared).sum::<f64>().sqrt();
        // λ_max(GᵀQG) from the steepest-descent direction itself.
        let mut v = direction.clone();
        let mut lambda_max = 0.0;
        for _ in 0..POWER_ITERATIONS {
            let length = norm(&v);
            if !(length > 0.0 && length.is_finite()) {
                break;
            }
            v.iter_mut().for_each(|x| *x /= length);
            let next = self.adjoint(&weighted(&self.response(&v)));
            lambda_max = v.iter().zip(&next).map(|(a, b)| a.dot(b)).sum::<f64>();
            v = next;
        }
        let beta = if lambda_max > 0.0 {
            step / lambda_max
        } else {
            0.0
        };
        let input_change: Vec<DVector<f64>> = direction.iter().map(|d| d * beta).collect();
        let response = self.response(&input_change);
        let predicted_error = error.iter().zip(&response).map(|(e, y)| e - y).collect();
        Ok(TrialStep {
            input_change,
            predicted_error,
        })
    }
}

/// Power iterations for `λ_max(GᵀQG)`: the estimate approaches from below, so 30 steps leave
/// `step < 2` safely monotone for the step sizes shipped (≤ 1).
const POWER_ITERATIONS: usize = 30;

/// Exact discretisation of `ẋ = F x + G u(t)` over one period `T` for the hold: the matrix
/// exponential of `[[F T, G T, 0], [0, 0, I], [0, 0, 0]]` gives `Φ`, `Γ = ∫e^{Fτ}dτ G` and the
/// ramp term `Γ_r`; then `x⁺ = Φ x + (Γ − Γ_r) u_k + Γ_r u_{k+1}` (`Γ_r` dropped for a held
/// input).
pub(crate) fn discretise(
    f: &DMatrix<f64>,
    g: &DMatrix<f64>,
    period: f64,
    hold: InputHold,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (s, p) = (f.nrows(), g.ncols());
    let dim = s + 2 * p;
    let mut block = DMatrix::zeros(dim, dim);
    block.view_mut((0, 0), (s, s)).copy_from(&(f * period));
    block.view_mut((0, s), (s, p)).copy_from(&(g * period));
    block.view_mut((s, s + p), (p, p)).fill_with_identity();
    let e = block.exp();
    let phi = e.view((0, 0), (s, s)).into_owned();
    let gamma = e.view((0, s), (s, p)).into_owned();
    let ramp = e.view((0, s + p), (s, p)).into_owned();
    match hold {
        InputHold::Linear => (phi, &gamma - &ramp, ramp),
        InputHold::Zero => (phi, gamma, DMatrix::zeros(s, p)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant (LTI) linearisation: a damped oscillator pair driven by two inputs, observed
    /// in its positions.
    fn linear_plant(samples: usize, hold: InputHold) -> TrialLinearisation {
        let f = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 0.0, 1.0, 0.0, //
                0.0, 0.0, 0.0, 1.0, //
                -40.0, 10.0, -2.0, 0.3, //
                10.0, -25.0, 0.3, -1.0,
            ],
        );
        let g = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 3.0, 0.5, -0.2, 2.0]);
        let (phi, now, next) = discretise(&f, &g, 0.01, hold);
        let c = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.2, 1.0, 0.0, 0.0]);
        TrialLinearisation {
            phi: vec![phi; samples - 1],
            gamma_now: vec![now; samples - 1],
            gamma_next: vec![next; samples - 1],
            c: vec![c; samples],
        }
    }

    fn error_signal(samples: usize) -> Vec<DVector<f64>> {
        (0..samples)
            .map(|k| {
                let t = k as f64 * 0.01;
                DVector::from_vec(vec![(3.0 * t).sin() * t, 0.2 * (1.0 - (2.0 * t).cos())])
            })
            .collect()
    }

    fn stack(v: &[DVector<f64>]) -> DVector<f64> {
        DVector::from_iterator(
            v.iter().map(DVector::len).sum(),
            v.iter().flat_map(|x| x.iter().copied()),
        )
    }

    #[test]
    fn riccati_update_equals_the_lifted_closed_form() {
        for hold in [InputHold::Linear, InputHold::Zero] {
            let n = 60;
            let lin = linear_plant(n, hold);
            let (q, r) = (
                DVector::from_vec(vec![1.0, 4.0]),
                DVector::from_vec(vec![1e-3, 5e-3]),
            );
            let e = error_signal(n);
            let step = lin.norm_optimal(&q, &r, &e).expect("norm-optimal step");
            let g = lin.lifted();
            let qq = DMatrix::from_diagonal(&stack(&vec![q.clone(); n]));
            let rr = DMatrix::from_diagonal(&stack(&vec![r.clone(); n]));
            let lhs = g.transpose() * &qq * &g + rr;
            let closed = lhs
                .cholesky()
                .expect("GᵀQG + R is positive definite")
                .solve(&(g.transpose() * &qq * stack(&e)));
            let riccati = stack(&step.input_change);
            let scale = closed.amax();
            assert!(
                (&riccati - &closed).amax() <= 1e-9 * scale,
                "{hold:?}: Riccati and lifted differ by {:e} (scale {scale:e})",
                (&riccati - &closed).amax()
            );
            // The predicted error is e − G δu.
            let predicted = stack(&e) - &g * &closed;
            assert!((stack(&step.predicted_error) - predicted).amax() <= 1e-9 * stack(&e).amax());
        }
    }

    #[test]
    fn adjoint_is_the_transpose_of_the_response() {
        let n = 25;
        let lin = linear_plant(n, InputHold::Linear);
        let w = error_signal(n);
        let g = lin.lifted();
        let expected = g.transpose() * stack(&w);
        assert!((stack(&lin.adjoint(&w)) - expected).amax() <= 1e-12 * g.amax());
    }

    /// Both laws decrease ‖e_j‖_Q at every iteration on the linear plant (monotone convergence).
    #[test]
    fn errors_decrease_monotonically_on_a_linear_plant() {
        let n = 80;
        let lin = linear_plant(n, InputHold::Linear);
        let q = DVector::from_vec(vec![1.0, 1.0]);
        let r = DVector::from_vec(vec![1e-4, 1e-4]);
        let q_norm = |e: &[DVector<f64>]| q_norm_squared(&q, e).sqrt();
        for law in ["norm-optimal", "gradient"] {
            let mut e = error_signal(n);
            let mut norms = vec![q_norm(&e)];
            for _ in 0..8 {
                let step = match law {
                    "norm-optimal" => lin.norm_optimal(&q, &r, &e).expect("norm-optimal step"),
                    _ => lin.gradient(&q, 1.0, &e).expect("gradient step"),
                };
                let dy = lin.response(&step.input_change);
                e = e.iter().zip(&dy).map(|(e, d)| e - d).collect();
                norms.push(q_norm(&e));
            }
            assert!(
                norms.windows(2).all(|w| w[1] < w[0]),
                "{law}: ‖e‖_Q not monotone: {norms:?}"
            );
            assert!(
                norms[8] < 0.7 * norms[0],
                "{law}: too little progress {norms:?}"
            );
        }
    }

    #[test]
    fn weights_of_the_wrong_length_are_errors() {
        let lin = linear_plant(5, InputHold::Zero);
        let e = error_signal(5);
        let two = DVector::from_vec(vec![1.0, 1.0]);
        let three = DVector::from_vec(vec![1.0, 1.0, 1.0]);
        let err = lin
            .norm_optimal(&three, &two, &e)
            .expect_err("rejected")
            .to_string();
        assert!(
            err.contains("q has 3 weights") && err.contains("2 components"),
            "{err}"
        );
        let err = lin
            .norm_optimal(&two, &three, &e)
            .expect_err("rejected")
            .to_string();
        assert!(err.contains("r has 3 weights"), "{err}");
        assert!(lin.gradient(&three, 1.0, &e).is_err());
    }
}
