//! The RBF network of section 4.2: Gaussian basis (15), the approximation
//! ω ≈ Ŵᵀ Ψ(l) of (16), and the adaptive law (17).

use nalgebra::{DMatrix, DVector, Vector2};

/// Shape of the network. Default: 7 nodes, centres evenly spread over
/// [−1.5, 1.5] in every input coordinate (c_k = (−1.5 + 0.5k)·1), width 2.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfParams {
    /// a: number of hidden nodes. Default 7.
    pub nodes: usize,
    /// b_k: common basis width. Default 2.
    pub width: f64,
    /// Range [c_min, c_max] over which the node centres are evenly spread;
    /// node k's centre has every coordinate equal to c_min + k (c_max − c_min)/(a − 1).
    pub centre_span: [f64; 2],
    /// η: adaptation gain of (17). Default 200.
    pub eta: f64,
}

impl Default for RbfParams {
    fn default() -> Self {
        Self {
            nodes: 7,
            width: 2.0,
            centre_span: [-1.5, 1.5],
            eta: 200.0,
        }
    }
}

impl RbfParams {
    /// Scalar centre of node k (a single node sits mid-span).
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
    /// Ŵ, a × 2; starts at zero.
    weights: DMatrix<f64>,
}

impl RbfNetwork {
    pub fn new(params: RbfParams) -> Self {
        let weights = DMatrix::zeros(params.nodes, 2);
        Self { params, weights }
    }

    pub fn weights(&self) -> &DMatrix<f64> {
        &self.weights
    }

    /// (15): Ψ_k = exp(−‖l − c_k‖² / (2 b²)).
    pub fn basis(&self, input: &DVector<f64>) -> DVector<f64> {
        let two_b2 = 2.0 * self.params.width * self.params.width;
        DVector::from_fn(self.params.nodes, |k, _| {
            let c = self.params.centre(k);
            let d2: f64 = input.iter().map(|x| (x - c) * (x - c)).sum();
            (-d2 / two_b2).exp()
        })
    }

    /// (16): the estimate Ŵᵀ Ψ of the unknown ω.
    pub fn output(&self, psi: &DVector<f64>) -> Vector2<f64> {
        let o = self.weights.transpose() * psi;
        Vector2::new(o[0], o[1])
    }

    /// (17): Ŵ̇ = −η Ψ sᵀ (the paper writes the transpose, with Ŵ stored
    /// p × a), integrated with forward Euler over one control period.
    pub fn adapt(&mut self, psi: &DVector<f64>, s: &Vector2<f64>, dt: f64) {
        let eta_dt = self.params.eta * dt;
        for k in 0..self.params.nodes {
            for g in 0..2 {
                self.weights[(k, g)] -= eta_dt * psi[k] * s[g];
            }
        }
    }

    /// Frobenius norm ‖Ŵ‖ (logged to watch for drift).
    pub fn weight_norm(&self) -> f64 {
        self.weights.norm()
    }
}
