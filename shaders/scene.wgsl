// The scene: instanced unit meshes in world space, one view per pass.
// Markers are emissive (colour.a = 1): a uniform colour, so each marker's
// image is a uniformly coloured ellipse. Everything else is lit by one
// directional light plus ambient so the arms read as solids.

struct View {
    // World -> clip space, built on the CPU from the model's camera pose
    // and intrinsics (src/render/camera.rs): the only geometry here.
    view_proj: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // Instance: columns of the linear part, translation, colour.
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) colour: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) colour: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    let linear = mat3x3<f32>(v.m0.xyz, v.m1.xyz, v.m2.xyz);
    let world = linear * v.position + v.m3.xyz;
    // Normals transform with the cofactor matrix (det · M^-T), which stays
    // right under the non-uniform scales of links and posts.
    let n = v.normal.x * cross(v.m1.xyz, v.m2.xyz)
          + v.normal.y * cross(v.m2.xyz, v.m0.xyz)
          + v.normal.z * cross(v.m0.xyz, v.m1.xyz);
    var out: VertexOut;
    out.clip = view.view_proj * vec4<f32>(world, 1.0);
    out.normal = n;
    out.colour = v.colour;
    return out;
}

// Direction towards the light: above the plane, a little to the side.
const LIGHT_DIR: vec3<f32> = vec3<f32>(0.3, 0.5, 1.0);
const AMBIENT: f32 = 0.35;
const DIFFUSE: f32 = 0.65;

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    if (in.colour.a > 0.5) {
        return vec4<f32>(in.colour.rgb, 1.0);
    }
    let n = normalize(in.normal);
    let shade = AMBIENT + DIFFUSE * abs(dot(n, normalize(LIGHT_DIR)));
    return vec4<f32>(in.colour.rgb * shade, 1.0);
}
