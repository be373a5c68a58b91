//! The analytic measurement: exact pinhole projection of each marker
//! centre into both cameras, with field-of-view and behind-camera checks,
//! plus optional centroid jitter (`[noise] centroid_sigma_px`). With a
//! lens or a calibration error in it (`Scenario::uses_lens_model`) the
//! centre's image goes through the true lens and back through the
//! believed one and principal point, as an exact centroid would. The own
//! marker is projected exactly (the set-point a follower is taught).

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::measurement::{Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::error::Result;
use crate::scenario::Scenario;
use crate::vision::camera::{project_stereo, project_stereo_through_lens};
use crate::vision::noise::jitter_observation;
use crate::world::WorldSnapshot;

/// Exact projection (see the module's doc).
pub struct Analytic {
    rng: ChaCha8Rng,
    /// Frames submitted, measured when collected.
    submitted: VecDeque<WorldSnapshot>,
}

impl Analytic {
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        Self {
            rng,
            submitted: VecDeque::new(),
        }
    }
}

impl Measurement for Analytic {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn submit(&mut self, _scenario: &Scenario, world: WorldSnapshot) -> Result<()> {
        self.submitted.push_back(world);
        Ok(())
    }

    fn in_flight(&self) -> usize {
        self.submitted.len()
    }

    fn collect(&mut self, scenario: &Scenario) -> Result<Option<Measured>> {
        let Some(world) = self.submitted.pop_front() else {
            return Ok(None);
        };
        let stereo = scenario.stereo();
        let rig = scenario.uses_lens_model().then(|| scenario.rig_calibration());
        let baseline = scenario.mount().baseline;
        let project = |cam, p| match &rig {
            Some(rig) => project_stereo_through_lens(rig, baseline, cam, p),
            None => project_stereo(scenario.intrinsics(), &stereo, cam, p),
        };
        let sigma = scenario.noise().centroid_sigma_px;
        let followers = (0..scenario.followers().len())
            .map(|i| {
                let cam = &world.cameras[i];
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| {
                        let r = &world.robots[j];
                        NeighbourMeasurement {
                            robot: j,
                            observation: project(cam, &r.marker).map(|o| jitter_observation(&o, sigma, &mut self.rng)),
                            ground_truth: None,
                        }
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                project(&world.cameras[i], &world.robots[i].marker)
                    .ok()
                    .map(|observation| OwnMarker {
                        observation,
                        area_px: None,
                    })
            })
            .collect();
        let set = MeasurementSet {
            t: world.t,
            followers,
            own,
        };
        Ok(Some(Measured { world, set }))
    }
}
