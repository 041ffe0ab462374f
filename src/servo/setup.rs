//! The settings a servo is built from, in one place for both ways of building one: the
//! scenario's set-up (`sim::runner`) and [`super::ServoBuilder`] for a real camera. The
//! scenario's sections (`[features]`, `[control]`, `[estimator]`) are the schema of both,
//! so every default is the section's own.

use crate::camera::{Distortion, Intrinsics};
use crate::control::{EstimatorConfig, Gains, PictureConfig, ServoConfig};
use crate::features::direct::{DirectError, DirectTracker, Method};
use crate::features::front_end::{FrontEnd, TrackError};
use crate::features::points::{PointTracker, PointsError};
use crate::features::raster::Gray;
use crate::homography::{EstimateOptions, NormalTrackerConfig, RansacOptions};
use crate::na::{Point2, Vector3};
use crate::scenario::{ControlConfig, FeaturesConfig, FrontEndKind};

/// A direct tracker's construction error as the front end's [`TrackError`].
fn direct_error(e: DirectError) -> TrackError {
    match e {
        DirectError::Reference(t) => t,
        other => TrackError::Reference {
            reason: other.to_string(),
        },
    }
}

/// The point tracker's construction error as the front end's [`TrackError`].
fn points_error(e: PointsError) -> TrackError {
    match e {
        PointsError::Track(t) => t,
        other => TrackError::Reference {
            reason: other.to_string(),
        },
    }
}

/// The picture front end `kind` built on the reference image `grey` and the picture's
/// region in it (`region`: its corners in order, pixels as the camera sees them), with the
/// settings of `features`. The direct trackers warp through the lens the controller
/// believes in (`believed`, `lens`), the lens the pipeline undistorts their
/// correspondences with. The dots are no picture front end: refused as an untrackable
/// reference.
pub fn picture_front_end(
    kind: FrontEndKind,
    features: &FeaturesConfig,
    (believed, lens): (Intrinsics, Distortion),
    grey: &Gray,
    region: &[Point2<f64>],
) -> Result<Box<dyn FrontEnd>, TrackError> {
    let direct = |method: Method| {
        DirectTracker::through_lens(
            method,
            grey,
            region,
            features.direct.clone(),
            believed,
            lens,
        )
        .map(|t| Box::new(t) as Box<dyn FrontEnd>)
        .map_err(direct_error)
    };
    match kind {
        FrontEndKind::Dots => Err(TrackError::Reference {
            reason: "the dots front end finds dots, not a picture".into(),
        }),
        FrontEndKind::Esm => direct(Method::Esm),
        FrontEndKind::InverseCompositional => direct(Method::InverseCompositional),
        FrontEndKind::Points => PointTracker::new(grey, region, features.points_config())
            .map(|t| Box::new(t) as Box<dyn FrontEnd>)
            .map_err(points_error),
    }
}

/// The pipeline's picture settings of `features` for a `width` × `height` camera: the
/// RANSAC threshold (seeded with `seed`), the fewest inliers, and the least inlier area
/// min_area_px = `min_area_fraction` · width · height.
pub fn picture_config(
    features: &FeaturesConfig,
    seed: u64,
    (width, height): (u32, u32),
) -> PictureConfig {
    let image_area = width as f64 * height as f64;
    PictureConfig {
        ransac: RansacOptions {
            threshold_px: features.ransac_threshold_px,
            seed,
            ..RansacOptions::default()
        },
        min_points: features.min_points,
        min_area_px: features.min_area_fraction * image_area,
    }
}

/// The pipeline settings of `[control]` and `[estimator]` for a camera believed to have
/// `intrinsics`: K_ω and K_v, the law with its depth source, the prior normal (+z in F*,
/// the plane facing the reference camera, unless given), ẑ₁*(0) as `estimator` has it.
/// `depth_true` is z₁* where a simulator knows it (the classic laws' "true" depth); a real
/// camera has none.
pub fn servo_config(
    intrinsics: Intrinsics,
    control: &ControlConfig,
    estimator: EstimatorConfig,
    depth_true: Option<f64>,
) -> ServoConfig {
    ServoConfig {
        intrinsics,
        gains: Gains {
            k_omega: control.k_omega.diagonal(),
            k_v: control.k_v.diagonal(),
        },
        estimator,
        estimate: EstimateOptions::default(),
        tracker: NormalTrackerConfig {
            prior: control
                .prior_normal
                .map(Vector3::from)
                .unwrap_or_else(Vector3::z),
            ..Default::default()
        },
        law: control.law_config(depth_true),
    }
}

/// Half window of the desired-trajectory smoother for a window of `window_frames` frames
/// (`desired.smoother_window_frames`): ⌊window / 2⌋, at least 1.
pub fn smoother_half_window(window_frames: u32) -> usize {
    (window_frames as usize / 2).max(1)
}
