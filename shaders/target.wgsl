// The planar target. Two fragment entry points:
// - fs_plane + fs_dot: the generated dot pattern drawn analytically: the bare plane, then one
//   quad per dot in which each pixel gets the exact area fraction of its (box) footprint
//   covered by the dot, for a locally straight dot edge:
//   the footprint on the plane is spanned by the screen derivatives of the plane coordinates,
//   so the signed distance to a dot edge varies over the pixel as sd0 + gx*x + gy*y with
//   x, y uniform in [-1/2, 1/2]; the covered fraction is the CDF of that sum (trapezoid law).
// - fs_texture: a custom image, mip-mapped, sampled trilinearly.
// The printed face is the front face (counter-clockwise seen from the target's +z); the back
// face shows the plain colour `draw.color`.

struct Draw {
    mvp: mat4x4<f32>,
    model: mat4x4<f32>,
    normal_mat: mat4x4<f32>,
    color: vec4<f32>,
    light: vec4<f32>,
};

struct Dots {
    // x: number of dots.
    count: vec4<u32>,
    plane_color: vec4<f32>,
    // (cx, cy, r, 0) in metres, target frame.
    geom: array<vec4<f32>, 16>,
    color: array<vec4<f32>, 16>,
};

@group(0) @binding(0) var<uniform> draw: Draw;
@group(1) @binding(0) var tex: texture_2d<f32>;
@group(1) @binding(1) var samp: sampler;
@group(1) @binding(2) var<uniform> dots: Dots;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) plane: vec2<f32>,
    // Dot index for the per-dot quads (their uv.x).
    @location(2) @interpolate(flat) idx: u32,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) uv: vec2<f32>) -> VsOut {
    var out: VsOut;
    out.clip = draw.mvp * vec4<f32>(pos, 1.0);
    out.uv = uv;
    out.plane = pos.xy;
    out.idx = u32(max(uv.x, 0.0) + 0.5);
    return out;
}

@fragment
fn fs_texture(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Sample unconditionally (uniform control flow for the implicit derivatives).
    let c = textureSample(tex, samp, in.uv);
    if (front) {
        return vec4<f32>(c.rgb, 1.0);
    }
    return vec4<f32>(draw.color.rgb, 1.0);
}

// The bare plane under the analytic dots.
@fragment
fn fs_plane(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return vec4<f32>(select(draw.color.rgb, dots.plane_color.rgb, front), 1.0);
}

// P(a*X + b*Y < s) for X, Y uniform on [-1/2, 1/2], a >= b > 0: the second difference of
// the squared ramp, branch-free (b is kept >= a/1000 by the caller). Exactly 0 or 1 once
// |s| >= (a + b) / 2: there the four squares are large next to 2ab and their difference in
// f32 would lose the digits (a pixel deep inside a dot seen nearly along a grid axis came
// out several per cent light).
fn ramp2(x: f32) -> f32 {
    let r = max(x, 0.0);
    return r * r;
}

fn box_cdf(s: f32, a: f32, b: f32) -> f32 {
    let h = 0.5 * (a + b);
    let t = s + h;
    let v = ramp2(t) - ramp2(t - a) - ramp2(t - b) + ramp2(t - a - b);
    let inside = clamp(v / (2.0 * a * b), 0.0, 1.0);
    return select(select(inside, 1.0, s >= h), 0.0, s <= -h);
}

// One dot's quad (a square around it reaching half-way to the nearest other dot at most, so
// that no two quads overlap, and clipped to the plane; drawn over the plane): plane colour
// blended with the dot colour by the covered fraction of the pixel.
@fragment
fn fs_dot(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let jx = dpdx(in.plane);
    let jy = dpdy(in.plane);
    let i = min(in.idx, 15u);
    let g = dots.geom[i];
    let d = in.plane - g.xy;
    let dist = max(length(d), 1e-9);
    let nrm = d / dist;
    let gx = abs(dot(nrm, jx));
    let gy = abs(dot(nrm, jy));
    let a = max(max(gx, gy), 1e-12);
    let b = max(min(gx, gy), 1e-3 * a);
    let rgb = mix(dots.plane_color.rgb, dots.color[i].rgb, box_cdf(g.z - dist, a, b));
    return vec4<f32>(select(draw.color.rgb, rgb, front), 1.0);
}

// A constant colour over the whole viewport (one triangle from the vertex index): the
// background of a region redrawn without clearing the rest of the image.
@vertex
fn vs_fill(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32(i32(i & 1u) * 4 - 1);
    let y = f32(i32(i >> 1u) * 4 - 1);
    return vec4<f32>(x, y, 0.5, 1.0);
}

@fragment
fn fs_fill() -> @location(0) vec4<f32> {
    return draw.color;
}
