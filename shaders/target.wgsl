// Unlit textured quad: the planar target. The printed face is the front face (counter-
// clockwise seen from the target's +z); the back face shows the plain colour `color`.

struct Draw {
    mvp: mat4x4<f32>,
    model: mat4x4<f32>,
    normal_mat: mat4x4<f32>,
    color: vec4<f32>,
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> draw: Draw;
@group(1) @binding(0) var tex: texture_2d<f32>;
@group(1) @binding(1) var samp: sampler;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) uv: vec2<f32>) -> VsOut {
    var out: VsOut;
    out.clip = draw.mvp * vec4<f32>(pos, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Sample unconditionally (uniform control flow for the implicit derivatives).
    let c = textureSample(tex, samp, in.uv);
    if (front) {
        return vec4<f32>(c.rgb, 1.0);
    }
    return vec4<f32>(draw.color.rgb, 1.0);
}
