//! Stereo matching: each follower's left and right blobs of every marker
//! it measures (its neighbours' and its own) paired into an observation
//! (x1, x2, y), the centroid jitter added. Every loss is checked against
//! the true scene (`vision::truth`) so that a user can tell an occlusion
//! from an extractor failure.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::scenario::Scenario;
use crate::sim::{MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::vision::camera::Intrinsics;
use crate::vision::extract::Blob;
use crate::vision::noise::jitter_observation;
use crate::vision::stereo_match::{MatchParams, match_pair};
use crate::vision::truth::loss_cause;
use crate::world::WorldSnapshot;

/// The matcher and the centroid jitter's random streams.
pub(super) struct StereoMatching {
    /// The matcher's tolerances.
    params: MatchParams,
    /// Centroid jitter of the neighbours' observations.
    jitter_rng: ChaCha8Rng,
    /// Centroid jitter of the own markers, a stream of its own so that the
    /// neighbours' draws do not depend on whether the own marker is seen.
    own_jitter_rng: ChaCha8Rng,
}

impl StereoMatching {
    pub(super) fn new(scenario: &Scenario) -> Self {
        let mut jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        jitter_rng.set_stream(1);
        let mut own_jitter_rng = ChaCha8Rng::seed_from_u64(scenario.seed());
        own_jitter_rng.set_stream(4);
        Self {
            params: MatchParams::default(),
            jitter_rng,
            own_jitter_rng,
        }
    }

    /// The measurements of `world`'s frame from its `blobs` (per view),
    /// triangulated with the `believed` intrinsics, with the ground truth
    /// of every loss.
    pub(super) fn matched(
        &mut self,
        scenario: &Scenario,
        world: &WorldSnapshot,
        blobs: &[Vec<Blob>],
        believed: &Intrinsics,
    ) -> MeasurementSet {
        let noise = scenario.noise();
        let intr = *scenario.intrinsics();
        let stereo = scenario.belief().stereo;
        let r = scenario.marker().radius;
        let baseline = scenario.mount().baseline;
        let followers = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize, j: usize| blobs[view].iter().find(|b| b.robot == j);
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| {
                        let observation =
                            match_pair(find(2 * i, j), find(2 * i + 1, j), believed, &stereo, r, &self.params)
                                .map(|o| jitter_observation(&o, noise.centroid_sigma_px, &mut self.jitter_rng));
                        let ground_truth = observation
                            .is_err()
                            .then(|| loss_cause(&intr, baseline, r, &world.cameras[i], &world.markers(), j));
                        NeighbourMeasurement {
                            robot: j,
                            observation,
                            ground_truth,
                        }
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                let find = |view: usize| blobs[view].iter().find(|b| b.robot == i);
                let (left, right) = (find(2 * i), find(2 * i + 1));
                let observation = match_pair(left, right, believed, &stereo, r, &self.params)
                    .map(|o| jitter_observation(&o, noise.centroid_sigma_px, &mut self.own_jitter_rng))
                    .ok()?;
                Some(OwnMarker {
                    observation,
                    area_px: Some([left?.area_px, right?.area_px]),
                })
            })
            .collect();
        MeasurementSet {
            t: world.t,
            followers,
            own,
        }
    }
}
