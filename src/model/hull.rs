//! Convex hulls in the plane: the leaders' hull co{x_j, j ∈ L} of
//! Definition 1, and the containment test.

use nalgebra::Vector2;

/// Convex hull by Andrew's monotone chain, counter-clockwise, without
/// collinear points. Fewer than three distinct points give a point or a
/// segment.
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut pts: Vec<Vector2<f64>> = points.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Lower chain left to right, then upper chain right to left.
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * pts.len());
    for chain in [pts.clone(), pts.iter().rev().copied().collect()] {
        let start = hull.len();
        for p in chain {
            while hull.len() >= start + 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], &p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Signed distance from `p` to the boundary of a counter-clockwise convex
/// polygon: ≥ 0 inside, < 0 outside (for a point or segment hull, minus
/// the distance to it).
pub fn signed_distance_to_hull(hull: &[Vector2<f64>], p: &Vector2<f64>) -> f64 {
    match hull.len() {
        0 => f64::NEG_INFINITY,
        1 => -(p - hull[0]).norm(),
        2 => -distance_to_segment(&hull[0], &hull[1], p),
        n => {
            let mut inside = f64::INFINITY;
            let mut outside = f64::INFINITY;
            let mut is_outside = false;
            for k in 0..n {
                let (a, b) = (hull[k], hull[(k + 1) % n]);
                let edge = b - a;
                // Inward normal of a counter-clockwise edge.
                let normal = Vector2::new(-edge[1], edge[0]) / edge.norm();
                let d = normal.dot(&(p - a));
                if d < 0.0 {
                    is_outside = true;
                }
                inside = inside.min(d);
                outside = outside.min(distance_to_segment(&a, &b, p));
            }
            if is_outside { -outside } else { inside }
        }
    }
}

/// Whether `p` lies in the hull (boundary included).
pub fn hull_contains(hull: &[Vector2<f64>], p: &Vector2<f64>) -> bool {
    signed_distance_to_hull(hull, p) >= 0.0
}

fn distance_to_segment(a: &Vector2<f64>, b: &Vector2<f64>, p: &Vector2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + t * ab)).norm()
}
