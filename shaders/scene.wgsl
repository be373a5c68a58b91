// The scene, one view per pass: instanced unit meshes in world space
// (links, joints, posts; marker spheres in the orthographic overview), and
// in the pinhole views the markers as analytically antialiased impostors.
//
// Markers are emissive: a uniform colour, so each marker's image is a
// uniformly coloured ellipse. Everything else is grey, lit by one
// directional light plus ambient so the arms read as solids.

// Mirrors `ViewUniform` of src/render/gpu_types.rs.
struct View {
    // Camera (or, for the overview, world) -> clip space.
    proj: mat4x4<f32>,
    // World -> camera frame, X_c = R (P - c).
    view: mat4x4<f32>,
    // f, cx, cy in pixels (pinhole views; unused by the overview).
    // All three matrices and numbers are built on the CPU from the
    // model's camera pose and intrinsics (src/render/camera.rs).
    intrinsics: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;

struct InstanceIn {
    // Columns of the linear part, translation, colour (a = 1: emissive).
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) colour: vec4<f32>,
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    // Lit colour: flat faces (every cube face) shade alike at each vertex,
    // so lighting per vertex is lighting per fragment for them, and on the
    // 24-sided cylinders the interpolation is within a grey level or so;
    // per fragment it cost llvmpipe ~0.15 ms of every 640 × 640 view.
    @location(0) colour: vec3<f32>,
};

@vertex
fn vs_mesh(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>, inst: InstanceIn) -> MeshOut {
    let linear = mat3x3<f32>(inst.m0.xyz, inst.m1.xyz, inst.m2.xyz);
    let world = linear * position + inst.m3.xyz;
    // Normals transform with the cofactor matrix (det · M^-T), which stays
    // right under the non-uniform scales of links and posts.
    let n = normal.x * cross(inst.m1.xyz, inst.m2.xyz)
          + normal.y * cross(inst.m2.xyz, inst.m0.xyz)
          + normal.z * cross(inst.m0.xyz, inst.m1.xyz);
    var out: MeshOut;
    out.clip = view.proj * (view.view * vec4<f32>(world, 1.0));
    if (inst.colour.a > 0.5) {
        out.colour = inst.colour.rgb;
    } else {
        out.colour = inst.colour.rgb * (AMBIENT + DIFFUSE * abs(dot(normalize(n), normalize(LIGHT_DIR))));
    }
    return out;
}

// Direction towards the light: above the plane, a little to the side.
const LIGHT_DIR: vec3<f32> = vec3<f32>(0.3, 0.5, 1.0);
const AMBIENT: f32 = 0.35;
const DIFFUSE: f32 = 0.65;

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.colour, 1.0);
}

struct MarkerOut {
    @builtin(position) clip: vec4<f32>,
    // Unit direction to the sphere centre and sin of its angular radius.
    @location(0) @interpolate(flat) axis: vec3<f32>,
    @location(1) @interpolate(flat) sin_alpha: f32,
    @location(2) @interpolate(flat) colour: vec3<f32>,
};

// A sphere impostor: a square facing the camera at the sphere's front,
// large enough to hold the silhouette cone plus a few pixels, drawn as two
// triangles from the vertex index.
@vertex
fn vs_marker(@builtin(vertex_index) corner: u32, inst: InstanceIn) -> MarkerOut {
    var out: MarkerOut;
    let r = length(inst.m0.xyz);
    let c = (view.view * vec4<f32>(inst.m3.xyz, 1.0)).xyz;
    let dist = length(c);
    let axis = c / dist;
    let front = dist - r;
    out.axis = axis;
    out.sin_alpha = r / dist;
    out.colour = inst.colour.rgb;
    if (front <= 0.0 || c.z - r <= 0.0) {
        // Touching or behind the camera: not drawn.
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        return out;
    }
    var helper = vec3<f32>(1.0, 0.0, 0.0);
    if (abs(axis.x) > 0.9) {
        helper = vec3<f32>(0.0, 1.0, 0.0);
    }
    let e1 = normalize(cross(axis, helper));
    let e2 = cross(axis, e1);
    let tan_alpha = r / sqrt(dist * dist - r * r);
    let half = front * tan_alpha * 1.05 + 3.0 * front / view.intrinsics.x;
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let k = corners[corner];
    let p = axis * front + (e1 * k.x + e2 * k.y) * half;
    out.clip = view.proj * vec4<f32>(p, 1.0);
    return out;
}

// Coverage of the pixel by the sphere's image, from the silhouette cone
// q(d) = cos²α |d|² − (â·d)² (negative inside) for the ray d = (u − cx,
// v − cy, f) through the pixel centre: s = q / |∇q| is the signed distance
// to the ellipse in pixels to first order, and coverage = clamp(½ − s).
// q is symmetric about the ellipse centre, so the coverage is too, and the
// coverage-weighted centroid is the ellipse centre with no sampling bias
// from multisampling.
@fragment
fn fs_marker(in: MarkerOut) -> @location(0) vec4<f32> {
    // In the fragment stage the position is the framebuffer coordinate of
    // the pixel centre, (u + 0.5, v + 0.5).
    let d = vec3<f32>(in.clip.x - 0.5 - view.intrinsics.y, in.clip.y - 0.5 - view.intrinsics.z, view.intrinsics.x);
    let cos2_alpha = 1.0 - in.sin_alpha * in.sin_alpha;
    let ad = dot(in.axis, d);
    let q = cos2_alpha * dot(d, d) - ad * ad;
    let grad = 2.0 * (cos2_alpha * d.xy - ad * in.axis.xy);
    let s = q / max(length(grad), 1e-6);
    let coverage = clamp(0.5 - s, 0.0, 1.0);
    if (coverage <= 0.0 || ad <= 0.0) {
        discard;
    }
    return vec4<f32>(in.colour, coverage);
}

// The background of a window: what clearing the view leaves there (colour
// BACKGROUND, depth 1), drawn scissored to each window when a view is
// rendered as windows, so that the rest of the view is not cleared (the
// clears of whole targets were most of llvmpipe's time).
@vertex
fn vs_clear(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    // One triangle covering the whole view.
    let corner = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(corner * 2.0 - 1.0, 1.0, 1.0);
}

@fragment
fn fs_clear() -> @location(0) vec4<f32> {
    return vec4<f32>(BACKGROUND, 1.0);
}
