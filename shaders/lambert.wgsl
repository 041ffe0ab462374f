// Lambert-shaded meshes and the ground plane. Two-sided lighting (|n·l|) so that meshes with
// inconsistent winding still shade; `light.w` is the ambient share (1 = unlit flat colour).

struct Draw {
    mvp: mat4x4<f32>,
    model: mat4x4<f32>,
    normal_mat: mat4x4<f32>,
    color: vec4<f32>,
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> draw: Draw;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>) -> VsOut {
    var out: VsOut;
    out.clip = draw.mvp * vec4<f32>(pos, 1.0);
    out.normal = (draw.normal_mat * vec4<f32>(normal, 0.0)).xyz;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let len = length(in.normal);
    var diffuse = 1.0;
    if (len > 1e-12) {
        diffuse = abs(dot(in.normal / len, normalize(draw.light.xyz)));
    }
    let ambient = clamp(draw.light.w, 0.0, 1.0);
    let shade = ambient + (1.0 - ambient) * diffuse;
    return vec4<f32>(draw.color.rgb * shade, draw.color.a);
}
