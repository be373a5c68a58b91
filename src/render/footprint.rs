//! Where an instance may cover pixels of a camera view: what the renderer
//! tests to leave out of a window's draws the instances that cannot touch
//! it. Leaving out an instance that touches no pixel of a window changes
//! no pixel of it, so every test here must hold what the GPU may cover
//! (float rounding, the rasteriser's snapping, sample points off the
//! pixel centre): each footprint is grown by a pixel.

use nalgebra::{Matrix4, Vector2, Vector3, Vector4};

use super::RollingView;
use super::gpu_types::{Instance, MARKER_MARGIN_PX, MARKER_SQUARE_GROWTH};
use crate::model::hull::convex_hull;
use crate::vision::camera::Intrinsics;
use crate::vision::image::{Rect, pixels_centred_in};
use crate::vision::lens::Distortion;
use crate::vision::rolling::{MovingPoint, RollingShutter};

/// The pixels an instance may cover in one view, in the image coordinates
/// of [`Intrinsics::project`] (pixel (i, j) is centred on (i, j)).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Footprint {
    /// Within the box (u_min, v_min, u_max, v_max): empty where the
    /// instance lies wholly behind the near plane, unbounded where it
    /// reaches near or behind the camera in a view through a lens (drawn
    /// in every window).
    bbox: [f64; 4],
    /// In a pinhole view, and within this convex polygon too
    /// (counter-clockwise, as [`convex_hull`] gives it; `None` where the box
    /// meets no window, or the polygon is a point or a segment).
    hull: Option<Vec<Vector2<f64>>>,
}

/// Where `instance` (its model matrix applied to the mesh's bounding box
/// `mesh_bounds`) may cover pixels of a view (`view`: world → camera
/// frame, the camera looking along +Z), through `lens` where it has one.
///
/// The GPU draws only the part of the box in front of the near plane, a
/// convex solid whose corners are the box's corners in front and the
/// points where its edges cross the plane. In front of the camera a
/// perspective projection maps segments to segments, so the image of that
/// solid is the convex hull of its corners' images, and the instance's
/// triangles lie in it. A link's box lies along the arm: its image is a
/// thin slanted band that the axis-aligned box around it overstates many
/// times, and the links that reach behind the camera used to be drawn in
/// every window. Through a lens straight edges bend: there only the box
/// holds, taken through the lens.
///
/// `windows`: the rectangles it will be tested against; the polygon is
/// worked out only where the box meets one of them.
pub(super) fn footprint(
    view: &Matrix4<f64>,
    intr: &Intrinsics,
    lens: Option<&Distortion>,
    instance: &Instance,
    mesh_bounds: [[f64; 3]; 2],
    windows: &[Rect],
) -> Footprint {
    let corners: [Vector4<f64>; 8] = std::array::from_fn(|corner| {
        let world = instance.to_world(std::array::from_fn(|k| mesh_bounds[(corner >> k) & 1][k]));
        view * world.push(1.0)
    });
    // Wholly behind the near plane: clipped away, it touches nothing.
    if corners.iter().all(|x| x[2] <= intr.near) {
        return Footprint::nothing();
    }
    // Through a lens, points far outside the image have no image the lens
    // polynomial keeps in order: a box reaching near the camera is drawn
    // everywhere, as its clipped image is not bounded here.
    if lens.is_some() && corners.iter().any(|x| x[2] <= 1e-3) {
        return Footprint {
            bbox: [f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY],
            hull: None,
        };
    }
    // The part in front of a plane a little nearer than the near plane
    // (the GPU clips at the near plane, in f32): the box's corners there,
    // and where its edges cross the plane. The eye-in-hand camera sits on
    // its own arm, and the other arms pass beside and behind it: their
    // links reach behind the camera, and only the part in front is drawn.
    let plane = 0.99 * intr.near;
    // At most 10: the corners a plane leaves in front of it and the edges
    // it cuts add up to 10 at most (7 corners and 3 edges, 4 and 6, ...).
    let mut images = [Vector2::zeros(); 12];
    let mut len = 0;
    let mut push = |[u, v]: [f64; 2]| {
        images[len] = Vector2::new(u, v);
        len += 1;
    };
    for (k, x) in corners.iter().enumerate() {
        if x[2] >= plane {
            push(intr.project(&x.xyz()));
        }
        for axis in 0..3 {
            let j = k | (1 << axis);
            if j == k {
                continue;
            }
            let y = &corners[j];
            if (x[2] < plane) != (y[2] < plane) {
                let t = (plane - x[2]) / (y[2] - x[2]);
                let p = x.xyz() + (y.xyz() - x.xyz()) * t;
                push(intr.project(&p));
            }
        }
    }
    footprint_of(intr, lens, &images[..len], windows)
}

/// The footprint of points whose images are `images`: their box (through
/// `lens`, where the view has one) and, in a pinhole view, their convex
/// hull where the box meets one of `windows`; grown by a pixel.
fn footprint_of(intr: &Intrinsics, lens: Option<&Distortion>, images: &[Vector2<f64>], windows: &[Rect]) -> Footprint {
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for p in images {
        b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
    }
    match lens {
        Some(lens) => Footprint {
            bbox: lens_bounds(intr, lens, b),
            hull: None,
        },
        None => {
            let bbox = [b[0] - 1.0, b[1] - 1.0, b[2] + 1.0, b[3] + 1.0];
            let boxed = Footprint { bbox, hull: None };
            let hull = windows
                .iter()
                .any(|w| boxed.touches(w))
                .then(|| convex_hull(images))
                .filter(|h| h.len() >= 3);
            Footprint { bbox, hull }
        }
    }
}

/// [`footprint`] in a view read by a rolling shutter (`rolling`): where the
/// instance may cover pixels at any instant a row of the image is read.
///
/// `vs_mesh_rolling` draws each vertex at X + Ẋ τ, τ its row's read time
/// held to the image's rows ([`RollingShutter::readout`]), Ẋ its
/// camera-frame velocity: for a rigid motion X ↦ X + Ẋ(X) τ is affine in
/// X for each τ and affine in τ for each X, so every vertex drawn lies in
/// the convex hull of the box's eight corners taken at the first and at
/// the last row's time. That hull, clipped at the near plane, has for
/// corners the sixteen points in front of it and the plane's crossings of
/// the segments between them; its image is the convex hull of theirs.
pub(super) fn swept_footprint(
    view: &Matrix4<f64>,
    intr: &Intrinsics,
    lens: Option<&Distortion>,
    rolling: &RollingView,
    instance: &Instance,
    mesh_bounds: [[f64; 3]; 2],
    windows: &[Rect],
) -> Footprint {
    let [t0, t1] = rolling.shutter.readout(intr.height);
    let mut points = Vec::with_capacity(16);
    for corner in 0..8 {
        let p = moving_point(
            view,
            rolling,
            instance,
            std::array::from_fn(|k| mesh_bounds[(corner >> k) & 1][k]),
        );
        points.push(p.at(t0));
        points.push(p.at(t1));
    }
    if points.iter().all(|x| x[2] <= intr.near) {
        return Footprint::nothing();
    }
    if lens.is_some() && points.iter().any(|x| x[2] <= 1e-3) {
        return Footprint {
            bbox: [f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY],
            hull: None,
        };
    }
    let plane = 0.99 * intr.near;
    let mut images = Vec::with_capacity(points.len() * 4);
    for (k, x) in points.iter().enumerate() {
        if x[2] >= plane {
            images.push(Vector2::from(intr.project(x)));
        }
        for y in &points[k + 1..] {
            if (x[2] < plane) != (y[2] < plane) {
                let t = (plane - x[2]) / (y[2] - x[2]);
                images.push(Vector2::from(intr.project(&(x + (y - x) * t))));
            }
        }
    }
    footprint_of(intr, lens, &images, windows)
}

/// The point `p` of `instance`'s unit mesh moving in the camera frame of
/// `view` (world → camera) read by `rolling`: as `vs_mesh_rolling` moves
/// it, with the instance's velocity and turn rate (`Instance::motion`)
/// and the camera's motion.
pub(super) fn moving_point(
    view: &Matrix4<f64>,
    rolling: &RollingView,
    instance: &Instance,
    p: [f64; 3],
) -> MovingPoint {
    let m = instance.motion.map(|x| x as f64);
    let world = instance.to_world(p);
    let arm = world - instance.to_world([0.0; 3]);
    let p_dot = Vector3::new(m[0], m[1], m[2]) + m[3] * Vector3::new(-arm[1], arm[0], 0.0);
    let relative = rolling.motion.relative_velocity(&rolling.origin, &world, &p_dot);
    MovingPoint {
        x: (view * world.push(1.0)).xyz(),
        x_dot: view.fixed_view::<3, 3>(0, 0) * relative,
    }
}

/// Whether `instance` (its model matrix applied to `mesh_bounds`) surely
/// covers no pixel of `rect` in a pinhole view, by the ball around its box:
/// a test a few times cheaper than [`footprint`], which most instances of
/// a view rendered as windows fail (they lie far from every window). The
/// ball holds every corner of the box; where it lies wholly in front of
/// the plane [`footprint`] clips at, the image of every point in it lies in
/// the box of the images of the corners of the cube around it, which holds
/// the footprint; it is grown by 2 px, the footprint's pixel and one more.
pub(super) fn surely_apart(
    view: &Matrix4<f64>,
    intr: &Intrinsics,
    instance: &Instance,
    mesh_bounds: [[f64; 3]; 2],
    rect: &Rect,
) -> bool {
    let centre = instance.to_world(std::array::from_fn(|k| 0.5 * (mesh_bounds[0][k] + mesh_bounds[1][k])));
    let radius: f64 = (0..3)
        .map(|k| {
            let column = Vector3::from_fn(|r, _| instance.model[k][r] as f64);
            column.norm() * 0.5 * (mesh_bounds[1][k] - mesh_bounds[0][k])
        })
        .sum();
    let c = (view * centre.push(1.0)).xyz();
    let near = c[2] - radius;
    if near < 0.99 * intr.near || !near.is_finite() {
        return false;
    }
    // x / z and y / z are monotonic in each coordinate over the cube around
    // the ball (z > 0 there): their extremes are at its corners.
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for corner in 0..8 {
        let offset = Vector3::from_fn(|k, _| if corner >> k & 1 == 1 { radius } else { -radius });
        let [u, v] = intr.project(&(c + offset));
        b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
    }
    !box_meets(&[b[0] - 2.0, b[1] - 2.0, b[2] + 2.0, b[3] + 2.0], centres_span(rect))
}

impl Footprint {
    /// A footprint that touches no pixel.
    pub fn nothing() -> Self {
        Footprint {
            bbox: [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY],
            hull: None,
        }
    }

    /// Whether the instance may cover a pixel of `rect`.
    pub fn touches(&self, rect: &Rect) -> bool {
        let span = centres_span(rect);
        box_meets(&self.bbox, span) && self.hull.as_ref().is_none_or(|h| meets_grown(h, span, 1.0))
    }
}

/// The box (u_min, v_min, u_max, v_max) the centres of `rect`'s pixels
/// span.
fn centres_span(rect: &Rect) -> [f64; 4] {
    [
        rect.x as f64,
        rect.y as f64,
        (rect.right() - 1) as f64,
        (rect.bottom() - 1) as f64,
    ]
}

/// Whether the boxes `b` and `span` (u_min, v_min, u_max, v_max) meet.
fn box_meets(b: &[f64; 4], span: [f64; 4]) -> bool {
    b[2] >= span[0] && b[0] <= span[2] && b[3] >= span[1] && b[1] <= span[3]
}

/// The instances, in order, that may touch `rect`.
pub(super) fn touching(footprints: &[Footprint], rect: &Rect) -> Vec<usize> {
    (0..footprints.len()).filter(|&k| footprints[k].touches(rect)).collect()
}

/// Whether the counter-clockwise convex polygon `hull`, grown by `grow`
/// in every direction, meets the box `span` (u_min, v_min, u_max, v_max).
/// Two convex sets are apart exactly when an edge of one or an axis of the
/// box separates them; the axes are the box test's, so only the edges are
/// tried here: the box is apart where all its corners lie more than `grow`
/// beyond the line of an edge.
fn meets_grown(hull: &[Vector2<f64>], span: [f64; 4], grow: f64) -> bool {
    let box_corners = [
        Vector2::new(span[0], span[1]),
        Vector2::new(span[2], span[1]),
        Vector2::new(span[2], span[3]),
        Vector2::new(span[0], span[3]),
    ];
    !(0..hull.len()).any(|k| {
        let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
        let edge = b - a;
        // Inward normal of a counter-clockwise edge.
        let normal = Vector2::new(-edge[1], edge[0]) / edge.norm();
        box_corners.iter().all(|p| normal.dot(&(p - a)) < -grow)
    })
}

/// Where a marker's impostor may cover pixels of a pinhole view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MarkerReach {
    /// Not drawn: the sphere is not wholly in front of the camera.
    Hidden,
    /// Only pixels whose centres lie in this box (u_min, v_min, u_max,
    /// v_max, image coordinates) may be covered.
    Within([f64; 4]),
    /// Not bounded here: the sphere is about as far in front of the camera
    /// as its radius (whether the GPU, in f32, draws it is not settled), or
    /// its square reaches behind the camera.
    Unbounded,
}

impl MarkerReach {
    /// Whether the marker may cover a pixel of `rect`.
    pub fn touches(&self, rect: &Rect) -> bool {
        match self {
            MarkerReach::Hidden => false,
            MarkerReach::Within(b) => box_meets(b, centres_span(rect)),
            MarkerReach::Unbounded => true,
        }
    }

    /// The pixels of `rect` the marker may cover, boxed (all of `rect`
    /// where the reach is unbounded); `None` where it covers none.
    pub fn pixels_in(&self, rect: &Rect) -> Option<Rect> {
        match self {
            MarkerReach::Hidden => None,
            MarkerReach::Unbounded => Some(*rect),
            MarkerReach::Within(b) => pixels_centred_in(*b, 0.0, rect).map(Rect::of_box),
        }
    }
}

/// Where the impostor of a marker of `radius` centred at `centre` (camera
/// frame) may cover pixels, in a pinhole view with `intr`: the square that
/// `vs_marker` (shaders/scene.wgsl) draws, set up the same way in f64. In
/// front of the camera the image of a square is the convex hull of its
/// corners' images, so the pixels the GPU shades lie in their box; the box
/// is grown by a pixel for the shader's f32 arithmetic and multisample
/// points half a pixel off the centre. Every pixel outside it is exactly
/// what the view would be without the marker.
pub fn marker_reach(centre: &Vector3<f64>, radius: f64, intr: &Intrinsics) -> MarkerReach {
    let sq = match ImpostorSquare::new(centre, radius, MARKER_MARGIN_PX, intr) {
        Ok(sq) => sq,
        Err(reach) => return reach,
    };
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for (i, j) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let p = sq.point(i, j);
        if p[2] <= UNSETTLED {
            return MarkerReach::Unbounded;
        }
        let [u, v] = intr.project(&p);
        b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
    }
    MarkerReach::Within([b[0] - 1.0, b[1] - 1.0, b[2] + 1.0, b[3] + 1.0])
}

/// [`marker_reach`] in a pinhole view read by a rolling shutter, the
/// marker's centre moving as `centre` (camera frame): the quad
/// `vs_marker_rolling` draws there, set up the same way in f64 (the
/// pinhole's square around the sphere at its centre row's read time,
/// grown by its motion over the rows its image spans, its 3 × 3 corner and
/// midpoint images boxed), grown by a pixel as [`marker_reach`] is.
pub fn rolling_marker_reach(
    centre: &MovingPoint,
    radius: f64,
    intr: &Intrinsics,
    shutter: &RollingShutter,
) -> MarkerReach {
    let [first, last] = shutter.readout(intr.height);
    let tau = shutter
        .capture_time(|tau| {
            let x = centre.at(tau);
            if x[2] > 0.0 { intr.project(&x)[1] } else { f64::NAN }
        })
        .clamp(first, last);
    let mut sq = match ImpostorSquare::new(&centre.at(tau), radius, MARKER_MARGIN_PX, intr) {
        Ok(sq) => sq,
        Err(reach) => return reach,
    };
    let rows = sq.half * intr.focal_px / sq.front + MARKER_MARGIN_PX;
    sq.half += centre.x_dot.norm() * 1.5 * rows * shutter.line_time_s;
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for i in [-1.0, 0.0, 1.0] {
        for j in [-1.0, 0.0, 1.0] {
            let p = sq.point(i, j);
            if p[2] <= UNSETTLED {
                return MarkerReach::Unbounded;
            }
            let [u, v] = intr.project(&p);
            b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
        }
    }
    MarkerReach::Within([b[0] - 1.0, b[1] - 1.0, b[2] + 1.0, b[3] + 1.0])
}

/// The shader draws a marker when front and c.z − r are positive in f32;
/// a tenth of a millimetre is far more than its rounding in a scene of
/// metres.
const UNSETTLED: f64 = 1e-4;

/// The square an impostor is drawn on (shaders/scene.wgsl,
/// `marker_square_at`), in f64.
struct ImpostorSquare {
    axis: Vector3<f64>,
    front: f64,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    half: f64,
}

impl ImpostorSquare {
    /// The square of a sphere of `radius` at `centre` (camera frame) grown
    /// by `margin_px`, or the reach where it is not drawn or not settled.
    fn new(centre: &Vector3<f64>, radius: f64, margin_px: f64, intr: &Intrinsics) -> Result<Self, MarkerReach> {
        let dist = centre.norm();
        let front = dist - radius;
        let ahead = centre[2] - radius;
        if front < -UNSETTLED || ahead < -UNSETTLED {
            return Err(MarkerReach::Hidden);
        }
        if front <= UNSETTLED || ahead <= UNSETTLED {
            return Err(MarkerReach::Unbounded);
        }
        let axis = centre / dist;
        let helper = if axis[0].abs() > 0.9 {
            Vector3::new(0.0, 1.0, 0.0)
        } else {
            Vector3::new(1.0, 0.0, 0.0)
        };
        let e1 = axis.cross(&helper).normalize();
        let e2 = axis.cross(&e1);
        let tan_alpha = radius / (dist * dist - radius * radius).sqrt();
        let half = front * tan_alpha * MARKER_SQUARE_GROWTH + margin_px * front / intr.focal_px;
        Ok(Self {
            axis,
            front,
            e1,
            e2,
            half,
        })
    }

    /// The square's point at (i, j) of its half-sides.
    fn point(&self, i: f64, j: f64) -> Vector3<f64> {
        self.axis * self.front + (self.e1 * i + self.e2 * j) * self.half
    }
}

/// The box holding the lens image of the pinhole box `b` (not empty),
/// grown by a pixel: the lens maps the box's boundary to the
/// boundary of its image (a monotonic lens is one to one), so the image
/// lies within the box of boundary points taken every few pixels, grown by
/// a pixel for the bend between them.
fn lens_bounds(intr: &Intrinsics, lens: &Distortion, b: [f64; 4]) -> [f64; 4] {
    let b = [b[0] - 1.0, b[1] - 1.0, b[2] + 1.0, b[3] + 1.0];
    const STEPS: usize = 16;
    let edges = (0..=STEPS).flat_map(|k| {
        let t = k as f64 / STEPS as f64;
        let (u, v) = (b[0] + t * (b[2] - b[0]), b[1] + t * (b[3] - b[1]));
        [[u, b[1]], [u, b[3]], [b[0], v], [b[2], v]]
    });
    let out = crate::vision::lens::distorted_box(intr, lens, edges);
    [out[0] - 1.0, out[1] - 1.0, out[2] + 1.0, out[3] + 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// An instance whose box is the unit cube stretched along a random
    /// direction (a link), placed anywhere around a camera at the origin,
    /// from wholly in front to reaching behind it.
    fn random_link(rng: &mut impl Rng) -> Instance {
        let axis = nalgebra::Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0f64),
        )
        .normalize();
        let side = axis.cross(&nalgebra::Vector3::new(0.3, 0.5, 0.8)).normalize();
        let third = axis.cross(&side);
        let (long, thin) = (rng.random_range(0.05..0.6), rng.random_range(0.005..0.04));
        let linear = nalgebra::Matrix3::from_columns(&[axis * long, side * thin, third * thin]);
        let t = nalgebra::Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.2..0.6),
        );
        Instance::new(&linear, &t, [0.5; 3], false)
    }

    /// A window anywhere in the image, 8 to `largest` px on a side.
    fn random_window(rng: &mut impl Rng, intr: &Intrinsics, largest: u32) -> Rect {
        let (w, h) = (rng.random_range(8..largest), rng.random_range(8..largest));
        Rect {
            x: rng.random_range(0..intr.width - w),
            y: rng.random_range(0..intr.height - h),
            width: w,
            height: h,
        }
    }

    /// No pixel a point of the box in front of the near plane lands on is
    /// left out: for random links and windows, every sampled point of the
    /// drawn part whose pixel lies in a window has the window touched. And
    /// the polygon does cull: most windows the axis-aligned box meets but
    /// no point reaches are left out.
    #[test]
    fn footprint_holds_every_drawn_point_and_culls_the_rest() {
        let intr = Intrinsics::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let bounds = [[0.0, -0.5, -0.5], [1.0, 0.5, 0.5]];
        let (mut culled, mut box_only) = (0, 0);
        for _ in 0..3000 {
            let instance = random_link(&mut rng);
            let windows: Vec<Rect> = (0..4).map(|_| random_window(&mut rng, &intr, 80)).collect();
            let f = footprint(&Matrix4::identity(), &intr, None, &instance, bounds, &windows);
            let mut reached = vec![false; windows.len()];
            for _ in 0..4000 {
                let p: [f64; 3] = std::array::from_fn(|k| rng.random_range(bounds[0][k]..=bounds[1][k]));
                let x = instance.to_world(p);
                if x[2] < intr.near {
                    continue;
                }
                let [u, v] = intr.project(&x);
                let (i, j) = (u.round(), v.round());
                for (k, w) in windows.iter().enumerate() {
                    if i >= w.x as f64 && i < w.right() as f64 && j >= w.y as f64 && j < w.bottom() as f64 {
                        reached[k] = true;
                    }
                }
            }
            for (k, w) in windows.iter().enumerate() {
                assert!(
                    !reached[k] || f.touches(w),
                    "{instance:?} reaches {w:?}, left out: {f:?}"
                );
                let boxed = Footprint {
                    bbox: f.bbox,
                    hull: None,
                };
                if boxed.touches(w) && !f.touches(w) {
                    culled += 1;
                }
                if boxed.touches(w) && !reached[k] {
                    box_only += 1;
                }
            }
        }
        assert!(
            culled * 2 > box_only,
            "the polygon left out {culled} of the {box_only} windows the box met and no point reached"
        );
    }

    /// The ball's test never leaves out what the footprint keeps, and
    /// leaves out a good share of what the footprint does (these links
    /// often reach near the camera, where the ball bounds nothing).
    /// A rolling-shutter view of a moving camera, and moving links: every
    /// point drawn (where `vs_mesh_rolling` puts it: at its row's time,
    /// held to the image's rows) lies in the swept footprint.
    #[test]
    fn a_swept_footprint_holds_every_point_a_rolling_shutter_draws() {
        use crate::model::kinematics::CameraMotion;
        use crate::vision::rolling::{MovingPoint, RollingShutter};
        let intr = Intrinsics::default();
        let shutter = RollingShutter::new(60e-6, intr.height).unwrap();
        let [t0, t1] = shutter.readout(intr.height);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let bounds = [[0.0, -0.5, -0.5], [1.0, 0.5, 0.5]];
        let mut reached_any = 0;
        for _ in 0..1500 {
            let s: [f64; 6] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let rolling = RollingView {
                shutter,
                origin: Vector3::zeros(),
                motion: CameraMotion {
                    origin_velocity: Vector3::new(s[0], s[1], 0.0),
                    angular_velocity: Vector3::new(0.0, 0.0, 2.0 * s[2]),
                },
            };
            let instance = random_link(&mut rng).moving(&Vector3::new(s[3], s[4], 0.0), 3.0 * s[5]);
            let windows: Vec<Rect> = (0..4).map(|_| random_window(&mut rng, &intr, 80)).collect();
            let f = swept_footprint(&Matrix4::identity(), &intr, None, &rolling, &instance, bounds, &windows);
            let origin = instance.to_world([0.0; 3]);
            let m = instance.motion.map(|x| x as f64);
            for _ in 0..2000 {
                let p: [f64; 3] = std::array::from_fn(|k| rng.random_range(bounds[0][k]..=bounds[1][k]));
                let x = instance.to_world(p);
                let arm = x - origin;
                let p_dot = Vector3::new(m[0], m[1], m[2]) + m[3] * Vector3::new(-arm[1], arm[0], 0.0);
                let moving = MovingPoint {
                    x,
                    x_dot: rolling.motion.relative_velocity(&rolling.origin, &x, &p_dot),
                };
                let tau = shutter
                    .capture_time(|tau| intr.project(&moving.at(tau))[1])
                    .clamp(t0, t1);
                let seen = moving.at(tau);
                if seen[2] < intr.near {
                    continue;
                }
                let [u, v] = intr.project(&seen);
                let (i, j) = (u.round(), v.round());
                for w in &windows {
                    if i >= w.x as f64 && i < w.right() as f64 && j >= w.y as f64 && j < w.bottom() as f64 {
                        reached_any += 1;
                        assert!(f.touches(w), "{instance:?} reaches {w:?} at τ = {tau}, left out: {f:?}");
                    }
                }
            }
        }
        assert!(reached_any > 1000, "the links reach the windows: {reached_any}");
    }

    #[test]
    fn an_instance_surely_apart_from_a_window_has_a_footprint_apart_from_it() {
        let intr = Intrinsics::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let bounds = [[0.0, -0.5, -0.5], [1.0, 0.5, 0.5]];
        let (mut apart, mut missed) = (0, 0);
        for _ in 0..20000 {
            let instance = random_link(&mut rng);
            let window = random_window(&mut rng, &intr, 200);
            let f = footprint(&Matrix4::identity(), &intr, None, &instance, bounds, &[window]);
            if surely_apart(&Matrix4::identity(), &intr, &instance, bounds, &window) {
                assert!(
                    !f.touches(&window),
                    "{instance:?} touches {window:?}, called apart: {f:?}"
                );
                apart += 1;
            } else if !f.touches(&window) {
                missed += 1;
            }
        }
        assert!(
            apart * 3 > missed,
            "{apart} instances found apart, {missed} apart by their footprint only"
        );
    }
}
