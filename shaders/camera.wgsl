// The simulated camera: pinhole projection in the optical frame (z forward, x right, y down),
// ambient + Lambert + Blinn-Phong lighting from up to 4 point lights, encoded as sRGB here (the
// colour target is plain RGBA8: see srgb_encode), and the optical-frame depth z (m) written to
// a second target (fs_main) or not at all (fs_colour). All lighting is computed in the optical
// frame.

struct Frame {
    // Optical frame -> clip space (see src/backend/sim/render/camera.rs).
    proj: mat4x4<f32>,
    // Light positions in the optical frame (m); w unused.
    light_pos: array<vec4<f32>, 4>,
    // Light colour x intensity x diffuse gain (linear RGB); w unused.
    light_color: array<vec4<f32>, 4>,
    // Ambient (linear RGB) and, in w, the number of lights.
    ambient: vec4<f32>,
};

struct Draw {
    // Mesh frame -> optical frame (a rigid transform).
    model_view: mat4x4<f32>,
    // Albedo (linear RGB), multiplied by the texture.
    color: vec4<f32>,
    // Texture-coordinate scale (x, y), specular strength, Blinn-Phong exponent (a whole number
    // below 64: see whole_pow).
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: Frame;
@group(1) @binding(0) var<uniform> draw: Draw;
@group(1) @binding(1) var albedo_tex: texture_2d<f32>;
@group(1) @binding(2) var albedo_sampler: sampler;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p_cam: vec3<f32>,
    @location(1) n_cam: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

@vertex
fn vs_main(
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
) -> VsOut {
    let p = draw.model_view * vec4<f32>(pos, 1.0);
    var out: VsOut;
    out.clip = frame.proj * p;
    out.p_cam = p.xyz;
    out.n_cam = (draw.model_view * vec4<f32>(normal, 0.0)).xyz;
    out.uv = uv * draw.params.xy;
    return out;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) depth: vec4<f32>,
};

// x^e for a whole exponent e in 0..63 by binary powering, without branches: the same value as
// pow(x, f32(e)) to float rounding, at a fraction of the cost on a CPU renderer (pow is
// exp2(e log2 x) per fragment).
fn whole_pow(x: f32, e: u32) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let x16 = x8 * x8;
    let x32 = x16 * x16;
    let low = select(1.0, x, (e & 1u) != 0u) * select(1.0, x2, (e & 2u) != 0u)
        * select(1.0, x4, (e & 4u) != 0u);
    let high = select(1.0, x8, (e & 8u) != 0u) * select(1.0, x16, (e & 16u) != 0u)
        * select(1.0, x32, (e & 32u) != 0u);
    return low * high;
}

// The textured albedo of a fragment.
fn textured(in: VsOut) -> vec3<f32> {
    return draw.color.rgb * textureSample(albedo_tex, albedo_sampler, in.uv).rgb;
}

// The sRGB encoding of a linear colour in [0, 1], for the plain 8-bit colour target. A CPU
// renderer's own encoding into an sRGB target (lavapipe's) uses the CPU's reciprocal square
// root estimate, whose last bits differ between CPU makers (and emulators), so the same scene
// rendered to different bytes on different CPUs. This is the same rational approximation,
// a x^0.375 + b x^0.5 + c (within 0.17/255 of 1.055 x^(1/2.4) - 0.055), from exact square
// roots only: every CPU renders the same bytes (docs/determinism.md).
fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    let x05 = sqrt(c);
    let x0375 = sqrt(sqrt(x05 * c));
    let curve = (0.675 * 1.0622) * x0375 + (0.325 * 1.0622) * x05 - vec3<f32>(0.0620);
    return select(curve, 12.92 * c, c <= vec3<f32>(0.0031308));
}

// The lit, sRGB-encoded colour of a fragment of albedo `albedo`.
fn shade(in: VsOut, albedo: vec3<f32>) -> vec4<f32> {
    let n = normalize(in.n_cam);
    let v = normalize(-in.p_cam);
    var lit = frame.ambient.rgb * albedo;
    let count = u32(frame.ambient.w);
    let shininess = u32(draw.params.w);
    for (var i = 0u; i < count; i = i + 1u) {
        let l = normalize(frame.light_pos[i].xyz - in.p_cam);
        let diffuse = max(dot(n, l), 0.0);
        let h = normalize(l + v);
        let specular = select(0.0, whole_pow(max(dot(n, h), 0.0), shininess), diffuse > 0.0);
        lit = lit + frame.light_color[i].rgb * (albedo * diffuse + vec3<f32>(draw.params.z * specular));
    }
    return vec4<f32>(srgb_encode(clamp(lit, vec3<f32>(0.0), vec3<f32>(1.0))), 1.0);
}

fn with_depth(in: VsOut, colour: vec4<f32>) -> FsOut {
    var out: FsOut;
    out.color = colour;
    out.depth = vec4<f32>(in.p_cam.z, 0.0, 0.0, 0.0);
    return out;
}

// Colour and optical depth of a textured mesh.
@fragment
fn fs_main(in: VsOut) -> FsOut {
    return with_depth(in, shade(in, textured(in)));
}

// Colour and optical depth of an untextured mesh: its albedo alone, no texture sample.
@fragment
fn fs_main_flat(in: VsOut) -> FsOut {
    return with_depth(in, shade(in, draw.color.rgb));
}

// Colour only (what the simulated cameras deliver) of a textured mesh.
@fragment
fn fs_colour(in: VsOut) -> @location(0) vec4<f32> {
    return shade(in, textured(in));
}

// Colour only of an untextured mesh.
@fragment
fn fs_colour_flat(in: VsOut) -> @location(0) vec4<f32> {
    return shade(in, draw.color.rgb);
}
