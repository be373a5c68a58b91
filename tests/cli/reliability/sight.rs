//! Lost sight: neighbours out of view or occluded are held, dropped and
//! taken back, and every loss is reported with its cause.

use stereoservo::record::summary::sight_statement;
use stereoservo::rendered::Rendered;
use stereoservo::sim::{self, Analytic, Discard, EventKind, FollowerSample};

use super::narrow_view;
use crate::common;

#[test]
fn a_neighbour_that_leaves_the_field_of_view_is_held_dropped_and_taken_back() {
    // L2 is F2's only leader: while it is out of view F2 has lost every
    // leader and follows its follower neighbours F1 and F3 alone.
    let sc = narrow_view(240);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("runs");
    let f2 = &report.followers[1];
    let loss = f2
        .losses
        .iter()
        .find(|l| l.neighbour == "L2" && l.duration_s > sc.lost_hold_s() && l.to_s.is_some())
        .unwrap_or_else(|| panic!("no long closed loss of L2: {:?}", f2.losses));
    assert!(loss.cause.contains("out of view"), "{}", loss.cause);
    let (from, to) = (loss.from_s, loss.to_s.unwrap());
    // The events tell the same story, in order: lost, dropped after the
    // hold time, seen again.
    let of_f2: Vec<_> = report
        .events
        .iter()
        .filter(|e| e.follower == "F2" && e.detail.starts_with("L2"))
        .collect();
    let at = |kind: EventKind, t: f64| of_f2.iter().any(|e| e.kind == kind && (e.t - t).abs() < 1e-9);
    assert!(at(EventKind::NeighbourLost, from), "{of_f2:?}");
    assert!(at(EventKind::NeighbourRecovered, to), "{of_f2:?}");
    let dropped = of_f2
        .iter()
        .find(|e| e.kind == EventKind::NeighbourDropped && e.t > from && e.t < to)
        .expect("dropped during the loss");
    assert!(dropped.t - from > sc.lost_hold_s() && dropped.t - from < sc.lost_hold_s() + 0.02);
    // F2 kept a target (its other neighbours) and a finite state throughout.
    assert!(series.iter().all(|(_, fs)| fs[1].m.iter().all(|v| v.is_finite())));
    let statement = sight_statement(&report).join("\n");
    assert!(
        statement.contains("F2 lost sight of") && statement.contains("L2 for"),
        "{statement}"
    );
}

#[test]
fn a_follower_that_loses_every_neighbour_holds_its_joints_then_takes_them_back() {
    let sc = narrow_view(160);
    let mut series: Vec<(f64, Vec<FollowerSample>)> = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("runs");
    let (k, blind) = report
        .followers
        .iter()
        .enumerate()
        .find_map(|(k, f)| {
            f.blind
                .iter()
                .find(|b| b.to_s.is_some() && b.duration_s > 0.2)
                .map(|b| (k, b.clone()))
        })
        .expect("a follower blind for a while, then seeing again");
    let id = &report.followers[k].id;
    assert!(
        report
            .events
            .iter()
            .any(|e| &e.follower == id && e.kind == EventKind::NoTarget && e.t == blind.from_s)
    );
    assert!(
        report
            .events
            .iter()
            .any(|e| &e.follower == id && e.kind == EventKind::TargetRegained && Some(e.t) == blind.to_s)
    );
    // While blind the joints stay where they were when sight was lost.
    let during: Vec<_> = series
        .iter()
        .filter(|(t, _)| *t > blind.from_s && *t < blind.to_s.unwrap())
        .collect();
    let q_lost = during.first().unwrap().1[k].q;
    for (t, fs) in &during {
        assert!(
            (fs[k].q - q_lost).norm() < 0.02,
            "{id} moved {} rad by t = {t}",
            (fs[k].q - q_lost).norm()
        );
    }
    let statement = sight_statement(&report).join("\n");
    assert!(
        statement.contains(&format!("{id} lost sight of")) && statement.contains("no neighbour at all"),
        "{statement}"
    );
}

#[test]
fn an_occluded_neighbour_is_reported_with_its_occluder_and_duration() {
    // In `paper`, rendered, F1 passes behind F2's own marker from about
    // 0.96 s to 1.54 s.
    let Some(ctx) = common::gpu() else { return };
    let sc = common::paper_with(&[("duration", "2.0")]);
    let mut m = Rendered::new(ctx, &sc).expect("a renderer");
    let report = sim::run(&sc, &mut m, &mut Discard).expect("runs");
    let occlusions: Vec<_> = report
        .followers
        .iter()
        .flat_map(|f| f.losses.iter().map(move |l| (f.id.clone(), l.clone())))
        .filter(|(_, l)| l.cause.contains("occluded by"))
        .collect();
    assert!(
        !occlusions.is_empty(),
        "{:?}",
        report.followers.iter().map(|f| &f.losses).collect::<Vec<_>>()
    );
    for (id, l) in &occlusions {
        let to = l.to_s.expect("seen again before 2 s");
        assert!(
            (l.duration_s - (to - l.from_s)).abs() < 1e-12 && l.duration_s > 0.0,
            "{id}: {l:?}"
        );
    }
    assert!(sight_statement(&report).iter().any(|s| s.contains("occluded by")));
}
