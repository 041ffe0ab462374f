//! The default scenario (`scenarios/regulation.toml`, 10 simulated seconds) end to end:
//! rendering, feature extraction, homography + control, joint mapping and physics. Prints
//! the share of each stage once, then lets criterion time whole runs.

use criterion::{criterion_group, criterion_main, Criterion};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{run_scenario, FeatureMode, RunOptions};
use std::path::Path;

fn load() -> (Scenario, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/regulation.toml");
    let s = Scenario::from_file(&path).expect("scenario");
    let base = s.default_base_dir();
    (s, base)
}

fn bench(c: &mut Criterion) {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("hs-bench-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    let (s, base) = load();
    for (name, features) in [
        ("rendered", FeatureMode::Rendered),
        ("projected", FeatureMode::Projected),
    ] {
        let opts = RunOptions {
            features,
            ..Default::default()
        };
        let out = run_scenario(&s, &base, &opts).expect("run");
        let st = out.stage_times;
        let wall = out.summary.wall_time_s;
        println!(
            "{name}: 10 s simulated in {wall:.3} s (×{:.1} real time); setup {:.1} %, render {:.1} %, detect {:.1} %, control {:.1} %, mapping {:.1} %, physics {:.1} %; adapter {:?}",
            out.summary.realtime_factor.unwrap_or(0.0),
            100.0 * st.setup / wall,
            100.0 * st.render / wall,
            100.0 * st.detect / wall,
            100.0 * st.control / wall,
            100.0 * st.mapping / wall,
            100.0 * st.physics / wall,
            out.adapter
        );
        let mut g = c.benchmark_group("regulation 10 s");
        g.sample_size(10);
        g.bench_function(name, |b| {
            b.iter(|| run_scenario(&s, &base, &opts).expect("run"))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
