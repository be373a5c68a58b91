//! Every layout the GPU reads or writes, as `#[repr(C)]` `Pod` structs that
//! mirror the WGSL structs of the same name (`View` in scene.wgsl;
//! `Params`, `Job` in moments.wgsl), and the constants both sides use,
//! written once here and prepended to the WGSL sources
//! ([`shader_source`]). The test `gpu_types_match_their_wgsl_mirrors`
//! parses the shaders and compares every size and offset.

use bytemuck::{Pod, Zeroable};

/// Vertex of a unit mesh: position and normal (vertex buffer 0 of the
/// mesh pipeline, locations 0 and 1).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

/// One instance of a unit mesh (vertex buffer 1, `InstanceIn` in
/// scene.wgsl, locations 2 to 6).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Instance {
    /// Columns of the 3×3 linear part, then the translation (w unused).
    pub model: [[f32; 4]; 4],
    /// Linear RGB; alpha 1 = emissive (unlit), 0 = lit.
    pub colour: [f32; 4],
    /// How the instance moves: the world velocity of its translation
    /// (m/s), then its turn rate about the world vertical (rad/s). Read
    /// only by the rolling-shutter entry points, which place each vertex
    /// where it was when its row was read.
    pub motion: [f32; 4],
}

/// One rectangle of the background of a view rendered as windows
/// (vertex buffer 0 of the background pipeline, one instance per
/// rectangle: `BackgroundRect` in scene.wgsl, location 0).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct BackgroundRect {
    /// x0, y0, x1, y1 in normalised device coordinates.
    pub ndc: [f32; 4],
}

/// One view's uniform block (`View` in scene.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ViewUniform {
    /// Camera (or, for the overview, world) → clip space, column-major.
    pub proj: [[f32; 4]; 4],
    /// World → camera frame, X_c = R (P − c), column-major.
    pub view: [[f32; 4]; 4],
    /// f, cx, cy in pixels, and 1 (pinhole views); zero for the overview.
    pub intrinsics: [f32; 4],
    /// The lens's k1, k2, p1, p2 (OpenCV's order) ...
    pub lens: [f32; 4],
    /// ... and k3, then 1 where the view has a lens (what the rolling
    /// entry points branch on), then padding; all zero without a lens.
    pub lens_k3: [f32; 4],
    /// Rolling shutter (scene.wgsl's `_rolling` entry points): the line
    /// time ℓ (s), the row read at the stamp, (H − 1)/2, and the first
    /// and last rows' read times (`RollingShutter::readout`); zero
    /// otherwise.
    pub rolling: [f32; 4],
    /// The camera's optical centre in the world (m) and its velocity
    /// (m/s), w unused ...
    pub camera_origin: [f32; 4],
    pub camera_velocity: [f32; 4],
    /// ... and its angular velocity in the world (rad/s).
    pub camera_omega: [f32; 4],
}

/// Colours the moments shader tells apart: the palette's size.
pub const MAX_LABELS: usize = super::scene::PALETTE.len();

/// α = 1 in the moments shader's fixed point.
pub const ALPHA_ONE: u32 = 4096;

/// Pixels per side of a moments workgroup.
pub const TILE: u32 = 16;

/// The square a marker impostor is drawn on (`marker_square` in
/// shaders/scene.wgsl) holds the silhouette cone's section grown by this
/// factor, plus a margin in pixels: [`MARKER_MARGIN_PX`] in a pinhole view,
/// [`MARKER_LENS_MARGIN_PX`] through a lens (whose bend of the square's
/// edges the wider margin covers). `footprint::marker_reach` bounds the
/// same square: a window rendered around a marker is its whole view's
/// pixels only while the two agree, so both take these.
pub const MARKER_SQUARE_GROWTH: f64 = 1.05;
pub const MARKER_MARGIN_PX: f64 = 1.5;
pub const MARKER_LENS_MARGIN_PX: f64 = 3.0;

/// The moments shader's uniform (`Params` in moments.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MomentsParams {
    pub width: u32,
    pub height: u32,
    /// Palette colours in use.
    pub labels: u32,
    /// 1 / MIN_SNAP of the CPU extractor: α < 1/n is dropped, α > 1 − 1/n
    /// counts as 1.
    pub snap_inverse: u32,
    /// Palette colour of each label, rgb, and the determinant of its
    /// least-squares coverage system.
    pub palette: [[u32; 4]; MAX_LABELS],
}

/// One window to sum (`Job` in moments.wgsl): robot `label` (0-based) of
/// a view, its window and its labelled box, inclusive corners (u0, v0, u1,
/// v1).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MomentsJob {
    pub label: u32,
    /// WGSL aligns the `vec4<u32>` that follows to 16 bytes.
    pub _pad: [u32; 3],
    pub window: [u32; 4],
    pub bbox: [u32; 4],
}

/// One robot's sums in one view, as the moments shader leaves them: words
/// of a flat `array<atomic<u32>>`, addressed in the shader by the
/// `STAT_*` offsets [`shader_source`] generates from this layout.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct LabelStats {
    /// u_min, v_min, u_max, v_max of the pixels of this colour.
    pub bbox: [u32; 4],
    pub count: u32,
    /// Σ α·ALPHA_ONE, and the same weighted by the offsets from the
    /// window's corner: 64-bit sums as (low, high) words.
    pub s0: [u32; 2],
    pub su: [u32; 2],
    pub sv: [u32; 2],
    /// Grey pixels of the window outside the box, and how many of them
    /// have α ≠ 0.
    pub ring: u32,
    pub ring_nonzero: u32,
}

/// `LabelStats` in 32-bit words.
pub const STATS_STRIDE: usize = std::mem::size_of::<LabelStats>() / 4;

impl LabelStats {
    /// What a frame resets the stats to: an empty box (min at the maximum),
    /// every sum zero.
    pub const RESET: LabelStats = LabelStats {
        bbox: [u32::MAX, u32::MAX, 0, 0],
        count: 0,
        s0: [0; 2],
        su: [0; 2],
        sv: [0; 2],
        ring: 0,
        ring_nonzero: 0,
    };
}

/// The constants of this module as WGSL declarations.
fn wgsl_constants() -> String {
    let word = |offset: usize| offset / 4;
    let stat = |name: &str, offset: usize| format!("const STAT_{name}: u32 = {}u;\n", word(offset));
    use std::mem::offset_of;
    [
        format!("const MAX_LABELS: u32 = {MAX_LABELS}u;\n"),
        format!("const ALPHA_ONE: u32 = {ALPHA_ONE}u;\n"),
        format!("const TILE: u32 = {TILE}u;\n"),
        format!("const MARKER_SQUARE_GROWTH: f32 = {MARKER_SQUARE_GROWTH:?};\n"),
        format!("const MARKER_MARGIN_PX: f32 = {MARKER_MARGIN_PX:?};\n"),
        format!("const MARKER_LENS_MARGIN_PX: f32 = {MARKER_LENS_MARGIN_PX:?};\n"),
        format!("const STATS_STRIDE: u32 = {STATS_STRIDE}u;\n"),
        {
            let [r, g, b] = super::scene::BACKGROUND;
            format!("const BACKGROUND: vec3<f32> = vec3<f32>({r:?}, {g:?}, {b:?});\n")
        },
        stat("U_MIN", offset_of!(LabelStats, bbox)),
        stat("V_MIN", offset_of!(LabelStats, bbox) + 4),
        stat("U_MAX", offset_of!(LabelStats, bbox) + 8),
        stat("V_MAX", offset_of!(LabelStats, bbox) + 12),
        stat("COUNT", offset_of!(LabelStats, count)),
        stat("S0", offset_of!(LabelStats, s0)),
        stat("SU", offset_of!(LabelStats, su)),
        stat("SV", offset_of!(LabelStats, sv)),
        stat("RING", offset_of!(LabelStats, ring)),
        stat("RING_NONZERO", offset_of!(LabelStats, ring_nonzero)),
    ]
    .concat()
}

/// A shader's WGSL with the shared constants declared before it.
pub fn shader_source(body: &str) -> String {
    format!(
        "// Constants shared with Rust (src/render/gpu_types.rs), generated.\n{}\n{body}",
        wgsl_constants()
    )
}

/// The WGSL of the scene pass (links, joints, posts, markers).
pub fn scene_shader() -> String {
    shader_source(include_str!("../../shaders/scene.wgsl"))
}

/// The WGSL of the moments passes (GPU feature extraction).
pub fn moments_shader() -> String {
    shader_source(include_str!("../../shaders/moments.wgsl"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::naga;

    /// Size and member offsets of WGSL struct `name` in `source`.
    fn wgsl_layout(source: &str, name: &str) -> (u32, Vec<(String, u32)>) {
        let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        let members = members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
            .collect();
        (layouter[handle].size, members)
    }

    #[test]
    fn gpu_types_match_their_wgsl_mirrors() {
        use std::mem::{offset_of, size_of};
        let scene = scene_shader();
        let (size, members) = wgsl_layout(&scene, "View");
        assert_eq!(size as usize, size_of::<ViewUniform>());
        assert_eq!(
            members,
            [
                ("proj".to_string(), offset_of!(ViewUniform, proj) as u32),
                ("view".to_string(), offset_of!(ViewUniform, view) as u32),
                ("intrinsics".to_string(), offset_of!(ViewUniform, intrinsics) as u32),
                ("lens".to_string(), offset_of!(ViewUniform, lens) as u32),
                ("lens_k3".to_string(), offset_of!(ViewUniform, lens_k3) as u32),
                ("rolling".to_string(), offset_of!(ViewUniform, rolling) as u32),
                (
                    "camera_origin".to_string(),
                    offset_of!(ViewUniform, camera_origin) as u32
                ),
                (
                    "camera_velocity".to_string(),
                    offset_of!(ViewUniform, camera_velocity) as u32
                ),
                ("camera_omega".to_string(), offset_of!(ViewUniform, camera_omega) as u32),
            ]
        );
        let moments = moments_shader();
        let (size, members) = wgsl_layout(&moments, "Params");
        assert_eq!(size as usize, size_of::<MomentsParams>());
        let offsets: Vec<u32> = members.iter().map(|(_, o)| *o).collect();
        assert_eq!(
            offsets,
            [
                offset_of!(MomentsParams, width),
                offset_of!(MomentsParams, height),
                offset_of!(MomentsParams, labels),
                offset_of!(MomentsParams, snap_inverse),
                offset_of!(MomentsParams, palette),
            ]
            .map(|o| o as u32)
        );
        let (size, members) = wgsl_layout(&moments, "Job");
        assert_eq!(size as usize, size_of::<MomentsJob>());
        let offsets: Vec<u32> = members.iter().map(|(_, o)| *o).collect();
        assert_eq!(
            offsets,
            [
                offset_of!(MomentsJob, label),
                offset_of!(MomentsJob, window),
                offset_of!(MomentsJob, bbox),
            ]
            .map(|o| o as u32)
        );
        // The shader's 13 stats words per label are LabelStats's.
        assert_eq!(STATS_STRIDE, 13);
        assert!(moments.contains("const STAT_RING_NONZERO: u32 = 12u;"));
    }
}
