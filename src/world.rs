//! The true state of the world at an instant, as the loop hands it to a
//! measurement and the renderer draws it: every robot's joints, marker and
//! velocity, and every follower's camera pose. Below both the loop and the
//! renderer, so that neither needs the other.

use nalgebra::{Vector2, Vector3};

use crate::model::kinematics::{self, ArmGeometry, CameraMotion, CameraPose};
use crate::model::leaders::LeaderTrajectory;
use crate::model::stereo::{features_of_point, target_point};
use crate::scenario::Scenario;
use crate::vision::rolling::MovingPoint;

/// One robot as the world has it at a camera frame (true state).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub base: Vector2<f64>,
    /// Joint angles (leaders: by inverse kinematics), rad.
    pub q: Vector2<f64>,
    /// Joint velocities, rad/s (zero for the kinematic leaders' arms).
    pub qdot: Vector2<f64>,
    /// Marker centre in the world, m.
    pub marker: Vector3<f64>,
    /// Marker velocity in the world, m/s.
    pub marker_velocity: Vector3<f64>,
    /// The largest speeds since the previous camera frame, this one's
    /// included: a follower's over the control steps, a leader's from its
    /// trajectory (a snapshot made alone: its own).
    pub peak: PeakSpeeds,
}

/// A robot's largest speeds over an interval: what bounds how far its
/// marker, and a follower's camera, moved in it (the region-of-interest
/// windows' margin).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakSpeeds {
    /// |q̇₁| and |q̇₂|, rad/s.
    pub joint: [f64; 2],
    /// |q̇₁ + q̇₂|, the turn rate of the last link and of a camera on it,
    /// rad/s.
    pub turn: f64,
    /// The marker's speed, m/s.
    pub marker: f64,
}

impl PeakSpeeds {
    /// A follower's at joint state (q, q̇).
    pub fn follower(arm: &ArmGeometry, q: &Vector2<f64>, qdot: &Vector2<f64>) -> Self {
        Self {
            joint: [qdot[0].abs(), qdot[1].abs()],
            turn: (qdot[0] + qdot[1]).abs(),
            marker: kinematics::tip_speed(arm, q, qdot),
        }
    }

    /// A leader's over [t0, t1] (its arm's joints are not simulated).
    pub fn leader(trajectory: &LeaderTrajectory, t0: f64, t1: f64) -> Self {
        Self {
            marker: trajectory.peak_tip_speed(t0, t1),
            ..Self::default()
        }
    }

    /// Each speed the larger of the two.
    pub fn max(self, other: Self) -> Self {
        Self {
            joint: [self.joint[0].max(other.joint[0]), self.joint[1].max(other.joint[1])],
            turn: self.turn.max(other.turn),
            marker: self.marker.max(other.marker),
        }
    }
}

/// The true world at a camera frame: what a measurement may look at.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSnapshot {
    /// Simulated time, s.
    pub t: f64,
    /// Every robot, followers first (the paper's numbering).
    pub robots: Vec<RobotState>,
    /// Left camera pose of each follower.
    pub cameras: Vec<CameraPose>,
    /// How each follower's camera pair moves (what a rolling shutter's
    /// rows see of it).
    pub camera_motion: Vec<CameraMotion>,
}

impl WorldSnapshot {
    /// The world with the followers at joint states (q, q̇) and the leaders
    /// on their trajectories at time `t`, their arms at `leader_q`.
    pub fn new(
        scenario: &Scenario,
        t: f64,
        followers: &[(Vector2<f64>, Vector2<f64>)],
        leader_q: &[Vector2<f64>],
    ) -> Self {
        let sc = scenario;
        let (arm, h) = (sc.arm(), sc.marker().height);
        let on_plane = |p: Vector2<f64>, z: f64| Vector3::new(p[0], p[1], z);
        let mut robots = Vec::with_capacity(sc.robot_count());
        let mut cameras = Vec::with_capacity(sc.followers().len());
        let mut camera_motion = Vec::with_capacity(sc.followers().len());
        for (f, (q, qdot)) in sc.followers().iter().zip(followers) {
            robots.push(RobotState {
                base: f.base,
                q: *q,
                qdot: *qdot,
                marker: on_plane(kinematics::tip(arm, &f.base, q), h),
                marker_velocity: on_plane(kinematics::tip_velocity(arm, q, qdot), 0.0),
                peak: PeakSpeeds::follower(arm, q, qdot),
            });
            cameras.push(kinematics::left_camera_pose(arm, sc.mount(), &f.base, q));
            camera_motion.push(kinematics::left_camera_motion(arm, sc.mount(), q, qdot));
        }
        for (l, q) in sc.leaders().iter().zip(leader_q) {
            robots.push(RobotState {
                base: l.trajectory.base,
                q: *q,
                qdot: Vector2::zeros(),
                marker: on_plane(l.trajectory.tip(t), h),
                marker_velocity: on_plane(l.trajectory.tip_velocity(t), 0.0),
                peak: PeakSpeeds::leader(&l.trajectory, t, t),
            });
        }
        Self {
            t,
            robots,
            cameras,
            camera_motion,
        }
    }

    /// The world `delta` seconds earlier, to first order for the followers
    /// (q − q̇ δ, the cameras moving with them), the leaders on their
    /// trajectories (motion blur's sub-frames).
    pub fn earlier(&self, scenario: &Scenario, delta: f64) -> WorldSnapshot {
        let m = scenario.followers().len();
        let t = self.t - delta;
        let followers: Vec<(Vector2<f64>, Vector2<f64>)> = self.robots[..m]
            .iter()
            .map(|r| (r.q - r.qdot * delta, r.qdot))
            .collect();
        let leader_q: Vec<Vector2<f64>> = scenario
            .leaders()
            .iter()
            .zip(&self.robots[m..])
            .map(|(l, r)| l.trajectory.joint_angles(scenario.arm(), t).unwrap_or(r.q))
            .collect();
        WorldSnapshot::new(scenario, t, &followers, &leader_q)
    }

    /// Every marker centre, robots in order.
    pub fn markers(&self) -> Vec<Vector3<f64>> {
        self.robots.iter().map(|r| r.marker).collect()
    }

    /// Robot `robot`'s marker centre in follower `i`'s left camera frame, m.
    pub fn marker_in_camera(&self, i: usize, robot: usize) -> Vector3<f64> {
        self.cameras[i].to_camera(&self.robots[robot].marker)
    }

    /// Robot `robot`'s marker centre in camera `side` (0 left, 1 right) of
    /// follower `i`, m.
    pub fn marker_in_view(&self, scenario: &Scenario, i: usize, side: usize, robot: usize) -> Vector3<f64> {
        self.view_pose(scenario, i, side).to_camera(&self.robots[robot].marker)
    }

    /// Camera `side` (0 left, 1 right) of follower `i`.
    fn view_pose(&self, scenario: &Scenario, i: usize, side: usize) -> CameraPose {
        self.cameras[i].stereo_pair(scenario.mount().baseline)[side]
    }

    /// Robot `robot`'s marker in camera `side` (0 left, 1 right) of
    /// follower `i`, moving relative to it (a rolling shutter's view).
    pub fn moving_marker(&self, scenario: &Scenario, i: usize, side: usize, robot: usize) -> MovingPoint {
        let left = &self.cameras[i];
        let pose = self.view_pose(scenario, i, side);
        let r = &self.robots[robot];
        MovingPoint {
            x: pose.to_camera(&r.marker),
            x_dot: pose.rotate_to_camera(&self.camera_motion[i].relative_velocity(
                &left.origin,
                &r.marker,
                &r.marker_velocity,
            )),
        }
    }

    /// The features (x1, y, σ) an exact pinhole rig with the true f and B
    /// gives of follower `i`'s own marker in its own cameras, px: the
    /// set-point with no measurement in it.
    pub fn true_desired_features(&self, scenario: &Scenario, i: usize) -> Vector3<f64> {
        features_of_point(&scenario.stereo(), &self.marker_in_camera(i, i))
    }

    /// Follower `i`'s image error e = m_d − m as exact cameras would have
    /// it, px: m_d the features of its own marker
    /// ([`WorldSnapshot::true_desired_features`]), m those of its target
    /// point (6) at every graph neighbour's true marker centre, through its
    /// true left camera and rig. Zero exactly when the tip is where the
    /// neighbours' weighted mean puts it, whatever was measured. NaN where
    /// the target point is not in front of the cameras (closer along the
    /// optical axis than `camera.near`, or behind): it has no image.
    pub fn true_image_error(&self, scenario: &Scenario, i: usize) -> Vector3<f64> {
        let target = target_point(
            scenario
                .graph()
                .neighbours(i)
                .map(|(j, w)| (w, self.marker_in_camera(i, j))),
        )
        .expect("validation gives every follower a neighbour with a positive weight");
        if target[2] <= scenario.intrinsics().near {
            return Vector3::repeat(f64::NAN);
        }
        self.true_desired_features(scenario, i) - features_of_point(&scenario.stereo(), &target)
    }
}
