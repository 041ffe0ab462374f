//! The natural-feature point tracker: Shi–Tomasi corners of the reference image tracked
//! into each new image by pyramidal Lucas–Kanade, **anchored to the reference**, and the
//! homography G (p ∝ G p*) over all of them by the crate's RANSAC + Levenberg–Marquardt.
//!
//! Per image ([`PointTracker::track`]):
//! 1. **Prediction** Ĝ: the caller's, else a constant-velocity extrapolation of the last
//!    two estimates, Ĝ = G_k G_{k−1}⁻¹ G_k (the last estimate alone after a gap; the
//!    identity before the first, the reference being the first image).
//! 2. **Anchored tracking.** Each point keeps its reference window (sampled once from the
//!    reference pyramid). It is tracked into the current pyramid from Ĝ p* under the affine
//!    window p + J d, J = ∂π(Ĝ p̃)/∂p at p* ([`klt`]): the reference patch warped by the
//!    prediction's local affine map, inverse compositional with a brightness offset. The
//!    result is measured against the reference every frame, so errors do not accumulate
//!    (frame-to-frame KLT drifts by 1–2 px over 100 frames of a 25° approach).
//!    The coarse levels are used only when the motion needs them: after an image whose
//!    prediction was off by less than a quarter window (median), full resolution alone;
//!    by less than three quarters, two levels; else (and with a caller's prediction, and
//!    again whenever fewer levels give no homography) all `levels`.
//! 3. **Forward–backward check.** The current window around the result is tracked back
//!    into the reference from Ĝ⁻¹ of the result; a point whose return lands more than
//!    `fb_threshold_px` (current-image pixels, through J) from p* is dropped this frame,
//!    and so is one whose photometric residual (RMS about its mean) exceeds
//!    `max_residual_ratio` times its reference window's standard deviation.
//! 4. **Homography** over the tracked points with seeded RANSAC (`ransac_threshold_px`)
//!    and LM on the inliers. The inliers must number `min_points` and their convex hull
//!    must span `min_area_fraction` of the image, else [`TrackError::TooFewPoints`].
//! 5. **Upkeep.** A point failing (lost, rejected by the check or an outlier) in more than
//!    `max_misses` consecutive images where it should be visible is dropped. Grid cells of
//!    the current image (`grid_cell_px`) holding no tracked point get new corners, detected
//!    in the current image; their reference coordinates are G⁻¹ p, kept only inside the
//!    reference region, and their windows are taken from the reference image.
//!
//! Deterministic: no threads, RANSAC seeded with the image's index.

mod corners;
mod klt;
mod shape;

use super::front_end::hull_area;
use super::front_end::Region;
use super::front_end::{FrontEnd, Measurement, Quality, TrackError};
use super::raster::Gray;
use crate::homography::{estimate_projective, EstimateOptions, RansacOptions};
use crate::na::{Matrix2, Matrix3, Point2};
use klt::Patch;
use serde::{Deserialize, Serialize};
use shape::{local_jacobian, transfer};

/// Smallest Shi–Tomasi score of a corner, (grey levels / px)², whatever `quality_level`
/// says: below it a "corner" is sensor noise.
pub const MIN_CORNER_SCORE: f32 = 4.0;

/// Most points kept, in view or not, as a multiple of `max_points`.
const KEPT_PER_POINT: usize = 3;

/// A Lucas–Kanade level stops when an update moves the point by less than this, px.
const STOP_PX: f64 = 0.01;

/// The backward track of the forward–backward check stops at this, px, after at most
/// [`BACK_ITERATIONS`] updates per level: it only has to tell a return within
/// `fb_threshold_px` from a failure.
const BACK_STOP_PX: f64 = 0.05;

/// Most updates per level of the backward track.
const BACK_ITERATIONS: usize = 4;

/// Settings of the point tracker (`[features.points]`); the defaults suit 640×480 images
/// of a textured picture and need no tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointsConfig {
    /// Most points tracked at once (default 200).
    pub max_points: usize,
    /// Smallest distance between two points, pixels (default 12).
    pub min_distance_px: f64,
    /// A corner's Shi–Tomasi score must reach this fraction of the reference image's best
    /// (default 0.02), and at least [`MIN_CORNER_SCORE`].
    pub quality_level: f64,
    /// Side of the Lucas–Kanade window, pixels, odd (default 11; 15 lowers the error under
    /// noise by about a sixth at about twice the cost).
    pub window_px: usize,
    /// Pyramid levels, 1 = full resolution only (default 3: a basin of about ±20 px).
    pub levels: usize,
    /// Most Lucas–Kanade updates per level (default 10).
    pub iterations: usize,
    /// Largest forward–backward error of a kept point, pixels (default 0.5).
    pub fb_threshold_px: f64,
    /// Largest RMS of a point's photometric residual (about its mean) as a fraction of its
    /// reference window's standard deviation (default 0.8): a window showing something else
    /// (an occluder) leaves a residual about as large as its own contrast, or larger.
    pub max_residual_ratio: f64,
    /// RANSAC inlier threshold on the transfer error, pixels (default 1.0).
    pub ransac_threshold_px: f64,
    /// Fewest inliers to report a homography (default 12).
    pub min_points: usize,
    /// Smallest area of the inliers' convex hull, as a fraction of the image (default 0.05).
    pub min_area_fraction: f64,
    /// Side of the grid cells of the current image that are refilled with new corners
    /// when they hold no point, pixels (default 64).
    pub grid_cell_px: usize,
    /// Consecutive failed images after which a point is dropped (default 3).
    pub max_misses: usize,
}

impl Default for PointsConfig {
    fn default() -> Self {
        Self {
            max_points: 200,
            min_distance_px: 12.0,
            quality_level: 0.02,
            window_px: 11,
            levels: 3,
            iterations: 10,
            fb_threshold_px: 0.5,
            max_residual_ratio: 0.8,
            ransac_threshold_px: 1.0,
            min_points: 12,
            min_area_fraction: 0.05,
            grid_cell_px: 64,
            max_misses: 3,
        }
    }
}

/// A [`PointsConfig`] value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("features.points.{key} = {value}: {reason}")]
pub struct InvalidPointsConfig {
    /// The key.
    pub key: &'static str,
    /// Its value, as written.
    pub value: String,
    /// What it must be.
    pub reason: &'static str,
}

impl PointsConfig {
    /// Check every range.
    pub fn validate(&self) -> Result<(), InvalidPointsConfig> {
        let bad = |key, value: String, reason| Err(InvalidPointsConfig { key, value, reason });
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.min_points < 4 {
            return bad(
                "min_points",
                self.min_points.to_string(),
                "must be at least 4",
            );
        }
        if self.max_points < self.min_points {
            return bad(
                "max_points",
                self.max_points.to_string(),
                "must be at least min_points",
            );
        }
        if self.window_px < 5 || self.window_px.is_multiple_of(2) || self.window_px > 63 {
            return bad(
                "window_px",
                self.window_px.to_string(),
                "must be odd, 5 to 63",
            );
        }
        if !(1..=6).contains(&self.levels) {
            return bad("levels", self.levels.to_string(), "must be 1 to 6");
        }
        if self.iterations == 0 {
            return bad("iterations", "0".into(), "must be at least 1");
        }
        if self.grid_cell_px < 8 {
            return bad(
                "grid_cell_px",
                self.grid_cell_px.to_string(),
                "must be at least 8",
            );
        }
        let checks = [
            ("min_distance_px", self.min_distance_px),
            ("fb_threshold_px", self.fb_threshold_px),
            ("max_residual_ratio", self.max_residual_ratio),
            ("ransac_threshold_px", self.ransac_threshold_px),
        ];
        for (key, v) in checks {
            if !pos(v) {
                return bad(key, v.to_string(), "must be a positive number");
            }
        }
        if !(pos(self.quality_level) && self.quality_level < 1.0) {
            return bad(
                "quality_level",
                self.quality_level.to_string(),
                "must lie in (0, 1)",
            );
        }
        if !(self.min_area_fraction.is_finite() && (0.0..1.0).contains(&self.min_area_fraction)) {
            let v = self.min_area_fraction.to_string();
            return bad("min_area_fraction", v, "must lie in [0, 1)");
        }
        Ok(())
    }
}

/// Why a [`PointTracker`] cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PointsError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] InvalidPointsConfig),
    /// The region is not a polygon with an area.
    #[error("the reference region needs at least 3 finite vertices spanning an area, got {0:?}")]
    Region(Vec<Point2<f64>>),
    /// The reference image cannot be tracked (too few corners inside the region).
    #[error(transparent)]
    Track(#[from] TrackError),
}

/// One tracked point: its reference window and its recent record.
#[derive(Debug, Clone)]
struct Track {
    patch: Patch,
    misses: usize,
}

/// The outcome of tracking the points into one image.
struct Tracked {
    /// Index into the tracks, and the current pixel.
    found: Vec<(usize, Point2<f64>)>,
    /// Indices of the tracks that should have been found and were not.
    failed: Vec<usize>,
    /// Median distance from the predicted to the tracked pixel, px (0 with none found).
    correction_px: f64,
}

/// The point tracker (see the module doc).
#[derive(Debug, Clone)]
pub struct PointTracker {
    config: PointsConfig,
    reference: Vec<Gray>,
    region: Region,
    /// Score a corner must reach, from the reference image.
    threshold: f32,
    tracks: Vec<Track>,
    /// The last two estimates, newest first.
    history: Vec<Matrix3<f64>>,
    /// The last image's median correction of the prediction, px (`None` after a failure).
    last_correction_px: Option<f64>,
    frame: u64,
}

impl PointTracker {
    /// A tracker of the picture seen in `reference`, covering the polygon `region` (its
    /// outline in reference pixels; nothing outside is used). Refuses a reference with fewer
    /// than `config.min_points` trackable corners inside the region.
    pub fn new(
        reference: &Gray,
        region: &[Point2<f64>],
        config: PointsConfig,
    ) -> Result<Self, PointsError> {
        config.validate()?;
        let region = Region::new(region).ok_or_else(|| PointsError::Region(region.to_vec()))?;
        let pyramid = reference.pyramid(config.levels);
        let mut tracker = Self {
            config,
            reference: pyramid,
            region,
            threshold: MIN_CORNER_SCORE,
            tracks: Vec::new(),
            history: Vec::new(),
            last_correction_px: None,
            frame: 0,
        };
        tracker.seed_corners()?;
        Ok(tracker)
    }

    /// The settings.
    pub fn config(&self) -> &PointsConfig {
        &self.config
    }

    /// The reference pixels p* of the points now tracked.
    pub fn reference_points(&self) -> Vec<Point2<f64>> {
        self.tracks.iter().map(|t| t.patch.center()).collect()
    }

    /// The last homography estimated (p ∝ G p*), if any.
    pub fn homography(&self) -> Option<Matrix3<f64>> {
        self.history.first().copied()
    }

    fn radius(&self) -> usize {
        self.config.window_px / 2
    }

    /// Margin a reference point keeps from the region's outline, px: its window's half
    /// diagonal, so the window shows the picture only.
    fn region_margin(&self) -> f64 {
        (self.radius() as f64 + 1.0) * std::f64::consts::SQRT_2
    }

    /// Detect the first corners in the reference image, spread over grid cells.
    fn seed_corners(&mut self) -> Result<(), PointsError> {
        let img = &self.reference[0];
        let rect = [0, 0, img.width(), img.height()];
        let all = corners::detect(img, rect, MIN_CORNER_SCORE);
        let best = all.first().map_or(0.0, |c| c.score);
        self.threshold = (self.config.quality_level as f32 * best).max(MIN_CORNER_SCORE);
        let strong: Vec<_> = all
            .into_iter()
            .filter(|c| c.score >= self.threshold)
            .collect();
        let spread = spread_over_cells(&strong, self.config.grid_cell_px as f64);
        let margin = self.region_margin();
        let picked = corners::select(
            &spread,
            &[],
            self.config.min_distance_px,
            self.config.max_points,
            |p| self.region.contains(p, margin),
        );
        let radius = self.radius();
        let tracks: Vec<Track> = picked
            .iter()
            .filter_map(|c| Patch::new(&self.reference, c.p, radius))
            .map(|patch| Track { patch, misses: 0 })
            .collect();
        if tracks.len() < self.config.min_points {
            return Err(TrackError::Reference {
                reason: format!(
                    "{} trackable corners inside the picture's region, need at least {} \
                     (features.points.min_points)",
                    tracks.len(),
                    self.config.min_points
                ),
            }
            .into());
        }
        self.tracks = tracks;
        Ok(())
    }

    /// The prediction of G for the next image (module doc, step 1).
    fn predict(&self) -> Matrix3<f64> {
        match self.history.as_slice() {
            [g, prev, ..] => prev
                .try_inverse()
                .map(|inv| {
                    let p = g * inv * g;
                    p / p.norm()
                })
                .unwrap_or(*g),
            [g] => *g,
            [] => Matrix3::identity(),
        }
    }

    /// Track every point expected inside `pyramid` (module doc, steps 2–3).
    fn track_points(&self, pyramid: &[Gray], g: &Matrix3<f64>) -> Tracked {
        let mut out = Tracked {
            found: Vec::new(),
            failed: Vec::new(),
            correction_px: 0.0,
        };
        let mut corrections = Vec::new();
        let margin = self.radius() as f64 + 1.0;
        let img = &pyramid[0];
        for (i, t) in self.tracks.iter().enumerate() {
            let p_star = t.patch.center();
            let (Some(start), Some(j)) = (transfer(g, &p_star), local_jacobian(g, &p_star)) else {
                continue;
            };
            let inside = img.contains(start.x - margin, start.y - margin)
                && img.contains(start.x + margin, start.y + margin);
            if !inside {
                continue;
            }
            match self.track_one(&t.patch, pyramid, start, &j) {
                Some(p) => {
                    corrections.push((p - start).norm());
                    out.found.push((i, p));
                }
                None => out.failed.push(i),
            }
        }
        corrections.sort_by(f64::total_cmp);
        out.correction_px = corrections
            .get(corrections.len() / 2)
            .copied()
            .unwrap_or(0.0);
        out
    }

    /// One point forward from `start`, then back into the reference; the current pixel
    /// when the two agree within `fb_threshold_px`.
    fn track_one(
        &self,
        patch: &Patch,
        pyramid: &[Gray],
        start: Point2<f64>,
        j: &Matrix2<f64>,
    ) -> Option<Point2<f64>> {
        let c = &self.config;
        let tracked = patch.track(pyramid, start, j, c.iterations, STOP_PX)?;
        // Something else in the window (an arm link): the residual is as large as the
        // window's own contrast.
        if !(tracked.residual <= c.max_residual_ratio * patch.spread()) {
            return None;
        }
        let forward = tracked.position;
        let j_inv = j.try_inverse()?;
        let p_star = patch.center();
        let back_start = p_star + j_inv * (forward - start);
        let back_patch = Patch::new(pyramid, forward, self.radius())?;
        let back = back_patch
            .track(
                &self.reference,
                back_start,
                &j_inv,
                c.iterations.min(BACK_ITERATIONS),
                BACK_STOP_PX,
            )?
            .position;
        ((j * (back - p_star)).norm() <= c.fb_threshold_px).then_some(forward)
    }

    /// The homography over the tracked points and its inlier mask (module doc, step 4).
    fn fit(&self, found: &[(usize, Point2<f64>)]) -> Result<(Matrix3<f64>, Vec<bool>), TrackError> {
        let too_few = |inliers: usize, area_px: f64| TrackError::TooFewPoints {
            points: found.len(),
            inliers,
            area_px,
            min_points: self.config.min_points,
            min_area_px: self.min_area_px(),
        };
        if found.len() < self.config.min_points.max(4) {
            return Err(too_few(0, 0.0));
        }
        let reference: Vec<_> = found
            .iter()
            .map(|(i, _)| self.tracks[*i].patch.center())
            .collect();
        let current: Vec<_> = found.iter().map(|(_, p)| *p).collect();
        let opts = EstimateOptions {
            refine: true,
            max_iterations: 10,
            ransac: Some(RansacOptions {
                threshold_px: self.config.ransac_threshold_px,
                max_iterations: 500,
                confidence: 0.999,
                seed: self.frame,
            }),
        };
        let est = estimate_projective(&reference, &current, &opts).map_err(|_| too_few(0, 0.0))?;
        let inl: Vec<_> = (0..found.len())
            .filter(|&k| est.inliers[k])
            .map(|k| current[k])
            .collect();
        let area = hull_area(&inl);
        if inl.len() < self.config.min_points || area < self.min_area_px() {
            return Err(too_few(inl.len(), area));
        }
        Ok((est.g, est.inliers))
    }

    fn min_area_px(&self) -> f64 {
        let img = &self.reference[0];
        self.config.min_area_fraction * (img.width() * img.height()) as f64
    }

    /// Count the misses of an image that gave a homography and drop the tracks that failed
    /// too often (module doc, step 5). An image without one counts against no point: a
    /// blank or hidden frame says nothing about which points are good.
    fn keep_record(&mut self, tracked: &Tracked, inliers: &[bool]) {
        for &i in &tracked.failed {
            self.tracks[i].misses += 1;
        }
        for (k, (i, _)) in tracked.found.iter().enumerate() {
            let t = &mut self.tracks[*i];
            t.misses = if inliers[k] { 0 } else { t.misses + 1 };
        }
        let max = self.config.max_misses;
        self.tracks.retain(|t| t.misses <= max);
    }

    /// New corners in the cells of `image` that hold none of `current` (module doc, step 5),
    /// while fewer than `max_points` are in view (`in_view` now) and fewer than
    /// [`KEPT_PER_POINT`] × `max_points` are kept in all (those out of view wait to return).
    fn refill(&mut self, image: &Gray, g: &Matrix3<f64>, current: &[Point2<f64>], in_view: usize) {
        let Some(g_inv) = g.try_inverse() else {
            return;
        };
        let cell = self.config.grid_cell_px;
        let (cols, rows) = (image.width().div_ceil(cell), image.height().div_ceil(cell));
        let mut occupied = vec![false; cols * rows];
        for p in current {
            let (cx, cy) = (
                (p.x.max(0.0) as usize) / cell,
                (p.y.max(0.0) as usize) / cell,
            );
            if cx < cols && cy < rows {
                occupied[cy * cols + cx] = true;
            }
        }
        let per_cell = self.config.max_points.div_ceil(cols * rows).max(1);
        let mut taken: Vec<Point2<f64>> = current.to_vec();
        let (max, kept_max) = (
            self.config.max_points,
            KEPT_PER_POINT * self.config.max_points,
        );
        let before = self.tracks.len();
        for k in (0..cols * rows).filter(|&k| !occupied[k]) {
            if in_view + self.tracks.len() - before >= max || self.tracks.len() >= kept_max {
                break;
            }
            let rect = [
                (k % cols) * cell,
                (k / cols) * cell,
                (k % cols + 1) * cell,
                (k / cols + 1) * cell,
            ];
            if !self.cell_meets_region(&rect, &g_inv) {
                continue;
            }
            let added = self.add_corners_in(image, rect, &g_inv, &taken, per_cell);
            taken.extend(added);
        }
    }

    /// Whether any corner or the centre of the rectangle maps into the reference region.
    fn cell_meets_region(&self, rect: &[usize; 4], g_inv: &Matrix3<f64>) -> bool {
        let (x0, y0, x1, y1) = (
            rect[0] as f64,
            rect[1] as f64,
            rect[2] as f64,
            rect[3] as f64,
        );
        let probes = [
            (x0, y0),
            (x1, y0),
            (x0, y1),
            (x1, y1),
            (0.5 * (x0 + x1), 0.5 * (y0 + y1)),
        ];
        probes.iter().any(|&(x, y)| {
            transfer(g_inv, &Point2::new(x, y)).is_some_and(|q| self.region.contains(&q, 0.0))
        })
    }

    /// Up to `count` corners of `image` in `rect`, away from `taken`, whose reference
    /// pixels G⁻¹ p lie inside the region with a usable reference window; their current
    /// pixels.
    fn add_corners_in(
        &mut self,
        image: &Gray,
        rect: [usize; 4],
        g_inv: &Matrix3<f64>,
        taken: &[Point2<f64>],
        count: usize,
    ) -> Vec<Point2<f64>> {
        let candidates = corners::detect(image, rect, self.threshold);
        let margin = self.region_margin();
        let radius = self.radius();
        let mut patches = Vec::new();
        let picked = corners::select(
            &candidates,
            taken,
            self.config.min_distance_px,
            count,
            |p| {
                let Some(q) = transfer(g_inv, p).filter(|q| self.region.contains(q, margin)) else {
                    return false;
                };
                match Patch::new(&self.reference, q, radius) {
                    Some(patch) => {
                        patches.push(patch);
                        true
                    }
                    None => false,
                }
            },
        );
        self.tracks
            .extend(patches.into_iter().map(|patch| Track { patch, misses: 0 }));
        picked.iter().map(|c| c.p).collect()
    }
}

/// The candidates reordered so that each grid cell's best comes first, then each cell's
/// second best, and so on (strongest first within a round): a greedy pick then spreads
/// over the image instead of crowding where the contrast is highest.
fn spread_over_cells(candidates: &[corners::Corner], cell: f64) -> Vec<corners::Corner> {
    let mut counts = std::collections::HashMap::<(i64, i64), usize>::new();
    let mut ranked: Vec<(usize, usize, corners::Corner)> = candidates
        .iter()
        .enumerate()
        .map(|(order, c)| {
            let key = ((c.p.x / cell).floor() as i64, (c.p.y / cell).floor() as i64);
            let rank = counts.entry(key).or_insert(0);
            *rank += 1;
            (*rank, order, *c)
        })
        .collect();
    ranked.sort_by_key(|&(rank, order, _)| (rank, order));
    ranked.into_iter().map(|(_, _, c)| c).collect()
}

impl FrontEnd for PointTracker {
    fn name(&self) -> &'static str {
        "points"
    }

    fn track(
        &mut self,
        image: &Gray,
        prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError> {
        let reference = &self.reference[0];
        if (image.width(), image.height()) != (reference.width(), reference.height()) {
            return Err(TrackError::ImageSize {
                got_w: image.width(),
                got_h: image.height(),
                want_w: reference.width(),
                want_h: reference.height(),
            });
        }
        self.frame += 1;
        let g_pred = prediction.copied().unwrap_or_else(|| self.predict());
        let full = self.config.levels;
        let levels = match prediction {
            Some(_) => full,
            None => self.levels_for(self.last_correction_px),
        };
        let (mut tracked, mut fit) = self.track_with(image, &g_pred, levels);
        if fit.is_err() && levels < full {
            (tracked, fit) = self.track_with(image, &g_pred, full);
        }
        let (g, inliers) = match fit {
            Ok(fit) => fit,
            Err(e) => {
                // The velocity is stale after a gap: predict from the last estimate alone.
                self.history.truncate(1);
                self.last_correction_px = None;
                return Err(e);
            }
        };
        self.last_correction_px = Some(tracked.correction_px);
        let measurement = self.measurement(&tracked, &inliers, g);
        self.keep_record(&tracked, &inliers);
        self.history.insert(0, g);
        self.history.truncate(2);
        let current: Vec<_> = tracked.found.iter().map(|(_, p)| *p).collect();
        let in_view = tracked.found.len() + tracked.failed.len();
        self.refill(image, &g, &current, in_view);
        Ok(measurement)
    }
}

impl PointTracker {
    /// The pyramid levels an image needs when the last image's prediction was off by
    /// `correction` px: full resolution alone within a quarter of the window (Lucas–Kanade's
    /// basin on one level), two levels within three quarters, else every level.
    fn levels_for(&self, correction: Option<f64>) -> usize {
        let quarter = self.config.window_px as f64 / 4.0;
        match correction {
            Some(c) if c < quarter => 1,
            Some(c) if c < 3.0 * quarter => 2.min(self.config.levels),
            _ => self.config.levels,
        }
    }

    /// Track the points into `image` on `levels` pyramid levels and fit G.
    #[allow(clippy::type_complexity)]
    fn track_with(
        &self,
        image: &Gray,
        g_pred: &Matrix3<f64>,
        levels: usize,
    ) -> (Tracked, Result<(Matrix3<f64>, Vec<bool>), TrackError>) {
        let owned;
        let pyramid: &[Gray] = if levels <= 1 {
            std::slice::from_ref(image)
        } else {
            owned = image.pyramid(levels);
            &owned
        };
        let tracked = self.track_points(pyramid, g_pred);
        let fit = self.fit(&tracked.found);
        (tracked, fit)
    }

    /// The inlier correspondences, G and the quality of one image.
    fn measurement(&self, tracked: &Tracked, inliers: &[bool], g: Matrix3<f64>) -> Measurement {
        let (mut reference, mut current) = (Vec::new(), Vec::new());
        for (k, (i, p)) in tracked.found.iter().enumerate() {
            if inliers[k] {
                reference.push(self.tracks[*i].patch.center());
                current.push(*p);
            }
        }
        let quality = Quality {
            points: tracked.found.len(),
            inliers: current.len(),
            area_px: hull_area(&current),
            ..Quality::default()
        };
        Measurement {
            reference,
            current,
            homography: Some(g),
            quality,
        }
    }
}
