// The planar target. Two fragment entry points:
// - fs_plane + fs_dot: the generated dot pattern drawn analytically: the bare plane, then one
//   quad per dot in which each pixel gets the exact area fraction of its (box) footprint
//   covered by the dot, for a locally straight dot edge:
//   the footprint on the plane is spanned by the screen derivatives of the plane coordinates,
//   so the signed distance to a dot edge varies over the pixel as sd0 + gx*x + gy*y with
//   x, y uniform in [-1/2, 1/2]; the covered fraction is the CDF of that sum (trapezoid law).
// - fs_texture: a custom image, mip-mapped, sampled trilinearly.
// - fs_picture: a picture (sRGB texture: the sampler decodes its values to linear light
//   before filtering), mip-mapped in linear light, sampled trilinearly; the filtered linear
//   colour is encoded back to sRGB, so a fronto-parallel view at one texel per pixel writes
//   the picture's own values. fs_picture_lens samples at the
//   plane point of each pixel's undistorted ray (exact through the lens, like the dots).
// Through a lens (the *_lens pipelines, camera views only): vs_lens moves each vertex to its
// distorted pixel A distort(m), so triangles land approximately where the lens puts them, and
// fs_dot_lens finds each pixel's exact point on the plane by undistorting the pixel centre's
// normalised coordinates (Newton steps) and meeting the plane with that ray, so the dots'
// coverage is exact; the plane's outline and the texture follow the distorted triangle
// corners only.
// The printed face is the front face (counter-clockwise seen from the target's +z); the back
// face shows the plain colour `draw.color`.

struct Draw {
    mvp: mat4x4<f32>,
    model: mat4x4<f32>,
    normal_mat: mat4x4<f32>,
    color: vec4<f32>,
    light: vec4<f32>,
    // T_tc: the target frame from the camera's optical frame.
    target_from_camera: mat4x4<f32>,
    // (k1, k2, p1, p2), Brown-Conrady on normalised coordinates.
    lens: vec4<f32>,
    // (fx, fy, u0, v0).
    intr: vec4<f32>,
    // (skew, width, height, lens on when > 0.5).
    intr2: vec4<f32>,
};

struct Dots {
    // x: number of dots.
    count: vec4<u32>,
    plane_color: vec4<f32>,
    // (cx, cy, r, 0) in metres, target frame.
    geom: array<vec4<f32>, 16>,
    color: array<vec4<f32>, 16>,
    // A picture's (half width, half height, 0, 0) in metres, target frame.
    picture: vec4<f32>,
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

// x_d = x (1 + k1 r^2 + k2 r^4) + 2 p1 x y + p2 (r^2 + 2 x^2), y_d likewise.
fn distort(m: vec2<f32>) -> vec2<f32> {
    let k = draw.lens;
    let r2 = dot(m, m);
    let radial = 1.0 + k.x * r2 + k.y * r2 * r2;
    return vec2<f32>(
        m.x * radial + 2.0 * k.z * m.x * m.y + k.w * (r2 + 2.0 * m.x * m.x),
        m.y * radial + k.z * (r2 + 2.0 * m.y * m.y) + 2.0 * k.w * m.x * m.y,
    );
}

// Ideal normalised coordinates of distorted ones: Newton's method on distort(m) = md from md,
// with the analytic Jacobian (a b; c d) = d(x_d, y_d)/d(x, y).
fn undistort(md: vec2<f32>) -> vec2<f32> {
    let k = draw.lens;
    var m = md;
    for (var i = 0; i < 8; i++) {
        let r2 = dot(m, m);
        let radial = 1.0 + k.x * r2 + k.y * r2 * r2;
        let dr = 2.0 * k.x + 4.0 * k.y * r2;
        let a = radial + m.x * dr * m.x + 2.0 * k.z * m.y + 6.0 * k.w * m.x;
        let b = m.x * dr * m.y + 2.0 * k.z * m.x + 2.0 * k.w * m.y;
        let d = radial + m.y * dr * m.y + 6.0 * k.z * m.y + 2.0 * k.w * m.x;
        let det = a * d - b * b;
        let e = distort(m) - md;
        let safe = select(det, 1e-6, abs(det) < 1e-6);
        m -= vec2<f32>(d * e.x - b * e.y, a * e.y - b * e.x) / safe;
    }
    return m;
}

fn pixel_of_normalized(m: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(
        draw.intr.x * m.x + draw.intr2.x * m.y + draw.intr.z,
        draw.intr.y * m.y + draw.intr.w,
    );
}

fn normalized_of_pixel(p: vec2<f32>) -> vec2<f32> {
    let y = (p.y - draw.intr.w) / draw.intr.y;
    return vec2<f32>((p.x - draw.intr.z - draw.intr2.x * y) / draw.intr.x, y);
}

// The point of the target plane (target frame, z = 0) seen at pixel p (crate convention)
// through the lens: the ray of undistort(A^-1 p) met with the plane.
fn plane_at_pixel(p: vec2<f32>) -> vec2<f32> {
    let tc = draw.target_from_camera;
    let m = undistort(normalized_of_pixel(p));
    let dir = mat3x3<f32>(tc[0].xyz, tc[1].xyz, tc[2].xyz) * vec3<f32>(m, 1.0);
    let o = tc[3].xyz;
    let s = -o.z / select(dir.z, 1e-9, abs(dir.z) < 1e-9);
    return o.xy + s * dir.xy;
}

// Clip position of a target-frame vertex through the lens: the pinhole clip position with
// x, y moved to the distorted pixel (clip w is the depth z, unchanged by the lens).
fn clip_through_lens(pos: vec3<f32>, clip: vec4<f32>) -> vec4<f32> {
    let tc = draw.target_from_camera;
    let r = mat3x3<f32>(tc[0].xyz, tc[1].xyz, tc[2].xyz);
    let xc = transpose(r) * (pos - tc[3].xyz);
    if (xc.z <= 1e-6) {
        return clip;
    }
    let p = pixel_of_normalized(distort(xc.xy / xc.z));
    let ndc = vec2<f32>(
        2.0 * (p.x + 0.5) / draw.intr2.y - 1.0,
        1.0 - 2.0 * (p.y + 0.5) / draw.intr2.z,
    );
    return vec4<f32>(ndc * clip.w, clip.z, clip.w);
}

fn vertex_out(clip: vec4<f32>, pos: vec3<f32>, uv: vec2<f32>) -> VsOut {
    var out: VsOut;
    out.clip = clip;
    out.uv = uv;
    out.plane = pos.xy;
    out.idx = u32(max(uv.x, 0.0) + 0.5);
    return out;
}

// The pinhole camera (and every outside view).
@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) uv: vec2<f32>) -> VsOut {
    return vertex_out(draw.mvp * vec4<f32>(pos, 1.0), pos, uv);
}

// The camera in hand through its lens: each vertex at its distorted pixel. A pipeline of its
// own, so that the pinhole path carries none of the lens code.
@vertex
fn vs_lens(@location(0) pos: vec3<f32>, @location(1) uv: vec2<f32>) -> VsOut {
    let clip = draw.mvp * vec4<f32>(pos, 1.0);
    return vertex_out(clip_through_lens(pos, clip), pos, uv);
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

// Linear light to sRGB (IEC 61966-2-1), per channel, input clamped to [0, 1].
fn srgb_encode(linear: vec3<f32>) -> vec3<f32> {
    let c = clamp(linear, vec3<f32>(0.0), vec3<f32>(1.0));
    let lo = 12.92 * c;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - vec3<f32>(0.055);
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

fn picture_fragment(uv: vec2<f32>, front: bool) -> vec4<f32> {
    // Sample unconditionally (uniform control flow for the implicit derivatives).
    let c = textureSample(tex, samp, uv);
    return vec4<f32>(select(draw.color.rgb, srgb_encode(c.rgb), front), 1.0);
}

@fragment
fn fs_picture(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return picture_fragment(in.uv, front);
}

// Through the lens: the texture coordinates of the plane point of the pixel centre's
// undistorted ray, u = x / w + 1/2, v = 1/2 - y / h.
@fragment
fn fs_picture_lens(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let plane = plane_at_pixel(in.clip.xy - vec2<f32>(0.5, 0.5));
    let extent = max(dots.picture.xy, vec2<f32>(1e-9));
    let uv = vec2<f32>(0.5 + 0.5 * plane.x / extent.x, 0.5 - 0.5 * plane.y / extent.y);
    return picture_fragment(uv, front);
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
// The dot colour at a fragment whose point on the target plane is `plane` (the covered
// fraction of the pixel from the plane's screen-space derivatives).
fn dot_fragment(plane: vec2<f32>, idx: u32, front: bool) -> vec4<f32> {
    let jx = dpdx(plane);
    let jy = dpdy(plane);
    let i = min(idx, 15u);
    let g = dots.geom[i];
    let d = plane - g.xy;
    let dist = max(length(d), 1e-9);
    let nrm = d / dist;
    let gx = abs(dot(nrm, jx));
    let gy = abs(dot(nrm, jy));
    let a = max(max(gx, gy), 1e-12);
    let b = max(min(gx, gy), 1e-3 * a);
    let rgb = mix(dots.plane_color.rgb, dots.color[i].rgb, box_cdf(g.z - dist, a, b));
    return vec4<f32>(select(draw.color.rgb, rgb, front), 1.0);
}

@fragment
fn fs_dot(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return dot_fragment(in.plane, in.idx, front);
}

// Through the lens: the plane point of the pixel centre's undistorted ray.
@fragment
fn fs_dot_lens(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return dot_fragment(plane_at_pixel(in.clip.xy - vec2<f32>(0.5, 0.5)), in.idx, front);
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
