//! Benchmarks of the arm: one 1 kHz physics step per arm, and the twist mapping.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use homography_servo::geometry::Twist;
use homography_servo::na::Vector3;
use homography_servo::robot::{Arm, PhysicsConfig, TwistMapper};
use std::path::Path;

fn load(name: &str) -> Arm {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("robots")
        .join(name);
    Arm::load(&p, "camera_optical_frame", &PhysicsConfig::default()).expect("robot loads")
}

fn bench(c: &mut Criterion) {
    let cases = [
        ("arm6", vec![0.3, -1.2, 1.4, -1.6, -1.57, 0.2]),
        ("arm7", vec![0.1, -0.4, 0.1, -2.2, 0.1, 1.9, 0.6]),
    ];
    let twist = Twist::new(
        Vector3::new(0.01, -0.01, 0.02),
        Vector3::new(0.02, 0.01, -0.02),
    );
    let mapper = TwistMapper::default();
    for (name, q0) in cases {
        let mut arm = load(&format!("{name}.urdf"));
        arm.set_configuration(&q0).expect("home is within limits");
        let cmd = mapper
            .try_map(&arm, &q0, &twist)
            .expect("home and the twist are valid")
            .qdot;
        // Small commands around home so the arm stays in range over many iterations.
        let mut k = 0u64;
        c.bench_function(&format!("{name}_physics_step_1khz"), |b| {
            b.iter(|| {
                k += 1;
                let sign = if (k / 500).is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                };
                let qd: Vec<f64> = cmd.iter().map(|v| v * sign).collect();
                arm.step(black_box(&qd)).expect("valid command");
            })
        });
        arm.set_configuration(&q0).expect("home is within limits");
        c.bench_function(&format!("{name}_twist_mapping"), |b| {
            b.iter(|| black_box(mapper.try_map(&arm, black_box(&q0), black_box(&twist))))
        });
        c.bench_function(&format!("{name}_state"), |b| {
            b.iter(|| black_box(arm.state()))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
