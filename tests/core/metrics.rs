//! The run's metrics against a hand computation on a constructed case:
//! two followers sent across each other's paths to leaders on the far
//! side, so that their paths cross and each comes close to its leader.

use nalgebra::Vector2;
use stereoservo::Scenario;
use stereoservo::sim::{self, Analytic, FollowerSample};

const CROSSING: &str = r#"
name = "crossing"
duration = 6.0

[[leader]]
id = "L1"
base = [1.26, 0.38]
tip0 = [0.66, 0.50]
amplitude = [0.0, 0.0]

[[leader]]
id = "L2"
base = [1.20, 0.10]
tip0 = [0.56, 0.26]
amplitude = [0.0, 0.0]

[[follower]]
id = "F1"
tip0 = [0.36, 0.23]
q0_deg = [240.0, -150.0]

[[follower]]
id = "F2"
tip0 = [0.36, 0.53]
q0_deg = [-60.0, 150.0]

[[edge]]
from = "L1"
to = "F1"

[[edge]]
from = "L2"
to = "F2"
"#;

/// Where segments a→b and c→d cross, as fractions along each.
fn crossing(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> Option<(f64, f64)> {
    let (r, s) = (b - a, d - c);
    let den = r.perp(&s);
    if den == 0.0 {
        return None;
    }
    let t = (c - a).perp(&s) / den;
    let u = (c - a).perp(&r) / den;
    (0.0 < t && t < 1.0 && 0.0 < u && u < 1.0).then_some((t, u))
}

#[test]
fn crossing_paths_and_closest_approaches_match_a_hand_computation() {
    let sc = Scenario::from_toml(CROSSING, "crossing.toml").unwrap();
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).unwrap();

    // Every pair of path segments, by brute force.
    let path = |k: usize| series.iter().map(|(t, f)| (*t, f[k].tip)).collect::<Vec<_>>();
    let (p1, p2) = (path(0), path(1));
    let mut by_hand = Vec::new();
    for w1 in p1.windows(2) {
        for w2 in p2.windows(2) {
            if let Some((f, g)) = crossing(w1[0].1, w1[1].1, w2[0].1, w2[1].1) {
                let at = w1[0].1 + f * (w1[1].1 - w1[0].1);
                let t1 = w1[0].0 + f * (w1[1].0 - w1[0].0);
                let t2 = w2[0].0 + g * (w2[1].0 - w2[0].0);
                by_hand.push((at, t1, t2));
            }
        }
    }
    assert_eq!(by_hand.len(), 1, "{by_hand:?}");
    assert_eq!(report.path_crossings, 1);
    let (at, t1, t2) = by_hand[0];
    let reported = &report.followers[0].path_crossings;
    assert_eq!(reported.len(), 1);
    assert_eq!(reported[0].with, "F2");
    assert!(
        (Vector2::from(reported[0].at) - at).norm() < 1e-12,
        "{reported:?} vs {at}"
    );
    assert!((reported[0].t_s - t1).abs() < 1e-12 && (reported[0].other_t_s - t2).abs() < 1e-12);
    assert_eq!(report.followers[1].path_crossings[0].with, "F1");

    // Closest approach of each follower to anything, sampled 100 times
    // between frames on the straight lines the metric assumes.
    let leaders: Vec<Vector2<f64>> = sc.leaders().iter().map(|l| l.trajectory.tip(0.0)).collect();
    for (k, f) in report.followers.iter().enumerate() {
        let mine = path(k);
        let other = path(1 - k);
        let mut best = (f64::INFINITY, String::new());
        for (w, o) in mine.windows(2).zip(other.windows(2)) {
            for n in 0..=100 {
                let s = n as f64 / 100.0;
                let p = w[0].1 + s * (w[1].1 - w[0].1);
                let q = o[0].1 + s * (o[1].1 - o[0].1);
                let mut candidates = vec![((p - q).norm(), sc.robot_id(1 - k).to_string())];
                for (j, l) in leaders.iter().enumerate() {
                    candidates.push(((p - l).norm(), sc.robot_id(2 + j).to_string()));
                }
                for c in candidates {
                    if c.0 < best.0 {
                        best = c;
                    }
                }
            }
        }
        let m = f.min_distance.as_ref().unwrap();
        assert_eq!(m.robot, best.1, "{}", f.id);
        // Exact on the lines, so never above the sampled minimum, and below
        // it by no more than the sampling's resolution.
        assert!(
            m.distance_m <= best.0 + 1e-15 && best.0 - m.distance_m < 1e-4,
            "{}: {m:?} vs {best:?}",
            f.id
        );
    }
    let overall = report.min_marker_distance.as_ref().unwrap();
    let closest_follower = report
        .followers
        .iter()
        .map(|f| f.min_distance.as_ref().unwrap().distance_m)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(overall.distance_m, closest_follower);
}
