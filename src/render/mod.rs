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
mod encode;
mod footprint;
pub mod gpu_types;
mod instances;
pub mod moments;
mod passes;
mod pipeline;
mod readback;
pub mod scene;

use nalgebra::{Matrix4, Vector3};

pub use context::GpuContext;
pub use footprint::{MarkerReach, marker_reach, rolling_marker_reach};
pub use scene::Scene;

use crate::error::{Error, Result};
use crate::model::kinematics::CameraMotion;
use crate::scenario::{RenderOptions, Scenario};
use crate::vision::image::{Image, Rect, copy_whole_views};
use crate::vision::lens::Distortion;
use crate::vision::rolling::RollingShutter;
use crate::world::WorldSnapshot;
use gpu_types::{BackgroundRect, Instance};
use instances::{BACKGROUNDS, INSTANCES};
use pipeline::{MeshBuffer, ScenePipelines, Targets, ViewUniforms};
use readback::ReadbackLayout;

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
    /// A camera read by a rolling shutter (pinhole views only): each row is
    /// drawn as the scene was, relative to the camera, when it was read.
    pub rolling: Option<RollingView>,
}

/// What a rolling-shutter view needs besides its pose: when each row is
/// read, and how the camera moves over the readout (the scene's
/// instances carry their own motion, `Instance::motion`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingView {
    pub shutter: RollingShutter,
    /// The camera's optical centre in the world, m ...
    pub origin: Vector3<f64>,
    /// ... and how it moves (its own centre's velocity).
    pub motion: CameraMotion,
}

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
        let layout = self.upload_instances(ctx, scene, views, &passes);
        let backgrounds = self.upload_backgrounds(ctx, windows, &passes);
        self.upload_uniforms(ctx, views);
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        self.encode_passes(&mut encoder, views, &passes, &layout, &backgrounds);
        ctx.queue.submit([encoder.finish()]);
        self.drawn.clear();
        self.drawn.extend_from_slice(windows);
        Ok(())
    }

    /// Renders as [`Renderer::render`] and waits for the GPU, but reads
    /// nothing back (what `bench` times as the cost of rendering alone).
    pub fn render_without_readback(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<()> {
        self.draw(ctx, scene, views)?;
        ctx.wait(None)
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
    let baseline = scenario.mount().baseline;
    let mut specs = camera::stereo_views(scenario.intrinsics(), baseline, &world.cameras);
    for (k, spec) in specs.iter_mut().enumerate() {
        let lens = scenario.lens()[k % 2];
        spec.lens = (!lens.is_none()).then_some(lens);
        spec.rolling = scenario.rolling_shutter().map(|&shutter| {
            let (left, motion) = (&world.cameras[k / 2], &world.camera_motion[k / 2]);
            let origin = left.stereo_pair(baseline)[k % 2].origin;
            RollingView {
                shutter,
                origin,
                motion: motion.moved(&left.origin, &origin),
            }
        });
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
