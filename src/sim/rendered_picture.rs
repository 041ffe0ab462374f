//! The rendered picture source: the wgpu camera view of a picture target (with the arm's
//! visuals in view drawn in front of it), the camera's degradation, grey levels, and the
//! configured [`FrontEnd`] tracking them against the reference image.
//!
//! The first image measured is the reference image F*: the front ends are built on it and
//! on the picture's outline there (the region a user would select). Two front ends are kept:
//! the run's, and a teaching one that follows teaching paths to the desired images
//! ([`FeatureSource::observe_taught`]), so teaching never disturbs the run's tracker.

use crate::camera::{Distortion, Intrinsics};
use crate::control::Observation;
use crate::features::front_end::{FrontEnd, TrackError};
use crate::features::raster::Gray;
use crate::na::{Isometry3, Point2, Point3};
use crate::sensor::Degradation;

use super::rendered::RenderedFeatures;
use super::runner::RunError;
use super::source::{FeatureLoss, FeatureSource, View};

/// Builds a front end on the reference image and the picture's outline in it (pixels, the
/// corners in order).
pub type FrontEndFactory =
    Box<dyn Fn(&Gray, &[Point2<f64>]) -> Result<Box<dyn FrontEnd>, TrackError> + Send>;

/// Renders the camera view of a picture and tracks it.
pub struct RenderedPicture {
    /// The renderer of the camera view (with the arm's visuals in view).
    pub(crate) inner: RenderedFeatures,
    intrinsics: Intrinsics,
    distortion: Distortion,
    degradation: Degradation,
    factory: FrontEndFactory,
    name: &'static str,
    /// The picture's corners, world.
    outline_world: Vec<Point3<f64>>,
    run: Option<Box<dyn FrontEnd>>,
    teach: Option<Box<dyn FrontEnd>>,
    render_seconds: f64,
    /// The last degraded image the front end read, when images are kept.
    last: Option<image::RgbaImage>,
    keep: bool,
}

impl RenderedPicture {
    /// A source drawing with `inner` (its target the picture) through `intrinsics`,
    /// tracking with front ends named `name` built by `factory`; `outline_world` are the
    /// picture's corners.
    pub fn new(
        inner: RenderedFeatures,
        intrinsics: Intrinsics,
        outline_world: Vec<Point3<f64>>,
        name: &'static str,
        factory: FrontEndFactory,
    ) -> Self {
        Self {
            inner,
            intrinsics,
            distortion: Distortion::default(),
            degradation: Degradation::none(),
            factory,
            name,
            outline_world,
            run: None,
            teach: None,
            render_seconds: 0.0,
            last: None,
            keep: false,
        }
    }

    /// The same source with a degraded camera (intensity noise, blur).
    pub fn with_degradation(mut self, degradation: Degradation) -> Self {
        self.degradation = degradation;
        self
    }

    /// The same source seen through a lens with `distortion` (the true camera's).
    pub fn with_distortion(mut self, distortion: Distortion) -> Result<Self, RunError> {
        self.inner = self.inner.with_distortion(distortion)?;
        self.distortion = distortion;
        Ok(self)
    }

    /// The camera's grey image of `view` (the visuals in view drawn, then degraded).
    fn grey(&mut self, view: &View<'_>) -> Result<Gray, FeatureLoss> {
        let drawn = self.drawn(view)?;
        Ok(self.degraded(drawn))
    }

    /// `image` through the camera's degradation (its next noise draw), in grey levels.
    fn degraded(&mut self, mut image: image::RgbaImage) -> Gray {
        self.degradation.apply(&mut image);
        let grey = Gray::from_rgba(&image);
        if self.keep {
            self.last = Some(image);
        }
        grey
    }

    /// `view` drawn, before the camera's degradation.
    fn drawn(&mut self, view: &View<'_>) -> Result<image::RgbaImage, FeatureLoss> {
        let t0 = std::time::Instant::now();
        let drawn = self.inner.camera_image(view);
        self.render_seconds += t0.elapsed().as_secs_f64();
        drawn.map_err(FeatureLoss::Render)
    }

    /// The mean of `n` grey images of `view`, each degraded with its own noise (one
    /// drawing: the scene does not change between captures); `None` once `go_on(i)` says
    /// stop before capture i. Without degradation every capture is the same image, and
    /// it is drawn once.
    fn mean_grey(
        &mut self,
        view: &View<'_>,
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Gray>, FeatureLoss> {
        if !go_on(0) {
            return Ok(None);
        }
        let drawn = self.drawn(view)?;
        if n <= 1 || self.degradation.is_none() {
            return Ok(Some(self.degraded(drawn)));
        }
        let mut sum = self.degraded(drawn.clone());
        for i in 1..n {
            if !go_on(i) {
                return Ok(None);
            }
            let next = self.degraded(drawn.clone());
            for (s, v) in sum.data_mut().iter_mut().zip(next.data()) {
                *s += v;
            }
        }
        let k = n as f32;
        for s in sum.data_mut() {
            *s /= k;
        }
        Ok(Some(sum))
    }

    /// Build the run's front end on the reference image `grey`, seen from `t_wc`, and the
    /// teaching one as its copy.
    fn build_front_ends(&mut self, grey: &Gray, t_wc: &Isometry3<f64>) -> Result<(), FeatureLoss> {
        let region = self.outline(t_wc);
        let run = (self.factory)(grey, &region).map_err(|e| self.lost(e))?;
        self.teach = Some(run.boxed_clone());
        self.run = Some(run);
        Ok(())
    }

    /// Track `grey`, seen from `t_wc`, with the run's front end, first building the front
    /// ends on it when none is built yet (it is then the reference image).
    fn measure(&mut self, grey: &Gray, t_wc: &Isometry3<f64>) -> Result<Observation, FeatureLoss> {
        // Built once (both together): after the run's was handed to the servo, an image is
        // refused rather than taken for a new reference.
        if self.teach.is_none() {
            self.build_front_ends(grey, t_wc)?;
        }
        self.track_grey(grey, false)
    }

    /// The picture's outline in the image of a camera at `t_wc`, through the lens.
    fn outline(&self, t_wc: &Isometry3<f64>) -> Vec<Point2<f64>> {
        self.outline_world
            .iter()
            .filter_map(|p| {
                let q = t_wc.inverse_transform_point(p);
                (q.z > 0.0).then(|| {
                    self.intrinsics
                        .distorted_pixel_of_normalized(&(q.coords / q.z), &self.distortion)
                })
            })
            .collect()
    }

    fn lost(&self, source: TrackError) -> FeatureLoss {
        FeatureLoss::Tracking {
            front_end: self.name,
            source,
        }
    }

    /// Track `view` with the run's (`teaching` false) or the teaching front end.
    fn track(&mut self, view: &View<'_>, teaching: bool) -> Result<Observation, FeatureLoss> {
        let grey = self.grey(view)?;
        self.track_grey(&grey, teaching)
    }

    /// Track the image `grey` with the run's (`teaching` false) or the teaching front end.
    fn track_grey(&mut self, grey: &Gray, teaching: bool) -> Result<Observation, FeatureLoss> {
        let handed_over = self.teach.is_some();
        let front_end = if teaching {
            &mut self.teach
        } else {
            &mut self.run
        };
        let Some(front_end) = front_end.as_mut() else {
            let reason = match handed_over {
                true => "the run's front end was handed to the servo, which measures the run",
                false => "no reference image was measured first",
            };
            return Err(FeatureLoss::Tracking {
                front_end: self.name,
                source: TrackError::Reference {
                    reason: reason.into(),
                },
            });
        };
        let measured = front_end.track(grey, None);
        measured.map(Observation::Picture).map_err(|e| self.lost(e))
    }
}

impl FeatureSource for RenderedPicture {
    /// The first call builds the front ends on the reference image; every call then tracks
    /// the view with the run's front end.
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        let grey = self.grey(view)?;
        self.measure(&grey, &view.t_wc)
    }

    /// The mean of `n` degraded images of `view` tracked once; the first call builds the
    /// front ends on it (the reference image is then the mean of its captures).
    fn observe_mean(
        &mut self,
        view: &View<'_>,
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        let Some(grey) = self.mean_grey(view, n, go_on)? else {
            return Ok(None);
        };
        self.measure(&grey, &view.t_wc).map(Some)
    }

    /// The teaching front end carried along `path` on single images, then the mean of
    /// `n` images at its end tracked once.
    fn observe_taught_mean(
        &mut self,
        path: &[Isometry3<f64>],
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        let Some((end, before)) = path.split_last() else {
            return Err(FeatureLoss::OutOfView { id: 0 });
        };
        for pose in before {
            self.track(&View::target_only(*pose), true)?;
        }
        let Some(grey) = self.mean_grey(&View::target_only(*end), n, go_on)? else {
            return Ok(None);
        };
        self.track_grey(&grey, true).map(Some)
    }

    fn averages_images(&self) -> bool {
        true
    }

    fn observe_taught(&mut self, path: &[Isometry3<f64>]) -> Result<Observation, FeatureLoss> {
        let mut last = Err(FeatureLoss::OutOfView { id: 0 });
        for pose in path {
            last = Ok(self.track(&View::target_only(*pose), true)?);
        }
        last
    }

    fn carry(&mut self, path: &[Isometry3<f64>]) -> Result<(), FeatureLoss> {
        for pose in path {
            self.track(&View::target_only(*pose), false)?;
        }
        Ok(())
    }

    /// The run's front end, in the state the set-up left it (`None` before the reference
    /// image was measured); the teaching one stays.
    fn take_front_end(&mut self, _reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        self.run.take()
    }

    /// The camera's grey image of `view` (drawn whole, degraded) tracked by `front_end`.
    fn observe_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        let grey = self.grey(view)?;
        front_end
            .track(&grey, None)
            .map(Observation::Picture)
            .map_err(|source| FeatureLoss::Tracking {
                front_end: front_end.name(),
                source,
            })
    }

    fn render_seconds(&self) -> f64 {
        self.render_seconds
    }

    fn keep_images(&mut self, keep: bool) {
        self.keep = keep;
        if !keep {
            self.last = None;
        }
    }

    /// The last single (not averaged) image tracked, degraded, as 8-bit RGBA.
    fn last_image(&self) -> Option<&image::RgbaImage> {
        self.last.as_ref()
    }
}
