//! What a real camera does to the picture before the detector sees it: the lens's
//! point-spread (Gaussian blur) and the sensor's intensity noise. Seeded, so a run is
//! repeatable; pure image operations, no simulation state.
//!
//! Dropped frames, latency and pixel noise on detected centres act on measurements, not
//! pictures, and live with the loop (`sim`).

use image::RgbaImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Blur then noise, applied to every rendered camera image.
#[derive(Debug, Clone)]
pub struct Degradation {
    /// σ of the Gaussian point-spread, pixels (0 = sharp).
    blur_px: f64,
    /// σ of the intensity noise as a fraction of full scale (0 = none).
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
}

impl Degradation {
    /// A perfect camera: the picture is left as rendered.
    pub fn none() -> Self {
        Self::new(0.0, 0.0, 0)
    }

    /// Gaussian blur of σ = `blur_px` pixels, then Gaussian intensity noise of σ =
    /// `image_noise` × full scale on every pixel (one draw per pixel, added to R, G and B
    /// alike: a grey-level sensor), drawn from `seed`. Non-positive or non-finite values
    /// mean none.
    pub fn new(blur_px: f64, image_noise: f64, seed: u64) -> Self {
        let noise = (image_noise.is_finite() && image_noise > 0.0)
            .then(|| Normal::new(0.0, image_noise * 255.0).ok())
            .flatten();
        Self {
            blur_px: if blur_px.is_finite() && blur_px > 0.0 {
                blur_px
            } else {
                0.0
            },
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x696d_6167_655f_6e6f),
        }
    }

    /// Whether this leaves pictures untouched.
    pub fn is_none(&self) -> bool {
        self.blur_px == 0.0 && self.noise.is_none()
    }

    /// Degrade `img` in place.
    pub fn apply(&mut self, img: &mut RgbaImage) {
        if self.blur_px > 0.0 {
            *img = imageproc::filter::gaussian_blur_f32(img, self.blur_px as f32);
        }
        if let Some(n) = &self.noise {
            for px in img.pixels_mut() {
                let d = n.sample(&mut self.rng);
                for c in &mut px.0[..3] {
                    *c = (*c as f64 + d).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc() -> RgbaImage {
        RgbaImage::from_fn(64, 64, |x, y| {
            let (dx, dy) = (x as f64 - 31.5, y as f64 - 31.5);
            let v = if dx * dx + dy * dy < 100.0 { 0 } else { 255 };
            image::Rgba([v, v, v, 255])
        })
    }

    #[test]
    fn noise_has_the_requested_spread_and_is_seeded() {
        let grey = RgbaImage::from_pixel(200, 200, image::Rgba([128, 128, 128, 255]));
        let mut a = grey.clone();
        Degradation::new(0.0, 0.02, 7).apply(&mut a);
        let d: Vec<f64> = a.pixels().map(|p| p.0[0] as f64 - 128.0).collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        // σ = 0.02 × 255 = 5.1 levels (rounding adds 1/12 in variance).
        assert!(mean.abs() < 0.1, "{mean}");
        assert!(
            (sd - (5.1f64.powi(2) + 1.0 / 12.0).sqrt()).abs() < 0.1,
            "{sd}"
        );
        let mut b = grey.clone();
        Degradation::new(0.0, 0.02, 7).apply(&mut b);
        assert_eq!(a, b, "same seed, same noise");
        assert!(a
            .pixels()
            .all(|p| p.0[0] == p.0[1] && p.0[1] == p.0[2] && p.0[3] == 255));
    }

    #[test]
    fn blur_spreads_an_edge_and_keeps_the_mean() {
        let sharp = disc();
        let mut blurred = sharp.clone();
        Degradation::new(1.0, 0.0, 0).apply(&mut blurred);
        let sum = |i: &RgbaImage| i.pixels().map(|p| p.0[0] as f64).sum::<f64>();
        assert!((sum(&sharp) - sum(&blurred)).abs() / sum(&sharp) < 2e-3);
        // The disc's centre stays dark, the far background white, the edge turns grey.
        assert_eq!(blurred.get_pixel(31, 31).0[0], 0);
        assert_eq!(blurred.get_pixel(2, 2).0[0], 255);
        let edge = blurred.get_pixel(41, 31).0[0];
        assert!(edge > 20 && edge < 235, "{edge}");
        let mut same = sharp.clone();
        Degradation::none().apply(&mut same);
        assert_eq!(same, sharp);
    }
}
