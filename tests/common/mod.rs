//! Helpers shared by the GPU tests.

use nalgebra::Vector2;
use rand::Rng;
use stereoservo::Scenario;
use stereoservo::render::GpuContext;
use stereoservo::sim::WorldSnapshot;

/// The GPU context, or `None` with a clear message when this machine has no
/// adapter. Under `CI=true` a missing adapter fails the test instead: CI
/// machines have Mesa's llvmpipe, so its absence is a broken setup.
pub fn gpu() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("CI").as_deref() == Ok("true") => panic!("CI=true and no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("GPU TEST NOT RUN: {e}");
            None
        }
    }
}

/// The paper's robots with every follower's joints moved by up to
/// ±`spread` rad from their start and the leaders at a random time.
#[allow(dead_code)] // not every test crate that shares this module uses it
pub fn random_world(sc: &Scenario, rng: &mut impl Rng, spread: f64) -> WorldSnapshot {
    let followers: Vec<_> = sc
        .followers
        .iter()
        .map(|f| {
            (
                f.q0 + Vector2::new(rng.random_range(-spread..spread), rng.random_range(-spread..spread)),
                Vector2::zeros(),
            )
        })
        .collect();
    let t = rng.random_range(0.0..20.0);
    let leader_q: Vec<_> = sc
        .leaders
        .iter()
        .map(|l| l.trajectory.joint_angles(&sc.arm, t).unwrap())
        .collect();
    WorldSnapshot::new(sc, t, &followers, &leader_q)
}
