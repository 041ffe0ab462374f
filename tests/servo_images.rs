//! The image-fed servo: a run's raw frames replayed through `replay` (the library call and
//! the CLI) give the run's commands, e_v, e_ω and ẑ₁* to the bit; the servo refuses bad
//! images, times, twists and frame folders by name, without panicking.

mod common;

use std::path::Path;

use common::{cli, failed, fresh_dir, scenario, setup_env};
use homography_servo::geometry::Twist;
use homography_servo::na::Vector3;
use homography_servo::report::{read_telemetry_csv, TelemetryRow};
use homography_servo::sim::runner::{
    replay, run_scenario, servo_of_scenario, ReplayEnd, ReplayOptions, RunOptions,
};

/// A short run of `name` (1 s) with its raw frames written into a fresh folder.
fn run_with_raw_frames(
    name: &str,
    set: &[&str],
) -> (homography_servo::scenario::Scenario, std::path::PathBuf) {
    setup_env();
    let mut overrides = vec!["sim.duration_s=1.0", "output.raw_frames=true"];
    overrides.extend_from_slice(set);
    let s = scenario(name, &overrides);
    let out = fresh_dir("servo-raw");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        ..Default::default()
    };
    run_scenario(&s, &s.default_base_dir(), &opts).unwrap();
    (s, out)
}

/// Every command, e_v, e_ω and ẑ₁* of `replayed` equals the run's, bit for bit.
fn assert_same_commands(run: &[TelemetryRow], replayed: &[TelemetryRow]) {
    assert_eq!(run.len(), replayed.len());
    for (a, b) in run.iter().zip(replayed) {
        assert_eq!(a.t, b.t);
        assert_eq!(a.twist_cmd, b.twist_cmd, "command at t = {}", a.t);
        assert_eq!(a.e_v, b.e_v, "e_v at t = {}", a.t);
        assert_eq!(a.e_omega, b.e_omega, "e_w at t = {}", a.t);
        assert_eq!(a.z_hat.to_bits(), b.z_hat.to_bits(), "z_hat at t = {}", a.t);
    }
}

fn replay_of(
    s: &homography_servo::scenario::Scenario,
    out: &Path,
    twists: &str,
) -> Vec<TelemetryRow> {
    let opts = ReplayOptions {
        frames: out.join("raw"),
        twists: Some(out.join(twists)),
        out_dir: Some(fresh_dir("servo-replay")),
        ..Default::default()
    };
    let replayed = replay(s, &s.default_base_dir(), &opts).unwrap();
    assert_eq!(
        replayed.summary.end,
        ReplayEnd::Completed,
        "{}",
        replayed.summary.message
    );
    assert_eq!(replayed.summary.refused, 0);
    replayed.rows
}

#[test]
fn a_dot_runs_raw_frames_replayed_give_its_commands_to_the_bit() {
    let (s, out) = run_with_raw_frames("regulation.toml", &[]);
    let run = read_telemetry_csv(out.join("telemetry.csv")).unwrap().rows;
    let replayed = replay_of(&s, &out, "raw/motion.csv");
    assert_same_commands(&run, &replayed);
    // The run's own telemetry as the twists: the same images, so the same e_v and e_ω
    // at the first frames; the integrals by the trapezoid rule move ẑ₁* a little.
    let approx = replay_of(&s, &out, "telemetry.csv");
    let last = (run.last().unwrap(), approx.last().unwrap());
    let dz = (last.0.z_hat - last.1.z_hat).abs() / last.0.z_hat;
    println!(
        "trapezoid integrals: z_hat off by {:.2e} (relative) after 1 s",
        dz
    );
    assert!(dz < 0.05, "{dz}");
}

/// A run's own telemetry as the truth file: the replay's ground-truth cells and final
/// errors are the run's; a truth file with too few rows, or at other times, is refused
/// naming `--truth` before any frame is replayed.
#[test]
fn a_replay_given_its_runs_telemetry_as_truth_reports_the_runs_errors() {
    let (s, out) = run_with_raw_frames("regulation.toml", &["sim.duration_s=0.5"]);
    let run = read_telemetry_csv(out.join("telemetry.csv")).unwrap().rows;
    let opts = ReplayOptions {
        frames: out.join("raw"),
        twists: Some(out.join("raw/motion.csv")),
        truth: Some(out.join("telemetry.csv")),
        out_dir: Some(fresh_dir("servo-truth")),
        ..Default::default()
    };
    let replayed = replay(&s, &s.default_base_dir(), &opts).unwrap();
    assert_same_commands(&run, &replayed.rows);
    for (a, b) in run.iter().zip(&replayed.rows) {
        assert_eq!(a.translation_error_mm, b.translation_error_mm);
        assert_eq!(a.rotation_error_deg, b.rotation_error_deg);
        assert_eq!(a.depth_true, b.depth_true);
        assert_eq!(a.camera_in_reference, b.camera_in_reference);
    }
    let last = run.last().unwrap();
    let summary = &replayed.summary;
    assert_eq!(
        summary.final_translation_error_mm,
        Some(last.translation_error_mm)
    );
    assert_eq!(summary.depth_true, Some(last.depth_true));
    let text = std::fs::read_to_string(out.join("telemetry.csv")).unwrap();
    let short = out.join("short-truth.csv");
    let head: Vec<&str> = text.lines().take(4).collect();
    std::fs::write(&short, head.join("\n") + "\n").unwrap();
    let shifted = out.join("shifted-times.csv");
    let times: String = run.iter().map(|r| format!("{}\n", r.t + 0.25)).collect();
    std::fs::write(&shifted, format!("t\n{times}")).unwrap();
    let refused = |opts: ReplayOptions| {
        let e = replay(&s, &s.default_base_dir(), &opts).unwrap_err();
        assert!(e.to_string().contains("--truth"), "{e}");
        e.to_string()
    };
    let e = refused(ReplayOptions {
        truth: Some(short),
        ..opts.clone()
    });
    assert!(e.contains("3 rows"), "{e}");
    let e = refused(ReplayOptions {
        times: Some(shifted),
        ..opts
    });
    assert!(e.contains("row 1 is at t = 0 s"), "{e}");
}

#[test]
fn a_picture_runs_raw_frames_replayed_through_esm_give_its_commands_to_the_bit() {
    let (s, out) = run_with_raw_frames("picture.toml", &["features.front_end=\"esm\""]);
    let run = read_telemetry_csv(out.join("telemetry.csv")).unwrap().rows;
    assert_same_commands(&run, &replay_of(&s, &out, "raw/motion.csv"));
}

#[test]
fn the_servo_refuses_bad_images_times_and_twists_and_goes_on() {
    setup_env();
    let s = scenario("regulation.toml", &[]);
    let mut servo = servo_of_scenario(&s, &s.default_base_dir()).unwrap();
    let small = image::RgbaImage::new(4, 3);
    let e = servo.update(&small, 0.0, None).unwrap_err().to_string();
    assert!(e.contains("4×3") && e.contains("640×480"), "{e}");
    let blank = image::RgbaImage::from_pixel(640, 480, image::Rgba([255, 255, 255, 255]));
    let nan = Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    let e = servo
        .update(&blank, 0.0, Some(nan))
        .unwrap_err()
        .to_string();
    assert!(e.contains("realised twist") && e.contains("NaN"), "{e}");
    let refused = servo.update(&blank, 0.0, None).unwrap_err();
    assert!(refused.is_frame(), "{refused}");
    assert!(refused.to_string().starts_with("dots:"), "{refused}");
    let e = servo.update(&blank, 0.0, None).unwrap_err().to_string();
    assert!(e.contains("increase"), "time must increase: {e}");
    assert!(servo.update(&blank, f64::NAN, None).is_err());
    assert!(servo.depth_estimate().is_finite());
}

#[test]
fn replay_refuses_an_empty_folder_a_bad_frame_and_a_short_twists_file_by_name() {
    let scenario_file = common::regulation_path();
    let scenario_file = scenario_file.to_str().unwrap();
    let empty = common::empty_dir("servo-empty");
    let out = fresh_dir("servo-out");
    // `replay` of the folder `empty` into `out`, with `extra` arguments.
    let replay_cli = |extra: &[&str]| {
        let mut args = vec![
            "replay",
            empty.to_str().unwrap(),
            "--scenario",
            scenario_file,
        ];
        args.extend_from_slice(extra);
        args.extend(["--out", out.to_str().unwrap()]);
        cli(&args)
    };
    let o = replay_cli(&[]);
    let e = failed(&o);
    assert!(e.contains("holds no PNG or JPEG"), "{e}");
    assert_eq!(
        o.status.code(),
        Some(2),
        "a frames folder that cannot be replayed is a usage error"
    );
    std::fs::write(empty.join("frame_00000.png"), b"not a png").unwrap();
    let e = failed(&replay_cli(&[]));
    assert!(
        e.contains("frame_00000.png") && e.contains("not an image"),
        "{e}"
    );
    image::RgbaImage::new(64, 48)
        .save(empty.join("frame_00000.png"))
        .unwrap();
    let e = failed(&replay_cli(&[]));
    assert!(e.contains("64×48") && e.contains("640×480"), "{e}");
    image::RgbaImage::new(640, 480)
        .save(empty.join("frame_00000.png"))
        .unwrap();
    image::RgbaImage::new(640, 480)
        .save(empty.join("frame_00001.png"))
        .unwrap();
    let twists = empty.join("twists.csv");
    std::fs::write(
        &twists,
        "t,vreal_x,vreal_y,vreal_z,wreal_x,wreal_y,wreal_z\n0,0,0,0,0,0,0\n",
    )
    .unwrap();
    let e = failed(&replay_cli(&["--twists", twists.to_str().unwrap()]));
    assert!(
        e.contains("--twists has 1 rows") && e.contains("2 frames"),
        "{e}"
    );
    // Blank frames: every one refused, the replay completes and writes its results.
    let o = replay_cli(&[]);
    let text = common::succeeded(&o);
    assert!(text.contains("\"refused\": 2"), "{text}");
    for f in [
        "telemetry.csv",
        "summary.json",
        "errors.png",
        "depth.png",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
}
