//! What one follower knows of its neighbours: a track per graph
//! neighbour (its estimator, its last observation, whether it is lost),
//! the target point (6)–(7) the estimates give, and the record of every
//! loss and of every stretch without any target at all.

use nalgebra::Vector3;

use super::measurement::NeighbourMeasurement;
use super::report::{Event, EventKind, Interval, LossInterval};
use super::truth::TrueNeighbour;
use crate::control::NeighbourView;
use crate::estimate::{Estimate, Estimator, Fix, Truth};
use crate::model::graph::Graph;
use crate::model::kinematics::CameraPose;
use crate::model::stereo::{self, StereoObservation, features_of_point};
use crate::scenario::{Feedback, Scenario};
use crate::vision::truth::LossCause;

/// A neighbour as the follower tracks it.
struct Track {
    robot: usize,
    weight: f64,
    /// Its latest observation, held while it is lost (what a law sees).
    last: Option<StereoObservation>,
    /// What the follower makes of it.
    estimator: Box<dyn Estimator>,
    /// The estimate at the latest frame.
    estimate: Option<Estimate>,
    /// Its true marker centre in the camera frame of the last observation,
    /// where the loop hands the truth over (`feedback = "true"`).
    true_point: Option<Vector3<f64>>,
    /// Whether the neighbour is currently unseen (and since when).
    lost_since: Option<f64>,
    /// Why it was lost, as the event said.
    lost_cause: String,
    dropped: bool,
}

/// The target point of one follower as the controller holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Target {
    /// Features m of (7), px.
    pub m: Vector3<f64>,
    /// V_o: its velocity in the left camera frame, m/s.
    pub velocity: Vector3<f64>,
}

/// One follower's tracks, target point and sight record.
pub(super) struct Tracker {
    tracks: Vec<Track>,
    target: Option<Target>,
    /// Since when the follower has had no target point (None: it has one,
    /// or no frame has arrived yet).
    blind_since: Option<f64>,
    /// Closed intervals of lost neighbours and of no target at all.
    losses: Vec<LossInterval>,
    blind: Vec<Interval>,
    /// Neighbour observations missing at camera frames (not in view,
    /// behind the camera, or in a dropped frame).
    pub lost: usize,
    /// Camera frames of this follower lost to `drop_prob`.
    pub dropped_frames: usize,
    /// The tracks as a control law sees them, refreshed at every frame.
    views: Vec<NeighbourView>,
}

impl Tracker {
    /// A track for each of follower `i`'s neighbours in `graph`, none seen,
    /// each estimated by an estimator of `estimator`'s making (given the
    /// neighbour's robot index).
    pub fn new(graph: &Graph, i: usize, estimator: &mut dyn FnMut(usize) -> Box<dyn Estimator>) -> Self {
        let mut tracker = Self {
            tracks: graph
                .neighbours(i)
                .map(|(robot, weight)| Track {
                    robot,
                    weight,
                    last: None,
                    estimator: estimator(robot),
                    estimate: None,
                    true_point: None,
                    lost_since: None,
                    lost_cause: String::new(),
                    dropped: false,
                })
                .collect(),
            target: None,
            blind_since: None,
            losses: Vec::new(),
            blind: Vec::new(),
            lost: 0,
            dropped_frames: 0,
            views: Vec::new(),
        };
        tracker.refresh_views();
        tracker
    }

    /// Whether the tracks' estimators are handed the truth.
    pub fn needs_truth(&self) -> bool {
        self.tracks.iter().any(|t| t.estimator.needs_truth())
    }

    /// The estimators' names (the first track's: one kind per follower
    /// unless a caller mixed them).
    pub fn estimator_name(&self) -> Option<&str> {
        self.tracks.first().map(|t| t.estimator.name())
    }

    /// Each neighbour's robot index and its estimate at the latest frame.
    pub fn estimates(&self) -> impl Iterator<Item = (usize, Option<&Estimate>)> {
        self.tracks.iter().map(|t| (t.robot, t.estimate.as_ref()))
    }

    /// The views from the tracks, in the buffer they were in (a frame
    /// allocates nothing).
    fn refresh_views(&mut self) {
        self.views.clear();
        self.views.extend(self.tracks.iter().map(|t| NeighbourView {
            robot: t.robot,
            weight: t.weight,
            observation: t.last,
            lost: t.lost_since.is_some(),
        }));
    }

    /// The neighbours' latest measurements and weights, as a law sees them.
    pub fn views(&self) -> &[NeighbourView] {
        &self.views
    }

    pub fn target(&self) -> Option<Target> {
        self.target
    }

    /// The target point, for prediction between frames.
    pub fn target_mut(&mut self) -> Option<&mut Target> {
        self.target.as_mut()
    }

    /// A frame of this follower was lost: every neighbour goes unmeasured
    /// and the tracks stay as they were.
    pub fn frame_dropped(&mut self) {
        self.dropped_frames += 1;
        self.lost += self.tracks.len();
    }

    /// One frame's measurements of follower `i` (`seen`, in the graph's
    /// order; taken at `taken` from the left camera at `pose`), applied at
    /// time `t`, when the left camera is at `pose_now`: the tracks, their
    /// estimates now, then the target point. `truth`, where given, is each
    /// neighbour's true state when the frame was taken (for `feedback =
    /// "true"` and the estimators that are handed it). What happened goes
    /// to `events`.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        sc: &Scenario,
        i: usize,
        t: f64,
        taken: f64,
        seen: &[NeighbourMeasurement],
        truth: Option<&[TrueNeighbour]>,
        pose: &CameraPose,
        pose_now: &CameraPose,
        events: &mut Vec<Event>,
    ) {
        let id = &sc.followers()[i].id;
        self.update_tracks(sc, id, t, taken, seen, truth, pose, events);
        for track in &mut self.tracks {
            track.estimate = track.estimator.estimate(t, pose_now);
        }
        self.update_target(sc, id, t, events);
        self.refresh_views();
    }

    /// `t` is now (when events happen), `taken` the time the frame was
    /// taken (what the hold time of a lost neighbour is measured in).
    #[allow(clippy::too_many_arguments)]
    fn update_tracks(
        &mut self,
        sc: &Scenario,
        id: &str,
        t: f64,
        taken: f64,
        seen: &[NeighbourMeasurement],
        truth: Option<&[TrueNeighbour]>,
        pose: &CameraPose,
        events: &mut Vec<Event>,
    ) {
        let stereo = sc.belief().stereo;
        let pixel_sigma = sc.estimator_params().kalman.pixel_sigma_px;
        let event = |kind, detail| Event {
            t,
            follower: id.to_string(),
            kind,
            detail,
        };
        for (k, (track, nm)) in self.tracks.iter_mut().zip(seen).enumerate() {
            debug_assert_eq!(track.robot, nm.robot);
            let name = sc.robot_id(track.robot);
            let true_state = truth.map(|tr| tr[k]);
            match nm.observation {
                Ok(obs) => {
                    let fix = Fix::new(taken, obs, &stereo, pose, pixel_sigma);
                    let handed = true_state.filter(|_| track.estimator.needs_truth()).map(|tr| Truth {
                        position: tr.position,
                        velocity: tr.velocity,
                    });
                    track.estimator.measured(&fix, handed.as_ref());
                    if let Some(since) = track.lost_since.take() {
                        self.losses.push(LossInterval {
                            neighbour: name.to_string(),
                            from_s: since,
                            to_s: Some(taken),
                            duration_s: taken - since,
                            cause: std::mem::take(&mut track.lost_cause),
                        });
                        events.push(event(EventKind::NeighbourRecovered, format!("{name} seen again")));
                    }
                    track.dropped = false;
                    track.last = Some(obs);
                    track.true_point = true_state.map(|tr| tr.point);
                }
                Err(why) => {
                    self.lost += 1;
                    track.estimator.missed(taken);
                    if track.lost_since.is_none() {
                        track.lost_since = Some(taken);
                        track.lost_cause = match nm.ground_truth {
                            Some(LossCause::Occluded { by }) => {
                                format!("{why} (ground truth: occluded by {})", sc.robot_id(by))
                            }
                            Some(cause) => format!("{why} (ground truth: {cause})"),
                            None => why.to_string(),
                        };
                        events.push(event(EventKind::NeighbourLost, format!("{name} {}", track.lost_cause)));
                    }
                    let since = track.lost_since.expect("set above");
                    // The estimator says when its estimate is too uncertain
                    // to steer by; one that does not, after `lost_hold_s`.
                    let expired = track
                        .estimator
                        .expired(since, taken)
                        .unwrap_or(taken - since > sc.lost_hold_s());
                    if !track.dropped && expired {
                        track.dropped = true;
                        events.push(event(
                            EventKind::NeighbourDropped,
                            format!("{name} lost for {:.3} s, dropped from the target point", taken - since),
                        ));
                    }
                }
            }
        }
    }

    /// (6)–(7): the target point from the current estimates (triangulated
    /// with the controller's f̂ and B̂); with `feedback = "true"`, the same
    /// neighbours' true points through the true rig.
    fn update_target(&mut self, sc: &Scenario, id: &str, t: f64, events: &mut Vec<Event>) {
        let stereo = sc.belief().stereo;
        let usable = || {
            self.tracks
                .iter()
                .filter(|tr| !tr.dropped)
                .filter_map(|tr| tr.estimate.as_ref().map(|e| (tr, e)))
        };
        let m = match sc.feedback() {
            Feedback::Measured => stereo::target_point(usable().map(|(tr, e)| (tr.weight, e.point)))
                .map(|c| features_of_point(&stereo, &c)),
            Feedback::True => stereo::target_point(usable().map(|(tr, _)| {
                (
                    tr.weight,
                    tr.true_point
                        .expect("the loop hands the truth over with feedback = \"true\""),
                )
            }))
            .map(|c| features_of_point(&sc.stereo(), &c)),
        };
        let velocity = stereo::target_point(usable().map(|(tr, e)| (tr.weight, e.velocity)));
        self.target = match (m, velocity) {
            (Some(m), Some(velocity)) => Some(Target { m, velocity }),
            _ => None,
        };
        match (self.target.is_some(), self.blind_since) {
            (false, None) => {
                self.blind_since = Some(t);
                events.push(Event {
                    t,
                    follower: id.to_string(),
                    kind: EventKind::NoTarget,
                    detail: "no neighbour in view: holding the joint position".into(),
                });
            }
            (true, Some(since)) => {
                self.blind_since = None;
                self.blind.push(Interval {
                    from_s: since,
                    to_s: Some(t),
                    duration_s: t - since,
                });
                events.push(Event {
                    t,
                    follower: id.to_string(),
                    kind: EventKind::TargetRegained,
                    detail: format!("a target point again after {:.3} s without one", t - since),
                });
            }
            _ => {}
        }
    }

    /// Every loss, those still open at `t_end` included, in order of when
    /// each began.
    pub fn losses(&self, sc: &Scenario, t_end: f64) -> Vec<LossInterval> {
        let open = self.tracks.iter().filter_map(|tr| {
            tr.lost_since.map(|since| LossInterval {
                neighbour: sc.robot_id(tr.robot).to_string(),
                from_s: since,
                to_s: None,
                duration_s: t_end - since,
                cause: tr.lost_cause.clone(),
            })
        });
        let mut losses: Vec<LossInterval> = self.losses.iter().cloned().chain(open).collect();
        losses.sort_by(|a, b| a.from_s.total_cmp(&b.from_s));
        losses
    }

    /// Every stretch without a target point, one still open at `t_end`
    /// included.
    pub fn blind(&self, t_end: f64) -> Vec<Interval> {
        self.blind
            .iter()
            .cloned()
            .chain(self.blind_since.map(|since| Interval {
                from_s: since,
                to_s: None,
                duration_s: t_end - since,
            }))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::stereo::triangulate;
    use crate::vision::camera::{NotSeen, project_stereo};

    /// The paper at t = 0, and F2's (follower 1's) measurements of its
    /// neighbours F1, F3, L2 exactly, with `missing` not seen.
    fn frame(sc: &Scenario, missing: Option<usize>) -> (Vec<NeighbourMeasurement>, CameraPose) {
        let world = crate::sim::world_at(sc, 0.0).unwrap();
        let pose = world.cameras[1];
        let seen = sc
            .graph()
            .neighbours(1)
            .map(|(j, _)| NeighbourMeasurement {
                robot: j,
                observation: if Some(j) == missing {
                    Err(NotSeen::NotFound { right: false })
                } else {
                    project_stereo(sc.intrinsics(), &sc.stereo(), &pose, &world.robots[j].marker)
                },
                ground_truth: (Some(j) == missing).then_some(LossCause::Occluded { by: 3 }),
            })
            .collect();
        (seen, pose)
    }

    #[test]
    fn the_target_point_is_the_weighted_average_of_the_triangulated_neighbours() {
        let sc = Scenario::paper();
        let mut tracker = Tracker::new(sc.graph(), 1, &mut |_| {
            crate::estimate::build(crate::estimate::EstimatorKind::Window, sc.estimator_params())
        });
        let (seen, pose) = frame(&sc, None);
        let mut events = Vec::new();
        tracker.update(&sc, 1, 0.0, 0.0, &seen, None, &pose, &pose, &mut events);
        let stereo = sc.stereo();
        let points: Vec<Vector3<f64>> = seen
            .iter()
            .map(|nm| triangulate(&stereo, &nm.observation.unwrap().features()))
            .collect();
        let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
        let m = tracker.target().expect("a target").m;
        assert!((m - features_of_point(&stereo, &mean)).norm() < 1e-9);
        assert!(events.is_empty(), "{events:?}");
    }

    #[test]
    fn a_lost_neighbour_is_held_then_dropped_then_taken_back_with_its_interval() {
        let sc = Scenario::paper();
        let mut tracker = Tracker::new(sc.graph(), 1, &mut |_| {
            crate::estimate::build(crate::estimate::EstimatorKind::Window, sc.estimator_params())
        });
        let (seen, pose) = frame(&sc, None);
        let (without_f1, _) = frame(&sc, Some(0));
        let mut events = Vec::new();
        tracker.update(&sc, 1, 0.0, 0.0, &seen, None, &pose, &pose, &mut events);
        let hold = sc.lost_hold_s();
        let mut t = 0.0;
        while t <= hold + 0.05 {
            t += 0.01;
            tracker.update(&sc, 1, t, t, &without_f1, None, &pose, &pose, &mut events);
        }
        tracker.update(&sc, 1, t + 0.01, t + 0.01, &seen, None, &pose, &pose, &mut events);
        let kinds: Vec<EventKind> = events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [
                EventKind::NeighbourLost,
                EventKind::NeighbourDropped,
                EventKind::NeighbourRecovered
            ]
        );
        assert!(
            events[0].detail.contains("ground truth: occluded by F4"),
            "{}",
            events[0].detail
        );
        let losses = tracker.losses(&sc, 10.0);
        assert_eq!(losses.len(), 1);
        assert_eq!(losses[0].neighbour, "F1");
        assert_eq!(losses[0].from_s, 0.01);
        assert_eq!(losses[0].to_s, Some(t + 0.01));
        assert_eq!(tracker.lost, (t / 0.01).round() as usize);
        assert!(tracker.blind(10.0).is_empty());
    }

    #[test]
    fn a_follower_that_sees_no_one_is_blind_until_it_sees_again() {
        let sc = Scenario::paper();
        let mut tracker = Tracker::new(sc.graph(), 1, &mut |_| {
            crate::estimate::build(crate::estimate::EstimatorKind::Window, sc.estimator_params())
        });
        let (seen, pose) = frame(&sc, None);
        let nothing: Vec<NeighbourMeasurement> = seen
            .iter()
            .map(|nm| NeighbourMeasurement {
                observation: Err(NotSeen::OutOfView),
                ..*nm
            })
            .collect();
        let mut events = Vec::new();
        tracker.update(&sc, 1, 0.0, 0.0, &nothing, None, &pose, &pose, &mut events);
        assert!(tracker.target().is_none());
        assert_eq!(tracker.blind(1.0).len(), 1);
        assert_eq!(tracker.blind(1.0)[0].to_s, None);
        tracker.update(&sc, 1, 0.5, 0.5, &seen, None, &pose, &pose, &mut events);
        assert!(tracker.target().is_some());
        let blind = tracker.blind(1.0);
        assert_eq!(
            (blind[0].from_s, blind[0].to_s, blind[0].duration_s),
            (0.0, Some(0.5), 0.5)
        );
        assert!(events.iter().any(|e| e.kind == EventKind::NoTarget));
        assert!(events.iter().any(|e| e.kind == EventKind::TargetRegained));
    }

    #[test]
    fn a_dropped_frame_counts_every_neighbour_as_unmeasured() {
        let sc = Scenario::paper();
        let mut tracker = Tracker::new(sc.graph(), 1, &mut |_| {
            crate::estimate::build(crate::estimate::EstimatorKind::Window, sc.estimator_params())
        });
        tracker.frame_dropped();
        assert_eq!((tracker.dropped_frames, tracker.lost), (1, 3));
    }
}
