//! The math and the loop without pixels: kinematics and dynamics, the
//! Jacobians, the graph, the servo law, the analytic closed loop, the
//! sensor models and the scenario parser. No GPU is needed here.

#[path = "../common/mod.rs"]
mod common;

mod closed_loop;
mod dynamics;
mod estimators;
mod graph;
mod jacobians;
mod laws;
mod layers;
mod metrics;
mod noise_models;
mod scenario;
mod scenario_fuzz;
mod servo_law;
mod steady_state;
mod truth_reads;
