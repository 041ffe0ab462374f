//! What the direct trackers precompute from the reference image alone: per pyramid level,
//! the selected template pixels (high gradient, spread over the region), their ideal
//! level-0 coordinates p\* = U(x\*) (through the believed lens, if any), their grey levels,
//! their normalised coordinates and ∇T · ∂w/∂x.

use super::lens::PixelMap;
use super::sl3::{gradient_times_jacobian, Normalisation, DOF};
use super::DirectConfig;
use crate::features::front_end::TrackError;
use crate::features::raster::{level_of_pixel, pixel_of_level, Gray};
use crate::na::Point2;

/// Fewest template pixels a level may have (10 unknowns: 8 warp parameters, gain, bias).
pub const MIN_LEVEL_PIXELS: usize = 64;

/// Cells per side of the grid that spreads the selected pixels over the region.
const CELLS: usize = 16;

/// The template on one pyramid level, one entry per selected pixel.
#[derive(Debug, Clone)]
pub struct LevelTemplate {
    /// Pyramid level (0: full resolution).
    pub level: usize,
    /// Ideal level-0 coordinates p\* = U(x\*) of the template pixels x\* (x\* itself
    /// without a lens).
    pub px: Vec<f32>,
    /// See `px`.
    pub py: Vec<f32>,
    /// Normalised coordinates (u, v) = K p* (level-0 pixel p*).
    pub u: Vec<f32>,
    /// See `u`.
    pub v: Vec<f32>,
    /// Template grey levels T(p*).
    pub t: Vec<f32>,
    /// ∇T · ∂w/∂x, the template's gradient with respect to the ideal point (∇T · ∂D/∂p
    /// at p\*) times s J(u, v) / 2^level: the inverse-compositional Jacobian, half of ESM's.
    pub gtj: Vec<[f32; DOF]>,
    /// Level pixels per unit of normalised coordinate, s / 2^level.
    pub scale: f32,
    /// Standard deviation of T over the selected pixels (the template's contrast).
    pub t_std: f64,
}

impl LevelTemplate {
    /// Number of template pixels.
    pub fn len(&self) -> usize {
        self.t.len()
    }
}

pub use crate::features::front_end::{polygon_area, Region};

/// The templates of every usable level, finest first, from the reference pyramid: at most
/// `max_pixels` on level 0 and `coarse_max_pixels` on each coarser one. Coarse levels with
/// fewer than [`MIN_LEVEL_PIXELS`] candidates are left out; level 0 must have them.
pub fn build_levels<M: PixelMap>(
    reference: &Gray,
    region: &Region,
    norm: &Normalisation,
    config: &DirectConfig,
    map: &M,
) -> Result<Vec<LevelTemplate>, TrackError> {
    let pyramid = reference.pyramid(config.levels);
    let mut out = Vec::new();
    for (level, img) in pyramid.iter().enumerate() {
        let candidates = candidates(img, level, region, config);
        let found = candidates.len();
        let max = if level == 0 {
            config.max_pixels
        } else {
            config.coarse_max_pixels
        };
        let tpl = (found >= MIN_LEVEL_PIXELS).then(|| {
            let mut chosen = spread(candidates, img, level, region, max);
            // Raster order: the warped samples then walk the current image row by row, which
            // keeps its pixels in cache (the selection order is by score, all over the image).
            chosen.sort_by_key(|c| (c.y, c.x));
            level_template(level, &chosen, norm, map)
        });
        match tpl {
            Some(tpl) if tpl.len() >= MIN_LEVEL_PIXELS => out.push(tpl),
            _ if level == 0 => {
                return Err(TrackError::Reference {
                    reason: format!(
                        "{found} pixels inside the region have a gradient of at least {} grey \
                         levels per pixel (and an undistorted point), need {MIN_LEVEL_PIXELS}",
                        config.min_gradient
                    ),
                });
            }
            _ => break,
        }
    }
    Ok(out)
}

/// A template pixel candidate: level pixel, squared gradient magnitude, gradient and grey
/// level.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: usize,
    y: usize,
    score: f32,
    gx: f32,
    gy: f32,
    t: f32,
}

/// Pixels of a level inside the region (by `margin_px` level pixels, and one pixel inside
/// the image for the central differences) whose score ∇T · ∇(g_σ * T) (g_σ a Gaussian of
/// σ = `selection_blur_px` level pixels; |∇T|² when σ = 0) reaches `min_gradient`².
fn candidates(img: &Gray, level: usize, region: &Region, config: &DirectConfig) -> Vec<Candidate> {
    let (gx, gy) = img.gradients();
    // The ranking: the raw gradient's agreement with the gradient of the image smoothed by
    // `selection_blur_px`, ∇T · ∇(g_σ * T), so that pixel noise (whose raw gradient the
    // smoothing does not share) does not pass for texture, while sharp edges keep the raw
    // gradient's rank.
    let smoothed = (config.selection_blur_px > 0.0).then(|| img.blurred(config.selection_blur_px));
    let (sx, sy) = match &smoothed {
        Some(s) => s.gradients(),
        None => (gx.clone(), gy.clone()),
    };
    let scale = (1u64 << level) as f64;
    let margin = config.margin_px * scale;
    let min2 = (config.min_gradient * config.min_gradient) as f32;
    let (lo, hi) = region.bounds();
    let (w, h) = (img.width(), img.height());
    let x_range = level_range(lo.x, hi.x, level, w);
    let y_range = level_range(lo.y, hi.y, level, h);
    let mut out = Vec::new();
    for y in y_range.0..y_range.1 {
        for x in x_range.0..x_range.1 {
            let (dx, dy) = (gx.at(x, y), gy.at(x, y));
            let (ux, uy) = (sx.at(x, y), sy.at(x, y));
            let score = (dx * ux + dy * uy).max(0.0);
            if score < min2 || !score.is_finite() {
                continue;
            }
            let p0 = Point2::new(
                pixel_of_level(x as f64, level),
                pixel_of_level(y as f64, level),
            );
            if region.contains(&p0, margin) {
                out.push(Candidate {
                    x,
                    y,
                    score,
                    gx: dx,
                    gy: dy,
                    t: img.at(x, y),
                });
            }
        }
    }
    out
}

/// The level pixel range [a, b) covering level-0 coordinates [lo, hi], within 1 of the
/// image's edges.
fn level_range(lo: f64, hi: f64, level: usize, n: usize) -> (usize, usize) {
    let a = level_of_pixel(lo, level).floor().max(1.0) as usize;
    let b = (level_of_pixel(hi, level).ceil() + 1.0)
        .min(n as f64 - 1.0)
        .max(0.0) as usize;
    (a.min(b), b)
}

/// At most `max` candidates, highest gradient first, no grid cell taking more than twice
/// its share, so that the template covers the whole region (the perspective parameters
/// need its extent).
fn spread(
    mut cands: Vec<Candidate>,
    img: &Gray,
    level: usize,
    region: &Region,
    max: usize,
) -> Vec<Candidate> {
    if cands.len() <= max {
        return cands;
    }
    let (lo, hi) = region.bounds();
    let (x0, x1) = level_range(lo.x, hi.x, level, img.width());
    let (y0, y1) = level_range(lo.y, hi.y, level, img.height());
    let cell_w = ((x1 - x0) as f64 / CELLS as f64).max(1.0);
    let cell_h = ((y1 - y0) as f64 / CELLS as f64).max(1.0);
    let cell_of = |c: &Candidate| {
        let i = (((c.x - x0) as f64 / cell_w) as usize).min(CELLS - 1);
        let j = (((c.y - y0) as f64 / cell_h) as usize).min(CELLS - 1);
        j * CELLS + i
    };
    let mut occupied = vec![false; CELLS * CELLS];
    cands.iter().for_each(|c| occupied[cell_of(c)] = true);
    let cells = occupied.iter().filter(|o| **o).count().max(1);
    let cap = (2 * max).div_ceil(cells);
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut count = vec![0usize; CELLS * CELLS];
    let mut out = Vec::with_capacity(max);
    for c in cands {
        let k = cell_of(&c);
        if count[k] < cap {
            count[k] += 1;
            out.push(c);
            if out.len() == max {
                break;
            }
        }
    }
    out
}

/// The level's template of the chosen pixels x\*: T, p\* = U(x\*), (u, v) = K p\* and
/// ∇T · ∂D/∂p · s J(u, v) / 2^level (pixels the lens cannot invert, or whose lens
/// derivative is not finite, are left out).
fn level_template<M: PixelMap>(
    level: usize,
    chosen: &[Candidate],
    norm: &Normalisation,
    map: &M,
) -> LevelTemplate {
    let scale = (norm.half_size / (1u64 << level) as f64) as f32;
    let n = chosen.len();
    let mut t = LevelTemplate {
        level,
        px: Vec::with_capacity(n),
        py: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        v: Vec::with_capacity(n),
        t: Vec::with_capacity(n),
        gtj: Vec::with_capacity(n),
        scale,
        t_std: 0.0,
    };
    for c in chosen {
        let x0 = Point2::new(
            pixel_of_level(c.x as f64, level),
            pixel_of_level(c.y as f64, level),
        );
        let Some(ideal) = map.backward(&x0) else {
            continue;
        };
        let Some((_, local)) = map.forward([ideal.x, ideal.y]) else {
            continue;
        };
        let [gx, gy] = map.pull(&local, [c.gx as f64, c.gy as f64]);
        let (u, v) = norm.normalise(&ideal);
        let (u, v) = (u as f32, v as f32);
        t.px.push(ideal.x as f32);
        t.py.push(ideal.y as f32);
        t.u.push(u);
        t.v.push(v);
        t.t.push(c.t);
        let mut j = gradient_times_jacobian(gx as f32, gy as f32, u, v);
        j.iter_mut().for_each(|e| *e *= scale);
        t.gtj.push(j);
    }
    let n = t.t.len();
    let mean = t.t.iter().map(|&v| v as f64).sum::<f64>() / n.max(1) as f64;
    let var = t.t.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
    t.t_std = var.sqrt();
    t
}
