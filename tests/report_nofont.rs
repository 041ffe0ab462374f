//! Plots without text: the path taken when no TrueType font is installed. This test binary
//! never registers a font, so any text drawn would fail (plotters' ab_glyph backend has no
//! built-in font) — the test shows the no-text path draws none.

use homography_servo::report::{
    plot_camera_path, plot_depth, plot_errors, plot_feature_paths, plot_joints, ErrorMarks,
    JointInfo, PlotOptions, TelemetryRow,
};

fn rows() -> Vec<TelemetryRow> {
    (0..90)
        .map(|k| {
            let t = k as f64 / 30.0;
            let d = (-t).exp();
            TelemetryRow {
                t,
                e_v: [10.0 * d, 0.0, 0.0],
                e_omega: [0.1 * d, 0.0, 0.0],
                z_hat: 0.5 - 0.2 * d,
                q: vec![0.2 * d, -0.1],
                qd: vec![-0.2 * d, 0.0],
                features: vec![Some([300.0 + 20.0 * d, 200.0]), None],
                translation_error_mm: 100.0 * d,
                rotation_error_deg: 20.0 * d,
                depth_true: 0.5,
                ..Default::default()
            }
        })
        .collect()
}

#[test]
fn plots_without_a_font_draw_no_text_and_still_succeed() {
    let dir = std::env::temp_dir().join(format!("hs-nofont-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let opts = PlotOptions {
        width: 500,
        height: 400,
        labels: false,
    };
    let rows = rows();
    let marks = ErrorMarks {
        translation_tol_mm: Some(1.0),
        rotation_tol_deg: Some(0.1),
        converged_at: Some(2.0),
    };
    plot_errors(dir.join("errors.png"), &rows, &marks, &opts).unwrap();
    plot_depth(dir.join("depth.png"), &rows, &opts).unwrap();
    plot_feature_paths(
        dir.join("features.png"),
        &rows,
        &[[300.0, 200.0]],
        (640, 480),
        &opts,
    )
    .unwrap();
    plot_joints(
        dir.join("joints.png"),
        &rows,
        &[
            JointInfo::revolute("j1", (-1.0, 1.0)),
            JointInfo::revolute("j2", (-0.5, 0.5)),
        ],
        0.05,
        &opts,
    )
    .unwrap();
    plot_camera_path(
        dir.join("camera_path.png"),
        &[[0.35, 0.1, 0.5], [0.4, 0.0, 0.4]],
        &[[0.4, 0.0, 0.4]],
        &opts,
    )
    .unwrap();
    for f in [
        "errors.png",
        "depth.png",
        "features.png",
        "joints.png",
        "camera_path.png",
    ] {
        let img = image::open(dir.join(f)).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (500, 400), "{f}");
        let inked = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(inked > 200, "{f} is blank");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
