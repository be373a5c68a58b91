//! Lemma 1 on the paper's graph and on random graphs.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereoservo::Scenario;
use stereoservo::model::graph::{Edge, Graph, GraphError};

/// A random graph where every follower is reached from a leader: a random
/// spanning forest rooted at the leaders, plus random extra edges.
/// `undirected` mirrors every follower–follower edge.
fn random_connected(rng: &mut impl Rng, m: usize, leaders: usize, undirected: bool) -> Vec<Edge> {
    let mut edges = Vec::new();
    let mut present = std::collections::HashSet::new();
    let mut add = |edges: &mut Vec<Edge>, from: usize, to: usize, w: f64| {
        if from != to && to < m && present.insert((from, to)) {
            edges.push(Edge { from, to, weight: w });
            if undirected && from < m && present.insert((to, from)) {
                edges.push(Edge {
                    from: to,
                    to: from,
                    weight: w,
                });
            }
        }
    };
    let mut reached: Vec<usize> = (m..m + leaders).collect();
    let mut order: Vec<usize> = (0..m).collect();
    for k in (1..order.len()).rev() {
        order.swap(k, rng.random_range(0..=k));
    }
    for &f in &order {
        let from = reached[rng.random_range(0..reached.len())];
        add(&mut edges, from, f, rng.random_range(0.1..3.0));
        reached.push(f);
    }
    for _ in 0..rng.random_range(0..2 * m) {
        let from = rng.random_range(0..m + leaders);
        let to = rng.random_range(0..m);
        add(&mut edges, from, to, rng.random_range(0.1..3.0));
    }
    edges
}

#[test]
fn paper_containment_weights_are_the_documented_elevenths() {
    let paper = Scenario::paper();
    let w = paper.graph().containment_weights();
    let expected = DMatrix::from_row_slice(4, 3, &[7., 3., 1., 3., 6., 2., 2., 4., 5., 1., 2., 8.]) / 11.0;
    assert!((w - expected).abs().max() < 1e-12);
}

#[test]
fn l1_is_positive_definite_when_every_follower_has_a_leader_path() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..300 {
        let m = rng.random_range(1..12);
        let leaders = rng.random_range(1..5);
        let edges = random_connected(&mut rng, m, leaders, true);
        let graph = Graph::new(m, leaders, &edges).expect("connected by construction");
        let (l1, _) = graph.partition();
        assert_eq!(l1, l1.transpose());
        let min_eig = l1.symmetric_eigenvalues().min();
        assert!(min_eig > 1e-9, "λ_min(L1) = {min_eig}");
    }
}

#[test]
fn containment_weights_are_non_negative_with_unit_row_sums_on_directed_graphs() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for _ in 0..300 {
        let m = rng.random_range(1..12);
        let leaders = rng.random_range(1..5);
        let edges = random_connected(&mut rng, m, leaders, false);
        let graph = Graph::new(m, leaders, &edges).expect("connected by construction");
        let w = graph.containment_weights();
        assert!(w.min() >= -1e-12, "negative weight in {w}");
        for row in w.row_iter() {
            assert!((row.sum() - 1.0).abs() < 1e-9, "row sum {}", row.sum());
        }
        // L1 is a non-singular M-matrix: eigenvalues in the right half-plane.
        let (l1, _) = graph.partition();
        assert!(l1.complex_eigenvalues().iter().all(|c| c.re > 1e-9));
    }
}

#[test]
fn a_follower_cut_off_from_every_leader_is_refused() {
    // F0 ← L, F1 ↔ F2 only among themselves.
    let edges = [
        Edge {
            from: 3,
            to: 0,
            weight: 1.0,
        },
        Edge {
            from: 1,
            to: 2,
            weight: 1.0,
        },
        Edge {
            from: 2,
            to: 1,
            weight: 1.0,
        },
    ];
    assert_eq!(Graph::new(3, 1, &edges), Err(GraphError::NoLeaderPath { follower: 1 }));
    // A leader that observes someone.
    let edges = [
        Edge {
            from: 0,
            to: 1,
            weight: 1.0,
        },
        Edge {
            from: 1,
            to: 0,
            weight: 1.0,
        },
    ];
    assert_eq!(
        Graph::new(1, 1, &edges),
        Err(GraphError::LeaderObserves { edge: 0, node: 1 })
    );
}

#[test]
fn laplacian_rows_sum_to_zero() {
    let l = Scenario::paper().graph().laplacian();
    for row in l.row_iter() {
        assert!(row.sum().abs() < 1e-12);
    }
}
