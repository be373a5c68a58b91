//! Headless wgpu rendering of every follower's stereo pair and of an
//! overview of the plane.
//!
//! Setup apart from work, as in wgpu's examples: [`GpuContext`] once per
//! process, a [`Renderer`] once per image size and view count (pipelines,
//! meshes, targets and staging buffers all made up front, in
//! [`pipeline`]), then per camera frame one instance upload, one pass per
//! view, all in one command submission, one mapped readback:
//! [`Renderer::render`], or in steps ([`Renderer::draw`],
//! [`Renderer::start_readback`], [`Renderer::finish_window_readback`]) so that the
//! CPU can work while the GPU draws. Every layout the GPU reads is a typed
//! struct of [`gpu_types`].

pub mod camera;
pub mod context;
mod footprint;
pub mod gpu_types;
pub mod moments;
mod pipeline;
pub mod scene;

use std::ops::Range;

use nalgebra::Matrix4;

pub use context::GpuContext;
pub use footprint::{MarkerReach, marker_reach};
pub use scene::Scene;

use crate::error::{Error, Result};
use crate::scenario::{RenderOptions, Scenario};
use crate::vision::image::{Image, Rect, ViewRgba, WindowRgba, copy_whole_views, merge_touching};
use crate::vision::lens::Distortion;
use crate::world::WorldSnapshot;
use footprint::Footprint;
use gpu_types::{BackgroundRect, Instance, ViewUniform};
use pipeline::{MeshBuffer, ScenePipelines, Targets, UNIFORM_STRIDE, ViewUniforms};
use scene::Mesh;

/// Colour format of every target: 8-bit linear RGBA, so a palette colour
/// is written exactly as given.
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// One view to render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSpec {
    /// World → camera frame.
    pub view: Matrix4<f64>,
    /// Camera frame → clip space.
    pub proj: Matrix4<f64>,
    /// The pinhole intrinsics of a camera view (markers drawn as exact
    /// impostors), or `None` for the orthographic overview (markers drawn
    /// as meshes, and the overlay too).
    pub pinhole: Option<crate::vision::camera::Intrinsics>,
    /// The camera's lens, where it has one (pinhole views only): markers,
    /// meshes and culling bounds then go through it.
    pub lens: Option<Distortion>,
}

/// Labels of the per-frame vertex buffers.
const INSTANCES: &str = "instances";
const BACKGROUNDS: &str = "window backgrounds";

/// Which pixels of a view rendered as windows must be those of the whole
/// view ([`Renderer::draw_windows`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowFidelity {
    /// Every pixel of every window.
    EveryPixel,
    /// In a pinhole view, the pixels each marker may cover (its
    /// [`marker_reach`]), with whatever lies in front of it and behind it;
    /// the rest of a window is background where the whole view may show
    /// an arm or a post: both exactly grey (r = g = b), which the
    /// extractor labels nothing and gives coverage exactly 0. Views through
    /// a lens are drawn to [`WindowFidelity::EveryPixel`] (no reach is
    /// bounded there).
    Markers,
}

/// Where each group of a frame's instances lies in the instance buffer.
struct InstanceRanges {
    cubes: Range<u32>,
    cylinders: Range<u32>,
    spheres: Range<u32>,
    /// The overview's hull and targets (cubes).
    overlay: Range<u32>,
    /// Per pinhole view, in order, its markers sorted back to front.
    markers: Vec<Range<u32>>,
}

impl InstanceRanges {
    /// The groups `mesh` draws in a pinhole view or in the overview: the
    /// overview shows the overlay and the marker spheres as meshes, the
    /// camera views the coarse cylinders and the markers as impostors.
    fn drawn_with(&self, mesh: Mesh, overview: bool) -> [Option<&Range<u32>>; 2] {
        match mesh {
            Mesh::Cube if overview => [Some(&self.cubes), Some(&self.overlay)],
            Mesh::Cube => [Some(&self.cubes), None],
            Mesh::Cylinder if overview => [Some(&self.cylinders), None],
            Mesh::CylinderCoarse if !overview => [Some(&self.cylinders), None],
            Mesh::Cylinder | Mesh::CylinderCoarse => [None, None],
            Mesh::Sphere if overview => [Some(&self.spheres), None],
            Mesh::Sphere => [None, None],
        }
    }
}

/// Renders `views` views of `width` × `height` per call.
pub struct Renderer {
    width: u32,
    height: u32,
    views: usize,
    pipelines: ScenePipelines,
    /// The unit meshes every instance refers to, uploaded once.
    meshes: Vec<MeshBuffer>,
    /// The same, cut finely for views through a lens.
    lens_meshes: Vec<MeshBuffer>,
    /// Per-frame instances; grown when a scene needs more room.
    instances: wgpu::Buffer,
    /// Per-frame background rectangles of the views rendered as windows;
    /// grown when a frame needs more room.
    backgrounds: wgpu::Buffer,
    /// Per colour target (each view's own at one sample per pixel, else
    /// the one multisampled target), where it may hold a colour that is
    /// not grey: the reach of every marker drawn into it since it was last
    /// set to background there (all of it where a reach is not bounded).
    /// A view rendered to [`WindowFidelity::Markers`] sets it back to
    /// background there, and leaves the rest as it is: grey.
    stale: Vec<Vec<Rect>>,
    uniforms: ViewUniforms,
    targets: Targets,
    /// The windows of each view the last draw rendered (the whole view,
    /// or none, or some rectangles of it).
    drawn: Vec<Vec<Rect>>,
    /// The copy into the staging buffer submitted and not yet mapped, if
    /// any, and where each view's windows lie in it.
    readback: Option<(context::PendingMap, ReadbackLayout)>,
    /// Host copies for [`Renderer::render`], reused from frame to frame.
    images: Vec<Image>,
}

impl Renderer {
    /// Builds the pipelines, meshes and targets. Sizes and the sample count
    /// are checked against the adapter: a bad one is an input error.
    pub fn new(ctx: &GpuContext, width: u32, height: u32, views: usize, options: &RenderOptions) -> Result<Self> {
        pipeline::check_support(ctx, width, height, views, options.msaa)?;
        let device = &ctx.device;
        let pipelines = ScenePipelines::new(device, options.msaa);
        let renderer = Self {
            width,
            height,
            views,
            meshes: pipeline::upload_meshes(ctx, false),
            lens_meshes: pipeline::upload_meshes(ctx, true),
            instances: pipeline::vertex_buffer(device, INSTANCES, 256 * std::mem::size_of::<Instance>() as u64),
            backgrounds: pipeline::vertex_buffer(
                device,
                BACKGROUNDS,
                64 * std::mem::size_of::<BackgroundRect>() as u64,
            ),
            // New targets are zeroed: black, grey.
            stale: vec![Vec::new(); if options.msaa > 1 { 1 } else { views }],
            uniforms: ViewUniforms::new(device, &pipelines.bind_layout, views),
            targets: Targets::new(device, width, height, views, options.msaa),
            pipelines,
            drawn: Vec::new(),
            readback: None,
            images: Vec::new(),
        };
        ctx.take_error()?;
        Ok(renderer)
    }

    /// Renders `scene` once per view, in one submission, and reads the
    /// images back into host images (at most the renderer's view count).
    pub fn render(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<&[Image]> {
        self.draw(ctx, scene, views)?;
        self.start_readback(ctx, views.len());
        let mut images = std::mem::take(&mut self.images);
        let copied = self.finish_window_readback(ctx, |views| copy_whole_views(&mut images, views));
        self.images = images;
        copied?;
        Ok(&self.images[..views.len()])
    }

    /// Renders every view whole without reading anything back: the images
    /// stay on the GPU (for [`moments::GpuMoments`], or for
    /// [`Renderer::start_readback`] later, while the CPU does other work).
    pub fn draw(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<()> {
        let whole = vec![vec![Rect::full(self.width, self.height)]; views.len()];
        self.draw_windows(ctx, scene, views, &whole, WindowFidelity::EveryPixel)
    }

    /// Renders only `windows[k]` of view k (disjoint rectangles; none: the
    /// view is not rendered at all), to `fidelity`. The scene is drawn,
    /// scissored, only where the windows' pixels must be the whole view's;
    /// there they are exactly those, as the scissor test only discards
    /// fragments outside it. What is outside the windows is never read.
    pub fn draw_windows(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        views: &[ViewSpec],
        windows: &[Vec<Rect>],
        fidelity: WindowFidelity,
    ) -> Result<()> {
        assert!(views.len() <= self.views, "more views than the renderer was built for");
        assert_eq!(views.len(), windows.len(), "one window list per view");
        let passes = self.passes(scene, views, windows, fidelity);
        let (ranges, culled) = self.upload_instances(ctx, scene, views, &passes);
        let backgrounds = self.upload_backgrounds(ctx, windows, &passes);
        self.upload_uniforms(ctx, views);
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        self.encode_passes(&mut encoder, views, &ranges, &passes, &culled, &backgrounds);
        ctx.queue.submit([encoder.finish()]);
        self.drawn.clear();
        self.drawn.extend_from_slice(windows);
        Ok(())
    }

    /// Submits the copy of the windows of the first `views` views of the
    /// last draw into the staging buffer and asks for it mapped, without
    /// waiting: [`Renderer::finish_window_readback`] waits. Once this is submitted
    /// the next frame may be drawn: the queue runs the copy first.
    pub fn start_readback(&mut self, ctx: &GpuContext, views: usize) {
        let layout = ReadbackLayout::new(&self.drawn[..views]);
        if layout.size > self.targets.staging.size() {
            self.targets.staging = pipeline::staging_buffer(&ctx.device, layout.size);
        }
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        self.encode_copies(&mut encoder, &layout);
        let submission = ctx.queue.submit([encoder.finish()]);
        assert!(
            self.readback.is_none(),
            "a readback is already in flight: finish it before starting another"
        );
        let pending = ctx.map_after(&self.targets.staging, layout.size.max(4), submission);
        self.readback = Some((pending, layout));
    }

    /// Waits for the readback [`Renderer::start_readback`] submitted and
    /// hands `read` each view's windows where they lie, in the mapped
    /// staging buffer (rows padded to the copy alignment).
    pub fn finish_window_readback<R>(
        &mut self,
        ctx: &GpuContext,
        read: impl FnOnce(&[ViewRgba<'_>]) -> R,
    ) -> Result<R> {
        let (pending, layout) = self
            .readback
            .take()
            .expect("finish_window_readback without a readback in flight");
        let (width, height) = (self.width, self.height);
        pending.read(ctx, |data| {
            let views: Vec<ViewRgba<'_>> = layout
                .views
                .iter()
                .map(|windows| ViewRgba {
                    width,
                    height,
                    windows: windows
                        .iter()
                        .map(|w| WindowRgba {
                            rect: w.rect,
                            stride: w.bytes_per_row as usize,
                            data: &data[w.offset as usize
                                ..(w.offset + w.bytes_per_row as u64 * w.rect.height as u64) as usize],
                        })
                        .collect(),
                })
                .collect();
            read(&views)
        })
    }

    /// Renders as [`Renderer::render`] and waits for the GPU, but reads
    /// nothing back (what `bench` times as the cost of rendering alone).
    pub fn render_without_readback(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<()> {
        self.draw(ctx, scene, views)?;
        ctx.wait(None)
    }

    /// Writes the frame's instances: cubes, cylinders, spheres, overlay,
    /// then each pinhole view's markers sorted back to front (the
    /// impostors blend over what is behind them), then for each view
    /// rendered as windows, the cubes and the cylinders that may touch
    /// each rectangle it draws and the markers that may touch any window
    /// (`passes`), so that each is one draw.
    fn upload_instances(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        views: &[ViewSpec],
        passes: &[Option<ViewPass>],
    ) -> (InstanceRanges, Vec<Option<ViewDraws>>) {
        // Per pinhole view, its markers' indices from back to front.
        let order: Vec<Option<Vec<usize>>> = views
            .iter()
            .map(|v| {
                v.pinhole?;
                let depth = |i: &Instance| marker_in_camera(&v.view, i).0.norm();
                let mut order: Vec<usize> = (0..scene.spheres.len()).collect();
                order.sort_by(|&a, &b| depth(&scene.spheres[b]).total_cmp(&depth(&scene.spheres[a])));
                Some(order)
            })
            .collect();
        let sorted: Vec<Vec<Instance>> = order
            .iter()
            .flatten()
            .map(|o| o.iter().map(|&i| scene.spheres[i]).collect())
            .collect();
        let picked = |all: &[Instance], which: &[usize]| which.iter().map(|&i| all[i]).collect::<Vec<Instance>>();
        let culled_groups: Vec<Vec<Instance>> = passes
            .iter()
            .zip(&order)
            .filter_map(|(p, o)| Some((p.as_ref()?.instances.as_ref()?, o.as_ref()?)))
            .flat_map(|(view, order)| {
                let markers: Vec<usize> = order.iter().copied().filter(|&i| view.markers[i]).collect();
                view.rects
                    .iter()
                    .flat_map(|r| [picked(&scene.cubes, &r.cubes), picked(&scene.cylinders, &r.cylinders)])
                    .chain([picked(&scene.spheres, &markers)])
            })
            .collect();
        let groups = [&scene.cubes, &scene.cylinders, &scene.spheres, &scene.overlay]
            .into_iter()
            .chain(&sorted)
            .chain(&culled_groups);
        let total = groups.clone().map(Vec::len).sum::<usize>();
        // One write: each write is a staging copy of its own.
        let mut all: Vec<Instance> = Vec::with_capacity(total);
        let mut ranges = groups.map(|g| {
            let range = all.len() as u32..(all.len() + g.len()) as u32;
            all.extend_from_slice(g);
            range
        });
        let mut next = || {
            ranges
                .next()
                .expect("four groups, one per pinhole view, two per rectangle drawn and one per culled view")
        };
        let instance_ranges = InstanceRanges {
            cubes: next(),
            cylinders: next(),
            spheres: next(),
            overlay: next(),
            markers: (0..sorted.len()).map(|_| next()).collect(),
        };
        let culled = passes
            .iter()
            .map(|pass| {
                let view = pass.as_ref()?.instances.as_ref()?;
                Some(ViewDraws {
                    rects: view
                        .rects
                        .iter()
                        .map(|_| RectDraws {
                            cubes: next(),
                            cylinders: next(),
                        })
                        .collect(),
                    markers: next(),
                })
            })
            .collect();
        pipeline::write_vertices(ctx, &mut self.instances, INSTANCES, &all);
        (instance_ranges, culled)
    }

    /// Writes the background rectangles of the views rendered as windows
    /// and returns where each view's lie; keeps [`Renderer::stale`] up to
    /// date, pass by pass in the order they run. A view drawn to
    /// [`WindowFidelity::Markers`] gets background where its target is
    /// stale and where it draws the scene (grey elsewhere, its windows are
    /// all grey but there); any other, over its windows.
    fn upload_backgrounds(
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
    fn upload_uniforms(&self, ctx: &GpuContext, views: &[ViewSpec]) {
        let mut bytes = vec![0u8; UNIFORM_STRIDE as usize * views.len()];
        for (k, v) in views.iter().enumerate() {
            let uniform = ViewUniform {
                proj: camera::to_gpu(&v.proj),
                view: camera::to_gpu(&v.view),
                intrinsics: v
                    .pinhole
                    .map_or([0.0; 4], |i| [i.focal_px as f32, i.cx as f32, i.cy as f32, 1.0]),
                lens: v.lens.map_or([0.0; 4], |d| [d.k1, d.k2, d.p1, d.p2].map(|c| c as f32)),
                lens_k3: [v.lens.map_or(0.0, |d| d.k3 as f32), 0.0, 0.0, 0.0],
            };
            let at = k * UNIFORM_STRIDE as usize;
            bytes[at..at + std::mem::size_of::<ViewUniform>()].copy_from_slice(bytemuck::bytes_of(&uniform));
        }
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, &bytes);
    }

    /// What each view's pass draws (`None`: the view is not rendered): the
    /// rectangles where the scene is drawn and, in a camera view, the
    /// instances that may touch each (by their [`footprint`]s; the
    /// markers, those that may touch a window, in a pinhole view by their
    /// [`marker_reach`], the bound the tracker renders full views by).
    /// Leaving out an instance that touches no pixel of a rectangle
    /// changes no pixel of it; what is saved is the work of the instances
    /// elsewhere (behind the camera, out of the rectangle), which, repeated
    /// for every rectangle, costs more than the rectangles' pixels on
    /// llvmpipe (and ~7 % of a whole view's rendering). The overview draws
    /// every instance.
    fn passes(
        &self,
        scene: &Scene,
        views: &[ViewSpec],
        windows: &[Vec<Rect>],
        fidelity: WindowFidelity,
    ) -> Vec<Option<ViewPass>> {
        let full = Rect::full(self.width, self.height);
        views
            .iter()
            .zip(windows)
            .map(|(spec, rects)| {
                if rects.is_empty() {
                    return None;
                }
                let whole = *rects == [full];
                let everything = |instances| ViewPass {
                    whole,
                    drawn: rects.clone(),
                    markers_only: false,
                    instances,
                    coloured: vec![full],
                };
                let Some(intr) = spec.pinhole else {
                    return Some(everything(None));
                };
                if spec.lens.is_some() {
                    // Where a marker may colour the target is not bounded
                    // here: the whole view.
                    return Some(everything(Some(self.culled(scene, spec, &intr, rects, rects, None))));
                }
                let reaches: Vec<MarkerReach> = scene
                    .spheres
                    .iter()
                    .map(|m| {
                        let (centre, radius) = marker_in_camera(&spec.view, m);
                        marker_reach(&centre, radius, &intr)
                    })
                    .collect();
                let touching: Vec<bool> = reaches.iter().map(|r| rects.iter().any(|w| r.touches(w))).collect();
                let coloured = reaches
                    .iter()
                    .zip(&touching)
                    .filter(|(_, t)| **t)
                    .filter_map(|(r, _)| r.pixels_in(&full))
                    .collect();
                let markers_only = !whole && fidelity == WindowFidelity::Markers;
                let (drawn, coloured) = if markers_only {
                    let at_markers = rects.iter().flat_map(|w| reaches.iter().filter_map(|r| r.pixels_in(w)));
                    (merge_touching(at_markers.collect()), coloured)
                } else if whole {
                    (rects.clone(), coloured)
                } else {
                    // Every pixel of its windows is drawn, and what its
                    // markers colour outside them is not tracked.
                    (rects.clone(), vec![full])
                };
                let instances = self.culled(scene, spec, &intr, rects, &drawn, Some(touching));
                Some(ViewPass {
                    whole,
                    drawn,
                    markers_only,
                    instances: Some(instances),
                    coloured,
                })
            })
            .collect()
    }

    /// The instances of a camera view with `intr` that may touch each
    /// rectangle of `drawn`, and the markers that may touch a window
    /// (given: `markers`, by their reach; else, through a lens, by the
    /// footprint of the box around the ball).
    fn culled(
        &self,
        scene: &Scene,
        spec: &ViewSpec,
        intr: &crate::vision::camera::Intrinsics,
        windows: &[Rect],
        drawn: &[Rect],
        markers: Option<Vec<bool>>,
    ) -> ViewInstances {
        let bounds_of = |kind: Mesh| {
            self.meshes
                .iter()
                .find(|m| m.kind == kind)
                .expect("every unit mesh is uploaded")
                .bounds
        };
        // What is drawn lies in this box; an instance whose ball is apart
        // from it needs no footprint (in a pinhole view).
        let around = drawn.iter().copied().reduce(|a, b| a.union(&b));
        let bounds = |instances: &[Instance], b: [[f64; 3]; 2], rects: &[Rect]| -> Vec<Footprint> {
            instances
                .iter()
                .map(|i| match around {
                    Some(r) if spec.lens.is_none() && footprint::surely_apart(&spec.view, intr, i, b, &r) => {
                        Footprint::nothing()
                    }
                    _ => footprint::footprint(&spec.view, intr, spec.lens.as_ref(), i, b, rects),
                })
                .collect()
        };
        let markers = markers.unwrap_or_else(|| {
            bounds(&scene.spheres, [[-1.0; 3], [1.0; 3]], windows)
                .iter()
                .map(|m| windows.iter().any(|r| m.touches(r)))
                .collect()
        });
        let cubes = bounds(&scene.cubes, bounds_of(Mesh::Cube), drawn);
        let cylinders = bounds(&scene.cylinders, bounds_of(Mesh::CylinderCoarse), drawn);
        ViewInstances {
            rects: drawn
                .iter()
                .map(|rect| RectInstances {
                    cubes: footprint::touching(&cubes, rect),
                    cylinders: footprint::touching(&cylinders, rect),
                })
                .collect(),
            markers,
        }
    }

    /// One pass per view rendered. A view rendered whole is cleared and
    /// drawn. A view rendered as windows gets its background rectangles,
    /// then per rectangle it draws, scissored to it, the meshes, then once
    /// (pinhole views) the marker impostors.
    fn encode_passes(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        views: &[ViewSpec],
        ranges: &InstanceRanges,
        passes: &[Option<ViewPass>],
        culled: &[Option<ViewDraws>],
        backgrounds: &[Option<Range<u32>>],
    ) {
        let bg = scene::BACKGROUND;
        let targets = &self.targets;
        let mut markers = ranges.markers.iter();
        for (k, spec) in views.iter().enumerate() {
            let markers = if spec.pinhole.is_some() {
                Some(markers.next().expect("a marker group per pinhole view"))
            } else {
                None
            };
            let Some(view_pass) = &passes[k] else {
                continue;
            };
            let (view, resolve_target) = match &targets.msaa_colour {
                Some(ms) => (ms, Some(&targets.resolved_views[k])),
                None => (&targets.resolved_views[k], None),
            };
            let whole = view_pass.whole;
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load: if whole {
                            wgpu::LoadOp::Clear(wgpu::Color {
                                r: bg[0],
                                g: bg[1],
                                b: bg[2],
                                a: 1.0,
                            })
                        } else {
                            wgpu::LoadOp::Load
                        },
                        // Kept, even the multisampled samples after their
                        // resolve: a target discarded is zeroed whole by wgpu
                        // before the next pass that loads it (a window's).
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: if whole {
                            wgpu::LoadOp::Clear(1.0)
                        } else {
                            wgpu::LoadOp::Load
                        },
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.uniforms.bind_group, &[(k as u64 * UNIFORM_STRIDE) as u32]);
            if let Some(range) = backgrounds[k].clone().filter(|r| !r.is_empty()) {
                pass.set_pipeline(&self.pipelines.background);
                pass.set_vertex_buffer(0, self.backgrounds.slice(..));
                pass.draw(0..6, range);
            }
            let drawn = &view_pass.drawn;
            pass.set_vertex_buffer(1, self.instances.slice(..));
            let overview = spec.pinhole.is_none();
            let (mesh_pipeline, marker_pipeline, meshes) = match spec.lens {
                Some(_) => (
                    &self.pipelines.mesh_lens,
                    &self.pipelines.marker_lens,
                    &self.lens_meshes,
                ),
                None => (&self.pipelines.mesh, &self.pipelines.marker, &self.meshes),
            };
            // Stage by stage, one pipeline each (background, meshes,
            // markers): every change of pipeline, like every change of
            // scissor between draws, costs llvmpipe a validation and a copy
            // of its whole fragment state (33 kB).
            if !drawn.is_empty() {
                pass.set_pipeline(mesh_pipeline);
            }
            for (r, rect) in drawn.iter().enumerate() {
                if !whole {
                    pass.set_scissor_rect(rect.x, rect.y, rect.width, rect.height);
                }
                for mesh in meshes {
                    let groups = match &culled[k] {
                        Some(draws) => match mesh.kind {
                            Mesh::Cube => [Some(&draws.rects[r].cubes), None],
                            Mesh::CylinderCoarse => [Some(&draws.rects[r].cylinders), None],
                            Mesh::Cylinder | Mesh::Sphere => [None, None],
                        },
                        None => ranges.drawn_with(mesh.kind, overview),
                    };
                    for range in groups.into_iter().flatten() {
                        if !range.is_empty() {
                            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                            pass.draw(0..mesh.count, range.clone());
                        }
                    }
                }
            }
            if let Some(range) = markers {
                // Once per view, unscissored: a window's pixels get the
                // markers that may touch it, back to front, as they would
                // drawn rectangle by rectangle; what they draw elsewhere
                // is never read, and is tracked as stale.
                let range = culled[k].as_ref().map_or(range, |draws| &draws.markers);
                if !range.is_empty() {
                    pass.set_pipeline(marker_pipeline);
                    if !whole {
                        pass.set_scissor_rect(0, 0, self.width, self.height);
                    }
                    pass.draw(0..6, range.clone());
                }
            }
        }
    }

    /// Copies each window of the layout into the staging buffer.
    fn encode_copies(&self, encoder: &mut wgpu::CommandEncoder, layout: &ReadbackLayout) {
        for (k, windows) in layout.views.iter().enumerate() {
            for w in windows {
                encoder.copy_texture_to_buffer(
                    wgpu::TexelCopyTextureInfo {
                        texture: &self.targets.resolved[k],
                        mip_level: 0,
                        origin: wgpu::Origin3d {
                            x: w.rect.x,
                            y: w.rect.y,
                            z: 0,
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    wgpu::TexelCopyBufferInfo {
                        buffer: &self.targets.staging,
                        layout: wgpu::TexelCopyBufferLayout {
                            offset: w.offset,
                            bytes_per_row: Some(w.bytes_per_row),
                            rows_per_image: Some(w.rect.height),
                        },
                    },
                    wgpu::Extent3d {
                        width: w.rect.width,
                        height: w.rect.height,
                        depth_or_array_layers: 1,
                    },
                );
            }
        }
    }
}

/// A marker instance's centre in the camera frame of `view` (world →
/// camera) and its radius, as `vs_marker` takes them (the unit ball scaled
/// by the radius, in f32 as uploaded).
fn marker_in_camera(view: &Matrix4<f64>, marker: &Instance) -> (nalgebra::Vector3<f64>, f64) {
    let centre = (view * marker.to_world([0.0; 3]).push(1.0)).xyz();
    let radius = nalgebra::Vector3::from_fn(|k, _| marker.model[0][k] as f64).norm();
    (centre, radius)
}

/// What one view's pass draws.
struct ViewPass {
    /// Rendered whole: cleared, not given a background.
    whole: bool,
    /// Where the scene is drawn as in the whole view, each rectangle
    /// scissored: the whole view, its windows, or, where only the markers'
    /// pixels matter, the pixels its markers may cover in them.
    drawn: Vec<Rect>,
    /// Drawn to [`WindowFidelity::Markers`]: the rest of its windows is
    /// left grey.
    markers_only: bool,
    /// The instances that may touch `drawn` (`None`: every instance, the
    /// overview).
    instances: Option<ViewInstances>,
    /// Where the pass may leave a colour that is not grey (boxes of
    /// pixels): the reaches of the markers it draws, or the whole view.
    coloured: Vec<Rect>,
}

/// The scene's instances that may touch what a view draws.
struct ViewInstances {
    /// Per rectangle drawn.
    rects: Vec<RectInstances>,
    /// Whether each marker (index in `Scene::spheres`) may touch a window.
    markers: Vec<bool>,
}

/// The scene's cubes and cylinders that may touch one rectangle.
struct RectInstances {
    cubes: Vec<usize>,
    cylinders: Vec<usize>,
}

/// Where a view's own copies of those instances lie in the instance
/// buffer.
struct ViewDraws {
    rects: Vec<RectDraws>,
    /// Its markers, in the view's back-to-front order.
    markers: Range<u32>,
}

/// The same for one rectangle.
struct RectDraws {
    cubes: Range<u32>,
    cylinders: Range<u32>,
}

/// Where each window of a readback lies in the staging buffer.
struct ReadbackLayout {
    views: Vec<Vec<StagedWindow>>,
    /// Bytes used.
    size: u64,
}

struct StagedWindow {
    rect: Rect,
    offset: u64,
    /// The copy's row pitch: the window's row padded to the alignment.
    bytes_per_row: u32,
}

impl ReadbackLayout {
    /// The windows packed one after the other, each at an aligned offset.
    fn new(windows: &[Vec<Rect>]) -> Self {
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let mut size = 0u64;
        let views = windows
            .iter()
            .map(|rects| {
                rects
                    .iter()
                    .map(|&rect| {
                        let bytes_per_row = (4 * rect.width).div_ceil(align) * align;
                        let staged = StagedWindow {
                            rect,
                            offset: size,
                            bytes_per_row,
                        };
                        size += bytes_per_row as u64 * rect.height as u64;
                        staged
                    })
                    .collect()
            })
            .collect();
        Self { views, size }
    }
}

/// Robots are told apart in the images by their marker's colour: a
/// scenario with more robots than the palette has colours cannot be
/// measured from pixels (two robots would share a colour and the
/// extractor would mix them up), so it is refused.
pub fn check_distinct_colours(scenario: &Scenario) -> Result<()> {
    let n = scenario.robot_count();
    if n > scene::PALETTE.len() {
        return Err(Error::Unsupported(format!(
            "`{}` has {n} robots, but rendered frames tell robots apart by marker colour and the palette has {} \
             distinct colours: use --measure analytic, or at most {} robots",
            scenario.name(),
            scene::PALETTE.len(),
            scene::PALETTE.len()
        )));
    }
    Ok(())
}

/// All views of one camera frame plus the overview.
pub struct Frame {
    /// F1 left, F1 right, F2 left, …
    pub views: Vec<Image>,
    pub overview: Image,
}

/// The scene of `world` and every follower's left and right view of it
/// (F1 left, F1 right, …), as one frame renders them.
pub fn stereo_frame(scenario: &Scenario, world: &WorldSnapshot) -> (Scene, Vec<ViewSpec>) {
    let mut specs = camera::stereo_views(scenario.intrinsics(), scenario.mount().baseline, &world.cameras);
    for (k, spec) in specs.iter_mut().enumerate() {
        let lens = scenario.lens()[k % 2];
        spec.lens = (!lens.is_none()).then_some(lens);
    }
    (Scene::from_world(scenario, world), specs)
}

/// Renders every follower's stereo pair and the overview of `world`
/// (builds the renderers; for a loop, keep [`Renderer`]s instead).
pub fn render_frame(ctx: &GpuContext, scenario: &Scenario, world: &WorldSnapshot) -> Result<Frame> {
    check_distinct_colours(scenario)?;
    let intr = scenario.intrinsics();
    let (scene, specs) = stereo_frame(scenario, world);
    let mut stereo = Renderer::new(ctx, intr.width, intr.height, specs.len(), scenario.render())?;
    let views = stereo.render(ctx, &scene, &specs)?.to_vec();

    let opts = scenario.render();
    let overview = overview_camera(scenario, world);
    let scene = scene.with_overview_overlay(scenario, world, overview.pixel_size() * 2.0);
    let mut top = Renderer::new(ctx, opts.overview_width, opts.overview_height, 1, opts)?;
    let overview_image = top.render(ctx, &scene, &[overview.view_spec()])?[0].clone();
    Ok(Frame {
        views,
        overview: overview_image,
    })
}

/// The overview camera framing every base, elbow and tip with a margin.
pub fn overview_camera(scenario: &Scenario, world: &WorldSnapshot) -> camera::Overview {
    let points = world.robots.iter().flat_map(|r| {
        let e = crate::model::kinematics::elbow(scenario.arm(), &r.base, &r.q);
        [[r.base[0], r.base[1]], [e[0], e[1]], [r.marker[0], r.marker[1]]]
    });
    camera::Overview::fitting(
        scenario.render().overview_width,
        scenario.render().overview_height,
        points,
        0.08,
    )
}
