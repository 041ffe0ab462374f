//! The wgpu side of the renderer: device, pipelines, targets, read-back.

use super::{projection_matrix, MeshDraw, RenderConfig, RenderError};
use crate::camera::Intrinsics;
use crate::mesh::TriMesh;
use crate::na::{Isometry3, Matrix4, Vector3};
use crate::target::Target;
use image::RgbaImage;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Stride of one draw's uniforms in the shared uniform buffer (dynamic offsets).
const DRAW_STRIDE: u64 = 256;
/// Draw slots of the uniform buffer before it grows.
const INITIAL_DRAW_SLOTS: u64 = 64;

/// Per-draw uniforms (must match `Draw` in the WGSL shaders).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DrawUniform {
    mvp: [f32; 16],
    model: [f32; 16],
    normal_mat: [f32; 16],
    color: [f32; 4],
    light: [f32; 4],
}

/// The generated dot pattern for the analytic shader (must match `Dots` in target.wgsl).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DotsUniform {
    count: [u32; 4],
    plane_color: [f32; 4],
    geom: [[f32; 4]; MAX_DOTS],
    color: [[f32; 4]; MAX_DOTS],
}

/// Most dots the analytic path draws (size of the dot arrays of the uniform).
const MAX_DOTS: usize = 16;

/// Vertex of the target quad.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct TexVertex {
    pos: [f32; 3],
    uv: [f32; 2],
}

/// Vertex of a shaded mesh.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct MeshVertex {
    pos: [f32; 3],
    normal: [f32; 3],
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

/// Size-dependent render targets.
struct Targets {
    width: u32,
    height: u32,
    /// Multisampled colour (None when samples = 1).
    msaa: Option<wgpu::TextureView>,
    /// Single-sample colour (resolve target), copied to `readback`.
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_bytes_per_row: u32,
}

/// What the uploaded target texture was built from (re-upload only when it changes).
#[derive(Clone, PartialEq)]
struct TextureKey {
    size_m: f64,
    dot_radius_m: f64,
    margin_m: f64,
    pattern: crate::target::PatternKind,
    path: Option<std::path::PathBuf>,
}

struct TargetGpu {
    target: Target,
    key: TextureKey,
    /// Dots drawn analytically (else the texture is sampled).
    analytic: bool,
    /// One quad per dot for the analytic path (6 vertices each, uv.x = dot index).
    dot_quads: Option<(wgpu::Buffer, u32)>,
    bind_group: wgpu::BindGroup,
    quad: wgpu::Buffer,
}

/// The off-screen renderer; create once, render many frames.
pub struct Renderer {
    config: RenderConfig,
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
    target_pipeline: wgpu::RenderPipeline,
    target_plane_pipeline: wgpu::RenderPipeline,
    target_dots_pipeline: wgpu::RenderPipeline,
    mesh_pipeline: wgpu::RenderPipeline,
    ground_pipeline: wgpu::RenderPipeline,
    draw_layout: wgpu::BindGroupLayout,
    texture_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    uniform_slots: u64,
    draw_bind_group: wgpu::BindGroup,
    ground: Option<GpuMesh>,
    targets: Targets,
    target: Option<TargetGpu>,
    /// GPU copies keyed by the `Arc`'s address; the cache holds a clone, so the address cannot
    /// be reused by another mesh while the entry lives.
    meshes: HashMap<usize, (Arc<TriMesh>, GpuMesh)>,
    scratch: Vec<DrawUniform>,
}

fn adapter_rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal | wgpu::Backend::Dx12 => 1,
        wgpu::Backend::Gl => 2,
        _ => 3,
    };
    (kind, backend)
}

fn mat_f32(m: &Matrix4<f64>) -> [f32; 16] {
    let mut out = [0f32; 16];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v as f32;
    }
    out
}

fn pose_finite(p: &Isometry3<f64>) -> bool {
    p.translation
        .vector
        .iter()
        .chain(p.rotation.coords.iter())
        .all(|v| v.is_finite())
}

impl Renderer {
    /// Create the device (any backend, fallback adapters allowed, a real GPU preferred),
    /// pipelines and render targets.
    pub fn new(config: &RenderConfig) -> Result<Renderer, RenderError> {
        config.validate()?;
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::all().with_env();
        let instance = wgpu::Instance::new(desc);
        let mut adapters = pollster::block_on(instance.enumerate_adapters(desc_backends()));
        adapters.sort_by_key(|a| adapter_rank(&a.get_info()));
        if adapters.is_empty() {
            if let Ok(a) =
                pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    force_fallback_adapter: true,
                    compatible_surface: None,
                    apply_limit_buckets: false,
                }))
            {
                adapters.push(a);
            }
        }
        if adapters.is_empty() {
            return Err(RenderError::NoAdapter(format!(
                "wgpu enumerated no adapter for backends {:?}",
                desc_backends()
            )));
        }
        let mut last_err = String::new();
        for adapter in adapters {
            let info = adapter.get_info();
            let dev = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("homography-servo renderer"),
                required_features: wgpu::Features::empty(),
                required_limits: adapter.limits(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            }));
            match dev {
                Ok((device, queue)) => return Self::with_device(config, device, queue, info),
                Err(e) => last_err = format!("{} ({:?}): {e}", info.name, info.backend),
            }
        }
        Err(RenderError::Device(last_err))
    }

    fn with_device(
        config: &RenderConfig,
        device: wgpu::Device,
        queue: wgpu::Queue,
        info: wgpu::AdapterInfo,
    ) -> Result<Renderer, RenderError> {
        let errors = Arc::new(Mutex::new(Vec::new()));
        {
            let errors = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                if let Ok(mut v) = errors.lock() {
                    v.push(e.to_string());
                }
            }));
        }
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<DrawUniform>() as u64
                    ),
                },
                count: None,
            }],
        });
        let texture_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("target texture"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(
                            std::mem::size_of::<DotsUniform>() as u64
                        ),
                    },
                    count: None,
                },
            ],
        });
        let target_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("target.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/target.wgsl").into()),
        });
        let lambert_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("lambert.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/lambert.wgsl").into()),
        });
        let target_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("target layout"),
            bind_group_layouts: &[Some(&draw_layout), Some(&texture_layout)],
            immediate_size: 0,
        });
        let mesh_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh layout"),
            bind_group_layouts: &[Some(&draw_layout)],
            immediate_size: 0,
        });
        let samples = config.samples;
        let make = |label: &str,
                    layout: &wgpu::PipelineLayout,
                    module: &wgpu::ShaderModule,
                    fs_entry: &str,
                    vb: wgpu::VertexBufferLayout<'_>,
                    bias: wgpu::DepthBiasState| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vb)],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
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
                    module,
                    entry_point: Some(fs_entry),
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
        };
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
        let target_pipeline = make(
            "target pipeline (texture)",
            &target_pl,
            &target_shader,
            "fs_texture",
            tex_vb.clone(),
            Default::default(),
        );
        let target_plane_pipeline = make(
            "target pipeline (bare plane)",
            &target_pl,
            &target_shader,
            "fs_plane",
            tex_vb.clone(),
            Default::default(),
        );
        // The dot quads lie on the plane: pulled forward in depth so that they win over it.
        let target_dots_pipeline = make(
            "target pipeline (analytic dots)",
            &target_pl,
            &target_shader,
            "fs_dot",
            tex_vb,
            wgpu::DepthBiasState {
                constant: -8,
                slope_scale: -2.0,
                clamp: 0.0,
            },
        );
        let mesh_pipeline = make(
            "mesh pipeline",
            &mesh_pl,
            &lambert_shader,
            "fs_main",
            mesh_vb.clone(),
            Default::default(),
        );
        // The ground is pushed back in depth so that a target lying on it wins.
        let ground_pipeline = make(
            "ground pipeline",
            &mesh_pl,
            &lambert_shader,
            "fs_main",
            mesh_vb,
            wgpu::DepthBiasState {
                constant: 64,
                slope_scale: 2.0,
                clamp: 0.0,
            },
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("target sampler"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let (uniforms, draw_bind_group) =
            Self::make_uniforms(&device, &draw_layout, INITIAL_DRAW_SLOTS);
        let ground = config.ground.as_ref().map(|g| {
            let h = g.half_size as f32;
            let z = g.z as f32;
            let n = [0.0, 0.0, 1.0];
            let v = [
                MeshVertex {
                    pos: [-h, -h, z],
                    normal: n,
                },
                MeshVertex {
                    pos: [h, -h, z],
                    normal: n,
                },
                MeshVertex {
                    pos: [h, h, z],
                    normal: n,
                },
                MeshVertex {
                    pos: [-h, h, z],
                    normal: n,
                },
            ];
            upload_mesh(&device, &v, &[0, 1, 2, 0, 2, 3], "ground")
        });
        let targets = Self::make_targets(&device, config.width, config.height, samples);
        let r = Renderer {
            config: config.clone(),
            device,
            queue,
            info,
            errors,
            target_pipeline,
            target_plane_pipeline,
            target_dots_pipeline,
            mesh_pipeline,
            ground_pipeline,
            draw_layout,
            texture_layout,
            sampler,
            uniforms,
            uniform_slots: INITIAL_DRAW_SLOTS,
            draw_bind_group,
            ground,
            targets,
            target: None,
            meshes: HashMap::new(),
            scratch: Vec::new(),
        };
        r.check_errors()?;
        Ok(r)
    }

    fn make_uniforms(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        slots: u64,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw uniforms"),
            size: slots * DRAW_STRIDE,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("draw uniforms"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<DrawUniform>() as u64),
                }),
            }],
        });
        (buf, bg)
    }

    fn make_targets(device: &wgpu::Device, width: u32, height: u32, samples: u32) -> Targets {
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let tex = |label: &str, samples: u32, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let msaa = (samples > 1).then(|| {
            tex(
                "msaa colour",
                samples,
                COLOR_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let resolve = tex(
            "colour",
            1,
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let resolve_view = resolve.create_view(&Default::default());
        let depth = tex(
            "depth",
            samples,
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_bytes_per_row = (width * 4).div_ceil(align) * align;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size: padded_bytes_per_row as u64 * height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Targets {
            width,
            height,
            msaa,
            resolve,
            resolve_view,
            depth,
            readback,
            padded_bytes_per_row,
        }
    }

    fn check_errors(&self) -> Result<(), RenderError> {
        let mut v = self
            .errors
            .lock()
            .map_err(|_| RenderError::Gpu("error log poisoned".into()))?;
        if v.is_empty() {
            Ok(())
        } else {
            let msg = v.join("; ");
            v.clear();
            Err(RenderError::Gpu(msg))
        }
    }

    /// Name, backend and type of the adapter in use, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)
    /// (Vulkan, Cpu)`.
    pub fn adapter_info(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            self.info.driver,
            self.info.driver_info
        )
    }

    /// The configuration the renderer was built with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// Use `target`: upload its texture (mip-mapped, linear values) unless the same texture is
    /// already on the GPU, and remember its pose.
    pub fn set_target(&mut self, target: &Target) -> Result<(), RenderError> {
        target.validate()?;
        let key = TextureKey {
            size_m: target.size_m,
            dot_radius_m: target.dot_radius_m,
            margin_m: target.margin_m,
            pattern: target.pattern,
            path: target.texture_path.clone(),
        };
        let analytic = self.config.analytic_dots && target.texture_path.is_none();
        if analytic && target.dots().len() > MAX_DOTS {
            return Err(RenderError::InvalidConfig(format!(
                "the analytic dot shader draws at most {MAX_DOTS} dots"
            )));
        }
        if let Some(t) = &mut self.target {
            if t.key == key && t.analytic == analytic {
                t.target = target.clone();
                return Ok(());
            }
        }
        let max_dim = self.device.limits().max_texture_dimension_2d.min(8192);
        let side = target.plane_side_m();
        let ppm = self.config.target_px_per_m.min(max_dim as f64 / side);
        // The analytic path needs no texture: bind a 1 × 1 placeholder.
        let img = if analytic {
            RgbaImage::from_pixel(1, 1, image::Rgba([255; 4]))
        } else {
            target.load_texture(ppm)?
        };
        let (w, h) = img.dimensions();
        if w == 0 || h == 0 || w > max_dim || h > max_dim {
            return Err(RenderError::InvalidConfig(format!(
                "target texture {w}x{h} exceeds the device limit {max_dim}"
            )));
        }
        let levels = mip_chain(img);
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("target texture"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: levels.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (level, im) in levels.iter().enumerate() {
            self.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: level as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                im.as_raw(),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * im.width()),
                    rows_per_image: Some(im.height()),
                },
                wgpu::Extent3d {
                    width: im.width(),
                    height: im.height(),
                    depth_or_array_layers: 1,
                },
            );
        }
        let view = texture.create_view(&Default::default());
        let mut dots_u = DotsUniform {
            count: [0; 4],
            plane_color: [0.0; 4],
            geom: [[0.0; 4]; MAX_DOTS],
            color: [[0.0; 4]; MAX_DOTS],
        };
        let pc = crate::target::PLANE_COLOR;
        dots_u.plane_color = [
            pc[0] as f32 / 255.0,
            pc[1] as f32 / 255.0,
            pc[2] as f32 / 255.0,
            1.0,
        ];
        let dots = target.dots();
        dots_u.count[0] = dots.len().min(MAX_DOTS) as u32;
        for (i, d) in dots.iter().take(MAX_DOTS).enumerate() {
            dots_u.geom[i] = [
                d.center_target.x as f32,
                d.center_target.y as f32,
                d.radius as f32,
                0.0,
            ];
            dots_u.color[i] = [
                d.color[0] as f32 / 255.0,
                d.color[1] as f32 / 255.0,
                d.color[2] as f32 / 255.0,
                1.0,
            ];
        }
        let dots_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("target dots"),
                contents: bytemuck::bytes_of(&dots_u),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("target texture"),
            layout: &self.texture_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: dots_buf.as_entire_binding(),
                },
            ],
        });
        // Quad in the target frame, counter-clockwise seen from +z (the printed face); uv row 0
        // at +y as documented in `Target::texture`.
        let l = (side / 2.0) as f32;
        let quad_v = [
            TexVertex {
                pos: [-l, -l, 0.0],
                uv: [0.0, 1.0],
            },
            TexVertex {
                pos: [l, -l, 0.0],
                uv: [1.0, 1.0],
            },
            TexVertex {
                pos: [l, l, 0.0],
                uv: [1.0, 0.0],
            },
            TexVertex {
                pos: [-l, -l, 0.0],
                uv: [0.0, 1.0],
            },
            TexVertex {
                pos: [l, l, 0.0],
                uv: [1.0, 0.0],
            },
            TexVertex {
                pos: [-l, l, 0.0],
                uv: [0.0, 0.0],
            },
        ];
        let dot_quads = analytic.then(|| {
            let mut v = Vec::with_capacity(6 * dots.len());
            for (i, d) in dots.iter().take(MAX_DOTS).enumerate() {
                let (cx, cy) = (d.center_target.x as f32, d.center_target.y as f32);
                let h = 2.0 * d.radius as f32;
                let uv = [i as f32, 0.0];
                for (sx, sy) in [
                    (-1.0, -1.0),
                    (1.0, -1.0),
                    (1.0, 1.0),
                    (-1.0, -1.0),
                    (1.0, 1.0),
                    (-1.0, 1.0),
                ] {
                    v.push(TexVertex {
                        pos: [cx + sx * h, cy + sy * h, 0.0],
                        uv,
                    });
                }
            }
            let buf = self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dot quads"),
                    contents: bytemuck::cast_slice(&v),
                    usage: wgpu::BufferUsages::VERTEX,
                });
            (buf, v.len() as u32)
        });
        let quad = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("target quad"),
                contents: bytemuck::cast_slice(&quad_v),
                usage: wgpu::BufferUsages::VERTEX,
            });
        self.target = Some(TargetGpu {
            target: target.clone(),
            key,
            analytic,
            dot_quads,
            bind_group,
            quad,
        });
        self.check_errors()
    }

    /// Render what a camera with intrinsics `intr` and optical-frame pose `t_wc` sees: the
    /// target, on the background colour (plus the ground plane when
    /// `RenderConfig::ground_in_camera`).
    pub fn render_camera(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
    ) -> Result<RgbaImage, RenderError> {
        let ground = self.config.ground_in_camera;
        self.render_scene(intr, t_wc, &[], ground)
    }

    /// Render the target, the ground and `meshes` (Lambert shading with a head light) from a
    /// camera with intrinsics `intr` and optical-frame pose `t_wc` (see [`super::look_at`]).
    pub fn render_outside(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
    ) -> Result<RgbaImage, RenderError> {
        self.render_scene(intr, t_wc, meshes, true)
    }

    fn render_scene(
        &mut self,
        intr: &Intrinsics,
        t_wc: &Isometry3<f64>,
        meshes: &[MeshDraw<'_>],
        with_ground: bool,
    ) -> Result<RgbaImage, RenderError> {
        intr.validate()
            .map_err(|e| RenderError::InvalidCamera(e.to_string()))?;
        if intr.width > 8192 || intr.height > 8192 {
            return Err(RenderError::InvalidCamera(format!(
                "image size {}x{} above 8192",
                intr.width, intr.height
            )));
        }
        if !pose_finite(t_wc) {
            return Err(RenderError::InvalidPose(format!(
                "camera pose not finite: {t_wc:?}"
            )));
        }
        let Some(target) = &self.target else {
            return Err(RenderError::NoTarget);
        };
        if intr.width != self.targets.width || intr.height != self.targets.height {
            self.targets =
                Self::make_targets(&self.device, intr.width, intr.height, self.config.samples);
        }
        // Upload the meshes not yet on the GPU.
        for m in meshes {
            if !pose_finite(&m.world_pose) || m.scale.iter().any(|s| !s.is_finite()) {
                return Err(RenderError::InvalidPose(
                    "mesh pose or scale not finite".into(),
                ));
            }
            let key = Arc::as_ptr(m.mesh) as usize;
            if !self.meshes.contains_key(&key) {
                let gpu = gpu_mesh(&self.device, m.mesh)?;
                self.meshes.insert(key, (m.mesh.clone(), gpu));
            }
        }

        let proj = projection_matrix(intr, self.config.near, self.config.far);
        let view_proj = proj * t_wc.inverse().to_homogeneous();
        // Head light: from the camera along its optical axis (world direction towards camera).
        let light_dir = t_wc.rotation * -Vector3::z();
        let light = [
            light_dir.x as f32,
            light_dir.y as f32,
            light_dir.z as f32,
            self.config.ambient,
        ];
        let draw = |model: Matrix4<f64>, color: [f32; 4], light: [f32; 4]| {
            let m3 = model.fixed_slice::<3, 3>(0, 0).into_owned();
            let nm = m3.try_inverse().map(|i| i.transpose()).unwrap_or(m3);
            let mut nm4 = Matrix4::identity();
            nm4.fixed_slice_mut::<3, 3>(0, 0).copy_from(&nm);
            DrawUniform {
                mvp: mat_f32(&(view_proj * model)),
                model: mat_f32(&model),
                normal_mat: mat_f32(&nm4),
                color,
                light,
            }
        };
        self.scratch.clear();
        let bc = self.config.target_back_color;
        self.scratch.push(draw(
            target.target.pose.to_homogeneous(),
            [bc[0], bc[1], bc[2], 1.0],
            light,
        ));
        let ground = self.ground.as_ref().filter(|_| with_ground);
        if let (Some(g), Some(_)) = (&self.config.ground, ground) {
            self.scratch
                .push(draw(Matrix4::identity(), g.color, [0.0, 0.0, 1.0, 1.0]));
        }
        for m in meshes {
            let s = Matrix4::new_nonuniform_scaling(&Vector3::from(m.scale));
            self.scratch
                .push(draw(m.world_pose.to_homogeneous() * s, m.color, light));
        }
        let needed = self.scratch.len() as u64;
        if needed > self.uniform_slots {
            let slots = needed.next_power_of_two();
            let (u, bg) = Self::make_uniforms(&self.device, &self.draw_layout, slots);
            self.uniforms = u;
            self.draw_bind_group = bg;
            self.uniform_slots = slots;
        }
        let mut bytes = vec![0u8; (needed * DRAW_STRIDE) as usize];
        for (i, u) in self.scratch.iter().enumerate() {
            let off = i * DRAW_STRIDE as usize;
            bytes[off..off + std::mem::size_of::<DrawUniform>()]
                .copy_from_slice(bytemuck::bytes_of(u));
        }
        self.queue.write_buffer(&self.uniforms, 0, &bytes);

        let t = &self.targets;
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        {
            let bg = self.config.background;
            let (view, resolve) = match &t.msaa {
                Some(m) => (m, Some(&t.resolve_view)),
                None => (&t.resolve_view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: resolve,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0] as f64,
                            g: bg[1] as f64,
                            b: bg[2] as f64,
                            a: bg[3] as f64,
                        }),
                        store: if resolve.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut slot = 0u32;
            pass.set_pipeline(if target.analytic {
                &self.target_plane_pipeline
            } else {
                &self.target_pipeline
            });
            pass.set_bind_group(0, &self.draw_bind_group, &[0]);
            pass.set_bind_group(1, &target.bind_group, &[]);
            pass.set_vertex_buffer(0, target.quad.slice(..));
            pass.draw(0..6, 0..1);
            if let Some((buf, n)) = &target.dot_quads {
                pass.set_pipeline(&self.target_dots_pipeline);
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..*n, 0..1);
            }
            slot += 1;
            if let Some(g) = ground {
                pass.set_pipeline(&self.ground_pipeline);
                pass.set_bind_group(0, &self.draw_bind_group, &[slot * DRAW_STRIDE as u32]);
                pass.set_vertex_buffer(0, g.vertices.slice(..));
                pass.set_index_buffer(g.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..g.index_count, 0, 0..1);
                slot += 1;
            }
            if !meshes.is_empty() {
                pass.set_pipeline(&self.mesh_pipeline);
            }
            for m in meshes {
                let key = Arc::as_ptr(m.mesh) as usize;
                if let Some((_, g)) = self.meshes.get(&key) {
                    if g.index_count > 0 {
                        pass.set_bind_group(0, &self.draw_bind_group, &[slot * DRAW_STRIDE as u32]);
                        pass.set_vertex_buffer(0, g.vertices.slice(..));
                        pass.set_index_buffer(g.indices.slice(..), wgpu::IndexFormat::Uint32);
                        pass.draw_indexed(0..g.index_count, 0, 0..1);
                    }
                }
                slot += 1;
            }
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &t.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &t.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(t.padded_bytes_per_row),
                    rows_per_image: Some(t.height),
                },
            },
            wgpu::Extent3d {
                width: t.width,
                height: t.height,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit(Some(encoder.finish()));
        let image = self.read_back()?;
        // Drop GPU meshes whose last user Arc is gone (only the cache holds them).
        self.meshes.retain(|_, (arc, _)| Arc::strong_count(arc) > 1);
        self.check_errors()?;
        Ok(image)
    }

    fn read_back(&self) -> Result<RgbaImage, RenderError> {
        let t = &self.targets;
        let slice = t.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(RenderError::Readback(e.to_string())),
            Err(e) => return Err(RenderError::Readback(e.to_string())),
        }
        let row = (t.width * 4) as usize;
        let mut out = Vec::with_capacity(row * t.height as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            if t.padded_bytes_per_row as usize == row {
                out.extend_from_slice(&data[..row * t.height as usize]);
            } else {
                for r in 0..t.height as usize {
                    let off = r * t.padded_bytes_per_row as usize;
                    out.extend_from_slice(&data[off..off + row]);
                }
            }
        }
        t.readback.unmap();
        RgbaImage::from_raw(t.width, t.height, out)
            .ok_or_else(|| RenderError::Readback("buffer size mismatch".into()))
    }
}

fn desc_backends() -> wgpu::Backends {
    wgpu::Backends::all().with_env()
}

fn upload_mesh(device: &wgpu::Device, v: &[MeshVertex], idx: &[u32], label: &str) -> GpuMesh {
    // wgpu refuses zero-sized vertex buffers: keep at least one element.
    let dummy_v = [MeshVertex {
        pos: [0.0; 3],
        normal: [0.0; 3],
    }];
    let dummy_i = [0u32; 4];
    let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::cast_slice(if v.is_empty() { &dummy_v } else { v }),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::cast_slice(if idx.is_empty() { &dummy_i } else { idx }),
        usage: wgpu::BufferUsages::INDEX,
    });
    GpuMesh {
        vertices,
        indices,
        index_count: idx.len() as u32,
    }
}

/// Check a mesh, fill in missing normals (area-weighted face normals) and upload it.
fn gpu_mesh(device: &wgpu::Device, mesh: &TriMesh) -> Result<GpuMesh, RenderError> {
    let n = mesh.positions.len();
    if !mesh.indices.len().is_multiple_of(3) {
        return Err(RenderError::InvalidMesh(format!(
            "{} indices is not a multiple of 3",
            mesh.indices.len()
        )));
    }
    if let Some(bad) = mesh.indices.iter().find(|&&i| i as usize >= n) {
        return Err(RenderError::InvalidMesh(format!(
            "index {bad} out of range for {n} vertices"
        )));
    }
    if mesh
        .positions
        .iter()
        .any(|p| p.iter().any(|v| !v.is_finite()))
    {
        return Err(RenderError::InvalidMesh(
            "non-finite vertex position".into(),
        ));
    }
    let normals: Vec<[f32; 3]> = if mesh.normals.len() == n {
        mesh.normals.clone()
    } else if mesh.normals.is_empty() {
        let mut acc = vec![Vector3::<f32>::zeros(); n];
        for t in mesh.indices.chunks_exact(3) {
            let p = |i: u32| Vector3::from(mesh.positions[i as usize]);
            let fnorm = (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0])));
            for &i in t {
                acc[i as usize] += fnorm;
            }
        }
        acc.iter()
            .map(|v| {
                let u = v.try_normalize(1e-20).unwrap_or_else(Vector3::z);
                [u.x, u.y, u.z]
            })
            .collect()
    } else {
        return Err(RenderError::InvalidMesh(format!(
            "{} normals for {n} vertices",
            mesh.normals.len()
        )));
    };
    let v: Vec<MeshVertex> = mesh
        .positions
        .iter()
        .zip(&normals)
        .map(|(p, nn)| MeshVertex {
            pos: *p,
            normal: if nn.iter().all(|x| x.is_finite()) {
                *nn
            } else {
                [0.0, 0.0, 1.0]
            },
        })
        .collect();
    Ok(upload_mesh(device, &v, &mesh.indices, "mesh"))
}

/// Mip chain by 2 × 2 box averaging (odd sizes clamp the last row/column), linear values.
fn mip_chain(base: RgbaImage) -> Vec<RgbaImage> {
    let mut levels = vec![base];
    loop {
        let prev = &levels[levels.len() - 1];
        let (w, h) = prev.dimensions();
        if w == 1 && h == 1 {
            break;
        }
        let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
        let mut next = RgbaImage::new(nw, nh);
        for y in 0..nh {
            for x in 0..nw {
                let mut acc = [0u32; 4];
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let px = prev.get_pixel((2 * x + dx).min(w - 1), (2 * y + dy).min(h - 1));
                    for (a, &v) in acc.iter_mut().zip(&px.0) {
                        *a += v as u32;
                    }
                }
                next.put_pixel(
                    x,
                    y,
                    image::Rgba([
                        ((acc[0] + 2) / 4) as u8,
                        ((acc[1] + 2) / 4) as u8,
                        ((acc[2] + 2) / 4) as u8,
                        ((acc[3] + 2) / 4) as u8,
                    ]),
                );
            }
        }
        levels.push(next);
    }
    levels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_chain_halves_to_one() {
        let img = RgbaImage::from_pixel(10, 4, image::Rgba([100, 50, 20, 255]));
        let levels = mip_chain(img);
        let dims: Vec<_> = levels.iter().map(|l| l.dimensions()).collect();
        assert_eq!(dims, vec![(10, 4), (5, 2), (2, 1), (1, 1)]);
        assert_eq!(levels[3].get_pixel(0, 0).0, [100, 50, 20, 255]);
    }
}
