//! The scene as the renderer draws it, built from the simulation state:
//! instanced unit meshes (boxes for links, cylinders for joints and marker
//! posts, spheres for markers), each with a model matrix and a colour.
//! Pure CPU data; the GPU side uploads it as one instance buffer a frame.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::gpu_types::{Instance, Vertex};
use crate::model::hull::convex_hull;
use crate::model::kinematics::tip_jacobian;
use crate::scenario::Scenario;
use crate::world::WorldSnapshot;

/// Link cross-section: width in the arm plane and height along z, m.
pub const LINK_WIDTH: f64 = 0.03;
pub const LINK_HEIGHT: f64 = 0.02;
/// Joint (base and elbow) discs: radius and height, m.
pub const JOINT_RADIUS: f64 = 0.025;
pub const JOINT_HEIGHT: f64 = 0.03;
/// Marker post radius, m; the post runs from the link's top to the sphere.
pub const POST_RADIUS: f64 = 0.002;

/// Neutral grey of links, joints and posts (linear RGB, lit): exactly
/// grey, so it never reads as a trace of any marker colour.
pub const ARM_GREY: [f32; 3] = [0.62, 0.62, 0.62];
/// Background: plain, dark and neutral (8-bit 10, 10, 10). Background,
/// links, joints and posts are all grey, so any pixel is a marker colour
/// plus some grey: a marker's coverage of a pixel can be read from its
/// colour even where its rim meets its post or a link.
pub const BACKGROUND: [f64; 3] = [10.0 / 255.0, 10.0 / 255.0, 10.0 / 255.0];

/// Marker colours, 8-bit linear RGB, all at full saturation and value; robot
/// k (followers first, then leaders: the paper's numbering) wears entry
/// k mod 24. The hues are ordered so that any first n are spread as far
/// apart as possible: 0°, 120°, 240°, then 60° steps, 30°, 15°.
pub const PALETTE: [[u8; 3]; 24] = [
    [255, 0, 0],   // 0°    red
    [0, 255, 0],   // 120°  green
    [0, 0, 255],   // 240°  blue
    [255, 255, 0], // 60°   yellow
    [0, 255, 255], // 180°  cyan
    [255, 0, 255], // 300°  magenta
    [255, 128, 0], // 30°   orange
    [0, 255, 128], // 150°  spring green
    [128, 0, 255], // 270°  violet
    [128, 255, 0], // 90°   chartreuse
    [0, 128, 255], // 210°  azure
    [255, 0, 128], // 330°  rose
    [255, 64, 0],  // 15°
    [0, 255, 64],  // 135°
    [64, 0, 255],  // 255°
    [191, 255, 0], // 75°
    [0, 191, 255], // 195°
    [255, 0, 191], // 315°
    [255, 191, 0], // 45°
    [0, 255, 191], // 165°
    [191, 0, 255], // 285°
    [64, 255, 0],  // 105°
    [0, 64, 255],  // 225°
    [255, 0, 64],  // 345°
];

/// Palette colour of robot `index`.
pub fn marker_colour(index: usize) -> [u8; 3] {
    PALETTE[index % PALETTE.len()]
}

/// The colours of robots 0..`robots`, as the extractor is given them.
pub fn marker_palette(robots: usize) -> Vec<[u8; 3]> {
    (0..robots).map(marker_colour).collect()
}

impl Instance {
    /// `linear` and `translation` map the unit mesh into the world.
    pub(super) fn new(linear: &Matrix3<f64>, translation: &Vector3<f64>, colour: [f32; 3], emissive: bool) -> Self {
        let mut model = [[0.0f32; 4]; 4];
        for c in 0..3 {
            for r in 0..3 {
                model[c][r] = linear[(r, c)] as f32;
            }
        }
        model[3] = [translation[0] as f32, translation[1] as f32, translation[2] as f32, 1.0];
        Self {
            model,
            colour: [colour[0], colour[1], colour[2], if emissive { 1.0 } else { 0.0 }],
            motion: [0.0; 4],
        }
    }

    /// The instance moving: its translation at `velocity` (world, m/s),
    /// turning about the world vertical at `turn_rate` (rad/s).
    pub fn moving(mut self, velocity: &Vector3<f64>, turn_rate: f64) -> Self {
        self.motion = [
            velocity[0] as f32,
            velocity[1] as f32,
            velocity[2] as f32,
            turn_rate as f32,
        ];
        self
    }

    /// The world point of the unit mesh's point `p`, as the vertex shader
    /// places it (`model * vec4(p, 1)`, the model in f32 as uploaded).
    pub fn to_world(&self, p: [f64; 3]) -> Vector3<f64> {
        let m = &self.model;
        Vector3::from_fn(|r, _| (0..3).map(|c| m[c][r] as f64 * p[c]).sum::<f64>() + m[3][r] as f64)
    }
}

/// The unit meshes: a cube [−½, ½]³, a cylinder of radius 1 along z from 0
/// to 1, a sphere of radius 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mesh {
    Cube,
    /// 48 sides: the overview, where a joint disc is tens of pixels wide.
    Cylinder,
    /// 24 sides: the camera views. Every side costs llvmpipe vertex and
    /// set-up time (48 → 24 sides: 1.10 → 0.90 ms per `paper` view), and
    /// the grey joints and posts never enter a measurement; a polygon of
    /// 24 sides is within 0.9 % of its radius of the circle.
    CylinderCoarse,
    Sphere,
}

/// Everything to draw, grouped by mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    pub cubes: Vec<Instance>,
    pub cylinders: Vec<Instance>,
    pub spheres: Vec<Instance>,
    /// Drawn only in the overview: the leaders' hull and the containment
    /// targets (cubes, emissive).
    pub overlay: Vec<Instance>,
}

/// A box spanning `a` → `b` in the plane z = `z`, with the given width and
/// height.
fn planar_box(a: &Vector2<f64>, b: &Vector2<f64>, z: f64, width: f64, height: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let d = b - a;
    let len = d.norm();
    let (c, s) = if len > 0.0 {
        (d[0] / len, d[1] / len)
    } else {
        (1.0, 0.0)
    };
    let rot = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let scale = Matrix3::from_diagonal(&Vector3::new(len, width, height));
    let mid = 0.5 * (a + b);
    (rot * scale, Vector3::new(mid[0], mid[1], z))
}

impl Scene {
    /// Adds a bare marker sphere (no arm): for test scenes.
    pub fn add_marker(&mut self, centre: &Vector3<f64>, radius: f64, colour: [u8; 3]) {
        let m = Matrix3::identity() * radius;
        self.spheres
            .push(Instance::new(&m, centre, colour.map(|c| c as f32 / 255.0), true));
    }

    /// The arms and markers of every robot, as they are in `world`.
    pub fn from_world(scenario: &Scenario, world: &WorldSnapshot) -> Self {
        let mut scene = Scene::default();
        let arm = scenario.arm();
        let r = scenario.marker().radius;
        let h = scenario.marker().height;
        for (index, robot) in world.robots.iter().enumerate() {
            let elbow = crate::model::kinematics::elbow(arm, &robot.base, &robot.q);
            let tip = Vector2::new(robot.marker[0], robot.marker[1]);
            // The links turn at q̇₁ and q̇₁ + q̇₂ (a leader's q̇ from its
            // marker's velocity through the arm's Jacobian): every point
            // of a link moves at ω × (p − its joint) plus the joint's own
            // velocity.
            let qdot = if index < scenario.followers().len() {
                robot.qdot
            } else {
                tip_jacobian(arm, &robot.q)
                    .try_inverse()
                    .map_or(Vector2::zeros(), |j| j * robot.marker_velocity.xy())
            };
            let turn = [qdot[0], qdot[0] + qdot[1]];
            let spin =
                |w: f64, about: &Vector2<f64>, p: &Vector2<f64>| w * Vector2::new(about[1] - p[1], p[0] - about[0]);
            let elbow_velocity = spin(turn[0], &robot.base, &elbow);
            let velocity_on = |link: usize, p: &Vector2<f64>| match link {
                0 => spin(turn[0], &robot.base, p),
                _ => elbow_velocity + spin(turn[1], &elbow, p),
            };
            let planar = |v: Vector2<f64>| Vector3::new(v[0], v[1], 0.0);
            for (link, (a, b)) in [(robot.base, elbow), (elbow, tip)].into_iter().enumerate() {
                let (m, t) = planar_box(&a, &b, 0.0, LINK_WIDTH, LINK_HEIGHT);
                let v = planar(velocity_on(link, &t.xy()));
                scene
                    .cubes
                    .push(Instance::new(&m, &t, ARM_GREY, false).moving(&v, turn[link]));
            }
            for (link, j) in [robot.base, elbow].into_iter().enumerate() {
                let m = Matrix3::from_diagonal(&Vector3::new(JOINT_RADIUS, JOINT_RADIUS, JOINT_HEIGHT));
                let t = Vector3::new(j[0], j[1], -0.5 * JOINT_HEIGHT);
                let v = planar(velocity_on(link, &j));
                scene
                    .cylinders
                    .push(Instance::new(&m, &t, ARM_GREY, false).moving(&v, turn[link]));
            }
            let post_bottom = 0.5 * LINK_HEIGHT;
            let post_len = (h - r - post_bottom).max(0.0);
            let m = Matrix3::from_diagonal(&Vector3::new(POST_RADIUS, POST_RADIUS, post_len));
            scene.cylinders.push(
                Instance::new(&m, &Vector3::new(tip[0], tip[1], post_bottom), ARM_GREY, false)
                    .moving(&robot.marker_velocity, turn[1]),
            );
            let colour = marker_colour(index).map(|c| c as f32 / 255.0);
            let m = Matrix3::identity() * r;
            scene
                .spheres
                .push(Instance::new(&m, &robot.marker, colour, true).moving(&robot.marker_velocity, turn[1]));
        }
        scene
    }

    /// Adds the overview's overlay: the leaders' convex hull as a white line
    /// loop and each follower's containment target as a cross in its colour.
    pub fn with_overview_overlay(mut self, scenario: &Scenario, world: &WorldSnapshot, line_width: f64) -> Self {
        let m = scenario.followers().len();
        let leaders: Vec<Vector2<f64>> = world.robots[m..]
            .iter()
            .map(|r| Vector2::new(r.marker[0], r.marker[1]))
            .collect();
        let z = 0.5;
        let hull = convex_hull(&leaders);
        for k in 0..hull.len() {
            let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
            let (mat, t) = planar_box(&a, &b, z, line_width, line_width);
            self.overlay.push(Instance::new(&mat, &t, [1.0, 1.0, 1.0], true));
        }
        for (i, target) in scenario.graph().containment_targets(&leaders).into_iter().enumerate() {
            let colour = marker_colour(i).map(|c| c as f32 / 255.0);
            let arm = 3.0 * line_width;
            for d in [Vector2::new(arm, arm), Vector2::new(arm, -arm)] {
                let (mat, t) = planar_box(&(target - d), &(target + d), z, line_width, line_width);
                self.overlay.push(Instance::new(&mat, &t, colour, true));
            }
        }
        self
    }
}

/// Triangle list of a unit mesh (counter-clockwise seen from outside).
pub fn mesh_vertices(mesh: Mesh) -> Vec<Vertex> {
    match mesh {
        Mesh::Cube => cube(),
        Mesh::Cylinder => cylinder(48),
        Mesh::CylinderCoarse => cylinder(24),
        Mesh::Sphere => sphere(48, 24),
    }
}

/// Pieces a link's long axis is cut into for views through a lens: a lens
/// bends straight edges, a vertex mapping only moves corners, so a link (a
/// cube stretched along x) is cut across its length; its short
/// cross-section bends by far less than a pixel. The outline test
/// (tests/gpu/lens.rs) holds the chord error left under half a pixel.
pub const LENS_PIECES: usize = 24;

/// The same for posts and joints (cylinders along z), a few centimetres
/// long: their 24- or 48-gon rings already follow the bend.
pub const LENS_CYLINDER_PIECES: usize = 2;

/// [`mesh_vertices`] cut for views through a lens ([`LENS_PIECES`],
/// [`LENS_CYLINDER_PIECES`]).
pub fn lens_mesh_vertices(mesh: Mesh) -> Vec<Vertex> {
    match mesh {
        Mesh::Cube => cube_cut(LENS_PIECES),
        Mesh::Cylinder => cylinder_cut(48, LENS_CYLINDER_PIECES),
        Mesh::CylinderCoarse => cylinder_cut(24, LENS_CYLINDER_PIECES),
        Mesh::Sphere => sphere(48, 24),
    }
}

fn push_tri(out: &mut Vec<Vertex>, p: [Vector3<f64>; 3], n: [Vector3<f64>; 3]) {
    for k in 0..3 {
        out.push(Vertex {
            position: [p[k][0] as f32, p[k][1] as f32, p[k][2] as f32],
            normal: [n[k][0] as f32, n[k][1] as f32, n[k][2] as f32],
        });
    }
}

fn cube() -> Vec<Vertex> {
    let mut out = Vec::with_capacity(36);
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let n = Vector3::from_fn(|k, _| if k == axis { sign } else { 0.0 });
            let (u, v) = (
                Vector3::from_fn(|k, _| if k == (axis + 1) % 3 { 0.5 } else { 0.0 }),
                Vector3::from_fn(|k, _| if k == (axis + 2) % 3 { 0.5 } else { 0.0 }),
            );
            let c = 0.5 * n;
            let (mut a, mut b) = (u, v);
            if sign < 0.0 {
                std::mem::swap(&mut a, &mut b);
            }
            let q = [c - a - b, c + a - b, c + a + b, c - a + b];
            push_tri(&mut out, [q[0], q[1], q[2]], [n; 3]);
            push_tri(&mut out, [q[0], q[2], q[3]], [n; 3]);
        }
    }
    out
}

/// The unit cube with each face cut into `pieces` strips across x.
fn cube_cut(pieces: usize) -> Vec<Vertex> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let n = Vector3::from_fn(|k, _| if k == axis { sign } else { 0.0 });
            let (mut a_axis, mut b_axis) = ((axis + 1) % 3, (axis + 2) % 3);
            if sign < 0.0 {
                std::mem::swap(&mut a_axis, &mut b_axis);
            }
            let unit = |k: usize| Vector3::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
            let (a, b) = (unit(a_axis), unit(b_axis));
            let cuts = |k: usize| if k == 0 { pieces } else { 1 };
            let (na, nb) = (cuts(a_axis), cuts(b_axis));
            let c = 0.5 * n;
            let at = |i: usize, j: usize| c + a * (i as f64 / na as f64 - 0.5) + b * (j as f64 / nb as f64 - 0.5);
            for i in 0..na {
                for j in 0..nb {
                    let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                    push_tri(&mut out, [q[0], q[1], q[2]], [n; 3]);
                    push_tri(&mut out, [q[0], q[2], q[3]], [n; 3]);
                }
            }
        }
    }
    out
}

/// The unit cylinder (z from 0 to 1) with its side cut into `pieces`
/// rings along z.
fn cylinder_cut(segments: usize, pieces: usize) -> Vec<Vertex> {
    let mut out = Vec::new();
    let ring = |k: usize| {
        let phi = std::f64::consts::TAU * k as f64 / segments as f64;
        Vector3::new(phi.cos(), phi.sin(), 0.0)
    };
    let up = Vector3::z();
    for k in 0..segments {
        let (a, b) = (ring(k), ring(k + 1));
        for p in 0..pieces {
            let (z0, z1) = (up * (p as f64 / pieces as f64), up * ((p + 1) as f64 / pieces as f64));
            push_tri(&mut out, [a + z0, b + z0, b + z1], [a, b, b]);
            push_tri(&mut out, [a + z0, b + z1, a + z1], [a, b, a]);
        }
        push_tri(&mut out, [up, a + up, b + up], [up; 3]);
        push_tri(&mut out, [Vector3::zeros(), b, a], [-up; 3]);
    }
    out
}

fn cylinder(segments: usize) -> Vec<Vertex> {
    let mut out = Vec::new();
    let ring = |k: usize| {
        let phi = std::f64::consts::TAU * k as f64 / segments as f64;
        Vector3::new(phi.cos(), phi.sin(), 0.0)
    };
    let (up, top) = (Vector3::z(), Vector3::z());
    for k in 0..segments {
        let (a, b) = (ring(k), ring(k + 1));
        push_tri(&mut out, [a, b, b + top], [a, b, b]);
        push_tri(&mut out, [a, b + top, a + top], [a, b, a]);
        push_tri(&mut out, [top, a + top, b + top], [up; 3]);
        push_tri(&mut out, [Vector3::zeros(), b, a], [-up; 3]);
    }
    out
}

fn sphere(segments: usize, rings: usize) -> Vec<Vertex> {
    let mut out = Vec::new();
    let point = |i: usize, k: usize| {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        let phi = std::f64::consts::TAU * k as f64 / segments as f64;
        Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())
    };
    for i in 0..rings {
        for k in 0..segments {
            let (a, b, c, d) = (point(i, k), point(i + 1, k), point(i + 1, k + 1), point(i, k + 1));
            if i != 0 {
                push_tri(&mut out, [a, b, d], [a, b, d]);
            }
            if i + 1 != rings {
                push_tri(&mut out, [b, c, d], [b, c, d]);
            }
        }
    }
    out
}
