//! Feature extraction on the GPU (issue 7): `shaders/moments.wgsl` reduces
//! each rendered view to per-robot sums — bounding box, pixel count, Σα,
//! Σα·du, Σα·dv — and only those (52 bytes per robot per view) are read
//! back instead of the image. [`blobs_from_moments`] turns them into the
//! same [`Blob`]s the CPU extractor returns, to within the fixed-point
//! rounding of α (1/8192 per pixel), and says which robots need the CPU:
//! the shader does not label connected components, so a colour whose
//! pixels do not form one compact blob (a marker split by an occluder, a
//! speck where two other colours blend) or a noisy background ring (the
//! CPU's snap threshold would differ) is left to the CPU extractor.
//!
//! Two submissions per frame: `classify` over the rendered windows of
//! every view (the whole view, or region-of-interest windows), a readback
//! of the boxes (the host turns them into windows), then `moments` over
//! those windows only.

use crate::error::{Error, Result};
use crate::vision::camera::Intrinsics;
use crate::vision::extract::{
    Blob, Extractor, MIN_SNAP, coverage_system, refine_window, sphere_bias_corrected, touches_border,
};
use crate::vision::image::ViewRgba;

use super::gpu_types::{ALPHA_ONE, LabelStats, MAX_LABELS, MomentsJob, MomentsParams, TILE, moments_shader};
use super::{GpuContext, Renderer};
use crate::vision::image::Rect;
/// A blob is taken as one compact component when its pixels fill at
/// least this share of their bounding box (a disc fills π/4 ≈ 0.79, an
/// ellipse as seen here ≥ 0.7; two pieces or a far speck much less).
pub const MIN_FILL: f64 = 0.6;

/// One robot's sums in one view, as the shader leaves them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LabelMoments {
    /// u_min, v_min, u_max, v_max of the pixels of this colour.
    pub bbox: [u32; 4],
    pub count: u32,
    /// Σ α·4096 over the window, and the same weighted by the offsets
    /// from the window's corner.
    pub s0: u64,
    pub su: u64,
    pub sv: u64,
    /// Grey pixels of the window outside the box, and how many of them
    /// have α ≠ 0.
    pub ring: u32,
    pub ring_nonzero: u32,
}

impl LabelMoments {
    /// Whether this colour has enough pixels to be a blob (the CPU
    /// extractor's `min_pixels`, at least one).
    pub fn found(&self, min_pixels: usize) -> bool {
        self.count as usize >= min_pixels.max(1)
    }

    fn from_stats(s: &LabelStats) -> Self {
        let wide = |w: [u32; 2]| w[0] as u64 | ((w[1] as u64) << 32);
        Self {
            bbox: s.bbox,
            count: s.count,
            s0: wide(s.s0),
            su: wide(s.su),
            sv: wide(s.sv),
            ring: s.ring,
            ring_nonzero: s.ring_nonzero,
        }
    }
}

/// Why a robot's moments cannot stand in for the CPU extractor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeedsCpu {
    /// Robot `robot`'s pixels fill too little of their box: possibly more
    /// than one component.
    NotCompact { robot: usize },
    /// The background around robot `robot` is not exactly grey (pixel
    /// noise): the CPU's noise estimate sets the snap threshold.
    NoisyRing { robot: usize },
}

/// What the moments of one view settle.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentBlobs {
    /// The blobs of the robots the moments settle, as
    /// [`Extractor::extract`] would find them (within the fixed-point
    /// rounding of α).
    pub blobs: Vec<Blob>,
    /// The robots the CPU extractor must look at, and why. Each robot is
    /// decided on its own moments alone, so that a view rendered only in
    /// windows around some robots settles those robots as the whole view
    /// does.
    pub needs_cpu: Vec<NeedsCpu>,
}

impl NeedsCpu {
    pub fn robot(&self) -> usize {
        match *self {
            NeedsCpu::NotCompact { robot } | NeedsCpu::NoisyRing { robot } => robot,
        }
    }
}

/// The blobs of one view from its moments (pure), and the robots whose
/// moments cannot stand in for the CPU extractor.
pub fn blobs_from_moments(moments: &[LabelMoments], min_pixels: usize, intrinsics: &Intrinsics) -> MomentBlobs {
    let mut out = MomentBlobs {
        blobs: Vec::new(),
        needs_cpu: Vec::new(),
    };
    for (robot, m) in moments.iter().enumerate() {
        match blob_from_moments(m, robot, min_pixels, intrinsics) {
            Ok(Some(blob)) => out.blobs.push(blob),
            Ok(None) => {}
            Err(why) => out.needs_cpu.push(why),
        }
    }
    out
}

/// Robot `robot`'s blob from its moments `m` (none if too few pixels), or
/// why the CPU must look.
pub fn blob_from_moments(
    m: &LabelMoments,
    robot: usize,
    min_pixels: usize,
    intrinsics: &Intrinsics,
) -> std::result::Result<Option<Blob>, NeedsCpu> {
    let (w, h) = (intrinsics.width, intrinsics.height);
    if !m.found(min_pixels) {
        return Ok(None);
    }
    let [u0, v0, u1, v1] = m.bbox;
    let box_area = ((u1 - u0 + 1) as f64) * ((v1 - v0 + 1) as f64);
    if (m.count as f64) < MIN_FILL * box_area {
        return Err(NeedsCpu::NotCompact { robot });
    }
    let win = refine_window(m.bbox, w, h);
    // The CPU's noise estimate is the median |α| of the ring: zero, as the
    // shader assumes, exactly when most of the ring has α = 0.
    let zeros = m.ring - m.ring_nonzero;
    if m.ring > 0 && m.ring / 2 >= zeros {
        return Err(NeedsCpu::NoisyRing { robot });
    }
    if m.s0 == 0 {
        return Ok(None);
    }
    let area_px = m.s0 as f64 / ALPHA_ONE as f64;
    let centroid_u = win[0] as f64 + m.su as f64 / m.s0 as f64;
    let centroid_v = win[1] as f64 + m.sv as f64 / m.s0 as f64;
    let [u, v] = sphere_bias_corrected(intrinsics, centroid_u, centroid_v, area_px);
    Ok(Some(Blob {
        robot,
        area_px,
        u,
        v,
        centroid_u,
        centroid_v,
        bbox: m.bbox,
        touches_border: touches_border(m.bbox, w, h),
        rejected_components: 0,
    }))
}

/// The moments `shaders/moments.wgsl` sums for robot `robot` over the box
/// `bbox` (its count: the pixels of its colour in the box), computed on
/// the host from `view`'s pixels with the shader's integer arithmetic, so
/// bit for bit what the shader gives for that box. For a robot the GPU
/// leaves to the CPU extractor, over the box of the component the CPU
/// found: its blob is then the same whether the GPU saw the whole view
/// (with a speck of its colour far off) or only windows of it.
pub fn moments_in_box(view: &ViewRgba, extractor: &Extractor, robot: usize, bbox: [u32; 4]) -> Option<LabelMoments> {
    let win = refine_window(bbox, view.width, view.height);
    let window = view.windows.iter().find(|w| w.rect.contains_box(win))?;
    let c = extractor.palette()[robot].map(u32::from);
    let (c_sum, det) = coverage_system(extractor.palette()[robot]);
    let (det, n) = (det as i32, (1.0 / MIN_SNAP).round() as i32);
    let own = robot as u16 + 1;
    let mut m = LabelMoments {
        bbox,
        ..LabelMoments::default()
    };
    for v in win[1]..=win[3] {
        for u in win[0]..=win[2] {
            let p = window.rgb(u, v);
            let rgb = [p[0] as u32, p[1] as u32, p[2] as u32];
            let label = extractor.label_of(p[0], p[1], p[2]);
            let in_box = u >= bbox[0] && u <= bbox[2] && v >= bbox[1] && v <= bbox[3];
            if in_box && label == own {
                m.count += 1;
            }
            let numerator = 3 * (rgb[0] * c[0] + rgb[1] * c[1] + rgb[2] * c[2]) as i32
                - (c_sum * (rgb[0] + rgb[1] + rgb[2])) as i32;
            if !in_box && label == 0 {
                m.ring += 1;
                m.ring_nonzero += (numerator != 0) as u32;
            }
            if label != 0 && label != own {
                continue;
            }
            if numerator <= 0 || n * numerator < det {
                continue;
            }
            let alpha = if n * numerator <= (n - 1) * det {
                (numerator as u32 * ALPHA_ONE + det as u32 / 2) / det as u32
            } else {
                ALPHA_ONE
            };
            m.s0 += alpha as u64;
            m.su += (alpha * (u - win[0])) as u64;
            m.sv += (alpha * (v - win[1])) as u64;
        }
    }
    Some(m)
}

/// The GPU side: pipelines, the colour lookup table and the buffers the
/// sums land in, for the views of one [`Renderer`].
pub struct GpuMoments {
    classify: wgpu::ComputePipeline,
    moments: wgpu::ComputePipeline,
    /// Per view: its image, the table, its stats slice, the parameters.
    bind_groups: Vec<wgpu::BindGroup>,
    /// Stats of every view, `view_stride` bytes apart (binding offsets
    /// must be aligned).
    stats: wgpu::Buffer,
    view_stride: u64,
    /// Every view's windows to sum, `job_stride` bytes apart.
    jobs: wgpu::Buffer,
    job_stride: u64,
    min_pixels: usize,
    /// The used labels' stats of every view, packed, mapped by the host.
    staging: wgpu::Buffer,
    /// What every frame resets the stats to.
    reset: Vec<u8>,
    labels: usize,
    views: usize,
    width: u32,
    height: u32,
}

impl GpuMoments {
    /// Builds the lookup table with `extractor`'s own classifier, for its
    /// palette, and binds every view of `renderer`.
    pub fn new(ctx: &GpuContext, renderer: &Renderer, extractor: &Extractor) -> Result<Self> {
        let palette = extractor.palette();
        let labels = palette.len();
        if labels > MAX_LABELS {
            return Err(Error::Unsupported(format!(
                "GPU extraction holds at most {MAX_LABELS} colours, {labels} asked"
            )));
        }
        let device = &ctx.device;
        let (width, height, views) = (renderer.width, renderer.height, renderer.views);
        // Labels of all 2^24 colours, four per word.
        let mut lut = vec![0u32; 1 << 22];
        for (word, slot) in lut.iter_mut().enumerate() {
            for k in 0..4 {
                let index = (word << 2) | k;
                let label = extractor.label_of((index >> 16) as u8, (index >> 8) as u8, index as u8);
                *slot |= (label.min(255) as u32) << (8 * k);
            }
        }
        use wgpu::util::DeviceExt;
        // Why each object exists: the table is read by both passes; the
        // stats are written by `classify` and read and written by
        // `moments`; the uniform says how big the image is and which
        // colours to look for.
        let lut = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("colour labels"),
            contents: bytemuck::cast_slice(&lut),
            usage: wgpu::BufferUsages::STORAGE,
        });
        // The CPU's noise-free snap threshold as the shader compares it,
        // α < 1/n: exact for MIN_SNAP = 0.02.
        let snap_inverse = (1.0 / MIN_SNAP).round() as u32;
        debug_assert!((1.0 / snap_inverse as f64 - MIN_SNAP).abs() < 1e-15);
        let mut params = MomentsParams {
            width,
            height,
            labels: labels as u32,
            snap_inverse,
            palette: [[0; 4]; MAX_LABELS],
        };
        for (slot, c) in params.palette.iter_mut().zip(palette) {
            let (_, det) = coverage_system(*c);
            *slot = [c[0] as u32, c[1] as u32, c[2] as u32, det];
        }
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("moments parameters"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let align = device.limits().min_storage_buffer_offset_alignment as u64;
        let view_bytes = (MAX_LABELS * std::mem::size_of::<LabelStats>()) as u64;
        let view_stride = view_bytes.div_ceil(align) * align;
        let stats = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("moments stats"),
            size: view_stride * views as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let jobs_bytes = (MAX_LABELS * std::mem::size_of::<MomentsJob>()) as u64;
        let job_stride = jobs_bytes.div_ceil(align) * align;
        let jobs = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("moments windows"),
            size: job_stride * views as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("moments readback"),
            size: (views * labels * std::mem::size_of::<LabelStats>()).max(4) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // Each view's block: MAX_LABELS empty stats, zero-padded to the
        // stride.
        let mut reset = Vec::with_capacity((view_stride * views as u64) as usize);
        for _ in 0..views {
            let start = reset.len();
            for _ in 0..MAX_LABELS {
                reset.extend_from_slice(bytemuck::bytes_of(&LabelStats::RESET));
            }
            reset.resize(start + view_stride as usize, 0);
        }
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("moments.wgsl"),
            source: wgpu::ShaderSource::Wgsl(moments_shader().into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let storage = |read_only| wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("moments"),
            entries: &[
                entry(
                    0,
                    wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                ),
                entry(1, storage(true)),
                entry(2, storage(false)),
                entry(
                    3,
                    wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                ),
                entry(4, storage(true)),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("moments"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = |entry_point| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry_point),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry_point),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let (classify, moments) = (pipeline("classify"), pipeline("moments"));
        // View k's slice of a buffer of per-view blocks.
        let block = |buffer, k: usize, stride: u64, size: u64| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer,
                offset: k as u64 * stride,
                size: wgpu::BufferSize::new(size),
            })
        };
        let bind_groups = (0..views)
            .map(|k| {
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("moments view"),
                    layout: &layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: wgpu::BindingResource::TextureView(&renderer.targets.resolved_views[k]),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: lut.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: block(&stats, k, view_stride, view_bytes),
                        },
                        wgpu::BindGroupEntry {
                            binding: 3,
                            resource: params.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 4,
                            resource: block(&jobs, k, job_stride, jobs_bytes),
                        },
                    ],
                })
            })
            .collect();
        ctx.take_error()?;
        Ok(Self {
            classify,
            moments,
            bind_groups,
            stats,
            view_stride,
            jobs,
            job_stride,
            min_pixels: extractor.params().min_pixels,
            staging,
            reset,
            labels,
            views,
            width,
            height,
        })
    }

    /// The moments of the first `views` images the renderer last drew
    /// whole (two submissions, two small readbacks), per view and robot.
    pub fn measure(&mut self, ctx: &GpuContext, views: usize) -> Result<Vec<Vec<LabelMoments>>> {
        let whole = vec![vec![Rect::full(self.width, self.height)]; views];
        self.measure_windows(ctx, &whole)
    }

    /// The moments of the images the renderer last drew, over the windows
    /// of each that were rendered (`windows[k]` of view k; none: nothing).
    pub fn measure_windows(&mut self, ctx: &GpuContext, windows: &[Vec<Rect>]) -> Result<Vec<Vec<LabelMoments>>> {
        let views = windows.len();
        assert!(views <= self.views, "more views than the moments were built for");
        assert!(
            windows.iter().all(|w| w.len() <= MAX_LABELS),
            "at most {MAX_LABELS} windows per view"
        );
        ctx.queue.write_buffer(&self.stats, 0, &self.reset);
        let mut classify_dispatches = Vec::with_capacity(views);
        for (k, rects) in windows.iter().enumerate() {
            let jobs: Vec<MomentsJob> = rects
                .iter()
                .map(|r| MomentsJob {
                    label: 0,
                    _pad: [0; 3],
                    window: [r.x, r.y, r.right() - 1, r.bottom() - 1],
                    bbox: [0; 4],
                })
                .collect();
            if !jobs.is_empty() {
                ctx.queue
                    .write_buffer(&self.jobs, k as u64 * self.job_stride, bytemuck::cast_slice(&jobs));
            }
            let extent = rects.iter().fold((0, 0), |e, r| (e.0.max(r.width), e.1.max(r.height)));
            classify_dispatches.push((jobs.len() as u32, extent.0.div_ceil(TILE), extent.1.div_ceil(TILE)));
        }
        let boxes = self.run(ctx, views, |pass, bind_groups, classify, _| {
            pass.set_pipeline(classify);
            for (bind_group, &(jobs, x, y)) in bind_groups.iter().zip(&classify_dispatches) {
                if jobs > 0 {
                    pass.set_bind_group(0, bind_group, &[]);
                    pass.dispatch_workgroups(x, y, jobs);
                }
            }
        })?;
        // The windows: every colour with enough pixels, its box grown by 2.
        let mut dispatches = Vec::with_capacity(views);
        for (k, view) in boxes.iter().enumerate() {
            let mut jobs: Vec<MomentsJob> = Vec::with_capacity(MAX_LABELS);
            let mut extent = (0u32, 0u32);
            for (l, m) in view.iter().enumerate() {
                if !m.found(self.min_pixels) {
                    continue;
                }
                let window = refine_window(m.bbox, self.width, self.height);
                extent = (
                    extent.0.max(window[2] - window[0] + 1),
                    extent.1.max(window[3] - window[1] + 1),
                );
                jobs.push(MomentsJob {
                    label: l as u32,
                    _pad: [0; 3],
                    window,
                    bbox: m.bbox,
                });
            }
            if !jobs.is_empty() {
                ctx.queue
                    .write_buffer(&self.jobs, k as u64 * self.job_stride, bytemuck::cast_slice(&jobs));
            }
            dispatches.push((jobs.len() as u32, extent.0.div_ceil(TILE), extent.1.div_ceil(TILE)));
        }
        self.run(ctx, views, |pass, bind_groups, _, moments| {
            pass.set_pipeline(moments);
            for (bind_group, &(jobs, x, y)) in bind_groups.iter().zip(&dispatches) {
                if jobs > 0 {
                    pass.set_bind_group(0, bind_group, &[]);
                    pass.dispatch_workgroups(x, y, jobs);
                }
            }
        })
    }

    /// One compute pass encoded by `encode`, then the stats of `views`
    /// views copied back and parsed.
    fn run(
        &self,
        ctx: &GpuContext,
        views: usize,
        encode: impl FnOnce(&mut wgpu::ComputePass, &[wgpu::BindGroup], &wgpu::ComputePipeline, &wgpu::ComputePipeline),
    ) -> Result<Vec<Vec<LabelMoments>>> {
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("moments") });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("moments"),
                timestamp_writes: None,
            });
            encode(&mut pass, &self.bind_groups[..views], &self.classify, &self.moments);
        }
        let used = (self.labels * std::mem::size_of::<LabelStats>()) as u64;
        for k in 0..views {
            encoder.copy_buffer_to_buffer(
                &self.stats,
                k as u64 * self.view_stride,
                &self.staging,
                k as u64 * used,
                used,
            );
        }
        let submission = ctx.queue.submit([encoder.finish()]);
        let size = (used * views as u64).max(4);
        ctx.map_after(&self.staging, size, submission).read(ctx, |data| {
            let stats: &[LabelStats] = bytemuck::cast_slice(&data[..views * used as usize]);
            stats
                .chunks_exact(self.labels)
                .map(|view| view.iter().map(LabelMoments::from_stats).collect())
                .collect()
        })
    }
}
