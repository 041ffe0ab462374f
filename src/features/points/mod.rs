//! The natural-feature point tracker: Shi–Tomasi corners of the reference image tracked
//! into each new image by pyramidal Lucas–Kanade, **anchored to the reference**, and the
//! homography G (p ∝ G p*) over all of them by the crate's RANSAC + Levenberg–Marquardt.
//!
//! Once, on the reference image: the **pool**, its corners inside the picture's region,
//! `min_distance_px` apart and spread over grid cells, at most [`POOL_PER_POINT`] ×
//! `max_points`, each with its reference window (sampled once from the reference pyramid).
//! A point can only ever be tracked where the reference image shows it, so the pool holds
//! every point the tracker will use.
//!
//! Per image ([`PointTracker::track`]):
//! 1. **Prediction** Ĝ: the caller's, else a constant-velocity extrapolation of the last
//!    two estimates, Ĝ = G_k G_{k−1}⁻¹ G_k (the last estimate alone after a gap; the
//!    identity before the first, the reference being the first image).
//! 2. **The points of this view.** Every pool point that Ĝ puts inside the image (with a
//!    window's margin) is a candidate of the grid cell (`grid_cell_px`) it falls in. Each
//!    cell holding candidates gets an equal share of `max_points`, taken in pool order:
//!    the first of its candidates that track (below), trying at most twice its share.
//!    Which points are used is a function of the view alone, never of the path the camera
//!    took to it, so two trackers that reach the same view by different paths (the
//!    teaching tracker at the desired image, the run's at the end of the run) measure it on
//!    the same points: each point's own small bias (of interpolation, of the window model)
//!    is then the same in both, and cancels in the law's comparison of the two. Points
//!    leaving the view, hidden or failing are replaced by the next ones of their cell.
//! 3. **Anchored tracking.** Each point is tracked into the current pyramid from Ĝ p*
//!    under the affine window p + J d, J = ∂π(Ĝ p̃)/∂p at p* (`klt`): the reference patch
//!    warped by the prediction's local affine map, inverse compositional with a brightness
//!    offset. The result is measured against the reference every frame, so errors do not
//!    accumulate (frame-to-frame KLT drifts by 1–2 px over 100 frames of a 25° approach).
//!    The coarse levels are used only when the motion needs them: after an image whose
//!    prediction was off by less than a quarter window (median), full resolution alone;
//!    by less than three quarters, two levels; else (and with a caller's prediction, and
//!    again whenever fewer levels give no homography) all `levels`.
//! 4. **Forward–backward check.** The current window around the result is tracked back
//!    into the reference from Ĝ⁻¹ of the result; a point whose return lands more than
//!    `fb_threshold_px` (current-image pixels, through J) from p* fails this image, and so
//!    does one whose photometric residual (RMS about its mean) exceeds
//!    `max_residual_ratio` times its reference window's standard deviation.
//! 5. **Homography** over the tracked points with RANSAC (`ransac_threshold_px`, one fixed
//!    seed), then Levenberg–Marquardt on the inliers, each weighted by its corner's
//!    Shi–Tomasi score λ_min in the reference image: Lucas–Kanade's error variance goes
//!    as σ²/λ of the window's structure tensor, so the score is the weight of the
//!    maximum-likelihood fit along a point's least certain direction (an unweighted fit
//!    lets the weakest corners, which pass every check at a tenth of a pixel, set G).
//!    Last, a robust refit on the inliers within `REFIT_SIGMAS` σ̂ of that fit. The
//!    inliers must number `min_points` and their convex hull must span
//!    `min_area_fraction` of the image, else [`TrackError::TooFewPoints`].
//!
//!    Measured on the picture scenario's desired view (640 × 480, 2 % noise and 1 px blur
//!    on every image), the corners of the picture moved by one image's G scatter by
//!    0.107 px RMS with an unweighted fit, 0.035 px weighted, 0.029 px with the refit, and
//!    0.021 px with 15 px windows (11 px before).
//!
//! Deterministic: each grid cell is tracked on its own (the cells are shared among up to
//! [`parallel::MAX_THREADS`] threads, and the result does not depend on how many), RANSAC seeded
//! alike for every image.

mod corners;
mod klt;
mod shape;

use super::front_end::hull_area;
use super::front_end::Region;
use super::front_end::{FrontEnd, Measurement, Quality, TrackError};
use super::raster::Gray;
use crate::homography::{estimate_projective_weighted, EstimateOptions, RansacOptions};
use crate::na::{Matrix2, Matrix3, Point2};
use crate::parallel;
use klt::Patch;
use serde::{Deserialize, Serialize};
use shape::{local_jacobian, transfer};

/// Smallest Shi–Tomasi score of a corner, (grey levels / px)², whatever `quality_level`
/// says: below it a "corner" is sensor noise.
pub const MIN_CORNER_SCORE: f32 = 4.0;

/// Most points in the pool, as a multiple of `max_points`.
pub const POOL_PER_POINT: usize = 3;

/// The robust refit keeps the inliers within this many σ̂ of the fit ([`robust_refit`]).
const REFIT_SIGMAS: f64 = 3.0;

/// ... and never trims below this transfer error, px (noise-free synthetic data fits to
/// 1e-10 px, where a bound of a few σ̂ would drop good points at random).
const REFIT_FLOOR_PX: f64 = 1e-3;

/// The seed of every image's RANSAC: the same for all, so that the inliers of a view do not
/// depend on how many images came before it.
const RANSAC_SEED: u64 = 0x706f_696e_7473;

/// A Lucas–Kanade level stops when an update moves the point by less than this, px.
const STOP_PX: f64 = 0.01;

/// The backward track of the forward–backward check stops at this, px, after at most
/// [`BACK_ITERATIONS`] updates per level: it only has to tell a return within
/// `fb_threshold_px` from a failure.
const BACK_STOP_PX: f64 = 0.05;

/// Most Lucas–Kanade updates per level a configuration may ask for: a converging track
/// needs a few, so more only delays a frame that does not converge.
pub const MAX_ITERATIONS: usize = 1000;

/// Most points tracked in one image a configuration may ask for (the pool holds
/// [`POOL_PER_POINT`] times as many, each with its windows at every level).
pub const MAX_POINTS: usize = 20_000;

/// Most updates per level of the backward track.
const BACK_ITERATIONS: usize = 4;

/// Settings of the point tracker (`[features.points]`); the defaults suit 640×480 images
/// of a textured picture and need no tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointsConfig {
    /// Most points tracked in one image (default 200); the pool of the reference image
    /// holds up to [`POOL_PER_POINT`] times as many.
    pub max_points: usize,
    /// Smallest distance between two points, pixels (default 12).
    pub min_distance_px: f64,
    /// A corner's Shi–Tomasi score must reach this fraction of the reference image's best
    /// (default 0.02), and at least [`MIN_CORNER_SCORE`].
    pub quality_level: f64,
    /// Side of the Lucas–Kanade window, pixels, odd (default 15: under 2 % noise and 1 px
    /// blur its homography scatters by 0.021 px against 0.029 px with 11 px windows, for
    /// about 1.5 times the tracking time).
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
    /// Fewest inliers to report a homography (default 12). Not a key of
    /// `[features.points]`: a scenario gives it once, as `features.min_points`, for every
    /// front end.
    #[serde(skip)]
    pub min_points: usize,
    /// Smallest area of the inliers' convex hull, as a fraction of the image (default
    /// 0.05). Not a key of `[features.points]`: a scenario gives it as
    /// `features.min_area_fraction`.
    #[serde(skip)]
    pub min_area_fraction: f64,
    /// Side of the grid cells of the current image over which the tracked points are
    /// shared out, pixels (default 64).
    pub grid_cell_px: usize,
}

impl Default for PointsConfig {
    fn default() -> Self {
        Self {
            max_points: 200,
            min_distance_px: 12.0,
            quality_level: 0.02,
            window_px: 15,
            levels: 3,
            iterations: 10,
            fb_threshold_px: 0.5,
            max_residual_ratio: 0.8,
            ransac_threshold_px: 1.0,
            min_points: 12,
            min_area_fraction: 0.05,
            grid_cell_px: 64,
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
        if self.max_points < self.min_points || self.max_points > MAX_POINTS {
            return bad(
                "max_points",
                self.max_points.to_string(),
                "must be at least min_points and at most 20000 (MAX_POINTS)",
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
        if !(1..=MAX_ITERATIONS).contains(&self.iterations) {
            return bad(
                "iterations",
                self.iterations.to_string(),
                "must be 1 to 1000 (MAX_ITERATIONS)",
            );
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

/// A pool point predicted inside the current image: where its search starts.
struct Candidate {
    /// Index into the pool.
    index: usize,
    /// Ĝ p*, the predicted pixel.
    start: Point2<f64>,
    /// ∂π(Ĝ p̃)/∂p at p*, the window's predicted affine shape.
    j: Matrix2<f64>,
}

/// The outcome of tracking the points into one image.
struct Tracked {
    /// Index into the pool, and the current pixel.
    found: Vec<(usize, Point2<f64>)>,
    /// Median distance from the predicted to the tracked pixel, px (0 with none found).
    correction_px: f64,
}

/// A corner of the reference image the tracker may use.
#[derive(Debug, Clone)]
struct PoolPoint {
    /// Its reference window.
    patch: Patch,
    /// Its Shi–Tomasi score λ_min in the reference image: its weight in the fit.
    score: f64,
}

/// The point tracker (see the module doc).
#[derive(Debug, Clone)]
pub struct PointTracker {
    config: PointsConfig,
    reference: Vec<Gray>,
    region: Region,
    /// The reference image's corners, best first (spread over cells).
    pool: Vec<PoolPoint>,
    /// The last two estimates, newest first.
    history: Vec<Matrix3<f64>>,
    /// The last image's median correction of the prediction, px (`None` after a failure).
    last_correction_px: Option<f64>,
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
            pool: Vec::new(),
            history: Vec::new(),
            last_correction_px: None,
        };
        tracker.seed_pool()?;
        Ok(tracker)
    }

    /// The settings.
    pub fn config(&self) -> &PointsConfig {
        &self.config
    }

    /// The reference pixels p* of the pool's points, best first.
    pub fn reference_points(&self) -> Vec<Point2<f64>> {
        self.pool.iter().map(|p| p.patch.center()).collect()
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

    /// Detect the pool in the reference image (module doc, step 0): the corners inside the
    /// region, `min_distance_px` apart, spread over grid cells, at most
    /// [`POOL_PER_POINT`] × `max_points`.
    fn seed_pool(&mut self) -> Result<(), PointsError> {
        let img = &self.reference[0];
        let rect = [0, 0, img.width(), img.height()];
        let all = corners::detect(img, rect, MIN_CORNER_SCORE);
        let best = all.first().map_or(0.0, |c| c.score);
        let threshold = (self.config.quality_level as f32 * best).max(MIN_CORNER_SCORE);
        let strong: Vec<_> = all.into_iter().filter(|c| c.score >= threshold).collect();
        let spread = spread_over_cells(&strong, self.config.grid_cell_px as f64);
        let margin = self.region_margin();
        let picked = corners::select(
            &spread,
            &[],
            self.config.min_distance_px,
            POOL_PER_POINT * self.config.max_points,
            |p| self.region.contains(p, margin),
        );
        let radius = self.radius();
        let pool: Vec<PoolPoint> = picked
            .iter()
            .filter_map(|c| {
                let patch = Patch::new(&self.reference, c.p, radius)?;
                Some(PoolPoint {
                    patch,
                    score: c.score as f64,
                })
            })
            .collect();
        if pool.len() < self.config.min_points {
            return Err(TrackError::Reference {
                reason: format!(
                    "{} trackable corners inside the picture's region, need at least {} \
                     (features.min_points)",
                    pool.len(),
                    self.config.min_points
                ),
            }
            .into());
        }
        self.pool = pool;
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

    /// The pool points that `g` puts inside `img` with a window's margin, grouped by the
    /// grid cell of the image they fall in (cells in raster order, points in pool order).
    fn candidates(&self, img: &Gray, g: &Matrix3<f64>) -> Vec<Vec<Candidate>> {
        let cell = self.config.grid_cell_px;
        let (cols, rows) = (img.width().div_ceil(cell), img.height().div_ceil(cell));
        let mut cells: Vec<Vec<Candidate>> = (0..cols * rows).map(|_| Vec::new()).collect();
        let margin = self.radius() as f64 + 1.0;
        for (index, point) in self.pool.iter().enumerate() {
            let p_star = point.patch.center();
            let Some(start) = transfer(g, &p_star) else {
                continue;
            };
            let inside = img.contains(start.x - margin, start.y - margin)
                && img.contains(start.x + margin, start.y + margin);
            let Some(j) = inside.then(|| local_jacobian(g, &p_star)).flatten() else {
                continue;
            };
            let (cx, cy) = (start.x as usize / cell, start.y as usize / cell);
            cells[(cy * cols + cx).min(cols * rows - 1)].push(Candidate { index, start, j });
        }
        cells
    }

    /// Track the points of each cell into `pyramid` (module doc, steps 2–3), the cells
    /// shared among threads ([`parallel::map_on_threads`]; each cell is tracked alone, so the
    /// result does not depend on the number of threads).
    fn track_points(&self, pyramid: &[Gray], g: &Matrix3<f64>) -> Tracked {
        let cells = self.candidates(&pyramid[0], g);
        let occupied = cells.iter().filter(|c| !c.is_empty()).count().max(1);
        let share = self.config.max_points.div_ceil(occupied).max(1);
        let track = |cell: &Vec<Candidate>| self.track_cell(cell, pyramid, share);
        let per_cell = parallel::map_on_threads(parallel::threads(), &cells, track);
        let mut found = Vec::new();
        let mut corrections = Vec::new();
        for (index, p, correction) in per_cell.into_iter().flatten() {
            found.push((index, p));
            corrections.push(correction);
        }
        corrections.sort_by(f64::total_cmp);
        let correction_px = corrections
            .get(corrections.len() / 2)
            .copied()
            .unwrap_or(0.0);
        Tracked {
            found,
            correction_px,
        }
    }

    /// The candidates of one cell tracked in pool order until `share` of them are found,
    /// trying at most twice that many: (pool index, current pixel, distance from the
    /// prediction) of each found.
    fn track_cell(
        &self,
        cell: &[Candidate],
        pyramid: &[Gray],
        share: usize,
    ) -> Vec<(usize, Point2<f64>, f64)> {
        let mut kept = Vec::with_capacity(share);
        for c in cell.iter().take(2 * share) {
            if kept.len() == share {
                break;
            }
            if let Some(p) = self.track_one(&self.pool[c.index].patch, pyramid, c.start, &c.j) {
                kept.push((c.index, p, (p - c.start).norm()));
            }
        }
        kept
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

    /// The homography over the tracked points and its inlier mask (module doc, step 5).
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
            .map(|(i, _)| self.pool[*i].patch.center())
            .collect();
        let current: Vec<_> = found.iter().map(|(_, p)| *p).collect();
        let weights: Vec<f64> = found.iter().map(|(i, _)| self.pool[*i].score).collect();
        let opts = EstimateOptions {
            refine: true,
            max_iterations: 10,
            ransac: Some(RansacOptions {
                threshold_px: self.config.ransac_threshold_px,
                max_iterations: 500,
                confidence: 0.999,
                seed: RANSAC_SEED,
            }),
        };
        let est = estimate_projective_weighted(&reference, &current, &weights, &opts)
            .map_err(|_| too_few(0, 0.0))?;
        let (g, inliers) = robust_refit(est.g, est.inliers, (&reference, &current), &weights);
        let inl: Vec<_> = (0..found.len())
            .filter(|&k| inliers[k])
            .map(|k| current[k])
            .collect();
        let area = hull_area(&inl);
        if inl.len() < self.config.min_points || area < self.min_area_px() {
            return Err(too_few(inl.len(), area));
        }
        Ok((g, inliers))
    }

    fn min_area_px(&self) -> f64 {
        let img = &self.reference[0];
        self.config.min_area_fraction * (img.width() * img.height()) as f64
    }
}

/// G refitted on the inliers whose transfer error ‖π(G p*) − p‖ is within
/// [`REFIT_SIGMAS`] σ̂ of the fit, σ̂ = median ‖·‖ / √(2 ln 2) (the scale of a 2-D Gaussian
/// whose error norms have that median): RANSAC's threshold keeps points a pixel off, and
/// under image noise a few such points, tracked onto the wrong texture, would pull G by
/// hundredths of a pixel. Returns `g` and `inliers` as they were when too few points would
/// remain or the refit fails.
fn robust_refit(
    g: Matrix3<f64>,
    inliers: Vec<bool>,
    (reference, current): (&[Point2<f64>], &[Point2<f64>]),
    weights: &[f64],
) -> (Matrix3<f64>, Vec<bool>) {
    let errors: Vec<f64> = reference
        .iter()
        .zip(current)
        .map(|(r, c)| transfer(&g, r).map_or(f64::INFINITY, |q| (q - c).norm()))
        .collect();
    let mut kept: Vec<f64> = (0..errors.len())
        .filter(|&i| inliers[i])
        .map(|i| errors[i])
        .collect();
    if kept.len() < 4 {
        return (g, inliers);
    }
    kept.sort_by(f64::total_cmp);
    let sigma = kept[kept.len() / 2] / (2.0 * std::f64::consts::LN_2).sqrt();
    let bound = (REFIT_SIGMAS * sigma).max(REFIT_FLOOR_PX);
    let keep: Vec<bool> = (0..errors.len())
        .map(|i| inliers[i] && errors[i] <= bound)
        .collect();
    let pick = |v: &[Point2<f64>]| -> Vec<Point2<f64>> {
        (0..v.len()).filter(|&i| keep[i]).map(|i| v[i]).collect()
    };
    let w: Vec<f64> = (0..weights.len())
        .filter(|&i| keep[i])
        .map(|i| weights[i])
        .collect();
    if w.len() < 4 || w.len() == kept.len() {
        return (g, inliers);
    }
    let opts = EstimateOptions {
        refine: true,
        max_iterations: 10,
        ransac: None,
    };
    match estimate_projective_weighted(&pick(reference), &pick(current), &w, &opts) {
        Ok(refit) => (refit.g, keep),
        Err(_) => (g, inliers),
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
    fn boxed_clone(&self) -> Box<dyn FrontEnd> {
        Box::new(self.clone())
    }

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
        self.history.insert(0, g);
        self.history.truncate(2);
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
                reference.push(self.pool[*i].patch.center());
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
