//! The hot functions of one control step and one camera frame, each timed
//! alone on this machine (plain harness, no GPU):
//! `cargo bench --bench hot`.
//!
//! Per control step every follower runs the controller (11), (12), (18)
//! with the RBF (15)–(17) and an RK4 step of its plant; per camera frame
//! every view is extracted and every neighbour triangulated and matched.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use stereoservo::Scenario;
use stereoservo::model::control::{FollowerController, TargetFeedback};
use stereoservo::model::dynamics::{NominalDynamics, Plant};
use stereoservo::model::kinematics::camera_twist_jacobian;
use stereoservo::model::stereo::{image_jacobian, object_jacobian, robot_jacobian, triangulate};
use stereoservo::render::moments::{LabelMoments, blobs_from_moments};
use stereoservo::sim::{self, Analytic, Discard};

/// Runs `f` for about `budget_s` and prints ns per call.
fn time(name: &str, budget_s: f64, mut f: impl FnMut()) {
    for _ in 0..100 {
        f();
    }
    let mut calls = 0u64;
    let started = Instant::now();
    while started.elapsed().as_secs_f64() < budget_s {
        for _ in 0..100 {
            f();
        }
        calls += 100;
    }
    let ns = started.elapsed().as_secs_f64() * 1e9 / calls as f64;
    println!("{name:<52} {ns:>12.1} ns");
}

fn main() {
    let sc = Scenario::paper();
    let model = NominalDynamics;
    let plant = Plant { params: *sc.plant() };
    let stereo = sc.belief().stereo;
    let m_d = sc.desired_features(&stereo);
    let q = sc.followers()[0].q0;
    let qdot = Vector2::new(0.1, -0.2);
    let m = m_d + Vector3::new(3.0, -2.0, 1.0);
    let feedback = TargetFeedback {
        m,
        robot_jacobian: robot_jacobian(
            &image_jacobian(&stereo, &m),
            &camera_twist_jacobian(sc.arm(), sc.mount(), &q),
        ),
        object_jacobian: object_jacobian(&stereo, &m),
        target_velocity: Vector3::new(0.01, 0.0, -0.02),
    };
    let mut controller = FollowerController::new(sc.controller().clone(), q);
    println!("per follower and control step:");
    time("controller step (11), (12), (18), RBF (15)-(17)", 0.5, || {
        black_box(controller.step(&model, black_box(&q), &qdot, &m_d, Some(&feedback), sc.dt()));
    });
    time("robot Jacobian J_i of (10)", 0.5, || {
        black_box(robot_jacobian(
            &image_jacobian(&stereo, black_box(&m)),
            &camera_twist_jacobian(sc.arm(), sc.mount(), &q),
        ));
    });
    let tau = Vector2::new(1.0, -0.5);
    time("RK4 step of the true plant (1)", 0.5, || {
        black_box(plant.rk4_step(0.3, sc.dt(), black_box(&q), &qdot, &tau));
    });
    let targets = sc.graph().containment_targets(&[Vector2::new(0.6, 0.4); 3]);
    time(
        "containment targets −(L1⁻¹L2 ⊗ I) x_L (all followers)",
        0.5,
        || {
            black_box(sc.graph().containment_targets(black_box(&[Vector2::new(0.6, 0.4); 3])));
        },
    );
    black_box(targets);

    println!("per neighbour and camera frame:");
    time("triangulate (3)", 0.5, || {
        black_box(triangulate(&stereo, black_box(&m)));
    });
    let moments: Vec<LabelMoments> = (0..7)
        .map(|k| LabelMoments {
            bbox: [100 + 40 * k, 200, 110 + 40 * k, 210],
            count: 100,
            s0: 100 * 4096,
            su: 100 * 4096 * 7,
            sv: 100 * 4096 * 7,
            ring: 60,
            ring_nonzero: 0,
        })
        .collect();
    time("blobs from one view's GPU moments (7 robots)", 0.5, || {
        black_box(blobs_from_moments(black_box(&moments), 4, sc.intrinsics()));
    });

    println!("whole loop:");
    let short = sc.with_set("duration", "2.0").unwrap();
    let started = Instant::now();
    let report = sim::run(&short, &mut Analytic::new(0), &mut Discard).unwrap();
    let s = started.elapsed().as_secs_f64();
    println!(
        "{:<52} {:>12.1} ns",
        "analytic control step, all 4 followers",
        s * 1e9 / report.timing.control_steps as f64
    );
}
