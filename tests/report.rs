//! Looking at a run: the animation decoded back, and the report pages of a run, a
//! comparison and a sweep opened in a real headless browser (Chromium): no console
//! message, every image decoded, a screenshot that is not blank. Also: a run's results do
//! not change with the animation on, and an animation that cannot be written costs
//! neither the summary nor the telemetry.
//!
//! The browser checks skip (saying so) only when `/usr/bin/chromium` is absent and
//! `HS_REQUIRE_BROWSER` is unset; CI sets it, so there a missing browser fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use homography_servo::report::read_telemetry_csv;
use homography_servo::sim::runner::{run_scenario, FeatureMode, RunOptions};
use image::AnimationDecoder;

mod common;
use common::{cli, fresh_dir, regulation_path, stderr};

const CHROMIUM: &str = "/usr/bin/chromium";

/// Whether the browser checks run: Chromium is there, or it is required (then its absence
/// fails the test).
fn browser_available() -> bool {
    if Path::new(CHROMIUM).is_file() {
        return true;
    }
    assert!(
        std::env::var_os("HS_REQUIRE_BROWSER").is_none(),
        "HS_REQUIRE_BROWSER is set but {CHROMIUM} is missing: install the `chromium` package \
         (bash .ci/setup does)"
    );
    println!(
        "SKIPPED the browser check: {CHROMIUM} not found (install `chromium`, or set \
         HS_REQUIRE_BROWSER=1 to make its absence a failure)"
    );
    false
}

/// Headless Chromium on `page` with `args`, under a time limit, with a fresh profile.
fn chromium(page: &Path, args: &[&str]) -> Output {
    let profile = common::empty_dir("chromium-profile");
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let out = Command::new("timeout")
        .args(["120", CHROMIUM])
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(&url)
        .output()
        .expect("chromium runs");
    let _ = std::fs::remove_dir_all(&profile);
    assert!(out.status.success(), "chromium on {url}: {}", stderr(&out));
    out
}

/// The page loads in Chromium with no console message (no script error), every one of
/// its images (at least `min_images`) decodes, and its screenshot is not blank.
fn check_in_browser(page: &Path, min_images: usize) {
    if !browser_available() {
        return;
    }
    let out = chromium(
        page,
        &[
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=15000",
            "--dump-dom",
        ],
    );
    let console: Vec<String> = stderr(&out)
        .lines()
        .filter(|l| l.contains(":CONSOLE") || l.contains("Uncaught"))
        .map(String::from)
        .collect();
    assert!(
        console.is_empty(),
        "{}: console says {console:#?}",
        page.display()
    );
    let dom = common::stdout(&out);
    let check = dom
        .split("id=\"image-check\"")
        .nth(1)
        .and_then(|rest| rest.split('<').next())
        .unwrap_or_default()
        .to_string();
    let counts: Vec<usize> = check
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|n| n.parse().ok())
        .collect();
    println!("{}: {check}", page.display());
    assert!(
        counts.len() == 2 && counts[0] == counts[1] && counts[1] >= min_images,
        "{}: the page's image check says `{check}` (want all of at least {min_images})",
        page.display()
    );
    let shot = common::empty_dir("screenshot").join("page.png");
    chromium(
        page,
        &[
            "--hide-scrollbars",
            "--window-size=1200,2400",
            &format!("--screenshot={}", shot.display()),
        ],
    );
    let img = image::open(&shot).expect("a screenshot").to_rgb8();
    assert_eq!(img.dimensions(), (1200, 2400));
    let inked = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    let colours: std::collections::BTreeSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        inked > 50_000 && colours.len() > 50,
        "{}: the screenshot is nearly blank ({inked} px inked, {} colours)",
        page.display(),
        colours.len()
    );
}

/// The page's text, with its tables and inlined images counted.
fn page_text(dir: &Path) -> String {
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
    assert!(html.contains("<table>"), "no table");
    assert!(!html.contains("src=\"http") && !html.contains("src=\"file"));
    html
}

fn count(html: &str, what: &str) -> usize {
    html.matches(what).count()
}

#[test]
fn a_rendered_run_has_an_animation_and_a_page_that_loads_in_a_browser() {
    common::setup_env();
    let s = common::scenario(
        "regulation.toml",
        &["sim.duration_s=1.0", "output.animation_every=1"],
    );
    let dir = fresh_dir("report-run");
    let out = run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            out_dir: Some(dir.clone()),
            animation: true,
            features: FeatureMode::Rendered,
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert!(out.write_error.is_none(), "{:?}", out.write_error);
    // 31 frames (0..=30), one image each, decoded back.
    let gif = dir.join("animation.gif");
    let bytes = std::fs::metadata(&gif).unwrap().len();
    assert!(
        bytes < s.output.animation_max_kib as u64 * 1024,
        "{bytes} B"
    );
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), out.rows.len());
    assert_eq!(frames.len(), 31);
    let (w, h) = frames[0].buffer().dimensions();
    assert_eq!(w, 640, "two 320 px views side by side");
    assert!(h > 240 && h < 320, "{h}");
    // The camera moves: the first and last images differ in the camera view.
    let view = |f: &image::Frame| {
        let b = f.buffer();
        (0..240)
            .flat_map(|y| (0..320).map(move |x| (x, y)))
            .map(|(x, y)| b.get_pixel(x, y).0)
            .collect::<Vec<_>>()
    };
    assert_ne!(view(&frames[0]), view(&frames[30]));
    // The page: the summary with units and the description, the animation and six plots.
    let html = page_text(&dir);
    assert!(html.contains(&s.description), "no description");
    assert!(html.contains("<td>final_translation_error_mm</td>") && html.contains("<td>mm</td>"));
    assert_eq!(count(&html, "src=\"data:image/gif;base64,"), 1);
    assert_eq!(count(&html, "src=\"data:image/png;base64,"), 6);
    assert!(out.files.contains(&dir.join("report.html")) && out.files.contains(&gif));
    check_in_browser(&dir.join("report.html"), 7);
}

#[test]
fn a_comparison_page_shows_the_laws_side_by_side() {
    let dir = fresh_dir("report-compare");
    let o = cli(&[
        "compare",
        regulation_path().to_str().unwrap(),
        "--laws",
        "paper,ibvs",
        "--projected",
        "--set",
        "sim.duration_s=1.0",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = page_text(&dir);
    assert!(
        html.contains("<th>paper</th><th>ibvs</th>"),
        "laws are not columns"
    );
    assert!(html.contains("<td>time_to_1mm_s</td><td>s</td>"));
    assert_eq!(count(&html, "src=\"data:image/png;base64,"), 3);
    // Each law's own page is linked, and is there.
    for law in ["paper", "ibvs"] {
        assert!(html.contains(&format!("href=\"{law}/report.html\"")));
        assert!(dir.join(law).join("report.html").is_file());
    }
    check_in_browser(&dir.join("report.html"), 3);
}

#[test]
fn a_sweep_page_has_the_aggregate_table_and_its_plots() {
    let dir = common::empty_dir("report-sweep");
    let file = common::write_sweep_file(
        &dir,
        "sweep.toml",
        "[set]\n\"sim.duration_s\" = 0.4\n[grid]\n\"camera.pixel_noise_px\" = [0.0, 0.3]\n",
    );
    let out = dir.join("out");
    let o = cli(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--projected",
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = page_text(&out);
    assert!(
        html.contains("<th>camera.pixel_noise_px [px]</th>"),
        "axis without unit"
    );
    assert!(html.contains("final_translation_error_mm_median [mm]"));
    // Two grid points: a header row and two rows in the aggregate table.
    let table = html
        .split("<table>")
        .nth(1)
        .unwrap()
        .split("</table>")
        .next()
        .unwrap();
    assert_eq!(count(table, "<tr>"), 3, "{table}");
    let plots = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("plot_")
        })
        .count();
    assert!(plots >= 1);
    assert_eq!(count(&html, "src=\"data:image/png;base64,"), plots);
    check_in_browser(&out.join("report.html"), plots);
}

/// `run --projected` on the default scenario for 1 s into `out`, with `extra` arguments.
fn run_projected(out: &Path, extra: &[&str]) -> Output {
    let scenario = regulation_path();
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--projected",
        "--set",
        "sim.duration_s=1.0",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    cli(&args)
}

/// summary.json without the keys that measure wall time.
fn summary_without_timing(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let obj = v.as_object_mut().unwrap();
    for k in ["wall_time_s", "realtime_factor", "stage_times_s"] {
        assert!(obj.remove(k).is_some(), "{k}");
    }
    v
}

#[test]
fn the_animation_changes_no_result_and_projected_runs_get_one_too() {
    let (off, on) = (fresh_dir("report-off"), fresh_dir("report-on"));
    assert_eq!(run_projected(&off, &[]).status.code(), Some(3));
    assert_eq!(run_projected(&on, &["--animation"]).status.code(), Some(3));
    assert!(!off.join("animation.gif").exists());
    let read = |d: &PathBuf| std::fs::read(d.join("telemetry.csv")).unwrap();
    assert_eq!(
        read(&off),
        read(&on),
        "telemetry differs with the animation on"
    );
    assert_eq!(summary_without_timing(&off), summary_without_timing(&on));
    // A projected run is rendered for its animation after the run: 31 frames, every 5th.
    let file = std::io::BufReader::new(std::fs::File::open(on.join("animation.gif")).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 7);
    // --animation without --out is a usage error.
    let o = cli(&[
        "run",
        regulation_path().to_str().unwrap(),
        "--projected",
        "--animation",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--animation needs --out"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_animation_that_cannot_be_written_keeps_the_summary_and_telemetry() {
    let out = common::empty_dir("report-blocked");
    // A folder where the animation should go: it cannot be renamed into place.
    std::fs::create_dir_all(out.join("animation.gif")).unwrap();
    let o = run_projected(&out, &["--animation"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("animation.gif"), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["stop_reason"], "write-failed");
    assert!(s["stop_message"]
        .as_str()
        .unwrap()
        .contains("animation.gif"));
    let t = read_telemetry_csv(out.join("telemetry.csv")).unwrap();
    assert_eq!(t.rows.len() as u64, s["frames"].as_u64().unwrap());
    // The plots and the page are still written; the page says what went wrong.
    assert!(out.join("errors.png").is_file() && out.join("joints.png").is_file());
    let html = page_text(&out);
    assert!(html.contains("write-failed") || html.contains("did not converge"));
    assert_eq!(count(&html, "image/gif"), 0);
}
