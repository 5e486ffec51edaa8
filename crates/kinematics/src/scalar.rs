//! The scalar type every model function is generic over, and the few series that keep
//! `sin x / x`-type expressions finite and smooth through `x = 0`.

use nalgebra::{Matrix3, Scalar, Vector3};
use num_dual::DualNum;

/// A real number or a (possibly nested) forward-mode dual number over `f64`.
///
/// `f64`, `Dual64`, `Dual2_64`, `HyperDual64` and nestings such as `Dual<Dual64>` all qualify.
/// The bound is `DualNum` rather than nalgebra's `RealField` because num-dual implements
/// `RealField` only for duals over a primitive float, and the model needs nested duals
/// (∂M/∂q over a dual-valued `q`, Jacobians of forward dynamics).
pub trait Real: DualNum<Primitive = f64> + Copy + Scalar {}
impl<T> Real for T where T: DualNum<Primitive = f64> + Copy + Scalar {}

/// Below this value of `x²` the series branches are used; their truncation error there is
/// below 1e-22 relative, and they agree with the closed forms to round-off at the switch.
const SERIES_BELOW: f64 = 1e-3;

/// `sin(x) / x` as a function of `u = x²` (finite, smooth and even at `x = 0`).
#[inline]
pub fn sinc_of_squared<T: Real>(u: T) -> T {
    if u.re() < SERIES_BELOW {
        // 1 − u/3! + u²/5! − u³/7! + u⁴/9!
        let one = T::from(1.0);
        one - u
            * (T::from(1.0 / 6.0)
                - u * (T::from(1.0 / 120.0)
                    - u * (T::from(1.0 / 5040.0) - u * T::from(1.0 / 362_880.0))))
    } else {
        let x = u.sqrt();
        x.sin() / x
    }
}

/// `(1 − cos x) / x²` as a function of `u = x²`, written as `½ sinc²(x/2)` so that it has no
/// cancellation for small `x`.
#[inline]
pub fn versine_ratio_of_squared<T: Real>(u: T) -> T {
    let half_angle_sinc = sinc_of_squared(u * T::from(0.25));
    T::from(0.5) * half_angle_sinc * half_angle_sinc
}

/// `(sin x / x, (1 − cos x)/x²)` as functions of `u = x²`, sharing one `sin_cos(x/2)`:
/// `sin x / x = 2 sin(x/2) cos(x/2) / x`, `(1 − cos x)/x² = 2 sin²(x/2) / x²` (no cancellation).
#[inline]
pub fn sinc_and_versine_of_squared<T: Real>(u: T) -> (T, T) {
    if u.re() < SERIES_BELOW {
        (sinc_of_squared(u), versine_ratio_of_squared(u))
    } else {
        half_angle_ratios(u.sqrt())
    }
}

/// The same pair for a known angle `x` (rad): no square root, so no singular derivative.
#[inline]
pub fn sinc_and_versine_of_angle<T: Real>(x: T) -> (T, T) {
    let u = x * x;
    if u.re() < SERIES_BELOW {
        (sinc_of_squared(u), versine_ratio_of_squared(u))
    } else {
        half_angle_ratios(x)
    }
}

#[inline]
fn half_angle_ratios<T: Real>(x: T) -> (T, T) {
    let (sh, ch) = (x * T::from(0.5)).sin_cos();
    let two_sh_over_x = sh * T::from(2.0) * x.recip();
    (
        two_sh_over_x * ch,
        two_sh_over_x * two_sh_over_x * T::from(0.5),
    )
}

/// Rotation by the angle `|w|` about an axis in the xy-plane, `w = (w_x, w_y, 0)`: Rodrigues'
/// formula with `[w]×² = w wᵀ − |w|² I` written out (every segment bends about such an axis);
/// `(a, b)` are `(sin|w|/|w|, (1 − cos|w|)/|w|²)`.
#[inline]
pub fn rotation_about_planar_axis<T: Real>(wx: T, wy: T, (a, b): (T, T)) -> nalgebra::Matrix3<T> {
    let one = T::from(1.0);
    let (bxx, byy, bxy) = (b * wx * wx, b * wy * wy, b * wx * wy);
    let (awx, awy) = (a * wx, a * wy);
    Matrix3::new(
        one - byy,
        bxy,
        awy,
        bxy,
        one - bxx,
        -awx,
        -awy,
        awx,
        one - bxx - byy,
    )
}

/// Rotation matrix of the rotation vector `w` (axis × angle), by Rodrigues' formula with the
/// series branches above: smooth through `w = 0`.
pub fn rotation_from_vector<T: Real>(w: &Vector3<T>) -> Matrix3<T> {
    let u = w.dot(w);
    let a = sinc_of_squared(u);
    let b = versine_ratio_of_squared(u);
    let k = skew(w);
    let mut r = Matrix3::identity();
    r += k * a;
    r += k * k * b;
    r
}

/// The cross-product matrix `[w]×`, so that `[w]× v = w × v`.
#[inline]
pub fn skew<T: Real>(w: &Vector3<T>) -> Matrix3<T> {
    let z = T::from(0.0);
    Matrix3::new(z, -w.z, w.y, w.z, z, -w.x, -w.y, w.x, z)
}

/// The vector of the skew-symmetric part of `m`: `vee(½(m − mᵀ))`.
#[inline]
pub fn vee_of_skew_part<T: Real>(m: &Matrix3<T>) -> Vector3<T> {
    let h = T::from(0.5);
    Vector3::new(
        (m[(2, 1)] - m[(1, 2)]) * h,
        (m[(0, 2)] - m[(2, 0)]) * h,
        (m[(1, 0)] - m[(0, 1)]) * h,
    )
}

/// `vee(skew(Ṙ Rᵀ))`: the angular velocity (or Jacobian column) in the parent frame of a
/// rotation `r` moving at `r_dot`, from six row products instead of a full matrix product.
#[inline]
pub fn angular_from_rotation_rate<T: Real>(r_dot: &Matrix3<T>, r: &Matrix3<T>) -> Vector3<T> {
    let e = |i: usize, j: usize| {
        r_dot[(i, 0)] * r[(j, 0)] + r_dot[(i, 1)] * r[(j, 1)] + r_dot[(i, 2)] * r[(j, 2)]
    };
    let h = T::from(0.5);
    Vector3::new(
        (e(2, 1) - e(1, 2)) * h,
        (e(0, 2) - e(2, 0)) * h,
        (e(1, 0) - e(0, 1)) * h,
    )
}

/// Lifts an `f64` vector into any scalar type.
#[inline]
pub fn lift3<T: Real>(v: &Vector3<f64>) -> Vector3<T> {
    Vector3::new(T::from(v.x), T::from(v.y), T::from(v.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual2_64;

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        let below = SERIES_BELOW * (1.0 - 1e-12);
        let above = SERIES_BELOW * (1.0 + 1e-12);
        let (sb, sa) = (sinc_of_squared(below), sinc_of_squared(above));
        assert!((sb - sa).abs() < 1e-15, "{sb} {sa}");
        let (vb, va) = (
            versine_ratio_of_squared(below),
            versine_ratio_of_squared(above),
        );
        assert!((vb - va).abs() < 1e-15);
    }

    #[test]
    fn derivatives_are_finite_and_right_through_zero() {
        // d/du sinc(√u) at u = 0 is −1/6; second derivative 2/120.
        let s = sinc_of_squared(Dual2_64::from_re(0.0).derivative());
        assert!((s.v1 + 1.0 / 6.0).abs() < 1e-15);
        assert!((s.v2 - 2.0 / 120.0).abs() < 1e-15);
        // Straddling the switch the first derivative is continuous.
        let lo = sinc_of_squared(Dual2_64::from_re(SERIES_BELOW * 0.999_999).derivative());
        let hi = sinc_of_squared(Dual2_64::from_re(SERIES_BELOW * 1.000_001).derivative());
        assert!((lo.v1 - hi.v1).abs() < 1e-9);
    }

    #[test]
    fn planar_axis_form_equals_general_rodrigues() {
        for (wx, wy) in [(0.3f64, -1.2f64), (1e-9, 2e-9), (0.0, 0.0), (2.5, 1.9)] {
            let a =
                rotation_about_planar_axis(wx, wy, sinc_and_versine_of_squared(wx * wx + wy * wy));
            let b = rotation_from_vector(&Vector3::new(wx, wy, 0.0));
            assert!((a - b).norm() < 1e-15);
        }
        for u in [1e-6f64, 2e-3, 0.7, 9.0] {
            let (s, v) = sinc_and_versine_of_squared(u);
            assert!(
                (s - sinc_of_squared(u)).abs() < 1e-16
                    && (v - versine_ratio_of_squared(u)).abs() < 1e-16
            );
        }
    }

    #[test]
    fn angular_rate_equals_vee_of_the_product() {
        let r = rotation_from_vector(&Vector3::new(0.3, -0.7, 0.2));
        let r_dot = Matrix3::new(0.1, -0.4, 0.3, 0.9, 0.2, -0.5, -0.3, 0.6, 0.7);
        let a = angular_from_rotation_rate(&r_dot, &r);
        let b = vee_of_skew_part(&(r_dot * r.transpose()));
        assert!((a - b).norm() < 1e-15);
    }

    #[test]
    fn rodrigues_is_a_rotation() {
        for w in [
            Vector3::<f64>::new(0.3, -1.2, 0.4),
            Vector3::new(1e-9, 0.0, 0.0),
            Vector3::zeros(),
        ] {
            let r = rotation_from_vector(&w);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            // The axis is fixed by the rotation.
            assert!((r * w - w).norm() < 1e-14);
        }
    }
}
