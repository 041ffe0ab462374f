//! The run's animation: the frames noted during the run rendered again after it (the
//! renderer is deterministic: the camera views are what the loop saw), at a reduced size,
//! with the outside view framed once for the whole run, handed to
//! [`crate::report::AnimationWriter`].

use std::path::Path;
use std::time::Instant;

use crate::camera::Intrinsics;
use crate::na::{Isometry3, Point2, Point3, Vector3};
use crate::pattern::Target;
use crate::report::{
    AnimationFrame, AnimationLayout, AnimationStats, AnimationWriter, OutDir, ReportError,
    MAX_ANIMATION_FRAMES,
};
use crate::scenario::Scenario;
use crate::sim::{RunOutcome, View};

use super::output::FrameDump;
use super::outside::{
    outside_view_of, render_outside_view, scene_points, ArmSnapshot, OutsideView,
};
use super::{intrinsics_of, RenderedFeatures, RunError};

/// Widest view of an animation image, px: two views side by side stay under 700 px, small
/// enough for a README or an e-mail.
const PANEL_MAX_WIDTH: u32 = 320;

/// Nearest and farthest frustum drawn in the outside view, m.
const FRUSTUM_DEPTH_M: (f64, f64) = (0.05, 3.0);

/// Every how many camera frames the run notes one for the animation: `animation_every`,
/// or more when the run has so many frames that the animation would take more than
/// [`MAX_ANIMATION_FRAMES`] images.
pub(super) fn animation_stride(s: &Scenario) -> usize {
    let frames = (s.sim.duration_s * s.camera.rate_hz).ceil();
    let frames = if frames.is_finite() && frames >= 0.0 {
        frames.min(1e12) as usize + 1
    } else {
        1
    };
    (s.output.animation_every.max(1) as usize).max(frames.div_ceil(MAX_ANIMATION_FRAMES))
}

/// `intr` seen at `scale`: the same field of view on an image `scale` times the size
/// (pixel centres at integers: `p' = scale (p + 0.5) − 0.5`).
fn scaled(intr: &Intrinsics, scale: f64, size: (u32, u32)) -> Intrinsics {
    Intrinsics {
        fx: intr.fx * scale,
        fy: intr.fy * scale,
        u0: scale * (intr.u0 + 0.5) - 0.5,
        v0: scale * (intr.v0 + 0.5) - 0.5,
        skew: intr.skew * scale,
        width: size.0,
        height: size.1,
    }
}

/// The lines of the camera's frustum at `pose` (apex to each image corner, and the
/// image rectangle) at `depth`, in the outside view's pixels; lines with a point behind
/// the outside camera are left out.
fn frustum_lines(
    camera: &Intrinsics,
    pose: &Isometry3<f64>,
    depth: f64,
    view: &OutsideView,
) -> Vec<Vec<(f64, f64)>> {
    let (w, h) = (camera.width as f64 - 0.5, camera.height as f64 - 0.5);
    let corners: Vec<Point3<f64>> = [(-0.5, -0.5), (w, -0.5), (w, h), (-0.5, h)]
        .iter()
        .map(|&(u, v)| {
            let m = camera.normalized_of_pixel(&Point2::new(u, v));
            pose * Point3::from(m * (depth / m.z))
        })
        .collect();
    let px = |p: &Point3<f64>| {
        view.intrinsics
            .project_world(&view.pose, p)
            .map(|q| (q.x, q.y))
    };
    let apex = px(&Point3::from(pose.translation.vector));
    let mut lines = Vec::new();
    for (i, c) in corners.iter().enumerate() {
        let next = &corners[(i + 1) % 4];
        if let (Some(a), Some(b)) = (px(c), px(next)) {
            lines.push(vec![a, b]);
        }
        if let (Some(a), Some(b)) = (apex, px(c)) {
            lines.push(vec![a, b]);
        }
    }
    lines
}

/// The depth the frustum is drawn to: the target's centre along the optical axis, within
/// [`FRUSTUM_DEPTH_M`].
fn frustum_depth(target: &Target, pose: &Isometry3<f64>) -> f64 {
    let centre = Point3::from(target.pose.translation.vector);
    let z = pose.inverse_transform_point(&centre).z;
    if z.is_finite() {
        z.clamp(FRUSTUM_DEPTH_M.0, FRUSTUM_DEPTH_M.1)
    } else {
        FRUSTUM_DEPTH_M.0
    }
}

/// Render the noted frames `snaps` and write `animation.gif` into `dir`.
pub(super) fn write_animation(
    dir: &mut OutDir,
    s: &Scenario,
    snaps: &[FrameDump],
    rf: &mut RenderedFeatures,
    target: &Target,
    outcome: &RunOutcome,
) -> Result<Option<AnimationStats>, ReportError> {
    let started = Instant::now();
    let path = dir.file("animation.gif")?;
    if snaps.is_empty() {
        return Ok(None);
    }
    let intr = intrinsics_of(s);
    let scale = (PANEL_MAX_WIDTH as f64 / intr.width.max(1) as f64).min(1.0);
    let size = |v: u32| ((v as f64 * scale).round() as u32).max(1);
    let panel = (size(intr.width), size(intr.height));
    let cam_intr = scaled(&intr, scale, panel);
    let arms: Vec<&ArmSnapshot> = snaps.iter().filter_map(|d| d.2.as_ref()).collect();
    let poses: Vec<Isometry3<f64>> = snaps.iter().map(|d| d.1).collect();
    let points = scene_points(target, &arms, &poses);
    let framed = outside_view_of(s, &intr, &points).map_err(|e| render_failed(&path, e))?;
    let view = OutsideView {
        intrinsics: scaled(&framed.intrinsics, scale, panel),
        pose: framed.pose,
    };
    let layout = AnimationLayout {
        panel,
        scale,
        desired_features: outcome.desired_features.clone(),
        period_s: animation_stride(s) as f64 / s.camera.rate_hz,
        duration_s: s.sim.duration_s,
        max_bytes: s.output.animation_max_kib as usize * 1024,
    };
    let mut writer = AnimationWriter::new(layout).ok_or_else(|| ReportError::PlotSize {
        path: path.clone(),
        width: 2 * panel.0,
        height: panel.1,
    })?;
    let positions = outcome.camera_positions();
    for (k, pose, arm, target_pose) in snaps {
        if let Some(p) = target_pose {
            // The target rides on the arm: draw it where it is at this frame.
            rf.renderer_mut()
                .set_target(&super::output::moved(target, *p))
                .map_err(|e| render_failed(&path, e))?;
        }
        let noted = (*k, pose, arm.as_ref());
        let mut frame = animation_frame(noted, rf, &cam_intr, &view, (&intr, target))
            .map_err(|e| render_failed(&path, e))?;
        let so_far = &positions[..(*k + 1).min(positions.len())];
        frame.outside_lines.push(camera_trail(so_far, &view));
        writer.push(&frame, &outcome.rows);
    }
    let stats = writer.finish(&path)?;
    tracing::info!(
        "{}: {} images ({} drawn, every {}), {:.0} KiB, in {:.2} s",
        path.display(),
        stats.frames,
        stats.frames_drawn,
        stats.step,
        stats.bytes as f64 / 1024.0,
        started.elapsed().as_secs_f64()
    );
    Ok(Some(stats))
}

/// One noted frame rendered: the camera view at the panel size, the outside view with
/// the arm, and the camera's frustum over it.
fn animation_frame(
    (k, pose, arm): (usize, &Isometry3<f64>, Option<&ArmSnapshot>),
    rf: &mut RenderedFeatures,
    cam_intr: &Intrinsics,
    view: &OutsideView,
    (intr, target): (&Intrinsics, &Target),
) -> Result<AnimationFrame, RunError> {
    let visuals = arm.map_or(&[][..], |a| &a.visuals[..]);
    let camera = rf.camera_image_at(
        cam_intr,
        &View {
            t_wc: *pose,
            visuals,
        },
    )?;
    let outside = render_outside_view(rf.renderer_mut(), view, visuals, (pose, intr))?;
    let depth = frustum_depth(target, pose);
    Ok(AnimationFrame {
        camera,
        outside: Some(outside),
        row: k,
        outside_lines: frustum_lines(intr, pose, depth, view),
    })
}

/// The camera's path so far in the outside view's pixels.
fn camera_trail(positions: &[[f64; 3]], view: &OutsideView) -> Vec<(f64, f64)> {
    positions
        .iter()
        .filter_map(|p| {
            let q = view
                .intrinsics
                .project_world(&view.pose, &Point3::from(Vector3::from(*p)))?;
            Some((q.x, q.y))
        })
        .collect()
}

fn render_failed(
    path: &Path,
    source: impl std::error::Error + Send + Sync + 'static,
) -> ReportError {
    ReportError::Render {
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_intrinsics_keep_the_field_of_view() {
        let intr = Intrinsics::centered(800.0, 640, 480);
        let half = scaled(&intr, 0.5, (320, 240));
        // The image corners map onto each other: the same rays.
        for (u, v) in [(-0.5, -0.5), (639.5, 479.5), (319.5, 239.5)] {
            let a = intr.normalized_of_pixel(&Point2::new(u, v));
            let b = half
                .normalized_of_pixel(&Point2::new(0.5 * (u + 0.5) - 0.5, 0.5 * (v + 0.5) - 0.5));
            assert!((a - b).norm() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn long_runs_take_fewer_frames() {
        let mut s = Scenario::default();
        s.sim.duration_s = 10.0;
        s.camera.rate_hz = 30.0;
        s.output.animation_every = 5;
        assert_eq!(animation_stride(&s), 5);
        s.sim.duration_s = 1000.0;
        let k = animation_stride(&s);
        assert!(30_001usize.div_ceil(k) <= MAX_ANIMATION_FRAMES, "{k}");
    }
}
