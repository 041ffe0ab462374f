//! Direct (photometric) tracking of the picture target: the homography G (p ∝ G p*) that
//! best aligns the current image with the reference template, from the template's pixels
//! themselves, without corners or correspondences.
//!
//! Two methods share one tracker ([`DirectTracker`]) and one configuration
//! ([`DirectConfig`]):
//! - **ESM** (Benhimane & Malis, efficient second-order minimisation): Gauss–Newton steps
//!   with the mean of the template's and the warped current image's Jacobians;
//! - **inverse compositional** (Baker & Matthews): the template's Jacobian alone,
//!   precomputed, the baseline.
//!
//! Both minimise Σ ρ(α I(w(G, p*)) + β − T(p*)) over the selected template pixels p* that
//! fall inside the current image (see `solve` for the step), with G ∈ SL(3) updated as
//! G ← G K⁻¹ exp(Σ xᵢ Aᵢ) K ([`sl3`]), α, β the gain and bias, and ρ Tukey's or Huber's
//! loss on a MAD scale. Each image is tracked coarse to fine over a pyramid ending at full
//! resolution, starting from the caller's prediction or, failing one, from the previous G
//! extrapolated at constant velocity: G_pred = G_k G_{k−1}⁻¹ G_k.
//!
//! What depends on the template alone (pixels chosen for their gradient and spread over
//! the region, their grey levels, ∇T · ∂w/∂x) is computed once, in [`DirectTracker::new`].
//!
//! Through a believed lens ([`DirectTracker::through_lens`]) G relates ideal (undistorted)
//! pixels and a template pixel x\* warps to D(G · U(x\*)) ([`lens`]); the correspondences
//! handed out stay in the images' (distorted) pixels.
//!
//! A tracking result is refused ([`TrackError::Diverged`]) when too few template pixels
//! stay inside the image, when the photometric RMS is large against the template's
//! contrast, when too many pixels are weighted as outliers, when the gain leaves its range,
//! or when G is not finite, maps the region behind the camera or folds it.

pub mod lens;
pub mod sl3;
mod solve;
pub mod synthetic;
mod template;

use super::front_end::{hull_area, FrontEnd, Measurement, Quality, TrackError};
use super::raster::Gray;
use crate::camera::{Distortion, Intrinsics};
use crate::na::{Matrix3, Point2};
use lens::{Lens, Pinhole, PixelMap};
use serde::{Deserialize, Serialize};
use sl3::Normalisation;
use solve::{Estimate, LevelStats, Scratch};
use template::{LevelTemplate, Region};

/// Which minimisation a [`DirectTracker`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Efficient second-order minimisation (mean of the two images' Jacobians).
    Esm,
    /// Inverse compositional (the template's Jacobian, precomputed).
    InverseCompositional,
}

impl Method {
    /// The front end's name: "esm" or "inverse-compositional".
    pub fn name(self) -> &'static str {
        match self {
            Method::Esm => "esm",
            Method::InverseCompositional => "inverse-compositional",
        }
    }
}

/// The robust loss on the photometric residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Robust {
    /// Least squares: every pixel weighs 1.
    None,
    /// Huber, c = 1.345 σ: residuals beyond c weigh c/|r|.
    Huber,
    /// Tukey's biweight, c = 4.685 σ: weight (1 − (r/c)²)², 0 beyond c (occlusions drop out).
    #[default]
    Tukey,
}

/// Most iterations per pyramid level a configuration may ask for: a converging level
/// needs tens, so more only delays a frame that does not converge.
pub const MAX_ITERATIONS: usize = 1000;

/// Settings of the direct trackers (ESM and inverse compositional); the defaults need no
/// tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DirectConfig {
    /// Pyramid levels, coarsest first in the search, always ending at full resolution
    /// (1: full resolution only). Default 4.
    pub levels: usize,
    /// Most template pixels on the full-resolution level: those of highest score (see
    /// `selection_blur_px`), spread over a 16 × 16 grid of the region. Default 6000. More
    /// pixels lower the error under strong image noise, at a cost in time (`picture.toml`
    /// under 5 % noise and 1 px blur, twelve seeds: median 0.125 mm with 6000, 0.095 mm with
    /// 30000, which takes 1.6 times as long).
    pub max_pixels: usize,
    /// Most template pixels on each coarser level (chosen the same way): they only bring
    /// the estimate into the next level's basin. Default 1000.
    pub coarse_max_pixels: usize,
    /// Smallest template gradient, grey levels per pixel, for a pixel to be used (its
    /// score against this squared). Default 1.
    pub min_gradient: f64,
    /// Template pixels are ranked by ∇T · ∇(g_σ * T), their gradient's agreement with the
    /// gradient of the reference smoothed by a Gaussian of this σ (pixels of each level),
    /// so that image noise does not pass for texture (the residuals and Jacobians use the
    /// image itself; 0: rank by |∇T|²). Default 1.
    pub selection_blur_px: f64,
    /// Template pixels keep this far inside the region's edges, in pixels of their level
    /// (the picture's border against a changing background). Default 2.
    pub margin_px: f64,
    /// Most iterations per pyramid level. Default 30.
    pub max_iterations: usize,
    /// The full-resolution level stops when an increment moves the template's corners by
    /// less than this, pixels (the error left is a small fraction of the last increment:
    /// near the solution each step shrinks the error several times). Default 0.01.
    pub tolerance_px: f64,
    /// Coarser levels stop at this move, in their own pixels (they only bring the estimate
    /// into the next level's basin). Default 0.1.
    pub coarse_tolerance_px: f64,
    /// Robust loss. Default "tukey".
    pub robust: Robust,
    /// Floor of the robust scale σ, grey levels. Default 1. The scale otherwise follows
    /// each image's residuals, so an image less noisy than the others (a desired image
    /// averaged over captures) is weighted otherwise and measured with a bias of its own; a
    /// floor at the residual scale of the noisiest images (√2 × their noise σ) weighs them
    /// all alike.
    pub min_scale: f64,
    /// Estimate a gain and a bias (α I + β) with the warp. Default true.
    pub gain_bias: bool,
    /// Without a prediction from the caller, extrapolate the last two homographies at
    /// constant velocity (false: start from the last one). Default true.
    pub constant_velocity: bool,
    /// Diverged when the final weighted photometric RMS exceeds this fraction of the
    /// template's contrast (standard deviation of its grey levels). Default 0.7.
    pub max_rms_ratio: f64,
    /// Diverged when more than this fraction of the pixels inside the image are weighted
    /// as outliers. Default 0.6.
    pub max_outlier_fraction: f64,
    /// Diverged when fewer than this fraction of the template pixels lie inside the
    /// current image. Default 0.2.
    pub min_inside_fraction: f64,
    /// Diverged when the gain α leaves [min, max]. Default [0.2, 5].
    pub gain_range: [f64; 2],
    /// Template points per side of the grid handed out as correspondences (those inside
    /// the region). Default 10.
    pub grid_points: usize,
}

impl Default for DirectConfig {
    fn default() -> Self {
        Self {
            levels: 4,
            max_pixels: 6000,
            coarse_max_pixels: 1000,
            min_gradient: 1.0,
            selection_blur_px: 1.0,
            margin_px: 2.0,
            max_iterations: 30,
            tolerance_px: 0.01,
            coarse_tolerance_px: 0.1,
            robust: Robust::Tukey,
            min_scale: 1.0,
            gain_bias: true,
            constant_velocity: true,
            max_rms_ratio: 0.7,
            max_outlier_fraction: 0.6,
            min_inside_fraction: 0.2,
            gain_range: [0.2, 5.0],
            grid_points: 10,
        }
    }
}

/// Why a direct tracker could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DirectError {
    /// A setting is out of its range.
    #[error("direct tracker setting {key} = {value}: {rule}")]
    Config {
        /// The setting's key.
        key: &'static str,
        /// Its value.
        value: String,
        /// What it must satisfy.
        rule: &'static str,
    },
    /// The reference image or region cannot be tracked.
    #[error(transparent)]
    Reference(#[from] TrackError),
    /// The believed lens is unusable (invalid intrinsics, a non-finite distortion, a region
    /// vertex it cannot undistort).
    #[error("direct tracker lens: {0}")]
    Lens(String),
}

impl DirectConfig {
    /// Check every setting's range.
    pub fn validate(&self) -> Result<(), DirectError> {
        let bad = |key, value: String, rule| Err(DirectError::Config { key, value, rule });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let fraction = |v: f64| (0.0..=1.0).contains(&v);
        if !(1..=8).contains(&self.levels) {
            return bad("levels", self.levels.to_string(), "must lie in 1..=8");
        }
        for (key, v) in [
            ("max_pixels", self.max_pixels),
            ("coarse_max_pixels", self.coarse_max_pixels),
        ] {
            if v < template::MIN_LEVEL_PIXELS {
                return bad(key, v.to_string(), "must be at least 64");
            }
        }
        if !(self.min_gradient.is_finite() && self.min_gradient >= 0.0) {
            return bad("min_gradient", self.min_gradient.to_string(), "must be ≥ 0");
        }
        if !(self.selection_blur_px.is_finite() && (0.0..=10.0).contains(&self.selection_blur_px)) {
            return bad(
                "selection_blur_px",
                self.selection_blur_px.to_string(),
                "must lie in [0, 10]",
            );
        }
        if !(self.margin_px.is_finite() && self.margin_px >= 0.0) {
            return bad("margin_px", self.margin_px.to_string(), "must be ≥ 0");
        }
        if !(1..=MAX_ITERATIONS).contains(&self.max_iterations) {
            return bad(
                "max_iterations",
                self.max_iterations.to_string(),
                "must be 1 to 1000 (MAX_ITERATIONS)",
            );
        }
        for (key, v) in [
            ("tolerance_px", self.tolerance_px),
            ("coarse_tolerance_px", self.coarse_tolerance_px),
            ("min_scale", self.min_scale),
            ("max_rms_ratio", self.max_rms_ratio),
        ] {
            if !positive(v) {
                return bad(key, v.to_string(), "must be positive");
            }
        }
        for (key, v) in [
            ("max_outlier_fraction", self.max_outlier_fraction),
            ("min_inside_fraction", self.min_inside_fraction),
        ] {
            if !fraction(v) {
                return bad(key, v.to_string(), "must lie in [0, 1]");
            }
        }
        let [lo, hi] = self.gain_range;
        if !(positive(lo) && positive(hi) && lo <= 1.0 && hi >= 1.0) {
            return bad(
                "gain_range",
                format!("{:?}", self.gain_range),
                "need 0 < min ≤ 1 ≤ max",
            );
        }
        if !(2..=100).contains(&self.grid_points) {
            return bad(
                "grid_points",
                self.grid_points.to_string(),
                "must lie in 2..=100",
            );
        }
        Ok(())
    }
}

/// The ESM or inverse-compositional tracker of one reference template.
#[derive(Debug, Clone)]
pub struct DirectTracker {
    method: Method,
    config: DirectConfig,
    width: usize,
    height: usize,
    /// The believed lens (`None`: a pinhole, image pixels are ideal pixels).
    lens: Option<Lens>,
    norm: Normalisation,
    /// The region's vertices as ideal pixels U(x\*) (the region itself without a lens).
    region_ideal: Vec<Point2<f64>>,
    levels: Vec<LevelTemplate>,
    /// Template points handed out as correspondences: (x\* in the reference image, U(x\*)).
    grid: Vec<(Point2<f64>, Point2<f64>)>,
    /// The last accepted estimate and the G before it (constant-velocity prediction).
    last: Estimate,
    before: Option<Matrix3<f64>>,
    scratch: Scratch,
}

impl DirectTracker {
    /// A tracker of the template `reference` inside `region` (a polygon of reference
    /// pixels, the part of F* the picture covers, in order; empty: the whole image).
    /// G starts at the identity (the current image is F*) unless [`Self::set_homography`]
    /// says otherwise.
    pub fn new(
        method: Method,
        reference: &Gray,
        region: &[Point2<f64>],
        config: DirectConfig,
    ) -> Result<Self, DirectError> {
        Self::build(method, reference, region, config, None)
    }

    /// [`Self::new`] for images seen through a believed lens (intrinsics A, distortion):
    /// G then relates ideal pixels and a template pixel x\* warps to D(G · U(x\*))
    /// ([`lens`]). A zero distortion is the pinhole of [`Self::new`].
    pub fn through_lens(
        method: Method,
        reference: &Gray,
        region: &[Point2<f64>],
        config: DirectConfig,
        intrinsics: Intrinsics,
        distortion: Distortion,
    ) -> Result<Self, DirectError> {
        if let Err(e) = intrinsics.validate() {
            return Err(DirectError::Lens(e.to_string()));
        }
        if !distortion.is_finite() {
            return Err(DirectError::Lens(format!(
                "the distortion {:?} is not finite",
                <[f64; 4]>::from(distortion)
            )));
        }
        let lens = (!distortion.is_zero()).then_some(Lens {
            intrinsics,
            distortion,
        });
        Self::build(method, reference, region, config, lens)
    }

    fn build(
        method: Method,
        reference: &Gray,
        region: &[Point2<f64>],
        config: DirectConfig,
        lens: Option<Lens>,
    ) -> Result<Self, DirectError> {
        config.validate()?;
        let (width, height) = (reference.width(), reference.height());
        let region = region_polygon(region, width, height)?;
        let backward = |p: &Point2<f64>| match &lens {
            Some(l) => l.backward(p),
            None => Some(*p),
        };
        let region_ideal: Vec<Point2<f64>> = region.vertices.iter().filter_map(backward).collect();
        if region_ideal.len() < region.vertices.len() {
            return Err(DirectError::Lens(format!(
                "a vertex of the region {:?} cannot be undistorted",
                region.vertices
            )));
        }
        let (lo, hi) = Region {
            vertices: region_ideal.clone(),
        }
        .bounds();
        let norm = Normalisation {
            centre: Point2::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y)),
            half_size: 0.5 * (hi.x - lo.x).max(hi.y - lo.y),
        };
        let levels = match &lens {
            Some(l) => template::build_levels(reference, &region, &norm, &config, l)?,
            None => template::build_levels(reference, &region, &norm, &config, &Pinhole)?,
        };
        let grid = grid_points(&region, config.grid_points)
            .into_iter()
            .filter_map(|p| backward(&p).map(|q| (p, q)))
            .collect();
        Ok(Self {
            method,
            config,
            width,
            height,
            lens,
            norm,
            region_ideal,
            levels,
            grid,
            last: Estimate {
                g: Matrix3::identity(),
                gain: 1.0,
                bias: 0.0,
            },
            before: None,
            scratch: Scratch::default(),
        })
    }

    /// Start the next image from `g` (reference → current pixels), forgetting the motion
    /// so far; `Err` when `g` is not finite or singular.
    pub fn set_homography(&mut self, g: &Matrix3<f64>) -> Result<(), TrackError> {
        self.last.g = sl3::to_sl3(g).ok_or_else(|| TrackError::Diverged {
            reason: format!("the homography given is not finite or singular: {g}"),
        })?;
        self.before = None;
        Ok(())
    }

    /// The last accepted G (det G = 1).
    pub fn homography(&self) -> &Matrix3<f64> {
        &self.last.g
    }

    /// Template pixels on each pyramid level, finest first.
    pub fn template_pixels(&self) -> Vec<usize> {
        self.levels.iter().map(LevelTemplate::len).collect()
    }

    /// The starting estimate of the next image.
    fn predict(&self, prediction: Option<&Matrix3<f64>>) -> Result<Estimate, TrackError> {
        let g = match (prediction, self.before) {
            (Some(p), _) => *p,
            (None, Some(b)) if self.config.constant_velocity => {
                let g = self.last.g;
                b.try_inverse().map_or(g, |bi| g * bi * g)
            }
            _ => self.last.g,
        };
        let g = sl3::to_sl3(&g).ok_or_else(|| TrackError::Diverged {
            reason: format!("the predicted homography is not finite or singular: {g}"),
        })?;
        Ok(Estimate { g, ..self.last })
    }

    /// Coarse to fine over the current image's pyramid; the statistics of the finest level
    /// and the iterations of all.
    fn align(
        &mut self,
        image: &Gray,
        est: &mut Estimate,
    ) -> Result<(LevelStats, usize), TrackError> {
        match self.lens {
            Some(lens) => self.align_through(image, est, &lens),
            None => self.align_through(image, est, &Pinhole),
        }
    }

    /// [`Self::align`] with the pixel map `map` (the lens, or the identity).
    fn align_through<M: PixelMap>(
        &mut self,
        image: &Gray,
        est: &mut Estimate,
        map: &M,
    ) -> Result<(LevelStats, usize), TrackError> {
        let coarse = image.halvings(self.levels.len() - 1);
        let mut iterations = 0;
        let mut last = LevelStats::default();
        for tpl in self.levels.iter().rev() {
            let img = match tpl.level {
                0 => image,
                l => match coarse.get(l - 1) {
                    Some(img) => img,
                    None => continue,
                },
            };
            let tol = if tpl.level == 0 {
                self.config.tolerance_px
            } else {
                self.config.coarse_tolerance_px
            };
            let level = solve::Level {
                method: self.method,
                tpl,
                image: img,
                map,
                norm: &self.norm,
                config: &self.config,
                tolerance_px: tol,
            };
            last = solve::track_level(&level, est, &mut self.scratch);
            iterations += last.iterations;
            self.check_level(tpl, &last, est)?;
        }
        Ok((last, iterations))
    }

    /// The divergence tests of one level's result.
    fn check_level(
        &self,
        tpl: &LevelTemplate,
        s: &LevelStats,
        est: &Estimate,
    ) -> Result<(), TrackError> {
        let c = &self.config;
        let diverged = |reason: String| Err(TrackError::Diverged { reason });
        let need = ((c.min_inside_fraction * tpl.len() as f64).ceil() as usize)
            .max(template::MIN_LEVEL_PIXELS);
        if s.inside < need {
            return diverged(format!(
                "{} of {} template pixels lie inside the image on pyramid level {}, need {need} \
                 (min_inside_fraction = {})",
                s.inside,
                tpl.len(),
                tpl.level,
                c.min_inside_fraction
            ));
        }
        if s.singular {
            return diverged(format!(
                "the normal equations are singular on pyramid level {} (no texture in some direction)",
                tpl.level
            ));
        }
        self.check_homography(&est.g)?;
        let [lo, hi] = c.gain_range;
        if !(est.gain >= lo && est.gain <= hi && est.bias.is_finite()) {
            return diverged(format!(
                "gain {:.3} outside gain_range [{lo}, {hi}] (bias {:.1})",
                est.gain, est.bias
            ));
        }
        let ratio = s.rms / tpl.t_std.max(1e-9);
        if !(ratio <= c.max_rms_ratio) {
            return diverged(format!(
                "photometric RMS {:.2} grey levels is {ratio:.2} × the template's contrast {:.2} \
                 on pyramid level {}, bound max_rms_ratio = {}",
                s.rms, tpl.t_std, tpl.level, c.max_rms_ratio
            ));
        }
        let outliers = 1.0 - s.inliers as f64 / s.inside as f64;
        if outliers > c.max_outlier_fraction {
            return diverged(format!(
                "{:.0} % of the template pixels are outliers on pyramid level {}, bound \
                 max_outlier_fraction = {}",
                100.0 * outliers,
                tpl.level,
                c.max_outlier_fraction
            ));
        }
        Ok(())
    }

    /// G must be finite, map the (ideal) region in front of the camera, keep its
    /// orientation and change its area by less than 100× either way.
    fn check_homography(&self, g: &Matrix3<f64>) -> Result<(), TrackError> {
        let diverged = |reason: String| Err(TrackError::Diverged { reason });
        if !g.iter().all(|v| v.is_finite()) {
            return diverged(format!("the homography is not finite: {g}"));
        }
        let mapped: Option<Vec<Point2<f64>>> =
            self.region_ideal.iter().map(|p| sl3::apply(g, p)).collect();
        let Some(mapped) = mapped else {
            return diverged(
                "the homography maps a corner of the region to or behind the line at infinity"
                    .into(),
            );
        };
        let before = template::polygon_area(&self.region_ideal);
        let ratio = template::polygon_area(&mapped) / before;
        if !(ratio > 0.01 && ratio < 100.0) {
            return diverged(format!(
                "the homography changes the region's signed area by {ratio:.3}×, bounds (0.01, 100)"
            ));
        }
        Ok(())
    }

    /// The measurement of an accepted estimate: the grid's template points x\* and their
    /// warps w(x\*) inside the image, and G (ideal pixels).
    fn measurement(&self, est: &Estimate, stats: &LevelStats, iterations: usize) -> Measurement {
        let mut reference = Vec::with_capacity(self.grid.len());
        let mut current = Vec::with_capacity(self.grid.len());
        let (w, h) = (self.width as f64 - 1.0, self.height as f64 - 1.0);
        for (p, ideal) in &self.grid {
            let q = sl3::apply(&est.g, ideal).and_then(|q| match &self.lens {
                Some(l) => l.forward([q.x, q.y]).map(|(x, _)| Point2::new(x[0], x[1])),
                None => Some(q),
            });
            if let Some(q) = q {
                if q.x >= 0.0 && q.y >= 0.0 && q.x <= w && q.y <= h {
                    reference.push(*p);
                    current.push(q);
                }
            }
        }
        let quality = Quality {
            points: stats.inside,
            inliers: stats.inliers,
            area_px: hull_area(&current),
            iterations,
            photometric_rms: Some(stats.rms),
            outlier_fraction: Some(1.0 - stats.inliers as f64 / stats.inside.max(1) as f64),
        };
        Measurement {
            reference,
            current,
            homography: Some(est.g),
            quality,
        }
    }
}

impl FrontEnd for DirectTracker {
    fn boxed_clone(&self) -> Box<dyn FrontEnd> {
        Box::new(self.clone())
    }

    fn name(&self) -> &'static str {
        self.method.name()
    }

    fn track(
        &mut self,
        image: &Gray,
        prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError> {
        if (image.width(), image.height()) != (self.width, self.height) {
            return Err(TrackError::ImageSize {
                got_w: image.width(),
                got_h: image.height(),
                want_w: self.width,
                want_h: self.height,
            });
        }
        let mut est = self.predict(prediction)?;
        let result = self.align(image, &mut est);
        let (stats, iterations) = match result {
            Ok(r) => r,
            Err(e) => {
                self.before = None;
                return Err(e);
            }
        };
        self.before = Some(self.last.g);
        self.last = est;
        Ok(self.measurement(&est, &stats, iterations))
    }
}

/// The region polygon, or the whole image when `vertices` is empty; a typed error for a
/// polygon with fewer than 3 vertices, a non-finite vertex or no area.
fn region_polygon(
    vertices: &[Point2<f64>],
    width: usize,
    height: usize,
) -> Result<Region, TrackError> {
    let reference = |reason: String| TrackError::Reference { reason };
    if width < 16 || height < 16 {
        return Err(reference(format!(
            "the image is {width}×{height} px, need at least 16×16"
        )));
    }
    let vertices = if vertices.is_empty() {
        let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(w, 0.0),
            Point2::new(w, h),
            Point2::new(0.0, h),
        ]
    } else {
        vertices.to_vec()
    };
    if vertices.len() < 3
        || vertices
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(reference(format!(
            "the region needs at least 3 finite vertices, got {:?}",
            vertices
        )));
    }
    let region = Region { vertices };
    if region.area() < 64.0 {
        return Err(reference(format!(
            "the region covers {:.1} px², need at least 64",
            region.area()
        )));
    }
    Ok(region)
}

/// `n × n` points spread over the region's bounding box, those inside the region.
fn grid_points(region: &Region, n: usize) -> Vec<Point2<f64>> {
    let (lo, hi) = region.bounds();
    let mut out = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let t = |k: usize| (k as f64 + 0.5) / n as f64;
            let p = Point2::new(lo.x + t(i) * (hi.x - lo.x), lo.y + t(j) * (hi.y - lo.y));
            if region.contains(&p, 0.0) {
                out.push(p);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests;
