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

/// The largest blur σ, px (`camera.blur_px` allows up to 20).
pub const MAX_BLUR_PX: f64 = 100.0;

/// Blur then noise, applied to every rendered camera image.
#[derive(Debug, Clone)]
pub struct Degradation {
    /// σ of the Gaussian point-spread, pixels (0 = sharp).
    blur_px: f64,
    /// σ of the intensity noise as a fraction of full scale (0 = none).
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
    /// The blur's rows pass, kept from image to image.
    rows: Vec<f32>,
    /// One image's noise draws, kept from image to image.
    draws: Vec<f64>,
}

impl Degradation {
    /// A perfect camera: the picture is left as rendered.
    pub fn none() -> Self {
        Self::new(0.0, 0.0, 0)
    }

    /// Gaussian blur of σ = `blur_px` pixels, then Gaussian intensity noise of σ =
    /// `image_noise` × full scale on every pixel (one draw per pixel, added to R, G and B
    /// alike: a grey-level sensor), drawn from `seed`. Non-positive or non-finite values
    /// mean none; a blur over [`MAX_BLUR_PX`] is that much (a kernel wider than any image
    /// would only cost time).
    pub fn new(blur_px: f64, image_noise: f64, seed: u64) -> Self {
        let noise = (image_noise.is_finite() && image_noise > 0.0)
            .then(|| Normal::new(0.0, image_noise * 255.0).ok())
            .flatten();
        Self {
            blur_px: if blur_px.is_finite() && blur_px > 0.0 {
                blur_px.min(MAX_BLUR_PX)
            } else {
                0.0
            },
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x696d_6167_655f_6e6f),
            rows: Vec::new(),
            draws: Vec::new(),
        }
    }

    /// Whether this leaves pictures untouched.
    pub fn is_none(&self) -> bool {
        self.blur_px == 0.0 && self.noise.is_none()
    }

    /// Degrade `img` in place.
    pub fn apply(&mut self, img: &mut RgbaImage) {
        if self.blur_px > 0.0 {
            gaussian_blur(img, self.blur_px as f32, &mut self.rows);
        }
        if let Some(n) = &self.noise {
            // The draws in pixel order on this thread (the seeded sequence), then their sums
            // row by row on the threads.
            self.draws.clear();
            let pixels = img.width() as usize * img.height() as usize;
            self.draws
                .extend((0..pixels).map(|_| n.sample(&mut self.rng)));
            let row_len = 4 * img.width() as usize;
            let draws = &self.draws;
            let dst: &mut [u8] = img;
            crate::parallel::rows_on_threads(
                crate::parallel::threads(),
                dst,
                row_len,
                |y0, out| {
                    let first = y0 * row_len / 4;
                    for (px, &d) in out.chunks_exact_mut(4).zip(&draws[first..]) {
                        for c in &mut px[..3] {
                            *c = grey_level(*c as f64 + d);
                        }
                    }
                },
            );
        }
    }
}

/// `x` rounded half away from zero and clamped to a grey level, 0 to 255:
/// `x.round().clamp(0.0, 255.0) as u8` for finite `x`, without the call to `round` that
/// the x86-64 baseline makes of it (the noise rounds every channel of every pixel), and
/// without branches. Exact: rounding commutes with clamping to whole bounds, and for
/// 0 ≤ x ≤ 255 the fraction x − ⌊x⌋ is exact in `f64`, so comparing it with ½ decides.
#[inline]
fn grey_level(x: f64) -> u8 {
    let x = x.clamp(0.0, 255.0);
    let floor = x as u32;
    (floor + u32::from(x - floor as f64 >= 0.5)) as u8
}

/// The normalised Gaussian kernel of σ = `sigma` px over the radius ⌈2σ⌉:
/// g(i) = exp(−i²/2σ²) / (√(2π) σ), divided by its sum.
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let radius = (2.0 * sigma).ceil() as usize;
    let g = |x: f32| {
        ((2.0 * std::f32::consts::PI).sqrt() * sigma).recip()
            * (-x.powi(2) / (2.0 * sigma.powi(2))).exp()
    };
    let mut kernel = vec![0.0; 2 * radius + 1];
    for i in 0..=radius {
        kernel[radius + i] = g(i as f32);
        kernel[radius - i] = g(i as f32);
    }
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    kernel
}

/// Blur every channel of `img` in place by the Gaussian of σ = `sigma` px: the separable
/// correlation with [`gaussian_kernel`], rows then columns, each pass summing the taps in
/// order in `f32`, edges extended, and truncated to a grey level after each pass (`as u8`:
/// truncation, saturating at 0 and 255). The same arithmetic as
/// `imageproc::filter::gaussian_blur_f32` to the bit (a test compares them), laid out so
/// that each tap is one pass over a whole row that the compiler vectorises, and the rows
/// shared among threads ([`crate::parallel::rows_on_threads`]).
fn gaussian_blur(img: &mut RgbaImage, sigma: f32, rows: &mut Vec<f32>) {
    let kernel = gaussian_kernel(sigma);
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return;
    }
    let row_len = 4 * w;
    let threads = crate::parallel::threads();
    // The rows pass's grey levels, kept as f32 (exact) for the columns pass.
    rows.resize(row_len * h, 0.0);
    let src = img.as_raw();
    crate::parallel::rows_on_threads(threads, rows, row_len, |y0, out| {
        let block = &src[y0 * row_len..y0 * row_len + out.len()];
        blur_rows(block, out, &kernel, row_len);
    });
    let dst: &mut [u8] = img;
    crate::parallel::rows_on_threads(threads, dst, row_len, |y0, out| {
        blur_columns(rows, (y0, out), &kernel, (row_len, h));
    });
}

/// The rows pass over whole rows `src` (RGBA, `row_len` bytes each) into `out`: each
/// channel correlated with `kernel` along the row, edges extended, truncated.
fn blur_rows(src: &[u8], out: &mut [f32], kernel: &[f32], row_len: usize) {
    let half = kernel.len() / 2;
    let mut acc = vec![0.0f32; row_len];
    let mut line = vec![0.0f32; row_len + 8 * half];
    for (src, out) in src.chunks_exact(row_len).zip(out.chunks_exact_mut(row_len)) {
        // The row with its edge pixels repeated `half` times on each side, as f32.
        let (first, last) = (&src[..4], &src[row_len - 4..]);
        let (left, rest) = line.split_at_mut(4 * half);
        let (middle, right) = rest.split_at_mut(row_len);
        for (v, &c) in left.iter_mut().zip(first.iter().cycle()) {
            *v = c as f32;
        }
        middle.iter_mut().zip(src).for_each(|(v, &c)| *v = c as f32);
        for (v, &c) in right.iter_mut().zip(last.iter().cycle()) {
            *v = c as f32;
        }
        acc.iter_mut().for_each(|a| *a = 0.0);
        for (t, &k) in kernel.iter().enumerate() {
            let shifted = &line[4 * t..4 * t + row_len];
            acc.iter_mut().zip(shifted).for_each(|(a, &v)| *a += v * k);
        }
        out.iter_mut()
            .zip(&acc)
            .for_each(|(o, &a)| *o = (a as u8) as f32);
    }
}

/// The columns pass: output rows `y0 ..` of the `h` rows (`out`, `row_len` bytes each)
/// from the rows pass's `rows`, each value correlated with `kernel` down its column, edges
/// extended, truncated.
fn blur_columns(
    rows: &[f32],
    (y0, out): (usize, &mut [u8]),
    kernel: &[f32],
    (row_len, h): (usize, usize),
) {
    let half = kernel.len() / 2;
    let mut acc = vec![0.0f32; row_len];
    for (dy, out) in out.chunks_exact_mut(row_len).enumerate() {
        acc.iter_mut().for_each(|a| *a = 0.0);
        for (t, &k) in kernel.iter().enumerate() {
            let r = (y0 + dy + t).saturating_sub(half).min(h - 1);
            let src = &rows[r * row_len..(r + 1) * row_len];
            acc.iter_mut().zip(src).for_each(|(a, &v)| *a += v * k);
        }
        out.iter_mut().zip(&acc).for_each(|(o, &a)| *o = a as u8);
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

    /// The blur is imageproc's `gaussian_blur_f32` to the bit, at several σ, on image sizes
    /// down to narrower than the kernel, and on noise (every grey level, every channel).
    #[test]
    fn the_blur_is_imageprocs_gaussian_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (w, h) in [(97, 61), (3, 40), (40, 2), (1, 1), (640, 8)] {
            let img = RgbaImage::from_fn(w, h, |_, _| {
                image::Rgba(rand::Rng::gen::<[u8; 4]>(&mut rng))
            });
            for sigma in [0.3f32, 1.0, 1.7, 2.5] {
                let want = imageproc::filter::gaussian_blur_f32(&img, sigma);
                let mut got = img.clone();
                gaussian_blur(&mut got, sigma, &mut Vec::new());
                assert!(got == want, "{w}x{h}, sigma {sigma}");
            }
        }
    }

    /// The noise's rounding is `round().clamp(0, 255)`: at, above and below every half
    /// level, out of range and at the ends.
    #[test]
    fn grey_levels_round_half_away_from_zero_and_clamp() {
        let mut xs = vec![-1e9, -300.5, -0.5, -0.0, 0.0, 254.5, 255.0, 255.5, 1e9];
        for k in -3..=258 {
            let half = k as f64 + 0.5;
            for x in [
                half,
                half.next_up(),
                half.next_down(),
                k as f64,
                k as f64 + 0.25,
            ] {
                xs.push(x);
            }
        }
        for x in xs {
            assert_eq!(grey_level(x), x.round().clamp(0.0, 255.0) as u8, "{x}");
        }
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
        // An absurd blur is capped, not an allocation of the size of its kernel.
        let mut flat = RgbaImage::new(8, 8);
        Degradation::new(1e30, 0.0, 0).apply(&mut flat);
        assert!(flat.pixels().all(|p| p.0 == [0; 4]));
    }
}
