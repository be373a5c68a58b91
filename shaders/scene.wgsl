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
    // The lens (OpenCV's Brown–Conrady): k1, k2, p1, p2, then k3.
    lens: vec4<f32>,
    lens_k3: vec4<f32>,
    // Rolling shutter: line time ℓ (s), the row read at the stamp,
    // (H − 1)/2, and the first and last rows' read times (s); the camera's optical centre, velocity and angular
    // velocity in the world (the `_rolling` entry points only).
    rolling: vec4<f32>,
    camera_origin: vec4<f32>,
    camera_velocity: vec4<f32>,
    camera_omega: vec4<f32>,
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

// The square an impostor is drawn on: facing the camera at the sphere's
// front, large enough to hold the silhouette cone's section, grown by
// MARKER_SQUARE_GROWTH and `margin_px` more pixels (in the image at least
// as much: the square faces the camera); `visible` is false for a sphere
// touching or behind the camera, which is not drawn. Both entry points
// share it, and footprint.rs's marker_reach bounds the same square.
struct MarkerSquare {
    visible: bool,
    // The sphere's centre in the camera frame and its radius.
    centre: vec3<f32>,
    radius: f32,
    // The square's centre is axis * front, its half-side `half` along e1, e2.
    axis: vec3<f32>,
    front: f32,
    e1: vec3<f32>,
    e2: vec3<f32>,
    half: f32,
};

fn marker_square(inst: InstanceIn, margin_px: f32) -> MarkerSquare {
    return marker_square_at((view.view * vec4<f32>(inst.m3.xyz, 1.0)).xyz, length(inst.m0.xyz), margin_px);
}

// marker_square of a sphere of `radius` whose centre is at `centre` in
// the camera frame.
fn marker_square_at(centre: vec3<f32>, radius: f32, margin_px: f32) -> MarkerSquare {
    var sq: MarkerSquare;
    sq.radius = radius;
    sq.centre = centre;
    let r = sq.radius;
    let c = sq.centre;
    let dist = length(c);
    sq.axis = c / dist;
    sq.front = dist - r;
    sq.visible = !(sq.front <= 0.0 || c.z - r <= 0.0);
    if (!sq.visible) {
        return sq;
    }
    var helper = vec3<f32>(1.0, 0.0, 0.0);
    if (abs(sq.axis.x) > 0.9) {
        helper = vec3<f32>(0.0, 1.0, 0.0);
    }
    sq.e1 = normalize(cross(sq.axis, helper));
    sq.e2 = cross(sq.axis, sq.e1);
    let tan_alpha = r / sqrt(dist * dist - r * r);
    sq.half = sq.front * tan_alpha * MARKER_SQUARE_GROWTH + margin_px * sq.front / view.intrinsics.x;
    return sq;
}

// What an impostor's fragments need of its sphere: the direction to its
// centre, the sine of its angular radius and its colour.
fn marker_out(inst: InstanceIn, sq: MarkerSquare) -> MarkerOut {
    var out: MarkerOut;
    out.axis = sq.axis;
    out.sin_alpha = sq.radius / length(sq.centre);
    out.colour = inst.colour.rgb;
    if (!sq.visible) {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    }
    return out;
}

// A sphere impostor: the square of marker_square, MARKER_MARGIN_PX wider
// than the silhouette, drawn as two triangles from the vertex index.
// Coverage is nonzero only within about half a pixel outside the
// silhouette, so 1.5 px leaves a pixel for multisample points and for the
// first-order distance; a wider square shades more pixels only to discard
// them (3 px cost llvmpipe ~5 % more of a windowed frame's rasterising).
@vertex
fn vs_marker(@builtin(vertex_index) corner: u32, inst: InstanceIn) -> MarkerOut {
    let sq = marker_square(inst, MARKER_MARGIN_PX);
    var out = marker_out(inst, sq);
    if (!sq.visible) {
        return out;
    }
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let k = corners[corner];
    let p = sq.axis * sq.front + (sq.e1 * k.x + sq.e2 * k.y) * sq.half;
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

// The background of a view rendered as windows, one rectangle per
// instance (`BackgroundRect` of src/render/gpu_types.rs): what a clear
// leaves there (colour BACKGROUND, depth 1). The rest of the view is not
// cleared (clears of whole targets were most of llvmpipe's time).
struct BackgroundRect {
    // x0, y0, x1, y1 in normalised device coordinates.
    @location(0) ndc: vec4<f32>,
};

@vertex
fn vs_background(@builtin(vertex_index) i: u32, rect: BackgroundRect) -> @builtin(position) vec4<f32> {
    // Two triangles, (x0, y0) (x1, y0) (x0, y1) and (x0, y1) (x1, y0)
    // (x1, y1); select, not mix, so that each corner is the rectangle's
    // own coordinate.
    let right = i == 1u || i == 4u || i == 5u;
    let far = i == 2u || i == 3u || i == 5u;
    let x = select(rect.ndc.x, rect.ndc.z, right);
    let y = select(rect.ndc.y, rect.ndc.w, far);
    return vec4<f32>(x, y, 1.0, 1.0);
}

@fragment
fn fs_background() -> @location(0) vec4<f32> {
    return vec4<f32>(BACKGROUND, 1.0);
}

// ---- Views through a lens (`[camera] distortion`) ----
// The pinhole entry points above stay as they are for pinhole views; these
// draw the same scene through the lens, in normalised camera coordinates
// exactly as OpenCV's projectPoints: r² = x² + y²,
// x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²),
// y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y.

fn distort(p: vec2<f32>) -> vec2<f32> {
    let k = view.lens;
    let r2 = dot(p, p);
    let radial = 1.0 + r2 * (k.x + r2 * (k.y + r2 * view.lens_k3.x));
    return vec2<f32>(
        p.x * radial + 2.0 * k.z * p.x * p.y + k.w * (r2 + 2.0 * p.x * p.x),
        p.y * radial + k.z * (r2 + 2.0 * p.y * p.y) + 2.0 * k.w * p.x * p.y,
    );
}

// d(x_d, y_d)/d(x, y), columns.
fn distort_jacobian(p: vec2<f32>) -> mat2x2<f32> {
    let k = view.lens;
    let r2 = dot(p, p);
    let radial = 1.0 + r2 * (k.x + r2 * (k.y + r2 * view.lens_k3.x));
    // d radial / d r²
    let dr = k.x + r2 * (2.0 * k.y + 3.0 * r2 * view.lens_k3.x);
    let xx = radial + 2.0 * p.x * p.x * dr + 2.0 * k.z * p.y + 6.0 * k.w * p.x;
    let xy = 2.0 * p.x * p.y * dr + 2.0 * k.z * p.x + 2.0 * k.w * p.y;
    let yx = 2.0 * p.x * p.y * dr + 2.0 * k.z * p.x + 2.0 * k.w * p.y;
    let yy = radial + 2.0 * p.y * p.y * dr + 6.0 * k.z * p.y + 2.0 * k.w * p.x;
    return mat2x2<f32>(vec2<f32>(xx, yx), vec2<f32>(xy, yy));
}

// The undistorted point whose image is `pd`: Newton's method from pd.
fn undistort(pd: vec2<f32>) -> vec2<f32> {
    var p = pd;
    for (var i = 0; i < 12; i++) {
        let j = distort_jacobian(p);
        let e = distort(p) - pd;
        let det = j[0].x * j[1].y - j[1].x * j[0].y;
        let step = vec2<f32>(j[1].y * e.x - j[1].x * e.y, -j[0].y * e.x + j[0].x * e.y) / det;
        p -= step;
        if (dot(step, step) < 1e-14) {
            break;
        }
    }
    return p;
}

// A camera-frame point moved along its ray's plane so that the pinhole
// projection of the result is the lens image of the point (same depth).
fn through_lens(c: vec3<f32>) -> vec3<f32> {
    if (c.z <= 0.0) {
        return c;
    }
    let d = distort(c.xy / c.z);
    return vec3<f32>(d * c.z, c.z);
}

// vs_mesh's placing and lighting of a vertex, for the entry points that
// move it further (an entry point cannot be called, and vs_mesh is left as
// it is so that pinhole views render bit for bit as before).
fn mesh_world(position: vec3<f32>, inst: InstanceIn) -> vec3<f32> {
    let linear = mat3x3<f32>(inst.m0.xyz, inst.m1.xyz, inst.m2.xyz);
    return linear * position + inst.m3.xyz;
}

fn mesh_colour(normal: vec3<f32>, inst: InstanceIn) -> vec3<f32> {
    let n = normal.x * cross(inst.m1.xyz, inst.m2.xyz)
          + normal.y * cross(inst.m2.xyz, inst.m0.xyz)
          + normal.z * cross(inst.m0.xyz, inst.m1.xyz);
    if (inst.colour.a > 0.5) {
        return inst.colour.rgb;
    }
    return inst.colour.rgb * (AMBIENT + DIFFUSE * abs(dot(normalize(n), normalize(LIGHT_DIR))));
}

// Meshes through the lens: each vertex of the finely tessellated meshes
// goes to its lens image, so edges follow the curved outline to within the
// chord error of the tessellation.
@vertex
fn vs_mesh_lens(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>, inst: InstanceIn) -> MeshOut {
    let world = mesh_world(position, inst);
    var out: MeshOut;
    out.colour = mesh_colour(normal, inst);
    let c = (view.view * vec4<f32>(world, 1.0)).xyz;
    out.clip = view.proj * vec4<f32>(through_lens(c), 1.0);
    return out;
}

// The impostor through the lens: the pinhole impostor's square (which
// holds the silhouette) taken through the lens at its corners and edge
// midpoints, boxed and grown by 2 px for the curvature in between; at
// the depth of the sphere's front. The square is MARKER_LENS_MARGIN_PX
// wider than the silhouette: the lens bends its edges.
@vertex
fn vs_marker_lens(@builtin(vertex_index) corner: u32, inst: InstanceIn) -> MarkerOut {
    let sq = marker_square(inst, MARKER_LENS_MARGIN_PX);
    var out = marker_out(inst, sq);
    if (!sq.visible) {
        return out;
    }
    var lo = vec2<f32>(1e9, 1e9);
    var hi = vec2<f32>(-1e9, -1e9);
    for (var i = -1; i <= 1; i++) {
        for (var j = -1; j <= 1; j++) {
            let p = sq.axis * sq.front + (sq.e1 * f32(i) + sq.e2 * f32(j)) * sq.half;
            if (p.z <= 0.0) {
                out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
                return out;
            }
            let d = distort(p.xy / p.z);
            lo = min(lo, d);
            hi = max(hi, d);
        }
    }
    let pad = 2.0 / view.intrinsics.x;
    lo -= vec2<f32>(pad, pad);
    hi += vec2<f32>(pad, pad);
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let k = corners[corner];
    let z = sq.centre.z - sq.radius;
    let q = mix(lo, hi, k);
    out.clip = view.proj * vec4<f32>(q * z, z, 1.0);
    return out;
}

// Coverage through the lens: the pixel centre's pre-image in the pinhole
// image, where the silhouette is the exact projected-sphere ellipse
// (q of fs_marker), and q's gradient taken back to the image through the
// lens's Jacobian, so that s = q / |∇q| is the signed distance to the
// distorted silhouette in image pixels, with the same coverage rule.
@fragment
fn fs_marker_lens(in: MarkerOut) -> @location(0) vec4<f32> {
    let f = view.intrinsics.x;
    let pd = vec2<f32>(in.clip.x - 0.5 - view.intrinsics.y, in.clip.y - 0.5 - view.intrinsics.z) / f;
    let p = undistort(pd);
    let d = vec3<f32>(p * f, f);
    let cos2_alpha = 1.0 - in.sin_alpha * in.sin_alpha;
    let ad = dot(in.axis, d);
    let q = cos2_alpha * dot(d, d) - ad * ad;
    // ∇q in pinhole pixels, then in image pixels: ∇_image q = J^-T ∇_pinhole q.
    let grad_p = 2.0 * (cos2_alpha * d.xy - ad * in.axis.xy);
    let j = distort_jacobian(p);
    let det = j[0].x * j[1].y - j[1].x * j[0].y;
    let grad = vec2<f32>(j[1].y * grad_p.x - j[0].y * grad_p.y, -j[1].x * grad_p.x + j[0].x * grad_p.y) / det;
    let s = q / max(length(grad), 1e-6);
    let coverage = clamp(0.5 - s, 0.0, 1.0);
    if (coverage <= 0.0 || ad <= 0.0) {
        discard;
    }
    return vec4<f32>(in.colour, coverage);
}

// ---- Views read by a rolling shutter (`[camera] line_time_s`) ----
// Row v is read τ = (v − v₀) ℓ after the frame's stamp (view.rolling =
// (ℓ, v₀)), and each point is drawn where it was, relative to the camera,
// when its own row was read: its camera-frame motion linearised over the
// readout from both robots' states, X(τ) = X + Ẋ τ with
// Ẋ = R (Ṗ − ȯ − ω × (P − o)) (src/vision/rolling.rs). One set of entry
// points serves pinhole views and views through a lens: with no lens the
// coefficients are zero and distort and undistort are the identity.

// InstanceIn and the instance's motion: the world velocity of its
// translation, then its turn rate about the world vertical.
struct RollingInstanceIn {
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) colour: vec4<f32>,
    @location(7) motion: vec4<f32>,
};

// Whether the view has a lens (view.lens_k3.y, set where it does): a
// pinhole view read by a rolling shutter skips the lens functions, which
// are the identity there (bit for bit), and draws its impostors on the
// pinhole's smaller square.
fn has_lens() -> bool {
    return view.lens_k3.y > 0.5;
}

// The camera-frame velocity of a world point at `p` moving at `p_dot`.
fn velocity_in_camera(p: vec3<f32>, p_dot: vec3<f32>) -> vec3<f32> {
    let relative = p_dot - view.camera_velocity.xyz - cross(view.camera_omega.xyz, p - view.camera_origin.xyz);
    return (view.view * vec4<f32>(relative, 0.0)).xyz;
}

// The image row of a camera-frame point (through the lens).
fn image_row(c: vec3<f32>) -> f32 {
    if (!has_lens()) {
        return view.intrinsics.z + view.intrinsics.x * (c.y / c.z);
    }
    return view.intrinsics.z + view.intrinsics.x * distort(c.xy / c.z).y;
}

// The τ at which the row a point moving as c + c_dot τ is on is read: the
// fixed point τ = (v(τ) − v₀) ℓ, which contracts by |v̇| ℓ a step (0.06
// at 2000 px/s and 30 µs): six steps reach f32 rounding. Held to the
// image's rows (view.rolling.zw: the first and last rows' edges), as a
// point beyond them is read by no row; the culling bounds (footprint.rs,
// swept_footprint) rely on it.
fn capture_time(c: vec3<f32>, c_dot: vec3<f32>) -> f32 {
    var tau = 0.0;
    for (var i = 0; i < 6; i++) {
        let x = c + c_dot * tau;
        if (x.z <= 0.0) {
            break;
        }
        tau = clamp((image_row(x) - view.rolling.y) * view.rolling.x, view.rolling.z, view.rolling.w);
    }
    return tau;
}

// Each vertex where it was when its row was read (moving rigidly with
// its instance: the translation's velocity plus the turn about the
// vertical), lit as vs_mesh lights it.
@vertex
fn vs_mesh_rolling(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>, inst: RollingInstanceIn) -> MeshOut {
    let placed = InstanceIn(inst.m0, inst.m1, inst.m2, inst.m3, inst.colour);
    let world = mesh_world(position, placed);
    var out: MeshOut;
    out.colour = mesh_colour(normal, placed);
    let arm = world - inst.m3.xyz;
    let p_dot = inst.motion.xyz + inst.motion.w * vec3<f32>(-arm.y, arm.x, 0.0);
    let c0 = (view.view * vec4<f32>(world, 1.0)).xyz;
    let c_dot = velocity_in_camera(world, p_dot);
    let c = c0 + c_dot * capture_time(c0, c_dot);
    if (has_lens()) {
        out.clip = view.proj * vec4<f32>(through_lens(c), 1.0);
    } else {
        out.clip = view.proj * vec4<f32>(c, 1.0);
    }
    return out;
}

struct RollingMarkerOut {
    @builtin(position) clip: vec4<f32>,
    // The sphere's centre in the camera frame at the stamp, its velocity
    // there, its radius and colour.
    @location(0) @interpolate(flat) centre: vec3<f32>,
    @location(1) @interpolate(flat) velocity: vec3<f32>,
    @location(2) @interpolate(flat) radius: f32,
    @location(3) @interpolate(flat) colour: vec3<f32>,
};

// The impostor read by a rolling shutter: the square around the sphere
// where it was when its centre's row was read, grown by how far it moves
// while the rows its image spans are read (half again for the rows'
// stretch), then taken through the lens as vs_marker_lens does.
@vertex
fn vs_marker_rolling(@builtin(vertex_index) corner: u32, inst: RollingInstanceIn) -> RollingMarkerOut {
    var out: RollingMarkerOut;
    out.centre = (view.view * vec4<f32>(inst.m3.xyz, 1.0)).xyz;
    out.velocity = velocity_in_camera(inst.m3.xyz, inst.motion.xyz);
    out.radius = length(inst.m0.xyz);
    out.colour = inst.colour.rgb;
    out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    let tau = capture_time(out.centre, out.velocity);
    let lens = has_lens();
    let margin = select(MARKER_MARGIN_PX, MARKER_LENS_MARGIN_PX, lens);
    var sq = marker_square_at(out.centre + out.velocity * tau, out.radius, margin);
    if (!sq.visible) {
        return out;
    }
    let f = view.intrinsics.x;
    let rows = sq.half * f / sq.front + margin;
    sq.half += length(out.velocity) * 1.5 * rows * view.rolling.x;
    var lo = vec2<f32>(1e9, 1e9);
    var hi = vec2<f32>(-1e9, -1e9);
    for (var i = -1; i <= 1; i++) {
        for (var j = -1; j <= 1; j++) {
            let p = sq.axis * sq.front + (sq.e1 * f32(i) + sq.e2 * f32(j)) * sq.half;
            if (p.z <= 0.0) {
                return out;
            }
            var d = p.xy / p.z;
            if (lens) {
                d = distort(d);
            }
            lo = min(lo, d);
            hi = max(hi, d);
        }
    }
    // Through a lens 2 px more for the bend between the points.
    let pad = select(0.0, 2.0 / f, lens);
    lo -= vec2<f32>(pad, pad);
    hi += vec2<f32>(pad, pad);
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let z = sq.centre.z - sq.radius;
    let q = mix(lo, hi, corners[corner]);
    out.clip = view.proj * vec4<f32>(q * z, z, 1.0);
    return out;
}

// Coverage of a pixel by the sphere where it was when the pixel's row was
// read: fs_marker_lens's rule for the silhouette cone of the sphere at
// c(τ) = c + ċ τ, τ the row's time, written as
// Q = (|c|² − r²) |d|² − (c·d)² (fs_marker's q times |c|², negative
// inside). Its gradient in image pixels takes in that τ moves with the
// row (dτ/dv = ℓ), so that s = Q / |∇Q| is the signed distance to the
// rolling-shutter silhouette, symmetric about its centre as the
// silhouette is (an affine image of the ellipse).
@fragment
fn fs_marker_rolling(in: RollingMarkerOut) -> @location(0) vec4<f32> {
    let f = view.intrinsics.x;
    let row = in.clip.y - 0.5;
    let pd = vec2<f32>(in.clip.x - 0.5 - view.intrinsics.y, row - view.intrinsics.z) / f;
    let lens = has_lens();
    var p = pd;
    if (lens) {
        p = undistort(pd);
    }
    let d = vec3<f32>(p * f, f);
    let tau = (row - view.rolling.y) * view.rolling.x;
    let c = in.centre + in.velocity * tau;
    let k = dot(c, c) - in.radius * in.radius;
    let cd = dot(c, d);
    let q = k * dot(d, d) - cd * cd;
    let grad_p = 2.0 * (k * d.xy - cd * c.xy);
    var grad = grad_p;
    if (lens) {
        let j = distort_jacobian(p);
        let det = j[0].x * j[1].y - j[1].x * j[0].y;
        grad = vec2<f32>(j[1].y * grad_p.x - j[0].y * grad_p.y, -j[1].x * grad_p.x + j[0].x * grad_p.y) / det;
    }
    grad.y += view.rolling.x * 2.0 * (dot(c, in.velocity) * dot(d, d) - cd * dot(in.velocity, d));
    let s = q / max(length(grad), 1e-6);
    let coverage = clamp(0.5 - s, 0.0, 1.0);
    if (coverage <= 0.0 || cd <= 0.0) {
        discard;
    }
    return vec4<f32>(in.colour, coverage);
}
