//! The inverses the laws and the initial guess take: `m⁺` and its damped variant.

use crate::error::LawError;
use nalgebra::DMatrix;

/// `m⁺`: the inverse of a square regular matrix by LU, `(mᵀm)⁻¹mᵀ` of a full-column-rank tall
/// one by QR, SVD otherwise. (nalgebra's SVD pseudo-inverse loses accuracy when singular values
/// nearly coincide, as the two bending ones of a symmetric segment do.)
pub(crate) fn pinv(
    m: &DMatrix<f64>,
    sample: usize,
    what: &'static str,
) -> Result<DMatrix<f64>, LawError> {
    let (rows, cols) = m.shape();
    if rows == cols {
        if let Some(inv) = m.clone().try_inverse() {
            return Ok(inv);
        }
    } else if rows > cols {
        let qr = m.clone().qr();
        let r = qr.r();
        if (0..cols).all(|i| r[(i, i)].abs() > 1e-12 * r.amax())
            && let Some(r_inv) = r.try_inverse()
        {
            return Ok(r_inv * qr.q().transpose());
        }
    }
    if rows < cols
        && let Ok(t) = pinv(&m.transpose(), sample, what)
    {
        return Ok(t.transpose());
    }
    m.clone()
        .pseudo_inverse(1e-12)
        .map_err(|_| LawError::Singular { sample, what })
}

/// `m⁺`, or with `damping > 0` the damped least-squares inverse `(mᵀm + μ²I)⁻¹mᵀ`,
/// `μ = damping · σ_max(m)`, through the SVD: each singular value σ becomes `σ / (σ² + μ²)`.
pub(crate) fn damped_pinv(
    m: &DMatrix<f64>,
    damping: f64,
    sample: usize,
    what: &'static str,
) -> Result<DMatrix<f64>, LawError> {
    if damping == 0.0 {
        return pinv(m, sample, what);
    }
    let svd = m.clone().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(LawError::Singular { sample, what });
    };
    let mu = damping * svd.singular_values.max();
    if !(mu > 0.0 && mu.is_finite()) {
        return Err(LawError::Singular { sample, what });
    }
    let inverted = svd.singular_values.map(|s| s / (s * s + mu * mu));
    Ok(v_t.transpose() * DMatrix::from_diagonal(&inverted) * u.transpose())
}
