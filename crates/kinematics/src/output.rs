//! Output maps `y = h(q)` (model-spec §5) and their derivatives by autodiff.

use crate::chain::Chain;
use crate::scalar::Real;
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual, Dual2};

/// What the controller tracks.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputMap {
    /// `y = Σ_i [q_i first, Σ middle coordinates, q_i last]`: `Σ_i [φ_i, Σ_k θ_k,i, δL_i]` for
    /// `Pcc`/`Poly`, `Σ_i [Δx_i, Δy_i, δL_i]` for `DeltaPcc` (p = 3).
    Sum,
    /// `y = q` (p = n).
    Identity,
    /// `y = C q` with a constant `p × n` matrix.
    Linear(DMatrix<f64>),
    /// `y = p_tip(q)`, the tip position in the base frame (m, p = 3).
    TipPosition,
}

impl OutputMap {
    /// Output dimension `p` on `chain`.
    pub fn dim(&self, chain: &Chain) -> usize {
        match self {
            OutputMap::Sum | OutputMap::TipPosition => 3,
            OutputMap::Identity => chain.dof(),
            OutputMap::Linear(c) => c.nrows(),
        }
    }

    /// `h(q)`.
    ///
    /// # Panics
    /// If `q` does not have `chain.dof()` entries, or a `Linear` map has another column count.
    pub fn evaluate<T: Real>(&self, chain: &Chain, q: &[T]) -> DVector<T> {
        let mut y = DVector::from_element(self.dim(chain), T::from(0.0));
        self.evaluate_into(chain, q, y.as_mut_slice());
        y
    }

    /// `h(q)` into `y` (`dim(chain)` entries), allocating nothing (for real-time loops).
    ///
    /// # Panics
    /// As [`OutputMap::evaluate`], and if `y` does not have `dim(chain)` entries.
    pub fn evaluate_into<T: Real>(&self, chain: &Chain, q: &[T], y: &mut [T]) {
        chain.assert_coordinates("q", q.len());
        assert_eq!(
            y.len(),
            self.dim(chain),
            "{} output slots for an output of {}",
            y.len(),
            self.dim(chain)
        );
        match self {
            OutputMap::Sum => {
                y.fill(T::from(0.0));
                for i in 0..chain.segments().len() {
                    let qi = &q[chain.coordinates(i)];
                    let last = qi.len() - 1;
                    y[0] += qi[0];
                    for &middle in &qi[1..last] {
                        y[1] += middle;
                    }
                    y[2] += qi[last];
                }
            }
            OutputMap::Identity => y.copy_from_slice(q),
            OutputMap::Linear(c) => {
                assert_eq!(
                    c.ncols(),
                    q.len(),
                    "output matrix has {} columns for {} coordinates",
                    c.ncols(),
                    q.len()
                );
                for (r, yr) in y.iter_mut().enumerate() {
                    *yr = (0..q.len()).fold(T::from(0.0), |acc, k| acc + q[k] * T::from(c[(r, k)]));
                }
            }
            OutputMap::TipPosition => {
                let p = chain.tip_pose(q).position;
                y.copy_from_slice(p.as_slice());
            }
        }
    }

    /// `∂_q h(q)` (p × n), by one dual pass per coordinate.
    pub fn jacobian<T: Real>(&self, chain: &Chain, q: &[T]) -> DMatrix<T> {
        let n = chain.dof();
        let mut jac = DMatrix::from_element(self.dim(chain), n, T::from(0.0));
        let mut seeded: Vec<Dual<T>> = q.iter().map(|&x| Dual::from_re(x)).collect();
        for k in 0..n {
            seeded[k].eps = T::from(1.0);
            let y = self.evaluate(chain, &seeded);
            seeded[k].eps = T::from(0.0);
            for r in 0..y.len() {
                jac[(r, k)] = y[r].eps;
            }
        }
        jac
    }

    /// `∂̇_q h(q, q̇) q̇ = ∂²h[q̇, q̇]`, the part of `ÿ` that does not depend on `q̈`
    /// (zero for linear maps), by one second-order dual pass along `q̇`.
    pub fn velocity_product<T: Real>(&self, chain: &Chain, q: &[T], qdot: &[T]) -> DVector<T> {
        let seeded: Vec<Dual2<T>> = q
            .iter()
            .zip(qdot)
            .map(|(&x, &v)| Dual2::new(x, v, T::from(0.0)))
            .collect();
        self.evaluate(chain, &seeded).map(|y| y.v2)
    }
}
