//! The servo law's conventions, the damped pseudo-inverse, the RBF network,
//! the hull test and the analytic measurement's view checks.

use nalgebra::{DMatrix, DVector, Matrix3x2, Vector2, Vector3};
use stereoservo::Scenario;
use stereoservo::model::control::{ControllerParams, FollowerController, TargetFeedback};
use stereoservo::model::dynamics::NominalDynamics;
use stereoservo::model::hull::{convex_hull, hull_contains, signed_distance_to_hull};
use stereoservo::model::kinematics::{camera_twist_jacobian, left_camera_pose, tip};
use stereoservo::model::rbf::{RbfCentres, RbfNetwork, RbfParams};
use stereoservo::model::stereo::{
    Damping, damped_pseudo_inverse, features_of_point, image_jacobian, object_jacobian, robot_jacobian,
};
use stereoservo::sim::{self, Analytic, EventKind};
use stereoservo::vision::camera::{Intrinsics, NotSeen, project_stereo};

use crate::common::paper_with;

#[test]
fn desired_features_put_the_target_point_on_the_own_tip() {
    let sc = Scenario::paper();
    let md = sc.desired_features(&sc.stereo());
    assert!((md - Vector3::new(-120.0, 0.0, 80.0)).norm() < 1e-12);
    // The follower's own marker, seen from its own left camera, has m = m_d.
    let f = &sc.followers()[0];
    let pose = left_camera_pose(sc.arm(), sc.mount(), &f.base, &f.q0);
    let p = tip(sc.arm(), &f.base, &f.q0);
    let m = features_of_point(
        &sc.stereo(),
        &pose.to_camera(&Vector3::new(p[0], p[1], sc.marker().height)),
    );
    assert!((m - md).norm() < 1e-9, "{m:?}");
}

#[test]
fn error_is_desired_minus_measured_and_the_reference_velocity_reduces_it() {
    // e = m_d − m; on s = 0 the features move as ṁ = J q̇_r = Λ e (static
    // target), so ė = −Λ e: the error shrinks.
    let sc = Scenario::paper();
    let p = sc.stereo();
    let q = Vector2::new(1.2, 2.0);
    let md = sc.desired_features(&sc.stereo());
    // A target at σ = 96 px, 30 px off-row, at the markers' height.
    let sigma = 96.0;
    let m = Vector3::new(
        sigma * (sc.marker().height - sc.mount().height) / p.baseline,
        30.0,
        sigma,
    );
    let j = robot_jacobian(
        &image_jacobian(&p, &m),
        &camera_twist_jacobian(sc.arm(), sc.mount(), &q),
    );
    let feedback = TargetFeedback {
        m,
        robot_jacobian: j,
        object_jacobian: object_jacobian(&p, &m),
        target_velocity: Vector3::zeros(),
    };
    let mut c = FollowerController::new(ControllerParams::default(), q);
    let terms = c
        .step(&NominalDynamics, &q, &Vector2::zeros(), &md, Some(&feedback), 1e-3)
        .reference;
    assert_eq!(terms.e, md - m);
    let mdot = j * terms.qdot_r;
    assert!((mdot - ControllerParams::default().lambda * terms.e).norm() < 1e-6 * terms.e.norm());
    assert!(terms.e.dot(&(-mdot)) < 0.0);
    // s = q̇ − q̇_r.
    assert_eq!(terms.s, -terms.qdot_r);
}

#[test]
fn pseudo_inverse_is_exact_when_well_conditioned_and_damped_near_singularity() {
    let damping = Damping {
        threshold: 20.0,
        max: 20.0,
    };
    let j = Matrix3x2::new(300.0, 10.0, -50.0, 200.0, 20.0, 40.0);
    let pi = damped_pseudo_inverse(&j, &damping);
    assert!(!pi.damped());
    assert!((pi.pinv * j - nalgebra::Matrix2::identity()).abs().max() < 1e-12);
    // Rank one: undamped it would blow up; damped it stays bounded.
    let j = Matrix3x2::new(300.0, 300.0 + 1e-9, -50.0, -50.0, 20.0, 20.0);
    let pi = damped_pseudo_inverse(&j, &damping);
    assert!(pi.damped() && pi.s_min < 1e-6);
    assert!(pi.pinv.iter().all(|v| v.is_finite() && v.abs() < 1.0));
}

#[test]
fn rbf_adaptation_learns_a_constant_unknown_term() {
    // M ṡ = −k s + Ŵᵀ Ψ − ω with a constant ω: the law (17) drives Ŵᵀ Ψ → ω
    // and s → 0 (unit M, fixed input). The paper's 7 diagonal nodes: with
    // the default grid's 256, η ‖Ψ‖² makes this undamped toy loop (k = 5,
    // unit M) too stiff for forward Euler at 1 ms.
    let mut net = RbfNetwork::new(RbfParams {
        nodes: 7,
        centres: RbfCentres::Diagonal,
        ..RbfParams::default()
    });
    let input = DVector::from_vec(vec![0.1, -0.2, 0.0, 0.0]);
    let psi = net.basis(&input);
    assert_eq!(psi.len(), 7);
    assert!(psi.iter().all(|&v| v > 0.0 && v <= 1.0));
    let omega = Vector2::new(2.0, -1.0);
    let (k, dt) = (5.0, 1e-3);
    let mut s = Vector2::zeros();
    for _ in 0..20_000 {
        let sdot = -k * s + net.output(&psi) - omega;
        assert!(!net.adapt(&psi, &s, dt), "the default bound must not act here");
        s += sdot * dt;
    }
    assert!((net.output(&psi) - omega).norm() < 1e-3, "{:?}", net.output(&psi));
    assert!(s.norm() < 1e-3);
}

#[test]
fn rbf_weights_stay_inside_the_projection_bound_under_persistent_noise() {
    // A sliding variable that is pure noise (what a noisy measurement
    // feeds (17) once the loop has converged): unprojected, Ŵ random-walks
    // away like √t; projected, it never leaves the ball and the
    // projection reports that it acted.
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.5).unwrap();
    let bound = 2.0;
    let mut free = RbfNetwork::new(RbfParams {
        weight_bound: f64::INFINITY,
        ..RbfParams::default()
    });
    let mut bounded = RbfNetwork::new(RbfParams {
        weight_bound: bound,
        ..RbfParams::default()
    });
    let psi = free.basis(&DVector::from_vec(vec![0.3, -0.1, 0.0, 0.0]));
    let mut acted = 0;
    // A bias in s (a noisy measurement with a constant offset) makes the
    // drift systematic, as a miscalibrated camera would.
    for _ in 0..200_000 {
        let s = Vector2::new(0.05 + noise.sample(&mut rng), noise.sample(&mut rng));
        free.adapt(&psi, &s, 1e-3);
        acted += bounded.adapt(&psi, &s, 1e-3) as usize;
        assert!(
            bounded.weight_norm() <= bound * (1.0 + 1e-12),
            "{}",
            bounded.weight_norm()
        );
    }
    assert!(
        free.weight_norm() > 10.0 * bound,
        "unprojected ‖Ŵ‖ = {}",
        free.weight_norm()
    );
    assert!(acted > 0);
}

#[test]
fn rbf_projection_leaves_inward_updates_alone_and_sigma_modification_leaks() {
    let params = RbfParams {
        weight_bound: 1.0,
        ..RbfParams::default()
    };
    let mut net = RbfNetwork::new(params.clone());
    let psi = net.basis(&DVector::from_vec(vec![0.0; 4]));
    // Drive Ŵ onto the boundary, then reverse s: the update points inward
    // and must be applied exactly as (17).
    for _ in 0..100_000 {
        net.adapt(&psi, &Vector2::new(1.0, 0.0), 1e-3);
    }
    assert!((net.weight_norm() - 1.0).abs() < 1e-9);
    let before = net.weights().clone();
    let s = Vector2::new(-1.0, 0.0);
    assert!(!net.adapt(&psi, &s, 1e-3));
    let expected = &before - DMatrix::from_fn(psi.len(), 2, |k, g| params.eta * 1e-3 * psi[k] * s[g]);
    assert!((net.weights() - expected).norm() < 1e-12);

    // σ-modification with s = 0: Ŵ̇ = −η σ Ŵ, an exponential decay.
    let mut leaky = RbfNetwork::new(RbfParams {
        sigma: 0.01,
        ..RbfParams::default()
    });
    for _ in 0..1000 {
        leaky.adapt(&psi, &Vector2::new(0.0, 1.0), 1e-3);
    }
    let w0 = leaky.weight_norm();
    for _ in 0..1000 {
        leaky.adapt(&psi, &Vector2::zeros(), 1e-3);
    }
    let decay = (-200.0f64 * 0.01 * 1.0).exp();
    assert!(
        (leaky.weight_norm() / w0 - decay).abs() < 1e-3,
        "{} vs {decay}",
        leaky.weight_norm() / w0
    );
}

#[test]
fn rbf_centres_span_the_configured_range() {
    let p = RbfParams::default();
    let centres: Vec<f64> = (0..p.nodes).map(|k| p.centre(k)).collect();
    assert_eq!(centres, vec![-1.5, -0.5, 0.5, 1.5]);
    let seven = RbfParams { nodes: 7, ..p };
    let centres: Vec<f64> = (0..7).map(|k| seven.centre(k)).collect();
    assert_eq!(centres, vec![-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]);
}

#[test]
fn hull_contains_its_interior_and_boundary_only() {
    let pts = [
        Vector2::new(0.66, 0.38),
        Vector2::new(0.56, 0.28),
        Vector2::new(0.56, 0.48),
        Vector2::new(0.6, 0.38),
    ];
    let hull = convex_hull(&pts);
    assert_eq!(hull.len(), 3, "the interior point is not a vertex");
    assert!(hull_contains(&hull, &Vector2::new(0.6, 0.38)));
    assert!(hull_contains(&hull, &Vector2::new(0.56, 0.38)));
    assert!(!hull_contains(&hull, &Vector2::new(0.55, 0.38)));
    assert!((signed_distance_to_hull(&hull, &Vector2::new(0.50, 0.38)) + 0.06).abs() < 1e-12);
    // Degenerate hulls: a segment and a point.
    let seg = convex_hull(&[Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)]);
    assert!(hull_contains(&seg, &Vector2::new(0.5, 0.0)));
    assert!(!hull_contains(&seg, &Vector2::new(0.5, 0.1)));
}

#[test]
fn projection_refuses_points_behind_or_outside_the_image() {
    let sc = Scenario::paper();
    let f = &sc.followers()[0];
    let pose = left_camera_pose(sc.arm(), sc.mount(), &f.base, &f.q0);
    let behind = pose.origin - 0.5 * pose.cam_from_world.row(2).transpose();
    assert_eq!(
        project_stereo(sc.intrinsics(), &sc.stereo(), &pose, &behind),
        Err(NotSeen::Behind)
    );
    let aside =
        pose.origin + 0.3 * pose.cam_from_world.row(2).transpose() + 0.5 * pose.cam_from_world.row(1).transpose();
    assert_eq!(
        project_stereo(sc.intrinsics(), &sc.stereo(), &pose, &aside),
        Err(NotSeen::OutOfView)
    );
    let ahead = pose.origin + 0.3 * pose.cam_from_world.row(2).transpose();
    let obs = project_stereo(sc.intrinsics(), &sc.stereo(), &pose, &ahead).unwrap();
    assert!(obs.x1.abs() < 1e-9 && obs.y.abs() < 1e-9 && (obs.sigma() - 80.0).abs() < 1e-9);
    // Pixel extents: u ∈ [−0.5, W − 0.5].
    let i = Intrinsics::centred(640, 480, 400.0);
    assert!(i.contains(-319.999, 0.0) && !i.contains(-320.001, 0.0) && i.contains(0.0, 239.999));
}

#[test]
fn a_neighbour_out_of_view_is_a_counted_lost_measurement_never_a_nan() {
    // A 300-row image: F1's view of F2 (row offset −160 px at t = 0) is lost.
    let sc = paper_with(&[("camera.height", "300"), ("duration", "3.0")]);
    assert_eq!(*sc.intrinsics(), Intrinsics::centred(640, 300, 400.0));
    let mut series = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("the run survives");
    let f1 = &report.followers[0];
    assert!(f1.lost_measurements > 0);
    let lost: Vec<_> = report.events.iter().filter(|e| e.follower == "F1").collect();
    assert!(
        lost.iter()
            .any(|e| e.kind == EventKind::NeighbourLost && e.detail.contains("F2")),
        "{lost:?}"
    );
    for (_, samples) in &series {
        for s in samples {
            assert!(s.q.iter().chain(s.tau.iter()).chain(s.e.iter()).all(|v| v.is_finite()));
        }
    }
    assert!(f1.final_position.iter().all(|v| v.is_finite()));
}

#[test]
fn a_follower_that_sees_nobody_holds_its_joint_position() {
    // A 50×50 image with a long focal length sees almost nothing: every
    // neighbour is lost from the first frame. With the plant's 10 % gravity
    // error and the disturbance on, a velocity damper (q̇_r = 0) creeps until
    // the RBF has learnt G − Ĝ (measured: 4.8 mrad after 5 s); the position
    // hold brings the arm back (0.7 mrad).
    let sc = paper_with(&[("camera.width", "50"), ("camera.height", "50"), ("duration", "5.0")]);
    let mut series = Vec::new();
    let report = sim::run(&sc, &mut Analytic::new(0), &mut series).expect("the run survives");
    for (k, f) in report.followers.iter().enumerate() {
        assert!(f.final_image_error_px.is_nan(), "{} should have no target", f.id);
        let start = sc.followers()[k].q0;
        let end = series.last().unwrap().1[k].q;
        let worst = series
            .iter()
            .map(|(_, fs)| (fs[k].q - start).norm())
            .fold(0.0, f64::max);
        assert!(
            (end - start).norm() < 0.002,
            "{} drifted from {start:?} to {end:?}",
            f.id
        );
        assert!(worst < 0.01, "{} wandered {worst} rad from its start", f.id);
    }
}

#[test]
fn sphere_image_is_the_ellipse_the_silhouette_projects_to() {
    use rand::{Rng, SeedableRng};
    use stereoservo::vision::camera::sphere_image;
    let intr = Intrinsics::centred(640, 640, 400.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let c = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.1..1.0),
        );
        let r = rng.random_range(0.002..0.05);
        let img = sphere_image(&intr, &c, r).expect("in front");
        // Points of the silhouette: the circle where rays from the camera
        // centre touch the sphere.
        let d = c.norm();
        let axis = c / d;
        let helper = if axis[0].abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = axis.cross(&helper).normalize();
        let e2 = axis.cross(&e1);
        let (sin_a, cos_a) = (r / d, (1.0 - (r / d).powi(2)).sqrt());
        let [mu, mv] = img.major_axis;
        for k in 0..64 {
            let phi = k as f64 / 64.0 * std::f64::consts::TAU;
            let ray = cos_a * axis + sin_a * (phi.cos() * e1 + phi.sin() * e2);
            let (u, v) = (intr.cx + 400.0 * ray[0] / ray[2], intr.cy + 400.0 * ray[1] / ray[2]);
            let (du, dv) = (u - img.centre[0], v - img.centre[1]);
            let along = du * mu + dv * mv;
            let across = -du * mv + dv * mu;
            let level = (along / img.semi_major).powi(2) + (across / img.semi_minor).powi(2);
            assert!((level - 1.0).abs() < 1e-9, "silhouette point off the ellipse: {level}");
        }
        assert!(img.semi_major >= img.semi_minor - 1e-12);
    }
}
