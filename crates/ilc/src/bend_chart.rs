//! The bend's Cartesian chart `(φ, θ) ↦ (θ cos φ, θ sin φ)`, where the trial-domain laws weigh
//! a bending plane's error: straight is not singular there, and `φ ± 2π` is the same point.

use nalgebra::{DMatrix, DVector};

/// `y` with each `(φ, θ)` pair of `planes` replaced by `(θ cos φ, θ sin φ)`.
pub(crate) fn bend_chart(planes: &[(usize, usize)], y: &DVector<f64>) -> DVector<f64> {
    let mut z = y.clone();
    for &(a, b) in planes {
        let (phi, theta) = (y[a], y[b]);
        z[a] = theta * phi.cos();
        z[b] = theta * phi.sin();
    }
    z
}

/// `∂(bend_chart)/∂y` at `y`.
pub(crate) fn bend_chart_jacobian(planes: &[(usize, usize)], y: &DVector<f64>) -> DMatrix<f64> {
    let mut j = DMatrix::identity(y.len(), y.len());
    for &(a, b) in planes {
        let (phi, theta) = (y[a], y[b]);
        let (sin, cos) = phi.sin_cos();
        j[(a, a)] = -theta * sin;
        j[(a, b)] = cos;
        j[(b, a)] = theta * cos;
        j[(b, b)] = sin;
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `∂g/∂y` equals central differences of the chart, away from and at straight.
    #[test]
    fn the_bend_chart_jacobian_is_its_derivative() {
        let planes = [(0, 1)];
        for y in [[-0.7, 0.05, 1e-3], [2.0, -0.4, 0.0], [0.3, 0.0, -2e-3]] {
            let y = DVector::from_row_slice(&y);
            let jacobian = bend_chart_jacobian(&planes, &y);
            let h = 1e-6;
            for col in 0..3 {
                let mut up = y.clone();
                let mut down = y.clone();
                up[col] += h;
                down[col] -= h;
                let numeric = (bend_chart(&planes, &up) - bend_chart(&planes, &down)) / (2.0 * h);
                assert!(
                    (numeric - jacobian.column(col)).amax() < 1e-9,
                    "column {col} at {y}"
                );
            }
        }
    }

    /// In the chart, φ ± 2π is no error, and a φ error at straight costs nothing: the point
    /// is the same, though the PCC coordinates differ.
    #[test]
    fn the_bend_chart_sees_points_not_coordinates() {
        let planes = [(0, 1)];
        let y = DVector::from_row_slice(&[-1.2, 0.5, 1e-3]);
        let turned = DVector::from_row_slice(&[-1.2 + std::f64::consts::TAU, 0.5, 1e-3]);
        assert!((bend_chart(&planes, &y) - bend_chart(&planes, &turned)).amax() < 1e-15);
        let straight = DVector::from_row_slice(&[-0.7, 0.0, 2e-3]);
        let other_plane = DVector::from_row_slice(&[1.9, 0.0, 2e-3]);
        assert_eq!(
            bend_chart(&planes, &straight),
            bend_chart(&planes, &other_plane)
        );
        // δL and components outside the planes pass through.
        assert_eq!(bend_chart(&planes, &y)[2], 1e-3);
    }
}
