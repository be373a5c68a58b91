//! Readback: the windows of the last draw copied into one staging buffer,
//! packed at aligned offsets, mapped without blocking the next frame's
//! drawing, and handed to the caller where they lie.

use super::context::GpuContext;
use super::{Renderer, pipeline};
use crate::error::Result;
use crate::vision::image::{Rect, ViewRgba, WindowRgba};

impl Renderer {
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

/// Where each window of a readback lies in the staging buffer.
pub(super) struct ReadbackLayout {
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
    pub(super) fn new(windows: &[Vec<Rect>]) -> Self {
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
