//! stereoservo: a stereo visual-servo simulator for multi-robot distributed
//! containment control.
//!
//! It implements the controller of "Distributed Containment Control for
//! Multi-robot System Based on Binocular Vision and RBF Neural Network"
//! (sliding mode + RBF network + L2 robust term, for 2-DOF Euler–Lagrange
//! arms with binocular eye-in-hand cameras). A [`scenario::Scenario`]
//! (validated TOML) describes the robots, the interaction graph, the
//! cameras and the gains; [`sim::Simulation`] integrates the true plants
//! with RK4 and, at the camera rate, asks a [`sim::Measurement`] what each
//! follower sees of its neighbours as stereo features (x1, x2, y). The
//! controllers act on those measurements only, never on the true state.
//!
//! Layers, each naming only those below it (docs/design.md §6):
//! [`error`]; [`model`] (the paper's math) → [`vision`] (camera model,
//! ground truth, images, extraction, noise), [`control`] (the laws behind
//! the `Controller` trait) and [`estimate`] (the neighbour estimators
//! behind the `Estimator` trait) → [`scenario`] (TOML →
//! validated configuration) → [`world`] (the true state at an instant) →
//! [`sim`] (the loop and its `Measurement` and `SampleSink` seams, the
//! analytic measurement; no GPU) → [`render`] (wgpu) → [`rendered`] (the
//! measurement through pixels) → [`record`] (files) → [`job`] (one run
//! as the command line and Python start it), [`sweep`], [`bench`] and the
//! command line.

pub mod bench;
pub mod control;
pub mod error;
pub mod estimate;
pub mod job;
pub mod model;
pub mod record;
pub mod render;
pub mod rendered;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod vision;
pub mod world;

pub use error::{Error, Result};
pub use scenario::Scenario;
