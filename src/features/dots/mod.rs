//! The dot detector as a front end: the same [`FrontEnd`] interface as the picture
//! trackers, so that a servo owns whichever front end it runs and hands it images alone.
//!
//! A dot pattern's features are its dots in id order. The detector looks first in windows
//! around the dots of the previous image (the regions it will read, which a renderer may
//! draw alone: [`FrontEnd::regions`]) and then, when any window fails, in the whole image.
//! The [`Measurement`] it returns pairs each dot's pixel in the reference image F* with its
//! pixel now; it estimates no homography itself.

use image::RgbaImage;

use super::front_end::{Drawn, FrontEnd, Measurement, Quality, TrackError};
use super::raster::Gray;
use super::{FeatureDetector, FeatureError, Features};
use crate::na::{Matrix3, Point2};
use crate::pattern::Target;

/// The dot detector over one dot pattern, with the reference image's dot pixels.
#[derive(Debug, Clone)]
pub struct DotsFrontEnd {
    detector: FeatureDetector,
    target: Target,
    reference: Vec<Point2<f64>>,
    windows_first: bool,
}

impl DotsFrontEnd {
    /// A front end detecting `target`'s dots with `detector` (its settings, lens and
    /// tracking state as they are), the dots of F* at `reference`. With `windows_first`
    /// each image is searched in the tracked windows before the whole image; without, the
    /// whole image is searched every time (as the simulated camera does for a degraded
    /// image, whose noise covers the whole frame).
    pub fn new(
        detector: FeatureDetector,
        target: Target,
        reference: Vec<Point2<f64>>,
        windows_first: bool,
    ) -> Self {
        Self {
            detector,
            target,
            reference,
            windows_first,
        }
    }

    /// A front end built on the reference image: its dots, found in the whole image, are
    /// the reference pixels. Fails naming what the detector found when not every dot is
    /// seen.
    pub fn on_reference(
        mut detector: FeatureDetector,
        target: Target,
        reference_image: &RgbaImage,
    ) -> Result<Self, TrackError> {
        let found = detector
            .detect_full(reference_image, &target)
            .map_err(|e| TrackError::Reference {
                reason: format!("the dots are not all found in the reference image: {e}"),
            })?;
        Ok(Self::new(detector, target, found.pixels, true))
    }

    /// The same front end with the dots of F* at `reference`.
    pub fn with_reference(mut self, reference: Vec<Point2<f64>>) -> Self {
        self.reference = reference;
        self
    }

    /// Detect through a lens: the detector's bias correction follows `distortion` of a
    /// camera with `intrinsics`.
    pub fn set_lens(
        &mut self,
        intrinsics: crate::camera::Intrinsics,
        distortion: crate::camera::Distortion,
    ) {
        self.detector.set_lens(intrinsics, distortion);
    }

    /// Search the tracked windows before the whole image (`true`), or always the whole
    /// image.
    pub fn set_windows_first(&mut self, windows_first: bool) {
        self.windows_first = windows_first;
    }

    /// The detector, with its tracking state.
    pub fn detector(&self) -> &FeatureDetector {
        &self.detector
    }

    /// The dot pattern.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The dots' pixels in the reference image F*, by id.
    pub fn reference(&self) -> &[Point2<f64>] {
        &self.reference
    }

    /// The dots of `image`: in the tracked windows first (when so configured), then in
    /// the whole image.
    pub fn detect(&mut self, image: &RgbaImage) -> Result<Features, FeatureError> {
        if self.windows_first {
            if let Some(found) = self.detector.detect_tracked(image, &self.target) {
                return Ok(found);
            }
        }
        self.detector.detect_full(image, &self.target)
    }

    fn measurement(&self, found: Features) -> Measurement {
        let n = found.pixels.len();
        Measurement {
            reference: self.reference.clone(),
            current: found.pixels,
            homography: None,
            quality: Quality {
                points: n,
                inliers: n,
                area_px: super::front_end::hull_area(&self.reference),
                ..Quality::default()
            },
        }
    }
}

/// The detector's refusal as a front end's: every dot is needed.
fn lost(e: FeatureError) -> TrackError {
    TrackError::Dots(e)
}

impl FrontEnd for DotsFrontEnd {
    fn name(&self) -> &'static str {
        "dots"
    }

    /// A grey image, written back to 8-bit grey levels (rounded) for the detector.
    fn track(
        &mut self,
        image: &Gray,
        prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError> {
        let rgba = rgba_of_grey(image);
        self.track_rgba(&rgba, prediction)
    }

    /// The detector reads the colour image itself (dot identity is by colour).
    fn track_rgba(
        &mut self,
        image: &RgbaImage,
        _prediction: Option<&Matrix3<f64>>,
    ) -> Result<Measurement, TrackError> {
        let found = self.detect(image).map_err(lost)?;
        Ok(self.measurement(found))
    }

    /// The tracked windows alone ([`Drawn::Regions`]: the rest of the image may be older),
    /// or the whole image alone ([`Drawn::Whole`]: drawn after the windows failed).
    fn track_drawn(&mut self, image: &RgbaImage, drawn: Drawn) -> Result<Measurement, TrackError> {
        let found = match drawn {
            Drawn::Regions => self
                .detector
                .detect_tracked(image, &self.target)
                .ok_or_else(|| TrackError::Diverged {
                    reason: "the dots were not all found in their tracked windows".into(),
                })?,
            Drawn::Whole => self
                .detector
                .detect_full(image, &self.target)
                .map_err(lost)?,
        };
        Ok(self.measurement(found))
    }

    /// The tracked windows (inclusive pixel corners) the next image is searched in first;
    /// `None` when the whole image will be read.
    fn regions(&self, width: u32, height: u32) -> Option<Vec<[u32; 4]>> {
        if !self.windows_first {
            return None;
        }
        self.detector.tracked_windows(&self.target, width, height)
    }

    fn boxed_clone(&self) -> Box<dyn FrontEnd> {
        Box::new(self.clone())
    }
}

/// An RGBA image whose three channels hold `grey`'s values rounded to 8 bits.
fn rgba_of_grey(grey: &Gray) -> RgbaImage {
    let (w, h) = (grey.width() as u32, grey.height() as u32);
    let mut out = RgbaImage::new(w, h);
    for (px, v) in out.pixels_mut().zip(grey.data()) {
        let g = v.round().clamp(0.0, 255.0) as u8;
        *px = image::Rgba([g, g, g, 255]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureConfig;
    use crate::pattern::PatternKind;

    /// A blank image holds no dots: the reference is refused and a frame is refused, each
    /// with the detector's reason, and no windows are offered without a track. (Detection
    /// on rendered dots is tested with the renderer, in `tests/servo_images.rs`.)
    #[test]
    fn a_blank_image_is_refused_with_the_detectors_reason() {
        let target = Target::new(crate::na::Isometry3::identity(), PatternKind::FourDots);
        let detector = FeatureDetector::new(FeatureConfig::default()).unwrap();
        let blank = RgbaImage::from_pixel(64, 48, image::Rgba([255, 255, 255, 255]));
        let err = DotsFrontEnd::on_reference(detector.clone(), target.clone(), &blank)
            .expect_err("a blank image has no dots");
        assert!(err.to_string().contains("reference image"), "{err}");
        let mut fe = DotsFrontEnd::new(detector, target, vec![Point2::origin(); 4], true);
        let err = fe.track_rgba(&blank, None).unwrap_err();
        assert!(err.to_string().contains("dots were not all found"), "{err}");
        assert!(fe.regions(64, 48).is_none());
    }
}
