//! Direct trackers: time per 640 × 480 frame (one core), and the basin: the largest single
//! inter-frame translation, in-plane rotation and scale change each method recovers from
//! the previous G with the pyramid (printed before the timings).
//!
//! Recovered: the worst corner of the picture within 0.1 px of the truth after one frame.
//!
//! Besides criterion's wall-clock times, the thread's own CPU time per frame is printed
//! (Linux: `/proc/thread-self/schedstat`, nanoseconds on a CPU): on a machine other jobs
//! load, wall time counts the waits for a core, CPU time does not.

use criterion::{criterion_group, Criterion};
use homography_servo::features::direct::synthetic::{picture, Scene};
use homography_servo::features::direct::{sl3, DirectConfig, DirectTracker, Method};
use homography_servo::features::front_end::FrontEnd;
use homography_servo::features::raster::Gray;
use homography_servo::na::{Matrix3, Point2};
use std::hint::black_box;

struct Setup {
    scene: Scene,
    p_ref: Matrix3<f64>,
    reference: Gray,
    corners: Vec<Point2<f64>>,
}

fn setup() -> Setup {
    let scene = Scene::standard(picture(11, 512, true));
    let p_ref = scene.orbit_view(0.5, 0.0, 0.0, 0.0);
    let reference = scene.render(&p_ref, 2);
    let corners = scene.corners(&p_ref);
    Setup {
        scene,
        p_ref,
        reference,
        corners,
    }
}

/// A similarity about the image centre: rotation `deg`, scale `s`, shift (tx, ty).
fn similarity(deg: f64, s: f64, tx: f64, ty: f64) -> Matrix3<f64> {
    let (c, n) = (deg.to_radians().cos() * s, deg.to_radians().sin() * s);
    let centre = Matrix3::new(1.0, 0.0, 319.5, 0.0, 1.0, 239.5, 0.0, 0.0, 1.0);
    let back = Matrix3::new(1.0, 0.0, -319.5, 0.0, 1.0, -239.5, 0.0, 0.0, 1.0);
    centre * Matrix3::new(c, -n, tx, n, c, ty, 0.0, 0.0, 1.0) * back
}

fn recovers(s: &Setup, method: Method, truth: &Matrix3<f64>) -> bool {
    let Ok(mut t) = DirectTracker::new(method, &s.reference, &s.corners, DirectConfig::default())
    else {
        return false;
    };
    let image = s.scene.render(&(truth * s.p_ref), 2);
    let Ok(m) = t.track(&image, None) else {
        return false;
    };
    let g = m.homography.unwrap_or_else(Matrix3::zeros);
    s.corners
        .iter()
        .all(|c| match (sl3::apply(&g, c), sl3::apply(truth, c)) {
            (Some(a), Some(b)) => (a - b).norm() < 0.1,
            _ => false,
        })
}

/// The largest step of `steps` recovered with every smaller one.
fn largest(steps: &[f64], ok: impl Fn(f64) -> bool) -> f64 {
    let mut best = 0.0;
    for &x in steps {
        if !ok(x) {
            break;
        }
        best = x;
    }
    best
}

fn basin_report(s: &Setup) {
    for method in [Method::Esm, Method::InverseCompositional] {
        let shifts: Vec<f64> = (1..=40).map(|k| 4.0 * k as f64).collect();
        let t = largest(&shifts, |d| {
            recovers(s, method, &similarity(0.0, 1.0, d * 0.8, d * 0.6))
        });
        let angles: Vec<f64> = (1..=45).map(|k| 2.0 * k as f64).collect();
        let r = largest(&angles, |a| {
            recovers(s, method, &similarity(a, 1.0, 0.0, 0.0))
        });
        let scales: Vec<f64> = (1..=40).map(|k| 0.025 * k as f64).collect();
        let up = largest(&scales, |k| {
            recovers(s, method, &similarity(0.0, 1.0 + k, 0.0, 0.0))
        });
        let down = largest(&scales, |k| {
            recovers(s, method, &similarity(0.0, 1.0 / (1.0 + k), 0.0, 0.0))
        });
        println!(
            "basin {}: translation {t:.0} px, in-plane rotation {r:.0}°, scale +{:.1} % / −{:.1} % (1/(1+k))",
            method.name(),
            100.0 * up,
            100.0 * down
        );
    }
}

/// Nanoseconds this thread has run on a CPU (`None` off Linux).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// The median over 7 batches of 200 frames of the thread's CPU time per frame, ms.
fn cpu_time_report(s: &Setup) {
    let truth = similarity(0.5, 1.005, 1.6, 1.2);
    let image = s.scene.render(&(truth * s.p_ref), 2);
    for method in [Method::Esm, Method::InverseCompositional] {
        let Ok(mut t) =
            DirectTracker::new(method, &s.reference, &s.corners, DirectConfig::default())
        else {
            return;
        };
        let mut batches = Vec::new();
        for _ in 0..7 {
            let Some(t0) = thread_cpu_ns() else {
                return;
            };
            for _ in 0..200 {
                t.set_homography(&Matrix3::identity()).expect("identity");
                black_box(t.track(black_box(&image), None).is_ok());
            }
            let t1 = thread_cpu_ns().unwrap_or(t0);
            batches.push((t1 - t0) as f64 / 200.0 / 1e6);
        }
        batches.sort_by(f64::total_cmp);
        let iterations = t
            .track(&image, Some(&Matrix3::identity()))
            .map_or(0, |m| m.quality.iterations);
        println!(
            "cpu time {}: {:.3} ms per 640x480 frame (median of 7 × 200 frames; {iterations} iterations)",
            method.name(),
            batches[3]
        );
    }
}

fn per_frame(c: &mut Criterion) {
    let s = setup();
    // A typical inter-frame motion: 2 px, 0.5°, 0.5 % from the previous G.
    let truth = similarity(0.5, 1.005, 1.6, 1.2);
    let image = s.scene.render(&(truth * s.p_ref), 2);
    for method in [Method::Esm, Method::InverseCompositional] {
        let mut t = DirectTracker::new(method, &s.reference, &s.corners, DirectConfig::default())
            .expect("the benchmark's picture is textured");
        c.bench_function(&format!("direct/{}_640x480_frame", method.name()), |b| {
            b.iter(|| {
                t.set_homography(&Matrix3::identity()).expect("identity");
                black_box(t.track(black_box(&image), None).is_ok())
            })
        });
    }
    let mut t = DirectTracker::new(
        Method::Esm,
        &s.reference,
        &s.corners,
        DirectConfig::default(),
    )
    .expect("the benchmark's picture is textured");
    c.bench_function("direct/esm_template_build", |b| {
        b.iter(|| {
            t = DirectTracker::new(
                Method::Esm,
                black_box(&s.reference),
                &s.corners,
                DirectConfig::default(),
            )
            .expect("textured");
        })
    });
    c.bench_function("direct/pyramid_640x480_4_levels", |b| {
        b.iter(|| black_box(image.pyramid(4)))
    });
}

criterion_group!(benches, per_frame);

fn main() {
    if std::env::args().all(|a| a != "--list") {
        let s = setup();
        basin_report(&s);
        cpu_time_report(&s);
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
