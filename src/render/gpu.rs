//! The wgpu side of the renderer: adapter and device, bind groups, the target on the GPU and
//! the render targets. Drawing a frame and reading it back is in `frame.rs`.

use super::pipelines::{MeshVertex, Pipelines, TexVertex};
use super::{backends_from_env, ImageSizeLimit, RenderConfig, RenderError};
use crate::camera::Distortion;
use crate::mesh::TriMesh;
use crate::na::Vector3;
use crate::pattern::{PatternKind, Target};
use image::RgbaImage;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

pub(super) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// A picture's texture: its sRGB values, decoded to linear light by the sampler before
/// filtering (the picture's fragment shader encodes the result back to sRGB).
const PICTURE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
pub(super) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Stride of one draw's uniforms in the shared uniform buffer (dynamic offsets).
pub(super) const DRAW_STRIDE: u64 = 512;
/// Draw slots of the uniform buffer before it grows.
const INITIAL_DRAW_SLOTS: u64 = 64;

/// Per-draw uniforms (must match `Draw` in the WGSL shaders).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct DrawUniform {
    pub mvp: [f32; 16],
    pub model: [f32; 16],
    pub normal_mat: [f32; 16],
    pub color: [f32; 4],
    pub light: [f32; 4],
    /// The target frame from the camera's optical frame, T_tc (the target draw of a camera
    /// view through a lens; identity otherwise).
    pub target_from_camera: [f32; 16],
    /// Lens distortion (k1, k2, p1, p2).
    pub lens: [f32; 4],
    /// Intrinsics (fx, fy, u0, v0).
    pub intr: [f32; 4],
    /// (skew, image width, image height, 1 when the lens is applied else 0).
    pub intr2: [f32; 4],
}

/// The generated dot pattern for the analytic shader (must match `Dots` in target.wgsl).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DotsUniform {
    count: [u32; 4],
    plane_color: [f32; 4],
    geom: [[f32; 4]; MAX_DOTS],
    color: [[f32; 4]; MAX_DOTS],
    /// A picture's half width and half height on the plane (metres, target frame), for the
    /// texture coordinates of the lens path.
    picture: [f32; 4],
}

/// Most dots the analytic path draws (size of the dot arrays of the uniform).
const MAX_DOTS: usize = 16;

pub(super) struct GpuMesh {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
}

/// Size-dependent render targets.
pub(super) struct Targets {
    pub width: u32,
    pub height: u32,
    /// Multisampled colour (None when samples = 1).
    pub msaa: Option<wgpu::TextureView>,
    /// Single-sample colour (resolve target), copied to `readback`.
    pub resolve: wgpu::Texture,
    pub resolve_view: wgpu::TextureView,
    pub depth: wgpu::TextureView,
    /// Read-back buffer, large enough for the whole image with padded rows.
    pub readback: wgpu::Buffer,
}

/// What the uploaded target texture was built from (re-upload only when it changes).
#[derive(Clone, PartialEq)]
struct TextureKey {
    size_m: f64,
    dot_radius_m: f64,
    margin_m: f64,
    pattern: crate::pattern::PatternKind,
    path: Option<std::path::PathBuf>,
    /// The picture's pixels, by address (the cached target holds them, so the address is
    /// not reused while the entry lives).
    picture: Option<usize>,
}

pub(super) struct TargetGpu {
    pub target: Target,
    key: TextureKey,
    /// Dots drawn analytically (else the texture is sampled).
    pub analytic: bool,
    /// A picture: sampled in linear light (trilinear), written as sRGB.
    pub picture: bool,
    /// One quad per dot for the analytic path (6 vertices each, uv.x = dot index).
    pub dot_quads: Option<(wgpu::Buffer, u32)>,
    pub bind_group: wgpu::BindGroup,
    pub quad: wgpu::Buffer,
}

/// The off-screen renderer; create once, render many frames.
pub struct Renderer {
    pub(super) config: RenderConfig,
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
    pub(super) pipelines: Pipelines,
    draw_layout: wgpu::BindGroupLayout,
    texture_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    pub(super) uniforms: wgpu::Buffer,
    uniform_slots: u64,
    pub(super) draw_bind_group: wgpu::BindGroup,
    pub(super) ground: Option<GpuMesh>,
    pub(super) targets: Targets,
    pub(super) target: Option<TargetGpu>,
    /// GPU copies keyed by the `Arc`'s address; the cache holds a clone, so the address cannot
    /// be reused by another mesh while the entry lives.
    pub(super) meshes: HashMap<usize, (Arc<TriMesh>, GpuMesh)>,
    pub(super) scratch: Vec<DrawUniform>,
    /// The uniform bytes of one frame (kept to avoid an allocation per frame).
    pub(super) uniform_bytes: Vec<u8>,
    /// The lens of the camera in hand's views ([`Renderer::set_distortion`]).
    pub(super) lens: Distortion,
    /// Whether the frame being drawn goes through the lens (the *_lens pipelines).
    pub(super) lens_drawn: bool,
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

impl Renderer {
    /// Create the device, pipelines and render targets. The adapter: among the backends
    /// `WGPU_BACKEND` names, else the primary ones (Vulkan, Metal, DX12) and only when they
    /// have none the secondary ones (GL), whose start-up costs time; a real GPU preferred,
    /// a software one (llvmpipe) accepted.
    pub fn new(config: &RenderConfig) -> Result<Renderer, RenderError> {
        config.validate()?;
        let tries = match backends_from_env()? {
            Some(b) => vec![b],
            None => vec![wgpu::Backends::PRIMARY, wgpu::Backends::SECONDARY],
        };
        let mut last_err = None;
        // What did not come up, for the warning when a later choice does.
        let mut failed: Vec<String> = Vec::new();
        for backends in &tries {
            let adapters = adapters_of(*backends);
            if adapters.is_empty() {
                failed.push(format!("no adapter for {}", backend_names(*backends)));
                continue;
            }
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
                    Ok((device, queue)) => {
                        warn_of_fallback(&failed, &info);
                        return Self::with_device(config, (device, queue), info);
                    }
                    Err(e) => {
                        let why = format!("{} ({}): {e}", info.name, info.backend.to_str());
                        failed.push(why.clone());
                        last_err = Some(why);
                    }
                }
            }
        }
        Err(match last_err {
            Some(e) => RenderError::Device(e),
            None => {
                let names: Vec<String> = tries.iter().map(|b| backend_names(*b)).collect();
                RenderError::NoAdapter(format!(
                    "wgpu enumerated no adapter for {}",
                    names.join(", then ")
                ))
            }
        })
    }

    fn layouts(device: &wgpu::Device) -> (wgpu::BindGroupLayout, wgpu::BindGroupLayout) {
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
        (draw_layout, texture_layout)
    }

    fn ground_mesh(device: &wgpu::Device, config: &RenderConfig) -> Option<GpuMesh> {
        config.ground.as_ref().map(|g| {
            let h = g.half_size as f32;
            let z = g.z as f32;
            let normal = [0.0, 0.0, 1.0];
            let v = [[-h, -h], [h, -h], [h, h], [-h, h]].map(|[x, y]| MeshVertex {
                pos: [x, y, z],
                normal,
            });
            upload_mesh(device, &v, &[0, 1, 2, 0, 2, 3], "ground")
        })
    }

    fn with_device(
        config: &RenderConfig,
        (device, queue): (wgpu::Device, wgpu::Queue),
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
        ImageSizeLimit::of(&device.limits()).check(config.width, config.height)?;
        let (draw_layout, texture_layout) = Self::layouts(&device);
        let pipelines = Pipelines::new(&device, &draw_layout, &texture_layout, config.samples);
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
        let ground = Self::ground_mesh(&device, config);
        let targets = Self::make_targets(&device, config.width, config.height, config.samples);
        let r = Renderer {
            config: config.clone(),
            device,
            queue,
            info,
            errors,
            pipelines,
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
            uniform_bytes: Vec::new(),
            lens: Distortion::default(),
            lens_drawn: false,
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

    /// Grow the uniform buffer to hold at least `needed` draws.
    pub(super) fn ensure_uniform_slots(&mut self, needed: u64) {
        if needed > self.uniform_slots {
            let slots = needed.next_power_of_two();
            let (u, bg) = Self::make_uniforms(&self.device, &self.draw_layout, slots);
            self.uniforms = u;
            self.draw_bind_group = bg;
            self.uniform_slots = slots;
        }
    }

    pub(super) fn make_targets(
        device: &wgpu::Device,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Targets {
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
        }
    }

    pub(super) fn check_errors(&self) -> Result<(), RenderError> {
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
            "{} ({}, {}, driver {} {})",
            self.info.name,
            self.info.backend.to_str(),
            device_kind(self.info.device_type),
            self.info.driver,
            self.info.driver_info
        )
    }

    /// Draw the camera in hand's views ([`Renderer::render_camera`],
    /// [`Renderer::render_camera_into`]) through a Brown–Conrady lens: a point of normalised
    /// coordinates m lands on A·distort(m). The analytic dots stay exact: each fragment finds
    /// its ray by undistorting its pixel centre (Newton steps in `shaders/target.wgsl`) and
    /// meets the plane with it, so its coverage is that of the true footprint; the plane's
    /// outline and a textured target's texels follow the distorted corners of their
    /// triangles, an approximation. Outside views stay pinhole. All zero (the default) is
    /// the pinhole camera. A non-finite coefficient is an error naming it.
    pub fn set_distortion(&mut self, lens: Distortion) -> Result<(), RenderError> {
        if !lens.is_finite() {
            return Err(RenderError::InvalidLens(format!(
                "lens distortion [k1, k2, p1, p2] = {:?} must be finite",
                <[f64; 4]>::from(lens)
            )));
        }
        self.lens = lens;
        Ok(())
    }

    /// The lens of the camera in hand's views.
    pub fn distortion(&self) -> Distortion {
        self.lens
    }

    /// The configuration the renderer was built with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The largest image this renderer's device can draw and read back.
    pub fn image_size_limit(&self) -> ImageSizeLimit {
        ImageSizeLimit::of(&self.device.limits())
    }

    /// Use `target`: upload its texture (mip-mapped, linear values; a picture's sRGB values
    /// with its mips averaged in linear light) unless the same texture is already on the
    /// GPU, and remember its pose.
    pub fn set_target(&mut self, target: &Target) -> Result<(), RenderError> {
        target.validate()?;
        let key = TextureKey {
            size_m: target.size_m,
            dot_radius_m: target.dot_radius_m,
            margin_m: target.margin_m,
            pattern: target.pattern,
            path: target.texture_path.clone(),
            picture: target
                .picture()
                .map(|p| std::sync::Arc::as_ptr(p.pixels_arc()) as usize),
        };
        let picture = target.pattern == PatternKind::Picture;
        let analytic = self.config.analytic_dots && target.texture_path.is_none() && !picture;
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
        let view = match target.picture() {
            Some(p) => self.upload_picture(p)?,
            None => self.upload_texture(target, analytic)?,
        };
        let bind_group = self.target_bind_group(target, &view);
        let quad = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("target quad"),
                contents: bytemuck::cast_slice(&plane_quad(target.plane_extent_m())),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let dot_quads = analytic.then(|| {
            let v = dot_quads(target);
            let buf = self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dot quads"),
                    contents: bytemuck::cast_slice(&v),
                    usage: wgpu::BufferUsages::VERTEX,
                });
            (buf, v.len() as u32)
        });
        self.target = Some(TargetGpu {
            target: target.clone(),
            key,
            analytic,
            picture,
            dot_quads,
            bind_group,
            quad,
        });
        self.check_errors()
    }

    /// The target's bind group: its texture `view`, the sampler and the dots' uniform.
    /// One trilinear sampler serves every texture. Pictures get no anisotropic filtering:
    /// llvmpipe's blurs even a fronto-parallel view at one texel per pixel (measured: a
    /// mean 3 grey levels off the picture's own values, worst 103), where trilinear writes
    /// them exactly; the sRGB texture format makes the filtering linear-light.
    fn target_bind_group(&self, target: &Target, view: &wgpu::TextureView) -> wgpu::BindGroup {
        let dots_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("target dots"),
                contents: bytemuck::bytes_of(&dots_uniform(target)),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("target texture"),
            layout: &self.texture_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(view),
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
        })
    }

    /// The target's texture on the GPU, mip-mapped (a 1 × 1 placeholder for the analytic
    /// path, which needs none).
    fn upload_texture(
        &self,
        target: &Target,
        analytic: bool,
    ) -> Result<wgpu::TextureView, RenderError> {
        let max_dim = self.device.limits().max_texture_dimension_2d.min(8192);
        let side = target.plane_side_m();
        let ppm = self.config.target_px_per_m.min(max_dim as f64 / side);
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
        Ok(self.upload_levels(&levels, COLOR_FORMAT))
    }

    /// A picture on the GPU: its sRGB pixels (downsampled, with a log line, when a side is
    /// over the device's limit) and their mip chain averaged in linear light
    /// ([`crate::pattern::srgb_mip_chain`]), as an sRGB texture.
    fn upload_picture(
        &self,
        picture: &crate::pattern::Picture,
    ) -> Result<wgpu::TextureView, RenderError> {
        let max_dim = self.device.limits().max_texture_dimension_2d;
        let (w, h) = picture.pixels().dimensions();
        let kept = crate::pattern::kept_size(w, h, max_dim);
        let levels = if kept == (w, h) {
            crate::pattern::srgb_mip_chain(picture.pixels())
        } else {
            tracing::info!(
                "picture {}: {w}x{h} px is over this device's texture limit of {max_dim} px; \
                 downsampled to {}x{}",
                picture.source().display(),
                kept.0,
                kept.1
            );
            let small = crate::pattern::resample(picture.pixels(), kept.0, kept.1);
            crate::pattern::srgb_mip_chain(&small)
        };
        Ok(self.upload_levels(&levels, PICTURE_FORMAT))
    }

    /// A texture of `format` from its mip levels (level 0 first).
    fn upload_levels(
        &self,
        levels: &[RgbaImage],
        format: wgpu::TextureFormat,
    ) -> wgpu::TextureView {
        let (w, h) = levels[0].dimensions();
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
            format,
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
        texture.create_view(&Default::default())
    }
}

/// The backends of `b` by name ("vulkan, metal, dx12").
fn backend_names(b: wgpu::Backends) -> String {
    let known = [
        (wgpu::Backends::VULKAN, wgpu::Backend::Vulkan),
        (wgpu::Backends::METAL, wgpu::Backend::Metal),
        (wgpu::Backends::DX12, wgpu::Backend::Dx12),
        (wgpu::Backends::GL, wgpu::Backend::Gl),
        (wgpu::Backends::BROWSER_WEBGPU, wgpu::Backend::BrowserWebGpu),
    ];
    let names: Vec<&str> = known
        .iter()
        .filter(|(flag, _)| b.contains(*flag))
        .map(|(_, backend)| backend.to_str())
        .collect();
    names.join(", ")
}

/// A warning, when an earlier choice of adapter did not come up, naming why and the one
/// that draws instead: the backends' images differ (at about 1e-8 in a run's telemetry),
/// so the switch must not pass in silence.
fn warn_of_fallback(failed: &[String], chosen: &wgpu::AdapterInfo) {
    if failed.is_empty() {
        return;
    }
    tracing::warn!(
        "{}; drawing with {} ({}) instead: its images differ slightly from the first \
         choice's (about 1e-8 in the telemetry); summary.json names the renderer",
        failed.join("; "),
        chosen.name,
        chosen.backend.to_str()
    );
}

/// A device type in words.
fn device_kind(t: wgpu::DeviceType) -> &'static str {
    match t {
        wgpu::DeviceType::Cpu => "software rasteriser",
        wgpu::DeviceType::DiscreteGpu => "discrete GPU",
        wgpu::DeviceType::IntegratedGpu => "integrated GPU",
        wgpu::DeviceType::VirtualGpu => "virtual GPU",
        wgpu::DeviceType::Other => "other device",
    }
}

/// The adapters of `backends`, best first (a fallback adapter when none is enumerated).
fn adapters_of(backends: wgpu::Backends) -> Vec<wgpu::Adapter> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    let instance = wgpu::Instance::new(desc);
    let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
    adapters.sort_by_key(|a| adapter_rank(&a.get_info()));
    if adapters.is_empty() {
        if let Ok(a) = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: true,
            compatible_surface: None,
            apply_limit_buckets: false,
        })) {
            adapters.push(a);
        }
    }
    adapters
}

/// The dots of `target` for the analytic shader (target-frame centres and radii, linear
/// colours).
fn dots_uniform(target: &Target) -> DotsUniform {
    let rgb = |c: [u8; 3]| {
        [
            c[0] as f32 / 255.0,
            c[1] as f32 / 255.0,
            c[2] as f32 / 255.0,
            1.0,
        ]
    };
    let mut u = DotsUniform {
        count: [0; 4],
        plane_color: rgb(crate::pattern::PLANE_COLOR),
        geom: [[0.0; 4]; MAX_DOTS],
        color: [[0.0; 4]; MAX_DOTS],
        picture: {
            let (w, h) = target.plane_extent_m();
            [(w / 2.0) as f32, (h / 2.0) as f32, 0.0, 0.0]
        },
    };
    let dots = target.dots();
    u.count[0] = dots.len().min(MAX_DOTS) as u32;
    for (i, d) in dots.iter().take(MAX_DOTS).enumerate() {
        u.geom[i] = [
            d.center_target.x as f32,
            d.center_target.y as f32,
            d.radius as f32,
            0.0,
        ];
        u.color[i] = rgb(d.color);
    }
    u
}

/// One square per dot (two triangles, uv.x = the dot's index) for the analytic shader:
/// centred on the dot, of half side 2 r (room for the anti-aliased edge) but at most half
/// the distance to the nearest other dot, so that no two squares overlap (an overlap would
/// paint one dot's square, blank there, over the next dot), and clipped to the plane (a
/// square reaching past the plane's edge would paint plane colour on the background).
fn dot_quads(target: &Target) -> Vec<TexVertex> {
    let dots = target.dots();
    let mut nearest = f64::INFINITY;
    for (i, a) in dots.iter().enumerate() {
        for b in &dots[i + 1..] {
            nearest = nearest.min((a.center_target - b.center_target).norm());
        }
    }
    let l = target.plane_side_m() / 2.0;
    let mut v = Vec::with_capacity(6 * dots.len());
    for (i, d) in dots.iter().take(MAX_DOTS).enumerate() {
        let h = (2.0 * d.radius).min(nearest / 2.0);
        let (c, r) = (d.center_target, |x: f64| x.clamp(-l, l) as f32);
        let (x0, x1, y0, y1) = (r(c.x - h), r(c.x + h), r(c.y - h), r(c.y + h));
        let uv = [i as f32, 0.0];
        for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y0), (x1, y1), (x0, y1)] {
            v.push(TexVertex {
                pos: [x, y, 0.0],
                uv,
            });
        }
    }
    v
}

/// The plane of `(width, height)` in the target frame as two triangles, counter-clockwise
/// seen from +z (the printed face); uv row 0 at +y as documented in `Target::texture` and
/// `Target::target_of_uv`.
fn plane_quad((width, height): (f64, f64)) -> [TexVertex; 6] {
    let (l, m) = ((width / 2.0) as f32, (height / 2.0) as f32);
    [
        ([-l, -m], [0.0, 1.0]),
        ([l, -m], [1.0, 1.0]),
        ([l, m], [1.0, 0.0]),
        ([-l, -m], [0.0, 1.0]),
        ([l, m], [1.0, 0.0]),
        ([-l, m], [0.0, 0.0]),
    ]
    .map(|([x, y], uv)| TexVertex {
        pos: [x, y, 0.0],
        uv,
    })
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
pub(super) fn gpu_mesh(device: &wgpu::Device, mesh: &TriMesh) -> Result<GpuMesh, RenderError> {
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
