//! How much of a picture target a camera sees: the share of the picture's area in front of
//! the camera and inside its image, and the image area it covers. `check` prints both for
//! every camera the run needs and refuses a view under `features.min_area_fraction` (the
//! rule the run applies to the tracked inliers), and the summary records the initial share.

use crate::camera::Intrinsics;
use crate::features::front_end::hull_area;
use crate::na::{Isometry3, Point2};
use crate::pattern::Target;

/// Cells per side of the grid over the picture the share is counted on.
const GRID: usize = 48;

/// What one camera sees of a picture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PictureView {
    /// Share of the picture's area in view, in [0, 1] (cells whose centre projects inside
    /// the image, in front of the camera, on the printed side).
    pub fraction: f64,
    /// Area of the image the visible part covers (the convex hull of the visible cell
    /// centres), as a share of the image, in [0, 1].
    pub image_fraction: f64,
}

impl PictureView {
    /// `62 % of the picture, 35 % of the image`.
    pub fn describe(&self) -> String {
        format!(
            "{:.0} % of the picture, {:.0} % of the image",
            100.0 * self.fraction,
            100.0 * self.image_fraction
        )
    }
}

/// What a pinhole camera with intrinsics `intr` at `t_wc` sees of `target`'s picture
/// (`None` for dot patterns). The lens is ignored: the share is a start-up estimate.
pub fn picture_view(
    target: &Target,
    intr: &Intrinsics,
    t_wc: &Isometry3<f64>,
) -> Option<PictureView> {
    target.picture()?;
    let camera_in_target = target
        .pose
        .inverse_transform_point(&t_wc.translation.vector.into());
    if !(camera_in_target.z > 0.0) {
        return Some(PictureView {
            fraction: 0.0,
            image_fraction: 0.0,
        });
    }
    let visible: Vec<Point2<f64>> = (0..GRID * GRID)
        .filter_map(|k| {
            let uv = Point2::new(
                ((k % GRID) as f64 + 0.5) / GRID as f64,
                ((k / GRID) as f64 + 0.5) / GRID as f64,
            );
            intr.project_world(t_wc, &target.world_of_uv(&uv))
                .filter(|p| intr.contains(p, 0.0))
        })
        .collect();
    let image_area = intr.width as f64 * intr.height as f64;
    Some(PictureView {
        fraction: visible.len() as f64 / (GRID * GRID) as f64,
        image_fraction: (hull_area(&visible) / image_area).clamp(0.0, 1.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::na::{Translation3, UnitQuaternion, Vector3};
    use crate::pattern::Picture;

    fn target() -> Target {
        let img = image::RgbaImage::from_fn(64, 48, |x, y| {
            image::Rgba([(x * 4) as u8, (y * 5) as u8, 0, 255])
        });
        let pic = Picture::from_image("generated.png", img).unwrap();
        Target::with_picture(Isometry3::identity(), pic, 0.32)
    }

    /// A camera `dist` in front of the picture (looking along −z of the target), shifted
    /// by `dx` along target x.
    fn facing(dx: f64, dist: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(dx, 0.0, dist),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    #[test]
    fn a_centred_view_sees_all_and_a_shifted_one_about_half() {
        let t = target();
        // f = 800 at 0.5 m: the 0.32 × 0.24 m picture spans 512 × 384 px of 640 × 480.
        let a = Intrinsics::centered(800.0, 640, 480);
        let all = picture_view(&t, &a, &facing(0.0, 0.5)).unwrap();
        assert_eq!(all.fraction, 1.0);
        let expected = (512.0 * 384.0) / (640.0 * 480.0);
        assert!((all.image_fraction - expected).abs() < 0.03, "{all:?}");
        // Shifted by half the picture's width: the image spans x in 0.16 ± 0.2 m (320 px at
        // 0.625 mm/px each side), so x in [−0.04, 0.16] of the picture's [−0.16, 0.16]
        // is seen: 0.2 of 0.32 m, 62.5 %.
        let half = picture_view(&t, &a, &facing(0.16, 0.5)).unwrap();
        assert!((half.fraction - 0.625).abs() < 0.03, "{half:?}");
        let behind = picture_view(&t, &a, &Isometry3::translation(0.0, 0.0, -0.5)).unwrap();
        assert_eq!(behind.fraction, 0.0);
    }
}
