//! Cholesky factorisation in a preallocated buffer, generic over [`Real`].
//!
//! Written here rather than taken from nalgebra: nalgebra's decompositions need `ComplexField`,
//! which num-dual provides only for duals over a primitive float, while forward dynamics must
//! also run on nested duals (its own Jacobian, for implicit integration); and nalgebra's
//! `Cholesky::new` takes the matrix by value, which would allocate a copy every call.

use kinematics::Real;
use nalgebra::{DMatrix, DVector};

/// A lower-triangular factor `L` with `A = L Lᵀ`, reused across calls.
#[derive(Debug, Clone)]
pub struct Cholesky<T: Real> {
    lower: DMatrix<T>,
}

/// The matrix was not positive definite: pivot `index` had value `pivot` (≤ 0 or not finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite {
    /// Row of the failing pivot.
    pub index: usize,
    /// Its value.
    pub pivot: f64,
}

impl<T: Real> Cholesky<T> {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            lower: DMatrix::from_element(n, n, T::from(0.0)),
        }
    }

    /// Factorises the symmetric matrix `a` (only its lower triangle is read).
    pub(crate) fn factor(&mut self, a: &DMatrix<T>) -> Result<(), NotPositiveDefinite> {
        let n = a.nrows();
        let l = &mut self.lower;
        for j in 0..n {
            let mut diag = a[(j, j)];
            for k in 0..j {
                diag -= l[(j, k)] * l[(j, k)];
            }
            // Also rejects NaN: a NaN pivot is neither finite nor positive.
            let pivot = diag.re();
            if !pivot.is_finite() || pivot <= 0.0 {
                return Err(NotPositiveDefinite {
                    index: j,
                    pivot: diag.re(),
                });
            }
            let ljj = diag.sqrt();
            l[(j, j)] = ljj;
            let inv = ljj.recip();
            for i in j + 1..n {
                let mut v = a[(i, j)];
                for k in 0..j {
                    v -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = v * inv;
            }
        }
        Ok(())
    }

    /// Solves `A x = b` in place with the last factor.
    pub(crate) fn solve_in_place(&self, b: &mut DVector<T>) {
        self.solve_slice(b.as_mut_slice());
    }

    /// [`Cholesky::solve_in_place`] on a slice.
    pub(crate) fn solve_slice(&self, b: &mut [T]) {
        self.solve_rows(b);
    }

    /// Solves `A X = B` in place for a right-hand side whose rows are vectors (`B`'s row `i`
    /// is `b[i]`, e.g. a 6-vector): every column at once.
    pub(crate) fn solve_rows<V>(&self, b: &mut [V])
    where
        V: Copy + std::ops::Sub<Output = V> + std::ops::Mul<T, Output = V>,
    {
        let l = &self.lower;
        let n = b.len();
        for i in 0..n {
            let mut v = b[i];
            for k in 0..i {
                v = v - b[k] * l[(i, k)];
            }
            b[i] = v * l[(i, i)].recip();
        }
        for i in (0..n).rev() {
            let mut v = b[i];
            for k in i + 1..n {
                v = v - b[k] * l[(k, i)];
            }
            b[i] = v * l[(i, i)].recip();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_rejects() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0]);
        let mut ch = Cholesky::new(3);
        ch.factor(&a).expect("SPD");
        let x_true = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
        let mut b = &a * &x_true;
        ch.solve_in_place(&mut b);
        assert!((b - x_true).norm() < 1e-14);
        let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(ch.factor(&indefinite).map_err(|e| e.index), Err(1));
    }
}
