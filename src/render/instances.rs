//! The frame's per-draw data: the instance buffer (every group of
//! instances a draw takes, each range returned where its group is
//! written), the background rectangles of the views rendered as windows,
//! and the views' uniforms.

use std::ops::Range;

use super::camera;
use super::context::GpuContext;
use super::gpu_types::{BackgroundRect, Instance, ViewUniform};
use super::passes::{ViewPass, marker_in_camera};
use super::pipeline::{self, UNIFORM_STRIDE};
use super::scene::{Mesh, Scene};
use super::{Renderer, ViewSpec};
use crate::vision::image::Rect;

/// Labels of the per-frame vertex buffers.
pub(super) const INSTANCES: &str = "instances";
pub(super) const BACKGROUNDS: &str = "window backgrounds";

/// Where the instances one draw of a rectangle takes lie in the instance
/// buffer, group by group (an empty range: nothing of that group).
#[derive(Debug, Clone, Default)]
pub(super) struct Groups {
    pub cubes: Range<u32>,
    pub cylinders: Range<u32>,
    /// The marker spheres as meshes (the overview's).
    pub spheres: Range<u32>,
    /// The overview's hull and targets (cubes).
    pub overlay: Range<u32>,
}

impl Groups {
    /// The groups `mesh` draws, in a camera view or in the overview: the
    /// overview shows the fine cylinders, the overlay and the marker
    /// spheres as meshes; a camera view the coarse cylinders, its markers
    /// being impostors drawn apart ([`ViewGroups::markers`]).
    pub fn drawn_with(&self, mesh: Mesh, overview: bool) -> [&Range<u32>; 2] {
        const NOTHING: &Range<u32> = &(0..0);
        match mesh {
            Mesh::Cube => [&self.cubes, &self.overlay],
            Mesh::Cylinder if overview => [&self.cylinders, NOTHING],
            Mesh::CylinderCoarse if !overview => [&self.cylinders, NOTHING],
            Mesh::Sphere if overview => [&self.spheres, NOTHING],
            Mesh::Cylinder | Mesh::CylinderCoarse | Mesh::Sphere => [NOTHING, NOTHING],
        }
    }
}

/// Where one view's draws lie in the instance buffer.
#[derive(Debug, Clone)]
pub(super) struct ViewGroups {
    /// Per rectangle its pass draws, the meshes' instances.
    pub rects: Vec<Groups>,
    /// A camera view's markers that may touch a window, back to front.
    pub markers: Option<Range<u32>>,
}

/// A vector as a WGSL vec4 (w = 0).
fn vec4(v: &nalgebra::Vector3<f64>) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, 0.0]
}

/// The frame's instances as they are written, one group after another,
/// each group's range handed out as it is appended: no second pass has to
/// find the ranges again in the same order.
#[derive(Default)]
struct InstanceBuffer {
    all: Vec<Instance>,
}

/// The instances of `all` at `which`, as a group to push.
fn picked<'a>(all: &'a [Instance], which: &'a [usize]) -> impl Iterator<Item = Instance> + 'a {
    which.iter().map(|&i| all[i])
}

impl InstanceBuffer {
    fn push(&mut self, group: impl IntoIterator<Item = Instance>) -> Range<u32> {
        let start = self.all.len() as u32;
        self.all.extend(group);
        start..self.all.len() as u32
    }
}

impl Renderer {
    /// Writes the frame's instances, in one write (each write is a staging
    /// copy of its own), and returns where each view's draws lie: for a
    /// view that draws every instance (the overview), the scene's cubes,
    /// cylinders, spheres and overlay, written once however many such
    /// views there are (a frame of camera views writes none of them); for
    /// a camera view, per rectangle it draws the cubes and cylinders that
    /// may touch it, and its markers that may touch a window sorted back to
    /// front (the impostors blend over what is behind them), as `passes`
    /// planned.
    pub(super) fn upload_instances(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        views: &[ViewSpec],
        passes: &[Option<ViewPass>],
    ) -> Vec<Option<ViewGroups>> {
        let mut buffer = InstanceBuffer::default();
        let mut every: Option<Groups> = None;
        let mut layout = Vec::with_capacity(passes.len());
        for (pass, spec) in passes.iter().zip(views) {
            let Some(pass) = pass else {
                layout.push(None);
                continue;
            };
            let Some(culled) = pass.instances.as_ref() else {
                let every = every.get_or_insert_with(|| Groups {
                    cubes: buffer.push(scene.cubes.iter().copied()),
                    cylinders: buffer.push(scene.cylinders.iter().copied()),
                    spheres: buffer.push(scene.spheres.iter().copied()),
                    overlay: buffer.push(scene.overlay.iter().copied()),
                });
                layout.push(Some(ViewGroups {
                    rects: vec![every.clone(); pass.drawn.len()],
                    markers: None,
                }));
                continue;
            };
            let rects = culled
                .rects
                .iter()
                .map(|r| Groups {
                    cubes: buffer.push(picked(&scene.cubes, &r.cubes)),
                    cylinders: buffer.push(picked(&scene.cylinders, &r.cylinders)),
                    ..Groups::default()
                })
                .collect();
            // Each marker's distance once, not once per comparison.
            let depth: Vec<f64> = scene
                .spheres
                .iter()
                .map(|m| marker_in_camera(&spec.view, m).0.norm())
                .collect();
            let mut order: Vec<usize> = (0..scene.spheres.len()).filter(|&i| culled.markers[i]).collect();
            order.sort_by(|&a, &b| depth[b].total_cmp(&depth[a]));
            layout.push(Some(ViewGroups {
                rects,
                markers: Some(buffer.push(order.iter().map(|&i| scene.spheres[i]))),
            }));
        }
        pipeline::write_vertices(ctx, &mut self.instances, INSTANCES, &buffer.all);
        layout
    }

    /// Writes the background rectangles of the views rendered as windows
    /// and returns where each view's lie; keeps [`Renderer::stale`] up to
    /// date, pass by pass in the order they run. A view drawn to
    /// [`WindowFidelity::Markers`] gets background where its target is
    /// stale and where it draws the scene (grey elsewhere, its windows are
    /// all grey but there); any other, over its windows.
    pub(super) fn upload_backgrounds(
        &mut self,
        ctx: &GpuContext,
        windows: &[Vec<Rect>],
        passes: &[Option<ViewPass>],
    ) -> Vec<Option<Range<u32>>> {
        let (w, h) = (self.width as f64, self.height as f64);
        let rect = |r: &Rect| BackgroundRect {
            // Framebuffer y runs down, normalised device y up.
            ndc: [
                (2.0 * r.x as f64 / w - 1.0) as f32,
                (1.0 - 2.0 * r.y as f64 / h) as f32,
                (2.0 * r.right() as f64 / w - 1.0) as f32,
                (1.0 - 2.0 * r.bottom() as f64 / h) as f32,
            ],
        };
        // At more than one sample per pixel every pass draws into the one
        // multisampled target.
        let shared = self.targets.msaa_colour.is_some();
        let mut all: Vec<BackgroundRect> = Vec::new();
        let ranges = passes
            .iter()
            .zip(windows)
            .enumerate()
            .map(|(k, (pass, rects))| {
                let pass = pass.as_ref()?;
                let stale = &mut self.stale[if shared { 0 } else { k }];
                let range = (!pass.whole).then(|| {
                    let start = all.len() as u32;
                    if pass.markers_only {
                        let covered = |r: &Rect| pass.drawn.iter().any(|d| d.contains(r));
                        all.extend(stale.iter().filter(|r| !covered(r)).map(rect));
                        all.extend(pass.drawn.iter().map(rect));
                    } else {
                        all.extend(rects.iter().map(rect));
                    }
                    start..all.len() as u32
                });
                stale.clone_from(&pass.coloured);
                range
            })
            .collect();
        pipeline::write_vertices(ctx, &mut self.backgrounds, BACKGROUNDS, &all);
        ranges
    }

    /// Writes each view's matrices and intrinsics at its uniform offset.
    pub(super) fn upload_uniforms(&self, ctx: &GpuContext, views: &[ViewSpec]) {
        let mut bytes = vec![0u8; UNIFORM_STRIDE as usize * views.len()];
        for (k, v) in views.iter().enumerate() {
            let uniform = ViewUniform {
                proj: camera::to_gpu(&v.proj),
                view: camera::to_gpu(&v.view),
                intrinsics: v
                    .pinhole
                    .map_or([0.0; 4], |i| [i.focal_px as f32, i.cx as f32, i.cy as f32, 1.0]),
                lens: v.lens.map_or([0.0; 4], |d| [d.k1, d.k2, d.p1, d.p2].map(|c| c as f32)),
                lens_k3: [
                    v.lens.map_or(0.0, |d| d.k3 as f32),
                    if v.lens.is_some() { 1.0 } else { 0.0 },
                    0.0,
                    0.0,
                ],
                rolling: v.rolling.map_or([0.0; 4], |r| {
                    let [first, last] = r.shutter.readout(self.height);
                    [r.shutter.line_time_s, r.shutter.centre_row, first, last].map(|x| x as f32)
                }),
                camera_origin: v.rolling.map_or([0.0; 4], |r| vec4(&r.origin)),
                camera_velocity: v.rolling.map_or([0.0; 4], |r| vec4(&r.motion.origin_velocity)),
                camera_omega: v.rolling.map_or([0.0; 4], |r| vec4(&r.motion.angular_velocity)),
            };
            let at = k * UNIFORM_STRIDE as usize;
            bytes[at..at + std::mem::size_of::<ViewUniform>()].copy_from_slice(bytemuck::bytes_of(&uniform));
        }
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, &bytes);
    }
}
