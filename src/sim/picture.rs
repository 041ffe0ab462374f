//! The picture target's projected feature source: the ideal projection of a grid of plane
//! points, as a perfect point tracker would report them (for `--projected` runs and for the
//! controller tests, independent of any front end).
//!
//! The first image measured is the reference image F*: the grid points it sees, with their
//! noisy pixels there, are the points that can ever be tracked (a tracker knows only what
//! the reference image shows). Each later image reports the ones that project into it, in
//! front of the camera and not hidden by the arm's visuals, with seeded Gaussian noise of
//! σ = `camera.pixel_noise_px` on each image's pixels. Partial views are normal: the loss
//! of points is judged by the pipeline (`features.min_points`, `features.min_area_fraction`).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::camera::{Distortion, Intrinsics};
use crate::control::Observation;
use crate::features::front_end::{hull_area, Measurement, Quality};
use crate::na::{Point2, Point3};
use crate::occlusion::Occlusion;

use super::source::{near_m, pixel_noise, FeatureLoss, FeatureSource, View};

/// Grid points of the picture projected into each image.
#[derive(Debug, Clone)]
pub struct ProjectedPicture {
    intrinsics: Intrinsics,
    distortion: Distortion,
    grid_world: Vec<Point3<f64>>,
    /// Pixels in the reference image of the grid points it saw (`None`: not seen).
    reference: Option<Vec<Option<Point2<f64>>>>,
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
    occlusion: Occlusion,
}

impl ProjectedPicture {
    /// A projection of the plane points `grid_world` with pixel noise σ = `noise_px`.
    pub fn new(
        intrinsics: Intrinsics,
        grid_world: Vec<Point3<f64>>,
        noise_px: f64,
        seed: u64,
    ) -> Self {
        let noise = pixel_noise(noise_px);
        Self {
            intrinsics,
            distortion: Distortion::default(),
            grid_world,
            reference: None,
            noise,
            // Its own stream, apart from the dots' projection of the same seed.
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7069_6374_7572_6521),
            occlusion: Occlusion::new(&intrinsics, &Distortion::default(), near_m()),
        }
    }

    /// The same, seen through a lens with `distortion`.
    pub fn with_distortion(mut self, distortion: Distortion) -> Self {
        self.distortion = distortion;
        self.occlusion = Occlusion::new(&self.intrinsics, &distortion, near_m());
        self
    }

    /// The grid's pixels in `view` (with noise), `None` where a point is outside the
    /// image, behind the camera or hidden by a visual.
    fn pixels(&mut self, view: &View<'_>) -> Vec<Option<Point2<f64>>> {
        let t_wc = &view.t_wc;
        let in_view = self.occlusion.in_view(t_wc, view.visuals);
        let hidden = self
            .occlusion
            .hidden_points(t_wc, &self.grid_world, &in_view);
        let mut out = Vec::with_capacity(self.grid_world.len());
        for (i, p) in self.grid_world.iter().enumerate() {
            let p_cam = t_wc.inverse_transform_point(p);
            let px = (p_cam.z > 0.0)
                .then(|| {
                    let m = p_cam.coords / p_cam.z;
                    self.intrinsics
                        .distorted_pixel_of_normalized(&m, &self.distortion)
                })
                .filter(|px| px.x.is_finite() && px.y.is_finite())
                .filter(|px| self.intrinsics.contains(px, 0.0))
                .filter(|_| !hidden.iter().any(|h| h.id == i));
            // One draw pair per grid point and image, seen or not: the noise of a point
            // does not depend on which others are seen.
            let noisy = match &self.noise {
                Some(n) => {
                    let (du, dv) = (n.sample(&mut self.rng), n.sample(&mut self.rng));
                    px.map(|p| Point2::new(p.x + du, p.y + dv))
                }
                None => px,
            };
            out.push(noisy);
        }
        out
    }
}

impl FeatureSource for ProjectedPicture {
    /// The correspondences of the grid points seen both in the reference image (the first
    /// image measured) and in this one.
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        let current = self.pixels(view);
        let reference = self.reference.get_or_insert_with(|| current.clone());
        let (reference, current): (Vec<_>, Vec<_>) = reference
            .iter()
            .zip(&current)
            .filter_map(|(r, c)| Some(((*r)?, (*c)?)))
            .unzip();
        let quality = Quality {
            points: current.len(),
            inliers: current.len(),
            area_px: hull_area(&current),
            ..Quality::default()
        };
        Ok(Observation::Picture(Measurement {
            reference,
            current,
            homography: None,
            quality,
        }))
    }
}
