// Shaders of the emtsim 3D view (src/gui/view3d/renderer.rs builds the pipelines).
//
// Three pipelines share one uniform block:
//   * vs_mesh / fs_mesh       instanced lit cylinders (the transmitter coils)
//   * vs_point / fs_point     instanced camera-facing discs shaded as spheres (grid points)
//   * vs_segment / fs_segment instanced screen-space thick line segments
//
// Colours arrive as linear-light, premultiplied RGBA. When the render target is not an sRGB
// format (egui prefers Rgba8Unorm / Bgra8Unorm and blends in gamma space), the fragment shaders
// encode to sRGB themselves (`encode_srgb` = 1).

struct Uniforms {
    clip_from_world: mat4x4<f32>,
    eye: vec4<f32>,          // xyz: eye position (m)
    cam_right: vec4<f32>,    // xyz: unit screen-right in world
    cam_up: vec4<f32>,       // xyz: unit screen-up in world
    light_dir: vec4<f32>,    // xyz: unit direction towards the light; w: ambient term
    viewport_px: vec2<f32>,  // size of the viewport in physical pixels
    encode_srgb: u32,
    _pad: u32,
};

@group(0) @binding(0) var<uniform> u: Uniforms;

fn srgb_from_linear(c: vec3<f32>) -> vec3<f32> {
    let lower = c * 12.92;
    let higher = 1.055 * pow(max(c, vec3<f32>(0.0)), vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(higher, lower, c < vec3<f32>(0.0031308));
}

// Premultiplied linear in, what the target expects out.
fn to_target(c: vec4<f32>) -> vec4<f32> {
    if u.encode_srgb == 0u {
        return c;
    }
    if c.a <= 0.0 {
        return vec4<f32>(0.0);
    }
    let straight = c.rgb / c.a;
    return vec4<f32>(srgb_from_linear(straight) * c.a, c.a);
}

// Lambert with an ambient floor; `n` unit normal (either side lit, so open shapes never go black).
fn shade(base: vec4<f32>, n: vec3<f32>) -> vec4<f32> {
    let ambient = u.light_dir.w;
    let diffuse = abs(dot(n, u.light_dir.xyz));
    let k = ambient + (1.0 - ambient) * diffuse;
    return vec4<f32>(base.rgb * k, base.a);
}

// ---------------------------------------------------------------------------------------------
// Coils: a unit cylinder (radius 1, height 1 along z) per instance, placed by world_from_local.

struct MeshIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) color: vec4<f32>,
    @location(7) params: vec4<f32>, // x: highlight strength 0..1, y: 1 for a square body
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) highlight: f32,
};

@vertex
fn vs_mesh(v: MeshIn) -> MeshOut {
    let world_from_local = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    var p = v.position;
    var nl = v.normal;
    if (v.params.y > 0.5) {
        // A square body (printed spiral): the rim pushed out onto max(|x|, |y|) = 1, the mantle's
        // normals onto the side's.
        let m = max(abs(p.x), abs(p.y));
        if (m > 1e-6) {
            p = vec3<f32>(p.xy / m, p.z);
        }
        if (abs(nl.z) < 0.5) {
            if (abs(nl.x) >= abs(nl.y)) {
                nl = vec3<f32>(sign(nl.x), 0.0, 0.0);
            } else {
                nl = vec3<f32>(0.0, sign(nl.y), 0.0);
            }
        }
    }
    let world = world_from_local * vec4<f32>(p, 1.0);
    // Normal matrix of R·S (columns c_i = s_i R e_i) is R·S⁻¹: Σ n_i c_i / |c_i|².
    let n = v.m0.xyz * (nl.x / dot(v.m0.xyz, v.m0.xyz))
          + v.m1.xyz * (nl.y / dot(v.m1.xyz, v.m1.xyz))
          + v.m2.xyz * (nl.z / dot(v.m2.xyz, v.m2.xyz));
    var out: MeshOut;
    out.clip = u.clip_from_world * world;
    out.normal = normalize(n);
    out.color = v.color;
    out.highlight = v.params.x;
    return out;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    var c = shade(in.color, normalize(in.normal));
    c = vec4<f32>(c.rgb + in.highlight * vec3<f32>(0.30, 0.22, 0.04) * c.a, c.a);
    return to_target(c);
}

// ---------------------------------------------------------------------------------------------
// Grid points: camera-facing quads (two triangles) that draw a shaded sphere of the given radius.

struct PointIn {
    @builtin(vertex_index) vi: u32,
    @location(0) position_radius: vec4<f32>, // xyz centre (m), w radius (m)
    @location(1) color: vec4<f32>,
};

struct PointOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) color: vec4<f32>,
};

fn quad_corner(vi: u32) -> vec2<f32> {
    // (−1,−1) (1,−1) (1,1) | (−1,−1) (1,1) (−1,1)
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    return corners[vi % 6u];
}

@vertex
fn vs_point(v: PointIn) -> PointOut {
    let uv = quad_corner(v.vi);
    let r = v.position_radius.w;
    let world = v.position_radius.xyz + r * (uv.x * u.cam_right.xyz + uv.y * u.cam_up.xyz);
    var out: PointOut;
    out.clip = u.clip_from_world * vec4<f32>(world, 1.0);
    out.uv = uv;
    out.color = v.color;
    return out;
}

@fragment
fn fs_point(in: PointOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.uv, in.uv);
    if r2 > 1.0 {
        discard;
    }
    let back = cross(u.cam_right.xyz, u.cam_up.xyz);
    let n = in.uv.x * u.cam_right.xyz + in.uv.y * u.cam_up.xyz + sqrt(1.0 - r2) * back;
    return to_target(shade(in.color, normalize(n)));
}

// ---------------------------------------------------------------------------------------------
// Line segments: each instance a quad from a to b, width_px wide on screen, with square ends
// extended by half the width (so polylines join without gaps). Segments are clipped against
// the near plane (clip z = 0) in clip space before the perspective divide.

struct SegmentIn {
    @builtin(vertex_index) vi: u32,
    @location(0) a_width: vec4<f32>, // xyz start (m), w width (px)
    @location(1) b: vec4<f32>,       // xyz end (m)
    @location(2) color: vec4<f32>,
};

struct SegmentOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_segment(v: SegmentIn) -> SegmentOut {
    var ca = u.clip_from_world * vec4<f32>(v.a_width.xyz, 1.0);
    var cb = u.clip_from_world * vec4<f32>(v.b.xyz, 1.0);
    var out: SegmentOut;
    out.color = v.color;
    if ca.z < 0.0 && cb.z < 0.0 {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0); // wholly in front of the near plane: culled
        return out;
    }
    if ca.z < 0.0 {
        ca = mix(ca, cb, ca.z / (ca.z - cb.z));
    } else if cb.z < 0.0 {
        cb = mix(cb, ca, cb.z / (cb.z - ca.z));
    }
    let half_vp = 0.5 * u.viewport_px;
    let sa = ca.xy / ca.w * half_vp;
    let sb = cb.xy / cb.w * half_vp;
    var dir = sb - sa;
    let len = length(dir);
    if len < 1e-6 {
        dir = vec2<f32>(1.0, 0.0);
    } else {
        dir = dir / len;
    }
    let normal = vec2<f32>(-dir.y, dir.x);
    let corner = quad_corner(v.vi); // x: −1 start / +1 end, y: side
    let half_w = 0.5 * v.a_width.w;
    var c = select(ca, cb, corner.x > 0.0);
    let offset_px = normal * corner.y * half_w + dir * corner.x * half_w;
    c = vec4<f32>(c.xy + offset_px / half_vp * c.w, c.z - 1e-5 * c.w, c.w);
    out.clip = c;
    return out;
}

@fragment
fn fs_segment(in: SegmentOut) -> @location(0) vec4<f32> {
    return to_target(in.color);
}
