//! The rendered feature source: the wgpu camera view of the target, the dot detector on
//! it, and optional seeded pixel noise on the detected centres.

use crate::camera::Intrinsics;
use crate::features::{FeatureConfig, FeatureDetector};
use crate::na::{Isometry3, Point2};
use crate::render::{RenderConfig, Renderer};
use crate::target::Target;

use super::runner::RunError;
use super::source::{FeatureLoss, FeatureSource};
use crate::outcome::Stage;

/// Renders the camera view and detects the dots.
pub struct RenderedFeatures {
    pub(crate) renderer: Renderer,
    detector: FeatureDetector,
    target: Target,
    intrinsics: Intrinsics,
    last_image: Option<image::RgbaImage>,
    render_seconds: f64,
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
        let detector = FeatureDetector::new(FeatureConfig::default())
            .map_err(|e| RunError::Setup(format!("feature detector: {e}")))?;
        Ok(Self {
            renderer,
            detector,
            target,
            intrinsics,
            last_image: None,
            render_seconds: 0.0,
        })
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> String {
        self.renderer.adapter_info()
    }

    /// The last rendered camera image.
    pub fn last_image(&self) -> Option<&image::RgbaImage> {
        self.last_image.as_ref()
    }

    /// The renderer (for outside views).
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }
}

impl FeatureSource for RenderedFeatures {
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let t0 = std::time::Instant::now();
        let rendered = self
            .renderer
            .render_camera(&self.intrinsics, t_wc)
            .map_err(|e| FeatureLoss::failed(Stage::Render, e.to_string()));
        self.render_seconds += t0.elapsed().as_secs_f64();
        let img = rendered?;
        let found = self.detector.detect(&img, &self.target);
        self.last_image = Some(img);
        found
            .map(|f| f.pixels)
            .map_err(|e| FeatureLoss::lost(e.to_string()))
    }

    fn render_seconds(&self) -> f64 {
        self.render_seconds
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
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        use rand_distr::Distribution;
        let mut px = self.inner.observe(t_wc)?;
        if let Some(n) = &self.noise.noise {
            for p in &mut px {
                p.x += n.sample(&mut self.noise.rng);
                p.y += n.sample(&mut self.noise.rng);
            }
        }
        Ok(px)
    }

    fn render_seconds(&self) -> f64 {
        self.inner.render_seconds
    }
}
