//! `animation.gif`: what the camera and the arm did, one image per few camera frames.
//!
//! Each image has the camera view on the left (the detected features, their desired
//! positions and each feature's trail so far drawn over it), the outside view on the right
//! (the arm, the camera's frustum and path, the target) and a strip below with the time,
//! the translation and rotation errors and the depth estimate.
//!
//! Images are mapped onto one fixed 256-colour palette (a 6×6×6 colour cube and 40 greys,
//! through a lookup table: no per-frame quantiser) and LZW-compressed one by one as they
//! come ([`AnimationWriter::push`]), so only the compressed frames are kept. At the end
//! ([`AnimationWriter::finish`]) every k-th frame is written, each shown k times as long,
//! with the smallest k for which the file fits the size cap: a long or busy run gives a
//! choppier animation of the same length, never a larger file.

use super::chart::{colour, FAMILY};
use super::plots::font_available;
use super::telemetry::TelemetryRow;
use super::{write_atomic, ReportError};
use image::RgbaImage;
use plotters::prelude::*;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Height of the strip of numbers below the views, px.
const STRIP_PX: u32 = 58;

/// Most images an animation takes; longer runs take every k-th noted frame.
pub const MAX_ANIMATION_FRAMES: usize = 300;

/// One image of the animation: the two views (the same size, `panel` of
/// [`AnimationLayout`]) and what to draw over them.
#[derive(Debug, Clone)]
pub struct AnimationFrame {
    /// The camera view, `panel`-sized.
    pub camera: RgbaImage,
    /// The outside view, `panel`-sized; `None` draws a grey panel.
    pub outside: Option<RgbaImage>,
    /// The telemetry row of this camera frame (time, errors, depth, features).
    pub row: usize,
    /// Polylines over the outside view (the camera's frustum and path), panel pixels.
    pub outside_lines: Vec<Vec<(f64, f64)>>,
}

/// The size of an animation's images and what the overlays need.
#[derive(Debug, Clone, PartialEq)]
pub struct AnimationLayout {
    /// Size of each view, px.
    pub panel: (u32, u32),
    /// Camera pixels → panel pixels: `p_panel = scale (p + 0.5) − 0.5`.
    pub scale: f64,
    /// The desired feature pixels (camera pixels).
    pub desired_features: Vec<[f64; 2]>,
    /// Simulated time between two images, s (each image is shown that long).
    pub period_s: f64,
    /// The run's duration, s (the strip's time bar).
    pub duration_s: f64,
    /// Size cap of the file, bytes.
    pub max_bytes: usize,
}

/// What [`AnimationWriter::finish`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AnimationStats {
    /// Images in the file.
    pub frames: usize,
    /// Images handed in.
    pub frames_drawn: usize,
    /// Every how many drawn images one was written (1: all).
    pub step: usize,
    /// Size of the file, bytes.
    pub bytes: usize,
}

/// Composes, quantises and compresses animation images one at a time; writes the GIF at
/// the end.
#[derive(Debug)]
pub struct AnimationWriter {
    layout: AnimationLayout,
    size: (u16, u16),
    /// Each image's LZW data (GIF frame blocks without their headers).
    frames: Vec<Vec<u8>>,
}

impl AnimationWriter {
    /// A writer for images of `layout`; `None` when the images would not fit a GIF
    /// (sides over 65535 px) or have no pixel.
    pub fn new(layout: AnimationLayout) -> Option<Self> {
        let (w, h) = (
            layout.panel.0.checked_mul(2)?,
            layout.panel.1.checked_add(STRIP_PX)?,
        );
        let size = (u16::try_from(w).ok()?, u16::try_from(h).ok()?);
        (layout.panel.0 > 0 && layout.panel.1 > 0).then_some(AnimationWriter {
            layout,
            size,
            frames: Vec::new(),
        })
    }

    /// Compose `frame` against the telemetry `rows`, quantise and compress it.
    pub fn push(&mut self, frame: &AnimationFrame, rows: &[TelemetryRow]) {
        let rgb = compose(&self.layout, self.size, frame, rows);
        let indexed = quantise(&rgb);
        let mut f = gif::Frame::from_indexed_pixels(self.size.0, self.size.1, indexed, None);
        f.make_lzw_pre_encoded();
        self.frames.push(f.buffer.into_owned());
    }

    /// Images pushed so far.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True before the first image.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Write the GIF to `path` (atomically): every k-th image for the smallest k whose
    /// file fits `max_bytes` (down to a single image), looping forever.
    pub fn finish(self, path: &Path) -> Result<AnimationStats, ReportError> {
        let n = self.frames.len();
        let max = self.layout.max_bytes;
        // An estimate first (data, sub-block lengths, headers), then the real size.
        let estimate = |k: usize| -> usize {
            let data = self.frames.iter().step_by(k);
            data.map(|f| f.len() + f.len() / 255 + 32).sum::<usize>() + 1024
        };
        let mut step = 1;
        while step < n && estimate(step) > max {
            let ratio = estimate(step) as f64 / max as f64;
            step = (step + 1)
                .max((step as f64 * ratio).floor() as usize)
                .min(n);
        }
        let mut bytes = self.encode(step).map_err(|e| gif_error(path, e))?;
        while bytes.len() > max && step < n {
            step += 1;
            bytes = self.encode(step).map_err(|e| gif_error(path, e))?;
        }
        write_atomic(path, &bytes)?;
        Ok(AnimationStats {
            frames: n.div_ceil(step),
            frames_drawn: n,
            step,
            bytes: bytes.len(),
        })
    }

    /// The GIF of every `step`-th image, each shown `step` periods.
    fn encode(&self, step: usize) -> Result<Vec<u8>, gif::EncodingError> {
        let mut out = Vec::new();
        {
            let (w, h) = self.size;
            let mut enc = gif::Encoder::new(&mut out, w, h, palette())?;
            enc.set_repeat(gif::Repeat::Infinite)?;
            let cs = (self.layout.period_s * step as f64 * 100.0).round();
            let delay = if cs.is_finite() {
                cs.clamp(2.0, 6000.0) as u16
            } else {
                10
            };
            for data in self.frames.iter().step_by(step.max(1)) {
                let frame = gif::Frame {
                    width: w,
                    height: h,
                    delay,
                    buffer: Cow::Borrowed(data),
                    ..gif::Frame::default()
                };
                enc.write_lzw_pre_encoded_frame(&frame)?;
            }
        }
        Ok(out)
    }
}

fn gif_error(path: &Path, e: gif::EncodingError) -> ReportError {
    ReportError::io(path, std::io::Error::other(e))
}

/// The palette: a 6×6×6 cube (levels 0, 51, …, 255) then 40 greys between its levels, as
/// RGB triples.
fn palette() -> &'static [u8] {
    static P: OnceLock<Vec<u8>> = OnceLock::new();
    P.get_or_init(|| {
        let mut p = Vec::with_capacity(768);
        for r in 0..6u8 {
            for g in 0..6u8 {
                for b in 0..6u8 {
                    p.extend([r * 51, g * 51, b * 51]);
                }
            }
        }
        // Greys off the cube's diagonal: 8 between each pair of its grey levels.
        for k in 0..5u32 {
            for j in 1..=8u32 {
                let v = ((k * 459 + j * 51) / 9) as u8;
                p.extend([v, v, v]);
            }
        }
        p
    })
}

/// The palette index of every 5-bit-per-channel colour: the nearest entry.
fn lookup() -> &'static [u8] {
    static L: OnceLock<Vec<u8>> = OnceLock::new();
    L.get_or_init(|| {
        let pal = palette();
        (0..32 * 32 * 32)
            .map(|i: usize| {
                let c = [(i >> 10) & 31, (i >> 5) & 31, i & 31].map(|v| (v * 255 / 31) as i32);
                (0..pal.len() / 3)
                    .min_by_key(|&k| {
                        (0..3)
                            .map(|ch| (pal[3 * k + ch] as i32 - c[ch]).pow(2))
                            .sum::<i32>()
                    })
                    .unwrap_or(0) as u8
            })
            .collect()
    })
}

/// Palette indices of an RGB buffer.
fn quantise(rgb: &[u8]) -> Vec<u8> {
    let lut = lookup();
    rgb.chunks_exact(3)
        .map(|p| {
            let i =
                ((p[0] as usize >> 3) << 10) | ((p[1] as usize >> 3) << 5) | (p[2] as usize >> 3);
            lut[i]
        })
        .collect()
}

/// Copy `img` into the RGB buffer `buf` (`width` px wide) at `(x0, 0)`, as far as it fits.
fn blit(buf: &mut [u8], width: u32, x0: u32, img: &RgbaImage, max: (u32, u32)) {
    let (w, h) = (img.width().min(max.0), img.height().min(max.1));
    for y in 0..h {
        for x in 0..w {
            let p = img.get_pixel(x, y).0;
            let o = 3 * (y as usize * width as usize + (x0 + x) as usize);
            buf[o..o + 3].copy_from_slice(&p[..3]);
        }
    }
}

/// One image: the views pasted, then the overlays and the strip drawn over them.
fn compose(
    layout: &AnimationLayout,
    (w, h): (u16, u16),
    frame: &AnimationFrame,
    rows: &[TelemetryRow],
) -> Vec<u8> {
    let (w, h) = (w as u32, h as u32);
    let mut buf = vec![255u8; 3 * w as usize * h as usize];
    let (pw, ph) = layout.panel;
    blit(&mut buf, w, 0, &frame.camera, (pw, ph));
    match &frame.outside {
        Some(img) => blit(&mut buf, w, pw, img, (pw, ph)),
        None => {
            for y in 0..ph {
                let o = 3 * (y * w + pw) as usize;
                buf[o..o + 3 * pw as usize].fill(200);
            }
        }
    }
    // Overlays are drawn best effort: a failure leaves the views as they are.
    let _ = draw_overlays(&mut buf, (w, h), layout, frame, rows);
    buf
}

/// A panel pixel of camera pixel `p`.
fn to_panel(scale: f64, p: [f64; 2]) -> (i32, i32) {
    let q = |v: f64| (scale * (v + 0.5) - 0.5).round().clamp(-1e6, 1e6) as i32;
    (q(p[0]), q(p[1]))
}

/// Feature trails, detections and desired positions over the camera view; the outside
/// lines; the strip.
fn draw_overlays(
    buf: &mut [u8],
    size: (u32, u32),
    layout: &AnimationLayout,
    frame: &AnimationFrame,
    rows: &[TelemetryRow],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    let (pw, ph) = layout.panel;
    let cam = root.clone().shrink((0, 0), (pw, ph));
    let outside = root.clone().shrink((pw as i32, 0), (pw, ph));
    let k = frame.row.min(rows.len().saturating_sub(1));
    let so_far = if rows.is_empty() { rows } else { &rows[..=k] };
    let n = so_far.iter().map(|r| r.features.len()).max().unwrap_or(0);
    for i in 0..n {
        let trail: Vec<(i32, i32)> = so_far
            .iter()
            .filter_map(|r| r.features.get(i).copied().flatten())
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| to_panel(layout.scale, p))
            .collect();
        cam.draw(&PathElement::new(trail, colour(i).stroke_width(1)))?;
        if let Some(d) = layout
            .desired_features
            .get(i)
            .filter(|d| d.iter().all(|v| v.is_finite()))
        {
            cam.draw(&Cross::new(
                to_panel(layout.scale, *d),
                6,
                colour(i).stroke_width(2),
            ))?;
        }
        if let Some(p) = rows
            .get(k)
            .and_then(|r| r.features.get(i).copied().flatten())
        {
            if p.iter().all(|v| v.is_finite()) {
                let c = Circle::new(to_panel(layout.scale, p), 5, colour(i).stroke_width(2));
                cam.draw(&c)?;
            }
        }
    }
    let orange = RGBColor(230, 85, 13);
    for line in &frame.outside_lines {
        let pts: Vec<(i32, i32)> = line
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|p| {
                (
                    p.0.round().clamp(-1e6, 1e6) as i32,
                    p.1.round().clamp(-1e6, 1e6) as i32,
                )
            })
            .collect();
        outside.draw(&PathElement::new(pts, orange.stroke_width(1)))?;
    }
    let divider = PathElement::new(vec![(pw as i32, 0), (pw as i32, ph as i32)], BLACK);
    root.draw(&divider)?;
    draw_strip(&root, layout, rows.get(k))
}

/// The strip below the views: a bar of the time elapsed and, with a font, the numbers.
fn draw_strip(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    layout: &AnimationLayout,
    row: Option<&TelemetryRow>,
) -> Result<(), Box<dyn std::error::Error>> {
    let (pw, ph) = layout.panel;
    let (w, y0) = (2 * pw as i32, ph as i32);
    let t = row.map_or(0.0, |r| r.t);
    let share = if layout.duration_s > 0.0 && t.is_finite() {
        (t / layout.duration_s).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let bar = RGBColor(31, 119, 180);
    root.draw(&Rectangle::new(
        [(0, y0), (w, y0 + 5)],
        RGBColor(220, 220, 220).filled(),
    ))?;
    let end = (share * w as f64).round() as i32;
    root.draw(&Rectangle::new([(0, y0), (end, y0 + 5)], bar.filled()))?;
    if !font_available() {
        return Ok(());
    }
    let style = (FAMILY, 15).into_font().color(&BLACK);
    let (line1, line2) = strip_text(row, layout.duration_s);
    root.draw(&Text::new(line1, (8, y0 + 10), style.clone()))?;
    root.draw(&Text::new(line2, (8, y0 + 32), style))?;
    Ok(())
}

/// The strip's two lines of text for `row`.
fn strip_text(row: Option<&TelemetryRow>, duration_s: f64) -> (String, String) {
    let Some(r) = row else {
        return ("no telemetry".into(), String::new());
    };
    let num = |v: f64, digits: usize| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            "n/a".into()
        }
    };
    let line1 = format!(
        "t = {} s of {} s    translation error {} mm    rotation error {} deg",
        num(r.t, 2),
        num(duration_s, 1),
        num(r.translation_error_mm, 2),
        num(r.rotation_error_deg, 3)
    );
    let line2 = format!(
        "depth estimate {} m (true {} m)    image error {} px",
        num(r.z_hat, 4),
        num(r.depth_true, 4),
        num(r.image_error_px, 2)
    );
    (line1, line2)
}

/// The file an animation is written to in a run's folder.
pub fn animation_path(dir: &Path) -> PathBuf {
    dir.join("animation.gif")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::{decaying_rows, temp_dir};
    use image::AnimationDecoder;

    fn layout(max_bytes: usize) -> AnimationLayout {
        AnimationLayout {
            panel: (160, 120),
            scale: 0.25,
            desired_features: vec![
                [240.0, 160.0],
                [400.0, 160.0],
                [240.0, 320.0],
                [400.0, 320.0],
            ],
            period_s: 0.1,
            duration_s: 3.0,
            max_bytes,
        }
    }

    /// A view with a moving dark square on a noisy background (so that frames do not
    /// compress to nothing).
    fn view(k: u32) -> RgbaImage {
        RgbaImage::from_fn(160, 120, |x, y| {
            let inside = (x + 2 * k) % 160 < 30 && y > 40 && y < 70;
            let n = ((x * 7919 + y * 104729 + k * 31) % 97) as u8;
            if inside {
                image::Rgba([20, 20, 20, 255])
            } else {
                image::Rgba([150 + n, 200 - n, 100 + n / 2, 255])
            }
        })
    }

    fn frames(n: usize) -> Vec<AnimationFrame> {
        (0..n)
            .map(|k| AnimationFrame {
                camera: view(k as u32),
                outside: (k % 2 == 0).then(|| view(3 * k as u32)),
                row: 3 * k,
                outside_lines: vec![vec![(10.0, 10.0), (80.0, 60.0), (10.0, 100.0)]],
            })
            .collect()
    }

    fn decode(path: &Path) -> Vec<image::Frame> {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let dec = image::codecs::gif::GifDecoder::new(file).unwrap();
        dec.into_frames().collect_frames().unwrap()
    }

    #[test]
    fn the_gif_decodes_to_every_frame_at_the_layout_size() {
        let dir = temp_dir("anim");
        let rows = decaying_rows(3.0);
        let mut w = AnimationWriter::new(layout(10 << 20)).unwrap();
        for f in frames(30) {
            w.push(&f, &rows);
        }
        let path = animation_path(&dir);
        let stats = w.finish(&path).unwrap();
        assert_eq!((stats.frames, stats.step, stats.frames_drawn), (30, 1, 30));
        assert_eq!(stats.bytes as u64, std::fs::metadata(&path).unwrap().len());
        let decoded = decode(&path);
        assert_eq!(decoded.len(), 30);
        let first = decoded[0].buffer();
        assert_eq!(first.dimensions(), (320, 120 + STRIP_PX));
        // Each frame is shown one period (10 cs).
        let (num, den) = decoded[0].delay().numer_denom_ms();
        assert_eq!(num / den, 100);
        // The camera panel shows the view; the strip's time bar grows.
        let bar = |f: &image::Frame| {
            (0..320)
                .filter(|&x| {
                    f.buffer().get_pixel(x, 122).0[2] > 150
                        && f.buffer().get_pixel(x, 122).0[0] < 60
                })
                .count()
        };
        assert!(
            bar(&decoded[29]) > bar(&decoded[1]),
            "time bar does not grow"
        );
        // The overlays are drawn: the first feature's colour (blue) is on the camera panel
        // of the last frame, at its desired position's cross.
        let (cx, cy) = to_panel(0.25, [240.0, 160.0]);
        let near_blue = (cx - 6..=cx + 6).any(|x| {
            let p = decoded[29].buffer().get_pixel(x as u32, cy as u32).0;
            p[2] > 150 && p[0] < 80
        });
        assert!(near_blue, "no cross at the first desired feature");
    }

    #[test]
    fn a_size_cap_drops_frames_evenly_and_lengthens_the_rest() {
        let dir = temp_dir("anim-cap");
        let rows = decaying_rows(3.0);
        let mut w = AnimationWriter::new(layout(10 << 20)).unwrap();
        for f in frames(30) {
            w.push(&f, &rows);
        }
        let full: usize = w.frames.iter().map(Vec::len).sum();
        let cap = full / 3;
        let mut capped = AnimationWriter::new(layout(cap)).unwrap();
        for f in frames(30) {
            capped.push(&f, &rows);
        }
        let path = dir.join("capped.gif");
        let stats = capped.finish(&path).unwrap();
        assert!(stats.bytes <= cap, "{} > cap {cap}", stats.bytes);
        assert!(stats.step >= 3, "{stats:?}");
        let decoded = decode(&path);
        assert_eq!(decoded.len(), stats.frames);
        assert_eq!(decoded.len(), 30usize.div_ceil(stats.step));
        let (num, den) = decoded[0].delay().numer_denom_ms();
        assert_eq!(num / den, 100 * stats.step as u32);
    }

    #[test]
    fn degenerate_layouts_are_refused_and_empty_rows_still_draw() {
        assert!(AnimationWriter::new(AnimationLayout {
            panel: (0, 10),
            ..layout(1 << 20)
        })
        .is_none());
        assert!(AnimationWriter::new(AnimationLayout {
            panel: (40_000, 10),
            ..layout(1 << 20)
        })
        .is_none());
        let mut w = AnimationWriter::new(layout(1 << 20)).unwrap();
        w.push(&frames(1)[0], &[]);
        assert_eq!(w.len(), 1);
        let (l1, _) = strip_text(None, 1.0);
        assert_eq!(l1, "no telemetry");
        let mut row = decaying_rows(0.1)[0].clone();
        row.z_hat = f64::NAN;
        assert!(strip_text(Some(&row), 1.0).1.contains("n/a"));
    }
}
