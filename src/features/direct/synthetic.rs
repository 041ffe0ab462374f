//! Synthetic views of a procedural picture, for the direct trackers' tests and benchmarks:
//! a picture generated from a seed (never a shipped file), seen by a pinhole camera and
//! area-averaged like a camera image, with the true homographies.
//!
//! The picture lies in the plane Z = 0 of the world, its unit coordinates (x, y) ∈ [0, 1]²
//! at X = (x − ½) w, Y = (y − ½) w (w its width in metres). A camera of rotation R
//! (camera → world) and centre C sees it through P = A [r₁ r₂ −Rᵀ C]·M with rᵢ the columns
//! of Rᵀ and M the unit → metric map; the homography between two views is G = P₂ P₁⁻¹.
//! Through a lens ([`Scene::render_through`]) each sample of the distorted image is taken at
//! its ideal pixel U(x), so G still relates ideal pixels.

use super::lens::{Lens, PixelMap};
use crate::features::raster::Gray;
use crate::na::{Matrix3, Point2, Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A procedural picture: `size × size` texture pixels of grey levels.
///
/// `rich`: smooth-edged discs and squares of many sizes over low-frequency waves (many
/// corners); otherwise a few broad waves only (smooth gradients, few corners).
pub fn picture(seed: u64, size: usize, rich: bool) -> Gray {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let waves: Vec<[f64; 4]> = (0..if rich { 6 } else { 3 })
        .map(|_| {
            [
                rng.gen_range(1.0..if rich { 6.0 } else { 2.5 }),
                rng.gen_range(1.0..if rich { 6.0 } else { 2.5 }),
                rng.gen_range(0.0..std::f64::consts::TAU),
                rng.gen_range(10.0..30.0),
            ]
        })
        .collect();
    let blobs: Vec<[f64; 5]> = (0..if rich { 120 } else { 0 })
        .map(|_| {
            [
                rng.gen_range(0.0..1.0),
                rng.gen_range(0.0..1.0),
                rng.gen_range(0.01..0.08),
                rng.gen_range(-70.0..70.0),
                rng.gen_range(0.0..1.0),
            ]
        })
        .collect();
    let edge = 1.5 / size as f64;
    let f = |x: f64, y: f64| {
        let mut v = 128.0;
        for w in &waves {
            v += w[3] * (std::f64::consts::TAU * (w[0] * x + w[1] * y) + w[2]).sin();
        }
        for b in &blobs {
            let (dx, dy) = (x - b[0], y - b[1]);
            // Discs (b[4] < 0.5) or squares, with an edge about 1.5 texture pixels wide.
            let d = if b[4] < 0.5 {
                dx.hypot(dy)
            } else {
                dx.abs().max(dy.abs())
            };
            v += b[3] * 0.5 * (1.0 - ((d - b[2]) / edge).tanh());
        }
        v.clamp(5.0, 250.0) as f32
    };
    Gray::from_fn(size, size, |i, j| {
        let (x, y) = (
            (i as f64 + 0.5) / size as f64,
            (j as f64 + 0.5) / size as f64,
        );
        f(x, y)
    })
}

/// A camera looking at the picture.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The picture's texture.
    pub texture: Gray,
    /// The picture's width, metres.
    pub width_m: f64,
    /// The camera's A.
    pub intrinsics: Matrix3<f64>,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Grey level around the picture.
    pub background: f32,
}

impl Scene {
    /// The set-up of the trackers' reference figures: 640 × 480, f = 800 px, principal
    /// point at the centre, a 0.3 m picture.
    pub fn standard(texture: Gray) -> Self {
        Self {
            texture,
            width_m: 0.3,
            intrinsics: Matrix3::new(800.0, 0.0, 319.5, 0.0, 800.0, 239.5, 0.0, 0.0, 1.0),
            width: 640,
            height: 480,
            background: 90.0,
        }
    }

    /// P: picture unit coordinates → pixels, for a camera of rotation `r` (camera → world)
    /// and centre `c`.
    pub fn plane_to_image(&self, r: &Rotation3<f64>, c: &Vector3<f64>) -> Matrix3<f64> {
        let rt = r.inverse();
        let t = -(rt * c);
        let (r1, r2) = (rt.matrix().column(0), rt.matrix().column(1));
        let e = Matrix3::from_columns(&[r1.into_owned(), r2.into_owned(), t]);
        let w = self.width_m;
        let m = Matrix3::new(w, 0.0, -0.5 * w, 0.0, w, -0.5 * w, 0.0, 0.0, 1.0);
        self.intrinsics * e * m
    }

    /// P of a camera at `distance` from the picture's centre, looking at it, its position
    /// turned by `orbit` radians about the in-plane axis at `axis_angle` (the reference
    /// view is `orbit = 0`), then rolled about its optical axis by `roll`.
    pub fn orbit_view(
        &self,
        distance: f64,
        orbit: f64,
        axis_angle: f64,
        roll: f64,
    ) -> Matrix3<f64> {
        let axis = Unit::new_normalize(Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0));
        let r = Rotation3::from_axis_angle(&axis, orbit)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
        let c = r * Vector3::new(0.0, 0.0, -distance);
        self.plane_to_image(&r, &c)
    }

    /// The image seen through `p`, each pixel the mean of `ss × ss` samples of the texture
    /// (bilinear) at the picture points `p⁻¹` gives: area-averaged like a camera pixel.
    pub fn render(&self, p: &Matrix3<f64>, ss: usize) -> Gray {
        let ss = ss.max(1);
        self.render_samples(p, ss, |x, y, i, j| {
            Some([
                x as f64 - 0.5 + (i as f64 + 0.5) / ss as f64,
                y as f64 - 0.5 + (j as f64 + 0.5) / ss as f64,
            ])
        })
    }

    /// [`Self::render`] through a lens: each sample of the distorted image taken at its
    /// ideal pixel U(x) (`samples`, computed once for the lens).
    pub fn render_through(&self, p: &Matrix3<f64>, samples: &LensSamples) -> Gray {
        let (w, ss) = (self.width, samples.ss);
        self.render_samples(p, ss, |x, y, i, j| {
            samples.ideal[((y * ss + j) * w + x) * ss + i]
        })
    }

    /// The ideal pixels of the `ss × ss` samples of every pixel of this camera's image seen
    /// through `lens` (`None` where it cannot be undistorted).
    pub fn lens_samples(&self, lens: &Lens, ss: usize) -> LensSamples {
        let ss = ss.max(1);
        let mut ideal = Vec::with_capacity(self.width * self.height * ss * ss);
        for row in 0..self.height * ss {
            for col in 0..self.width * ss {
                let x = Point2::new(
                    (col / ss) as f64 - 0.5 + ((col % ss) as f64 + 0.5) / ss as f64,
                    (row / ss) as f64 - 0.5 + ((row % ss) as f64 + 0.5) / ss as f64,
                );
                ideal.push(lens.backward(&x).map(|q| [q.x, q.y]));
            }
        }
        LensSamples { ss, ideal }
    }

    /// Each pixel the mean of its `ss × ss` samples, sample (i, j) of pixel (x, y) taken at
    /// the ideal pixel `at(x, y, i, j)` (the background where that is `None` or off the
    /// picture).
    fn render_samples(
        &self,
        p: &Matrix3<f64>,
        ss: usize,
        at: impl Fn(usize, usize, usize, usize) -> Option<[f64; 2]>,
    ) -> Gray {
        let inv = p.try_inverse().unwrap_or_else(Matrix3::zeros);
        let n = self.texture.width() as f64;
        Gray::from_fn(self.width, self.height, |x, y| {
            let mut acc = 0.0f32;
            for j in 0..ss {
                for i in 0..ss {
                    acc += at(x, y, i, j)
                        .and_then(|[u, v]| {
                            let q = inv * Vector3::new(u, v, 1.0);
                            self.texture
                                .sample(q.x / q.z * n - 0.5, q.y / q.z * n - 0.5)
                        })
                        .unwrap_or(self.background);
                }
            }
            acc / (ss * ss) as f32
        })
    }

    /// The picture's corners (unit square) in the image of `p`, in order.
    pub fn corners(&self, p: &Matrix3<f64>) -> Vec<Point2<f64>> {
        [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
            .iter()
            .filter_map(|&(x, y)| super::sl3::apply(p, &Point2::new(x, y)))
            .collect()
    }
}

/// The ideal pixels of the samples of an image seen through a lens
/// ([`Scene::lens_samples`]), row-major over samples.
#[derive(Debug, Clone, PartialEq)]
pub struct LensSamples {
    ss: usize,
    ideal: Vec<Option<[f64; 2]>>,
}

/// `image` with Gaussian noise of standard deviation `sigma` grey levels added to each
/// pixel (seeded).
pub fn with_noise(image: &Gray, sigma: f64, seed: u64) -> Gray {
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sigma = if sigma.is_finite() {
        sigma.max(0.0)
    } else {
        0.0
    };
    let mut out = image.clone();
    for v in out.data_mut() {
        let z: f64 = StandardNormal.sample(&mut rng);
        *v += (sigma * z) as f32;
    }
    out
}
