//! The rendered feature source: the wgpu camera view of the target, the dot detector on
//! it, and optional seeded pixel noise on the detected centres.
//!
//! While the detector tracks the dots, a frame draws and reads back only the windows it will
//! look in ([`FeatureDetector::tracked_windows`]), into one image kept between frames; the
//! pixels there are the ones a whole frame has, so the result is the whole frame's. When
//! the tracked search fails, the whole frame is drawn and searched. A degraded camera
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
    pub(crate) renderer: Renderer,
    detector: FeatureDetector,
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
        Ok(Self {
            occlusion,
            renderer,
            detector,
            target,
            intrinsics,
            image: image::RgbaImage::new(0, 0),
            degradation: Degradation::none(),
            render_seconds: 0.0,
        })
    }

    /// The same source with a degraded camera (intensity noise, blur).
    pub fn with_degradation(mut self, degradation: Degradation) -> Self {
        self.degradation = degradation;
        self
    }

    /// The same source seen through a lens with `distortion` (the true camera's): the
    /// renderer draws the dots where the lens puts them, and the detector's bias correction
    /// follows the lens, so the detections estimate A distort(m) of each dot centre.
    pub fn with_distortion(mut self, distortion: Distortion) -> Result<Self, RunError> {
        self.renderer.set_distortion(distortion)?;
        self.detector.set_lens(self.intrinsics, distortion);
        self.occlusion = Occlusion::new(&self.intrinsics, &distortion, self.renderer.near());
        Ok(self)
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> String {
        self.renderer.adapter_info()
    }

    /// The picture of `view` as this source draws it (the arm's visuals in view included),
    /// before the camera's degradation; a fresh image.
    pub fn camera_image(&mut self, view: &View<'_>) -> Result<image::RgbaImage, RenderError> {
        let intr = self.intrinsics;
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
        let occluders = self.occlusion.in_view(&view.t_wc, view.visuals);
        let draws: Vec<MeshDraw<'_>> = occluders.iter().map(|v| MeshDraw::from(*v)).collect();
        let mut image = image::RgbaImage::new(0, 0);
        self.renderer
            .render_camera_among(intrinsics, &view.t_wc, &draws, &mut image)?;
        Ok(image)
    }

    /// The renderer (for outside views).
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }
}

impl FeatureSource for RenderedFeatures {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        self.observe_dots(view).map(Observation::Dots)
    }

    fn render_seconds(&self) -> f64 {
        self.render_seconds
    }

    /// The frame buffer the detector read: the tracked windows drawn into it when it
    /// found the dots there (older frames outside them), else the whole frame.
    fn last_image(&self) -> Option<&image::RgbaImage> {
        Some(&self.image)
    }
}

impl RenderedFeatures {
    /// The dot detector and the target, as a front end of their own in the detector's
    /// present state, the reference image's dots at `reference`. It searches the tracked
    /// windows first, as this source does, only when the camera does not degrade its
    /// images.
    pub(crate) fn into_front_end(
        self,
        reference: Vec<Point2<f64>>,
    ) -> crate::features::dots::DotsFrontEnd {
        let windows_first = self.degradation.is_none();
        crate::features::dots::DotsFrontEnd::new(
            self.detector,
            self.target,
            reference,
            windows_first,
        )
    }
}

impl RenderedFeatures {
    /// The dots' pixels in `view`: the tracked windows drawn and searched first, then the
    /// whole frame.
    fn observe_dots(&mut self, view: &View<'_>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let t_wc = &view.t_wc;
        let occluders = self.occlusion.in_view(t_wc, view.visuals);
        if !occluders.is_empty() {
            return self.observe_among(t_wc, &occluders);
        }
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let mut whole = false;
        let windows = if self.degradation.is_none() {
            self.detector.tracked_windows(&self.target, w, h)
        } else {
            None
        };
        if let Some(windows) = windows {
            let rects: Vec<PixelRect> = windows
                .iter()
                .map(|b| PixelRect::from_corners(b[0], b[1], b[2], b[3]))
                .collect();
            let partial = self.render(t_wc, Some(&rects))?;
            if let Some(f) = self.detector.detect_tracked(&self.image, &self.target) {
                return Ok(f.pixels);
            }
            whole = !partial;
        }
        if !whole {
            self.render(t_wc, None)?;
            self.degradation.apply(&mut self.image);
        }
        self.detector
            .detect_full(&self.image, &self.target)
            .map(|f| f.pixels)
            .map_err(FeatureLoss::Undetected)
    }

    /// The view with some of the arm's visuals in it: the whole frame drawn with them, the
    /// tracked windows searched first, then the whole image. A failure where the visuals
    /// hide dots is an occlusion.
    fn observe_among(
        &mut self,
        t_wc: &Isometry3<f64>,
        occluders: &[&VisualInstance],
    ) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let draws: Vec<MeshDraw<'_>> = occluders.iter().map(|v| MeshDraw::from(*v)).collect();
        let t0 = std::time::Instant::now();
        let drawn =
            self.renderer
                .render_camera_among(&self.intrinsics, t_wc, &draws, &mut self.image);
        self.render_seconds += t0.elapsed().as_secs_f64();
        drawn.map_err(FeatureLoss::Render)?;
        self.degradation.apply(&mut self.image);
        if self.degradation.is_none() {
            if let Some(f) = self.detector.detect_tracked(&self.image, &self.target) {
                return Ok(f.pixels);
            }
        }
        self.detector
            .detect_full(&self.image, &self.target)
            .map(|f| f.pixels)
            .map_err(|e| {
                // The detector failed with links in view: look closer than the coarse
                // test before calling the loss anything but an occlusion.
                let mut hidden = self.occlusion.hidden_dots(t_wc, &self.target, occluders);
                if hidden.is_empty() {
                    hidden = self
                        .occlusion
                        .hidden_dots_fine(t_wc, &self.target, occluders);
                }
                if hidden.is_empty() {
                    FeatureLoss::Undetected(e)
                } else {
                    FeatureLoss::Occluded {
                        hidden,
                        detector: Some(e),
                    }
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
}

/// [`RenderedFeatures`] with seeded Gaussian noise on the detected centres.
pub(crate) struct NoisyRendered {
    pub(crate) inner: RenderedFeatures,
    pub(crate) noise: ProjectedNoise,
}

impl FeatureSource for NoisyRendered {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        use rand_distr::Distribution;
        let mut px = self.inner.observe_dots(view)?;
        if let Some(n) = &self.noise.noise {
            for p in &mut px {
                p.x += n.sample(&mut self.noise.rng);
                p.y += n.sample(&mut self.noise.rng);
            }
        }
        Ok(Observation::Dots(px))
    }

    fn render_seconds(&self) -> f64 {
        self.inner.render_seconds
    }

    /// The frame buffer the detector read (before the noise added to its centres).
    fn last_image(&self) -> Option<&image::RgbaImage> {
        self.inner.last_image()
    }
}
