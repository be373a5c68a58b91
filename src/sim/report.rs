//! What a run reports: events, per-follower results, timing, and the
//! time-series samples handed to a [`SampleSink`].

use nalgebra::{Matrix6, Vector2, Vector3};

use super::measurement::{AdapterInfo, MeasurementSet};
pub use super::steady::SteadyState;
use crate::error::Result;
use crate::vision::image::Image;
use crate::world::WorldSnapshot;

/// Something a user wants to know happened, with its time.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Event {
    /// Simulated time, s.
    pub t: f64,
    /// Follower the event concerns.
    pub follower: String,
    pub kind: EventKind,
    /// Human-readable detail.
    pub detail: String,
}

/// Declares [`EventKind`] and its list of every kind together, so that
/// what summary.json counts cannot leave one out.
macro_rules! event_kinds {
    ($($(#[$doc:meta])* $kind:ident,)+) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
        #[serde(rename_all = "snake_case")]
        pub enum EventKind {
            $($(#[$doc])* $kind,)+
        }

        impl EventKind {
            /// Every kind, in the order of their declaration.
            pub const ALL: &[EventKind] = &[$(EventKind::$kind),+];
        }
    };
}

event_kinds! {
    /// A neighbour was not seen (the first frame of a loss).
    NeighbourLost,
    /// A lost neighbour was seen again.
    NeighbourRecovered,
    /// A lost neighbour was held past `lost_hold_s` and dropped from the
    /// target point (weights renormalised over the rest).
    NeighbourDropped,
    /// The follower has no neighbour left and holds its joint position.
    NoTarget,
    /// ... and has a target point again.
    TargetRegained,
    /// The damped pseudo-inverse switched on.
    DampingOn,
    /// ... and off again.
    DampingOff,
    /// ‖Ŵ‖ reached `rbf_weight_bound` for the first time: the adaptive law
    /// is projected onto the ball from then on (counted in
    /// `rbf_bounded_steps`).
    WeightBound,
    /// A camera frame of this follower was lost (`[noise] drop_prob`);
    /// the controller keeps what it had, the tracks are left as they were.
    FrameDropped,
    /// The commanded torque exceeded the actuators' limits for the first
    /// time (counted in `saturated_steps`).
    TorqueSaturated,
    /// The set-point m_d was taught from the own marker: at its first
    /// measurement, and again whenever its view changed.
    SetPointTaught,
}

impl EventKind {
    /// The name it is logged and counted under (summary.json's `events`).
    pub fn name(self) -> String {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => s,
            other => unreachable!("an event kind serializes as its name: {other:?}"),
        }
    }
}

/// Per-follower results of a run (the `followers` entries of summary.json).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FollowerReport {
    pub id: String,
    /// The control law it ran (`Controller::law`).
    pub law: String,
    /// Tip at the end of the run, m.
    pub final_position: [f64; 2],
    /// −(L1⁻¹L2 ⊗ I) x_L at the end of the run, m.
    pub containment_target: [f64; 2],
    pub final_containment_error_m: f64,
    /// Time after which the tip stays inside the leaders' hull to the end;
    /// `None` if it is outside at the end.
    pub hull_entry_time_s: Option<f64>,
    /// ‖e‖ at the final frame, px.
    pub final_image_error_px: f64,
    /// max ‖e‖ over the run, px.
    pub max_image_error_px: f64,
    /// RMS of ‖e‖ (measured) over the second half of the run's control
    /// steps, px.
    pub rms_image_error_last_half_px: f64,
    /// The true containment error, time in the hull and image errors over
    /// the scenario's window (`[metrics] window`).
    #[serde(flatten)]
    pub steady: SteadyState,
    /// σ of the target point at the final frame, px.
    pub final_sigma_px: f64,
    /// Neighbour observations missing at camera frames (not in view,
    /// behind the camera, or in a dropped frame).
    pub lost_measurements: usize,
    /// Camera frames of this follower lost to `drop_prob`.
    pub dropped_frames: usize,
    /// Control steps with the damped pseudo-inverse active.
    pub damped_steps: usize,
    /// Control steps at which the projection ‖Ŵ‖ ≤ W_max acted.
    pub rbf_bounded_steps: usize,
    /// Theorem 1 with W* = 0: ∫ξ²‖s‖²dt ≤ γ²∫‖ω‖²dt + s(0)ᵀM(q(0))s(0),
    /// ξ² = 2K_v, from the simulated ω.
    /// Theorem 1's check, for followers running the paper's law (null
    /// for the others: the inequality is about (18)).
    pub l2_gain: Option<L2GainCheck>,
    /// ‖Ŵ‖ at the end.
    pub final_rbf_weight_norm: f64,
    /// Every time a neighbour was out of sight, in order of when the loss
    /// began (those still lost at the end have no `to_s`).
    pub losses: Vec<LossInterval>,
    /// Every time the follower had no target point at all (every neighbour
    /// lost or dropped) and held its joint position.
    pub blind: Vec<Interval>,
    /// Time after which the true image error ‖e‖ (the camera frames')
    /// stays below 1 px to the end; `None` if it is not below 1 px at the
    /// end.
    pub image_settling_time_s: Option<f64>,
    /// ∫ ‖τ‖² dt, N²·m²·s.
    pub control_effort: f64,
    /// The largest |τ_j| of any control step, N·m.
    pub peak_torque_nm: f64,
    /// Σ over control steps and joints of |Δτ_j|, N·m (chattering).
    pub torque_variation_nm: f64,
    /// Control steps at which the actuators' limits cut the torque.
    pub saturated_steps: usize,
    /// m_d = (x1, y, σ) at the end, px: taught, or the model's.
    pub desired_features_px: [f64; 3],
    /// How many times m_d was taught from the own marker (0 for `model`).
    pub set_point_teachings: usize,
    /// Frames whose own-marker measurement was not taught from: the own
    /// marker showed less area than when taught (something in front of it).
    pub own_marker_hidden_frames: usize,
    /// How well it estimated its neighbours (where the scenario names an
    /// estimator).
    #[serde(flatten)]
    pub estimation: Option<EstimationReport>,
    /// The closest this follower's marker came to any other robot's.
    pub min_distance: Option<ClosestApproach>,
    /// For each other follower whose path this follower's crossed (in the
    /// plane, at any times), the first such point.
    pub path_crossings: Vec<PathCrossing>,
}

/// A follower's estimates of its neighbours against their truth, over
/// every camera frame at which it had an estimate (summary.json's
/// `estimator`, `velocity_error_rms_mps`, `nees_in_bounds`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EstimationReport {
    /// The estimator's name.
    pub estimator: String,
    /// RMS of ‖v̂ − v‖ over neighbours and frames, m/s.
    pub velocity_error_rms_mps: Option<f64>,
    /// The fraction of (neighbour, frame) estimates whose NEES, eᵀ P⁻¹ e for
    /// e = (p̂ − p, v̂ − v), lies inside its two-sided 95 % χ²₆ bounds
    /// (null for an estimator that keeps no covariance).
    pub nees_in_bounds: Option<f64>,
}

/// One neighbour's estimate at a camera frame beside its truth, world
/// frame (NaN where there is no estimate).
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateSample {
    /// The neighbour's robot index.
    pub neighbour: usize,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub covariance: Option<Matrix6<f64>>,
    pub true_position: Vector3<f64>,
    pub true_velocity: Vector3<f64>,
}

/// A follower's closest approach to another robot.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClosestApproach {
    pub robot: String,
    /// Between the marker centres, m.
    pub distance_m: f64,
    pub t_s: f64,
}

/// The closest approach of any two robots.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairApproach {
    pub robots: [String; 2],
    pub distance_m: f64,
    pub t_s: f64,
}

/// The first point where two followers' paths crossed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PathCrossing {
    /// The other follower.
    pub with: String,
    /// Where, m.
    pub at: [f64; 2],
    /// When this follower passed there, and when the other did, s.
    pub t_s: f64,
    pub other_t_s: f64,
}

/// A stretch of simulated time.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Interval {
    pub from_s: f64,
    /// `None`: still going on when the run ended.
    pub to_s: Option<f64>,
    pub duration_s: f64,
}

/// A neighbour out of sight: from the first frame it was missing to the
/// frame it was seen again.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LossInterval {
    pub neighbour: String,
    pub from_s: f64,
    /// `None`: still lost when the run ended.
    pub to_s: Option<f64>,
    pub duration_s: f64,
    /// Why, as the measurement saw it (and the ground truth, if rendered).
    pub cause: String,
}

/// A run's report, and what stopped it early, if anything.
#[derive(Debug)]
pub struct Ended {
    pub report: RunReport,
    pub failure: Option<crate::Error>,
}

/// Both sides of the L2-gain inequality of Theorem 1, the Lyapunov balance
/// behind it, and whether the run is the loop the theorem is about.
///
/// The inequality follows from the balance (22), V(T) − V(0) = ∫V̇ dt,
/// for the loop the proof assumes: an exact measurement at every instant,
/// q̈_r the derivative of q̇_r, the exact V_o, the torque as commanded. A
/// run that is that loop up to its time step (`ideal_case`) has a balance
/// residual that is a discretisation error (it halves with dt; test
/// `theorem_1_l2_gain_bound_holds_in_the_ideal_case`), and lhs ≤ rhs +
/// 2|δ| is Theorem 1's bound for it. In any other run (`departures` says
/// how it differs: sampled, noisy or late measurements make s jump at
/// frames, which ∫V̇ does not see) the two numbers are not the theorem's
/// bound, whatever they are.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct L2GainCheck {
    /// ∫ 2K_v ‖s‖² dt.
    pub lhs: f64,
    /// γ² ∫ ‖ω‖² dt + s(0)ᵀ M(q(0)) s(0).
    pub rhs: f64,
    /// V(T) − V(0) for V = ½ sᵀ M s + ‖Ŵ‖²/(2η) of (20) with W* = 0.
    pub lyapunov_change: f64,
    /// ∫ V̇ dt with V̇ = −(K_v + 1/(2γ²)) ‖s‖² − sᵀ ω, as (22) gives it with
    /// W* = 0 (the Ŵ terms cancel under (17)).
    pub lyapunov_rate_integral: f64,
    /// δ = `lyapunov_change` − `lyapunov_rate_integral`.
    pub balance_residual: f64,
    /// Whether the run is the loop Theorem 1 assumes, up to its time step.
    pub ideal_case: bool,
    /// How it is not (empty in the ideal case).
    pub departures: Vec<&'static str>,
    /// What the numbers mean in this run, in words.
    pub statement: &'static str,
}

impl L2GainCheck {
    /// The check from its integrals and the run's departures from the
    /// theorem's loop.
    pub fn new(
        lhs: f64,
        rhs: f64,
        lyapunov_change: f64,
        lyapunov_rate_integral: f64,
        departures: Vec<&'static str>,
    ) -> Self {
        let ideal_case = departures.is_empty();
        Self {
            lhs,
            rhs,
            lyapunov_change,
            lyapunov_rate_integral,
            balance_residual: lyapunov_change - lyapunov_rate_integral,
            ideal_case,
            departures,
            statement: if ideal_case {
                "the run is the loop Theorem 1 assumes up to its time step: balance_residual is a discretisation \
                 error, and lhs <= rhs + 2|balance_residual| is the theorem's bound"
            } else {
                "the run is not the loop Theorem 1 assumes (see departures): the Lyapunov balance (22) need not \
                 hold, and lhs and rhs are not the theorem's bound"
            },
        }
    }
}

/// Wall-clock figures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    pub wall_s: f64,
    pub control_steps: usize,
    pub camera_frames: usize,
    pub frames_rendered: usize,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
}

/// What region-of-interest tracking rendered (`[render] roi`), in views
/// (one follower's left or right image of one camera frame).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RoiCounts {
    /// Views measured whole as planned: the first frame, frames whose
    /// images an output keeps, every `roi_full_every`-th frame, and views
    /// with a marker to measure that was not found the frame before.
    pub full_views: u64,
    /// Of those, the ones rendered as windows around every marker the
    /// scene draws in the view, outside which the whole view is exactly
    /// grey (where no output keeps the images, with no image noise, no
    /// motion blur and no lens); the rest are rendered whole.
    pub full_views_as_windows: u64,
    /// Views rendered as windows only.
    pub windowed_views: u64,
    /// Views rendered again whole the same frame because their windows
    /// did not settle a marker: not found, cut by a window's edge, or seen
    /// in part (occluded, clipped by the image's edge) with its true image
    /// reaching past its window; or a full view rendered as windows whose
    /// windows cut a colour.
    pub fallback_views: u64,
    /// Of those, the ones the tracker's checks let through and the true
    /// scene caught: a marker seen whole whose true image is not inside
    /// its window; and full views rendered as windows with a colour on a
    /// window's inner edge (a marker drawn past its bound).
    pub guard_views: u64,
    /// Pixels of the windowed views' windows.
    pub windowed_pixels: u64,
}

impl RoiCounts {
    /// Share of the views rendered whole (planned or fallen back).
    pub fn full_view_fraction(&self) -> f64 {
        let views = self.full_views + self.windowed_views;
        if views == 0 {
            return 0.0;
        }
        (self.full_views + self.fallback_views) as f64 / views as f64
    }

    /// Share of the views rendered whole or as windows around every marker
    /// (planned or fallen back) that were rendered as windows.
    pub fn full_as_windows_fraction(&self) -> f64 {
        let full = self.full_views + self.fallback_views;
        if full == 0 {
            return 0.0;
        }
        self.full_views_as_windows as f64 / full as f64
    }
}

impl serde::Serialize for RoiCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("RoiCounts", 7)?;
        st.serialize_field("full_views", &self.full_views)?;
        st.serialize_field("full_views_as_windows", &self.full_views_as_windows)?;
        st.serialize_field("windowed_views", &self.windowed_views)?;
        st.serialize_field("fallback_views", &self.fallback_views)?;
        st.serialize_field("guard_views", &self.guard_views)?;
        st.serialize_field("windowed_pixels", &self.windowed_pixels)?;
        st.serialize_field("full_view_fraction", &self.full_view_fraction())?;
        st.end()
    }
}

/// Everything a run produced besides its time series.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    pub followers: Vec<FollowerReport>,
    pub events: Vec<Event>,
    pub timing: Timing,
    pub adapter: Option<AdapterInfo>,
    /// What region-of-interest tracking rendered, where it ran.
    pub roi: Option<RoiCounts>,
    pub measure: &'static str,
    /// Simulated time the run reached (the duration, unless it failed).
    pub ended_at_s: f64,
    /// The window the steady-state figures are over, as far as the run
    /// reached: [t0, min(t1, ended_at_s)], s.
    pub metrics_window_s: [f64; 2],
    /// The closest any two markers came during the run.
    pub min_marker_distance: Option<PairApproach>,
    /// Pairs of followers whose paths crossed.
    pub path_crossings: usize,
    /// The world at the end of the run.
    pub final_world: WorldSnapshot,
}

/// One row of the time series, taken at every camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample<'a> {
    pub t: f64,
    pub followers: &'a [FollowerSample],
    /// Leader tips, m.
    pub leader_tips: &'a [Vector2<f64>],
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct FollowerSample {
    pub q: Vector2<f64>,
    pub qdot: Vector2<f64>,
    pub tau: Vector2<f64>,
    pub tip: Vector2<f64>,
    /// e = m_d − m, px.
    pub e: Vector3<f64>,
    /// m of the target point, px (NaN while no target is known).
    pub m: Vector3<f64>,
    /// m_d, px.
    pub m_d: Vector3<f64>,
    pub s: Vector2<f64>,
    /// V_o: the target point's velocity in the left camera frame as the
    /// controller has it (exact or estimated), m/s; NaN without a target.
    pub v_o: Vector3<f64>,
    /// ‖tip − containment target‖, m.
    pub containment_error: f64,
    /// e = m_d − m from the true markers through the true cameras, px
    /// ([`crate::world::WorldSnapshot::true_image_error`]).
    pub true_e: Vector3<f64>,
    pub rbf_weight_norm: f64,
    /// The law's diagnostics ([`crate::control::Controller::diagnostic_names`]).
    pub diagnostics: Vec<f64>,
    /// Each neighbour's estimate beside its truth, in the graph's order
    /// (only where the scenario names an estimator; else empty).
    pub estimates: Vec<EstimateSample>,
}

/// Receives the time series as the run goes.
pub trait SampleSink {
    fn sample(&mut self, sample: &Sample) -> Result<()>;

    /// Every event, as it happens.
    fn event(&mut self, _event: &Event) -> Result<()> {
        Ok(())
    }

    /// Asked at every camera frame: `true` stops the run (Ctrl-C), which
    /// then ends with [`crate::Error::Interrupted`] after the outputs are
    /// finished.
    fn interrupted(&self) -> bool {
        false
    }

    /// Called at every camera frame with the true world, what was measured
    /// and the images the measurement looked at (empty for analytic
    /// measurement).
    fn camera_frame(
        &mut self,
        _index: usize,
        _world: &WorldSnapshot,
        _set: &MeasurementSet,
        _images: &[Image],
    ) -> Result<()> {
        Ok(())
    }
}

impl SampleSink for Vec<(f64, Vec<FollowerSample>)> {
    fn sample(&mut self, sample: &Sample) -> Result<()> {
        self.push((sample.t, sample.followers.to_vec()));
        Ok(())
    }
}
