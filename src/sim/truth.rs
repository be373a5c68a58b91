//! What exact sensors would have measured in a camera frame: the truth the
//! loop hands the controllers and estimators that are fed it (`[controller]
//! feedback = "true"`, `desired = "true"`, the `exact` estimator).

use nalgebra::Vector3;

use crate::scenario::Scenario;
use crate::world::WorldSnapshot;

/// One neighbour's true state when a frame was taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TrueNeighbour {
    /// Its marker centre in the follower's left camera frame then, m.
    pub point: Vector3<f64>,
    /// The same in the world, m, and its velocity there, m/s.
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

/// Per follower, each graph neighbour's true state (the graph's order),
/// and the exact features of its own marker.
pub(super) struct FrameTruth {
    pub neighbours: Vec<Vec<TrueNeighbour>>,
    pub own: Vec<Vector3<f64>>,
}

impl FrameTruth {
    pub fn of(sc: &Scenario, world: &WorldSnapshot) -> Self {
        let m = sc.followers().len();
        Self {
            neighbours: (0..m)
                .map(|i| {
                    sc.graph()
                        .neighbours(i)
                        .map(|(j, _)| TrueNeighbour {
                            point: world.marker_in_camera(i, j),
                            position: world.robots[j].marker,
                            velocity: world.robots[j].marker_velocity,
                        })
                        .collect()
                })
                .collect(),
            own: (0..m).map(|i| world.true_desired_features(sc, i)).collect(),
        }
    }
}
