//! Pure math of the paper: kinematics, dynamics, the stereo model, the
//! interaction graph, the RBF network, the controller and the leaders.
//! Numbers in, numbers out; nalgebra only.

pub mod control;
pub mod dynamics;
pub mod encoder;
pub mod graph;
pub mod hull;
pub mod kinematics;
pub mod leaders;
pub mod rbf;
pub mod stereo;
