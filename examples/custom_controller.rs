//! A control law of one's own, run on `paper` through the library.
//!
//! `cargo run --release --example custom_controller [DURATION_S]`
//!
//! The law: resolved-rate control with gravity compensation. It takes the
//! servo law's reference velocity q̇_r = J⁺ (λ e − J_o V_o) of (12) and
//! tracks it with a joint-rate gain, τ = Ĝ(q) + K (q̇_r − q̇). It sees only
//! what a follower has ([`Observation`]); the ground truth never reaches it.

use nalgebra::{Matrix2x3, Vector2};
use stereoservo::Scenario;
use stereoservo::control::{Command, Controller, Observation};
use stereoservo::sim::{Analytic, Discard, RunReport, Simulation};

struct ResolvedRate {
    lambda: f64,
    gain: f64,
}

impl Controller for ResolvedRate {
    fn law(&self) -> &str {
        "resolved_rate"
    }

    fn step(&mut self, obs: &Observation) -> Command {
        let qdot_r = match obs.target {
            Some(t) => {
                let j = t.robot_jacobian;
                let pinv: Matrix2x3<f64> = (j.transpose() * j).try_inverse().unwrap_or_default() * j.transpose();
                pinv * (self.lambda * (obs.m_d - t.m) - t.object_jacobian * t.target_velocity)
            }
            // No neighbour in sight: stand still.
            None => Vector2::zeros(),
        };
        Command::torque(obs.model.gravity(&obs.q) + self.gain * (qdot_r - obs.qdot))
    }
}

/// `paper` for `duration` s with every follower on the law above.
pub fn run(duration: f64) -> stereoservo::Result<RunReport> {
    let sc = Scenario::paper().with_set("duration", &duration.to_string())?;
    let laws = (0..sc.followers().len())
        .map(|_| {
            Box::new(ResolvedRate {
                lambda: 1.0,
                gain: 60.0,
            }) as Box<dyn Controller>
        })
        .collect();
    Simulation::new(&sc)
        .with_controllers(laws)?
        .run(&mut Analytic::new(sc.seed()), &mut Discard)
}

#[allow(dead_code)]
fn main() -> stereoservo::Result<()> {
    let duration = std::env::args().nth(1).map_or(Ok(20.0), |d| d.parse()).unwrap_or(20.0);
    let report = run(duration)?;
    for f in &report.followers {
        let entry = f
            .hull_entry_time_s
            .map_or("outside the hull".into(), |t| format!("in the hull since {t:.2} s"));
        println!(
            "{}: {:.2} mm from its containment target, {entry}",
            f.id,
            f.final_containment_error_m * 1e3
        );
    }
    Ok(())
}
