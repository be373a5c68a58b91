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
//! The pure core lives in [`model`] (math) and [`vision`] (camera model,
//! sensor noise); file and GPU I/O live at the edges ([`record`]).

pub mod bench;
pub mod error;
pub mod model;
pub mod record;
pub mod render;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod vision;

pub use error::{Error, Result};
pub use scenario::Scenario;
