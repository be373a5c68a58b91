//! The believed lens tabulated at every pixel centre of an image: where
//! the pixel lies in the pinhole (undistorted) image and how much of it it
//! covers there. The extractor reads these for every blob pixel, so the
//! lens is inverted once per run, not per pixel and frame.

use std::sync::Arc;

use super::camera::{Intrinsics, RigCalibration};
use super::lens::{Distortion, undistort_pixel, undistorted_area_scale};

/// Per pixel centre (u, v) of a `width` × `height` image (row-major):
/// its pinhole pixel and the area it covers in the pinhole image, px².
#[derive(Debug, Clone, PartialEq)]
pub struct UndistortMap {
    pub width: u32,
    pub height: u32,
    /// Pinhole (u, v) of each pixel centre.
    pub pinhole: Vec<[f64; 2]>,
    /// |det ∂(pinhole)/∂(image)| at each pixel centre.
    pub area: Vec<f64>,
}

impl UndistortMap {
    /// The map of `lens` with intrinsics `intr` (the believed ones). A lens
    /// that passed `check_monotonic` inverts at every pixel; `None`
    /// otherwise.
    pub fn new(intr: &Intrinsics, lens: &Distortion) -> Option<Self> {
        let (w, h) = (intr.width, intr.height);
        let mut pinhole = Vec::with_capacity(w as usize * h as usize);
        let mut area = Vec::with_capacity(pinhole.capacity());
        for v in 0..h {
            for u in 0..w {
                let (u, v) = (u as f64, v as f64);
                pinhole.push(undistort_pixel(intr, lens, u, v)?);
                area.push(undistorted_area_scale(intr, lens, u, v)?);
            }
        }
        Some(Self {
            width: w,
            height: h,
            pinhole,
            area,
        })
    }

    /// The pinhole pixel and area of image pixel (u, v).
    #[inline]
    pub fn at(&self, u: u32, v: u32) -> ([f64; 2], f64) {
        let i = v as usize * self.width as usize + u as usize;
        (self.pinhole[i], self.area[i])
    }
}

/// The believed lens of each camera of `rig` tabulated (left, right; one
/// table shared where both are the same), or `None` where the rig is a
/// pinhole with a true principal point in every belief
/// ([`RigCalibration::is_pinhole`]).
pub fn rig_maps(rig: &RigCalibration) -> Option<[Arc<UndistortMap>; 2]> {
    if rig.is_pinhole() {
        return None;
    }
    let map = |k: usize| {
        Arc::new(
            UndistortMap::new(&rig.assumed, &rig.assumed_lens[k])
                .expect("a lens that passed validation inverts over its image"),
        )
    };
    let left = map(0);
    let right = if rig.assumed_lens[1] == rig.assumed_lens[0] {
        left.clone()
    } else {
        map(1)
    };
    Some([left, right])
}
