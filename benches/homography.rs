//! Estimate + normalise + decompose + select, for N = 4 (exact minimal solution) and
//! N = 16 (DLT + Levenberg–Marquardt refinement), on noisy pixels.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use homography_servo::camera::Intrinsics;
use homography_servo::geometry::exp_so3;
use homography_servo::homography::{measure, EstimateOptions, NormalTracker, NormalTrackerConfig};
use homography_servo::na::{Point2, Vector3};

fn views(grid: usize) -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
    let c = Intrinsics::centered(800.0, 640, 480);
    let r = exp_so3(&Vector3::new(0.2, -0.3, 0.15));
    let x_f = Vector3::new(0.05, -0.03, 0.08);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut k = 0.0;
    for i in 0..grid {
        for j in 0..grid {
            let m = Vector3::new(
                0.1 * (i as f64 / (grid - 1) as f64 - 0.5),
                0.1 * (j as f64 / (grid - 1) as f64 - 0.5),
                0.5,
            );
            k += 1.0;
            let jitter = 0.3 * (k * 1.7f64).sin();
            let p = c.project(&m.into()).unwrap();
            let q = c.project(&(x_f + r * m).into()).unwrap();
            a.push(p);
            b.push(Point2::new(q.x + jitter, q.y - 0.5 * jitter));
        }
    }
    (a, b)
}

fn bench(c: &mut Criterion) {
    let cam = Intrinsics::centered(800.0, 640, 480);
    for grid in [2usize, 4] {
        let (a, b) = views(grid);
        let opts = EstimateOptions::default();
        let mut tracker = NormalTracker::new(NormalTrackerConfig::default());
        c.bench_function(
            &format!("estimate+decompose+select N={}", grid * grid),
            |bn| {
                bn.iter(|| {
                    measure(black_box(&a), black_box(&b), &cam, &opts, &mut tracker).unwrap()
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
