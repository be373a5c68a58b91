//! The interaction graph of section 2: adjacency, Laplacian, the L1/L2
//! partition (2), Lemma 1 and the containment weights −L1⁻¹L2.
//!
//! Nodes are numbered as in the paper: followers 0..m, then leaders
//! m..n. An edge (j → i) with weight a_ij > 0 means follower i observes
//! robot j.

use nalgebra::{DMatrix, Vector2};

/// A weighted directed edge: `to` observes `from`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Observed robot (follower or leader index).
    pub from: usize,
    /// Observing follower index (< m).
    pub to: usize,
    /// a_{to,from} > 0.
    pub weight: f64,
}

/// Why a graph violates the assumptions of Lemma 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    #[error("edge {edge}: a node index is out of range")]
    OutOfRange { edge: usize },
    #[error("edge {edge}: self-edge on node {node}")]
    SelfEdge { edge: usize, node: usize },
    #[error("edge {edge}: leader {node} has an incoming edge (leaders observe no one)")]
    LeaderObserves { edge: usize, node: usize },
    #[error("edge {edge}: weight {weight} must be finite and > 0")]
    BadWeight { edge: usize, weight: f64 },
    #[error("edge {edge}: duplicates edge {first}")]
    Duplicate { edge: usize, first: usize },
    #[error("follower {follower} has no directed path from any leader (Lemma 1)")]
    NoLeaderPath { follower: usize },
}

/// A validated interaction graph over m followers and n − m leaders.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    followers: usize,
    leaders: usize,
    /// A = (a_ij), n × n; row i lists what i observes.
    adjacency: DMatrix<f64>,
    /// Row i of A as a list of (j, a_ij), in increasing j.
    neighbours: Vec<Vec<(usize, f64)>>,
    /// −L1⁻¹L2, computed once (the graph does not change).
    weights: DMatrix<f64>,
}

impl Graph {
    /// Builds and checks the graph: indices in range, no self-edges or
    /// duplicate edges, leaders have no incoming edges, positive weights,
    /// and every follower has a directed path from a leader (Lemma 1).
    pub fn new(followers: usize, leaders: usize, edges: &[Edge]) -> Result<Self, GraphError> {
        let n = followers + leaders;
        let mut adjacency = DMatrix::zeros(n, n);
        let mut first_edge = DMatrix::<usize>::from_element(n, n, usize::MAX);
        for (k, e) in edges.iter().enumerate() {
            if e.from >= n || e.to >= n {
                return Err(GraphError::OutOfRange { edge: k });
            }
            if e.from == e.to {
                return Err(GraphError::SelfEdge { edge: k, node: e.to });
            }
            if e.to >= followers {
                return Err(GraphError::LeaderObserves { edge: k, node: e.to });
            }
            if !(e.weight.is_finite() && e.weight > 0.0) {
                return Err(GraphError::BadWeight {
                    edge: k,
                    weight: e.weight,
                });
            }
            if first_edge[(e.to, e.from)] != usize::MAX {
                return Err(GraphError::Duplicate {
                    edge: k,
                    first: first_edge[(e.to, e.from)],
                });
            }
            first_edge[(e.to, e.from)] = k;
            adjacency[(e.to, e.from)] = e.weight;
        }
        let neighbours = (0..followers)
            .map(|i| {
                (0..n)
                    .map(|j| (j, adjacency[(i, j)]))
                    .filter(|&(_, w)| w > 0.0)
                    .collect()
            })
            .collect();
        let mut graph = Self {
            followers,
            leaders,
            adjacency,
            neighbours,
            weights: DMatrix::zeros(0, 0),
        };
        if let Some(follower) = graph.first_without_leader_path() {
            return Err(GraphError::NoLeaderPath { follower });
        }
        let (l1, l2) = graph.partition();
        // Under Lemma 1's condition (checked above) L1 is a non-singular
        // M-matrix (positive definite when the follower graph is undirected);
        // it need not be symmetric, so LU rather than Cholesky.
        graph.weights = -l1.lu().solve(&l2).expect("L1 is non-singular under Lemma 1");
        Ok(graph)
    }

    pub fn followers(&self) -> usize {
        self.followers
    }

    pub fn leaders(&self) -> usize {
        self.leaders
    }

    /// The robots follower `i` observes, with their weights a_ij, in
    /// increasing robot index.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.neighbours[i].iter().copied()
    }

    /// Laplacian L_A: l_ii = Σ_j a_ij, l_ij = −a_ij (section 2).
    pub fn laplacian(&self) -> DMatrix<f64> {
        let mut l = -self.adjacency.clone();
        for i in 0..l.nrows() {
            l[(i, i)] = self.adjacency.row(i).sum();
        }
        l
    }

    /// The blocks L1 (m × m) and L2 (m × (n − m)) of (2).
    pub fn partition(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let l = self.laplacian();
        let m = self.followers;
        (
            l.view((0, 0), (m, m)).into_owned(),
            l.view((0, m), (m, self.leaders)).into_owned(),
        )
    }

    /// Containment weights −L1⁻¹L2 (Lemma 1): row i gives follower i's
    /// containment target as a convex combination of the leaders.
    pub fn containment_weights(&self) -> &DMatrix<f64> {
        &self.weights
    }

    /// x_F* = −(L1⁻¹L2 ⊗ I) x_L: every follower's containment target from
    /// the leaders' positions.
    pub fn containment_targets(&self, leaders: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        (0..self.followers)
            .map(|i| leaders.iter().enumerate().map(|(j, p)| self.weights[(i, j)] * p).sum())
            .collect()
    }

    fn first_without_leader_path(&self) -> Option<usize> {
        // Reverse breadth-first search from the leaders along observation
        // edges: j → i whenever a_ij > 0.
        let n = self.followers + self.leaders;
        let mut reached = vec![false; n];
        let mut queue: Vec<usize> = (self.followers..n).collect();
        for &l in &queue {
            reached[l] = true;
        }
        let mut observers: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, row) in self.neighbours.iter().enumerate() {
            for &(j, _) in row {
                observers[j].push(i);
            }
        }
        while let Some(j) = queue.pop() {
            for &i in &observers[j] {
                if !reached[i] {
                    reached[i] = true;
                    queue.push(i);
                }
            }
        }
        (0..self.followers).find(|&i| !reached[i])
    }
}
