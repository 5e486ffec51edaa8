//! Which values can be drawn, and the runs and ranges of those that can.

/// Larger magnitudes count as unusable: they would overflow the axis arithmetic.
const LIMIT: f64 = 1e150;

/// Finite and at most [`LIMIT`] in magnitude.
pub(super) fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= LIMIT
}

/// Usable and positive enough to have a usable log10.
pub(super) fn positive(v: f64) -> bool {
    usable(v) && v >= 1.0 / LIMIT
}

/// Splits a sequence of optional points into runs of consecutive present points.
pub(super) fn runs(points: impl IntoIterator<Item = Option<(f64, f64)>>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for p in points {
        match p {
            Some(p) => current.push(p),
            None if !current.is_empty() => out.push(std::mem::take(&mut current)),
            None => {}
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The smallest and largest of some values (`None` if there are none).
pub(super) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}
