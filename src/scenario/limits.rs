//! What a run can do, checked before it starts: the bounds `check` and `run` enforce so a
//! scenario that validates never aborts on allocation, never runs for days, and never
//! asks the renderer or the detector for something they cannot deliver.
//!
//! Each bound is a named constant here, and [`Scenario::validate`](super::Scenario::validate)
//! names the key and the bound when a scenario exceeds it.

use crate::na::{Isometry3, Point3};

/// Longest simulated run, seconds (one day).
pub const MAX_DURATION_S: f64 = 86_400.0;

/// Highest physics rate, Hz.
pub const MAX_PHYSICS_RATE_HZ: f64 = 100_000.0;

/// Most physics steps in one run (duration × physics rate): about four hours of wall time
/// at the measured 15 µs per step.
pub const MAX_PHYSICS_STEPS: f64 = 1e9;

/// Memory a run may plan for: telemetry kept in memory, desired images, history stack,
/// image buffers, bytes.
pub const MAX_MEMORY_BYTES: f64 = 4.0 * 1024.0 * 1024.0 * 1024.0;

/// Most plane points of a picture's projected grid (`features.grid`, both sides
/// multiplied): each is projected and enters RANSAC every frame.
pub const MAX_GRID_POINTS: usize = 65_536;

/// Farthest a pose of the scene (camera, target, robot base, desired poses) may be from
/// the world's origin, metres: a kilometre.
pub const MAX_POSITION_M: f64 = 1000.0;

/// Widest target, metres.
pub const MAX_TARGET_SIZE_M: f64 = 10.0;

/// Largest calibration error a scenario may simulate (`calibration.camera_mount_error`,
/// `calibration.camera_pose_error`): its translation, metres, and its rotation, degrees.
pub const MAX_CALIBRATION_ERROR_M: f64 = 0.5;
/// See [`MAX_CALIBRATION_ERROR_M`].
pub const MAX_CALIBRATION_ERROR_DEG: f64 = 45.0;

/// Fewest camera frames per turn of a desired circle: below, the desired trajectory is not
/// sampled but aliased.
pub const MIN_FRAMES_PER_TURN: f64 = 10.0;

/// The smallest dot the detector finds reliably: radius in pixels at the farthest camera
/// pose known before the run.
pub const MIN_DOT_RADIUS_PX: f64 = 1.0;

/// Largest dot radius as a fraction of the image's smaller side (at the nearest pose): a
/// larger dot cannot be separated from its neighbours and the image border.
pub const MAX_DOT_RADIUS_FRACTION: f64 = 0.25;

/// Largest pixel noise σ as a fraction of the image's smaller side: beyond it no feature
/// stays in the image and the homography is meaningless.
pub const MAX_PIXEL_NOISE_FRACTION: f64 = 0.1;

/// Bytes a run keeps per camera frame: one telemetry row (fixed part, joints, features)
/// plus the true and desired camera poses.
pub fn bytes_per_frame(dof: usize, n_features: usize) -> f64 {
    let row = 24.0 * 8.0 + 3.0 * 24.0 + 2.0 * 8.0 * dof as f64 + 24.0 * n_features as f64;
    row + 2.0 * 56.0
}

/// Bytes of the desired trajectory of a tracking run: one desired image (pixels) and one
/// smoothed sample (p_ed, Θ_d and their derivatives) per frame.
pub fn bytes_per_desired_frame(n_features: usize) -> f64 {
    16.0 * n_features as f64 + 12.0 * 8.0
}

/// Bytes of one image waiting in the latency queue: its measured pixels and the realised
/// motion up to its capture.
pub fn bytes_per_queued_image(n_features: usize) -> f64 {
    16.0 * n_features as f64 + 16.0 * 8.0
}

/// Most images the set-up may measure before the first frame (reference captures plus
/// every desired image times its captures): a few minutes at the ~1.5 ms a rendered dot
/// image takes on a CPU rasteriser.
pub const MAX_SETUP_IMAGES: f64 = 100_000.0;

/// Bytes per history-stack slot (t, Y_k, U_k).
pub const BYTES_PER_STACK_SLOT: f64 = 7.0 * 8.0;

/// Bytes of the image buffers of a `width` × `height` camera (render target, read-back,
/// the image handed to the detector, its labels).
pub fn image_bytes(width: u32, height: u32) -> f64 {
    width as f64 * height as f64 * (4.0 * 3.0 + 4.0)
}

/// The largest image side the renderer accepts: wgpu's default texture limit, which
/// every adapter (llvmpipe included) meets.
pub fn max_image_side() -> u32 {
    wgpu::Limits::default().max_texture_dimension_2d
}

/// Radius in pixels of a dot of radius `r` metres centred at `p` seen by camera `cam`
/// with focal length `f` (pixels): f r / z.
pub fn dot_radius_px(f: f64, r: f64, cam: &Isometry3<f64>, p: &Point3<f64>) -> f64 {
    let z = cam.inverse_transform_point(p).z;
    if z > 0.0 {
        f * r / z
    } else {
        f64::INFINITY
    }
}

/// Smallest size cap of `animation.gif` (`output.animation_max_kib`), KiB: room for a few
/// frames of any camera.
pub const MIN_ANIMATION_KIB: u32 = 64;
