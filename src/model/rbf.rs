//! The RBF network of section 4.2: Gaussian basis (15), the approximation
//! ω ≈ Ŵᵀ Ψ(l) of (16), and the adaptive law (17).

use nalgebra::{DMatrix, DVector, Vector2};

/// Where the node centres lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RbfCentres {
    /// On the diagonal: node k's centre is c_k·1, every coordinate equal
    /// (the paper's choice). So Ψ depends on l only through ‖l‖² and 1ᵀl
    /// (‖l − c·1‖² = ‖l‖² − 2c 1ᵀl + c²·dim): the network tells inputs
    /// apart only by their length and their sum.
    Diagonal,
    /// A lattice: every combination of the levels c_0 … c_{a−1} over the
    /// input's coordinates, a^dim nodes, which can represent any smooth
    /// function of l over the span. Default: on `paper` (analytic, 62 s,
    /// judged over [20, 62] s) 4 levels leave a worst-follower RMS
    /// containment error of 0.13 mm against the diagonal's 3.0 mm with 7
    /// nodes, at the diagonal's peak torque (docs/results.md, *The RBF network*).
    #[default]
    Grid,
}

/// Shape of the network. Default: a grid of 4 levels per coordinate
/// evenly spread over [−1.5, 1.5] (c_k = −1.5 + k), 4⁴ = 256 nodes, width 2.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfParams {
    /// a: the number of levels c_k — of hidden nodes on the diagonal, per
    /// coordinate on a grid. Default 4.
    pub nodes: usize,
    /// Where the centres lie. Default a grid.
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
    /// `paper` runs end with ‖Ŵ‖ < 5 (62 s), far inside.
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
            nodes: 4,
            centres: RbfCentres::Grid,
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
    /// ‖Ŵ‖², kept with the weights (the projection and the logs ask for
    /// it every step).
    norm2: f64,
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
            norm2: 0.0,
        }
    }

    pub fn weights(&self) -> &DMatrix<f64> {
        &self.weights
    }

    /// (15): Ψ_k = exp(−‖l − c_k‖² / (2 b²)).
    ///
    /// On a grid the Gaussian of a node is the product of one factor per
    /// coordinate, exp(−(l_d − c_{k_d})² / (2 b²)), and a coordinate has
    /// only `nodes` distinct factors: a · dim exponentials and one product
    /// per node ([`grid_basis`]) instead of an exponential of a
    /// dim-term sum per node (7⁴ = 2401 nodes: about 30 times fewer
    /// operations; equal to the direct sum to rounding, tested).
    pub fn basis(&self, input: &DVector<f64>) -> DVector<f64> {
        assert_eq!(input.len(), self.params.inputs, "an input of the network's size");
        match self.params.centres {
            RbfCentres::Diagonal => direct_basis(&self.centres, self.params.width, input),
            RbfCentres::Grid => grid_basis(&self.params, input),
        }
    }

    /// (16): the estimate Ŵᵀ Ψ of the unknown ω.
    pub fn output(&self, psi: &DVector<f64>) -> Vector2<f64> {
        let (w0, w1) = self.weights.as_slice().split_at(self.weights.nrows());
        let (o0, o1) = dot_columns(w0, w1, psi.as_slice());
        Vector2::new(o0, o1)
    }

    /// (17): Ŵ̇ = −η Ψ sᵀ (the paper writes the transpose, with Ŵ stored
    /// p × a), with the σ-modification and the projection onto
    /// ‖Ŵ‖ ≤ W_max of [`RbfParams`], integrated with forward Euler over one
    /// control period. Returns whether the projection acted.
    pub fn adapt(&mut self, psi: &DVector<f64>, s: &Vector2<f64>, dt: f64) -> bool {
        let output = self.output(psi);
        self.adapt_from(psi, &output, s, dt)
    }

    /// (16), then (17): the estimate Ŵᵀ Ψ with the weights as they are,
    /// and whether the adaptation after it was projected. One pass over
    /// the weights fewer than [`RbfNetwork::output`] and
    /// [`RbfNetwork::adapt`] apart, the same result.
    pub fn output_and_adapt(&mut self, psi: &DVector<f64>, s: &Vector2<f64>, dt: f64) -> (Vector2<f64>, bool) {
        let output = self.output(psi);
        (output, self.adapt_from(psi, &output, s, dt))
    }

    /// (17) given Ŵᵀ Ψ (`output`) of the weights as they are.
    fn adapt_from(&mut self, psi: &DVector<f64>, output: &Vector2<f64>, s: &Vector2<f64>, dt: f64) -> bool {
        let p = &self.params;
        let (eta, sigma, bound) = (p.eta, p.sigma, p.weight_bound);
        let n = self.weights.nrows();
        let psi = psi.as_slice();
        let (w0, w1) = self.weights.as_mut_slice().split_at_mut(n);
        // Ŵ̇ = −η (Ψ sᵀ + σ Ŵ) is never stored: its inner product with Ŵ
        // follows from ⟨Ŵ_g, Ψ⟩ = (Ŵᵀ Ψ)_g and ‖Ŵ‖² (kept from the last
        // step).
        let norm2 = self.norm2;
        let ws = s.dot(output);
        let outward = -eta * (ws + sigma * norm2);
        // On the ball's surface the outward radial part of Ŵ̇ is removed:
        // Ŵ̇ − Ŵ ⟨Ŵ, Ŵ̇⟩/‖Ŵ‖².
        let projected = norm2 >= bound * bound && outward > 0.0;
        let radial = if projected { outward / norm2 } else { 0.0 };
        // Ŵ + dt (Ŵ̇ − radial Ŵ) = c Ŵ − dt η Ψ sᵀ.
        let c = 1.0 - dt * (eta * sigma + radial);
        let (g0, g1) = (dt * eta * s[0], dt * eta * s[1]);
        let mut lanes = [0.0; LANES];
        let step = |a: &mut f64, b: &mut f64, x: f64| {
            *a = c * *a - g0 * x;
            *b = c * *b - g1 * x;
            *a * *a + *b * *b
        };
        let tail = n - n % LANES;
        let chunks = w0[..tail]
            .chunks_exact_mut(LANES)
            .zip(w1[..tail].chunks_exact_mut(LANES))
            .zip(psi[..tail].chunks_exact(LANES));
        for ((ca, cb), cx) in chunks {
            for l in 0..LANES {
                lanes[l] += step(&mut ca[l], &mut cb[l], cx[l]);
            }
        }
        for k in tail..n {
            lanes[0] += step(&mut w0[k], &mut w1[k], psi[k]);
        }
        let new_norm2 = lanes.iter().sum::<f64>();
        self.norm2 = new_norm2;
        // Forward Euler along the tangent still steps off the sphere by
        // O(dt²); put the weights back on it.
        if new_norm2 > bound * bound {
            self.weights *= bound / new_norm2.sqrt();
            self.norm2 = self.weights.norm_squared();
            return true;
        }
        projected
    }

    /// Frobenius norm ‖Ŵ‖ (logged to watch for drift).
    pub fn weight_norm(&self) -> f64 {
        self.norm2.sqrt()
    }
}

/// Partial sums a reduction keeps apart, so that its additions do not wait
/// on each other (a 2401-term sum in one accumulator is bound by the
/// latency of an addition, four times over).
const LANES: usize = 4;

/// (⟨a, x⟩, ⟨b, x⟩) over equal-length slices.
fn dot_columns(a: &[f64], b: &[f64], x: &[f64]) -> (f64, f64) {
    let (mut sa, mut sb) = ([0.0; LANES], [0.0; LANES]);
    let chunks = a
        .chunks_exact(LANES)
        .zip(b.chunks_exact(LANES))
        .zip(x.chunks_exact(LANES));
    for ((ca, cb), cx) in chunks {
        for l in 0..LANES {
            sa[l] += ca[l] * cx[l];
            sb[l] += cb[l] * cx[l];
        }
    }
    let tail = a.len() - a.len() % LANES;
    for k in tail..a.len() {
        sa[0] += a[k] * x[k];
        sb[0] += b[k] * x[k];
    }
    (sa.iter().sum(), sb.iter().sum())
}

/// (15) node by node: exp(−‖l − c_k‖² / (2 b²)) for each row c_k of
/// `centres`.
fn direct_basis(centres: &DMatrix<f64>, width: f64, input: &DVector<f64>) -> DVector<f64> {
    let two_b2 = 2.0 * width * width;
    DVector::from_fn(centres.nrows(), |k, _| {
        let d2: f64 = input
            .iter()
            .zip(centres.row(k).iter())
            .map(|(x, c)| (x - c) * (x - c))
            .sum();
        (-d2 / two_b2).exp()
    })
}

/// A factor below this is taken as zero: every node whose Gaussian it
/// enters is below it too (the other factors are at most 1), so those
/// nodes are skipped whole. Far below the rounding of an output of order 1.
const NEGLIGIBLE: f64 = 1e-16;

/// (15) on a grid as a product of per-coordinate factors: node n has level
/// digit d of n in base a along coordinate d ([`RbfNetwork::new`]), so
/// Ψ_n = Π_d F[d][digit_d(n)] with F[d][k] = exp(−(l_d − c_k)² / (2 b²)).
/// Built from the last coordinate to the first, each pass multiplies the
/// nodes so far by the next coordinate's factors; a slab whose factor is
/// negligible stays zero.
fn grid_basis(params: &RbfParams, input: &DVector<f64>) -> DVector<f64> {
    let a = params.nodes;
    let two_b2 = 2.0 * params.width * params.width;
    let levels: Vec<f64> = (0..a).map(|k| params.centre(k)).collect();
    let total = params.node_count().expect("a validated node count");
    let mut psi = DVector::zeros(total);
    psi[0] = 1.0;
    let mut filled = 1;
    let mut factors = vec![0.0; a];
    for d in (0..input.len()).rev() {
        let x = input[d];
        for (f, c) in factors.iter_mut().zip(&levels) {
            let e = (-(x - c) * (x - c) / two_b2).exp();
            *f = if e < NEGLIGIBLE { 0.0 } else { e };
        }
        // Node m of the coordinates done so far becomes nodes m a + k,
        // from the last so that no prefix is overwritten before it is read.
        for m in (0..filled).rev() {
            let prefix = psi[m];
            for (k, f) in factors.iter().enumerate() {
                psi[m * a + k] = prefix * f;
            }
        }
        filled *= a;
    }
    psi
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
    fn the_separable_grid_equals_the_direct_sum_of_every_node() {
        let params = RbfParams {
            centres: RbfCentres::Grid,
            nodes: 7,
            ..RbfParams::default()
        };
        let net = RbfNetwork::new(params.clone());
        let mut rng_state = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            rng_state ^= rng_state << 13;
            rng_state ^= rng_state >> 7;
            rng_state ^= rng_state << 17;
            (rng_state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst: f64 = 0.0;
        for trial in 0..200 {
            // Inside the span, far outside it (where factors vanish), and
            // at a centre exactly.
            let scale = if trial % 4 == 3 { 20.0 } else { 3.0 };
            let input = DVector::from_fn(4, |d, _| {
                if trial == 0 {
                    params.centre(d + 1)
                } else {
                    scale * (2.0 * uniform() - 1.0)
                }
            });
            let direct = direct_basis(&net.centres, params.width, &input);
            let separable = net.basis(&input);
            assert_eq!(separable.len(), 2401);
            worst = worst.max((direct - separable).amax());
        }
        assert!(worst <= 1e-12, "|Ψ_separable − Ψ_direct| up to {worst:e}");
        // A grid over 3 coordinates of 5 levels, another layout of digits.
        let odd = RbfParams {
            nodes: 5,
            inputs: 3,
            centres: RbfCentres::Grid,
            width: 0.7,
            ..RbfParams::default()
        };
        let net = RbfNetwork::new(odd.clone());
        let input = DVector::from_vec(vec![0.3, -1.1, 0.8]);
        let d = (direct_basis(&net.centres, odd.width, &input) - net.basis(&input)).amax();
        assert!(d <= 1e-12, "{d:e}");
    }

    #[test]
    fn adaptation_is_17_inside_the_ball_and_stays_on_it_at_the_bound() {
        let params = RbfParams {
            nodes: 3,
            centres: RbfCentres::Diagonal,
            weight_bound: 1.0,
            ..RbfParams::default()
        };
        let mut net = RbfNetwork::new(params.clone());
        let psi = DVector::from_vec(vec![0.5, 0.25, 0.125]);
        let s = Vector2::new(0.01, -0.02);
        assert!(!net.adapt(&psi, &s, 0.001));
        // One Euler step of Ŵ̇ = −η Ψ sᵀ from zero.
        let expected = DMatrix::from_fn(3, 2, |k, g| -params.eta * psi[k] * s[g] * 0.001);
        assert!((net.weights() - &expected).amax() < 1e-18);
        assert!((net.output(&psi) - expected.transpose() * &psi).norm() < 1e-18);
        // Pushed outward for long enough, the weights reach the ball and
        // stay on its surface.
        let mut bounded = false;
        for _ in 0..100_000 {
            bounded |= net.adapt(&psi, &s, 0.001);
        }
        assert!(bounded);
        assert!((net.weight_norm() - 1.0).abs() < 1e-12, "{}", net.weight_norm());
    }

    #[test]
    fn diagonal_centres_see_only_the_length_and_sum_of_the_input_and_a_grid_more() {
        // (0.5, −0.5, 0.3, 0.1) and (−0.5, 0.5, 0.1, 0.3): the same length
        // and sum, different inputs.
        let a = DVector::from_vec(vec![0.5, -0.5, 0.3, 0.1]);
        let b = DVector::from_vec(vec![-0.5, 0.5, 0.1, 0.3]);
        let diagonal = RbfNetwork::new(RbfParams {
            centres: RbfCentres::Diagonal,
            nodes: 7,
            ..RbfParams::default()
        });
        assert!((diagonal.basis(&a) - diagonal.basis(&b)).norm() < 1e-15);
        let grid = RbfNetwork::new(RbfParams {
            centres: RbfCentres::Grid,
            nodes: 7,
            ..RbfParams::default()
        });
        assert_eq!(grid.basis(&a).len(), 2401);
        assert!((grid.basis(&a) - grid.basis(&b)).norm() > 1e-3);
    }
}
