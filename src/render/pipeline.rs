//! The renderer's set-up, done once per image size and view count: the
//! adapter checks, the two pipelines, the unit meshes, the per-view
//! uniforms, the render targets and the staging buffer. The per-frame work
//! is in `render/mod.rs`.

use super::gpu_types::{BackgroundRect, Instance, Vertex, ViewUniform, scene_shader};
use super::scene::{Mesh, mesh_vertices};
use super::{COLOUR_FORMAT, DEPTH_FORMAT, GpuContext};
use crate::error::{Error, Result};

/// wgpu requires texture-to-buffer copies to have rows padded to 256 bytes.
const ROW_ALIGN: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
/// Per-view uniforms sit at multiples of this (≥ every adapter's
/// min_uniform_buffer_offset_alignment).
pub(super) const UNIFORM_STRIDE: u64 = 256;
const _: () = assert!(std::mem::size_of::<ViewUniform>() as u64 <= UNIFORM_STRIDE);

/// Refuses sizes, view counts and sample counts the adapter cannot serve,
/// as input errors that name the adapter.
pub(super) fn check_support(ctx: &GpuContext, width: u32, height: u32, views: usize, msaa: u32) -> Result<()> {
    let max = ctx.device.limits().max_texture_dimension_2d;
    if width == 0 || height == 0 || width > max || height > max {
        return Err(Error::Unsupported(format!(
            "image size {width}×{height} px: each side must be in 1..={max} on adapter `{}`",
            ctx.info.name
        )));
    }
    if views == 0 {
        return Err(Error::Unsupported("nothing to render: zero views".into()));
    }
    let flags = ctx.adapter.get_texture_format_features(COLOUR_FORMAT).flags;
    let depth_flags = ctx.adapter.get_texture_format_features(DEPTH_FORMAT).flags;
    let supported = |n: u32| flags.sample_count_supported(n) && depth_flags.sample_count_supported(n);
    if !matches!(msaa, 1 | 2 | 4 | 8 | 16) || !supported(msaa) {
        let offered: Vec<String> = [1, 2, 4, 8, 16]
            .into_iter()
            .filter(|&n| supported(n))
            .map(|n| n.to_string())
            .collect();
        return Err(Error::Unsupported(format!(
            "MSAA ×{msaa} is not supported on adapter `{}` ({:?}); supported: {}",
            ctx.info.name,
            ctx.info.backend,
            offered.join(", ")
        )));
    }
    Ok(())
}

/// Vertex attributes of [`Vertex`] (buffer 0 of the mesh pipeline).
const VERTEX_ATTRIBUTES: [wgpu::VertexAttribute; 2] = [
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: std::mem::offset_of!(Vertex, position) as u64,
        shader_location: 0,
    },
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: std::mem::offset_of!(Vertex, normal) as u64,
        shader_location: 1,
    },
];

/// Attributes of [`BackgroundRect`] (buffer 0 of the background pipeline,
/// one per instance).
const BACKGROUND_ATTRIBUTES: [wgpu::VertexAttribute; 1] = [wgpu::VertexAttribute {
    format: wgpu::VertexFormat::Float32x4,
    offset: std::mem::offset_of!(BackgroundRect, ndc) as u64,
    shader_location: 0,
}];

/// Instance attributes of [`Instance`]: the model matrix's four columns and
/// the colour (`InstanceIn` in scene.wgsl, locations 2 to 6).
const INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 5] = [
    model_column(0),
    model_column(1),
    model_column(2),
    model_column(3),
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x4,
        offset: std::mem::offset_of!(Instance, colour) as u64,
        shader_location: 6,
    },
];

/// [`INSTANCE_ATTRIBUTES`] and the motion (`RollingInstanceIn` in
/// scene.wgsl, location 7): what the rolling-shutter entry points read.
const ROLLING_INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 6] = [
    model_column(0),
    model_column(1),
    model_column(2),
    model_column(3),
    INSTANCE_ATTRIBUTES[4],
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x4,
        offset: std::mem::offset_of!(Instance, motion) as u64,
        shader_location: 7,
    },
];

/// Column `k` of [`Instance::model`], at location 2 + k.
const fn model_column(k: u32) -> wgpu::VertexAttribute {
    wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x4,
        offset: std::mem::offset_of!(Instance, model) as u64 + 16 * k as u64,
        shader_location: 2 + k,
    }
}

/// The two ways the scene is drawn, and the layout of the uniforms they
/// share.
pub(super) struct ScenePipelines {
    /// Opaque instanced meshes, lit or emissive.
    pub mesh: wgpu::RenderPipeline,
    /// Marker impostors with analytic coverage, blended over what is drawn.
    pub marker: wgpu::RenderPipeline,
    /// The background and far depth over rectangles of a view rendered as
    /// windows (instead of a clear of the whole view).
    pub background: wgpu::RenderPipeline,
    /// `mesh` and `marker` for views through a lens (scene.wgsl's `_lens`
    /// entry points; the pinhole ones are left as they are).
    pub mesh_lens: wgpu::RenderPipeline,
    pub marker_lens: wgpu::RenderPipeline,
    /// `mesh` and `marker` for views read by a rolling shutter, with or
    /// without a lens (scene.wgsl's `_rolling` entry points).
    pub mesh_rolling: wgpu::RenderPipeline,
    pub marker_rolling: wgpu::RenderPipeline,
    /// One uniform block per view, bound with a dynamic offset.
    pub bind_layout: wgpu::BindGroupLayout,
}

impl ScenePipelines {
    pub fn new(device: &wgpu::Device, msaa: u32) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(scene_shader().into()),
        });
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("view"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<ViewUniform>() as u64),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let instance_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Instance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &INSTANCE_ATTRIBUTES,
        };
        let pipeline =
            |label, vs, fs, buffers: &[Option<wgpu::VertexBufferLayout>], blend, cull_mode, depth_compare| {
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
                        depth_compare: Some(depth_compare),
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
        let rolling_instance_layout = wgpu::VertexBufferLayout {
            attributes: &ROLLING_INSTANCE_ATTRIBUTES,
            ..instance_layout.clone()
        };
        // The meshes, pinhole, through a lens and read by a rolling
        // shutter: the same buffers and state, only the vertex stage (and
        // what it reads of an instance) differs.
        let meshes = |label, vs, instances: &wgpu::VertexBufferLayout| {
            pipeline(
                label,
                vs,
                "fs_mesh",
                &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &VERTEX_ATTRIBUTES,
                    }),
                    Some(instances.clone()),
                ],
                None,
                Some(wgpu::Face::Back),
                wgpu::CompareFunction::Less,
            )
        };
        let mesh = meshes("meshes", "vs_mesh", &instance_layout);
        let mesh_lens = meshes("meshes through a lens", "vs_mesh_lens", &instance_layout);
        let mesh_rolling = meshes(
            "meshes read by a rolling shutter",
            "vs_mesh_rolling",
            &rolling_instance_layout,
        );
        // Coverage in alpha, composited "over" what is behind; markers are
        // drawn last and back to front, so overlaps blend correctly.
        let over = wgpu::BlendState {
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
        };
        // The impostors, pinhole, through a lens and read by a rolling
        // shutter: quads from the vertex index, blended over what is drawn.
        let markers = |label, vs, fs, instances: &wgpu::VertexBufferLayout| {
            pipeline(
                label,
                vs,
                fs,
                &[None, Some(instances.clone())],
                Some(over),
                None,
                wgpu::CompareFunction::Less,
            )
        };
        let marker = markers("marker impostors", "vs_marker", "fs_marker", &instance_layout);
        let marker_lens = markers(
            "marker impostors through a lens",
            "vs_marker_lens",
            "fs_marker_lens",
            &instance_layout,
        );
        let marker_rolling = markers(
            "marker impostors read by a rolling shutter",
            "vs_marker_rolling",
            "fs_marker_rolling",
            &rolling_instance_layout,
        );
        // Writes its rectangles' colour and depth whatever was there, as a
        // clear does.
        let background = pipeline(
            "window background",
            "vs_background",
            "fs_background",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<BackgroundRect>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &BACKGROUND_ATTRIBUTES,
            })],
            None,
            None,
            wgpu::CompareFunction::Always,
        );
        Self {
            mesh,
            marker,
            mesh_lens,
            marker_lens,
            mesh_rolling,
            marker_rolling,
            background,
            bind_layout,
        }
    }
}

/// A unit mesh on the GPU, uploaded once; every instance refers to one.
pub(super) struct MeshBuffer {
    pub kind: Mesh,
    pub vertices: wgpu::Buffer,
    pub count: u32,
    /// The mesh's bounding box (min, max per axis): an instance lies in
    /// this box transformed by its model matrix.
    pub bounds: [[f64; 3]; 2],
}

/// Every unit mesh, in the order the passes draw them; `lens`: cut for
/// views through a lens (`scene::lens_mesh_vertices`).
pub(super) fn upload_meshes(ctx: &GpuContext, lens: bool) -> Vec<MeshBuffer> {
    [Mesh::Cube, Mesh::Cylinder, Mesh::CylinderCoarse, Mesh::Sphere]
        .into_iter()
        .map(|kind| {
            let data = if lens {
                super::scene::lens_mesh_vertices(kind)
            } else {
                mesh_vertices(kind)
            };
            let vertices = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("unit mesh"),
                size: std::mem::size_of_val(data.as_slice()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&vertices, 0, bytemuck::cast_slice(&data));
            let axis = |k: usize| data.iter().map(move |v| v.position[k] as f64);
            let bounds = [
                std::array::from_fn(|k| axis(k).fold(f64::INFINITY, f64::min)),
                std::array::from_fn(|k| axis(k).fold(f64::NEG_INFINITY, f64::max)),
            ];
            MeshBuffer {
                kind,
                vertices,
                count: data.len() as u32,
                bounds,
            }
        })
        .collect()
}

/// Writes `data` into the per-frame vertex buffer `buffer` (the
/// instances, the background rectangles) in one write, first growing it
/// to the next power of two of what is needed where it is too small.
pub(super) fn write_vertices<T: bytemuck::Pod>(
    ctx: &GpuContext,
    buffer: &mut wgpu::Buffer,
    label: &'static str,
    data: &[T],
) {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    if bytes.len() as u64 > buffer.size() {
        *buffer = vertex_buffer(&ctx.device, label, bytes.len().next_power_of_two() as u64);
    }
    if !bytes.is_empty() {
        ctx.queue.write_buffer(buffer, 0, bytes);
    }
}

/// A per-frame vertex buffer of `size` bytes.
pub(super) fn vertex_buffer(device: &wgpu::Device, label: &'static str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Each view's [`ViewUniform`], at [`UNIFORM_STRIDE`] offsets, bound with a
/// dynamic offset so one bind group serves every pass.
pub(super) struct ViewUniforms {
    pub buffer: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
}

impl ViewUniforms {
    pub fn new(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, views: usize) -> Self {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("view uniforms"),
            size: UNIFORM_STRIDE * views as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("view"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<ViewUniform>() as u64),
                }),
            }],
        });
        Self { buffer, bind_group }
    }
}

/// What the passes draw into and the readback copies from.
pub(super) struct Targets {
    /// Multisampled colour target, reused by every pass of a frame (each
    /// pass resolves it into that view's own texture); `None` at 1×.
    pub msaa_colour: Option<wgpu::TextureView>,
    /// Depth target, reused by every pass (cleared by a view rendered
    /// whole, set to far by the background where a view rendered as
    /// windows draws the scene).
    pub depth: wgpu::TextureView,
    /// The resolved image of each view: the source of the readback copy
    /// and what the GPU extraction reads.
    pub resolved: Vec<wgpu::Texture>,
    pub resolved_views: Vec<wgpu::TextureView>,
    /// Every window read back in a frame (at first: every view whole,
    /// rows padded), mapped once per frame; grown when a frame's windows
    /// need more room.
    pub staging: wgpu::Buffer,
}

impl Targets {
    pub fn new(device: &wgpu::Device, width: u32, height: u32, views: usize, msaa: u32) -> Self {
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
        let staging = staging_buffer(device, padded_row as u64 * height as u64 * views as u64);
        Self {
            msaa_colour,
            depth,
            resolved,
            resolved_views,
            staging,
        }
    }
}

/// A buffer of `size` bytes the host maps to read back copied pixels.
pub fn staging_buffer(device: &wgpu::Device, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
