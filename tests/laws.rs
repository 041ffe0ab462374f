//! The classic laws beside the paper's, on projected features (no renderer), asserted
//! against the properties the literature gives them; and the `compare` study that runs
//! them side by side. Every test prints what it measures.

use std::path::PathBuf;

use homography_servo::control::LawKind;
use homography_servo::report::COMPARISON_COLUMNS;
use homography_servo::scenario::{PoseConfig, ReferenceKind, Scenario};
use homography_servo::sim::runner::{run_scenario, FeatureMode, RunError, RunOptions, RunOutput};
use homography_servo::study::compare::{comparison_row, image_line_deviation_px, LawOutcome};
use homography_servo::study::{compare, CompareOptions, Comparison};

mod common;
use common::scenario;

fn compare_all(name: &str, set: &[&str], tag: &str) -> (Comparison, PathBuf) {
    let s = scenario(name, set);
    let dir = common::fresh_dir(tag);
    let cmp = compare(
        &s,
        &s.default_base_dir(),
        &CompareOptions {
            laws: LawKind::ALL.to_vec(),
            features: FeatureMode::Projected,
            out_dir: dir.clone(),
            workers: 0,
            interrupt: None,
        },
    )
    .unwrap();
    println!(
        "{name} {set:?}:\n{}",
        homography_servo::report::comparison_markdown(&cmp.rows)
    );
    (cmp, dir)
}

fn run_of(cmp: &Comparison, law: LawKind) -> &RunOutput {
    let o = cmp.outcomes.iter().find(|o| o.law == law).unwrap();
    o.run.as_ref().unwrap_or_else(|e| panic!("{law}: {e}"))
}

fn row_of(cmp: &Comparison, law: LawKind) -> &homography_servo::report::ComparisonRow {
    cmp.rows.iter().find(|r| r.law == law.name()).unwrap()
}

/// On the default scenario, free-flying and on the arm: every law converges; PBVS moves
/// the camera on a straight line (path ≤ 1.01 × the distance); IBVS keeps the image paths
/// close to straight lines and pays for it with a longer camera path than PBVS.
fn default_scenario_properties(set: &[&str], tag: &str) {
    let (cmp, dir) = compare_all("regulation.toml", set, tag);
    for r in &cmp.rows {
        assert!(r.converged, "{}: {} ({})", r.law, r.stop_reason, r.message);
        assert!(r.final_translation_error_mm.unwrap() < 0.1, "{}", r.law);
        assert!(r.final_rotation_error_deg.unwrap() < 0.01, "{}", r.law);
    }
    let pbvs = row_of(&cmp, LawKind::Pbvs);
    let ibvs = row_of(&cmp, LawKind::Ibvs);
    let ratio = pbvs.camera_path_length_m.unwrap() / pbvs.straight_line_m.unwrap();
    let ibvs_run = run_of(&cmp, LawKind::Ibvs);
    let deviation = image_line_deviation_px(&ibvs_run.rows, &ibvs_run.desired_features).unwrap();
    let paper_run = run_of(&cmp, LawKind::Paper);
    let paper_dev = image_line_deviation_px(&paper_run.rows, &paper_run.desired_features).unwrap();
    println!(
        "{tag}: PBVS path / straight line = {ratio:.5}; IBVS path {:.4} m vs PBVS {:.4} m; \
         largest image-path deviation from a straight line: IBVS {deviation:.2} px, paper {paper_dev:.2} px",
        ibvs.camera_path_length_m.unwrap(),
        pbvs.camera_path_length_m.unwrap()
    );
    assert!(ratio <= 1.01, "PBVS path {ratio} × the straight line");
    assert!(ibvs.camera_path_length_m.unwrap() > pbvs.camera_path_length_m.unwrap());
    assert!(
        deviation < 2.0,
        "IBVS image paths {deviation} px off straight lines"
    );
    assert!(
        deviation < paper_dev,
        "IBVS is the law with straight image paths"
    );
    // Laws without a depth estimate have no depth error; the paper's law has one.
    assert!(row_of(&cmp, LawKind::Paper).depth_relative_error.unwrap() < 0.01);
    assert!(pbvs.depth_relative_error.is_none());
    // Every file: the table, the plots, one folder per law.
    for f in [
        "comparison.csv",
        "comparison.md",
        "errors.png",
        "camera_paths.png",
        "features.png",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    for law in LawKind::ALL {
        for f in ["telemetry.csv", "summary.json"] {
            assert!(dir.join(law.name()).join(f).is_file(), "{law}/{f} missing");
        }
    }
    let text = std::fs::read_to_string(dir.join("comparison.csv")).unwrap();
    assert_eq!(text.lines().next().unwrap(), COMPARISON_COLUMNS.join(","));
    assert_eq!(text.lines().count(), 1 + LawKind::ALL.len());
}

#[test]
fn every_law_converges_on_the_default_scenario_free_flying() {
    default_scenario_properties(&["sim.mode=free-flying"], "ff");
}

#[test]
fn every_law_converges_on_the_default_scenario_on_the_arm() {
    default_scenario_properties(&[], "arm");
}

/// Classic 2.5D with the true depth turns about a fixed axis at ω_c = K_ω θu, held over
/// each frame: θ_{k+1} = (1 − K_ω Δt) θ_k exactly, on the ideal camera with F* = F_d.
#[test]
fn classic_25d_rotation_error_decays_geometrically_per_frame() {
    let mut s = scenario(
        "regulation.toml",
        &[
            "sim.mode=free-flying",
            "control.law=classic-2.5d",
            "control.depth_source=true",
            "sim.duration_s=3",
        ],
    );
    let desired = s.desired_motion().unwrap().pose_at(0.0);
    let (r, p, y) = desired.rotation.euler_angles();
    s.reference.kind = ReferenceKind::Pose;
    s.reference.camera_pose = Some(PoseConfig::new(
        desired.translation.vector.into(),
        [r, p, y],
    ));
    let out = run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            features: FeatureMode::Projected,
            ..Default::default()
        },
    )
    .unwrap();
    let k = s.control.k_omega.diagonal()[0];
    let dt = 1.0 / s.camera.rate_hz;
    let theta0 = out.rows[0].rotation_error_deg;
    let mut worst = 0.0f64;
    for (i, row) in out.rows.iter().enumerate() {
        let expect = (1.0 - k * dt).powi(i as i32) * theta0;
        worst = worst.max((row.rotation_error_deg - expect).abs() / expect);
    }
    println!(
        "2.5D rotation over {} frames from {theta0:.3}°: largest relative deviation from (1 − KΔt)^k θ₀ = {worst:.2e}",
        out.rows.len()
    );
    assert!(out.rows.len() >= 90);
    assert!(worst < 1e-9, "{worst}");
}

/// Largest retreat of the camera from the target centre beyond its start distance, as a
/// fraction of the start distance.
fn retreat(out: &RunOutput, centre: [f64; 3]) -> f64 {
    let d = |p: &[f64; 3]| {
        ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2))
            .sqrt()
    };
    let start = d(&out.camera_positions[0]);
    out.camera_positions
        .iter()
        .map(|p| (d(p) - start) / start)
        .fold(0.0, f64::max)
}

/// A 100° rotation about the optical axis: IBVS with the current interaction matrix backs
/// the camera away along its axis; classic 2.5D and the paper's law do not.
fn optical_axis_retreat(set: &[&str], tag: &str) {
    let (cmp, _) = compare_all("optical-axis-rotation.toml", set, tag);
    let centre = scenario("optical-axis-rotation.toml", &[]).target.pose.xyz;
    let r: Vec<(LawKind, f64)> = LawKind::ALL
        .iter()
        .map(|&l| (l, retreat(run_of(&cmp, l), centre)))
        .collect();
    println!("{tag}: largest retreat / start distance: {r:?}");
    for (law, back) in r {
        match law {
            LawKind::Ibvs => assert!(back > 0.10, "IBVS retreats only {back}"),
            LawKind::Paper | LawKind::Classic25d => assert!(back < 0.10, "{law} retreats {back}"),
            LawKind::Pbvs => assert!(back < 0.01, "PBVS turns in place, moved {back}"),
        }
    }
    for row in &cmp.rows {
        assert!(row.converged, "{}: {}", row.law, row.message);
    }
}

#[test]
fn ibvs_retreats_under_a_large_optical_axis_rotation_free_flying() {
    optical_axis_retreat(&["sim.mode=free-flying"], "oar-ff");
}

#[test]
fn ibvs_retreats_under_a_large_optical_axis_rotation_on_the_arm() {
    optical_axis_retreat(&[], "oar-arm");
}

/// A law whose run ends early keeps its row with its stop reason; a run that cannot start
/// gets `pipeline-failed` and the error text.
#[test]
fn failed_runs_keep_their_rows() {
    // A 150 mm divergence limit on the arm: IBVS backs away further and is stopped.
    let dir = common::fresh_dir("fail");
    let s = scenario(
        "optical-axis-rotation.toml",
        &["stop.max_translation_error_mm=150", "sim.duration_s=4"],
    );
    let limited = compare(
        &s,
        &s.default_base_dir(),
        &CompareOptions {
            laws: vec![LawKind::Paper, LawKind::Ibvs],
            features: FeatureMode::Projected,
            out_dir: dir.join("limited"),
            workers: 1,
            interrupt: None,
        },
    )
    .unwrap();
    let ibvs = &limited.rows[1];
    println!("{ibvs:?}");
    assert_eq!(
        (ibvs.law.as_str(), ibvs.stop_reason.as_str()),
        ("ibvs", "diverged")
    );
    assert!(!ibvs.converged && ibvs.message.contains("divergence limit"));
    assert!(ibvs.final_translation_error_mm.unwrap() > 150.0);
    assert_eq!(limited.rows[0].stop_reason, "duration-elapsed");

    // A run that returns an error: a row saying so, with the error text.
    let outcome = LawOutcome {
        law: LawKind::Pbvs,
        run: Err(RunError::Worker("law ibvs".into())),
    };
    let row = comparison_row(&s, &outcome);
    assert_eq!(row.stop_reason, "pipeline-failed");
    assert!(!row.converged && row.message.contains("law ibvs"));
    assert!(row.camera_path_length_m.is_none());
    // Every law failing to start (a URDF that is not there) still writes the whole table.
    let mut broken = s.clone();
    broken.robot.as_mut().unwrap().urdf = "no-such-arm.urdf".into();
    let all_failed = compare(
        &broken,
        &broken.default_base_dir(),
        &CompareOptions {
            laws: LawKind::ALL.to_vec(),
            features: FeatureMode::Projected,
            out_dir: dir.join("broken"),
            workers: 2,
            interrupt: None,
        },
    )
    .unwrap();
    for r in &all_failed.rows {
        assert_eq!(r.stop_reason, "pipeline-failed");
        assert!(r.message.contains("no-such-arm.urdf"), "{}", r.message);
    }
    let csv = std::fs::read_to_string(dir.join("broken/comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
}

/// The command line: `compare` writes the table and prints it; bad law names are errors.
#[test]
fn cli_compare_writes_the_table() {
    let scen = common::regulation_path();
    let scen = scen.to_str().unwrap();
    let dir = common::fresh_dir("laws-cli");
    let out_dir = dir.to_str().unwrap();
    let out = common::cli(&[
        "compare",
        scen,
        "--laws",
        "paper,pbvs",
        "--projected",
        "--set",
        "sim.mode=free-flying",
        "--set",
        "sim.duration_s=2",
        "--out",
        out_dir,
    ]);
    let stdout = common::succeeded(&out);
    assert!(
        stdout.contains("| paper |") && stdout.contains("| pbvs |"),
        "{stdout}"
    );
    assert!(dir.join("comparison.csv").is_file() && dir.join("pbvs/telemetry.csv").is_file());
    let out = common::cli(&[
        "compare",
        scen,
        "--laws",
        "paper,vbs",
        "--projected",
        "--out",
        out_dir,
    ]);
    let stderr = common::failed(&out);
    assert!(
        stderr.contains("`vbs`") && stderr.contains("ibvs"),
        "{stderr}"
    );
}

/// The law settings read from a file and from `--set`, with errors naming key and value.
#[test]
fn law_settings_parse_and_bad_values_name_the_key() {
    use homography_servo::control::{DepthSource, IbvsInteraction};
    let s = Scenario::from_str(
        "[control]\nlaw = \"classic-2.5d\"\ndepth_source = \"fixed\"\nibvs_interaction = \"mean\"\n",
        "laws.toml",
    )
    .unwrap();
    assert_eq!(s.control.law, LawKind::Classic25d);
    assert_eq!(s.control.depth_source, DepthSource::Fixed);
    assert_eq!(s.control.ibvs_interaction, IbvsInteraction::Mean);
    let d = Scenario::default();
    assert_eq!(
        (
            d.control.law,
            d.control.depth_source,
            d.control.ibvs_interaction
        ),
        (LawKind::Paper, DepthSource::True, IbvsInteraction::Current)
    );
    let mut o = d.clone();
    o.apply_overrides(&["control.law=pbvs", "control.depth_source=true"])
        .unwrap();
    assert_eq!(
        (o.control.law, o.control.depth_source),
        (LawKind::Pbvs, DepthSource::True)
    );
    o.apply_overrides(&["control.depth_source=estimate"])
        .unwrap();
    assert_eq!(o.control.depth_source, DepthSource::Estimate);
    for bad in [
        "control.law=vbs",
        "control.depth_source=false",
        "control.depth_source=guess",
    ] {
        let e = o.apply_overrides(&[bad]).unwrap_err().to_string();
        let key = bad.split('=').next().unwrap();
        assert!(e.contains(key), "{bad}: {e}");
    }
    let e = Scenario::from_str("[control]\nlaw = \"ibvs2\"\n", "laws.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("laws.toml") && e.contains("ibvs2"), "{e}");
}

/// The classic laws on the estimate converge with it (a depth error in every row); on a
/// fixed wrong depth (ẑ₁*(0) = 0.5 z₁*) 2.5D translates at half the rate and is still
/// converging at 10 s. Tracking: the laws with feed-forward (paper, 2.5D) follow the
/// circle; IBVS and PBVS, regulation laws, run to the end lagging behind it.
#[test]
fn depth_sources_and_tracking() {
    let ff = ["sim.mode=free-flying"];
    let (est, _) = compare_all(
        "regulation.toml",
        &[ff[0], "control.depth_source=estimate"],
        "estimate",
    );
    for r in &est.rows {
        assert!(r.converged, "{}", r.law);
        assert!(r.depth_relative_error.unwrap() < 0.01, "{}", r.law);
    }
    let (fixed, _) = compare_all(
        "regulation.toml",
        &[ff[0], "control.depth_source=fixed"],
        "fixed",
    );
    let (truth, _) = compare_all("regulation.toml", &ff, "true");
    let final_mm = |c: &Comparison, l: LawKind| row_of(c, l).final_translation_error_mm.unwrap();
    let (e_fixed, e_true) = (
        final_mm(&fixed, LawKind::Classic25d),
        final_mm(&truth, LawKind::Classic25d),
    );
    println!(
        "2.5D final translation error: fixed depth {e_fixed:.4} mm, true depth {e_true:.4} mm"
    );
    assert!(
        e_fixed > 10.0 * e_true && e_fixed < 2.0,
        "{e_fixed} vs {e_true}"
    );
    assert!(row_of(&fixed, LawKind::Classic25d)
        .depth_relative_error
        .is_none());

    let (track, _) = compare_all("tracking.toml", &ff, "tracking");
    for law in [LawKind::Paper, LawKind::Classic25d] {
        let r = row_of(&track, law);
        assert!(
            r.converged && r.final_translation_error_mm.unwrap() < 0.1,
            "{law}"
        );
    }
    for law in [LawKind::Ibvs, LawKind::Pbvs] {
        let r = row_of(&track, law);
        assert_eq!(r.stop_reason, "duration-elapsed");
        let lag = r.final_translation_error_mm.unwrap();
        assert!(lag > 5.0 && lag < 100.0, "{law}: {lag} mm");
        assert!(
            r.final_image_error_px.is_none(),
            "no fixed desired image while tracking"
        );
    }
}
