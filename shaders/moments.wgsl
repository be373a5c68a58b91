// Per-robot blob moments of one rendered view, computed where the image
// is (issue 7): the CPU extractor's classification and coverage estimate
// (src/vision/extract.rs) reduced to a few hundred bytes per view.
//
// Pass `classify`: every pixel's label from a lookup table over all 2^24
// colours, built on the CPU by the CPU extractor's own classifier (so the
// labels are bit-identical), into per-label bounding boxes and counts.
// Pass `moments`: over each label's window (its box grown by 2 px, as the
// CPU refines), the coverage α = (3 p·c − Σc Σp)/det of every pixel that
// is grey or of that colour, snapped as the CPU does for noise-free
// images (α < 0.02 dropped, α > 0.98 counted as 1), summed as fixed point
// (α·4096, exact integers) with the offsets from the window's corner;
// and the ring of label-0 pixels outside the box, whose α must be mostly
// zero for the CPU's noise estimate to be zero too (else the host falls
// back to the CPU for that view).
//
// Overflow bounds: α·4096 ≤ 4096 = 2^12 and an offset ≤ 2047 (windows
// wider are left to the CPU) make one pixel's term < 2^23, a 16×16
// workgroup's sum < 2^31 (u32, workgroup atomics); across workgroups the
// sums are 64-bit, two u32 words with the carry added by hand.

const STRIDE: u32 = 13u;
// Per label: 0 u_min, 1 v_min, 2 u_max, 3 v_max, 4 count,
// 5/6 Σα lo/hi, 7/8 Σα·du lo/hi, 9/10 Σα·dv lo/hi, 11 ring, 12 ring with α ≠ 0.
const MAX_LABELS: u32 = 24u;
const ALPHA_ONE: u32 = 4096u;

struct Params {
    width: u32,
    height: u32,
    labels: u32,
    min_pixels: u32,
    // Palette colour of each label, rgb in .xyz; .w = det of its LS system.
    palette: array<vec4<u32>, 24>,
}

@group(0) @binding(0) var image: texture_2d<f32>;
@group(0) @binding(1) var<storage, read> lut: array<u32>;
@group(0) @binding(2) var<storage, read_write> stats: array<atomic<u32>>;
@group(0) @binding(3) var<uniform> params: Params;

fn rgb_at(p: vec2<u32>) -> vec3<u32> {
    let c = textureLoad(image, vec2<i32>(p), 0);
    return vec3<u32>(round(c.rgb * 255.0));
}

// 0: no marker colour; k + 1: palette colour k.
fn label_of(rgb: vec3<u32>) -> u32 {
    let index = (rgb.x << 16u) | (rgb.y << 8u) | rgb.z;
    return (lut[index >> 2u] >> (8u * (index & 3u))) & 0xffu;
}

@compute @workgroup_size(16, 16)
fn classify(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height {
        return;
    }
    let label = label_of(rgb_at(gid.xy));
    if label == 0u || label > params.labels {
        return;
    }
    let base = (label - 1u) * STRIDE;
    atomicMin(&stats[base + 0u], gid.x);
    atomicMin(&stats[base + 1u], gid.y);
    atomicMax(&stats[base + 2u], gid.x);
    atomicMax(&stats[base + 3u], gid.y);
    atomicAdd(&stats[base + 4u], 1u);
}

// Labels whose window meets this workgroup's tile, and their partial sums.
var<workgroup> tile_labels: array<u32, 24>;
var<workgroup> tile_count: atomic<u32>;
var<workgroup> tile_n: u32;
var<workgroup> tile_windows: array<vec4<u32>, 24>;
var<workgroup> partial: array<atomic<u32>, 120>;

fn window_of(l: u32) -> vec4<u32> {
    let base = l * STRIDE;
    let lo = vec2<u32>(atomicLoad(&stats[base + 0u]), atomicLoad(&stats[base + 1u]));
    let hi = vec2<u32>(atomicLoad(&stats[base + 2u]), atomicLoad(&stats[base + 3u]));
    return vec4<u32>(
        max(lo.x, 2u) - 2u,
        max(lo.y, 2u) - 2u,
        min(hi.x + 2u, params.width - 1u),
        min(hi.y + 2u, params.height - 1u),
    );
}

fn add64(index: u32, value: u32) {
    let old = atomicAdd(&stats[index], value);
    if old + value < old {
        atomicAdd(&stats[index + 1u], 1u);
    }
}

@compute @workgroup_size(16, 16)
fn moments(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
) {
    if li == 0u {
        atomicStore(&tile_count, 0u);
    }
    if li < 120u {
        atomicStore(&partial[li], 0u);
    }
    workgroupBarrier();
    let tile_lo = wid.xy * 16u;
    let tile_hi = tile_lo + vec2<u32>(15u, 15u);
    if li < params.labels {
        let count = atomicLoad(&stats[li * STRIDE + 4u]);
        if count >= params.min_pixels {
            let w = window_of(li);
            if w.x <= tile_hi.x && w.z >= tile_lo.x && w.y <= tile_hi.y && w.w >= tile_lo.y {
                let slot = atomicAdd(&tile_count, 1u);
                tile_labels[slot] = li;
                tile_windows[slot] = w;
            }
        }
    }
    workgroupBarrier();
    if li == 0u {
        tile_n = atomicLoad(&tile_count);
    }
    let n = workgroupUniformLoad(&tile_n);
    if n == 0u {
        return;
    }
    let inside_image = gid.x < params.width && gid.y < params.height;
    var rgb = vec3<u32>(0u);
    var label = 0u;
    if inside_image {
        rgb = rgb_at(gid.xy);
        label = label_of(rgb);
    }
    let p_sum = rgb.x + rgb.y + rgb.z;
    for (var k = 0u; k < n; k++) {
        let l = tile_labels[k];
        let w = tile_windows[k];
        if !inside_image || gid.x < w.x || gid.x > w.z || gid.y < w.y || gid.y > w.w {
            continue;
        }
        let base = l * STRIDE;
        let bbox_lo = vec2<u32>(atomicLoad(&stats[base + 0u]), atomicLoad(&stats[base + 1u]));
        let bbox_hi = vec2<u32>(atomicLoad(&stats[base + 2u]), atomicLoad(&stats[base + 3u]));
        let in_box = all(gid.xy >= bbox_lo) && all(gid.xy <= bbox_hi);
        let c = params.palette[l];
        let c_sum = c.x + c.y + c.z;
        let numerator = 3 * i32(dot(rgb, c.xyz)) - i32(c_sum * p_sum);
        if !in_box && label == 0u {
            atomicAdd(&partial[k * 5u + 3u], 1u);
            if numerator != 0 {
                atomicAdd(&partial[k * 5u + 4u], 1u);
            }
        }
        if label != 0u && label != l + 1u {
            continue;
        }
        let det = i32(c.w);
        if numerator <= 0 || 50 * numerator < det {
            continue;
        }
        var alpha = ALPHA_ONE;
        if 50 * numerator <= 49 * det {
            alpha = (u32(numerator) * ALPHA_ONE + u32(det) / 2u) / u32(det);
        }
        atomicAdd(&partial[k * 5u + 0u], alpha);
        atomicAdd(&partial[k * 5u + 1u], alpha * (gid.x - w.x));
        atomicAdd(&partial[k * 5u + 2u], alpha * (gid.y - w.y));
    }
    workgroupBarrier();
    if li < n {
        let base = tile_labels[li] * STRIDE;
        add64(base + 5u, atomicLoad(&partial[li * 5u + 0u]));
        add64(base + 7u, atomicLoad(&partial[li * 5u + 1u]));
        add64(base + 9u, atomicLoad(&partial[li * 5u + 2u]));
        atomicAdd(&stats[base + 11u], atomicLoad(&partial[li * 5u + 3u]));
        atomicAdd(&stats[base + 12u], atomicLoad(&partial[li * 5u + 4u]));
    }
}
