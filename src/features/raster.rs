//! Grey images as the natural-feature front ends see them, and the image operations they
//! share: luma conversion, bilinear sampling, gradients, Gaussian smoothing and the
//! coarse-to-fine pyramid.
//!
//! Values are grey levels as `f32` on the 0–255 scale of the 8-bit camera image (so a
//! residual reads in grey levels). Pixel (0, 0) is the centre of the top-left pixel, as
//! everywhere in the crate: pixel (x, y) covers [x − ½, x + ½] × [y − ½, y + ½].
//!
//! Pyramid levels halve the resolution. A point at `p` on level 0 is at
//! `(p + ½) / 2^l − ½` on level `l` ([`level_of_pixel`], [`pixel_of_level`]): level `l`'s
//! pixel (i, j) averages the 2^l × 2^l block of level-0 pixels whose centres lie around
//! `(2^l (i + ½) − ½, 2^l (j + ½) − ½)`.

use image::RgbaImage;

/// A grey image, row-major, grey levels 0–255 as `f32`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Gray {
    /// An image of `width × height` pixels, all `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// An image from row-major values; `None` when `data` does not hold `width × height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// An image whose pixel (x, y) is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// The luma of a camera image, Y = 0.299 R + 0.587 G + 0.114 B (BT.601, the weights
    /// the dot detector uses), unrounded.
    pub fn from_rgba(img: &RgbaImage) -> Self {
        let data = img
            .pixels()
            .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
            .collect();
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The values, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The values, row-major, for writing.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Pixel (x, y); the caller keeps x < width, y < height.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Pixel (x, y) with coordinates clamped into the image (edge replication).
    #[inline]
    fn clamped(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.at(x, y)
    }

    /// Whether (x, y) lies where [`Self::sample`] is defined: within the pixel centres,
    /// 0 ≤ x ≤ width − 1 and 0 ≤ y ≤ height − 1 (false for NaN).
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= 0.0 && y >= 0.0 && x <= (self.width as f64 - 1.0) && y <= (self.height as f64 - 1.0)
    }

    /// The bilinear interpolation at (x, y), or `None` outside [`Self::contains`].
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> Option<f32> {
        if !self.contains(x, y) || self.width == 0 || self.height == 0 {
            return None;
        }
        let x0 = (x.floor() as usize).min(self.width.saturating_sub(2));
        let y0 = (y.floor() as usize).min(self.height.saturating_sub(2));
        let fx = (x - x0 as f64) as f32;
        let fy = (y - y0 as f64) as f32;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x1, y0) * fx;
        let bottom = self.at(x0, y1) * (1.0 - fx) + self.at(x1, y1) * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// The bilinear interpolation at (x, y) of the image and of its central-difference
    /// gradient ([`Self::gradients`]) together, from one 4 × 4 block of pixels: `(I, ∂I/∂x,
    /// ∂I/∂y)`, the gradient in grey levels per pixel. Defined where the block lies inside
    /// the image, 1 ≤ x < width − 2 and 1 ≤ y < height − 2 (`None` elsewhere and for NaN),
    /// so no edge replication enters it.
    #[inline(always)]
    pub fn sample_with_gradient(&self, x: f64, y: f64) -> Option<(f32, f32, f32)> {
        if !(x >= 1.0 && y >= 1.0) {
            return None;
        }
        // Truncation is the floor for x, y ≥ 1 (and cheaper than a call to floor).
        let (x0, y0) = (x as usize, y as usize);
        if x0 + 2 >= self.width || y0 + 2 >= self.height {
            return None;
        }
        let fx = (x - x0 as f64) as f32;
        let fy = (y - y0 as f64) as f32;
        let w = self.width;
        let d = &self.data;
        let row = |yy: usize| &d[yy * w + x0 - 1..yy * w + x0 + 3];
        let (r0, r1) = (row(y0), row(y0 + 1));
        let (above, below) = (row(y0 - 1), row(y0 + 2));
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let top = lerp(r0[1], r0[2], fx);
        let bottom = lerp(r1[1], r1[2], fx);
        let value = lerp(top, bottom, fy);
        let gx_top = lerp(r0[2] - r0[0], r0[3] - r0[1], fx);
        let gx_bottom = lerp(r1[2] - r1[0], r1[3] - r1[1], fx);
        let gx = 0.5 * lerp(gx_top, gx_bottom, fy);
        let gy_left = lerp(r1[1] - above[1], below[1] - r0[1], fy);
        let gy_right = lerp(r1[2] - above[2], below[2] - r0[2], fy);
        let gy = 0.5 * lerp(gy_left, gy_right, fx);
        Some((value, gx, gy))
    }

    /// The image gradient (∂I/∂x, ∂I/∂y) by central differences, (I(x+1) − I(x−1)) / 2,
    /// with edges replicated: grey levels per pixel.
    pub fn gradients(&self) -> (Gray, Gray) {
        let (w, h) = (self.width, self.height);
        let mut gx = Gray::filled(w, h, 0.0);
        let mut gy = Gray::filled(w, h, 0.0);
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            let above = &self.data[y.saturating_sub(1) * w..][..w];
            let below = &self.data[(y + 1).min(h - 1) * w..][..w];
            let out_x = &mut gx.data[y * w..(y + 1) * w];
            for (x, o) in out_x.iter_mut().enumerate() {
                *o = 0.5 * (row[(x + 1).min(w - 1)] - row[x.saturating_sub(1)]);
            }
            let out_y = &mut gy.data[y * w..(y + 1) * w];
            for ((o, b), a) in out_y.iter_mut().zip(below).zip(above) {
                *o = 0.5 * (b - a);
            }
        }
        (gx, gy)
    }

    /// Separable Gaussian smoothing of standard deviation `sigma` pixels (kernel radius
    /// ⌈3σ⌉, edges replicated). `sigma ≤ 0` or non-finite returns a copy.
    pub fn blurred(&self, sigma: f64) -> Gray {
        if !(sigma.is_finite() && sigma > 0.0) {
            return self.clone();
        }
        let radius = (3.0 * sigma).ceil() as isize;
        let mut kernel: Vec<f32> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let sum: f32 = kernel.iter().sum();
        kernel.iter_mut().for_each(|k| *k /= sum);
        self.convolved(&kernel, radius)
    }

    /// The separable convolution with a symmetric 1-D `kernel` of half-width `radius`.
    fn convolved(&self, kernel: &[f32], radius: isize) -> Gray {
        let rows = Gray::from_fn(self.width, self.height, |x, y| {
            (-radius..=radius)
                .map(|i| kernel[(i + radius) as usize] * self.clamped(x as isize + i, y as isize))
                .sum()
        });
        Gray::from_fn(self.width, self.height, |x, y| {
            (-radius..=radius)
                .map(|i| kernel[(i + radius) as usize] * rows.clamped(x as isize, y as isize + i))
                .sum()
        })
    }

    /// The next pyramid level: each pixel the mean of a 2 × 2 block after a [1 3 3 1]/8
    /// binomial smoothing in each direction (pixel (i, j) centred on level-0 (2i + ½, 2j + ½)),
    /// ⌈w/2⌉ × ⌈h/2⌉ pixels, edges replicated. Columns first, whole rows at a time (rows
    /// 2j − 1 … 2j + 2, clamped), then each of the ⌈h/2⌉ rows along x.
    pub fn half(&self) -> Gray {
        let (w, h) = (self.width, self.height);
        let (w2, h2) = (w.div_ceil(2), h.div_ceil(2));
        if w == 0 || h == 0 {
            return Gray::filled(w2, h2, 0.0);
        }
        let mut data = vec![0.0f32; w2 * h2];
        // The column-smoothed row, padded: p[k] = column(clamp(k − 1)), k = 0 … 2 w2 + 1.
        let mut padded = vec![0.0f32; 2 * w2 + 2];
        for j in 0..h2 {
            let taps: [&[f32]; 4] = std::array::from_fn(|t| {
                let yy = (2 * j + t).saturating_sub(1).min(h - 1);
                &self.data[yy * w..(yy + 1) * w]
            });
            let inner = &mut padded[1..w + 1];
            for ((((o, a), b), c), d) in inner
                .iter_mut()
                .zip(taps[0])
                .zip(taps[1])
                .zip(taps[2])
                .zip(taps[3])
            {
                *o = binomial4(&[*a, *b, *c, *d]);
            }
            padded[0] = padded[1];
            let last = padded[w];
            padded[w + 1..].fill(last);
            for (i, o) in data[j * w2..(j + 1) * w2].iter_mut().enumerate() {
                let p = &padded[2 * i..2 * i + 4];
                *o = binomial4(&[p[0], p[1], p[2], p[3]]);
            }
        }
        Gray {
            width: w2,
            height: h2,
            data,
        }
    }

    /// The pyramid of `levels` images, level 0 this image, each next one [`Self::half`]
    /// of the previous; stops early when a level would be under 8 pixels on a side.
    pub fn pyramid(&self, levels: usize) -> Vec<Gray> {
        let mut out = vec![self.clone()];
        out.extend(self.halvings(levels.max(1) - 1));
        out
    }

    /// Pyramid levels 1 to `count` of this image (level 1 first), without copying level 0:
    /// each [`Self::half`] of the previous; stops early as [`Self::pyramid`] does.
    pub fn halvings(&self, count: usize) -> Vec<Gray> {
        let mut out: Vec<Gray> = Vec::with_capacity(count);
        while out.len() < count {
            let last = out.last().unwrap_or(self);
            if last.width < 16 || last.height < 16 {
                break;
            }
            let next = last.half();
            out.push(next);
        }
        out
    }

    /// This image as 8-bit grey (rounded and clamped), for dumps and tests.
    pub fn to_luma8(&self) -> image::GrayImage {
        image::GrayImage::from_fn(self.width as u32, self.height as u32, |x, y| {
            image::Luma([self.at(x as usize, y as usize).round().clamp(0.0, 255.0) as u8])
        })
    }
}

/// [1 3 3 1]/8 · p, summed in tap order.
#[inline]
fn binomial4(p: &[f32; 4]) -> f32 {
    0.125 * p[0] + 0.375 * p[1] + 0.375 * p[2] + 0.125 * p[3]
}

/// A level-0 pixel coordinate on pyramid level `level`: (p + ½) / 2^level − ½.
pub fn level_of_pixel(p: f64, level: usize) -> f64 {
    (p + 0.5) / (1u64 << level) as f64 - 0.5
}

/// A level-`level` pixel coordinate on level 0: 2^level (p + ½) − ½.
pub fn pixel_of_level(p: f64, level: usize) -> f64 {
    (1u64 << level) as f64 * (p + 0.5) - 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> Gray {
        Gray::from_fn(w, h, |x, y| 2.0 * x as f32 + 3.0 * y as f32 + 1.0)
    }

    #[test]
    fn bilinear_is_exact_on_a_plane_and_none_outside() {
        let g = ramp(10, 8);
        for &(x, y) in &[(0.0, 0.0), (3.25, 4.5), (8.999, 6.999), (9.0, 7.0)] {
            let v = g.sample(x, y).unwrap();
            assert!(
                (v as f64 - (2.0 * x + 3.0 * y + 1.0)).abs() < 1e-4,
                "{x} {y} {v}"
            );
        }
        assert!(g.sample(-0.01, 1.0).is_none());
        assert!(g.sample(9.01, 1.0).is_none());
        assert!(g.sample(f64::NAN, 1.0).is_none());
    }

    #[test]
    fn central_gradients_of_a_plane_are_its_slopes_inside() {
        let (gx, gy) = ramp(10, 8).gradients();
        for y in 1..7 {
            for x in 1..9 {
                assert!((gx.at(x, y) - 2.0).abs() < 1e-5);
                assert!((gy.at(x, y) - 3.0).abs() < 1e-5);
            }
        }
    }

    /// The joint sample agrees with sampling the image and its gradient images apart.
    #[test]
    fn sample_with_gradient_is_the_bilinear_of_image_and_gradients() {
        let g = Gray::from_fn(12, 9, |x, y| {
            (50.0 + 30.0 * (0.7 * x as f64).sin() + 20.0 * (0.45 * y as f64 + 0.3).cos()) as f32
        });
        let (gx, gy) = g.gradients();
        for &(x, y) in &[(1.0, 1.0), (3.3, 2.7), (8.99, 6.5), (5.5, 6.999)] {
            let (v, dx, dy) = g.sample_with_gradient(x, y).unwrap();
            assert!((v - g.sample(x, y).unwrap()).abs() < 1e-4);
            assert!((dx - gx.sample(x, y).unwrap()).abs() < 1e-4, "{x} {y}");
            assert!((dy - gy.sample(x, y).unwrap()).abs() < 1e-4, "{x} {y}");
        }
        for &(x, y) in &[(0.99, 3.0), (10.0, 3.0), (3.0, 7.0), (f64::NAN, 2.0)] {
            assert!(g.sample_with_gradient(x, y).is_none(), "{x} {y}");
        }
    }

    #[test]
    fn blur_keeps_constants_and_planes_and_the_mean() {
        let c = Gray::filled(20, 20, 42.0).blurred(1.5);
        assert!(c.data().iter().all(|v| (v - 42.0).abs() < 1e-3));
        let r = ramp(30, 30).blurred(1.0);
        assert!((r.at(15, 15) - ramp(30, 30).at(15, 15)).abs() < 1e-3);
        let spike = Gray::from_fn(21, 21, |x, y| if x == 10 && y == 10 { 100.0 } else { 0.0 });
        let s: f32 = spike.blurred(2.0).data().iter().sum();
        assert!((s - 100.0).abs() < 1e-2);
    }

    /// The half-resolution level samples a smooth image where `level_of_pixel` says.
    #[test]
    fn pyramid_levels_follow_the_coordinate_convention() {
        let f = |x: f64, y: f64| 100.0 + 40.0 * (0.02 * x).sin() + 30.0 * (0.015 * y).cos();
        let g = Gray::from_fn(128, 96, |x, y| f(x as f64, y as f64) as f32);
        let pyr = g.pyramid(4);
        assert_eq!(pyr.len(), 4);
        assert_eq!((pyr[1].width(), pyr[1].height()), (64, 48));
        for (level, img) in pyr.iter().enumerate().skip(1) {
            for &(u, v) in &[(40.0, 30.0), (70.3, 50.7), (90.0, 60.0)] {
                let (lu, lv) = (level_of_pixel(u, level), level_of_pixel(v, level));
                let got = img.sample(lu, lv).unwrap() as f64;
                // A convention off by half a pixel on level l shifts by 2^l − 1 level-0
                // pixels, about 2.8 grey levels on level 3.
                assert!(
                    (got - f(u, v)).abs() < 1.0,
                    "level {level} at ({u}, {v}): {got}"
                );
            }
        }
        assert!((pixel_of_level(level_of_pixel(17.3, 3), 3) - 17.3).abs() < 1e-12);
    }

    /// The row-slice implementation of `half` is the binomial [1 3 3 1]/8 of its doc,
    /// edges replicated, on odd and even sizes alike.
    #[test]
    fn half_is_the_clamped_binomial_of_its_definition() {
        let g = Gray::from_fn(13, 8, |x, y| ((x * 7 + y * 13) % 23) as f32 * 3.5);
        let h = g.half();
        assert_eq!((h.width(), h.height()), (7, 4));
        let k = [0.125f32, 0.375, 0.375, 0.125];
        for j in 0..4isize {
            for i in 0..7isize {
                let mut want = 0.0f32;
                for (b, kb) in k.iter().enumerate() {
                    let row: f32 = k
                        .iter()
                        .enumerate()
                        .map(|(a, ka)| {
                            ka * g.clamped(2 * i - 1 + a as isize, 2 * j - 1 + b as isize)
                        })
                        .sum();
                    want += kb * row;
                }
                let got = h.at(i as usize, j as usize);
                assert!((got - want).abs() < 1e-4, "({i}, {j}): {got} vs {want}");
            }
        }
    }

    #[test]
    fn luma_uses_bt601_weights() {
        let img = RgbaImage::from_pixel(2, 1, image::Rgba([200, 100, 50, 255]));
        let g = Gray::from_rgba(&img);
        assert!((g.at(1, 0) - (0.299 * 200.0 + 0.587 * 100.0 + 0.114 * 50.0)).abs() < 1e-3);
        assert!(Gray::from_vec(2, 2, vec![0.0; 3]).is_none());
    }
}
