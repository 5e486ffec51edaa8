//! Gauss–Legendre rules on the unit interval `s ∈ [0, 1]`.

use gauss_quad::legendre::GaussLegendre;
use std::num::NonZeroUsize;

/// Nodes and weights of a Gauss–Legendre rule mapped to `[0, 1]` (weights sum to 1).
#[derive(Debug, Clone, PartialEq)]
pub struct UnitQuadrature {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl UnitQuadrature {
    /// An `points`-point rule (exact for polynomials of degree `2·points − 1`); `points ≥ 1`.
    pub fn new(points: NonZeroUsize) -> Self {
        let rule = GaussLegendre::new(points);
        let (nodes, weights) = rule
            .as_node_weight_pairs()
            .iter()
            .map(|&(x, w)| (0.5 * (x + 1.0), 0.5 * w))
            .unzip();
        Self { nodes, weights }
    }

    /// Nodes in `[0, 1]`, ascending.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// Weights, summing to 1.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a rule has at least one point.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_polynomials_exactly() {
        let rule = UnitQuadrature::new(NonZeroUsize::new(5).expect("5 > 0"));
        let sum: f64 = rule.weights().iter().sum();
        assert!((sum - 1.0).abs() < 1e-15);
        // ∫₀¹ s⁹ ds = 1/10, degree 9 = 2·5 − 1.
        let integral: f64 = rule
            .nodes()
            .iter()
            .zip(rule.weights())
            .map(|(s, w)| w * s.powi(9))
            .sum();
        assert!((integral - 0.1).abs() < 1e-15);
        assert!(rule.nodes().windows(2).all(|p| p[0] < p[1]));
    }
}
