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
    /// G (pixels, p ∝ G p*) when the front end estimated it directly (a direct tracker
    /// warping through a believed lens: between the undistorted pixels of `reference` and
    /// `current`); `None` asks the pipeline to estimate it from the correspondences.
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
    /// The dot detector did not find every dot (the dots front end needs them all).
    #[error("the dots were not all found: {0}")]
    Dots(#[source] super::FeatureError),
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

/// How much of an image a camera drew for a front end ([`FrontEnd::track_drawn`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drawn {
    /// Only the regions the front end asked for ([`FrontEnd::regions`]).
    Regions,
    /// The whole image, after the regions did not suffice.
    Whole,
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

    /// [`FrontEnd::track`] of a colour image as the camera delivers it. The picture
    /// trackers read its luma ([`Gray::from_rgba`]); the dots read the colours themselves.
    fn track_rgba(
        &mut self,
        image: &image::RgbaImage,
        prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError> {
        self.track(&Gray::from_rgba(image), prediction)
    }

    /// [`FrontEnd::track_rgba`] of an image that a camera drew only in part: with
    /// [`Drawn::Regions`] only the regions [`FrontEnd::regions`] gave are fresh (the rest
    /// may hold older frames), so the front end reads nothing else and refuses the image
    /// when they do not suffice (the camera then draws the whole frame and calls again
    /// with [`Drawn::Whole`]). The default, for front ends that read whole images, is
    /// [`FrontEnd::track_rgba`].
    fn track_drawn(
        &mut self,
        image: &image::RgbaImage,
        _drawn: Drawn,
    ) -> Result<Measurement, TrackError> {
        self.track_rgba(image, None)
    }

    /// The regions (inclusive pixel corners `[x0, y0, x1, y1]`) of the next `width` ×
    /// `height` image that this front end reads first, so that a renderer may draw only
    /// them; `None` (the default) when it reads the whole image.
    fn regions(&self, _width: u32, _height: u32) -> Option<Vec<[u32; 4]>> {
        None
    }

    /// A copy of this front end in its present state: a second tracker of the same
    /// reference without building it again (the pool of corners, the template and its
    /// pyramid are the costly part of a front end).
    fn boxed_clone(&self) -> Box<dyn FrontEnd>;
}

/// Area of the convex hull of `points` (px² for pixels): how much of the image a set of
/// correspondences spans, so that a homography is not trusted to points bunched in one
/// corner. Andrew's monotone chain, then the shoelace formula; 0 for fewer than three
/// points, collinear points or any non-finite coordinate.
pub fn hull_area(points: &[Point2<f64>]) -> f64 {
    if points.len() < 3 || points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return 0.0;
    }
    let mut pts: Vec<Point2<f64>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in ordered {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    polygon_area(&hull).abs()
}

/// A simple polygon of pixels: the picture's outline in the reference image, the region
/// both picture trackers work inside.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Vertices, in order (either orientation).
    pub vertices: Vec<Point2<f64>>,
}

impl Region {
    /// The polygon through `vertices` in order (either orientation); `None` with fewer
    /// than three vertices, a non-finite one, or no area.
    pub fn new(vertices: &[Point2<f64>]) -> Option<Self> {
        let ok = vertices.len() >= 3 && vertices.iter().all(|p| p.x.is_finite() && p.y.is_finite());
        let region = Self {
            vertices: vertices.to_vec(),
        };
        (ok && region.area() > 0.0).then_some(region)
    }

    /// Whether `p` is inside (even–odd rule) and at least `margin` from every edge.
    pub fn contains(&self, p: &Point2<f64>, margin: f64) -> bool {
        let vs = &self.vertices;
        let mut inside = false;
        for i in 0..vs.len() {
            let (a, b) = (vs[i], vs[(i + 1) % vs.len()]);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
            if segment_distance(p, &a, &b) < margin {
                return false;
            }
        }
        inside
    }

    /// The bounding box (min, max).
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = Point2::new(lo.x.min(v.x), lo.y.min(v.y));
            hi = Point2::new(hi.x.max(v.x), hi.y.max(v.y));
        }
        (lo, hi)
    }

    /// The area by the shoelace formula, px².
    pub fn area(&self) -> f64 {
        polygon_area(&self.vertices).abs()
    }
}

/// Signed area of a polygon (shoelace, ½ Σ (x_i y_{i+1} − x_{i+1} y_i)), positive
/// counter-clockwise in x-right, y-up axes.
pub fn polygon_area(vs: &[Point2<f64>]) -> f64 {
    let mut a = 0.0;
    for i in 0..vs.len() {
        let (p, q) = (vs[i], vs[(i + 1) % vs.len()]);
        a += p.x * q.y - q.x * p.y;
    }
    0.5 * a
}

/// Distance from `p` to the segment [a, b].
fn segment_distance(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_area_of_a_square_with_inner_points() {
        let mut pts = vec![
            Point2::new(10.0, 10.0),
            Point2::new(110.0, 10.0),
            Point2::new(110.0, 60.0),
            Point2::new(10.0, 60.0),
        ];
        // Inner and edge points do not change the hull.
        pts.extend([
            Point2::new(50.0, 30.0),
            Point2::new(60.0, 10.0),
            Point2::new(20.0, 55.0),
        ]);
        assert!((hull_area(&pts) - 5000.0).abs() < 1e-9);
        // A triangle, in any order.
        let tri = [
            Point2::new(0.0, 0.0),
            Point2::new(0.0, 4.0),
            Point2::new(3.0, 0.0),
        ];
        assert!((hull_area(&tri) - 6.0).abs() < 1e-12);
    }

    #[test]
    fn hull_area_of_degenerate_sets_is_zero() {
        let line: Vec<_> = (0..5)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert_eq!(hull_area(&line), 0.0);
        assert_eq!(hull_area(&line[..2]), 0.0);
        let bad = [
            Point2::new(0.0, 0.0),
            Point2::new(f64::NAN, 1.0),
            Point2::new(1.0, 0.0),
        ];
        assert_eq!(hull_area(&bad), 0.0);
    }
}
