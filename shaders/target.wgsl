// The planar target. Two fragment entry points:
// - fs_analytic: the generated dot pattern drawn analytically, each pixel the exact area
//   fraction of its (box) footprint covered by each dot, for a locally straight dot edge:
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
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) uv: vec2<f32>) -> VsOut {
    var out: VsOut;
    out.clip = draw.mvp * vec4<f32>(pos, 1.0);
    out.uv = uv;
    out.plane = pos.xy;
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

// P(a*X + b*Y < s) for X, Y uniform on [-1/2, 1/2], a >= b >= 0.
fn box_cdf(s: f32, a: f32, b: f32) -> f32 {
    let t = s + 0.5 * (a + b);
    if (t <= 0.0) {
        return 0.0;
    }
    if (t >= a + b) {
        return 1.0;
    }
    if (b < 1e-4 * a) {
        return clamp(t / a, 0.0, 1.0);
    }
    if (t <= b) {
        return t * t / (2.0 * a * b);
    }
    if (t <= a) {
        return (t - 0.5 * b) / a;
    }
    let u = a + b - t;
    return 1.0 - u * u / (2.0 * a * b);
}

@fragment
fn fs_analytic(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let jx = dpdxFine(in.plane);
    let jy = dpdyFine(in.plane);
    if (!front) {
        return vec4<f32>(draw.color.rgb, 1.0);
    }
    var rgb = dots.plane_color.rgb;
    let n = min(dots.count.x, 16u);
    for (var i = 0u; i < n; i = i + 1u) {
        let g = dots.geom[i];
        let d = in.plane - g.xy;
        let dist = length(d);
        // Pixel footprint half-extent bound: skip dots far from this pixel.
        let reach = abs(jx) + abs(jy);
        if (dist - g.z > reach.x + reach.y) {
            continue;
        }
        var cov = 1.0;
        if (dist > 1e-9) {
            let nrm = d / dist;
            let gx = abs(dot(nrm, jx));
            let gy = abs(dot(nrm, jy));
            let a = max(gx, gy);
            let b = min(gx, gy);
            if (a > 0.0) {
                // Inside fraction: P(sd0 + gx X + gy Y < 0), sd0 = dist - r.
                cov = box_cdf(g.z - dist, a, b);
            }
        }
        rgb = mix(rgb, dots.color[i].rgb, cov);
    }
    return vec4<f32>(rgb, 1.0);
}
