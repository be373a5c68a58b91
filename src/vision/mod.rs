//! Vision on the CPU: the camera model and projection. Feature extraction,
//! stereo matching and noise models on image buffers join here as the
//! rendered measurement lands; this module never touches files or the GPU.

pub mod camera;
pub mod extract;
pub mod noise;
pub mod stereo_match;
