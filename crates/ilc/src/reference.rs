//! The desired output sampled at the control period.

use nalgebra::DVector;

/// `y_d`, `ẏ_d`, `ÿ_d` at every sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// `y_d(t_k)`.
    pub y: Vec<DVector<f64>>,
    /// `ẏ_d(t_k)`.
    pub ydot: Vec<DVector<f64>>,
    /// `ÿ_d(t_k)`.
    pub yddot: Vec<DVector<f64>>,
}

impl Reference {
    /// Samples `f(t) = (y, ẏ, ÿ)` at `samples` times `k · period`.
    pub fn sample(
        samples: usize,
        period: f64,
        f: impl Fn(f64) -> (DVector<f64>, DVector<f64>, DVector<f64>),
    ) -> Self {
        let mut r = Reference {
            time: Vec::new(),
            y: Vec::new(),
            ydot: Vec::new(),
            yddot: Vec::new(),
        };
        for k in 0..samples {
            let t = k as f64 * period;
            let (y, v, a) = f(t);
            r.time.push(t);
            r.y.push(y);
            r.ydot.push(v);
            r.yddot.push(a);
        }
        r
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}
