//! Shi–Tomasi corners with a minimum spacing and sub-pixel peaks.
//!
//! The score of a pixel is the smaller eigenvalue of the structure tensor averaged over a
//! (2b+1)² block, λ_min = (a + c)/2 − √(((a − c)/2)² + b²) with a = ⟨I_x²⟩, b = ⟨I_x I_y⟩,
//! c = ⟨I_y²⟩ (central-difference gradients), in (grey levels / px)². Corners are the 3 × 3
//! local maxima above a threshold, refined to sub-pixel by the vertex of the quadratic
//! through the peak and its neighbours in each direction, and picked strongest first with no
//! two closer than a minimum distance.

use crate::features::raster::Gray;
use crate::na::Point2;

/// Half-width b of the block the structure tensor is averaged over.
pub const BLOCK_RADIUS: usize = 2;

/// A corner candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Sub-pixel position, pixels of the image it was found in.
    pub p: Point2<f64>,
    /// λ_min at the peak, (grey levels / px)².
    pub score: f32,
}

/// The λ_min map of the rectangle `[x0, x1) × [y0, y1)` of `img` (clipped to the image), and
/// the rectangle actually used.
fn score_map(img: &Gray, rect: [usize; 4]) -> (Vec<f32>, [usize; 4]) {
    let (w, h) = (img.width(), img.height());
    let [x0, y0, x1, y1] = [
        rect[0].min(w),
        rect[1].min(h),
        rect[2].min(w),
        rect[3].min(h),
    ];
    let b = BLOCK_RADIUS;
    // Gradient products on the rectangle grown by the block radius (edges replicated).
    let (gx0, gy0) = (x0.saturating_sub(b), y0.saturating_sub(b));
    let (gx1, gy1) = ((x1 + b).min(w), (y1 + b).min(h));
    let (gw, gh) = (gx1.saturating_sub(gx0), gy1.saturating_sub(gy0));
    let mut prod = vec![[0f32; 3]; gw * gh];
    for y in gy0..gy1 {
        for x in gx0..gx1 {
            let (xm, xp) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let (ym, yp) = (y.saturating_sub(1), (y + 1).min(h - 1));
            let ix = 0.5 * (img.at(xp, y) - img.at(xm, y));
            let iy = 0.5 * (img.at(x, yp) - img.at(x, ym));
            prod[(y - gy0) * gw + (x - gx0)] = [ix * ix, ix * iy, iy * iy];
        }
    }
    let (rw, rh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
    let mut out = vec![0f32; rw * rh];
    for y in y0..y1 {
        for x in x0..x1 {
            let mut s = [0f32; 3];
            let mut count = 0f32;
            for yy in y.saturating_sub(b).max(gy0)..(y + b + 1).min(gy1) {
                for xx in x.saturating_sub(b).max(gx0)..(x + b + 1).min(gx1) {
                    let p = prod[(yy - gy0) * gw + (xx - gx0)];
                    s[0] += p[0];
                    s[1] += p[1];
                    s[2] += p[2];
                    count += 1.0;
                }
            }
            let (a, bb, c) = (s[0] / count, s[1] / count, s[2] / count);
            out[(y - y0) * rw + (x - x0)] =
                0.5 * (a + c) - (0.25 * (a - c) * (a - c) + bb * bb).sqrt();
        }
    }
    (out, [x0, y0, x1, y1])
}

/// The vertex offset of the parabola through (−1, m), (0, c), (1, p), within ±½.
fn parabola_peak(m: f32, c: f32, p: f32) -> f64 {
    let den = m - 2.0 * c + p;
    if den < 0.0 {
        (0.5 * (m - p) / den).clamp(-0.5, 0.5) as f64
    } else {
        0.0
    }
}

/// Every corner of the rectangle `[x0, x1) × [y0, y1)` of `img` whose score is at least
/// `threshold`, strongest first (ties by position, so the order is deterministic).
pub fn detect(img: &Gray, rect: [usize; 4], threshold: f32) -> Vec<Corner> {
    let (map, [x0, y0, x1, y1]) = score_map(img, rect);
    let rw = x1.saturating_sub(x0);
    let mut out = Vec::new();
    for y in (y0 + 1)..y1.saturating_sub(1) {
        for x in (x0 + 1)..x1.saturating_sub(1) {
            let at = |dx: isize, dy: isize| {
                map[((y as isize + dy) as usize - y0) * rw + ((x as isize + dx) as usize - x0)]
            };
            let c = at(0, 0);
            if !(c >= threshold && c > 0.0) {
                continue;
            }
            let is_max = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                .filter(|&d| d != (0, 0))
                .all(|(dx, dy)| {
                    let v = at(dx, dy);
                    // Ties go to the first pixel in raster order.
                    v < c || (v == c && (dy, dx) > (0, 0))
                });
            if is_max {
                let p = Point2::new(
                    x as f64 + parabola_peak(at(-1, 0), c, at(1, 0)),
                    y as f64 + parabola_peak(at(0, -1), c, at(0, 1)),
                );
                out.push(Corner { p, score: c });
            }
        }
    }
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.p.y.total_cmp(&b.p.y))
            .then(a.p.x.total_cmp(&b.p.x))
    });
    out
}

/// The strongest candidates (in their order) no closer than `min_distance` to each other
/// nor to any of `taken`, that `accept` admits, at most `max_count` of them.
pub fn select(
    candidates: &[Corner],
    taken: &[Point2<f64>],
    min_distance: f64,
    max_count: usize,
    mut accept: impl FnMut(&Point2<f64>) -> bool,
) -> Vec<Corner> {
    let d2 = min_distance * min_distance;
    let mut placed: Vec<Point2<f64>> = taken.to_vec();
    let mut out = Vec::new();
    for c in candidates {
        if out.len() >= max_count {
            break;
        }
        if placed.iter().any(|q| (q - c.p).norm_squared() < d2) || !accept(&c.p) {
            continue;
        }
        placed.push(c.p);
        out.push(*c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred bright square's corners are found near the true corners, a blank image has
    /// none, and the spacing is respected.
    #[test]
    fn finds_the_corners_of_a_square() {
        let sharp = Gray::from_fn(64, 64, |x, y| {
            if (20..44).contains(&x) && (16..40).contains(&y) {
                200.0
            } else {
                40.0
            }
        });
        let img = sharp.blurred(1.0);
        let corners = detect(&img, [0, 0, 64, 64], 10.0);
        let truth = [(19.5, 15.5), (43.5, 15.5), (19.5, 39.5), (43.5, 39.5)];
        let picked = select(&corners, &[], 5.0, 10, |_| true);
        assert_eq!(picked.len(), 4, "{picked:?}");
        for (tx, ty) in truth {
            let d = picked
                .iter()
                .map(|c| ((c.p.x - tx).powi(2) + (c.p.y - ty).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            // The λ_min peak of a blurred corner sits inside it by about b px.
            assert!(d < 2.5, "corner ({tx}, {ty}) off by {d}");
        }
        let one = select(&corners, &[Point2::new(20.0, 16.0)], 5.0, 10, |p| {
            p.x < 30.0
        });
        assert_eq!(one.len(), 1);
        assert!(detect(&Gray::filled(64, 64, 7.0), [0, 0, 64, 64], 1.0).is_empty());
    }

    #[test]
    fn parabola_vertex() {
        // y = −(x − 0.25)²: m = −1.5625, c = −0.0625, p = −0.5625.
        assert!((parabola_peak(-1.5625, -0.0625, -0.5625) - 0.25).abs() < 1e-6);
        assert_eq!(parabola_peak(1.0, 0.0, 1.0), 0.0);
    }
}
