//! Vision on the CPU: the camera model and exact projection, the ground
//! truth it gives, images, feature extraction, stereo matching and the
//! sensor noise models. Numbers and buffers in, numbers out: this module
//! never touches files or the GPU.

pub mod camera;
pub mod extract;
pub mod image;
pub mod lens;
pub mod noise;
pub mod rolling;
pub mod stereo_match;
pub mod truth;
pub mod undistort;
