//! The analytic measurement: exact pinhole projection of each marker
//! centre into both cameras, with field-of-view and behind-camera checks,
//! plus each view's centroid jitter (`[noise] centroid_sigma_px`, drawn as
//! the rendered measurement draws it, the area model's σ from the sphere's
//! exact image area). With a
//! lens or a calibration error in it (`Scenario::uses_lens_model`) the
//! centre's image goes through the true lens and back through the
//! believed one and principal point, as an exact centroid would. With a
//! rolling shutter each camera sees the marker where it was when the rows
//! holding its image were read (`vision::rolling`), the centroid the
//! rendered rows give. The own marker (the set-point a follower is
//! taught) is measured with the same jitter, from a stream of its own as
//! in rendered runs.

use std::collections::VecDeque;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::measurement::{Measured, Measurement, MeasurementSet, NeighbourMeasurement, OwnMarker};
use crate::error::Result;
use crate::scenario::Scenario;
use crate::vision::camera::{
    project_stereo, project_stereo_through_lens, project_views, project_views_through_lens, sphere_image,
};
use crate::vision::noise::jittered;
use crate::vision::rolling::rolling_centre;
use crate::world::WorldSnapshot;

/// Exact projection (see the module's doc).
pub struct Analytic {
    /// The neighbours' jitter.
    rng: ChaCha8Rng,
    /// The own markers' jitter (the rendered measurement's stream 4).
    own_rng: ChaCha8Rng,
    /// Frames submitted, measured when collected.
    submitted: VecDeque<WorldSnapshot>,
}

impl Analytic {
    pub fn new(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let mut own_rng = ChaCha8Rng::seed_from_u64(seed);
        own_rng.set_stream(4);
        Self {
            rng,
            own_rng,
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
        let jitter = scenario.centroid_jitter();
        // The views' image areas of robot j's marker in follower i's
        // cameras, which the area model sizes σ by.
        let areas = |i: usize, j: usize| {
            if jitter.reference_area_px.is_none() {
                return [0.0; 2];
            }
            [0, 1].map(|side| {
                sphere_image(intr, &world.marker_in_view(scenario, i, side, j), radius).map_or(0.0, |s| s.area())
            })
        };
        let measure = |i: usize, j: usize, rng: &mut ChaCha8Rng| {
            project(i, j).map(|o| {
                if jitter.is_on() {
                    jittered(&o, &jitter.draw(areas(i, j), rng))
                } else {
                    o
                }
            })
        };
        let followers = (0..scenario.followers().len())
            .map(|i| {
                scenario
                    .graph()
                    .neighbours(i)
                    .map(|(j, _)| NeighbourMeasurement {
                        robot: j,
                        observation: measure(i, j, &mut self.rng),
                        ground_truth: None,
                    })
                    .collect()
            })
            .collect();
        let own = (0..scenario.followers().len())
            .map(|i| {
                measure(i, i, &mut self.own_rng).ok().map(|observation| OwnMarker {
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
