//! Blob statistics, sub-pixel centroids and colour of one dark blob.

use image::RgbaImage;

/// Luma of an RGBA pixel as f32 (a linear combination, so linear in the covered area).
#[inline]
pub fn luma_f(p: &[u8; 4]) -> f32 {
    0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32
}

/// Integer luma used for thresholding.
#[inline]
pub fn luma_u8(p: &[u8; 4]) -> u8 {
    ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8
}

/// Moments and box of one connected component (pixel coordinates of the whole image).
#[derive(Debug, Clone, Copy)]
pub struct BlobStats {
    pub area: u32,
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
}

impl BlobStats {
    pub fn new() -> Self {
        Self {
            area: 0,
            x0: u32::MAX,
            y0: u32::MAX,
            x1: 0,
            y1: 0,
            sx: 0.0,
            sy: 0.0,
            sxx: 0.0,
            syy: 0.0,
            sxy: 0.0,
        }
    }

    #[inline]
    pub fn add(&mut self, x: u32, y: u32) {
        self.area += 1;
        self.x0 = self.x0.min(x);
        self.y0 = self.y0.min(y);
        self.x1 = self.x1.max(x);
        self.y1 = self.y1.max(y);
        let (xf, yf) = (x as f64, y as f64);
        self.sx += xf;
        self.sy += yf;
        self.sxx += xf * xf;
        self.syy += yf * yf;
        self.sxy += xf * yf;
    }

    /// Minor over major axis of the moment ellipse (1 for a disc, cos(tilt) for a tilted one).
    pub fn roundness(&self) -> f64 {
        if self.area < 3 {
            return 0.0;
        }
        let n = self.area as f64;
        let (mx, my) = (self.sx / n, self.sy / n);
        let cxx = self.sxx / n - mx * mx + 1.0 / 12.0;
        let cyy = self.syy / n - my * my + 1.0 / 12.0;
        let cxy = self.sxy / n - mx * my;
        let tr = cxx + cyy;
        let disc = ((cxx - cyy).powi(2) + 4.0 * cxy * cxy).sqrt();
        let (l1, l2) = ((tr + disc) / 2.0, (tr - disc) / 2.0);
        if !(l1 > 0.0 && l2 > 0.0) {
            return 0.0;
        }
        (l2 / l1).sqrt()
    }

    /// True when the box is within `margin` pixels of the border of a `w` × `h` image.
    pub fn touches_border(&self, w: u32, h: u32, margin: u32) -> bool {
        self.x0 <= margin
            || self.y0 <= margin
            || self.x1 + 1 + margin >= w
            || self.y1 + 1 + margin >= h
    }
}

/// What the weighted measurement of one blob gives.
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// Intensity-weighted centroid (pixel convention of the crate).
    pub centroid: [f64; 2],
    /// Covered area in pixels (Σ weight / full darkness).
    pub area: f64,
    /// Mean RGB of the blob's core (nearly fully covered) pixels.
    pub core_rgb: [f64; 3],
    /// Mean luma of the core.
    pub core_luma: f64,
}

/// Measure the blob whose pixels are `in_blob(x, y)` inside the box `b` (image coordinates):
/// local background = upper quartile of the luma on the ring `ring` px outside the box; weight of each pixel
/// within 2 px (Chebyshev) of the blob = max(background − luma, 0), so that anti-aliased edge
/// pixels count by the fraction of them the dot covers. `None` when the blob is not darker
/// than its surroundings.
pub fn measure(
    img: &RgbaImage,
    b: &BlobStats,
    in_blob: impl Fn(u32, u32) -> bool,
    ring: u32,
) -> Option<Measured> {
    let bg = ring_background(img, b, ring)?;
    let (mask, gx0, gy0, gw) = dilated_mask(img, b, &in_blob);
    let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    let mut min_l = f64::INFINITY;
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (ix, iy) = (gx0 + (i % gw) as u32, gy0 + (i / gw) as u32);
        let l = luma_f(&pixel(img, ix, iy)) as f64;
        min_l = min_l.min(l);
        let wgt = bg - l;
        if wgt > 0.0 {
            sw += wgt;
            sx += wgt * ix as f64;
            sy += wgt * iy as f64;
        }
    }
    let depth = bg - min_l;
    if !(sw > 0.0 && depth > 1.0) {
        return None;
    }
    let (core_rgb, core_luma) = core_colour(img, b, &in_blob, min_l + 0.25 * depth)?;
    let full = (bg - core_luma).max(1e-6);
    Some(Measured {
        centroid: [sx / sw, sy / sw],
        area: sw / full,
        core_rgb,
        core_luma,
    })
}

/// The RGBA pixel at (x, y).
fn pixel(img: &RgbaImage, x: u32, y: u32) -> [u8; 4] {
    let i = 4 * (y as usize * img.width() as usize + x as usize);
    let raw = img.as_raw();
    [raw[i], raw[i + 1], raw[i + 2], raw[i + 3]]
}

/// The plane's level around the blob: the upper quartile of the luma on the ring `ring`
/// pixels outside its box. Neighbouring dots (large dots nearly touching) and the
/// background past the plane's edge only darken parts of the ring, so the upper quartile,
/// not the median, is the plane level. `None` when the ring is wholly outside the image.
fn ring_background(img: &RgbaImage, b: &BlobStats, ring: u32) -> Option<f64> {
    let (w, h) = img.dimensions();
    let rx0 = b.x0 as i64 - ring as i64;
    let ry0 = b.y0 as i64 - ring as i64;
    let rx1 = b.x1 as i64 + ring as i64;
    let ry1 = b.y1 as i64 + ring as i64;
    let mut ring_vals: Vec<f32> = Vec::with_capacity(4 * (rx1 - rx0 + ry1 - ry0) as usize + 4);
    let inside = |x: i64, y: i64| x >= 0 && y >= 0 && x < w as i64 && y < h as i64;
    let top_bottom = (rx0..=rx1).flat_map(|x| [(x, ry0), (x, ry1)]);
    let sides = (ry0 + 1..ry1).flat_map(|y| [(rx0, y), (rx1, y)]);
    for (x, y) in top_bottom.chain(sides) {
        if inside(x, y) {
            ring_vals.push(luma_f(&pixel(img, x as u32, y as u32)));
        }
    }
    if ring_vals.is_empty() {
        return None;
    }
    let q = ring_vals.len() * 3 / 4;
    ring_vals.select_nth_unstable_by(q, |a, b| a.total_cmp(b));
    Some(ring_vals[q] as f64)
}

/// The blob's mask dilated by 2 px (separably: rows then columns) within its box grown by
/// 2; returns the mask, the grown box's origin and width.
fn dilated_mask(
    img: &RgbaImage,
    b: &BlobStats,
    in_blob: &impl Fn(u32, u32) -> bool,
) -> (Vec<bool>, u32, u32, usize) {
    let (w, h) = img.dimensions();
    let gx0 = b.x0.saturating_sub(2);
    let gy0 = b.y0.saturating_sub(2);
    let gx1 = (b.x1 + 2).min(w - 1);
    let gy1 = (b.y1 + 2).min(h - 1);
    let gw = (gx1 - gx0 + 1) as usize;
    let gh = (gy1 - gy0 + 1) as usize;
    let mut mask = vec![false; gw * gh];
    for y in b.y0..=b.y1 {
        for x in b.x0..=b.x1 {
            if in_blob(x, y) {
                mask[(y - gy0) as usize * gw + (x - gx0) as usize] = true;
            }
        }
    }
    let mut tmp = vec![false; gw * gh];
    for y in 0..gh {
        for x in 0..gw {
            let lo = x.saturating_sub(2);
            let hi = (x + 2).min(gw - 1);
            tmp[y * gw + x] = (lo..=hi).any(|k| mask[y * gw + k]);
        }
    }
    for y in 0..gh {
        for x in 0..gw {
            let lo = y.saturating_sub(2);
            let hi = (y + 2).min(gh - 1);
            mask[y * gw + x] = (lo..=hi).any(|k| tmp[k * gw + x]);
        }
    }
    (mask, gx0, gy0, gw)
}

/// Mean colour and luma of the blob's core: its pixels at or below `cut` (within 25 % of
/// the darkest level). `None` when there are none.
fn core_colour(
    img: &RgbaImage,
    b: &BlobStats,
    in_blob: &impl Fn(u32, u32) -> bool,
    cut: f64,
) -> Option<([f64; 3], f64)> {
    let (mut n, mut rgb, mut cl) = (0.0, [0.0f64; 3], 0.0);
    for y in b.y0..=b.y1 {
        for x in b.x0..=b.x1 {
            let p = pixel(img, x, y);
            let l = luma_f(&p) as f64;
            if l <= cut && in_blob(x, y) {
                n += 1.0;
                cl += l;
                for k in 0..3 {
                    rgb[k] += p[k] as f64;
                }
            }
        }
    }
    (n > 0.0).then(|| ([rgb[0] / n, rgb[1] / n, rgb[2] / n], cl / n))
}
