// Per-robot blob moments of one rendered view, computed where the image
// is (issue 7): the CPU extractor's classification and coverage estimate
// (src/vision/extract.rs) reduced to a few hundred bytes per view.
//
// Pass `classify`: every rendered pixel's label (over the windows of the
// view that were rendered) from a lookup table over all 2^24 colours,
// built on the CPU by the CPU extractor's own classifier (so the labels
// are bit-identical), into per-label bounding boxes and counts.
// Pass `moments`: over each label's window (its box grown by 2 px, as the
// CPU refines), the coverage α = (3 p·c − Σc Σp)/det of every pixel that
// is grey or of that colour, snapped as the CPU does for noise-free
// images (α < MIN_SNAP dropped, α > 1 − MIN_SNAP counted as 1), summed as fixed point
// (α·4096, exact integers) with the offsets from the window's corner;
// and the ring of label-0 pixels outside the box, whose α must be mostly
// zero for the CPU's noise estimate to be zero too (else the host falls
// back to the CPU for that view).
//
// Overflow bounds: α·4096 ≤ 4096 = 2^12 and an offset ≤ 2047 (windows
// wider are left to the CPU) make one pixel's term < 2^23; the sums are
// 64-bit, two u32 words with the carry added by hand, so no window can
// overflow them.
//
// MAX_LABELS, ALPHA_ONE, TILE, and the layout of one label's stats
// (STATS_STRIDE words; the STAT_* word offsets of `LabelStats`) are
// declared above this text by src/render/gpu_types.rs, which owns them.

// Mirrors `MomentsParams` of src/render/gpu_types.rs.
struct Params {
    width: u32,
    height: u32,
    labels: u32,
    // 1 / MIN_SNAP of src/vision/extract.rs: α < 1/n is dropped, α > 1 − 1/n counts as 1.
    snap_inverse: u32,
    // Palette colour of each label, rgb in .xyz; .w = det of its LS system.
    palette: array<vec4<u32>, MAX_LABELS>,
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

// A window of the view: for `classify` one window rendered (label and box
// unused); for `moments` robot `label` (0-based) of this view, its window
// and its box, as the host computed them from `classify`'s counts.
// Mirrors `MomentsJob` of src/render/gpu_types.rs.
struct Job {
    label: u32,
    window: vec4<u32>,
    bbox: vec4<u32>,
}

@group(0) @binding(4) var<storage, read> jobs: array<Job>;

// Dispatched as (tiles across, tiles down, windows): workgroup z is one
// window of the view that was rendered (`jobs[z].window`; the whole view
// when it was rendered whole), x and y the TILE × TILE tile of it.
@compute @workgroup_size(TILE, TILE)
fn classify(@builtin(global_invocation_id) gid: vec3<u32>) {
    let window = jobs[gid.z].window;
    let p = window.xy + gid.xy;
    if p.x > window.z || p.y > window.w {
        return;
    }
    let label = label_of(rgb_at(p));
    if label == 0u || label > params.labels {
        return;
    }
    let base = (label - 1u) * STATS_STRIDE;
    atomicMin(&stats[base + STAT_U_MIN], p.x);
    atomicMin(&stats[base + STAT_V_MIN], p.y);
    atomicMax(&stats[base + STAT_U_MAX], p.x);
    atomicMax(&stats[base + STAT_V_MAX], p.y);
    atomicAdd(&stats[base + STAT_COUNT], 1u);
}


fn add64(index: u32, value: u32) {
    let old = atomicAdd(&stats[index], value);
    if old + value < old {
        atomicAdd(&stats[index + 1u], 1u);
    }
}

// Dispatched as (tiles across, tiles down, jobs): workgroup z is the job,
// x and y the TILE × TILE tile of its window. No workgroup memory and no
// barriers: on a software rasterizer a barrier costs a context switch per
// invocation, which made a full-image tile reduction 80 ms per view.
@compute @workgroup_size(TILE, TILE)
fn moments(@builtin(global_invocation_id) gid: vec3<u32>) {
    let job = jobs[gid.z];
    let p = job.window.xy + gid.xy;
    if p.x > job.window.z || p.y > job.window.w {
        return;
    }
    let rgb = rgb_at(p);
    let label = label_of(rgb);
    let l = job.label;
    let base = l * STATS_STRIDE;
    let c = params.palette[l];
    let c_sum = c.x + c.y + c.z;
    let numerator = 3 * i32(dot(rgb, c.xyz)) - i32(c_sum * (rgb.x + rgb.y + rgb.z));
    let in_box = all(p >= job.bbox.xy) && all(p <= job.bbox.zw);
    if !in_box && label == 0u {
        atomicAdd(&stats[base + STAT_RING], 1u);
        if numerator != 0 {
            atomicAdd(&stats[base + STAT_RING_NONZERO], 1u);
        }
    }
    if label != 0u && label != l + 1u {
        return;
    }
    let det = i32(c.w);
    let n = i32(params.snap_inverse);
    if numerator <= 0 || n * numerator < det {
        return;
    }
    var alpha = ALPHA_ONE;
    if n * numerator <= (n - 1) * det {
        alpha = (u32(numerator) * ALPHA_ONE + u32(det) / 2u) / u32(det);
    }
    add64(base + STAT_S0, alpha);
    add64(base + STAT_SU, alpha * (p.x - job.window.x));
    add64(base + STAT_SV, alpha * (p.y - job.window.y));
}
