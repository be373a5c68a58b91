//! Headless wgpu rendering of every follower's stereo pair and of an
//! overview of the plane.
//!
//! Setup apart from work, as in wgpu's examples: [`GpuContext`] once per
//! process, a [`Renderer`] once per image size and view count (pipelines,
//! meshes, targets and staging buffers all made up front), then per camera
//! frame one instance upload, one pass per view, all in one command
//! submission, one mapped readback: [`Renderer::render`], or in steps
//! ([`Renderer::draw`], [`Renderer::start_readback`],
//! [`Renderer::finish_readback`]) so that the CPU can work while the GPU
//! draws.

pub mod camera;
pub mod context;
pub mod moments;
pub mod scene;

use nalgebra::Matrix4;

pub use context::GpuContext;
pub use scene::Scene;

use crate::error::{Error, Result};
use crate::scenario::{RenderOptions, Scenario};
use crate::vision::image::{Image, ImageRgba, copy_views};
use crate::world::WorldSnapshot;
use scene::{Instance, Mesh, Vertex, mesh_vertices};

/// Colour format of every target: 8-bit linear RGBA, so a palette colour
/// is written exactly as given.
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// wgpu requires texture-to-buffer copies to have rows padded to 256 bytes.
const ROW_ALIGN: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
/// Per-view uniforms sit at multiples of this (≥ every adapter's
/// min_uniform_buffer_offset_alignment).
const UNIFORM_STRIDE: u64 = 256;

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
}

/// Bytes of the per-view uniform block (see `View` in scene.wgsl).
const VIEW_UNIFORM_SIZE: u64 = 144;

struct MeshBuffer {
    kind: Mesh,
    vertices: wgpu::Buffer,
    count: u32,
}

/// Renders `views` views of `width` × `height` per call.
pub struct Renderer {
    width: u32,
    height: u32,
    views: usize,
    /// Opaque instanced meshes, lit or emissive.
    mesh_pipeline: wgpu::RenderPipeline,
    /// Marker impostors with analytic coverage, blended over what is drawn.
    marker_pipeline: wgpu::RenderPipeline,
    /// The unit meshes every instance refers to, uploaded once.
    meshes: Vec<MeshBuffer>,
    /// Per-frame instances; grown when a scene needs more room.
    instances: wgpu::Buffer,
    instance_capacity: usize,
    /// Each view's matrices and intrinsics, at `UNIFORM_STRIDE` offsets,
    /// bound with a dynamic offset so one bind group serves every pass.
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// Multisampled colour target, reused by every pass of a frame (each
    /// pass resolves it into that view's own texture); `None` at 1×.
    msaa_colour: Option<wgpu::TextureView>,
    /// Depth target, reused by every pass (cleared at each).
    depth: wgpu::TextureView,
    /// The resolved image of each view, the source of the readback copy.
    resolved: Vec<wgpu::Texture>,
    resolved_views: Vec<wgpu::TextureView>,
    /// All views' padded rows, mapped once per frame.
    staging: wgpu::Buffer,
    padded_row: u32,
    /// The copy into `staging` submitted and not yet mapped, if any.
    readback: Option<(context::PendingMap, usize)>,
    /// Host copies for [`Renderer::render`], reused from frame to frame.
    images: Vec<Image>,
    /// The readback without its row padding, where rows are padded.
    unpadded: Vec<u8>,
}

impl Renderer {
    /// Builds the pipeline, meshes and targets. Sizes and the sample count
    /// are checked against the adapter: a bad one is an input error.
    pub fn new(ctx: &GpuContext, width: u32, height: u32, views: usize, options: &RenderOptions) -> Result<Self> {
        let limits = ctx.device.limits();
        let max = limits.max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(Error::Unsupported(format!(
                "image size {width}×{height} px: each side must be in 1..={max} on adapter `{}`",
                ctx.info.name
            )));
        }
        if views == 0 {
            return Err(Error::Unsupported("nothing to render: zero views".into()));
        }
        let msaa = options.msaa;
        let flags = ctx.adapter.get_texture_format_features(COLOUR_FORMAT).flags;
        let depth_flags = ctx.adapter.get_texture_format_features(DEPTH_FORMAT).flags;
        if !matches!(msaa, 1 | 2 | 4 | 8 | 16)
            || !flags.sample_count_supported(msaa)
            || !depth_flags.sample_count_supported(msaa)
        {
            let supported: Vec<String> = [1, 2, 4, 8, 16]
                .into_iter()
                .filter(|&n| flags.sample_count_supported(n) && depth_flags.sample_count_supported(n))
                .map(|n| n.to_string())
                .collect();
            return Err(Error::Unsupported(format!(
                "MSAA ×{msaa} is not supported on adapter `{}` ({:?}); supported: {}",
                ctx.info.name,
                ctx.info.backend,
                supported.join(", ")
            )));
        }
        let device = &ctx.device;

        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/scene.wgsl").into()),
        });
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("view"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(VIEW_UNIFORM_SIZE),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attrs =
            wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4];
        let instance_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Instance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &instance_attrs,
        };
        let pipeline = |label, vs, fs, buffers: &[Option<wgpu::VertexBufferLayout>], blend, cull_mode| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                // Meshes: back faces culled. They are closed and wound
                // counter-clockwise seen from outside (their linear parts
                // have positive determinants), so a back face is always
                // hidden; culling halves llvmpipe's triangle set-up (1.5 →
                // 1.1 ms per `paper` view) and changes only the few
                // silhouette pixels whose centres fall exactly on an edge,
                // which a back face used to take. Impostors: not culled, the
                // squares face the camera by construction.
                primitive: wgpu::PrimitiveState {
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: msaa,
                    mask: !0,
                    alpha_to_coverage_enabled: false,
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOUR_FORMAT,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = pipeline(
            "meshes",
            "vs_mesh",
            "fs_mesh",
            &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &vertex_attrs,
                }),
                Some(instance_layout.clone()),
            ],
            None,
            Some(wgpu::Face::Back),
        );
        // Coverage in alpha, composited "over" what is behind; markers are
        // drawn last and back to front, so overlaps blend correctly.
        let marker_pipeline = pipeline(
            "marker impostors",
            "vs_marker",
            "fs_marker",
            &[None, Some(instance_layout)],
            Some(wgpu::BlendState {
                color: wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::SrcAlpha,
                    dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                    operation: wgpu::BlendOperation::Add,
                },
                alpha: wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::One,
                    dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                    operation: wgpu::BlendOperation::Add,
                },
            }),
            None,
        );

        let meshes = [Mesh::Cube, Mesh::Cylinder, Mesh::CylinderCoarse, Mesh::Sphere]
            .into_iter()
            .map(|kind| {
                let data = mesh_vertices(kind);
                let vertices = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("unit mesh"),
                    size: std::mem::size_of_val(data.as_slice()) as u64,
                    usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                ctx.queue.write_buffer(&vertices, 0, bytemuck::cast_slice(&data));
                MeshBuffer {
                    kind,
                    vertices,
                    count: data.len() as u32,
                }
            })
            .collect();

        let instance_capacity = 256;
        let instances = Self::instance_buffer(device, instance_capacity);
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("view uniforms"),
            size: UNIFORM_STRIDE * views as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("view"),
            layout: &bind_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &uniforms,
                    offset: 0,
                    size: wgpu::BufferSize::new(VIEW_UNIFORM_SIZE),
                }),
            }],
        });

        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let target = |label, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let msaa_colour = (msaa > 1).then(|| {
            target(
                "msaa colour",
                COLOUR_FORMAT,
                msaa,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let depth = target("depth", DEPTH_FORMAT, msaa, wgpu::TextureUsages::RENDER_ATTACHMENT)
            .create_view(&Default::default());
        let resolved: Vec<wgpu::Texture> = (0..views)
            .map(|_| {
                target(
                    "resolved view",
                    COLOUR_FORMAT,
                    1,
                    // TEXTURE_BINDING: the GPU extraction reads it.
                    wgpu::TextureUsages::RENDER_ATTACHMENT
                        | wgpu::TextureUsages::COPY_SRC
                        | wgpu::TextureUsages::TEXTURE_BINDING,
                )
            })
            .collect();
        let resolved_views = resolved.iter().map(|t| t.create_view(&Default::default())).collect();
        let padded_row = (4 * width).div_ceil(ROW_ALIGN) * ROW_ALIGN;
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * height as u64 * views as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let renderer = Self {
            width,
            height,
            views,
            mesh_pipeline,
            marker_pipeline,
            meshes,
            instances,
            instance_capacity,
            uniforms,
            bind_group,
            msaa_colour,
            depth,
            resolved,
            resolved_views,
            staging,
            padded_row,
            readback: None,
            images: Vec::new(),
            unpadded: Vec::new(),
        };
        ctx.take_error()?;
        Ok(renderer)
    }

    fn instance_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("instances"),
            size: (capacity * std::mem::size_of::<Instance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Renders `scene` once per view, in one submission, and reads the
    /// images back into host images (at most the renderer's view count).
    pub fn render(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<&[Image]> {
        self.submit(ctx, scene, views, true)?;
        let mut images = std::mem::take(&mut self.images);
        let copied = self.finish_readback(ctx, |views| copy_views(&mut images, views));
        self.images = images;
        copied?;
        Ok(&self.images[..views.len()])
    }

    /// Renders without reading anything back: the images stay on the GPU
    /// (for [`moments::GpuMoments`], or for [`Renderer::start_readback`]
    /// later, while the CPU does other work).
    pub fn draw(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<()> {
        self.submit(ctx, scene, views, false)
    }

    /// Submits the copy of the first `views` images of the last
    /// [`Renderer::draw`] into the staging buffer and asks for it mapped,
    /// without waiting: [`Renderer::finish_readback`] waits. Once this is
    /// submitted the next frame may be drawn: the queue runs the copy
    /// first.
    pub fn start_readback(&mut self, ctx: &GpuContext, views: usize) {
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        self.encode_copies(&mut encoder, views);
        let submission = ctx.queue.submit([encoder.finish()]);
        self.map_staging(ctx, submission, views);
    }

    /// Waits for the readback [`Renderer::start_readback`] (or a render)
    /// submitted, and hands `read` the images where they lie, in the mapped
    /// staging buffer: not copied when rows need no padding (widths that
    /// are multiples of 64 px), else copied without it.
    pub fn finish_readback<R>(&mut self, ctx: &GpuContext, read: impl FnOnce(&[ImageRgba<'_>]) -> R) -> Result<R> {
        let (pending, views) = self
            .readback
            .take()
            .expect("finish_readback without a readback in flight");
        let (width, height) = (self.width, self.height);
        let (row, padded) = (4 * width as usize, self.padded_row as usize);
        let unpadded = &mut self.unpadded;
        pending.read(ctx, |data| {
            let mut bytes = data;
            if padded != row {
                unpadded.clear();
                unpadded.extend(data.chunks_exact(padded).flat_map(|r| &r[..row]));
                bytes = unpadded;
            }
            let images: Vec<ImageRgba<'_>> = bytes
                .chunks_exact(row * height as usize)
                .take(views)
                .map(|rgba| ImageRgba {
                    width,
                    height,
                    data: rgba,
                })
                .collect();
            read(&images)
        })
    }

    /// Renders as [`Renderer::render`] and waits for the GPU, but reads
    /// nothing back (what `bench` times as the cost of rendering alone).
    pub fn render_without_readback(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec]) -> Result<()> {
        self.draw(ctx, scene, views)?;
        ctx.wait(None)
    }

    /// Encodes and submits every view's pass, and with `readback` the
    /// copies of the resolved images into the staging buffer.
    fn submit(&mut self, ctx: &GpuContext, scene: &Scene, views: &[ViewSpec], readback: bool) -> Result<()> {
        assert!(views.len() <= self.views, "more views than the renderer was built for");
        let device = &ctx.device;

        // Instances: cubes, cylinders, spheres, overlay, then each pinhole
        // view's markers sorted back to front.
        let mut sorted: Vec<Vec<Instance>> = Vec::with_capacity(views.len());
        for v in views.iter().filter(|v| v.pinhole.is_some()) {
            let depth = |i: &Instance| {
                let t = i.model[3];
                (v.view * nalgebra::Vector4::new(t[0] as f64, t[1] as f64, t[2] as f64, 1.0))
                    .xyz()
                    .norm()
            };
            let mut markers = scene.spheres.clone();
            markers.sort_by(|a, b| depth(b).total_cmp(&depth(a)));
            sorted.push(markers);
        }
        let mut groups: Vec<&[Instance]> = vec![&scene.cubes, &scene.cylinders, &scene.spheres, &scene.overlay];
        groups.extend(sorted.iter().map(|m| m.as_slice()));
        let total: usize = groups.iter().map(|g| g.len()).sum();
        if total > self.instance_capacity {
            self.instance_capacity = total.next_power_of_two();
            self.instances = Self::instance_buffer(device, self.instance_capacity);
        }
        let mut ranges: Vec<std::ops::Range<u32>> = Vec::with_capacity(groups.len());
        let mut offset = 0usize;
        for g in &groups {
            if !g.is_empty() {
                let bytes = (offset * std::mem::size_of::<Instance>()) as u64;
                ctx.queue.write_buffer(&self.instances, bytes, bytemuck::cast_slice(g));
            }
            ranges.push(offset as u32..(offset + g.len()) as u32);
            offset += g.len();
        }
        let mut uniform_bytes = vec![0u8; UNIFORM_STRIDE as usize * views.len()];
        for (k, v) in views.iter().enumerate() {
            let at = k * UNIFORM_STRIDE as usize;
            let intr = v
                .pinhole
                .map_or([0.0; 4], |i| [i.focal_px as f32, i.cx as f32, i.cy as f32, 1.0]);
            uniform_bytes[at..at + 64].copy_from_slice(bytemuck::cast_slice(&camera::to_gpu(&v.proj)));
            uniform_bytes[at + 64..at + 128].copy_from_slice(bytemuck::cast_slice(&camera::to_gpu(&v.view)));
            uniform_bytes[at + 128..at + 144].copy_from_slice(bytemuck::cast_slice(&intr));
        }
        ctx.queue.write_buffer(&self.uniforms, 0, &uniform_bytes);

        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let bg = scene::BACKGROUND;
        let mut pinhole_index = 0;
        for (k, spec) in views.iter().enumerate() {
            let (view, resolve_target) = match &self.msaa_colour {
                Some(ms) => (ms, Some(&self.resolved_views[k])),
                None => (&self.resolved_views[k], None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: 1.0,
                        }),
                        // The multisampled samples are not needed after the
                        // resolve.
                        store: if resolve_target.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.mesh_pipeline);
            pass.set_bind_group(0, &self.bind_group, &[(k as u64 * UNIFORM_STRIDE) as u32]);
            pass.set_vertex_buffer(1, self.instances.slice(..));
            let overview = spec.pinhole.is_none();
            for mesh in &self.meshes {
                let groups: &[usize] = match mesh.kind {
                    Mesh::Cube if overview => &[0, 3],
                    Mesh::Cube => &[0],
                    Mesh::Cylinder if overview => &[1],
                    Mesh::CylinderCoarse if !overview => &[1],
                    Mesh::Cylinder | Mesh::CylinderCoarse => &[],
                    Mesh::Sphere if overview => &[2],
                    Mesh::Sphere => &[],
                };
                for &g in groups {
                    if !ranges[g].is_empty() {
                        pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                        pass.draw(0..mesh.count, ranges[g].clone());
                    }
                }
            }
            if !overview {
                let r = &ranges[4 + pinhole_index];
                pinhole_index += 1;
                if !r.is_empty() {
                    pass.set_pipeline(&self.marker_pipeline);
                    pass.draw(0..6, r.clone());
                }
            }
        }
        if readback {
            self.encode_copies(&mut encoder, views.len());
        }
        let submission = ctx.queue.submit([encoder.finish()]);
        if readback {
            self.map_staging(ctx, submission, views.len());
        }
        Ok(())
    }

    /// Asks for the staging buffer mapped once `submission` has copied
    /// `views` images into it.
    fn map_staging(&mut self, ctx: &GpuContext, submission: wgpu::SubmissionIndex, views: usize) {
        assert!(
            self.readback.is_none(),
            "a readback is already in flight: finish it before starting another"
        );
        let used = self.padded_row as u64 * self.height as u64 * views as u64;
        self.readback = Some((ctx.map_after(&self.staging, used, submission), views));
    }

    /// Copies the first `views` resolved images into the staging buffer.
    fn encode_copies(&self, encoder: &mut wgpu::CommandEncoder, views: usize) {
        for k in 0..views {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &self.resolved[k],
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &self.staging,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: k as u64 * self.padded_row as u64 * self.height as u64,
                        bytes_per_row: Some(self.padded_row),
                        rows_per_image: Some(self.height),
                    },
                },
                wgpu::Extent3d {
                    width: self.width,
                    height: self.height,
                    depth_or_array_layers: 1,
                },
            );
        }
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
    let specs = camera::stereo_views(scenario.intrinsics(), scenario.mount().baseline, &world.cameras);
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
