//! summary.json (DESIGN.md §5: the keys are a contract; more may be added).

use serde_json::{Value, json};

use crate::scenario::Scenario;
use crate::sim::{EventKind, RunReport};

/// The summary of a finished run as JSON.
pub fn summary_json(scenario: &Scenario, report: &RunReport) -> Value {
    let max_of = |f: &dyn Fn(&crate::sim::FollowerReport) -> Option<f64>| {
        report
            .followers
            .iter()
            .map(f)
            .try_fold(f64::NEG_INFINITY, |acc, v| v.map(|v| acc.max(v)))
    };
    let count = |kind: EventKind| report.events.iter().filter(|e| e.kind == kind).count();
    json!({
        "scenario": scenario.name,
        "measure": report.measure,
        "seed": scenario.seed,
        "duration_s": scenario.duration,
        "adapter": report.adapter,
        "followers": report.followers,
        "max_final_containment_error_m": max_of(&|f| Some(f.final_containment_error_m)),
        "max_hull_entry_time_s": max_of(&|f| f.hull_entry_time_s),
        "events": {
            "neighbour_lost": count(EventKind::NeighbourLost),
            "neighbour_recovered": count(EventKind::NeighbourRecovered),
            "neighbour_dropped": count(EventKind::NeighbourDropped),
            "no_target": count(EventKind::NoTarget),
            "damping_on": count(EventKind::DampingOn),
            "frame_dropped": count(EventKind::FrameDropped),
            "weight_bound": count(EventKind::WeightBound),
        },
        "event_log": report.events,
        "timing": report.timing,
    })
}
