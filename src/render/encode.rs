//! Encoding: one render pass per view drawn, stage by stage (background
//! rectangles, meshes per rectangle, marker impostors once), from the
//! planned passes and the instance layout.

use std::ops::Range;

use super::instances::ViewGroups;
use super::passes::ViewPass;
use super::pipeline::UNIFORM_STRIDE;
use super::scene;
use super::{Renderer, ViewSpec};

impl Renderer {
    /// One pass per view rendered. A view rendered whole is cleared and
    /// drawn. A view rendered as windows gets its background rectangles,
    /// then per rectangle it draws, scissored to it, the meshes, then once
    /// (pinhole views) the marker impostors.
    pub(super) fn encode_passes(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        views: &[ViewSpec],
        passes: &[Option<ViewPass>],
        layout: &[Option<ViewGroups>],
        backgrounds: &[Option<Range<u32>>],
    ) {
        let bg = scene::BACKGROUND;
        let targets = &self.targets;
        for (k, spec) in views.iter().enumerate() {
            let (Some(view_pass), Some(groups)) = (&passes[k], &layout[k]) else {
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
            let p = &self.pipelines;
            let (mesh_pipeline, marker_pipeline) = match (spec.rolling, spec.lens) {
                (Some(_), _) => (&p.mesh_rolling, &p.marker_rolling),
                (None, Some(_)) => (&p.mesh_lens, &p.marker_lens),
                (None, None) => (&p.mesh, &p.marker),
            };
            let meshes = if spec.lens.is_some() {
                &self.lens_meshes
            } else {
                &self.meshes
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
                    for range in groups.rects[r].drawn_with(mesh.kind, overview) {
                        if !range.is_empty() {
                            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                            pass.draw(0..mesh.count, range.clone());
                        }
                    }
                }
            }
            if let Some(range) = &groups.markers {
                // Once per view, unscissored: a window's pixels get the
                // markers that may touch it, back to front, as they would
                // drawn rectangle by rectangle; what they draw elsewhere
                // is never read, and is tracked as stale.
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
}
