//! Structural properties of the dynamics (1) and the kinematics.

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereoservo::model::dynamics::{NominalDynamics, Plant, PlantParams};
use stereoservo::model::kinematics::{
    ArmGeometry, ElbowBranch, cam_from_world_rotation, elbow, inverse_kinematics, link2_direction, tip, wrap_angle,
};

const CASES: usize = 500;

fn random_state(rng: &mut impl Rng) -> (Vector2<f64>, Vector2<f64>) {
    (
        Vector2::new(rng.random_range(-6.3..6.3), rng.random_range(-6.3..6.3)),
        Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)),
    )
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..CASES {
        let (q, _) = random_state(&mut rng);
        let m = NominalDynamics.mass_matrix(&q);
        assert_eq!(m, m.transpose());
        assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0, "M({q:?}) = {m}");
    }
}

#[test]
fn mass_matrix_rate_minus_twice_coriolis_is_skew_symmetric() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let h = 1e-6;
    for _ in 0..CASES {
        let (q, qdot) = random_state(&mut rng);
        let model = NominalDynamics;
        let numerical = (model.mass_matrix(&(q + h * qdot)) - model.mass_matrix(&(q - h * qdot))) / (2.0 * h);
        let mdot = model.mass_matrix_dot(&q, &qdot);
        assert!((numerical - mdot).abs().max() < 1e-7);
        let n = mdot - 2.0 * model.coriolis(&q, &qdot);
        assert!((n + n.transpose()).abs().max() < 1e-12, "Ṁ − 2C = {n}");
        // The scaled true plant keeps the property.
        let plant = Plant {
            params: PlantParams::default(),
        };
        let n = plant.params.inertia_scale * mdot - 2.0 * plant.coriolis(&q, &qdot);
        assert!((n + n.transpose()).abs().max() < 1e-12);
    }
}

#[test]
fn free_motion_of_the_exact_plant_conserves_energy_under_rk4() {
    // G = ∂U/∂q with U = −41.88 cos q1 − 4.58 cos q12: with no friction,
    // disturbance or torque, ½ q̇ᵀMq̇ + U is conserved; this ties M, C and
    // G together and checks the integrator.
    let plant = Plant {
        params: PlantParams::exact(),
    };
    let energy = |q: &Vector2<f64>, w: &Vector2<f64>| {
        0.5 * (w.transpose() * plant.mass_matrix(q) * w)[0] - 41.88 * q[0].cos() - 4.58 * (q[0] + q[1]).cos()
    };
    let (mut q, mut w) = (Vector2::new(2.0, -1.0), Vector2::new(0.5, -1.5));
    let e0 = energy(&q, &w);
    let dt = 1e-3;
    for k in 0..10_000 {
        (q, w) = plant.rk4_step(k as f64 * dt, dt, &q, &w, &Vector2::zeros());
    }
    let drift = (energy(&q, &w) - e0).abs() / e0.abs();
    assert!(drift < 1e-8, "relative energy drift {drift}");
}

#[test]
fn camera_rotation_is_orthonormal_with_determinant_one() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..CASES {
        let (q, _) = random_state(&mut rng);
        let r = cam_from_world_rotation(&q);
        assert!((r * r.transpose() - nalgebra::Matrix3::identity()).abs().max() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        // The optical axis (third row) is link 2's direction; x is world +z.
        let a = link2_direction(&q);
        assert!((r[(2, 0)] - a[0]).abs() < 1e-15 && (r[(2, 1)] - a[1]).abs() < 1e-15);
        assert_eq!(r.row(0).transpose(), nalgebra::Vector3::z());
    }
}

#[test]
fn angles_are_measured_from_the_downward_vertical() {
    let arm = ArmGeometry { l1: 0.5, l2: 0.25 };
    let o = Vector2::zeros();
    assert!((tip(&arm, &o, &Vector2::zeros()) - Vector2::new(0.0, -0.75)).norm() < 1e-15);
    let q = Vector2::new(std::f64::consts::FRAC_PI_2, 0.0);
    assert!((tip(&arm, &o, &q) - Vector2::new(0.75, 0.0)).norm() < 1e-15);
    // The paper's F1: q = (240°, −150°) from a base at the origin puts the
    // tip at (0.36, 0.23) with l1 = 0.46, l2 = 0.76 (docs/design.md §3).
    let f1 = tip(
        &ArmGeometry::default(),
        &o,
        &Vector2::new(240f64.to_radians(), (-150f64).to_radians()),
    );
    assert!((f1 - Vector2::new(0.36, 0.23)).norm() < 3e-3, "{f1:?}");
}

#[test]
fn inverse_kinematics_recovers_the_tip_on_the_requested_branch() {
    let arm = ArmGeometry::default();
    let base = Vector2::new(1.2, 0.1);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..CASES {
        let r = rng.random_range((arm.l1 - arm.l2).abs() + 1e-3..arm.l1 + arm.l2 - 1e-3);
        let phi: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let target = base + r * Vector2::new(phi.cos(), phi.sin());
        for branch in [ElbowBranch::Up, ElbowBranch::Down] {
            let q = inverse_kinematics(&arm, &base, &target, branch).expect("reachable");
            assert!((tip(&arm, &base, &q) - target).norm() < 1e-9);
            assert!(q[0] == wrap_angle(q[0]));
            // "Up" puts the elbow on the side of the base–tip line with larger y.
            let d = target - base;
            let e = elbow(&arm, &base, &q) - base;
            let side = (d[0] * e[1] - d[1] * e[0]) * d[0].signum();
            if d[0].abs() > 1e-6 {
                assert_eq!(side > 0.0, branch == ElbowBranch::Up, "d = {d:?}, elbow {e:?}");
            }
        }
    }
    let far = base + Vector2::new(arm.l1 + arm.l2 + 0.01, 0.0);
    assert!(inverse_kinematics(&arm, &base, &far, ElbowBranch::Up).is_err());
}
