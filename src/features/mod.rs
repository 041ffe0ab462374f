//! Dot detection, sub-pixel centroids, identity and ROI tracking; the interface of the
//! natural-feature front ends ([`front_end`]) and the grey-image operations they share
//! ([`raster`]).
//!
//! Pipeline of [`FeatureDetector::detect`] on a full image:
//! 1. grey (luma) image and its histogram; threshold by Otsu (or a fixed level): dark pixels
//!    are foreground;
//! 2. 8-connected components (`imageproc::region_labelling`);
//! 3. per component: area, box, second moments → roundness (minor/major axis of the moment
//!    ellipse), and whether it touches the image border;
//! 4. per candidate: the local plane level (median of a ring around it) and the
//!    intensity-weighted centroid with weight = max(plane − luma, 0) over the component
//!    dilated by 2 px, so that anti-aliased edge pixels count by the fraction the dot covers
//!    (the renderer writes linear values, so that fraction is exact up to 8-bit rounding);
//! 5. identity from the dot colour (the mean colour of the blob's core); colours shared by
//!    several dots (the black dots of the 3×3 grid) are resolved geometrically with the
//!    homography fitted to the uniquely coloured dots;
//! 6. perspective bias correction (on by default): the centroid of the image of a disc is the
//!    centre of the imaged ellipse, not the image of the disc centre. With the plane-to-image
//!    homography fitted to the centroids, the bias is computed in closed form from the conic
//!    ([`persp::disc_centroid_bias`]) and subtracted (fixed-point iterations until no centre
//!    moves by 1e-6 px), so that [`Features::pixels`] estimates `A m` of each dot centre, as
//!    the homography wants. Through a lens ([`FeatureDetector::set_lens`]) the image of a
//!    disc is not a conic: the homography is fitted to the undistorted estimates and the
//!    bias is that of the disc's boundary mapped through it and the lens
//!    ([`persp::distorted_disc_centroid_bias`]), so the pixels estimate A distort(m).
//!
//! Anything that could give a wrong assignment is an error instead ([`FeatureError`]).
//! Dot sizes: a component is a dot candidate when its area lies between the areas of the
//! smallest and the largest dot the detector accepts ([`FeatureDetector::dot_radius_range_px`],
//! derived from the image size and the target in [`size`]); dark spots smaller than that are
//! reported as [`FeatureError::TooSmall`].
//!
//! ROI mode: after a success, the next frame first looks only in windows around the previous
//! dots (same threshold), and falls back to the full image when any window fails. The windows
//! are public ([`FeatureDetector::tracked_windows`]) so that a renderer can draw only them.

mod blob;
pub mod direct;
pub mod dots;
pub mod front_end;
pub mod persp;
pub mod points;
pub mod raster;
pub mod size;

use crate::na::{Matrix3, Point2};
use crate::pattern::Target;
use blob::{luma_u8, measure, BlobStats, Measured};
use image::{GrayImage, Luma, RgbaImage};
use imageproc::region_labelling::{connected_components, Connectivity};
use serde::{Deserialize, Serialize};
pub use size::{expected_dot_radius_px, MIN_DOT_RADIUS_PX};

/// How the dark/light threshold is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Threshold {
    /// Otsu's level on the grey histogram of the whole image.
    #[default]
    Otsu,
    /// Luma strictly below this level is foreground.
    Fixed(u8),
}

/// Settings of the detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Threshold rule.
    pub threshold: Threshold,
    /// Smallest dot radius in pixels the detector accepts; smaller dark spots are reported as
    /// too small ([`FeatureError::TooSmall`]).
    pub min_dot_radius_px: f64,
    /// Largest dot radius in pixels; `None` (default): the largest a dot can have with the
    /// whole layout in view ([`size::max_dot_radius_px`]). The blob-area limits follow from
    /// the two radii ([`size::area_limits_px`]).
    pub max_dot_radius_px: Option<f64>,
    /// Smallest minor/major axis ratio of a dot (a disc seen at tilt θ gives ≈ cos θ).
    pub min_roundness: f64,
    /// Margin added around the previous dot box in ROI mode, pixels.
    pub roi_margin_px: u32,
    /// Track dots in windows around the previous frame's dots.
    pub use_roi: bool,
    /// A component closer than this to the image border counts as partly visible.
    pub border_margin_px: u32,
    /// Largest RGB distance of a blob's core colour to its dot colour.
    pub max_color_distance: f64,
    /// Subtract the perspective bias of disc centroids (see the module doc).
    pub correct_perspective_bias: bool,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            threshold: Threshold::Otsu,
            min_dot_radius_px: MIN_DOT_RADIUS_PX,
            max_dot_radius_px: None,
            min_roundness: 0.5,
            roi_margin_px: 12,
            use_roi: true,
            border_margin_px: 1,
            max_color_distance: 30.0,
            correct_perspective_bias: true,
        }
    }
}

impl FeatureConfig {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), FeatureError> {
        let max_ok = self
            .max_dot_radius_px
            .is_none_or(|m| m.is_finite() && m >= self.min_dot_radius_px);
        if !(self.min_dot_radius_px.is_finite() && self.min_dot_radius_px >= 1.0 && max_ok) {
            return Err(FeatureError::InvalidConfig(format!(
                "need 1 <= min_dot_radius_px ({}) <= max_dot_radius_px ({:?})",
                self.min_dot_radius_px, self.max_dot_radius_px
            )));
        }
        if !(0.0..=1.0).contains(&self.min_roundness) {
            return Err(FeatureError::InvalidConfig(format!(
                "min_roundness = {} must lie in [0, 1]",
                self.min_roundness
            )));
        }
        if !(self.max_color_distance.is_finite() && self.max_color_distance > 0.0) {
            return Err(FeatureError::InvalidConfig(format!(
                "max_color_distance = {} must be positive",
                self.max_color_distance
            )));
        }
        Ok(())
    }
}

/// Why no features were returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// These dots were not found at all.
    #[error("dots {ids:?} lost (not in the image)")]
    Lost {
        /// Missing dot ids.
        ids: Vec<usize>,
    },
    /// These dots were not found though the others were, and the image motion of the
    /// others since the last image that showed every dot puts them well inside the
    /// picture: something stands in front of them, rather than the target leaving the view.
    #[error(
        "dots {ids:?} not found where the other dots put them, well inside the image: \
         something stands in front of them"
    )]
    Hidden {
        /// Missing dot ids.
        ids: Vec<usize>,
    },
    /// This dot touches the image border: its centroid would be wrong.
    #[error("dot {id} is only partly visible (touches the image border)")]
    PartlyVisible {
        /// The dot's id.
        id: usize,
    },
    /// Missing dots and a non-round or oversized dark blob: dots merged in the image.
    #[error("dots {ids:?} appear merged into one blob of {area_px:.0} px")]
    Merged {
        /// Ids missing, presumably inside the merged blob.
        ids: Vec<usize>,
        /// Area of the merged blob, pixels.
        area_px: f64,
    },
    /// The identity of some dots cannot be decided.
    #[error("ambiguous identity of dots {ids:?}: {reason}")]
    Ambiguous {
        /// The dots concerned.
        ids: Vec<usize>,
        /// Why.
        reason: String,
    },
    /// Dark spots where dots should be, but smaller than a detectable dot.
    #[error(
        "dots {ids:?} too small to detect: the largest dark spot covers {area_px} px, a dot \
         needs {min_area_px} px (a radius of at least {min_radius_px} px; move the camera \
         closer, raise the focal length or the dot radius)"
    )]
    TooSmall {
        /// Ids missing.
        ids: Vec<usize>,
        /// Thresholded area of the largest small spot, pixels.
        area_px: u32,
        /// Smallest area accepted as a dot, pixels.
        min_area_px: u32,
        /// Smallest radius accepted, pixels.
        min_radius_px: f64,
    },
    /// The image is empty.
    #[error("empty image")]
    EmptyImage,
    /// A configuration value is out of range.
    #[error("invalid feature configuration: {0}")]
    InvalidConfig(String),
    /// The dots found are degenerate (e.g. collinear), no plane homography.
    #[error("degenerate dot layout: {0}")]
    Degenerate(String),
}

/// Dots found in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// Pixel of each dot centre, by dot id (perspective bias removed when configured).
    pub pixels: Vec<Point2<f64>>,
    /// Covered area of each dot, pixels.
    pub areas: Vec<f64>,
    /// Intensity-weighted centroids before the bias correction, by dot id.
    pub raw_centroids: Vec<Point2<f64>>,
    /// True when the ROI tracker found them (no full-image pass).
    pub used_roi: bool,
    /// Threshold used (luma).
    pub threshold: u8,
}

/// The dot model the detector matches against.
#[derive(Debug, Clone, PartialEq)]
struct Model {
    centers: Vec<Point2<f64>>,
    radius: Vec<f64>,
    /// Distinct colours and the ids wearing them.
    classes: Vec<([u8; 3], Vec<usize>)>,
    class_of: Vec<usize>,
    /// Luma of the lightest dot colour.
    max_dot_luma: f64,
}

impl Model {
    fn of(t: &Target) -> Self {
        let dots = t.dots();
        let mut classes: Vec<([u8; 3], Vec<usize>)> = Vec::new();
        let mut class_of = Vec::with_capacity(dots.len());
        for d in &dots {
            match classes.iter().position(|(c, _)| *c == d.color) {
                Some(k) => {
                    classes[k].1.push(d.id);
                    class_of.push(k);
                }
                None => {
                    classes.push((d.color, vec![d.id]));
                    class_of.push(classes.len() - 1);
                }
            }
        }
        Self {
            centers: dots.iter().map(|d| d.center_target).collect(),
            radius: dots.iter().map(|d| d.radius).collect(),
            classes,
            class_of,
            max_dot_luma: dots
                .iter()
                .map(|d| {
                    0.299 * d.color[0] as f64
                        + 0.587 * d.color[1] as f64
                        + 0.114 * d.color[2] as f64
                })
                .fold(0.0, f64::max),
        }
    }

    fn n(&self) -> usize {
        self.centers.len()
    }

    /// Colour class of a core colour: nearest dot colour within `max_d`, and clearly nearer
    /// than the second nearest.
    fn classify(&self, rgb: &[f64; 3], max_d: f64) -> Option<usize> {
        let mut d: Vec<(f64, usize)> = self
            .classes
            .iter()
            .enumerate()
            .map(|(k, (c, _))| {
                let e: f64 = (0..3).map(|i| (rgb[i] - c[i] as f64).powi(2)).sum();
                (e.sqrt(), k)
            })
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        let best = d.first()?;
        let second = d.get(1).map(|s| s.0).unwrap_or(f64::INFINITY);
        (best.0 <= max_d && best.0 < 0.5 * second).then_some(best.1)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Dot,
    Partial,
    Irregular,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    stats: BlobStats,
    m: Measured,
    class: Option<usize>,
    kind: Kind,
}

/// Tracking state for the ROI mode.
#[derive(Debug, Clone)]
struct Track {
    model: Model,
    boxes: Vec<[u32; 4]>,
    threshold: u8,
    width: u32,
    height: u32,
}

/// The dots' boxes, by id, in the last image (of this size) that showed them all.
#[derive(Debug, Clone, Default)]
struct LastSeen {
    boxes: Vec<[u32; 4]>,
    width: u32,
    height: u32,
}

/// Detects the target's dots; keeps buffers and the ROI tracking state between frames.
#[derive(Debug, Clone, Default)]
pub struct FeatureDetector {
    config: FeatureConfig,
    /// The camera's A and lens when its pictures are distorted (bias correction through it).
    lens: Option<(crate::camera::Intrinsics, crate::camera::Distortion)>,
    grey: Vec<u8>,
    track: Option<Track>,
    /// Where each dot was in the last image that showed them all (kept across failures,
    /// unlike `track`): tells dots hidden inside the picture from dots that left it.
    last_seen: Option<LastSeen>,
    model_cache: Option<(Target, Model)>,
}

fn otsu(hist: &[u64; 256]) -> u8 {
    let total: u64 = hist.iter().sum();
    let sum: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut wb, mut sb) = (0.0f64, 0.0f64);
    let (mut best, mut best_t) = (-1.0, 128u8);
    for (t, &count) in hist.iter().enumerate().take(255) {
        wb += count as f64;
        if wb == 0.0 {
            continue;
        }
        let wf = total as f64 - wb;
        if wf == 0.0 {
            break;
        }
        sb += t as f64 * count as f64;
        let mb = sb / wb;
        let mf = (sum - sb) / wf;
        let between = wb * wf * (mb - mf) * (mb - mf);
        if between > best {
            best = between;
            // Foreground is luma < threshold: everything up to t is dark.
            best_t = (t + 1) as u8;
        }
    }
    best_t
}

impl FeatureDetector {
    /// A detector with the given settings.
    pub fn new(config: FeatureConfig) -> Result<Self, FeatureError> {
        config.validate()?;
        Ok(Self {
            config,
            ..Self::default()
        })
    }

    /// Pictures come through a lens with distortion `lens` on the camera `intr`: the
    /// perspective bias correction then follows the lens (the pixels estimate
    /// A distort(m) of each dot centre). A zero lens is the pinhole (the default).
    pub fn set_lens(&mut self, intr: crate::camera::Intrinsics, lens: crate::camera::Distortion) {
        self.lens = (!lens.is_zero()).then_some((intr, lens));
    }

    /// The settings.
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// Forget the ROI tracking state (the next frame is searched in full) and where the
    /// dots were last seen.
    pub fn reset(&mut self) {
        self.track = None;
        self.last_seen = None;
    }

    /// Keep the tracked boxes as where the dots were last seen (buffers reused).
    fn remember_seen(&mut self) {
        if let Some(t) = &self.track {
            let seen = self.last_seen.get_or_insert_with(LastSeen::default);
            seen.boxes.clone_from(&t.boxes);
            (seen.width, seen.height) = (t.width, t.height);
        }
    }

    /// Whether the dots of `ids`, carried from where they were last seen by the image
    /// motion of the dots found now (`by_id`), lie in the `w` × `h` image at least one and
    /// a half of their box's size from its border. False when no dot is found now or none
    /// was seen before in an image of this size.
    fn predicted_inside(
        &self,
        by_id: &[Option<Candidate>],
        ids: &[usize],
        (w, h): (u32, u32),
    ) -> bool {
        let Some(seen) = self
            .last_seen
            .as_ref()
            .filter(|s| (s.width, s.height) == (w, h))
        else {
            return false;
        };
        let centre =
            |b: &[u32; 4]| Point2::new(b[0] as f64 + b[2] as f64, b[1] as f64 + b[3] as f64) / 2.0;
        let pairs: Vec<(Point2<f64>, Point2<f64>)> = by_id
            .iter()
            .zip(&seen.boxes)
            .filter_map(|(c, b)| {
                c.map(|c| (centre(b), Point2::new(c.m.centroid[0], c.m.centroid[1])))
            })
            .collect();
        let Some(motion) = image_motion(&pairs) else {
            return false;
        };
        ids.iter().all(|&id| {
            seen.boxes.get(id).is_some_and(|b| {
                let p = motion.apply(&centre(b));
                let (mx, my) = (
                    1.5 * (b[2] - b[0] + 1) as f64,
                    1.5 * (b[3] - b[1] + 1) as f64,
                );
                p.x >= mx && p.y >= my && p.x + mx < w as f64 && p.y + my < h as f64
            })
        })
    }

    fn model(&mut self, target: &Target) -> Model {
        if let Some((t, m)) = &self.model_cache {
            if t.size_m == target.size_m
                && t.dot_radius_m == target.dot_radius_m
                && t.pattern == target.pattern
            {
                return m.clone();
            }
        }
        let m = Model::of(target);
        self.model_cache = Some((target.clone(), m.clone()));
        m
    }

    /// Find the target's dots in `image`: by id, sub-pixel, or a typed error. Tries the
    /// tracked windows first ([`FeatureDetector::detect_tracked`]), then the whole image.
    pub fn detect(&mut self, image: &RgbaImage, target: &Target) -> Result<Features, FeatureError> {
        if let Some(f) = self.detect_tracked(image, target) {
            return Ok(f);
        }
        self.detect_full(image, target)
    }

    /// The dot radius range in pixels the detector accepts for `target` in a `width` ×
    /// `height` image: (`min_dot_radius_px`, `max_dot_radius_px` or the largest a dot can
    /// have with the whole layout in view, [`size::max_dot_radius_px`]).
    pub fn dot_radius_range_px(&self, target: &Target, width: u32, height: u32) -> (f64, f64) {
        let min = self.config.min_dot_radius_px;
        let max = self
            .config
            .max_dot_radius_px
            .unwrap_or_else(|| size::max_dot_radius_px(target, width, height));
        (min, max.max(min))
    }

    fn area_limits(&self, target: &Target, width: u32, height: u32) -> (u32, u32) {
        let (lo, hi) = self.dot_radius_range_px(target, width, height);
        size::area_limits_px(lo, hi)
    }

    /// The track to follow in a `width` × `height` image of `target`, if any.
    fn track_for(&self, target: &Target, width: u32, height: u32) -> Option<&Track> {
        let tr = self.track.as_ref().filter(|_| self.config.use_roi)?;
        (tr.width == width && tr.height == height && tr.model == Model::of(target)).then_some(tr)
    }

    /// The windows (inclusive pixel corners `[x0, y0, x1, y1]`) that
    /// [`FeatureDetector::detect_tracked`] reads in the next `width` × `height` image of
    /// `target`, with the ring around each blob it measures the background on; `None` when
    /// it would not try (no track, or a window would leave the image). A caller that only
    /// has these pixels of a frame can run `detect_tracked` on it, and needs the whole frame
    /// only when that fails.
    pub fn tracked_windows(
        &self,
        target: &Target,
        width: u32,
        height: u32,
    ) -> Option<Vec<[u32; 4]>> {
        let tr = self.track_for(target, width, height)?;
        let m = self.config.roi_margin_px;
        let grow = m + ROI_RING_PX;
        tr.boxes
            .iter()
            .map(|b| {
                window_inside(b, m, width, height)?;
                Some([
                    b[0].saturating_sub(grow),
                    b[1].saturating_sub(grow),
                    (b[2] + grow).min(width - 1),
                    (b[3] + grow).min(height - 1),
                ])
            })
            .collect()
    }

    /// Look for each dot only in a window around where it was in the previous frame: `None`
    /// when there is no track or any window does not hold exactly one clean dot of the right
    /// colour (then [`FeatureDetector::detect_full`] decides). Reads only the pixels of
    /// [`FeatureDetector::tracked_windows`].
    pub fn detect_tracked(&mut self, image: &RgbaImage, target: &Target) -> Option<Features> {
        self.config.validate().ok()?;
        let (w, h) = image.dimensions();
        self.track_for(target, w, h)?;
        let model = self.model(target);
        let limits = self.area_limits(target, w, h);
        self.detect_roi(image, &model, limits)
    }

    /// Search the whole image (the tracking state is renewed on success, dropped on failure).
    pub fn detect_full(
        &mut self,
        image: &RgbaImage,
        target: &Target,
    ) -> Result<Features, FeatureError> {
        self.config.validate()?;
        let (w, h) = image.dimensions();
        if w == 0 || h == 0 {
            return Err(FeatureError::EmptyImage);
        }
        let model = self.model(target);
        let limits = self.area_limits(target, w, h);
        let r = self.search_full(image, &model, limits);
        if r.is_err() {
            self.track = None;
        }
        r
    }

    /// Full-image search. With Otsu, a first pass labels only pixels darker than a level just
    /// above the lightest dot colour (so a large mid-grey ground or background stays out of the
    /// labelling, which is most of its cost); if that does not find every dot, the plain Otsu
    /// level decides, errors included.
    fn search_full(
        &mut self,
        image: &RgbaImage,
        model: &Model,
        limits: (u32, u32),
    ) -> Result<Features, FeatureError> {
        let cfg = self.config.clone();
        let (w, h) = image.dimensions();
        let raw = image.as_raw();
        let npx = w as usize * h as usize;
        self.grey.resize(npx, 0);
        let mut hist = [0u64; 256];
        for (g, p) in self.grey.iter_mut().zip(raw.chunks_exact(4)) {
            let l = luma_u8(&[p[0], p[1], p[2], p[3]]);
            *g = l;
            hist[l as usize] += 1;
        }
        let thresholds = match cfg.threshold {
            Threshold::Otsu => {
                let t = otsu(&hist);
                // Mean luma of the light class (the plane, and whatever else is light).
                let (mut n, mut sum) = (0u64, 0u64);
                for (l, &c) in hist.iter().enumerate().skip(t as usize) {
                    n += c;
                    sum += l as u64 * c;
                }
                let light = if n > 0 { sum as f64 / n as f64 } else { 255.0 };
                let cap = model.max_dot_luma + 0.3 * (light - model.max_dot_luma);
                let capped = cap.clamp(1.0, 255.0) as u8;
                if capped < t {
                    vec![capped, t]
                } else {
                    vec![t]
                }
            }
            Threshold::Fixed(t) => vec![t],
        };
        let mut last = Err(FeatureError::Lost {
            ids: (0..model.n()).collect(),
        });
        for t in thresholds {
            last = self.detect_at(image, model, t, limits);
            if last.is_ok() {
                break;
            }
        }
        last
    }

    /// Label the pixels darker than `t`, measure the components, assign identities.
    fn detect_at(
        &mut self,
        image: &RgbaImage,
        model: &Model,
        t: u8,
        (min_area, max_area): (u32, u32),
    ) -> Result<Features, FeatureError> {
        let (w, h) = image.dimensions();
        let bin: Vec<u8> = self
            .grey
            .iter()
            .map(|&g| if g < t { 255 } else { 0 })
            .collect();
        let bin = GrayImage::from_raw(w, h, bin).ok_or(FeatureError::EmptyImage)?;
        let labels = connected_components(&bin, Connectivity::Eight, Luma([0u8]));
        let lab = labels.as_raw();
        let stats = component_stats(lab, |i| (i as u32 % w, i as u32 / w));
        let (cands, small) = self.candidates(image, model, &stats, lab, (min_area, max_area));
        let assigned = self.assign(model, &cands, (w, h)).map_err(|e| match e {
            FeatureError::Lost { ids } if small > 0 => FeatureError::TooSmall {
                ids,
                area_px: small,
                min_area_px: min_area,
                min_radius_px: self.config.min_dot_radius_px,
            },
            e => e,
        })?;
        let f = self.finish(model, &assigned, false, t)?;
        self.track = Some(Track {
            model: model.clone(),
            boxes: boxes_of(&assigned),
            threshold: t,
            width: w,
            height: h,
        });
        self.remember_seen();
        Ok(f)
    }

    /// The labelled components worth a look: dots, dots cut by the border, irregular blobs
    /// (merged dots), each measured and given its colour class; and the area of the largest
    /// spot too small to be a dot (0 when none), for the error that says so.
    fn candidates(
        &self,
        image: &RgbaImage,
        model: &Model,
        stats: &[BlobStats],
        lab: &[u32],
        (min_area, max_area): (u32, u32),
    ) -> (Vec<Candidate>, u32) {
        let cfg = &self.config;
        let (w, h) = image.dimensions();
        let merged_max = max_area.saturating_mul(4);
        let mut cands = Vec::new();
        let mut small = 0u32;
        for (l, s) in stats.iter().enumerate().skip(1) {
            let border = s.touches_border(w, h, cfg.border_margin_px);
            if s.area < min_area {
                if !border {
                    small = small.max(s.area);
                }
                continue;
            }
            let kind = if border {
                if s.area > max_area {
                    continue;
                }
                Kind::Partial
            } else if s.area <= max_area && s.roundness() >= cfg.min_roundness {
                Kind::Dot
            } else if s.area <= merged_max {
                Kind::Irregular
            } else {
                continue;
            };
            let l = l as u32;
            let Some(m) = measure(image, s, |x, y| lab[(y * w + x) as usize] == l, ROI_RING_PX)
            else {
                continue;
            };
            let class = model.classify(&m.core_rgb, cfg.max_color_distance);
            cands.push(Candidate {
                stats: *s,
                m,
                class,
                kind,
            });
        }
        (cands, small)
    }

    /// Identity assignment over the candidates (see the module doc); errors for anything
    /// missing or doubtful.
    fn assign(
        &self,
        model: &Model,
        cands: &[Candidate],
        dims: (u32, u32),
    ) -> Result<Vec<Candidate>, FeatureError> {
        let (mut by_id, shared) = assign_unique(model, cands)?;
        let h = unique_homography(model, &by_id);
        if !shared.is_empty() {
            place_shared(model, &shared, h.as_ref(), &mut by_id)?;
        }
        let missing: Vec<usize> = (0..model.n()).filter(|&id| by_id[id].is_none()).collect();
        if missing.is_empty() {
            return Ok(by_id.into_iter().flatten().collect());
        }
        Err(match explain_missing(model, cands, h.as_ref(), missing) {
            FeatureError::Lost { ids } if self.predicted_inside(&by_id, &ids, dims) => {
                FeatureError::Hidden { ids }
            }
            e => e,
        })
    }

    /// Bias correction and the output record.
    fn finish(
        &self,
        model: &Model,
        by_id: &[Candidate],
        used_roi: bool,
        threshold: u8,
    ) -> Result<Features, FeatureError> {
        let raw: Vec<Point2<f64>> = by_id
            .iter()
            .map(|c| Point2::new(c.m.centroid[0], c.m.centroid[1]))
            .collect();
        check_layout(model, &raw)?;
        let pixels = if self.config.correct_perspective_bias {
            remove_perspective_bias(model, &raw, self.lens.as_ref())?
        } else {
            raw.clone()
        };
        if pixels.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(FeatureError::Degenerate("non-finite centroid".into()));
        }
        Ok(Features {
            pixels,
            areas: by_id.iter().map(|c| c.m.area).collect(),
            raw_centroids: raw,
            used_roi,
            threshold,
        })
    }

    /// Look for each dot in a window around its previous box; `None` → full search.
    fn detect_roi(
        &mut self,
        image: &RgbaImage,
        model: &Model,
        limits: (u32, u32),
    ) -> Option<Features> {
        let tr = self.track.clone()?;
        let mut found: Vec<Candidate> = Vec::with_capacity(model.n());
        for (id, b) in tr.boxes.iter().enumerate() {
            found.push(self.find_in_window(image, model, &tr, (id, b), limits)?);
        }
        // Two windows must not have caught the same blob.
        for i in 0..found.len() {
            for j in i + 1..found.len() {
                let (a, b) = (found[i].m.centroid, found[j].m.centroid);
                if (a[0] - b[0]).hypot(a[1] - b[1]) < 2.0 {
                    return None;
                }
            }
        }
        let f = self.finish(model, &found, true, tr.threshold).ok()?;
        if let Some(t) = &mut self.track {
            t.boxes = boxes_of(&found);
        }
        self.remember_seen();
        Some(f)
    }

    /// Dot `id` in the window around its previous box `b`: exactly one blob large enough,
    /// not cut by the window, a dot by size and shape, of the dot's colour; else `None`.
    fn find_in_window(
        &self,
        image: &RgbaImage,
        model: &Model,
        tr: &Track,
        (id, b): (usize, &[u32; 4]),
        (min_area, max_area): (u32, u32),
    ) -> Option<Candidate> {
        let cfg = &self.config;
        let (w, h) = image.dimensions();
        let raw = image.as_raw();
        let (x0, y0, x1, y1) = window_inside(b, cfg.roi_margin_px, w, h)?;
        let (ww, wh) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut bin = Vec::with_capacity((ww * wh) as usize);
        for y in y0..=y1 {
            let row = &raw[4 * (y * w + x0) as usize..4 * (y * w + x1 + 1) as usize];
            bin.extend(row.chunks_exact(4).map(|p| {
                if luma_u8(&[p[0], p[1], p[2], p[3]]) < tr.threshold {
                    255u8
                } else {
                    0
                }
            }));
        }
        let bin = GrayImage::from_raw(ww, wh, bin)?;
        let labels = connected_components(&bin, Connectivity::Eight, Luma([0u8]));
        let lab = labels.as_raw();
        let stats = component_stats(lab, |i| (x0 + i as u32 % ww, y0 + i as u32 / ww));
        let mut big = stats
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, s)| s.area >= min_area);
        let (l, s) = big.next()?;
        if big.next().is_some() {
            return None;
        }
        let cut = s.x0 == x0 || s.y0 == y0 || s.x1 == x1 || s.y1 == y1;
        if cut || s.area > max_area || s.roundness() < cfg.min_roundness {
            return None;
        }
        let l = l as u32;
        let in_blob = |x: u32, y: u32| {
            x >= x0
                && y >= y0
                && x <= x1
                && y <= y1
                && lab[((y - y0) * ww + (x - x0)) as usize] == l
        };
        let meas = measure(image, s, in_blob, ROI_RING_PX)?;
        let class = model.classify(&meas.core_rgb, cfg.max_color_distance)?;
        (class == model.class_of[id]).then_some(Candidate {
            stats: *s,
            m: meas,
            class: Some(class),
            kind: Kind::Dot,
        })
    }
}

/// Area and bounding box of every label of a label image `lab` (row-major);
/// `pixel(i)` gives the image coordinates of the i-th label pixel. Index 0 is the
/// background.
fn component_stats(lab: &[u32], pixel: impl Fn(usize) -> (u32, u32)) -> Vec<BlobStats> {
    let nlab = lab.iter().copied().max().unwrap_or(0) as usize;
    let mut stats = vec![BlobStats::new(); nlab + 1];
    for (i, &l) in lab.iter().enumerate() {
        if l != 0 {
            let (x, y) = pixel(i);
            stats[l as usize].add(x, y);
        }
    }
    stats
}

/// The bounding boxes of the found dots, by id: where the next frame looks for them.
fn boxes_of(found: &[Candidate]) -> Vec<[u32; 4]> {
    found
        .iter()
        .map(|c| [c.stats.x0, c.stats.y0, c.stats.x1, c.stats.y1])
        .collect()
}

/// Most fixed-point iterations of the perspective bias correction.
const BIAS_ITERATIONS: usize = 10;
/// The bias correction stops once no pixel moves by more than this, pixels.
const BIAS_TOLERANCE_PX: f64 = 1e-6;

/// Dot centres `A m` from the raw centroids: the homography fitted to the current estimates
/// gives each dot's bias centre(H(disc)) − H(centre) ([`persp::disc_centroid_bias`]), which is
/// subtracted from the raw centroid; repeated until the estimates settle. The bias grows
/// with the dot's image size (∝ ρ²), and so does the error left by a fixed number of
/// iterations: two leave 0.01 px on dots of half the spacing, this loop leaves none.
/// With a lens the homography is fitted to the undistorted estimates A undistort(A⁻¹ p).
fn remove_perspective_bias(
    model: &Model,
    raw: &[Point2<f64>],
    lens: Option<&(crate::camera::Intrinsics, crate::camera::Distortion)>,
) -> Result<Vec<Point2<f64>>, FeatureError> {
    let mut pixels = raw.to_vec();
    for _ in 0..BIAS_ITERATIONS {
        let ideal: Option<Vec<Point2<f64>>> = match lens {
            None => Some(pixels.clone()),
            Some((a, d)) => pixels.iter().map(|p| a.undistort_pixel(p, d)).collect(),
        };
        let h: Matrix3<f64> = ideal
            .and_then(|ideal| persp::fit_homography(&model.centers, &ideal))
            .ok_or_else(|| {
                FeatureError::Degenerate("no plane homography through the dot centroids".into())
            })?;
        let mut moved = 0.0f64;
        for (i, (r, p)) in raw.iter().zip(pixels.iter_mut()).enumerate() {
            let (c, rad) = (&model.centers[i], model.radius[i]);
            let b = match lens {
                None => persp::disc_centroid_bias(&h, c, rad),
                Some((a, d)) => persp::distorted_disc_centroid_bias(&h, c, rad, a, d),
            }
            .ok_or_else(|| {
                FeatureError::Degenerate(format!("dot {i} does not image to a closed curve"))
            })?;
            let next = r - b;
            moved = moved.max((next - *p).norm());
            *p = next;
        }
        if !(moved > BIAS_TOLERANCE_PX) {
            break;
        }
    }
    Ok(pixels)
}

/// Distance (pixels) from a blob's box to the ring on which its background level is measured.
const ROI_RING_PX: u32 = 4;

/// The tracking window around a previous box `b` (margin `m`): its corners when it lies
/// inside the `w` × `h` image with a pixel to spare (else the dot may be cut by the border).
fn window_inside(b: &[u32; 4], m: u32, w: u32, h: u32) -> Option<(u32, u32, u32, u32)> {
    if b[0] < m + 1 || b[1] < m + 1 || b[2] + m + 2 > w || b[3] + m + 2 > h {
        return None;
    }
    Some((b[0] - m, b[1] - m, b[2] + m, b[3] + m))
}

/// The found dots must be the printed layout seen from its printed side: a perspective view
/// keeps the orientation of every triple of points, mirrored once by the image's y-down axis.
/// A swapped pair or a mirrored view flips some triple.
fn check_layout(model: &Model, px: &[Point2<f64>]) -> Result<(), FeatureError> {
    let cross = |a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>| {
        (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
    };
    let n = px.len().min(model.n());
    let scale = model.radius.iter().copied().fold(0.0, f64::max).max(1e-9);
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let m = cross(&model.centers[i], &model.centers[j], &model.centers[k]);
                // Skip (nearly) collinear model triples (rows of the grid).
                if m.abs() < 0.1 * scale * scale {
                    continue;
                }
                let q = cross(&px[i], &px[j], &px[k]);
                if m * q >= 0.0 {
                    return Err(FeatureError::Ambiguous {
                        ids: vec![i, j, k],
                        reason: "the dots found are not in the printed order seen from the \
                                 printed side (swapped or mirrored)"
                            .into(),
                    });
                }
            }
        }
    }
    Ok(())
}

/// An affine map of the image, p ↦ M p + t.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ImageMotion {
    m: crate::na::Matrix2<f64>,
    t: crate::na::Vector2<f64>,
}

impl ImageMotion {
    fn apply(&self, p: &Point2<f64>) -> Point2<f64> {
        Point2::from(self.m * p.coords + self.t)
    }
}

/// The image motion that carries the `(before, now)` positions of some dots: a translation
/// for one dot, a similarity (rotation, scale, translation) for two, the least-squares
/// affine map for three or more (the similarity of the first two when they are collinear).
/// `None` without a pair, or when two dots coincide.
fn image_motion(pairs: &[(Point2<f64>, Point2<f64>)]) -> Option<ImageMotion> {
    use crate::na::{Matrix2, Vector2};
    match pairs {
        [] => None,
        [(a, a2)] => Some(ImageMotion {
            m: Matrix2::identity(),
            t: a2 - a,
        }),
        [(a, a2), (b, b2), rest @ ..] => {
            if !rest.is_empty() {
                let rows: Vec<f64> = pairs.iter().flat_map(|(p, _)| [p.x, p.y, 1.0]).collect();
                let a_mat = crate::na::DMatrix::from_row_slice(pairs.len(), 3, &rows);
                let rhs: Vec<f64> = pairs.iter().flat_map(|(_, q)| [q.x, q.y]).collect();
                let b_mat = crate::na::DMatrix::from_row_slice(pairs.len(), 2, &rhs);
                let svd = a_mat.svd(true, true);
                let smallest = svd
                    .singular_values
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                let largest = svd.singular_values.iter().copied().fold(0.0, f64::max);
                if smallest > 1e-9 * largest {
                    let x = svd.solve(&b_mat, 1e-12).ok()?;
                    return Some(ImageMotion {
                        m: Matrix2::new(x[(0, 0)], x[(1, 0)], x[(0, 1)], x[(1, 1)]),
                        t: Vector2::new(x[(2, 0)], x[(2, 1)]),
                    });
                }
            }
            // z' = s z + t in complex numbers, s = (b' − a') / (b − a).
            let (d, d2) = (b - a, b2 - a2);
            let n = d.norm_squared();
            if !(n > 0.0) {
                return None;
            }
            let (re, im) = ((d2.x * d.x + d2.y * d.y) / n, (d2.y * d.x - d2.x * d.y) / n);
            let m = Matrix2::new(re, -im, im, re);
            Some(ImageMotion {
                m,
                t: a2.coords - m * a.coords,
            })
        }
    }
}

fn min_spacing(pred: &[Option<Point2<f64>>]) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..pred.len() {
        for j in i + 1..pred.len() {
            if let (Some(a), Some(b)) = (pred[i], pred[j]) {
                best = best.min((a - b).norm());
            }
        }
    }
    best
}

/// Dots whose colour only one dot has, by id, and the dot-like candidates whose colour
/// several dots share.
fn assign_unique<'c>(
    model: &Model,
    cands: &'c [Candidate],
) -> Result<(Vec<Option<Candidate>>, Vec<&'c Candidate>), FeatureError> {
    let mut by_id: Vec<Option<Candidate>> = vec![None; model.n()];
    let mut shared: Vec<&Candidate> = Vec::new();
    for c in cands.iter().filter(|c| c.kind == Kind::Dot) {
        let Some(k) = c.class else { continue };
        let ids = &model.classes[k].1;
        if ids.len() == 1 {
            let id = ids[0];
            if by_id[id].is_some() {
                return Err(FeatureError::Ambiguous {
                    ids: vec![id],
                    reason: "two dot-like blobs have this dot's colour".into(),
                });
            }
            by_id[id] = Some(*c);
        } else {
            shared.push(c);
        }
    }
    Ok((by_id, shared))
}

/// The homography from the layout to the image fitted to the dots identified so far.
fn unique_homography(model: &Model, by_id: &[Option<Candidate>]) -> Option<Matrix3<f64>> {
    let (src, dst): (Vec<_>, Vec<_>) = by_id
        .iter()
        .enumerate()
        .filter_map(|(id, c)| {
            c.map(|c| {
                (
                    model.centers[id],
                    Point2::new(c.m.centroid[0], c.m.centroid[1]),
                )
            })
        })
        .unzip();
    persp::fit_homography(&src, &dst)
}

/// Give each shared-colour candidate the free dot of its colour that the homography puts
/// nearest (within 0.3 of the dot spacing).
fn place_shared(
    model: &Model,
    shared: &[&Candidate],
    h: Option<&Matrix3<f64>>,
    by_id: &mut [Option<Candidate>],
) -> Result<(), FeatureError> {
    let Some(h) = h else {
        let ids: Vec<usize> = shared
            .iter()
            .filter_map(|c| c.class)
            .flat_map(|k| model.classes[k].1.clone())
            .collect();
        return Err(FeatureError::Ambiguous {
            ids,
            reason: "too few uniquely coloured dots to place the others".into(),
        });
    };
    let pred: Vec<Option<Point2<f64>>> = model.centers.iter().map(|c| persp::apply(h, c)).collect();
    let spacing = min_spacing(&pred);
    for c in shared {
        let k = c.class.unwrap_or(0);
        let p = Point2::new(c.m.centroid[0], c.m.centroid[1]);
        let best = model.classes[k]
            .1
            .iter()
            .filter_map(|&id| pred[id].map(|q| ((q - p).norm(), id)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match best {
            Some((d, id)) if d < 0.3 * spacing && by_id[id].is_none() => by_id[id] = Some(**c),
            _ => {
                return Err(FeatureError::Ambiguous {
                    ids: model.classes[k].1.clone(),
                    reason: format!(
                        "a blob at ({:.1}, {:.1}) matches no free dot of its colour",
                        p.x, p.y
                    ),
                })
            }
        }
    }
    Ok(())
}

/// Why the `missing` dots were not found: partly visible, merged, of an unknown colour,
/// or lost.
fn explain_missing(
    model: &Model,
    cands: &[Candidate],
    h: Option<&Matrix3<f64>>,
    missing: Vec<usize>,
) -> FeatureError {
    for c in cands.iter().filter(|c| c.kind == Kind::Partial) {
        let Some(k) = c.class else { continue };
        let ids: Vec<usize> = model.classes[k]
            .1
            .iter()
            .copied()
            .filter(|id| missing.contains(id))
            .collect();
        if ids.is_empty() {
            continue;
        }
        let p = Point2::new(c.m.centroid[0], c.m.centroid[1]);
        let distance = |id: usize| {
            h.and_then(|h| persp::apply(h, &model.centers[id]))
                .map_or(f64::INFINITY, |q| (q - p).norm())
        };
        let id = ids
            .iter()
            .copied()
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)))
            .unwrap_or(ids[0]);
        return FeatureError::PartlyVisible { id };
    }
    // A non-round or oversized blob as dark as the dots: dots merged together.
    if let Some(c) = cands
        .iter()
        .filter(|c| c.kind == Kind::Irregular && c.m.core_luma <= model.max_dot_luma + 25.0)
        .max_by(|a, b| a.m.area.total_cmp(&b.m.area))
    {
        return FeatureError::Merged {
            ids: missing,
            area_px: c.m.area,
        };
    }
    if cands
        .iter()
        .any(|c| c.kind == Kind::Dot && c.class.is_none())
    {
        return FeatureError::Ambiguous {
            ids: missing,
            reason: "a dot-like blob has a colour matching no dot".into(),
        };
    }
    FeatureError::Lost { ids: missing }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    /// Paint a disc with exact area coverage (16 × 16 supersampling) on a light image.
    fn paint_disc(img: &mut RgbaImage, cx: f64, cy: f64, r: f64, col: [u8; 3]) {
        let (w, h) = img.dimensions();
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                if dx.hypot(dy) > r + 1.0 {
                    continue;
                }
                let mut inside = 0;
                for i in 0..16 {
                    for j in 0..16 {
                        let sx = x as f64 - 0.5 + (i as f64 + 0.5) / 16.0;
                        let sy = y as f64 - 0.5 + (j as f64 + 0.5) / 16.0;
                        if (sx - cx).hypot(sy - cy) <= r {
                            inside += 1;
                        }
                    }
                }
                let c = inside as f64 / 256.0;
                let p = img.get_pixel_mut(x, y);
                for (v, &k) in p.0.iter_mut().zip(&col) {
                    *v = (*v as f64 * (1.0 - c) + k as f64 * c).round() as u8;
                }
            }
        }
    }

    fn synthetic(centres: &[(f64, f64)], r: f64, t: &Target) -> RgbaImage {
        let mut img = RgbaImage::from_pixel(200, 160, Rgba([235, 235, 235, 255]));
        for (d, c) in t.dots().iter().zip(centres) {
            paint_disc(&mut img, c.0, c.1, r, d.color);
        }
        img
    }

    #[test]
    fn centroids_are_subpixel_on_synthetic_discs() {
        let t = Target::default();
        let centres = [
            (40.3, 120.7),
            (150.25, 118.1),
            (151.9, 30.45),
            (42.6, 33.33),
        ];
        let img = synthetic(&centres, 9.3, &t);
        let mut det = FeatureDetector::new(FeatureConfig {
            correct_perspective_bias: false,
            ..FeatureConfig::default()
        })
        .unwrap();
        let f = det.detect(&img, &t).unwrap();
        for (p, c) in f.pixels.iter().zip(&centres) {
            assert!(
                (p.x - c.0).abs() < 0.02 && (p.y - c.1).abs() < 0.02,
                "{p} vs {c:?}"
            );
        }
        for a in &f.areas {
            let want = std::f64::consts::PI * 9.3 * 9.3;
            assert!((a - want).abs() / want < 0.03, "area {a} vs {want}");
        }
        assert!(!f.used_roi);
        // Second frame goes through the ROI tracker and agrees.
        let g = det.detect(&img, &t).unwrap();
        assert!(g.used_roi);
        for (p, q) in f.pixels.iter().zip(&g.pixels) {
            assert!((p - q).norm() < 1e-9);
        }
    }

    #[test]
    fn duplicate_colour_is_ambiguous_and_missing_is_lost() {
        let t = Target::default();
        let centres = [(40.0, 120.0), (150.0, 118.0), (151.0, 30.0), (42.0, 33.0)];
        let mut img = synthetic(&centres, 8.0, &t);
        paint_disc(&mut img, 100.0, 80.0, 8.0, t.dots()[0].color);
        let mut det = FeatureDetector::default();
        match det.detect(&img, &t) {
            Err(FeatureError::Ambiguous { ids, .. }) => assert_eq!(ids, vec![0]),
            other => panic!("expected Ambiguous, got {other:?}"),
        }
        let img = synthetic(&centres[..3], 8.0, &t);
        assert_eq!(
            det.detect(&img, &t),
            Err(FeatureError::Lost { ids: vec![3] })
        );
        // Seen whole first, then dot 3 gone from the middle of the picture: hidden (and
        // still hidden on the next frame); a fresh detector cannot tell, so "lost".
        let whole = synthetic(&centres, 8.0, &t);
        det.detect(&whole, &t).unwrap();
        for _ in 0..2 {
            assert_eq!(
                det.detect(&img, &t),
                Err(FeatureError::Hidden { ids: vec![3] })
            );
        }
        det.reset();
        assert_eq!(
            det.detect(&img, &t),
            Err(FeatureError::Lost { ids: vec![3] })
        );
    }

    #[test]
    fn image_motion_recovers_translations_similarities_and_affine_maps() {
        use crate::na::{Matrix2, Vector2};
        let truth = ImageMotion {
            m: Matrix2::new(1.1, -0.2, 0.3, 0.9),
            t: Vector2::new(5.0, -7.0),
        };
        let pts = [
            Point2::new(10.0, 20.0),
            Point2::new(50.0, 25.0),
            Point2::new(30.0, 60.0),
            Point2::new(70.0, 80.0),
        ];
        let pairs: Vec<_> = pts.iter().map(|p| (*p, truth.apply(p))).collect();
        let probe = Point2::new(-40.0, 100.0);
        let fitted = image_motion(&pairs).unwrap();
        assert!((fitted.apply(&probe) - truth.apply(&probe)).norm() < 1e-9);
        // Two dots: rotation by 30 degrees, scale 1.2, translation.
        let (c, s) = (
            30f64.to_radians().cos() * 1.2,
            30f64.to_radians().sin() * 1.2,
        );
        let sim = ImageMotion {
            m: Matrix2::new(c, -s, s, c),
            t: Vector2::new(-3.0, 4.0),
        };
        let two: Vec<_> = pts[..2].iter().map(|p| (*p, sim.apply(p))).collect();
        assert!((image_motion(&two).unwrap().apply(&probe) - sim.apply(&probe)).norm() < 1e-9);
        // Three collinear dots fall back to the similarity of the first two.
        let line = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(20.0, 0.0),
        ];
        let three: Vec<_> = line.iter().map(|p| (*p, sim.apply(p))).collect();
        assert!((image_motion(&three).unwrap().apply(&probe) - sim.apply(&probe)).norm() < 1e-9);
        let one = [(pts[0], pts[0] + Vector2::new(2.0, 3.0))];
        assert_eq!(
            image_motion(&one).unwrap().apply(&probe),
            probe + Vector2::new(2.0, 3.0)
        );
        assert!(image_motion(&[]).is_none());
        assert!(image_motion(&[(pts[0], pts[1]), (pts[0], pts[2])]).is_none());
    }

    #[test]
    fn swapped_or_mirrored_layout_is_ambiguous() {
        let t = Target::default();
        // Image layout of the target seen from the front (v down): dot 0 bottom left.
        let good = [(40.0, 120.0), (150.0, 118.0), (151.0, 30.0), (42.0, 33.0)];
        let mut det = FeatureDetector::default();
        assert!(det.detect(&synthetic(&good, 8.0, &t), &t).is_ok());
        // Mirror image (as seen through the plane): rejected, not silently reflected.
        let mirrored = [(40.0, 30.0), (150.0, 33.0), (151.0, 120.0), (42.0, 118.0)];
        assert!(matches!(
            det.detect(&synthetic(&mirrored, 8.0, &t), &t),
            Err(FeatureError::Ambiguous { .. })
        ));
        // Two dots swapped.
        let swapped = [(150.0, 118.0), (40.0, 120.0), (151.0, 30.0), (42.0, 33.0)];
        assert!(matches!(
            det.detect(&synthetic(&swapped, 8.0, &t), &t),
            Err(FeatureError::Ambiguous { .. })
        ));
    }

    #[test]
    fn otsu_splits_two_modes() {
        let mut hist = [0u64; 256];
        hist[30] = 100;
        hist[220] = 900;
        let t = otsu(&hist);
        assert!(t > 30 && t <= 220, "{t}");
    }

    #[test]
    fn bad_config_is_an_error() {
        let c = FeatureConfig {
            min_dot_radius_px: 0.0,
            ..FeatureConfig::default()
        };
        assert!(FeatureDetector::new(c).is_err());
        let mut det = FeatureDetector::default();
        assert_eq!(
            det.detect(&RgbaImage::new(0, 0), &Target::default()),
            Err(FeatureError::EmptyImage)
        );
    }
}
