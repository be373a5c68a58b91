//! summary.json (docs/design.md §5: the keys are a contract; more may be added).

use serde_json::{Value, json};

use crate::Error;
use crate::scenario::Scenario;
use crate::sim::{EventKind, RunReport};

/// The summary of a run as JSON. `failure` is what stopped it early, if
/// anything: `status` is then "failed" or "interrupted" (never
/// "complete") and `error` says why.
pub fn summary_json(scenario: &Scenario, report: &RunReport, failure: Option<&Error>) -> Value {
    // Over followers; `None` where any follower has no value.
    let over_followers =
        |f: &dyn Fn(&crate::sim::FollowerReport) -> Option<f64>, start: f64, pick: fn(f64, f64) -> f64| {
            report
                .followers
                .iter()
                .map(f)
                .try_fold(start, |acc, v| v.map(|v| pick(acc, v)))
        };
    let max_of =
        |f: &dyn Fn(&crate::sim::FollowerReport) -> Option<f64>| over_followers(f, f64::NEG_INFINITY, f64::max);
    let min_of = |f: &dyn Fn(&crate::sim::FollowerReport) -> Option<f64>| over_followers(f, f64::INFINITY, f64::min);
    let count = |kind: EventKind| report.events.iter().filter(|e| e.kind == kind).count();
    let status = match failure {
        None => "complete",
        Some(Error::Interrupted { .. }) => "interrupted",
        Some(_) => "failed",
    };
    json!({
        "status": status,
        "error": failure.map(|e| e.to_string()),
        "ended_at_s": report.ended_at_s,
        "scenario": scenario.name(),
        "measure": report.measure,
        "seed": scenario.seed(),
        "duration_s": scenario.duration(),
        "desired": scenario.desired(),
        "feedback": scenario.feedback(),
        "velocity": scenario.velocity(),
        "adapter": report.adapter,
        "roi": report.roi,
        "followers": report.followers,
        "metrics_window_s": report.metrics_window_s,
        "max_steady_containment_rms_m": max_of(&|f| f.steady.containment_rms_m),
        "max_steady_containment_p95_m": max_of(&|f| f.steady.containment_p95_m),
        "max_steady_containment_max_m": max_of(&|f| f.steady.containment_max_m),
        "min_steady_time_in_hull": min_of(&|f| f.steady.time_in_hull),
        "max_final_containment_error_m": max_of(&|f| Some(f.final_containment_error_m)),
        "max_hull_entry_time_s": max_of(&|f| f.hull_entry_time_s),
        "max_image_settling_time_s": max_of(&|f| f.image_settling_time_s),
        "min_marker_distance": report.min_marker_distance,
        "path_crossings": report.path_crossings,
        "control_effort": report.followers.iter().map(|f| f.control_effort).sum::<f64>(),
        "max_peak_torque_nm": max_of(&|f| Some(f.peak_torque_nm)),
        "saturated_steps": report.followers.iter().map(|f| f.saturated_steps).sum::<usize>(),
        "torque_limit_nm": scenario.plant().torque_limit,
        "torque_rate_limit_nm_per_s": scenario.plant().torque_rate_limit,
        "events": EventKind::ALL
            .iter()
            .map(|&k| (k.name(), serde_json::Value::from(count(k))))
            .collect::<serde_json::Map<_, _>>(),
        "sight": sight_statement(report),
        "event_log": report.events,
        "timing": report.timing,
    })
}

/// What every follower lost sight of, and for how long, in words (one line
/// per follower that lost anything; empty when nothing was lost). The
/// same lines end the run on the terminal.
pub fn sight_statement(report: &RunReport) -> Vec<String> {
    let until = |to: Option<f64>| to.map_or("the end".to_string(), |t| format!("{t:.3} s"));
    report
        .followers
        .iter()
        .filter(|f| !f.losses.is_empty() || !f.blind.is_empty())
        .map(|f| {
            let mut parts: Vec<String> = f
                .losses
                .iter()
                .map(|l| {
                    format!(
                        "{} for {:.3} s, {:.3} s to {} ({} {})",
                        l.neighbour,
                        l.duration_s,
                        l.from_s,
                        until(l.to_s),
                        l.neighbour,
                        l.cause
                    )
                })
                .collect();
            let blind: f64 = f.blind.iter().map(|b| b.duration_s).sum();
            if !f.blind.is_empty() {
                parts.push(format!(
                    "no neighbour at all for {blind:.3} s in {} stretch{} (held its joint position{})",
                    f.blind.len(),
                    if f.blind.len() == 1 { "" } else { "es" },
                    if f.blind.last().is_some_and(|b| b.to_s.is_none()) {
                        ", still blind at the end"
                    } else {
                        ""
                    }
                ));
            }
            format!("{} lost sight of {}", f.id, parts.join("; "))
        })
        .collect()
}
