//! The point tracker on one 640×480 frame: anchored pyramidal Lucas–Kanade with the
//! forward–backward check, RANSAC + LM and the refill, for the default settings (up to 200
//! points) and for 300 points. The picture is procedural value noise on a 0.3 m plane seen
//! from 0.5 m (f = 800 px), the frame a view 2 cm and 2° away.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use homography_servo::features::front_end::FrontEnd;
use homography_servo::features::points::{PointTracker, PointsConfig};
use homography_servo::features::raster::Gray;
use homography_servo::geometry::exp_so3;
use homography_servo::na::{Matrix3, Point2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TEXELS: usize = 512;

/// Value noise of three octaves, grey levels about 128 ± 40.
fn picture() -> Gray {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut img = Gray::filled(TEXELS, TEXELS, 128.0);
    for (spacing, amplitude) in [(4usize, 40.0f32), (8, 35.0), (16, 30.0)] {
        let n = TEXELS / spacing + 2;
        let lattice: Vec<f32> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        for (k, v) in img.data_mut().iter_mut().enumerate() {
            let (x, y) = (k % TEXELS, k / TEXELS);
            let (fx, fy) = (
                (x % spacing) as f32 / spacing as f32,
                (y % spacing) as f32 / spacing as f32,
            );
            let (ix, iy) = (x / spacing, y / spacing);
            let at = |i: usize, j: usize| lattice[j * n + i];
            let top = at(ix, iy) * (1.0 - fx) + at(ix + 1, iy) * fx;
            let bottom = at(ix, iy + 1) * (1.0 - fx) + at(ix + 1, iy + 1) * fx;
            *v += amplitude * (top * (1.0 - fy) + bottom * fy);
        }
    }
    img
}

/// The picture seen through `h` (plane metres → pixels), 2 × 2 samples per pixel.
fn render(tex: &Gray, h: &Matrix3<f64>) -> Gray {
    let h_inv = h.try_inverse().unwrap();
    let per_m = TEXELS as f64 / 0.3;
    Gray::from_fn(640, 480, |u, v| {
        let mut sum = 0.0;
        for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
            let x = h_inv * Vector3::new(u as f64 + dx, v as f64 + dy, 1.0);
            let (px, py) = (x.x / x.z, x.y / x.z);
            sum += tex
                .sample((px + 0.15) * per_m - 0.5, (py + 0.15) * per_m - 0.5)
                .unwrap_or(60.0);
        }
        sum / 4.0
    })
}

fn view(center: Vector3<f64>, rotation: Vector3<f64>) -> Matrix3<f64> {
    let k = Matrix3::new(800.0, 0.0, 319.5, 0.0, 800.0, 239.5, 0.0, 0.0, 1.0);
    let c = -center;
    let m = Matrix3::new(1.0, 0.0, c.x, 0.0, 1.0, c.y, 0.0, 0.0, c.z);
    k * exp_so3(&rotation).matrix().transpose() * m
}

fn bench(c: &mut Criterion) {
    let tex = picture();
    let h_ref = view(Vector3::new(0.0, 0.0, -0.5), Vector3::zeros());
    // Two consecutive frames of an approach at 30 Hz: 1.5 mm and 0.25° apart.
    let h_a = view(
        Vector3::new(0.015, -0.01, -0.52),
        Vector3::new(0.0, 0.01, 0.03),
    );
    let h_b = view(
        Vector3::new(0.0138, -0.0092, -0.5189),
        Vector3::new(0.0, 0.0096, 0.0258),
    );
    let reference = render(&tex, &h_ref);
    let (frame_a, frame_b) = (render(&tex, &h_a), render(&tex, &h_b));
    let region: Vec<Point2<f64>> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(x, y)| {
            let p = h_ref * Vector3::new(0.15 * x, 0.15 * y, 1.0);
            Point2::new(p.x / p.z, p.y / p.z)
        })
        .collect();
    let g_a = h_a * h_ref.try_inverse().unwrap();
    for max_points in [200usize, 300] {
        let config = PointsConfig {
            max_points,
            min_distance_px: if max_points > 200 { 10.0 } else { 12.0 },
            ..PointsConfig::default()
        };
        let mut tracker = PointTracker::new(&reference, &region, config).unwrap();
        let n = tracker.track(&frame_a, Some(&g_a)).unwrap().quality.points;
        c.bench_function(
            &format!("points: track one 640x480 frame, {n} points"),
            |b| {
                b.iter_batched(
                    || tracker.clone(),
                    |mut t| black_box(t.track(black_box(&frame_b), None).unwrap()),
                    BatchSize::SmallInput,
                )
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
