//! Finite-difference checks of the differential models: the camera-origin
//! Jacobian, the camera twist of (8), the image and object Jacobians of (5)
//! and the robot Jacobian of (10).

use nalgebra::{Rotation3, Vector2, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereoservo::model::kinematics::{
    ArmGeometry, CameraPose, StereoMount, cam_from_world_rotation, camera_origin_jacobian, camera_twist_jacobian,
    left_camera_pose, tip, tip_jacobian,
};
use stereoservo::model::stereo::{
    StereoParams, features_of_point, image_jacobian, object_jacobian, observe_point, robot_jacobian, triangulate,
};

const CASES: usize = 200;

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(7)
}

fn random_q(rng: &mut impl Rng) -> Vector2<f64> {
    Vector2::new(rng.random_range(-3.1..3.1), rng.random_range(-3.1..3.1))
}

/// Relative error with a floor, so that near-zero entries do not blow up.
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).map(|v| v.abs()).fold(1e-3, f64::max);
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

#[test]
fn triangulation_inverts_projection() {
    let p = StereoParams::default();
    let mut rng = rng();
    for _ in 0..CASES {
        let x = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.1..2.0),
        );
        let obs = observe_point(&p, &x);
        assert!((obs.sigma() - p.focal_px * p.baseline / x[2]).abs() < 1e-9);
        assert!((obs.features() - features_of_point(&p, &x)).norm() < 1e-9);
        assert!((triangulate(&p, &obs.features()) - x).norm() < 1e-12);
    }
}

#[test]
fn tip_jacobian_matches_numerical_derivative() {
    let arm = ArmGeometry::default();
    let base = Vector2::new(0.1, -0.2);
    let mut rng = rng();
    let h = 1e-6;
    for _ in 0..CASES {
        let q = random_q(&mut rng);
        let j = tip_jacobian(&arm, &q);
        for k in 0..2 {
            let mut dq = Vector2::zeros();
            dq[k] = h;
            let num = (tip(&arm, &base, &(q + dq)) - tip(&arm, &base, &(q - dq))) / (2.0 * h);
            assert!(rel_err(num.as_slice(), j.column(k).as_slice()) < 1e-7, "q = {q:?}");
        }
    }
}

#[test]
fn camera_origin_jacobian_matches_numerical_derivative_of_the_camera_pose() {
    let arm = ArmGeometry::default();
    let mount = StereoMount::default();
    let base = Vector2::new(-0.3, 0.4);
    let mut rng = rng();
    let h = 1e-6;
    for _ in 0..CASES {
        let q = random_q(&mut rng);
        let qdot = Vector2::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
        let before = left_camera_pose(&arm, &mount, &base, &(q - h * qdot));
        let after = left_camera_pose(&arm, &mount, &base, &(q + h * qdot));
        let origin_rate = (after.origin - before.origin) / (2.0 * h);
        let analytic = camera_origin_jacobian(&arm, &mount, &q) * qdot;
        assert!(rel_err(origin_rate.as_slice(), analytic.as_slice()) < 1e-7);
        // Ṙ = −[ω_c]× R with ω_c = (q̇12, 0, 0) in the camera frame.
        let r_rate = (after.cam_from_world - before.cam_from_world) / (2.0 * h);
        let w = Vector3::new(qdot[0] + qdot[1], 0.0, 0.0);
        let expected = -w.cross_matrix() * cam_from_world_rotation(&q);
        assert!(rel_err(r_rate.as_slice(), expected.as_slice()) < 1e-7);
        // The twist Jacobian of (8) gives T = R ċ and ω_c.
        let twist = camera_twist_jacobian(&arm, &mount, &q) * qdot;
        let t_expected = cam_from_world_rotation(&q) * analytic;
        assert!(rel_err(&twist.as_slice()[..3], t_expected.as_slice()) < 1e-12);
        assert!(rel_err(&twist.as_slice()[3..], w.as_slice()) < 1e-12);
    }
}

/// A camera moved by a twist (T, ω) given in its own frame for time h.
fn move_camera(pose: &CameraPose, twist: &Vector6<f64>, h: f64) -> CameraPose {
    let t = Vector3::new(twist[0], twist[1], twist[2]);
    let w = Vector3::new(twist[3], twist[4], twist[5]);
    let world_from_cam = pose.cam_from_world.transpose();
    // ω in the world frame is Rᵀ ω_c; the camera rotates by exp([Rᵀω_c]× h).
    let rot = Rotation3::new(world_from_cam * w * h);
    CameraPose {
        origin: pose.origin + world_from_cam * t * h,
        cam_from_world: pose.cam_from_world * rot.matrix().transpose(),
    }
}

#[test]
fn image_and_object_jacobians_match_numerical_derivatives_of_the_features() {
    let p = StereoParams::default();
    let mut rng = rng();
    let h = 1e-6;
    for _ in 0..CASES {
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let pose = CameraPose {
            origin: Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ),
            cam_from_world: *Rotation3::new(axis).matrix(),
        };
        // A point in front of the camera, and its own world velocity.
        let x_cam = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.2..1.5),
        );
        let p_world = pose.cam_from_world.transpose() * x_cam + pose.origin;
        let v_world = Vector3::new(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
        );
        let twist = Vector6::from_fn(|k, _| {
            if k < 3 {
                rng.random_range(-0.5..0.5)
            } else {
                rng.random_range(-1.0..1.0)
            }
        });

        let features_at = |s: f64| {
            let cam = move_camera(&pose, &twist, s);
            features_of_point(&p, &cam.to_camera(&(p_world + v_world * s)))
        };
        let numerical = (features_at(h) - features_at(-h)) / (2.0 * h);
        let m = features_of_point(&p, &x_cam);
        let v_cam: Vector3<f64> = pose.cam_from_world * v_world;
        let analytic = image_jacobian(&p, &m) * twist + object_jacobian(&p, &m) * v_cam;
        assert!(
            rel_err(numerical.as_slice(), analytic.as_slice()) < 1e-6,
            "numerical {numerical:?} vs (5) {analytic:?}"
        );
    }
}

#[test]
fn robot_jacobian_matches_numerical_feature_rate_along_a_joint_trajectory() {
    let arm = ArmGeometry::default();
    let mount = StereoMount::default();
    let p = StereoParams::default();
    let base = Vector2::new(0.0, 0.0);
    let mut rng = rng();
    let h = 1e-6;
    let mut checked = 0;
    while checked < CASES {
        // q(t) = q0 + a sin(w t), sampled at a random time.
        let q0 = random_q(&mut rng);
        let a = Vector2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
        let w = Vector2::new(rng.random_range(0.1..3.0), rng.random_range(0.1..3.0));
        let t0: f64 = rng.random_range(0.0..5.0);
        let q_at = |t: f64| q0 + a.component_mul(&(w * t).map(f64::sin));
        let qdot = a.component_mul(&w).component_mul(&(w * t0).map(f64::cos));
        // A point moving in the world, placed in front of the camera at t0.
        let pose0 = left_camera_pose(&arm, &mount, &base, &q_at(t0));
        let x_cam = Vector3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.2..1.0),
        );
        let p0 = pose0.cam_from_world.transpose() * x_cam + pose0.origin;
        let v = Vector3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), 0.0);
        let features_at = |t: f64| {
            let pose = left_camera_pose(&arm, &mount, &base, &q_at(t));
            features_of_point(&p, &pose.to_camera(&(p0 + v * (t - t0))))
        };
        let numerical = (features_at(t0 + h) - features_at(t0 - h)) / (2.0 * h);
        let m = features_of_point(&p, &x_cam);
        let q = q_at(t0);
        let j = robot_jacobian(&image_jacobian(&p, &m), &camera_twist_jacobian(&arm, &mount, &q));
        let analytic = j * qdot + object_jacobian(&p, &m) * (pose0.cam_from_world * v);
        assert!(
            rel_err(numerical.as_slice(), analytic.as_slice()) < 1e-6,
            "numerical {numerical:?} vs (10) {analytic:?}"
        );
        checked += 1;
    }
}

#[test]
fn features_of_markers_at_one_height_stay_in_the_rank_two_subspace() {
    // x1 = σ (h − z_L)/B for every marker at height h: e = m_d − m lies in
    // the range of J_i, which is why the 3×2 pseudo-inverse suffices.
    let arm = ArmGeometry::default();
    let mount = StereoMount::default();
    let p = StereoParams::default();
    let h = 0.03;
    let mut rng = rng();
    for _ in 0..CASES {
        let q = random_q(&mut rng);
        let pose = left_camera_pose(&arm, &mount, &Vector2::zeros(), &q);
        let a = Vector3::new(q.sum().sin(), -q.sum().cos(), 0.0);
        let target = pose.origin + a * rng.random_range(0.2..1.0) + Vector3::new(0.0, 0.0, h - mount.height);
        let m = features_of_point(&p, &pose.to_camera(&target));
        assert!((m[0] - m[2] * (h - mount.height) / p.baseline).abs() < 1e-9);
        let j = robot_jacobian(&image_jacobian(&p, &m), &camera_twist_jacobian(&arm, &mount, &q));
        for col in 0..2 {
            assert!((j[(0, col)] - j[(2, col)] * (h - mount.height) / p.baseline).abs() < 1e-6 * j.norm());
        }
    }
}
