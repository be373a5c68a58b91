//! One follower's steady-state statistics: the true containment error,
//! time in the hull and image errors over the scenario's window (`[metrics]
//! window`), and when the true image error settled.
//!
//! They are taken at the camera frames, the instants of the time series:
//! a window's figures are those of the rows of timeseries.csv with
//! t0 ≤ t ≤ t1, so anyone can recompute them from the file (numpy's
//! `np.percentile(x, 95)` is the 95th percentile here). The containment
//! error and the image error they are taken of are the ground truth's
//! (the tip against −(L1⁻¹L2 ⊗ I) x_L; m_d − m through the follower's
//! true cameras from the true markers), not what the follower measured:
//! under pixel noise the measured image error describes the sensor, and
//! is kept apart as `measured_image_error_rms_px`.

/// ‖e‖ below which the image error counts as settled, px (the paper's
/// "within 10 seconds" claim is about this).
pub const SETTLED_PX: f64 = 1.0;

/// What one camera frame contributes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FrameRecord {
    /// Simulated time, s.
    pub t: f64,
    /// ‖tip − containment target‖, m.
    pub containment_error: f64,
    /// Whether the tip is inside the leaders' hull.
    pub inside_hull: bool,
    /// ‖e‖ from the true markers through the true cameras, px (NaN where
    /// the target point has no image: then the window's RMS has none, and
    /// the frame is not settled).
    pub true_image_error: f64,
    /// ‖e‖ as the follower had it, px, when it had a target point.
    pub measured_image_error: Option<f64>,
}

/// Frames this close to a window's edge count as on it (frame times are
/// sums of control periods), s.
const EDGE_S: f64 = 1e-9;

/// The running statistics of one follower.
#[derive(Debug, Clone)]
pub(super) struct SteadyStats {
    window: [f64; 2],
    /// The containment errors of the frames in the window, m (for the
    /// percentile).
    containment: Vec<f64>,
    inside: usize,
    sum_true_e2: f64,
    sum_measured_e2: f64,
    measured_frames: usize,
    /// Since when the true ‖e‖ has been below [`SETTLED_PX`] (`None`:
    /// it is not now).
    settled_since: Option<f64>,
}

/// A follower's steady-state figures (the `steady_*` keys of its entry in
/// summary.json); `None` throughout where the window holds no time of the
/// run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SteadyState {
    /// RMS of the true containment error over the window, m.
    #[serde(rename = "steady_containment_rms_m")]
    pub containment_rms_m: Option<f64>,
    /// Its 95th percentile (linear between order statistics, as numpy), m.
    #[serde(rename = "steady_containment_p95_m")]
    pub containment_p95_m: Option<f64>,
    /// Its largest value, m.
    #[serde(rename = "steady_containment_max_m")]
    pub containment_max_m: Option<f64>,
    /// The fraction of the window's frames with the tip inside the hull.
    #[serde(rename = "steady_time_in_hull")]
    pub time_in_hull: Option<f64>,
    /// RMS of the true image error ‖e‖ over the window, px.
    #[serde(rename = "steady_image_error_rms_px")]
    pub image_error_rms_px: Option<f64>,
    /// RMS of the measured ‖e‖ over the window's frames in which the
    /// follower had a target point, px.
    #[serde(rename = "steady_measured_image_error_rms_px")]
    pub measured_image_error_rms_px: Option<f64>,
}

/// The q-th percentile (0 ≤ q ≤ 100) of `sorted`, linear between order
/// statistics (numpy's default): position q/100 · (n − 1).
pub fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let pos = q / 100.0 * (n - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo]))
}

impl SteadyStats {
    /// Statistics over `window` = [t0, t1], s.
    pub fn new(window: [f64; 2]) -> Self {
        Self {
            window,
            containment: Vec::new(),
            inside: 0,
            sum_true_e2: 0.0,
            sum_measured_e2: 0.0,
            measured_frames: 0,
            settled_since: None,
        }
    }

    /// Adds a camera frame (frames in time order).
    pub fn record(&mut self, r: &FrameRecord) {
        if r.true_image_error < SETTLED_PX {
            self.settled_since.get_or_insert(r.t);
        } else {
            self.settled_since = None;
        }
        let [t0, t1] = self.window;
        if r.t < t0 - EDGE_S || r.t > t1 + EDGE_S {
            return;
        }
        self.containment.push(r.containment_error);
        self.inside += usize::from(r.inside_hull);
        self.sum_true_e2 += r.true_image_error * r.true_image_error;
        if let Some(e) = r.measured_image_error {
            self.sum_measured_e2 += e * e;
            self.measured_frames += 1;
        }
    }

    /// The window as far as a run that ended at `t_end` reached: [t0,
    /// min(t1, t_end)].
    pub fn window_reached(&self, t_end: f64) -> [f64; 2] {
        [self.window[0], self.window[1].min(t_end)]
    }

    /// The figures of a run that ended at `t_end`: none where the window
    /// it reached has no length (a 20 s run judged from 20 s on).
    pub fn result(&self, t_end: f64) -> SteadyState {
        let [t0, t1] = self.window_reached(t_end);
        let n = self.containment.len();
        if t1 <= t0 || n == 0 {
            return SteadyState::default();
        }
        let mut sorted = self.containment.clone();
        sorted.sort_by(f64::total_cmp);
        let rms = |sum2: f64, n: usize| (sum2 / n as f64).sqrt();
        SteadyState {
            containment_rms_m: Some(rms(sorted.iter().map(|c| c * c).sum(), n)),
            containment_p95_m: percentile(&sorted, 95.0),
            containment_max_m: sorted.last().copied(),
            time_in_hull: Some(self.inside as f64 / n as f64),
            image_error_rms_px: Some(rms(self.sum_true_e2, n)).filter(|e| e.is_finite()),
            measured_image_error_rms_px: (self.measured_frames > 0)
                .then(|| rms(self.sum_measured_e2, self.measured_frames)),
        }
    }

    /// The time after which the true ‖e‖ stays below [`SETTLED_PX`] to the
    /// end: the first frame of the last settled stretch (`None` if it is
    /// not settled at the end).
    pub fn settling_time_s(&self) -> Option<f64> {
        self.settled_since
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64, c: f64, inside: bool, e: f64, measured: Option<f64>) -> FrameRecord {
        FrameRecord {
            t,
            containment_error: c,
            inside_hull: inside,
            true_image_error: e,
            measured_image_error: measured,
        }
    }

    #[test]
    fn window_metrics_are_the_hand_computed_ones_over_the_frames_on_and_inside_its_edges() {
        // Frames at 0, 0.5, …, 5 s; the window [1, 3] holds t = 1, 1.5, 2,
        // 2.5, 3 (both edges), with containment errors 1, 2, 3, 4, 10 mm.
        let mut st = SteadyStats::new([1.0, 3.0]);
        let inside = [true, false, true, true, false];
        for k in 0..=10 {
            let t = 0.5 * k as f64;
            let (c, e, inside, measured) = match k {
                2..=6 => {
                    let j = k - 2;
                    let c = [1.0, 2.0, 3.0, 4.0, 10.0][j] * 1e-3;
                    (c, [3.0, 4.0, 0.0, 0.0, 0.0][j], inside[j], (j != 1).then_some(2.0))
                }
                // Outside the window: large values that must not count.
                _ => (1.0, 100.0, false, Some(100.0)),
            };
            st.record(&frame(t, c, inside, e, measured));
        }
        let r = st.result(5.0);
        let rms = ((1.0f64 + 4.0 + 9.0 + 16.0 + 100.0) / 5.0).sqrt() * 1e-3;
        assert!((r.containment_rms_m.unwrap() - rms).abs() < 1e-15);
        // Position 0.95 · 4 = 3.8 between the sorted 4 and 10 mm.
        assert!((r.containment_p95_m.unwrap() - (4.0 + 0.8 * 6.0) * 1e-3).abs() < 1e-15);
        assert_eq!(r.containment_max_m, Some(10e-3));
        assert_eq!(r.time_in_hull, Some(3.0 / 5.0));
        assert!((r.image_error_rms_px.unwrap() - (25.0f64 / 5.0).sqrt()).abs() < 1e-15);
        // Four frames with a target, all 2 px.
        assert_eq!(r.measured_image_error_rms_px, Some(2.0));
        assert_eq!(st.window_reached(5.0), [1.0, 3.0]);
    }

    #[test]
    fn a_window_the_run_does_not_reach_gives_no_figures_and_one_it_half_reaches_is_cut() {
        let mut st = SteadyStats::new([2.0, 10.0]);
        for k in 0..=4 {
            st.record(&frame(k as f64, 1.0, true, 0.0, None));
        }
        // A run that ended at 4 s: frames 2, 3, 4.
        let r = st.result(4.0);
        assert_eq!(st.window_reached(4.0), [2.0, 4.0]);
        assert_eq!(r.containment_rms_m, Some(1.0));
        assert_eq!(r.measured_image_error_rms_px, None);
        // Judged from the very end: no length, no figures.
        let mut end = SteadyStats::new([4.0, 4.0]);
        end.record(&frame(4.0, 1.0, true, 0.0, None));
        assert_eq!(end.result(4.0), SteadyState::default());
        assert_eq!(SteadyStats::new([20.0, 62.0]).result(20.0), SteadyState::default());
        // A frame whose target point has no image: no true image error
        // over the window, the rest as it was.
        let mut behind = SteadyStats::new([0.0, 1.0]);
        behind.record(&frame(0.0, 1.0, true, 0.5, None));
        behind.record(&frame(1.0, 1.0, true, f64::NAN, None));
        let r = behind.result(1.0);
        assert_eq!((r.image_error_rms_px, r.containment_rms_m), (None, Some(1.0)));
        assert_eq!(behind.settling_time_s(), None);
    }

    #[test]
    fn settling_is_the_first_frame_of_the_last_stretch_below_one_true_pixel() {
        let mut st = SteadyStats::new([0.0, 1.0]);
        for (k, e) in [30.0, 0.9, 1.0, 0.5, 0.2].into_iter().enumerate() {
            st.record(&frame(0.1 * k as f64, 0.0, true, e, None));
        }
        assert_eq!(st.settling_time_s(), Some(0.1 * 3.0));
        st.record(&frame(0.5, 0.0, true, 1.5, None));
        assert_eq!(st.settling_time_s(), None, "not settled at the end");
        let mut always = SteadyStats::new([0.0, 1.0]);
        always.record(&frame(0.0, 0.0, true, 0.1, None));
        assert_eq!(always.settling_time_s(), Some(0.0));
    }

    #[test]
    fn percentiles_are_numpys_linear_ones() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 100.0), Some(4.0));
        assert!((percentile(&v, 95.0).unwrap() - 3.85).abs() < 1e-12);
        assert_eq!(percentile(&[7.0], 95.0), Some(7.0));
        assert_eq!(percentile(&[], 50.0), None);
    }
}
