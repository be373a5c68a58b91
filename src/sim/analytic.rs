//! The analytic measurement: exact pinhole projection of each marker
//! centre into both cameras, with field-of-view and behind-camera checks,
//! plus optional centroid jitter (`[noise] centroid_sigma_px`). With a
//! lens or a calibration error in it (`Scenario::uses_lens_model`) the
//! centre's image goes through the true lens and back through the
//! believed one and principal point, as an exact centroid would. With a
//! rolling shutter each camera sees the marker where it was when the rows
//! holding its image were read (`vision::rolling`), the centroid the
//! rendered rows give. The own marker is projected exactly (the set-point
//! a follower is taught).

use std::collections::VecDeque;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::measurement::{Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::error::Result;
use crate::scenario::Scenario;
use crate::vision::camera::{project_stereo, project_stereo_through_lens, project_views, project_views_through_lens};
use crate::vision::noise::jitter_observation;
use crate::vision::rolling::rolling_centre;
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
        let intr = scenario.intrinsics();
        let radius = scenario.marker().radius;
        // Follower i's observation of robot j: of its centre at the frame's
        // stamp, or, with a rolling shutter, in each camera at the instant
        // the rows holding its image were read (vision::rolling).
        let project = |i: usize, j: usize| match scenario.rolling_shutter() {
            None => match &rig {
                Some(rig) => project_stereo_through_lens(rig, baseline, &world.cameras[i], &world.robots[j].marker),
                None => project_stereo(intr, &stereo, &world.cameras[i], &world.robots[j].marker),
            },
            Some(shutter) => {
                let mut x_views = [Vector3::zeros(); 2];
                for (side, x) in x_views.iter_mut().enumerate() {
                    let lens = rig.as_ref().map(|r| &r.lens[side]);
                    let moving = world.moving_marker(scenario, i, side, j);
                    *x = rolling_centre(intr, lens, shutter, &moving, radius).map_or(moving.x, |(x, _)| x);
                }
                match &rig {
                    Some(rig) => project_views_through_lens(rig, x_views),
                    None => project_views(intr, x_views),
                }
            }
        };
        let sigma = scenario.noise().centroid_sigma_px;
        let followers = (0..scenario.followers().len())
            .map(|i| {
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| NeighbourMeasurement {
                        robot: j,
                        observation: project(i, j).map(|o| jitter_observation(&o, sigma, &mut self.rng)),
                        ground_truth: None,
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                project(i, i).ok().map(|observation| OwnMarker {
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
