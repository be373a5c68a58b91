//! The RBF network of section 4.2: Gaussian basis (15), the approximation
//! ω ≈ Ŵᵀ Ψ(l) of (16), and the adaptive law (17).

use nalgebra::{DMatrix, DVector, Vector2};

/// Where the node centres lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RbfCentres {
    /// On the diagonal: node k's centre is c_k·1, every coordinate equal.
    /// So Ψ depends on l only through ‖l‖² and 1ᵀl (‖l − c·1‖² = ‖l‖² −
    /// 2c 1ᵀl + c²·dim): the network tells inputs apart only by their
    /// length and their sum. Default (the paper's choice).
    #[default]
    Diagonal,
    /// A lattice: every combination of the levels c_0 … c_{a−1} over the
    /// input's coordinates, a^dim nodes, which can represent any smooth
    /// function of l over the span.
    Grid,
}

/// Shape of the network. Default: 7 nodes, centres evenly spread over
/// [−1.5, 1.5] in every input coordinate (c_k = (−1.5 + 0.5k)·1), width 2.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfParams {
    /// a: the number of levels c_k — of hidden nodes on the diagonal, per
    /// coordinate on a grid. Default 7.
    pub nodes: usize,
    /// Where the centres lie. Default on the diagonal.
    pub centres: RbfCentres,
    /// Coordinates of the input l. Default 4 (q − q(0), q̇).
    pub inputs: usize,
    /// b_k: common basis width. Default 2.
    pub width: f64,
    /// Range [c_min, c_max] over which the node centres are evenly spread;
    /// node k's centre has every coordinate equal to c_min + k (c_max − c_min)/(a − 1).
    pub centre_span: [f64; 2],
    /// η: adaptation gain of (17). Default 200.
    pub eta: f64,
    /// W_max: the adaptive law is projected onto the ball ‖Ŵ‖_F ≤ W_max,
    /// so noise in s cannot make the weights random-walk without bound
    /// (a long noisy run). Inside the ball the law is (17) unchanged; on
    /// the boundary the outward radial part of Ŵ̇ is removed, which adds
    /// only a non-positive term to V̇ of (20)–(22) whenever the ideal
    /// weights W* lie in the ball (Ioannou & Sun, *Robust Adaptive
    /// Control*, §8.5.2), so Theorem 1 still holds. Default 100: the
    /// `paper` runs end with ‖Ŵ‖ < 1, far inside.
    pub weight_bound: f64,
    /// σ of the σ-modification Ŵ̇ = −η (Ψ sᵀ + σ Ŵ) (Ioannou & Kokotović
    /// 1983), 1/s per unit η: a leak that pulls the weights towards zero
    /// at the cost of a residual bias. Default 0 (off; the projection
    /// alone bounds Ŵ without biasing it).
    pub sigma: f64,
}

impl Default for RbfParams {
    fn default() -> Self {
        Self {
            nodes: 7,
            centres: RbfCentres::Diagonal,
            inputs: 4,
            width: 2.0,
            centre_span: [-1.5, 1.5],
            eta: 200.0,
            weight_bound: 100.0,
            sigma: 0.0,
        }
    }
}

impl RbfParams {
    /// Hidden nodes: `nodes` on the diagonal, `nodes`^`inputs` on a grid
    /// (`None` if that does not fit in a usize).
    pub fn node_count(&self) -> Option<usize> {
        match self.centres {
            RbfCentres::Diagonal => Some(self.nodes),
            RbfCentres::Grid => u32::try_from(self.inputs).ok().and_then(|d| self.nodes.checked_pow(d)),
        }
    }

    /// Level k of the centres, c_min + k (c_max − c_min)/(a − 1) (a single
    /// level sits mid-span).
    pub fn centre(&self, k: usize) -> f64 {
        let [lo, hi] = self.centre_span;
        if self.nodes <= 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * k as f64 / (self.nodes - 1) as f64
        }
    }
}

/// One follower's network: basis and weights Ŵ (a × p, p = 2 joints).
#[derive(Debug, Clone, PartialEq)]
pub struct RbfNetwork {
    params: RbfParams,
    /// The node centres, a row each (nodes × inputs).
    centres: DMatrix<f64>,
    /// Ŵ, nodes × 2; starts at zero.
    weights: DMatrix<f64>,
}

impl RbfNetwork {
    /// The network of `params`. Panics if a grid's node count overflows
    /// (validation refuses such a scenario).
    pub fn new(params: RbfParams) -> Self {
        let nodes = params.node_count().expect("a validated node count");
        let dim = params.inputs;
        let centres = match params.centres {
            RbfCentres::Diagonal => DMatrix::from_fn(nodes, dim, |k, _| params.centre(k)),
            // Node n's level along coordinate d is digit d of n in base a.
            RbfCentres::Grid => DMatrix::from_fn(nodes, dim, |n, d| {
                params.centre(n / params.nodes.pow(d as u32) % params.nodes)
            }),
        };
        let weights = DMatrix::zeros(nodes, 2);
        Self {
            params,
            centres,
            weights,
        }
    }

    pub fn weights(&self) -> &DMatrix<f64> {
        &self.weights
    }

    /// (15): Ψ_k = exp(−‖l − c_k‖² / (2 b²)).
    pub fn basis(&self, input: &DVector<f64>) -> DVector<f64> {
        assert_eq!(input.len(), self.params.inputs, "an input of the network's size");
        let two_b2 = 2.0 * self.params.width * self.params.width;
        DVector::from_fn(self.centres.nrows(), |k, _| {
            let d2: f64 = input
                .iter()
                .zip(self.centres.row(k).iter())
                .map(|(x, c)| (x - c) * (x - c))
                .sum();
            (-d2 / two_b2).exp()
        })
    }

    /// (16): the estimate Ŵᵀ Ψ of the unknown ω.
    pub fn output(&self, psi: &DVector<f64>) -> Vector2<f64> {
        let o = self.weights.transpose() * psi;
        Vector2::new(o[0], o[1])
    }

    /// (17): Ŵ̇ = −η Ψ sᵀ (the paper writes the transpose, with Ŵ stored
    /// p × a), with the σ-modification and the projection onto
    /// ‖Ŵ‖ ≤ W_max of [`RbfParams`], integrated with forward Euler over one
    /// control period. Returns whether the projection acted.
    pub fn adapt(&mut self, psi: &DVector<f64>, s: &Vector2<f64>, dt: f64) -> bool {
        let p = &self.params;
        let mut w_dot = DMatrix::from_fn(self.weights.nrows(), 2, |k, g| {
            -p.eta * (psi[k] * s[g] + p.sigma * self.weights[(k, g)])
        });
        let bound = p.weight_bound;
        let norm2 = self.weights.norm_squared();
        let outward = self.weights.dot(&w_dot);
        let mut projected = false;
        if norm2 >= bound * bound && outward > 0.0 {
            w_dot -= &self.weights * (outward / norm2);
            projected = true;
        }
        self.weights += w_dot * dt;
        // Forward Euler along the tangent still steps off the sphere by
        // O(dt²); put the weights back on it.
        let norm = self.weights.norm();
        if norm > bound {
            self.weights *= bound / norm;
            projected = true;
        }
        projected
    }

    /// Frobenius norm ‖Ŵ‖ (logged to watch for drift).
    pub fn weight_norm(&self) -> f64 {
        self.weights.norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_has_a_node_at_every_combination_of_levels() {
        let params = RbfParams {
            nodes: 2,
            centres: RbfCentres::Grid,
            inputs: 2,
            centre_span: [-1.0, 1.0],
            ..RbfParams::default()
        };
        assert_eq!(params.node_count(), Some(4));
        let net = RbfNetwork::new(params);
        let rows: Vec<[f64; 2]> = (0..4).map(|k| [net.centres[(k, 0)], net.centres[(k, 1)]]).collect();
        assert_eq!(rows, [[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]]);
        assert_eq!(
            RbfParams {
                centres: RbfCentres::Grid,
                inputs: 64,
                ..RbfParams::default()
            }
            .node_count(),
            None
        );
    }

    #[test]
    fn diagonal_centres_see_only_the_length_and_sum_of_the_input_and_a_grid_more() {
        // (0.5, −0.5, 0.3, 0.1) and (−0.5, 0.5, 0.1, 0.3): the same length
        // and sum, different inputs.
        let a = DVector::from_vec(vec![0.5, -0.5, 0.3, 0.1]);
        let b = DVector::from_vec(vec![-0.5, 0.5, 0.1, 0.3]);
        let diagonal = RbfNetwork::new(RbfParams::default());
        assert!((diagonal.basis(&a) - diagonal.basis(&b)).norm() < 1e-15);
        let grid = RbfNetwork::new(RbfParams {
            centres: RbfCentres::Grid,
            ..RbfParams::default()
        });
        assert_eq!(grid.basis(&a).len(), 2401);
        assert!((grid.basis(&a) - grid.basis(&b)).norm() > 1e-3);
    }
}
