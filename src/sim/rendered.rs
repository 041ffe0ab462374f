//! The rendered feature source: the wgpu camera view of the target, the dot detector on
//! it, and optional seeded pixel noise on the detected centres.
//!
//! The detector is a front end ([`DotsFrontEnd`]): the source keeps its own for the set-up's
//! images and hands a copy to the servo, which measures the run's frames with it
//! ([`FeatureSource::observe_with`]). While it tracks the dots, a frame draws and reads back
//! only the regions it asks for ([`FrontEnd::regions`]: the windows it will look in), into
//! one image kept between frames; the pixels there are the ones a whole frame has, so the
//! result is the whole frame's. When the tracked search fails, the whole frame is drawn and
//! searched ([`Drawn`]). A degraded camera
//! ([`crate::sensor::Degradation`]: intensity noise, blur) always draws whole frames, so
//! that the blur never reads pixels of an older frame.
//! Through a lens ([`RenderedFeatures::with_distortion`]) the renderer draws the true
//! distortion and the detector's bias correction follows it.
//!
//! When some of the arm's visuals are in the field of view ([`crate::occlusion`]), the
//! frame is drawn whole with them, depth-tested, so a link in front of the lens covers the
//! dots behind it; if the detector then fails and the link hides dots, the loss is an
//! occlusion naming the link and the dots. (The links are drawn through the pinhole: with a
//! lens, only the target is distorted.)

use crate::camera::{Distortion, Intrinsics};
use crate::control::Observation;
use crate::features::dots::DotsFrontEnd;
use crate::features::front_end::{Drawn, FrontEnd, TrackError};
use crate::features::{FeatureConfig, FeatureDetector};
use crate::na::{Isometry3, Point2};
use crate::occlusion::Occlusion;
use crate::pattern::Target;
use crate::render::MeshDraw;
use crate::render::{PixelRect, RenderConfig, RenderError, Renderer};
use crate::robot::VisualInstance;

use super::runner::RunError;
use super::source::{FeatureLoss, FeatureSource, View};
use crate::sensor::Degradation;

/// Renders the camera view and detects the dots.
pub struct RenderedFeatures {
    camera: DotCamera,
    /// The dot detector as a front end: the set-up's own, measuring the reference and
    /// desired images (the run's is a copy the servo owns: [`FeatureSource::take_front_end`]).
    dots: DotsFrontEnd,
}

/// The camera of [`RenderedFeatures`]: the renderer, the frame buffer it draws into and
/// what the lens and the sensor do, without the detector that reads the frames.
struct DotCamera {
    renderer: Renderer,
    target: Target,
    intrinsics: Intrinsics,
    /// The frame buffer, reused; outside the tracked windows it may hold older frames.
    image: image::RgbaImage,
    /// What the camera does to each picture before detection.
    degradation: Degradation,
    /// Wall time spent rendering so far, seconds.
    render_seconds: f64,
    /// The field of view, for the arm's visuals that may hide dots.
    occlusion: Occlusion,
}

impl RenderedFeatures {
    /// A renderer for `target` seen through `intrinsics` with `samples` anti-aliasing.
    pub fn new(target: Target, intrinsics: Intrinsics, samples: u32) -> Result<Self, RunError> {
        let config = RenderConfig {
            width: intrinsics.width,
            height: intrinsics.height,
            samples: samples.max(1),
            ..RenderConfig::default()
        };
        let mut renderer = Renderer::new(&config)?;
        renderer.set_target(&target)?;
        let detector =
            FeatureDetector::new(FeatureConfig::default()).map_err(RunError::Detector)?;
        let occlusion = Occlusion::new(&intrinsics, &Distortion::default(), config.near);
        let dots = DotsFrontEnd::new(detector, target.clone(), Vec::new(), true);
        let camera = DotCamera {
            occlusion,
            renderer,
            target,
            intrinsics,
            image: image::RgbaImage::new(0, 0),
            degradation: Degradation::none(),
            render_seconds: 0.0,
        };
        Ok(Self { camera, dots })
    }

    /// The same source with a degraded camera (intensity noise, blur).
    pub fn with_degradation(mut self, degradation: Degradation) -> Self {
        self.dots.set_windows_first(degradation.is_none());
        self.camera.degradation = degradation;
        self
    }

    /// The same source seen through a lens with `distortion` (the true camera's): the
    /// renderer draws the dots where the lens puts them, and the detector's bias correction
    /// follows the lens, so the detections estimate A distort(m) of each dot centre.
    pub fn with_distortion(mut self, distortion: Distortion) -> Result<Self, RunError> {
        let camera = &mut self.camera;
        camera.renderer.set_distortion(distortion)?;
        self.dots.set_lens(camera.intrinsics, distortion);
        camera.occlusion = Occlusion::new(&camera.intrinsics, &distortion, camera.renderer.near());
        Ok(self)
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> String {
        self.camera.renderer.adapter_info()
    }

    /// The picture of `view` as this source draws it (the arm's visuals in view included),
    /// before the camera's degradation; a fresh image.
    pub fn camera_image(&mut self, view: &View<'_>) -> Result<image::RgbaImage, RenderError> {
        let intr = self.camera.intrinsics;
        self.camera_image_at(&intr, view)
    }

    /// [`RenderedFeatures::camera_image`] through `intrinsics` instead of the camera's: the
    /// same view at another size when they have the camera's field of view (a smaller
    /// picture of the same scene, for an animation).
    pub fn camera_image_at(
        &mut self,
        intrinsics: &Intrinsics,
        view: &View<'_>,
    ) -> Result<image::RgbaImage, RenderError> {
        let camera = &mut self.camera;
        let occluders = camera.occlusion.in_view(&view.t_wc, view.visuals);
        let draws: Vec<MeshDraw<'_>> = occluders.iter().map(|v| MeshDraw::from(*v)).collect();
        let mut image = image::RgbaImage::new(0, 0);
        camera
            .renderer
            .render_camera_among(intrinsics, &view.t_wc, &draws, &mut image)?;
        Ok(image)
    }

    /// The renderer (for outside views).
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.camera.renderer
    }
}

impl FeatureSource for RenderedFeatures {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        self.observe_dots(view).map(Observation::Dots)
    }

    fn render_seconds(&self) -> f64 {
        self.camera.render_seconds
    }

    /// The frame buffer the detector read: the tracked windows drawn into it when it
    /// found the dots there (older frames outside them), else the whole frame.
    fn last_image(&self) -> Option<&image::RgbaImage> {
        Some(&self.camera.image)
    }

    /// A copy of the set-up's detector, in its present tracking state, with the dots of
    /// F* at `reference`.
    fn take_front_end(&mut self, reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        let dots = self.dots.clone().with_reference(reference.to_vec());
        Some(Box::new(dots))
    }

    fn observe_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        self.camera
            .observe_dots_with(view, front_end)
            .map(Observation::Dots)
    }
}

/// A front end's refusal of the dots as a feature loss: the detector's own error when the
/// dots front end reports one.
fn dots_loss(front_end: &dyn FrontEnd, e: TrackError) -> FeatureLoss {
    match e {
        TrackError::Dots(e) => FeatureLoss::Undetected(e),
        source => FeatureLoss::Tracking {
            front_end: front_end.name(),
            source,
        },
    }
}

impl RenderedFeatures {
    /// The dots' pixels in `view`, measured by the set-up's own detector.
    fn observe_dots(&mut self, view: &View<'_>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        self.camera.observe_dots_with(view, &mut self.dots)
    }
}

impl DotCamera {
    /// The dots' pixels in `view` measured by `front_end`: the regions it reads (the
    /// tracked windows) drawn and searched first, then the whole frame.
    fn observe_dots_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let t_wc = &view.t_wc;
        let occluders = self.occlusion.in_view(t_wc, view.visuals);
        if !occluders.is_empty() {
            return self.observe_among(t_wc, &occluders, front_end);
        }
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let mut whole = false;
        if let Some(windows) = front_end.regions(w, h) {
            let rects: Vec<PixelRect> = windows
                .iter()
                .map(|b| PixelRect::from_corners(b[0], b[1], b[2], b[3]))
                .collect();
            let partial = self.render(t_wc, Some(&rects))?;
            if let Ok(m) = front_end.track_drawn(&self.image, Drawn::Regions) {
                return Ok(m.current);
            }
            whole = !partial;
        }
        if !whole {
            self.render(t_wc, None)?;
            self.degradation.apply(&mut self.image);
        }
        front_end
            .track_drawn(&self.image, Drawn::Whole)
            .map(|m| m.current)
            .map_err(|e| dots_loss(front_end, e))
    }

    /// The view with some of the arm's visuals in it: the whole frame drawn with them and
    /// measured by `front_end` (the tracked windows first, then the whole image). A failure
    /// where the visuals hide dots is an occlusion.
    fn observe_among(
        &mut self,
        t_wc: &Isometry3<f64>,
        occluders: &[&VisualInstance],
        front_end: &mut dyn FrontEnd,
    ) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let draws: Vec<MeshDraw<'_>> = occluders.iter().map(|v| MeshDraw::from(*v)).collect();
        let t0 = std::time::Instant::now();
        let drawn =
            self.renderer
                .render_camera_among(&self.intrinsics, t_wc, &draws, &mut self.image);
        self.render_seconds += t0.elapsed().as_secs_f64();
        drawn.map_err(FeatureLoss::Render)?;
        self.degradation.apply(&mut self.image);
        let measured = front_end.track_rgba(&self.image, None);
        measured.map(|m| m.current).map_err(|e| {
            // The detector failed with links in view: look closer than the coarse
            // test before calling the loss anything but an occlusion.
            let mut hidden = self.occlusion.hidden_dots(t_wc, &self.target, occluders);
            if hidden.is_empty() {
                hidden = self
                    .occlusion
                    .hidden_dots_fine(t_wc, &self.target, occluders);
            }
            match (hidden.is_empty(), e) {
                (true, e) => dots_loss(front_end, e),
                (false, TrackError::Dots(e)) => FeatureLoss::Occluded {
                    hidden,
                    detector: Some(e),
                },
                (false, _) => FeatureLoss::Occluded {
                    hidden,
                    detector: None,
                },
            }
        })
    }

    /// Draw (the `rects` of) the camera view into the kept image; timed as rendering.
    fn render(
        &mut self,
        t_wc: &Isometry3<f64>,
        rects: Option<&[PixelRect]>,
    ) -> Result<bool, FeatureLoss> {
        let t0 = std::time::Instant::now();
        let drawn = self
            .renderer
            .render_camera_into(&self.intrinsics, t_wc, rects, &mut self.image)
            .map_err(FeatureLoss::Render);
        self.render_seconds += t0.elapsed().as_secs_f64();
        drawn
    }
}

/// Seeded Gaussian pixel noise added on top of detected features.
pub(crate) struct ProjectedNoise {
    noise: Option<rand_distr::Normal<f64>>,
    rng: rand_chacha::ChaCha8Rng,
}

impl ProjectedNoise {
    pub(crate) fn new(sigma: f64, seed: u64) -> Self {
        use rand::SeedableRng;
        Self {
            noise: (sigma > 0.0)
                .then(|| rand_distr::Normal::new(0.0, sigma).ok())
                .flatten(),
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// `px` with the next draws added, x then y of each pixel in turn.
    fn added(&mut self, mut px: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
        use rand_distr::Distribution;
        if let Some(n) = &self.noise {
            for p in &mut px {
                p.x += n.sample(&mut self.rng);
                p.y += n.sample(&mut self.rng);
            }
        }
        px
    }
}

/// [`RenderedFeatures`] with seeded Gaussian noise on the detected centres.
pub(crate) struct NoisyRendered {
    pub(crate) inner: RenderedFeatures,
    pub(crate) noise: ProjectedNoise,
}

impl FeatureSource for NoisyRendered {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        let px = self.inner.observe_dots(view)?;
        Ok(Observation::Dots(self.noise.added(px)))
    }

    fn take_front_end(&mut self, reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        self.inner.take_front_end(reference)
    }

    /// The dots measured by `front_end`, then the noise added to their centres.
    fn observe_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        let px = self.inner.camera.observe_dots_with(view, front_end)?;
        Ok(Observation::Dots(self.noise.added(px)))
    }

    fn render_seconds(&self) -> f64 {
        self.inner.render_seconds()
    }

    /// The frame buffer the detector read (before the noise added to its centres).
    fn last_image(&self) -> Option<&image::RgbaImage> {
        self.inner.last_image()
    }
}
