//! Off-screen wgpu renderer of the target and the arm.
//!
//! One [`Renderer`] holds the wgpu device, the pipelines (target: textured, bare plane,
//! analytic dot quads, with and without depth test; region fill; Lambert-shaded meshes;
//! ground; each built on first use), the render targets, the read-back buffer and the GPU
//! copies of the target and of every mesh drawn so far; all of it is created once and reused
//! every frame. [`Renderer::render_camera`] draws what the camera in hand sees (the target on
//! the background colour) with the projection built from A ([`projection_matrix`]) so that a
//! point lands exactly on `Intrinsics::project` (pixel (0, 0) = centre of the top-left
//! pixel), with anti-aliasing: the generated dots are drawn analytically (each pixel gets the
//! exact fraction of its footprint the dot covers, `shaders/target.wgsl`, on one square per
//! dot that never overlaps another dot's nor leaves the plane, so any dot radius up to half
//! the spacing draws a whole disc), a texture (custom, or the generated one when
//! `analytic_dots` is off) is mip-mapped; MSAA 4× is optional.
//! [`Renderer::set_distortion`] puts a Brown–Conrady lens in front of the camera in hand: the
//! analytic dots are evaluated at each pixel's undistorted ray, so they stay exact.
//! [`Renderer::render_camera_into`] redraws and reads back only some rectangles of a frame
//! (the dots being tracked), with the whole frame's pixels there. Values are linear (not sRGB),
//! so an edge pixel is the linear blend of dot and plane by covered area, which the sub-pixel
//! centroids of [`crate::features`] rely on. [`Renderer::render_outside`] adds the ground
//! plane and meshes (e.g. the arm's links) for a third-person view.

mod frame;
mod gpu;
mod pipelines;
mod projection;

pub use frame::PixelRect;
pub use gpu::Renderer;
pub use projection::{look_at_opt, pixel_of_ndc, projection_matrix};

use crate::mesh::TriMesh;
use crate::na::{Isometry3, Point3, Vector3};
use image::RgbaImage;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No wgpu adapter could be found.
    #[error(
        "no GPU adapter found ({0}); on a machine without a GPU install a software driver: \
         `apt-get install mesa-vulkan-drivers` (Vulkan lavapipe) or `libegl1 libegl-mesa0 \
         libgl1-mesa-dri` (GL llvmpipe)"
    )]
    NoAdapter(String),
    /// `WGPU_BACKEND` names no backend wgpu knows.
    #[error(
        "environment variable WGPU_BACKEND = {value:?}: {reason}; valid values, \
         comma-separated: {VALID_BACKENDS} (or unset it to let wgpu choose)"
    )]
    BackendEnv {
        /// The variable's value.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The image is larger than the device can draw or read back.
    #[error(
        "image size {width}x{height} is beyond the renderer's limit: each side 1..={max_side} \
         and at most {max_buffer_bytes} bytes of read-back (4 bytes a pixel, rows padded to \
         256 bytes)"
    )]
    ImageSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// Largest side.
        max_side: u32,
        /// Largest read-back buffer.
        max_buffer_bytes: u64,
    },
    /// The adapter refused to create a device.
    #[error("cannot create a wgpu device: {0}")]
    Device(String),
    /// A configuration value is out of range.
    #[error("invalid render configuration: {0}")]
    InvalidConfig(String),
    /// The intrinsics are unusable.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// A lens distortion coefficient is not finite.
    #[error("invalid lens: {0}")]
    InvalidLens(String),
    /// A pose is not finite or degenerate.
    #[error("invalid pose: {0}")]
    InvalidPose(String),
    /// A mesh has out-of-range indices or mismatched normals.
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// `render_*` was called before `set_target`.
    #[error("no target set: call Renderer::set_target first")]
    NoTarget,
    /// The target description or its texture is unusable.
    #[error(transparent)]
    Target(#[from] crate::pattern::TargetError),
    /// wgpu reported a validation or out-of-memory error.
    #[error("GPU error: {0}")]
    Gpu(String),
    /// Mapping the read-back buffer failed.
    #[error("read-back failed: {0}")]
    Readback(String),
    /// Writing or reading a PNG failed.
    #[error("PNG {path}: {msg}")]
    Png {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
}

/// The ground plane drawn under the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundConfig {
    /// Height of the plane z = `z` in the world, metres.
    pub z: f64,
    /// Half side of the square ground, metres.
    pub half_size: f64,
    /// Linear RGBA colour.
    pub color: [f32; 4],
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            z: 0.0,
            half_size: 10.0,
            color: [0.45, 0.47, 0.5, 1.0],
        }
    }
}

/// Renderer settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderConfig {
    /// Initial image width (pixels); a camera of another size resizes the targets.
    pub width: u32,
    /// Initial image height (pixels).
    pub height: u32,
    /// MSAA sample count: 1 (none, default) or 4. The dots are anti-aliased whatever this is
    /// (analytically or by mip-mapping); MSAA smooths the edges of meshes and of the target
    /// plane, and costs several times more per frame on a CPU rasteriser (llvmpipe).
    pub samples: u32,
    /// Draw the generated dot pattern analytically (default): the bare plane, then one small
    /// quad per dot whose fragment shader gives each pixel the exact box-filter coverage of the
    /// dot. Otherwise the mip-mapped texture of [`Target::texture`] is sampled. Both are
    /// sub-pixel accurate (analytic ≈ 0.0004 px, texture ≈ 0.003 px median centroid error);
    /// the analytic path is also the faster one on llvmpipe. A target with `texture_path`
    /// always uses its texture.
    ///
    /// [`Target::texture`]: crate::pattern::Target::texture
    pub analytic_dots: bool,
    /// Clear colour (linear RGBA) where nothing is drawn.
    pub background: [f32; 4],
    /// Ground plane, drawn with a depth bias so a target lying on it stays visible.
    pub ground: Option<GroundConfig>,
    /// Draw the ground in camera views too. Off by default: in the camera in hand's view the
    /// ground only fills the background, which the clear colour (the ground's grey by
    /// default) does for free, while shading it costs about 1 ms per 640×480 frame on llvmpipe.
    pub ground_in_camera: bool,
    /// Texels per metre of the generated target texture.
    pub target_px_per_m: f64,
    /// Near clipping distance, metres.
    pub near: f64,
    /// Far clipping distance, metres.
    pub far: f64,
    /// Colour of the back of the target (linear RGB).
    pub target_back_color: [f32; 3],
    /// Ambient share of the mesh lighting (the rest is a head light from the camera).
    pub ambient: f32,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            samples: 1,
            analytic_dots: true,
            background: [0.6, 0.6, 0.6, 1.0],
            ground: Some(GroundConfig::default()),
            ground_in_camera: false,
            target_px_per_m: 8000.0,
            near: 0.01,
            far: 50.0,
            target_back_color: [0.75, 0.75, 0.75],
            ambient: 0.3,
        }
    }
}

impl RenderConfig {
    /// Check ranges (sizes, sample count, clip distances, colours). The image size is checked
    /// against the device's limits when the renderer is created ([`ImageSizeLimit`]).
    pub fn validate(&self) -> Result<(), RenderError> {
        if self.width == 0 || self.height == 0 {
            return Err(RenderError::InvalidConfig(format!(
                "image size {}x{} must not be empty",
                self.width, self.height
            )));
        }
        if self.samples != 1 && self.samples != 4 {
            return Err(RenderError::InvalidConfig(format!(
                "samples = {} (use 1 or 4)",
                self.samples
            )));
        }
        if !(self.near.is_finite()
            && self.far.is_finite()
            && self.near > 0.0
            && self.far > self.near)
        {
            return Err(RenderError::InvalidConfig(format!(
                "need 0 < near ({}) < far ({})",
                self.near, self.far
            )));
        }
        if !(self.target_px_per_m.is_finite() && self.target_px_per_m > 0.0) {
            return Err(RenderError::InvalidConfig(format!(
                "target_px_per_m = {} must be positive",
                self.target_px_per_m
            )));
        }
        let colours = self
            .background
            .iter()
            .chain(self.target_back_color.iter())
            .chain(std::iter::once(&self.ambient))
            .chain(self.ground.iter().flat_map(|g| g.color.iter()));
        if colours.clone().any(|c| !c.is_finite()) {
            return Err(RenderError::InvalidConfig("non-finite colour".into()));
        }
        if let Some(g) = &self.ground {
            if !(g.z.is_finite() && g.half_size.is_finite() && g.half_size > 0.0) {
                return Err(RenderError::InvalidConfig(format!(
                    "ground z = {}, half_size = {} must be finite and positive",
                    g.z, g.half_size
                )));
            }
        }
        Ok(())
    }
}

/// The largest image a renderer can draw and read back: each side at most `max_side` (the
/// device's largest 2D texture) and the read-back buffer (4 bytes a pixel, rows padded to
/// 256 bytes) at most `max_buffer_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageSizeLimit {
    /// Largest width or height, pixels.
    pub max_side: u32,
    /// Largest buffer, bytes.
    pub max_buffer_bytes: u64,
}

impl ImageSizeLimit {
    /// The limit under a device's (or adapter's) limits.
    pub fn of(limits: &wgpu::Limits) -> Self {
        Self {
            max_side: limits.max_texture_dimension_2d,
            max_buffer_bytes: limits.max_buffer_size,
        }
    }

    /// The limit under wgpu's default limits, which every adapter wgpu accepts meets: what a
    /// scenario can be checked against before any adapter is opened (8192 × 8192).
    pub fn wgpu_default() -> Self {
        Self::of(&wgpu::Limits::default())
    }

    /// Whether a `width` × `height` image fits.
    pub fn check(&self, width: u32, height: u32) -> Result<(), RenderError> {
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64;
        let bytes = (4 * width as u64).div_ceil(align) * align * height as u64;
        let fits = width > 0
            && height > 0
            && width <= self.max_side
            && height <= self.max_side
            && bytes <= self.max_buffer_bytes;
        if fits {
            Ok(())
        } else {
            Err(RenderError::ImageSize {
                width,
                height,
                max_side: self.max_side,
                max_buffer_bytes: self.max_buffer_bytes,
            })
        }
    }
}

/// The backend names `WGPU_BACKEND` takes (wgpu's own spellings), for error messages.
const VALID_BACKENDS: &str = "vulkan (vk), gl (opengl, gles), metal (mtl), dx12 (d3d12), webgpu";

/// The backends a comma-separated list of names selects (case and spaces ignored, wgpu's
/// spellings); an unknown or empty name is an error naming it and the valid ones.
pub fn parse_backends(value: &str) -> Result<wgpu::Backends, RenderError> {
    let bad = |reason: String| RenderError::BackendEnv {
        value: value.to_string(),
        reason,
    };
    let mut out = wgpu::Backends::empty();
    for name in value.split(',') {
        out |= match name.trim().to_lowercase().as_str() {
            "vulkan" | "vk" => wgpu::Backends::VULKAN,
            "gl" | "opengl" | "gles" => wgpu::Backends::GL,
            "metal" | "mtl" => wgpu::Backends::METAL,
            "dx12" | "d3d12" => wgpu::Backends::DX12,
            "webgpu" => wgpu::Backends::BROWSER_WEBGPU,
            "" => return Err(bad("empty backend name".into())),
            other => return Err(bad(format!("unknown backend {other:?}"))),
        };
    }
    Ok(out)
}

/// The backends `WGPU_BACKEND` names; `None` when it is unset (any backend will do).
pub fn backends_from_env() -> Result<Option<wgpu::Backends>, RenderError> {
    match std::env::var("WGPU_BACKEND") {
        Ok(v) => parse_backends(&v).map(Some),
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(v)) => Err(RenderError::BackendEnv {
            value: v.to_string_lossy().into_owned(),
            reason: "not valid UTF-8".into(),
        }),
    }
}

/// Check that `path` is a PNG file that decodes, and give its size: what a target texture
/// must be. The error names the file and says what is wrong (missing, a directory, not a
/// PNG, corrupt, larger than the renderer can upload). Decodes the whole image, so a file
/// whose header is fine but whose data is cut short is caught too.
pub fn check_texture(path: impl AsRef<Path>) -> Result<(u32, u32), RenderError> {
    let path = path.as_ref();
    let err = |msg: String| {
        RenderError::Target(crate::pattern::TargetError::Texture {
            path: path.to_path_buf(),
            msg,
        })
    };
    let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
    if meta.is_dir() {
        return Err(err("is a directory, not a PNG file".into()));
    }
    let mut head = [0u8; 32];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .map_err(|e| err(e.to_string()))?;
    match image::guess_format(&head[..n]) {
        Ok(image::ImageFormat::Png) => {}
        Ok(f) => return Err(err(format!("is a {f:?} image, not a PNG"))),
        Err(_) => {
            return Err(err(
                "is not a PNG image (the file does not start with the PNG signature)".into(),
            ))
        }
    }
    let open = || {
        image::ImageReader::open(path)
            .map(|r| {
                let mut r = r;
                r.set_format(image::ImageFormat::Png);
                r
            })
            .map_err(|e| err(e.to_string()))
    };
    let reader = open()?;
    // The size from the header first, so that a huge image is refused before it is decoded.
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| err(format!("does not decode as PNG: {e}")))?;
    let max = ImageSizeLimit::wgpu_default().max_side;
    if w == 0 || h == 0 || w > max || h > max {
        return Err(err(format!(
            "is {w}x{h} pixels; a texture needs each side in 1..={max}"
        )));
    }
    open()?
        .decode()
        .map_err(|e| err(format!("does not decode as PNG: {e}")))?;
    Ok((w, h))
}

/// One mesh to draw in an outside view. The renderer keeps the GPU copy of each mesh keyed by
/// its `Arc` (uploaded once, dropped when the caller drops its last `Arc`).
#[derive(Debug, Clone)]
pub struct MeshDraw<'a> {
    /// The mesh in its own frame.
    pub mesh: &'a Arc<TriMesh>,
    /// Pose of the mesh frame in the world.
    pub world_pose: Isometry3<f64>,
    /// Scale along the mesh's own axes, applied before the pose.
    pub scale: [f64; 3],
    /// Linear RGBA colour.
    pub color: [f32; 4],
}

impl<'a> From<&'a crate::robot::VisualInstance> for MeshDraw<'a> {
    /// Draw an arm link's visual where the physics put it.
    fn from(v: &'a crate::robot::VisualInstance) -> Self {
        Self {
            mesh: &v.mesh,
            world_pose: v.world_pose,
            scale: v.scale,
            color: v.color,
        }
    }
}

/// A camera pose for outside views: optical frame at `eye`, z towards `target`, image up
/// along `up` (x right, y down). Fails on a degenerate input (eye = target, `up` parallel to
/// the view direction, non-finite values).
pub fn look_at(
    eye: Point3<f64>,
    target: Point3<f64>,
    up: Vector3<f64>,
) -> Result<Isometry3<f64>, RenderError> {
    look_at_opt(&eye, &target, &up).ok_or_else(|| {
        RenderError::InvalidPose(format!(
            "look_at: eye {eye:?}, target {target:?}, up {up:?} give no view direction"
        ))
    })
}

/// Write an image as PNG; the error names the path.
pub fn save_png(img: &RgbaImage, path: impl AsRef<Path>) -> Result<(), RenderError> {
    let path = path.as_ref();
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| RenderError::Png {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
}

/// Read a PNG (or any format the `image` crate was built with) as RGBA; the error names the path.
pub fn load_png(path: impl AsRef<Path>) -> Result<RgbaImage, RenderError> {
    let path = path.as_ref();
    image::open(path)
        .map(|i| i.to_rgba8())
        .map_err(|e| RenderError::Png {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_validation() {
        assert!(RenderConfig::default().validate().is_ok());
        let c = RenderConfig {
            samples: 3,
            ..RenderConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("samples"));
        let c = RenderConfig {
            near: 0.0,
            ..RenderConfig::default()
        };
        assert!(c.validate().is_err());
    }

    #[test]
    fn png_error_names_the_path() {
        let img = RgbaImage::new(2, 2);
        let e = save_png(&img, "/nonexistent-dir-xyz/a.png").unwrap_err();
        assert!(e.to_string().contains("/nonexistent-dir-xyz/a.png"));
        let e = load_png("/nonexistent-dir-xyz/b.png").unwrap_err();
        assert!(e.to_string().contains("b.png"));
    }
}
