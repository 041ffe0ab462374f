//! `telemetry.csv`: one row per camera frame.

use super::ReportError;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// One camera frame of a run. Vectors of the camera (errors, twists) are in the current
/// camera frame F; twists are (v_x, v_y, v_z, ω_x, ω_y, ω_z) in m/s and rad/s.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TelemetryRow {
    /// Simulated time, seconds.
    pub t: f64,
    /// e_v = p_e − p_ed (pixels, pixels, log ratio).
    pub e_v: [f64; 3],
    /// e_ω = Θ − Θ_d, radians.
    pub e_omega: [f64; 3],
    /// Commanded camera twist (v, ω).
    pub twist_cmd: [f64; 6],
    /// Realised camera twist (encoders through the Jacobian; the command on the ideal bed).
    pub twist_real: [f64; 6],
    /// Depth estimate ẑ₁*, metres.
    pub z_hat: f64,
    /// λ_z = Σ‖Y_k‖² of the history stack.
    pub lambda_z: f64,
    /// Joint positions (empty on the free-flying bed).
    pub q: Vec<f64>,
    /// Joint velocities (same length as `q`).
    pub qd: Vec<f64>,
    /// A joint was held at a position limit this frame.
    pub position_limited: bool,
    /// A joint velocity command was scaled down to its limit this frame.
    pub velocity_saturated: bool,
    /// The damped least-squares mapping was near a singularity (damping active).
    pub damped: bool,
    /// Features reached the controller this frame. False during the latency warm-up and
    /// on frames that lost or dropped their features (their feature cells are empty).
    pub features_valid: bool,
    /// Detected feature pixels [u, v] in feature order; `None` when not detected.
    pub features: Vec<Option<[f64; 2]>>,
    /// Ground truth: distance between the current and desired camera positions, mm.
    pub translation_error_mm: f64,
    /// Ground truth: rotation angle between the current and desired camera, degrees.
    pub rotation_error_deg: f64,
    /// Ground truth: z₁*, the depth of feature 1 in the reference camera F*, metres.
    pub depth_true: f64,
    /// Ground truth: RMS distance between the noise-free, undistorted current and desired
    /// feature pixels (what the controller regulates), pixels.
    pub image_error_px: f64,
    /// Per feature: distance between the reconstructed m̄_i* and the truth, mm (non-finite
    /// when the frame was not processed).
    pub reconstruction_error_mm: Vec<f64>,
    /// The camera position in F* recovered from the estimate, −Rᵀ x_f with x_f scaled by
    /// the identified depth, metres (non-finite when the frame was not processed).
    pub camera_in_reference_estimate: [f64; 3],
    /// Ground truth: the camera position in F*, metres.
    pub camera_in_reference: [f64; 3],
    /// A picture front end's statistics of this frame (`None` for dots, and on frames
    /// that were not measured).
    pub tracking: Option<TrackingStats>,
}

/// One frame of a picture's tracking, as the trailing telemetry columns of picture runs
/// ([`TRACKING_COLUMNS`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingStats {
    /// Points the front end tracked.
    pub points: usize,
    /// Of them, the inliers of G.
    pub inliers: usize,
    /// Area of the current image spanned by the inliers (convex hull), px².
    pub area_px: f64,
    /// A direct tracker's iterations (0 for the points front end).
    pub iterations: usize,
    /// A direct tracker's final photometric RMS, grey levels (NaN otherwise).
    pub photometric_rms: f64,
    /// A direct tracker's fraction of pixels weighted as outliers (NaN otherwise).
    pub outlier_fraction: f64,
}

/// The columns picture runs append to the telemetry (dot runs do not have them).
pub const TRACKING_COLUMNS: [&str; 6] = [
    "points_tracked",
    "inliers",
    "area_px",
    "iterations",
    "photometric_rms",
    "outlier_fraction",
];

impl TelemetryRow {
    /// The row's cells in the order of [`telemetry_header`] (with [`TRACKING_COLUMNS`]
    /// when `tracking`), as numbers: flags 1 or 0, and NaN for what the file leaves empty
    /// (missing features, non-finite values). `telemetry.csv` is these numbers printed.
    pub fn values(&self, tracking: bool) -> Vec<f64> {
        let n = self.features.len();
        let mut v = Vec::with_capacity(telemetry_width(self.q.len(), n) + 6);
        v.push(self.t);
        v.extend(self.e_v);
        v.extend(self.e_omega);
        v.extend(self.twist_cmd);
        v.extend(self.twist_real);
        v.extend([self.z_hat, self.lambda_z]);
        v.extend(&self.q);
        v.extend(&self.qd);
        v.extend(
            [
                self.position_limited,
                self.velocity_saturated,
                self.damped,
                self.features_valid,
            ]
            .map(|b| if b { 1.0 } else { 0.0 }),
        );
        for f in &self.features {
            v.extend(f.unwrap_or([f64::NAN; 2]));
        }
        v.extend([
            self.translation_error_mm,
            self.rotation_error_deg,
            self.depth_true,
            self.image_error_px,
        ]);
        v.extend(&self.reconstruction_error_mm);
        v.extend(self.camera_in_reference_estimate);
        v.extend(self.camera_in_reference);
        if tracking {
            v.extend(tracking_values(self.tracking.as_ref()));
        }
        v.iter_mut()
            .filter(|x| !x.is_finite())
            .for_each(|x| *x = f64::NAN);
        v
    }

    /// The ground-truth errors the stop criteria look at.
    pub fn frame_errors(&self) -> crate::outcome::FrameErrors {
        crate::outcome::FrameErrors {
            t: self.t,
            translation_mm: self.translation_error_mm,
            rotation_deg: self.rotation_error_deg,
            depth_relative: super::summary::relative_depth_error(self),
        }
    }
}

/// The CSV columns for an arm whose joints are named `joint_names` (the URDF names, in the
/// order of `q`; empty on the free-flying bed) and `n_features` features:
/// `t, e_v_x.., e_w_x.., vcmd_x, vcmd_y, vcmd_z, wcmd_x.., vreal_x.., wreal_x.., z_hat,
/// lambda_z, q_<name>.., qd_<name>.., position_limited, velocity_saturated, damped,
/// features_valid, u0, v0, u1, v1, ..,
/// translation_error_mm, rotation_error_deg, depth_true, image_error_px, rec_err0_mm..,
/// cam_ref_est_x.., cam_ref_x..`. A character of a name that would break the CSV (anything
/// but letters, digits and `_-.:/`) is written as `_`.
pub fn telemetry_header(joint_names: &[String], n_features: usize) -> Vec<String> {
    let names: Vec<String> = joint_names.iter().map(|n| column_name(n)).collect();
    header_with_joint_columns(
        names.iter().map(|n| format!("q_{n}")).collect(),
        names.iter().map(|n| format!("qd_{n}")).collect(),
        n_features,
    )
}

/// The header files had before joints were named: `q0.., qd0..` by index.
fn indexed_header(dof: usize, n_features: usize) -> Vec<String> {
    header_with_joint_columns(
        (0..dof).map(|i| format!("q{i}")).collect(),
        (0..dof).map(|i| format!("qd{i}")).collect(),
        n_features,
    )
}

/// A joint name as it appears in a column: CSV-breaking characters replaced by `_`.
fn column_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_alphanumeric() || "_-.:/".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The header with the given joint position and velocity columns.
fn header_with_joint_columns(
    q_cols: Vec<String>,
    qd_cols: Vec<String>,
    n_features: usize,
) -> Vec<String> {
    let mut h: Vec<String> = vec!["t".into()];
    for a in ["x", "y", "z"] {
        h.push(format!("e_v_{a}"));
    }
    for a in ["x", "y", "z"] {
        h.push(format!("e_w_{a}"));
    }
    for kind in ["cmd", "real"] {
        for part in ["v", "w"] {
            for a in ["x", "y", "z"] {
                h.push(format!("{part}{kind}_{a}"));
            }
        }
    }
    h.push("z_hat".into());
    h.push("lambda_z".into());
    h.extend(q_cols);
    h.extend(qd_cols);
    h.push("position_limited".into());
    h.push("velocity_saturated".into());
    h.push("damped".into());
    h.push("features_valid".into());
    for i in 0..n_features {
        h.push(format!("u{i}"));
        h.push(format!("v{i}"));
    }
    h.push("translation_error_mm".into());
    h.push("rotation_error_deg".into());
    h.push("depth_true".into());
    h.push("image_error_px".into());
    h.extend((0..n_features).map(|i| format!("rec_err{i}_mm")));
    for prefix in ["cam_ref_est", "cam_ref"] {
        for a in ["x", "y", "z"] {
            h.push(format!("{prefix}_{a}"));
        }
    }
    h
}

/// Streams `telemetry.csv` row by row. Rows go to a hidden partial file next to it
/// ([`super::partial_path`]), flushed after every row; [`TelemetryWriter::finish`] renames
/// it into place, so the file under its real name is always whole. A writer dropped
/// without `finish` removes its partial file.
#[derive(Debug)]
pub struct TelemetryWriter {
    out: BufWriter<File>,
    path: PathBuf,
    partial: PathBuf,
    finished: bool,
    dof: usize,
    n_features: usize,
    tracking: bool,
    rows: usize,
}

impl TelemetryWriter {
    /// Create (truncate) the file and write the header for joints named `joint_names`
    /// (empty on the free-flying bed) and `n_features` features.
    pub fn create(
        path: impl AsRef<Path>,
        joint_names: &[String],
        n_features: usize,
    ) -> Result<Self, ReportError> {
        Self::create_with_tracking(path, joint_names, n_features, false)
    }

    /// The same, with the [`TRACKING_COLUMNS`] of a picture run after the others when
    /// `tracking` is set.
    pub fn create_with_tracking(
        path: impl AsRef<Path>,
        joint_names: &[String],
        n_features: usize,
        tracking: bool,
    ) -> Result<Self, ReportError> {
        let dof = joint_names.len();
        let path = path.as_ref().to_path_buf();
        let partial = super::partial_path(&path);
        let file = File::create(&partial).map_err(|e| ReportError::io(&path, e))?;
        let mut w = Self {
            out: BufWriter::new(file),
            path,
            partial,
            finished: false,
            dof,
            n_features,
            tracking,
            rows: 0,
        };
        let mut header = telemetry_header(joint_names, n_features);
        if tracking {
            header.extend(TRACKING_COLUMNS.iter().map(|c| c.to_string()));
        }
        let header = header.join(",");
        writeln!(w.out, "{header}")
            .and_then(|_| w.out.flush())
            .map_err(|e| ReportError::io(&w.path, e))?;
        Ok(w)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Append one row. The row must have `dof` joint positions and velocities and
    /// `n_features` features. Non-finite numbers and undetected features are written as empty
    /// cells.
    pub fn write_row(&mut self, row: &TelemetryRow) -> Result<(), ReportError> {
        for (what, got, expected) in [
            ("joint positions", row.q.len(), self.dof),
            ("joint velocities", row.qd.len(), self.dof),
            ("features", row.features.len(), self.n_features),
            (
                "reconstruction errors",
                row.reconstruction_error_mm.len(),
                self.n_features,
            ),
        ] {
            if got != expected {
                return Err(ReportError::Shape {
                    path: self.path.clone(),
                    what,
                    expected,
                    got,
                });
            }
        }
        let cells: Vec<String> = row.values(self.tracking).into_iter().map(num).collect();
        writeln!(self.out, "{}", cells.join(","))
            .and_then(|_| self.out.flush())
            .map_err(|e| ReportError::io(&self.path, e))?;
        self.rows += 1;
        Ok(())
    }

    /// Flush, close and move the file into place; returns the number of rows written.
    pub fn finish(mut self) -> Result<usize, ReportError> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_data())
            .map_err(|e| ReportError::io(&self.path, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| ReportError::io(&self.path, e))?;
        self.finished = true;
        Ok(self.rows)
    }
}

impl Drop for TelemetryWriter {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

fn telemetry_width(dof: usize, n_features: usize) -> usize {
    1 + 3 + 3 + 6 + 6 + 2 + 2 * dof + 4 + 2 * n_features + 3 + 1 + n_features + 6
}

/// The [`TRACKING_COLUMNS`] values of a frame (all NaN when it was not measured).
fn tracking_values(t: Option<&TrackingStats>) -> [f64; 6] {
    match t {
        Some(t) => [
            t.points as f64,
            t.inliers as f64,
            t.area_px,
            t.iterations as f64,
            t.photometric_rms,
            t.outlier_fraction,
        ],
        None => [f64::NAN; 6],
    }
}

/// Shortest round-trip decimal; empty for non-finite values.
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// A telemetry file read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Telemetry {
    /// Number of joints (from the joint columns).
    pub dof: usize,
    /// The joint names of the `q_<name>` columns; `None` for a file whose columns name the
    /// joints by index (`q0`, `qd0`, ...).
    pub joint_names: Option<Vec<String>>,
    /// Number of features (from the `u*` columns).
    pub n_features: usize,
    /// The rows, in file order.
    pub rows: Vec<TelemetryRow>,
}

/// Read a `telemetry.csv` written by [`TelemetryWriter`]. The dof and feature count come
/// from the header. Empty numeric cells (non-finite values when written) read as 0 for
/// vectors and errors; empty feature cells read as `None`.
pub fn read_telemetry_csv(path: impl AsRef<Path>) -> Result<Telemetry, ReportError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|e| ReportError::read(path, e))?;
    let mut lines = BufReader::new(file).lines();
    let header = match lines.next() {
        Some(l) => l.map_err(|e| ReportError::read(path, e))?,
        None => return Err(ReportError::parse(path, 1, "empty file, no header")),
    };
    let mut cols: Vec<&str> = header.trim_end().split(',').collect();
    let tracking = cols.ends_with(&TRACKING_COLUMNS);
    if tracking {
        cols.truncate(cols.len() - TRACKING_COLUMNS.len());
    }
    let (mut expected, joint_names) = expected_header(&cols).ok_or_else(|| {
        ReportError::parse(
            path,
            1,
            "not a telemetry header (no `t,e_v_x,..,lambda_z,..,position_limited` columns)",
        )
    })?;
    let dof = joint_names
        .as_ref()
        .map_or_else(|| joint_columns(&cols).0, Vec::len);
    let n_features = cols
        .iter()
        .filter(|c| c.starts_with('u') && c[1..].parse::<usize>().is_ok())
        .count();
    let matches = cols == expected;
    if tracking {
        expected.extend(TRACKING_COLUMNS.iter().map(|c| c.to_string()));
    }
    if !matches {
        return Err(ReportError::parse(
            path,
            1,
            format!(
                "header does not match a telemetry file with {dof} joints and {n_features} features"
            ),
        ));
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let line_no = i + 2;
        let line = line.map_err(|e| ReportError::read(path, e))?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.trim_end().split(',').collect();
        if cells.len() != expected.len() {
            return Err(ReportError::parse(
                path,
                line_no,
                format!("{} cells, expected {}", cells.len(), expected.len()),
            ));
        }
        let mut c = Cells {
            cells: &cells,
            names: &expected,
            k: 0,
            path,
            line_no,
        };
        let mut row = c.row(dof, n_features)?;
        if tracking {
            row.tracking = c.tracking()?;
        }
        rows.push(row);
    }
    Ok(Telemetry {
        dof,
        joint_names,
        n_features,
        rows,
    })
}

/// The number of joints of a header (the columns between `lambda_z` and
/// `position_limited`, half positions and half velocities) and where their columns start;
/// `(0, 0)` when the header has neither column.
fn joint_columns(cols: &[&str]) -> (usize, usize) {
    let start = cols.iter().position(|c| *c == "lambda_z").map(|i| i + 1);
    let end = cols.iter().position(|c| *c == "position_limited");
    match (start, end) {
        (Some(s), Some(e)) if e >= s => ((e - s) / 2, s),
        _ => (0, 0),
    }
}

/// The header a file with these columns must have, and its joint names: named columns
/// (`q_<name>`, `qd_<name>`) give the names, indexed ones (`q0`, `qd0`) give `None`.
/// `None` when the columns are not a telemetry header at all.
fn expected_header(cols: &[&str]) -> Option<(Vec<String>, Option<Vec<String>>)> {
    let (dof, start) = joint_columns(cols);
    if start == 0 {
        return None;
    }
    let n_features = cols
        .iter()
        .filter(|c| c.starts_with('u') && c[1..].parse::<usize>().is_ok())
        .count();
    let named: Option<Vec<String>> = cols[start..start + dof]
        .iter()
        .map(|c| c.strip_prefix("q_").map(String::from))
        .collect();
    match named {
        Some(names) => Some((telemetry_header(&names, n_features), Some(names))),
        None => Some((indexed_header(dof, n_features), None)),
    }
}

/// A cursor over the cells of one CSV line.
struct Cells<'a> {
    cells: &'a [&'a str],
    names: &'a [String],
    k: usize,
    path: &'a Path,
    line_no: usize,
}

impl Cells<'_> {
    /// The whole row, in the column order of [`telemetry_header`].
    fn row(&mut self, dof: usize, n_features: usize) -> Result<TelemetryRow, ReportError> {
        let t = self.num()?;
        let e_v = to3(&self.vec(3)?);
        let e_omega = to3(&self.vec(3)?);
        let twist_cmd = to6(&self.vec(6)?);
        let twist_real = to6(&self.vec(6)?);
        let zl = self.vec(2)?;
        let q = self.vec(dof)?;
        let qd = self.vec(dof)?;
        let flags = self.vec(4)?;
        let features = (0..n_features)
            .map(|_| {
                Ok(match (self.opt()?, self.opt()?) {
                    (Some(u), Some(v)) => Some([u, v]),
                    _ => None,
                })
            })
            .collect::<Result<Vec<_>, ReportError>>()?;
        let truth = self.vec(3)?;
        let image_error_px = self.nan()?;
        let reconstruction_error_mm = (0..n_features)
            .map(|_| self.nan())
            .collect::<Result<Vec<_>, _>>()?;
        let est = (0..3).map(|_| self.nan()).collect::<Result<Vec<_>, _>>()?;
        let cam = self.vec(3)?;
        Ok(TelemetryRow {
            t,
            e_v,
            e_omega,
            twist_cmd,
            twist_real,
            z_hat: zl[0],
            lambda_z: zl[1],
            q,
            qd,
            position_limited: flags[0] != 0.0,
            velocity_saturated: flags[1] != 0.0,
            damped: flags[2] != 0.0,
            features_valid: flags[3] != 0.0,
            features,
            translation_error_mm: truth[0],
            rotation_error_deg: truth[1],
            depth_true: truth[2],
            image_error_px,
            reconstruction_error_mm,
            camera_in_reference_estimate: to3(&est),
            camera_in_reference: to3(&cam),
            tracking: None,
        })
    }

    /// The [`TRACKING_COLUMNS`]: `None` when the frame's cells are empty.
    fn tracking(&mut self) -> Result<Option<TrackingStats>, ReportError> {
        let v = (0..TRACKING_COLUMNS.len())
            .map(|_| self.opt())
            .collect::<Result<Vec<_>, _>>()?;
        let Some(points) = v[0] else {
            return Ok(None);
        };
        Ok(Some(TrackingStats {
            points: points as usize,
            inliers: v[1].unwrap_or(0.0) as usize,
            area_px: v[2].unwrap_or(f64::NAN),
            iterations: v[3].unwrap_or(0.0) as usize,
            photometric_rms: v[4].unwrap_or(f64::NAN),
            outlier_fraction: v[5].unwrap_or(f64::NAN),
        }))
    }

    /// The next cell: `None` when empty; an error naming the column when not a number.
    fn opt(&mut self) -> Result<Option<f64>, ReportError> {
        let c = self.cells.get(self.k).map_or("", |c| c.trim());
        let col = self.names.get(self.k).map_or("?", |s| s.as_str());
        self.k += 1;
        if c.is_empty() {
            return Ok(None);
        }
        match c.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(ReportError::parse(
                self.path,
                self.line_no,
                format!("column `{col}`: `{c}` is not a finite number"),
            )),
        }
    }

    /// The next cell, empty read as NaN (values that are unknown, not zero).
    fn nan(&mut self) -> Result<f64, ReportError> {
        Ok(self.opt()?.unwrap_or(f64::NAN))
    }

    /// The next cell, empty read as 0.
    fn num(&mut self) -> Result<f64, ReportError> {
        Ok(self.opt()?.unwrap_or(0.0))
    }

    fn vec(&mut self, n: usize) -> Result<Vec<f64>, ReportError> {
        (0..n).map(|_| self.num()).collect()
    }
}

fn to3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn to6(v: &[f64]) -> [f64; 6] {
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::{decaying_rows, temp_dir};

    #[test]
    fn csv_round_trip_keeps_header_rows_and_values() {
        let dir = temp_dir("csv");
        let path = dir.join("telemetry.csv");
        let rows = decaying_rows(3.0);
        let names = ["shoulder".to_string(), "elbow joint".to_string()];
        let mut w = TelemetryWriter::create(&path, &names, 4).unwrap();
        for r in &rows {
            w.write_row(r).unwrap();
        }
        assert_eq!(w.rows(), rows.len());
        assert_eq!(w.finish().unwrap(), rows.len());

        let text = std::fs::read_to_string(&path).unwrap();
        let header = text.lines().next().unwrap();
        assert!(header.starts_with("t,e_v_x,e_v_y,e_v_z,e_w_x"));
        // The names (a space would be fine in CSV, but a name is one token: it becomes `_`).
        assert!(header.contains(
            ",lambda_z,q_shoulder,q_elbow_joint,qd_shoulder,qd_elbow_joint,position_limited,"
        ));
        assert!(header.contains(",u0,v0,u1,v1,u2,v2,u3,v3,translation_error_mm,"));
        assert!(!header.contains(",q0,"));
        assert_eq!(text.lines().count(), rows.len() + 1);
        assert_eq!(header.split(',').count(), telemetry_width(2, 4));

        let back = read_telemetry_csv(&path).unwrap();
        assert_eq!(back.dof, 2);
        assert_eq!(
            back.joint_names,
            Some(vec!["shoulder".to_string(), "elbow_joint".to_string()])
        );
        assert_eq!(back.n_features, 4);
        assert_eq!(back.rows.len(), rows.len());
        // Shortest round-trip formatting: exact equality, lost features stay lost.
        assert_eq!(back.rows, rows);
        assert!(back.rows.last().unwrap().features[3].is_none());
    }

    #[test]
    fn free_flying_rows_have_no_joint_columns() {
        let h = telemetry_header(&[], 9);
        assert!(!h.iter().any(|c| c.starts_with('q')));
        assert_eq!(h.iter().filter(|c| c.starts_with('u')).count(), 9);
        assert_eq!(h.len(), telemetry_width(0, 9));
    }

    #[test]
    fn wrong_row_shape_and_bad_files_name_the_path() {
        let dir = temp_dir("shape");
        let path = dir.join("telemetry.csv");
        let six: Vec<String> = (1..=6).map(|i| format!("j{i}")).collect();
        let mut w = TelemetryWriter::create(&path, &six, 4).unwrap();
        let row = decaying_rows(0.0).remove(0); // 2 joints, 4 features
        let err = w.write_row(&row).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("telemetry.csv") && text.contains("joint positions"),
            "{text}"
        );
        w.finish().unwrap();

        let err = TelemetryWriter::create(dir.join("no/such/dir/t.csv"), &[], 4).unwrap_err();
        assert!(err.to_string().contains("no/such/dir/t.csv"), "{err}");

        let bad = dir.join("bad.csv");
        std::fs::write(&bad, "a,b,c\n1,2,3\n").unwrap();
        let err = read_telemetry_csv(&bad).unwrap_err();
        assert!(err.to_string().contains("bad.csv:1"), "{err}");

        let mut text = telemetry_header(&[], 0).join(",");
        let mut cells = vec!["0"; telemetry_width(0, 0)];
        cells[1] = "oops";
        text.push('\n');
        text.push_str(&cells.join(","));
        std::fs::write(&bad, text).unwrap();
        let err = read_telemetry_csv(&bad).unwrap_err();
        assert!(
            err.to_string().contains("bad.csv:2") && err.to_string().contains("e_v_x"),
            "{err}"
        );
    }

    /// A file whose header names the joints by index (`q0.., qd0..`) reads back the same
    /// rows as the file with named columns; a header mixing the two is refused.
    #[test]
    fn files_with_indexed_joint_columns_still_read_back() {
        let dir = temp_dir("indexed");
        let named = dir.join("named.csv");
        let rows = decaying_rows(2.0);
        let names = ["a".to_string(), "b".to_string()];
        let mut w = TelemetryWriter::create(&named, &names, 4).unwrap();
        for r in &rows {
            w.write_row(r).unwrap();
        }
        w.finish().unwrap();
        let text = std::fs::read_to_string(&named).unwrap();
        let (header, body) = text.split_once('\n').unwrap();
        let old_header = header.replace(",q_a,q_b,qd_a,qd_b,", ",q0,q1,qd0,qd1,");
        assert_ne!(old_header, header);
        assert_eq!(old_header, indexed_header(2, 4).join(","));
        let old = dir.join("indexed.csv");
        std::fs::write(&old, format!("{old_header}\n{body}")).unwrap();
        let back = read_telemetry_csv(&old).unwrap();
        assert_eq!((back.dof, back.n_features, back.joint_names), (2, 4, None));
        assert_eq!(back.rows, rows);

        let mixed = dir.join("mixed.csv");
        let mixed_header = header.replace(",q_b,", ",q1,");
        std::fs::write(&mixed, format!("{mixed_header}\n{body}")).unwrap();
        let err = read_telemetry_csv(&mixed).unwrap_err();
        assert!(err.to_string().contains("mixed.csv:1"), "{err}");
    }
}
