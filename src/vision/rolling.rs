//! The rolling shutter (`[camera] line_time_s`): a CMOS sensor exposes
//! row v at t + (v − (H − 1)/2) ℓ, ℓ the line time, so the frame's time
//! stamp t is its centre row's and a moving marker is imaged where it was
//! when the rows it covers were read: sheared across the rows by its
//! motion along u, stretched or squeezed along v by its motion along v.
//!
//! Over one readout (H ℓ, ~19 ms for 640 rows at 30 µs) the marker's
//! motion relative to the camera is taken as linear, X(τ) = X + Ẋ τ in the
//! camera frame, from both robots' states at the stamp (as motion blur
//! takes them). The image of a moving sphere is then, to within the
//! change of its shape over the readout, its image at rest moved by an
//! affine map of the rows; an affine map takes centroid to centroid, so
//! the rolling-shutter image's centroid is the ellipse centre of the
//! sphere at the instant τ* at which the row holding that centre is read:
//! τ* = (v(τ*) − (H − 1)/2) ℓ ([`RollingShutter::capture_time`]). To first
//! order its shift from the stamp's image is (u̇, v̇) ℓ (v_c − (H − 1)/2).
//! The renderer draws every row at its own time (scene.wgsl's rolling
//! entry points); the analytic measurement and the ground truth take the
//! centroid at τ*. Numbers in, numbers out.

use nalgebra::Vector3;

use super::camera::{Intrinsics, sphere_image};
use super::lens::{Distortion, distort_pixel};

/// When each row of an image is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingShutter {
    /// ℓ: the time between one row's exposure and the next's, s (> 0).
    pub line_time_s: f64,
    /// The row read at the frame's time stamp, (H − 1)/2, px.
    pub centre_row: f64,
}

impl RollingShutter {
    /// The shutter of an image `height` rows high read at `line_time_s` a
    /// row; `None` for a global shutter (0).
    pub fn new(line_time_s: f64, height: u32) -> Option<Self> {
        (line_time_s > 0.0).then_some(Self {
            line_time_s,
            centre_row: 0.5 * (height as f64 - 1.0),
        })
    }

    /// When row `v` (px, fractional) is read, s from the frame's stamp.
    pub fn row_time(&self, v: f64) -> f64 {
        (v - self.centre_row) * self.line_time_s
    }

    /// The read times of the first and the last row's edges, s from the
    /// stamp: (−½ − c) ℓ and (H − ½ − c) ℓ, what the renderer holds a
    /// vertex's time to (a vertex beyond the image has no row of its own).
    pub fn readout(&self, height: u32) -> [f64; 2] {
        [self.row_time(-0.5), self.row_time(height as f64 - 0.5)]
    }

    /// The instant τ (s from the stamp) at which a moving image point is
    /// on the row being read: the fixed point τ = row_time(row(τ)), by
    /// iteration from τ = 0. It contracts by |dv/dτ| ℓ per step (an image
    /// row speed of 2000 px/s at 30 µs: 0.06), so a few steps reach
    /// rounding; a point that outruns the readout (|dv/dτ| ℓ ≥ 1) has no
    /// single such instant and gets the last iterate.
    pub fn capture_time(&self, row: impl Fn(f64) -> f64) -> f64 {
        let mut tau = 0.0;
        for _ in 0..32 {
            let next = self.row_time(row(tau));
            if !next.is_finite() {
                return tau;
            }
            let done = (next - tau).abs() <= 1e-15;
            tau = next;
            if done {
                break;
            }
        }
        tau
    }
}

/// A point moving linearly in a camera frame over a readout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingPoint {
    /// Where it is at the frame's stamp, m.
    pub x: Vector3<f64>,
    /// Its velocity, m/s.
    pub x_dot: Vector3<f64>,
}

impl MovingPoint {
    /// Where it is `tau` seconds after the stamp.
    pub fn at(&self, tau: f64) -> Vector3<f64> {
        self.x + self.x_dot * tau
    }
}

/// Where a rolling shutter sees a sphere of radius `radius` whose centre
/// moves as `centre`: the centre at the instant τ* its image's centroid
/// row is read (the ellipse centre's row, through `lens` where the camera
/// has one), with τ*. `None` where the sphere is not entirely in front of
/// the camera then.
pub fn rolling_centre(
    intr: &Intrinsics,
    lens: Option<&Distortion>,
    shutter: &RollingShutter,
    centre: &MovingPoint,
    radius: f64,
) -> Option<(Vector3<f64>, f64)> {
    let row = |tau: f64| {
        let img = sphere_image(intr, &centre.at(tau), radius).map_or([f64::NAN; 2], |i| i.centre);
        match lens {
            Some(l) => distort_pixel(intr, l, img[0], img[1])[1],
            None => img[1],
        }
    };
    let tau = shutter.capture_time(row);
    let x = centre.at(tau);
    sphere_image(intr, &x, radius).map(|_| (x, tau))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_capture_time_is_the_row_time_of_the_row_the_point_is_on_then() {
        let s = RollingShutter::new(30e-6, 640).unwrap();
        assert_eq!(s.centre_row, 319.5);
        assert!(RollingShutter::new(0.0, 640).is_none());
        // A row moving at 800 px/s from row 100.
        let row = |tau: f64| 100.0 + 800.0 * tau;
        let tau = s.capture_time(row);
        assert!((tau - s.row_time(row(tau))).abs() < 1e-15);
        // Closed form: τ = (v0 − c) ℓ / (1 − v̇ ℓ).
        let exact = (100.0 - 319.5) * 30e-6 / (1.0 - 800.0 * 30e-6);
        assert!((tau - exact).abs() < 1e-15, "{tau} vs {exact}");
    }

    #[test]
    fn a_marker_moving_across_the_rows_is_seen_shifted_by_its_image_velocity_times_its_row_time() {
        let intr = Intrinsics::centred(640, 640, 400.0);
        let s = RollingShutter::new(30e-6, 640).unwrap();
        // 0.5 m away, 0.2 m below the axis (row ≈ 480), moving at 0.3 m/s
        // along x (image u) and 0.1 m/s along y.
        let m = MovingPoint {
            x: Vector3::new(0.05, 0.2, 0.5),
            x_dot: Vector3::new(0.3, 0.1, 0.0),
        };
        let r = 0.01;
        let at_rest = sphere_image(&intr, &m.x, r).unwrap();
        let (x, tau) = rolling_centre(&intr, None, &s, &m, r).unwrap();
        let seen = sphere_image(&intr, &x, r).unwrap();
        let (u_dot, v_dot) = (400.0 * 0.3 / 0.5, 400.0 * 0.1 / 0.5);
        let first_order = s.row_time(at_rest.centre[1]);
        assert!(
            (tau - first_order).abs() < 0.05 * first_order.abs(),
            "{tau} vs {first_order}"
        );
        let du = seen.centre[0] - at_rest.centre[0];
        let dv = seen.centre[1] - at_rest.centre[1];
        assert!(
            (du - u_dot * first_order).abs() < 0.01,
            "du {du} vs {}",
            u_dot * first_order
        );
        assert!(
            (dv - v_dot * first_order).abs() < 0.01,
            "dv {dv} vs {}",
            v_dot * first_order
        );
        assert!(du.abs() > 0.1, "the shift is measurable: {du}");
    }
}
