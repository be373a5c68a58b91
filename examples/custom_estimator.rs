//! A neighbour estimator of one's own, run on `paper` through the library.
//!
//! `cargo run --release --example custom_estimator [DURATION_S] [JITTER_PX]`
//!
//! The estimator: an α–β filter (Kalata 1984) per neighbour in the world
//! frame, the fixed-gain steady state of a constant-velocity Kalman filter.
//! Each measurement corrects the predicted position by α of the residual
//! and the velocity by β/τ of it; between measurements the state moves at
//! its velocity. It sees only what the follower measured ([`Fix`]); it
//! reports its state in the camera frame the loop asks for.

use nalgebra::Vector3;
use stereoservo::Scenario;
use stereoservo::estimate::{Estimate, Estimator, Fix, Truth};
use stereoservo::model::kinematics::CameraPose;
use stereoservo::sim::{Analytic, Discard, RunReport, Simulation};

struct AlphaBeta {
    alpha: f64,
    beta: f64,
    /// The time, position and velocity after the latest measurement.
    state: Option<(f64, Vector3<f64>, Vector3<f64>)>,
}

impl Estimator for AlphaBeta {
    fn name(&self) -> &str {
        "alpha_beta"
    }

    fn measured(&mut self, fix: &Fix, _truth: Option<&Truth>) {
        self.state = Some(match self.state {
            None => (fix.t, fix.position, Vector3::zeros()),
            Some((t0, p, v)) => {
                let tau = (fix.t - t0).max(1e-9);
                let predicted = p + v * tau;
                let residual = fix.position - predicted;
                (fix.t, predicted + self.alpha * residual, v + self.beta / tau * residual)
            }
        });
    }

    fn missed(&mut self, _t: f64) {}

    fn estimate(&mut self, t: f64, pose: &CameraPose) -> Option<Estimate> {
        let (t0, p, v) = self.state?;
        Some(Estimate::in_frame(pose, p + v * (t - t0), v, None))
    }
}

/// `paper` for `duration` s at `jitter` px with every follower's
/// neighbours estimated by α–β filters.
pub fn run(duration: f64, jitter: f64) -> stereoservo::Result<RunReport> {
    let sc = Scenario::paper()
        .with_set("duration", &duration.to_string())?
        .with_set("noise.centroid_sigma_px", &jitter.to_string())?;
    let mut sim = Simulation::new(&sc);
    for i in 0..sc.followers().len() {
        sim = sim.with_estimators(i, &mut |_neighbour| {
            Box::new(AlphaBeta {
                alpha: 0.1,
                beta: 0.005,
                state: None,
            })
        })?;
    }
    sim.run(&mut Analytic::new(sc.seed()), &mut Discard)
}

#[allow(dead_code)]
fn main() -> stereoservo::Result<()> {
    let mut args = std::env::args().skip(1);
    let duration = args.next().and_then(|d| d.parse().ok()).unwrap_or(62.0);
    let jitter = args.next().and_then(|d| d.parse().ok()).unwrap_or(1.0);
    let report = run(duration, jitter)?;
    let [t0, t1] = report.metrics_window_s;
    for f in &report.followers {
        let rms = f
            .steady
            .containment_rms_m
            .map_or("-".into(), |r| format!("{:.3} mm", r * 1e3));
        println!("{}: RMS containment error over [{t0}, {t1}] s {rms}", f.id);
    }
    Ok(())
}
