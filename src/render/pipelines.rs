//! The render pipelines: the target (textured, a picture, or analytic dots), with a depth buffer for
//! scenes with meshes and without one for the camera in hand's view (the target alone needs
//! no depth test), a constant fill for redrawn regions, Lambert meshes and the ground. Each
//! is built the first time it is used.

use super::gpu::{COLOR_FORMAT, DEPTH_FORMAT};

/// The pipelines the renderer draws with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// Textured target, depth-tested (outside views, ground in the camera view).
    TargetTexture,
    /// The bare plane under the analytic dots, depth-tested.
    TargetPlane,
    /// The analytic dots' quads, pulled forward in depth so that they win over the plane.
    TargetDots,
    /// Textured target, no depth attachment (the camera view of the target alone).
    FlatTexture,
    /// The bare plane, no depth attachment.
    FlatPlane,
    /// The analytic dots' quads, no depth attachment (drawn after the plane).
    FlatDots,
    /// Constant colour over the viewport, no depth attachment (a region's background).
    FlatFill,
    /// Lambert-shaded meshes.
    Mesh,
    /// The ground plane, pushed back in depth so that a target lying on it wins.
    Ground,
    /// [`Kind::TargetTexture`] through the lens.
    TargetTextureLens,
    /// [`Kind::TargetPlane`] through the lens.
    TargetPlaneLens,
    /// [`Kind::TargetDots`] through the lens.
    TargetDotsLens,
    /// [`Kind::FlatTexture`] through the lens.
    FlatTextureLens,
    /// [`Kind::FlatPlane`] through the lens.
    FlatPlaneLens,
    /// [`Kind::FlatDots`] through the lens.
    FlatDotsLens,
    /// A picture, depth-tested: sampled in linear light (sRGB texture, trilinear),
    /// written sRGB-encoded.
    TargetPicture,
    /// A picture, no depth attachment.
    FlatPicture,
    /// [`Kind::TargetPicture`] through the lens: each pixel samples the picture at the plane
    /// point of its undistorted ray.
    TargetPictureLens,
    /// [`Kind::FlatPicture`] through the lens.
    FlatPictureLens,
}

const KINDS: usize = 19;

impl Kind {
    /// The same target pipeline drawn through the camera's lens when `lens` is set (its own
    /// shader entry points, so the pinhole pipelines carry no lens code); other kinds and
    /// `lens = false` are returned unchanged.
    pub fn through_lens(self, lens: bool) -> Kind {
        if !lens {
            return self;
        }
        match self {
            Kind::TargetTexture => Kind::TargetTextureLens,
            Kind::TargetPlane => Kind::TargetPlaneLens,
            Kind::TargetDots => Kind::TargetDotsLens,
            Kind::FlatTexture => Kind::FlatTextureLens,
            Kind::FlatPlane => Kind::FlatPlaneLens,
            Kind::FlatDots => Kind::FlatDotsLens,
            Kind::TargetPicture => Kind::TargetPictureLens,
            Kind::FlatPicture => Kind::FlatPictureLens,
            other => other,
        }
    }
}

/// The shaders and layouts, and each pipeline built the first time it is drawn with (on a
/// CPU rasteriser every pipeline is a compilation, and a camera-only run needs three).
pub(super) struct Pipelines {
    device: wgpu::Device,
    samples: u32,
    target_shader: wgpu::ShaderModule,
    lambert_shader: wgpu::ShaderModule,
    target_layout: wgpu::PipelineLayout,
    mesh_layout: wgpu::PipelineLayout,
    built: [std::sync::OnceLock<wgpu::RenderPipeline>; KINDS],
}

/// Vertex of the target quad.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct TexVertex {
    pub pos: [f32; 3],
    pub uv: [f32; 2],
}

/// Vertex of a shaded mesh.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct MeshVertex {
    pub pos: [f32; 3],
    pub normal: [f32; 3],
}

/// What differs between the pipelines.
struct Spec<'a> {
    label: &'a str,
    layout: &'a wgpu::PipelineLayout,
    module: &'a wgpu::ShaderModule,
    vs_entry: &'a str,
    fs_entry: &'a str,
    vertex: Option<wgpu::VertexBufferLayout<'a>>,
    /// `None`: no depth attachment.
    depth_bias: Option<wgpu::DepthBiasState>,
}

fn make(device: &wgpu::Device, samples: u32, spec: Spec<'_>) -> wgpu::RenderPipeline {
    let buffers = [spec.vertex];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(spec.label),
        layout: Some(spec.layout),
        vertex: wgpu::VertexState {
            module: spec.module,
            entry_point: Some(spec.vs_entry),
            compilation_options: Default::default(),
            buffers: if buffers[0].is_some() { &buffers } else { &[] },
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: spec.depth_bias.map(|bias| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias,
        }),
        multisample: wgpu::MultisampleState {
            count: samples,
            mask: !0,
            alpha_to_coverage_enabled: false,
        },
        fragment: Some(wgpu::FragmentState {
            module: spec.module,
            entry_point: Some(spec.fs_entry),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl Kind {
    /// Whether the pipeline draws the target through the lens (the `*Lens` kinds).
    fn is_lensed(self) -> bool {
        matches!(
            self,
            Kind::TargetTextureLens
                | Kind::TargetPlaneLens
                | Kind::TargetDotsLens
                | Kind::FlatTextureLens
                | Kind::FlatPlaneLens
                | Kind::FlatDotsLens
                | Kind::TargetPictureLens
                | Kind::FlatPictureLens
        )
    }
}

impl Pipelines {
    /// Compile the shaders and make the layouts for `samples` samples per pixel; no pipeline
    /// is built yet.
    pub fn new(
        device: &wgpu::Device,
        draw_layout: &wgpu::BindGroupLayout,
        texture_layout: &wgpu::BindGroupLayout,
        samples: u32,
    ) -> Self {
        let target_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("target.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/target.wgsl").into()),
        });
        let lambert_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("lambert.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/lambert.wgsl").into()),
        });
        let target_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("target layout"),
            bind_group_layouts: &[Some(draw_layout), Some(texture_layout)],
            immediate_size: 0,
        });
        let mesh_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh layout"),
            bind_group_layouts: &[Some(draw_layout)],
            immediate_size: 0,
        });
        Self {
            device: device.clone(),
            samples,
            target_shader,
            lambert_shader,
            target_layout,
            mesh_layout,
            built: Default::default(),
        }
    }

    /// The pipeline of `kind`, built on first use.
    pub fn get(&self, kind: Kind) -> &wgpu::RenderPipeline {
        self.built[kind as usize].get_or_init(|| self.build(kind))
    }

    fn build(&self, kind: Kind) -> wgpu::RenderPipeline {
        let tex_vb = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<TexVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x2],
        };
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let mesh_vb = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MeshVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &mesh_attrs,
        };
        let lensed = kind.is_lensed();
        let target = |label, fs_entry: &'static str, depth_bias| Spec {
            label,
            layout: &self.target_layout,
            module: &self.target_shader,
            vs_entry: if lensed { "vs_lens" } else { "vs_main" },
            fs_entry: match (lensed, fs_entry) {
                (true, "fs_dot") => "fs_dot_lens",
                (true, "fs_picture") => "fs_picture_lens",
                _ => fs_entry,
            },
            vertex: Some(tex_vb.clone()),
            depth_bias,
        };
        let dots_bias = Some(wgpu::DepthBiasState {
            constant: -8,
            slope_scale: -2.0,
            clamp: 0.0,
        });
        let mesh = |label, depth_bias| Spec {
            label,
            layout: &self.mesh_layout,
            module: &self.lambert_shader,
            vs_entry: "vs_main",
            fs_entry: "fs_main",
            vertex: Some(mesh_vb.clone()),
            depth_bias: Some(depth_bias),
        };
        let depth = Some(wgpu::DepthBiasState::default());
        let spec = match kind {
            Kind::TargetTexture | Kind::TargetTextureLens => {
                target("target (texture)", "fs_texture", depth)
            }
            Kind::TargetPlane | Kind::TargetPlaneLens => target("target plane", "fs_plane", depth),
            Kind::TargetDots | Kind::TargetDotsLens => target("target dots", "fs_dot", dots_bias),
            Kind::FlatTexture | Kind::FlatTextureLens => {
                target("flat target (texture)", "fs_texture", None)
            }
            Kind::FlatPlane | Kind::FlatPlaneLens => target("flat target plane", "fs_plane", None),
            Kind::FlatDots | Kind::FlatDotsLens => target("flat target dots", "fs_dot", None),
            Kind::TargetPicture | Kind::TargetPictureLens => {
                target("target (picture)", "fs_picture", depth)
            }
            Kind::FlatPicture | Kind::FlatPictureLens => {
                target("flat target (picture)", "fs_picture", None)
            }
            Kind::FlatFill => Spec {
                label: "region fill",
                layout: &self.target_layout,
                module: &self.target_shader,
                vs_entry: "vs_fill",
                fs_entry: "fs_fill",
                vertex: None,
                depth_bias: None,
            },
            Kind::Mesh => mesh("mesh", Default::default()),
            Kind::Ground => mesh(
                "ground",
                wgpu::DepthBiasState {
                    constant: 64,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
            ),
        };
        make(&self.device, self.samples, spec)
    }
}
