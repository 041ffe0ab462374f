//! What every natural-feature front end hands the pipeline: the picture target tracked in
//! one camera image against the reference image F*.
//!
//! A front end is built from the reference image (and the region of it the target covers),
//! then measures each new image. It returns correspondences between reference and current
//! pixels (tracked corners, or template points mapped through the homography of a direct
//! tracker) and, when it estimates it itself, the pixel homography G with p ∝ G p* (p*
//! in F*, p in the current image). The pipeline estimates G from the correspondences when
//! the front end gives none. Ground truth never enters a front end.

use super::raster::Gray;
use crate::na::{Matrix3, Point2};

/// How well one image was tracked: what telemetry records per frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quality {
    /// Points tracked in this image (before outlier rejection).
    pub points: usize,
    /// Points that agree with the homography (RANSAC inliers, or template points a direct
    /// tracker weighted as inliers).
    pub inliers: usize,
    /// Area of the image spanned by the inliers (their convex hull), px².
    pub area_px: f64,
    /// Iterations of a direct tracker, all pyramid levels together (0 for point trackers).
    pub iterations: usize,
    /// Final photometric RMS of a direct tracker, grey levels.
    pub photometric_rms: Option<f64>,
    /// Fraction of template pixels a direct tracker weighted as outliers (0–1).
    pub outlier_fraction: Option<f64>,
}

/// One image measured against the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Pixels in the reference image F* (undistorted or not, as the source delivers them).
    pub reference: Vec<Point2<f64>>,
    /// The matching pixels in the current image, same order and length as `reference`.
    pub current: Vec<Point2<f64>>,
    /// G (pixels, p ∝ G p*) when the front end estimated it directly; `None` asks the
    /// pipeline to estimate it from the correspondences.
    pub homography: Option<Matrix3<f64>>,
    /// Tracking statistics.
    pub quality: Quality,
}

/// Why a front end could not measure an image.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// Too few points, or points spanning too little of the image, remain.
    #[error("{points} points tracked ({inliers} inliers spanning {area_px:.0} px²), need at least {min_points} spanning {min_area_px:.0} px²")]
    TooFewPoints {
        /// Points tracked.
        points: usize,
        /// Inliers among them.
        inliers: usize,
        /// Area spanned by the inliers, px².
        area_px: f64,
        /// The minimum count.
        min_points: usize,
        /// The minimum area, px².
        min_area_px: f64,
    },
    /// A direct tracker diverged.
    #[error("tracking diverged: {reason}")]
    Diverged {
        /// What went wrong, with the value and the bound.
        reason: String,
    },
    /// The reference image cannot be tracked at all (too little texture, empty region).
    #[error("the reference image cannot be tracked: {reason}")]
    Reference {
        /// What is missing, with the count found and the count needed.
        reason: String,
    },
    /// The image does not have the reference's size.
    #[error("image is {got_w}×{got_h} px, the reference is {want_w}×{want_h} px")]
    ImageSize {
        /// Width received.
        got_w: usize,
        /// Height received.
        got_h: usize,
        /// Reference width.
        want_w: usize,
        /// Reference height.
        want_h: usize,
    },
}

/// A tracker of the picture target: built on the reference image, then asked to measure
/// each new image in turn.
pub trait FrontEnd: Send {
    /// The front end's name in messages ("points", "esm", "inverse-compositional").
    fn name(&self) -> &'static str;

    /// Measure `image` against the reference. `prediction` is the caller's guess of G
    /// for this image (a desired image's teaching path, say); `None` lets the front end
    /// predict it from the images it has tracked (the previous G, or a constant-velocity
    /// extrapolation).
    fn track(
        &mut self,
        image: &Gray,
        prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError>;
}
