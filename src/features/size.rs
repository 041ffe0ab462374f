//! How large a dot can be in the image, and the blob-area limits that follow.
//!
//! A dot of radius r (metres) seen frontally at depth z through focal length f images as a
//! disc of radius ρ = f r / z pixels. The detector needs ρ ≥ `min_dot_radius_px` (fewer
//! pixels give no reliable centroid or colour). It has no use for a dot larger than the one
//! it sees when the whole layout just fills the image: the layout (side `size_m` between
//! outer dot centres, `size_m + 2 r` with the dots) spans f (size_m + 2 r) / z pixels, at most
//! the image diagonal D, so z ≥ f (size_m + 2 r) / D and
//!
//! ρ ≤ D r / (size_m + 2 r)
//!
//! whatever the focal length: the intrinsics cancel. Perspective enlarges the nearest dot of a
//! tilted view relative to the layout's span, so the limit allows twice that radius.

use crate::camera::Intrinsics;
use crate::pattern::Target;

/// Smallest dot radius (pixels) the detector accepts by default.
pub const MIN_DOT_RADIUS_PX: f64 = 2.0;

/// Allowance on the largest frontal radius for the perspective enlargement of the nearest
/// dot in a tilted view.
const PERSPECTIVE_ALLOWANCE: f64 = 2.0;

/// Smallest ratio of a dot's thresholded area to π ρ²: the threshold cuts the anti-aliased
/// rim, and a view tilted by θ shrinks the disc by cos θ (0.5 at 60°).
const MIN_AREA_RATIO: f64 = 0.5;

/// The largest radius (pixels) a dot of `target` can have in a `width` × `height` image
/// while the whole layout is in view, with the perspective allowance (see the module doc).
pub fn max_dot_radius_px(target: &Target, width: u32, height: u32) -> f64 {
    let diagonal = (width as f64).hypot(height as f64);
    let extent = target.size_m + 2.0 * target.dot_radius_m;
    if !(extent > 0.0 && diagonal > 0.0) {
        return 0.0;
    }
    PERSPECTIVE_ALLOWANCE * diagonal * target.dot_radius_m / extent
}

/// Radius of the target's dots in pixels seen frontally from `depth_m`: (with the smaller,
/// with the larger of fx and fy). What a scenario's camera gives at a depth, to compare with
/// what the detector accepts ([`super::FeatureDetector::dot_radius_range_px`]). NaN when the
/// depth is not positive.
pub fn expected_dot_radius_px(intr: &Intrinsics, target: &Target, depth_m: f64) -> (f64, f64) {
    if !(depth_m > 0.0) {
        return (f64::NAN, f64::NAN);
    }
    let r = target.dot_radius_m / depth_m;
    (intr.fx.min(intr.fy) * r, intr.fx.max(intr.fy) * r)
}

/// Thresholded blob areas (pixels) that can be one dot of radius between `min_radius_px` and
/// `max_radius_px`: (smallest, largest).
pub fn area_limits_px(min_radius_px: f64, max_radius_px: f64) -> (u32, u32) {
    let disc = |r: f64| std::f64::consts::PI * r * r;
    let min = (MIN_AREA_RATIO * disc(min_radius_px)).floor().max(3.0);
    let max = disc(max_radius_px).ceil().max(min);
    (
        min.min(u32::MAX as f64) as u32,
        max.min(u32::MAX as f64) as u32,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn largest_radius_is_the_layout_filling_the_image() {
        let t = Target::default();
        // Frontal view at the depth where the layout (0.12 m with the dots) spans the image
        // diagonal: the dot radius there, doubled.
        let (w, h) = (640u32, 480u32);
        let d = (w as f64).hypot(h as f64);
        let intr = Intrinsics::centered(800.0, w, h);
        let z = intr.fx * (t.size_m + 2.0 * t.dot_radius_m) / d;
        let (rho, _) = expected_dot_radius_px(&intr, &t, z);
        assert!((max_dot_radius_px(&t, w, h) - 2.0 * rho).abs() < 1e-9);
        // The intrinsics cancel: the same for another focal length.
        let intr = Intrinsics::centered(6400.0, w, h);
        let z = intr.fx * (t.size_m + 2.0 * t.dot_radius_m) / d;
        assert!(
            (expected_dot_radius_px(&intr, &t, z).0 * 2.0 - max_dot_radius_px(&t, w, h)).abs()
                < 1e-9
        );
    }

    #[test]
    fn area_limits_bracket_the_discs() {
        let (lo, hi) = area_limits_px(2.0, 100.0);
        assert_eq!(lo, 6);
        assert_eq!(hi, (std::f64::consts::PI * 1e4).ceil() as u32);
        assert!(expected_dot_radius_px(
            &Intrinsics::centered(800.0, 640, 480),
            &Target::default(),
            0.0
        )
        .0
        .is_nan());
        // 0.01 m at 0.5 m through f = 800: 16 px.
        let (a, b) = expected_dot_radius_px(
            &Intrinsics::centered(800.0, 640, 480),
            &Target::default(),
            0.5,
        );
        assert!((a - 16.0).abs() < 1e-12 && (b - 16.0).abs() < 1e-12);
    }
}
