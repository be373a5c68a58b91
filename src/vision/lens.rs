//! Lens distortion: OpenCV's Brown–Conrady model (`plumb_bob`), applied in
//! normalised camera coordinates exactly as `cv::projectPoints` does, so
//! that calibrations made with OpenCV carry over unchanged.
//!
//! With (x, y) = (X/Z, Y/Z), r² = x² + y² and coefficients in OpenCV's order
//! [k1, k2, p1, p2, k3]:
//!   radial = 1 + k1 r² + k2 r⁴ + k3 r⁶,
//!   x_d = x radial + 2 p1 x y + p2 (r² + 2 x²),
//!   y_d = y radial + p1 (r² + 2 y²) + 2 p2 x y,
//! and the pixel is (cx + f x_d, cy + f y_d) (one focal length for both axes,
//! pixel centres at integer coordinates, as in `camera`).
//!
//! The model is a polynomial, so it is only a lens over the region where it
//! is one-to-one: `check_monotonic` refuses coefficients that fold the image.

use super::camera::Intrinsics;

/// Newton's stopping residual, normalised units (scaled by the point's size
/// beyond 1, where absolute 1e-14 would be below rounding).
const NEWTON_TOL: f64 = 1e-14;
/// Most Newton steps `undistort` takes; a well-posed point needs under 10.
const NEWTON_MAX_ITER: usize = 30;

/// Brown–Conrady coefficients, OpenCV's order and meaning: radial k1, k2, k3
/// and tangential (decentring) p1, p2, all dimensionless (they act on
/// normalised coordinates, not pixels).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    /// No distortion: the pinhole camera, exactly.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// From OpenCV's `distCoeffs` order [k1, k2, p1, p2, k3].
    pub fn from_array(c: [f64; 5]) -> Self {
        let [k1, k2, p1, p2, k3] = c;
        Self { k1, k2, p1, p2, k3 }
    }

    /// OpenCV's `distCoeffs` order [k1, k2, p1, p2, k3].
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Every coefficient exactly zero (the pinhole camera).
    pub fn is_none(&self) -> bool {
        self.to_array().iter().all(|&c| c == 0.0)
    }

    /// 1 + k1 r² + k2 r⁴ + k3 r⁶ at r² = `r2`.
    fn radial(&self, r2: f64) -> f64 {
        1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
    }

    /// Normalised undistorted (x, y) → distorted (x_d, y_d), OpenCV's
    /// formulas. The zero lens returns its input bit for bit (the general
    /// formula would turn −0.0 into +0.0).
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        if self.is_none() {
            return [x, y];
        }
        let r2 = x * x + y * y;
        let radial = self.radial(r2);
        [
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        ]
    }

    /// The 2×2 Jacobian d(x_d, y_d)/d(x, y) at (x, y), row-major
    /// [[∂x_d/∂x, ∂x_d/∂y], [∂y_d/∂x, ∂y_d/∂y]]. It is symmetric: the model
    /// is the gradient of a scalar potential.
    pub fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = self.radial(r2);
        // d radial / d(r²)
        let dradial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * self.k3 * r2);
        let off = 2.0 * x * y * dradial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let jxx = radial + 2.0 * x * x * dradial + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let jyy = radial + 2.0 * y * y * dradial + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        [[jxx, off], [off, jyy]]
    }

    /// Inverse of `distort`: Newton's method on the 2×2 system from the
    /// distorted point as the first guess, to |distort(result) − (xd, yd)| <
    /// 1e-14 (normalised; relative beyond 1), at most 30 steps, each halved
    /// until the residual shrinks (plain Newton can overshoot where barrel
    /// distortion flattens the map). `None` if it does not converge, which
    /// only happens outside the region where the lens is one-to-one.
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<[f64; 2]> {
        self.undistort_counted(xd, yd).map(|(p, _)| p)
    }

    /// `undistort` and the number of Newton steps it took.
    fn undistort_counted(&self, xd: f64, yd: f64) -> Option<([f64; 2], usize)> {
        if !(xd.is_finite() && yd.is_finite()) {
            return None;
        }
        if self.is_none() {
            return Some(([xd, yd], 0));
        }
        let tol = NEWTON_TOL * xd.abs().max(yd.abs()).max(1.0);
        let residual = |p: [f64; 2]| {
            let [u, v] = self.distort(p[0], p[1]);
            let e = [u - xd, v - yd];
            (e, e[0].hypot(e[1]))
        };
        let mut p = [xd, yd];
        let (mut e, mut err) = residual(p);
        for iter in 0..=NEWTON_MAX_ITER {
            if err < tol {
                return Some((p, iter));
            }
            if iter == NEWTON_MAX_ITER || !err.is_finite() {
                break;
            }
            let [[a, b], [c, d]] = self.jacobian(p[0], p[1]);
            let det = a * d - b * c;
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let step = [(d * e[0] - b * e[1]) / det, (a * e[1] - c * e[0]) / det];
            let mut t = 1.0;
            loop {
                let q = [p[0] - t * step[0], p[1] - t * step[1]];
                let (eq, errq) = residual(q);
                if errq < err {
                    (p, e, err) = (q, eq, errq);
                    break;
                }
                t *= 0.5;
                if t < 1e-10 {
                    return None;
                }
            }
        }
        None
    }

    /// The smallest undistorted radius r > 0 where the radial map
    /// g(r) = r radial(r²) stops growing, dg/dr ≤ 0, if there is one.
    /// dg/dr = P(s) = 1 + 3 k1 s + 5 k2 s² + 7 k3 s³ with s = r². P is
    /// monotone between the positive roots of P′, so its first non-positive
    /// point is found exactly (bisection in a bracketing piece), with no scan
    /// step that could jump over a narrow dip.
    fn radial_turn(&self) -> Option<f64> {
        let (a1, a2, a3) = (3.0 * self.k1, 5.0 * self.k2, 7.0 * self.k3);
        let p = |s: f64| 1.0 + s * (a1 + s * (a2 + s * a3));
        let mut breaks = quadratic_roots(3.0 * a3, 2.0 * a2, a1).map(|s| if s > 0.0 { s } else { f64::INFINITY });
        breaks.sort_by(f64::total_cmp);
        let mut lo = 0.0; // invariant: P(lo) > 0 (P(0) = 1)
        for b in breaks.into_iter().filter(|b| b.is_finite()) {
            if p(b) <= 0.0 {
                return Some(bisect(p, lo, b).sqrt());
            }
            lo = b;
        }
        // Beyond the last break P is monotone, so it turns non-positive only
        // when its leading coefficient is negative. All zero: P ≡ 1.
        let leading = [a3, a2, a1].into_iter().find(|&a| a != 0.0)?;
        if leading > 0.0 {
            return None;
        }
        let mut hi = f64::max(2.0 * lo, 1.0);
        while p(hi) > 0.0 {
            hi *= 2.0;
            if !hi.is_finite() {
                return None;
            }
        }
        Some(bisect(p, lo, hi).sqrt())
    }
}

/// The real roots of a s² + b s + c (the stable form of Numerical Recipes
/// §5.6); NaN or ±∞ stand for roots that do not exist.
fn quadratic_roots(a: f64, b: f64, c: f64) -> [f64; 2] {
    if a == 0.0 {
        return [-c / b, f64::NAN];
    }
    let q = -0.5 * (b + b.signum() * (b * b - 4.0 * a * c).sqrt());
    [q / a, c / q]
}

/// The boundary of {f > 0} in [lo, hi] given f(lo) > 0 ≥ f(hi): the
/// smallest representable hi with f(hi) ≤ 0.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    hi
}

/// Pinhole pixel (u, v) → the pixel the distorting lens puts it at.
pub fn distort_pixel(intr: &Intrinsics, d: &Distortion, u: f64, v: f64) -> [f64; 2] {
    if d.is_none() {
        return [u, v];
    }
    let f = intr.focal_px;
    let [xd, yd] = d.distort((u - intr.cx) / f, (v - intr.cy) / f);
    [intr.cx + f * xd, intr.cy + f * yd]
}

/// Distorted (image) pixel (u, v) → the pinhole pixel it shows; `None`
/// where `undistort` does not converge.
pub fn undistort_pixel(intr: &Intrinsics, d: &Distortion, u: f64, v: f64) -> Option<[f64; 2]> {
    if d.is_none() {
        return Some([u, v]);
    }
    let f = intr.focal_px;
    let [x, y] = d.undistort((u - intr.cx) / f, (v - intr.cy) / f)?;
    Some([intr.cx + f * x, intr.cy + f * y])
}

/// The box (u_min, v_min, u_max, v_max) of pinhole pixels' images through
/// `d`: of a curve's image when `points` sample the curve (the bend between
/// samples is the caller's margin to add).
pub fn distorted_box(intr: &Intrinsics, d: &Distortion, points: impl IntoIterator<Item = [f64; 2]>) -> [f64; 4] {
    points.into_iter().fold(
        [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY],
        |b, [u, v]| {
            let [du, dv] = distort_pixel(intr, d, u, v);
            [b[0].min(du), b[1].min(dv), b[2].max(du), b[3].max(dv)]
        },
    )
}

/// |det| of d(undistorted pixel)/d(distorted pixel) at a distorted pixel:
/// the area an image pixel covers in the undistorted (pinhole) image, px².
/// The focal length cancels, so it is 1/|det J| at the pre-image. `None`
/// where `undistort` fails or the map is singular.
pub fn undistorted_area_scale(intr: &Intrinsics, d: &Distortion, u: f64, v: f64) -> Option<f64> {
    let f = intr.focal_px;
    let [x, y] = d.undistort((u - intr.cx) / f, (v - intr.cy) / f)?;
    let [[a, b], [c, e]] = d.jacobian(x, y);
    let det = (a * e - b * c).abs();
    (det > 0.0 && det.is_finite()).then(|| 1.0 / det)
}

/// Why a lens is refused (see `check_monotonic`).
#[derive(Debug, Clone, PartialEq)]
pub enum LensError {
    /// A coefficient (or the focal length or principal point) is NaN or ±∞.
    NotFinite,
    /// The radial map stops growing at this undistorted normalised radius,
    /// before it reaches the image corner.
    NotMonotonic { r: f64 },
    /// The 2-D map folds (det J ≤ 0) or cannot be inverted at this image
    /// pixel.
    Folds { u: f64, v: f64 },
}

impl std::fmt::Display for LensError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LensError::NotFinite => write!(f, "a distortion coefficient or intrinsic is not finite"),
            LensError::NotMonotonic { r } => write!(
                f,
                "the distorted radius stops growing at undistorted radius {r:.2} (inside the image): \
                 the mapping is not monotonic over the image"
            ),
            LensError::Folds { u, v } => {
                write!(
                    f,
                    "the lens folds the image at pixel ({u:.1}, {v:.1}): the mapping is not one-to-one there"
                )
            }
        }
    }
}

impl std::error::Error for LensError {}

/// The lens is usable over the image:
/// - every coefficient finite (and f, cx, cy);
/// - the radial map r ↦ r (1 + k1 r² + k2 r⁴ + k3 r⁶) strictly increasing from
///   0 out to the undistorted radius whose image reaches the image corner
///   farthest from the principal point (ρ_c = that distance / f, corners at
///   u ∈ {−0.5, W − 0.5}, v ∈ {−0.5, H − 0.5}): the first turning point r₀,
///   if any, must have g(r₀) > ρ_c;
/// - with the tangential terms, over the pre-image of the image rectangle:
///   `undistort` converges and det J > 0 at a 65 × 65 grid over the
///   rectangle, at every pixel step of its border and at a grid of pixel
///   centres (step ⌈W/64⌉ × ⌈H/64⌉), and the pre-image of every cell of the
///   65 × 65 grid keeps its orientation (no sheet flipped over between
///   samples).
pub fn check_monotonic(intr: &Intrinsics, d: &Distortion) -> Result<(), LensError> {
    let (f, w, h) = (intr.focal_px, intr.width as f64, intr.height as f64);
    if !d.to_array().iter().all(|c| c.is_finite()) || ![f, intr.cx, intr.cy].iter().all(|c| c.is_finite()) {
        return Err(LensError::NotFinite);
    }
    if d.is_none() {
        return Ok(());
    }
    let corners = [[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]];
    let rho_c = corners
        .iter()
        .map(|[u, v]| (u - intr.cx).hypot(v - intr.cy))
        .fold(0.0, f64::max)
        / f;
    // g(r₀) ≤ ρ_c (or NaN, from overflow): the turn is inside the image.
    if let Some(r0) = d.radial_turn()
        && (r0 * d.radial(r0 * r0) <= rho_c || d.radial(r0 * r0).is_nan())
    {
        return Err(LensError::NotMonotonic { r: r0 });
    }
    // The pre-image of a distorted pixel, where det J must be positive.
    let pre = |u: f64, v: f64| {
        let p = d.undistort((u - intr.cx) / f, (v - intr.cy) / f);
        match p.map(|p| (p, d.jacobian(p[0], p[1]))) {
            Some((p, [[a, b], [c, e]])) if a * e - b * c > 0.0 => Ok(p),
            _ => Err(LensError::Folds { u, v }),
        }
    };
    // The 65 × 65 grid, row by row, each pre-image cell keeping its orientation.
    const N: usize = 64;
    let at = |i: usize, j: usize| [-0.5 + w * i as f64 / N as f64, -0.5 + h * j as f64 / N as f64];
    let mut above: Vec<[f64; 2]> = Vec::new();
    for j in 0..=N {
        let row = (0..=N)
            .map(|i| at(i, j))
            .map(|[u, v]| pre(u, v))
            .collect::<Result<Vec<_>, _>>()?;
        for i in 0..above.len().saturating_sub(1) {
            let (p, pu, pv) = (above[i], above[i + 1], row[i]);
            let cross = (pu[0] - p[0]) * (pv[1] - p[1]) - (pu[1] - p[1]) * (pv[0] - p[0]);
            if cross <= 0.0 || cross.is_nan() {
                let [u, v] = at(i, j - 1);
                return Err(LensError::Folds { u, v });
            }
        }
        above = row;
    }
    // Every pixel step of the border, and pixel centres every ⌈W/64⌉ × ⌈H/64⌉.
    for k in 0..=intr.width {
        pre(k as f64 - 0.5, -0.5)?;
        pre(k as f64 - 0.5, h - 0.5)?;
    }
    for k in 0..=intr.height {
        pre(-0.5, k as f64 - 0.5)?;
        pre(w - 0.5, k as f64 - 0.5)?;
    }
    let (su, sv) = (
        intr.width.div_ceil(N as u32).max(1),
        intr.height.div_ceil(N as u32).max(1),
    );
    for v in (0..intr.height).step_by(sv as usize) {
        for u in (0..intr.width).step_by(su as usize) {
            pre(u as f64, v as f64)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const WIDE: [f64; 5] = [-0.28, 0.09, 0.0008, -0.0005, 0.0];

    /// The project's `wide_lens` scenario.
    fn wide() -> (Intrinsics, Distortion) {
        (Intrinsics::centred(640, 640, 320.0), Distortion::from_array(WIDE))
    }

    /// Pixel centres every 8 px plus the four outer corners of the image.
    fn grid(intr: &Intrinsics) -> Vec<[f64; 2]> {
        let (w, h) = (intr.width as f64 - 0.5, intr.height as f64 - 0.5);
        let mut g = vec![[-0.5, -0.5], [w, -0.5], [-0.5, h], [w, h]];
        for v in (0..intr.height).step_by(8) {
            for u in (0..intr.width).step_by(8) {
                g.push([u as f64, v as f64]);
            }
        }
        g
    }

    fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
    }

    #[test]
    fn distort_matches_opencv_project_points() {
        let (intr, d) = wide();
        let (f, cx, cy) = (intr.focal_px, intr.cx, intr.cy);
        let [k1, k2, p1, p2, k3] = WIDE;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..1000 {
            // projectPoints: a camera-frame point, x' = X/Z, y' = Y/Z, then
            // the formulas with every power expanded.
            let z: f64 = rng.random_range(0.2..5.0);
            let (xc, yc) = (z * rng.random_range(-1.3..1.3), z * rng.random_range(-1.3..1.3));
            let (x, y) = (xc / z, yc / z);
            let (xx, yy, xy) = (x * x, y * y, x * y);
            let (r2, r4) = (xx + yy, xx * xx + 2.0 * xx * yy + yy * yy);
            let xpp = x + k1 * x * r2 + k2 * x * r4 + k3 * x * r4 * r2 + 2.0 * p1 * xy + p2 * r2 + 2.0 * p2 * xx;
            let ypp = y + k1 * y * r2 + k2 * y * r4 + k3 * y * r4 * r2 + p1 * r2 + 2.0 * p1 * yy + 2.0 * p2 * xy;
            let reference = [f * xpp + cx, f * ypp + cy];
            let got = distort_pixel(&intr, &d, cx + f * x, cy + f * y);
            assert!(close(got, reference, 1e-9), "{got:?} vs {reference:?}");
        }
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let (intr, d) = wide();
        let f = intr.focal_px;
        let mut max_iter = 0;
        for q in grid(&intr) {
            // Image pixel → pinhole → back.
            let (p, iter) = d.undistort_counted((q[0] - intr.cx) / f, (q[1] - intr.cy) / f).unwrap();
            max_iter = max_iter.max(iter);
            let back = distort_pixel(&intr, &d, intr.cx + f * p[0], intr.cy + f * p[1]);
            assert!(close(back, q, 1e-9), "{q:?} → {back:?}");
            // Pinhole pixel → image → back.
            let [u, v] = distort_pixel(&intr, &d, q[0], q[1]);
            let back = undistort_pixel(&intr, &d, u, v).unwrap();
            assert!(close(back, q, 1e-9), "{q:?} → {back:?}");
        }
        println!("largest Newton step count over the wide_lens grid: {max_iter}");
        assert!(max_iter <= 10, "Newton took {max_iter} steps");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let h = 1e-6;
        for d in [wide().1, Distortion::from_array([0.12, -0.05, -0.01, 0.02, 0.03])] {
            for _ in 0..200 {
                let (x, y): (f64, f64) = (rng.random_range(-1.3..1.3), rng.random_range(-1.3..1.3));
                let j = d.jacobian(x, y);
                let scale = j.iter().flatten().fold(0.0_f64, |m, a| m.max(a.abs()));
                let (px, mx, py, my) = (
                    d.distort(x + h, y),
                    d.distort(x - h, y),
                    d.distort(x, y + h),
                    d.distort(x, y - h),
                );
                for r in 0..2 {
                    let fd = [(px[r] - mx[r]) / (2.0 * h), (py[r] - my[r]) / (2.0 * h)];
                    assert!(
                        close(j[r], fd, 1e-6 * scale),
                        "row {r} at ({x}, {y}): {:?} vs {fd:?}",
                        j[r]
                    );
                }
            }
        }
    }

    #[test]
    fn area_scale_matches_finite_differences() {
        let (intr, d) = wide();
        let h = 1e-2;
        let q = |u, v| undistort_pixel(&intr, &d, u, v).unwrap();
        for [u, v] in grid(&intr).into_iter().step_by(37) {
            let s = undistorted_area_scale(&intr, &d, u, v).unwrap();
            let (pu, mu, pv, mv) = (q(u + h, v), q(u - h, v), q(u, v + h), q(u, v - h));
            let fd = ((pu[0] - mu[0]) * (pv[1] - mv[1]) - (pu[1] - mu[1]) * (pv[0] - mv[0])).abs() / (4.0 * h * h);
            assert!((s - fd).abs() < 1e-6 * fd, "at ({u}, {v}): {s} vs {fd}");
        }
        // J = I at the principal point; barrel distortion squeezes the
        // middle of the edges (g′ ≈ 0.83, g/r ≈ 0.78 there: scale ≈ 1.54).
        assert!((undistorted_area_scale(&intr, &d, intr.cx, intr.cy).unwrap() - 1.0).abs() < 1e-12);
        assert!(undistorted_area_scale(&intr, &d, 639.5, intr.cy).unwrap() > 1.4);
    }

    #[test]
    fn check_monotonic_accepts_and_refuses() {
        let (intr, wide_lens) = wide();
        let check = |d: &Distortion| check_monotonic(&intr, d);
        let radial = |k1| Distortion { k1, ..Distortion::NONE };
        // wide_lens: g′ = 1 − 0.84 r² + 0.45 r⁴ has no real root.
        assert_eq!(check(&wide_lens), Ok(()));
        assert_eq!(check(&Distortion::NONE), Ok(()));
        // g(r) = r − 0.6 r³ turns at r₀ = 1/√1.8, g(r₀) = 0.497 < ρ_c = √2.
        match check(&radial(-0.6)) {
            Err(LensError::NotMonotonic { r }) => assert!((r - 1.8_f64.sqrt().recip()).abs() < 1e-12, "{r}"),
            other => panic!("{other:?}"),
        }
        // k1 alone turns at g(r₀) = (2/3)/√(−3 k1), which is ρ_c = √2 at
        // k1 = −4/54 ≈ −0.0741: a turn just beyond the corner is accepted,
        // one just inside is not.
        assert_eq!(check(&radial(-0.073)), Ok(()));
        assert!(matches!(check(&radial(-0.075)), Err(LensError::NotMonotonic { .. })));
        // Strong pincushion k1 = +0.5: g′(r) = 1 + 1.5 r² > 0 and, with no
        // tangential terms, det J = g′(r) g(r)/r > 0 everywhere, so the map is
        // a bijection of the plane: accepted (the image only shrinks).
        assert_eq!(check(&radial(0.5)), Ok(()));
        assert_eq!(check(&radial(f64::NAN)), Err(LensError::NotFinite));
        assert_eq!(
            check(&Distortion {
                p2: f64::INFINITY,
                ..wide_lens
            }),
            Err(LensError::NotFinite)
        );
        // p1 = 0.5 alone: y_d = y + x²/2 + 3y²/2 ≥ −1/6 + x²/2, so the top of
        // the image has no pre-image, and det J = (1 + y)(1 + 3y) − x² < 0 for
        // y ∈ (−1, −1/3): the 2-D map folds though the radial map is r ↦ r.
        assert!(matches!(
            check(&Distortion {
                p1: 0.5,
                ..Distortion::NONE
            }),
            Err(LensError::Folds { .. })
        ));
        assert!(LensError::NotMonotonic { r: 0.93 }.to_string().contains("radius 0.93"));
    }

    #[test]
    fn none_is_the_identity_bit_for_bit() {
        let (intr, none) = (wide().0, Distortion::NONE);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut values: Vec<f64> = (0..500).map(|_| rng.random_range(-1e3..1e3)).collect();
        values.extend([0.0, -0.0, 1e-310, -1e300, f64::MIN_POSITIVE]);
        let bits = |p: [f64; 2]| p.map(f64::to_bits);
        for (&x, &y) in values.iter().zip(values.iter().rev()) {
            assert_eq!(bits(none.distort(x, y)), bits([x, y]));
            assert_eq!(bits(distort_pixel(&intr, &none, x, y)), bits([x, y]));
            assert_eq!(bits(none.undistort(x, y).unwrap()), bits([x, y]));
        }
        assert!(none.is_none() && Distortion::default() == none);
        assert_eq!(
            Distortion::from_array([1.0, 2.0, 3.0, 4.0, 5.0]).to_array(),
            [1.0, 2.0, 3.0, 4.0, 5.0]
        );
    }
}
