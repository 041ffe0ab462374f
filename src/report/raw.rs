//! A run's raw camera frames (`raw/`): every image its front end read, as PNG without
//! overlays, and the realised camera motion at each (`raw/motion.csv`), so that any run
//! can be replayed through the servo; and the readers of the CSV files `replay` is timed
//! and fed by (a run's `raw/motion.csv`, its `telemetry.csv`, or a user's own).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{partial_path, save_rgba_png_atomic, ReportError};

/// The columns of the realised twist: at the frame instant, in the camera frame F.
pub const REALISED_COLUMNS: [&str; 6] = [
    "vreal_x", "vreal_y", "vreal_z", "wreal_x", "wreal_y", "wreal_z",
];

/// The columns of the realised twist's integral since the previous frame.
pub const INTEGRAL_COLUMNS: [&str; 6] =
    ["vint_x", "vint_y", "vint_z", "wint_x", "wint_y", "wint_z"];

/// The name of the raw frame of camera frame `index`.
pub fn raw_frame_name(index: usize) -> String {
    format!("frame_{index:05}.png")
}

/// Streams a run's raw frames into a folder: one PNG per camera frame, and `motion.csv`
/// (flushed every row, renamed into place by [`RawFrameWriter::finish`]; a run that ends
/// otherwise leaves no partial file).
pub struct RawFrameWriter {
    folder: PathBuf,
    motion: BufWriter<File>,
    path: PathBuf,
    partial: PathBuf,
    files: Vec<PathBuf>,
    finished: bool,
}

impl RawFrameWriter {
    /// Start writing into the folder of `motion_csv` (created by the caller), the motion
    /// file's header first.
    pub fn create(motion_csv: &Path) -> Result<Self, ReportError> {
        let path = motion_csv.to_path_buf();
        let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let partial = partial_path(&path);
        let file = File::create(&partial).map_err(|e| ReportError::io(&path, e))?;
        let mut w = Self {
            folder,
            motion: BufWriter::new(file),
            path,
            partial,
            files: Vec::new(),
            finished: false,
        };
        let header: Vec<&str> = std::iter::once("t")
            .chain(REALISED_COLUMNS)
            .chain(INTEGRAL_COLUMNS)
            .collect();
        writeln!(w.motion, "{}", header.join(","))
            .and_then(|_| w.motion.flush())
            .map_err(|e| ReportError::io(&w.path, e))?;
        Ok(w)
    }

    /// Write camera frame `index`, taken at `t`, with the realised twist then and its
    /// integral since the previous frame (m/s, rad/s; m, rad).
    pub fn write(
        &mut self,
        index: usize,
        t: f64,
        image: &image::RgbaImage,
        (twist, integral): ([f64; 6], [f64; 6]),
    ) -> Result<(), ReportError> {
        let png = self.folder.join(raw_frame_name(index));
        save_rgba_png_atomic(image, &png)?;
        self.files.push(png);
        let cells: Vec<String> = std::iter::once(t)
            .chain(twist)
            .chain(integral)
            .map(|v| format!("{v}"))
            .collect();
        writeln!(self.motion, "{}", cells.join(","))
            .and_then(|_| self.motion.flush())
            .map_err(|e| ReportError::io(&self.path, e))
    }

    /// The motion file renamed into place; every file written (the frames, then the
    /// motion file).
    pub fn finish(mut self) -> Result<Vec<PathBuf>, ReportError> {
        self.motion
            .flush()
            .map_err(|e| ReportError::io(&self.path, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| ReportError::io(&self.path, e))?;
        self.finished = true;
        let mut files = std::mem::take(&mut self.files);
        files.push(self.path.clone());
        Ok(files)
    }
}

impl Drop for RawFrameWriter {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// One row of a twists file: the time, the realised twist and, when the file has the
/// integral's columns, the integral since the previous row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealisedRow {
    /// Time, seconds.
    pub t: f64,
    /// (v, ω) realised at `t`, in F.
    pub twist: [f64; 6],
    /// ∫ (v, ω) since the previous row, when given.
    pub integral: Option<[f64; 6]>,
}

/// The `t` column of a CSV file with a header (a run's `telemetry.csv` or
/// `raw/motion.csv`, or a file of its own): every value finite.
pub fn read_times(path: &Path) -> Result<Vec<f64>, ReportError> {
    let table = Table::read(path)?;
    let t = table.column("t")?;
    (0..table.rows.len()).map(|r| table.number(r, t)).collect()
}

/// The ground-truth columns a replay takes from a truth file (a run's `telemetry.csv`):
/// the pose error against the desired pose, z₁*, the image error, and the camera's
/// position in F*.
pub const TRUTH_COLUMNS: [&str; 7] = [
    "translation_error_mm",
    "rotation_error_deg",
    "depth_true",
    "image_error_px",
    "cam_ref_x",
    "cam_ref_y",
    "cam_ref_z",
];

/// One frame's ground truth, as [`TRUTH_COLUMNS`] name it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// The frame's time, seconds.
    pub t: f64,
    /// The values of [`TRUTH_COLUMNS`], in that order.
    pub values: [f64; 7],
}

/// The ground truth of a CSV file with a header holding `t` and [`TRUTH_COLUMNS`] (a
/// run's `telemetry.csv`), one row per frame; every value must be finite.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>, ReportError> {
    let table = Table::read(path)?;
    let t = table.column("t")?;
    let columns: Vec<usize> = TRUTH_COLUMNS
        .iter()
        .map(|c| table.column(c))
        .collect::<Result<_, _>>()?;
    (0..table.rows.len())
        .map(|r| {
            let mut values = [0.0; 7];
            for (v, &c) in values.iter_mut().zip(&columns) {
                *v = table.number(r, c)?;
            }
            Ok(TruthRow {
                t: table.number(r, t)?,
                values,
            })
        })
        .collect()
}

/// The realised twists of a CSV file with a header holding `t` and
/// [`REALISED_COLUMNS`] (and optionally [`INTEGRAL_COLUMNS`]): a run's `telemetry.csv`
/// or `raw/motion.csv`. Every value must be finite.
pub fn read_twists(path: &Path) -> Result<Vec<RealisedRow>, ReportError> {
    let table = Table::read(path)?;
    let t = table.column("t")?;
    let twist: Vec<usize> = REALISED_COLUMNS
        .iter()
        .map(|c| table.column(c))
        .collect::<Result<_, _>>()?;
    let integral: Option<Vec<usize>> = INTEGRAL_COLUMNS
        .iter()
        .map(|c| table.column(c).ok())
        .collect();
    (0..table.rows.len())
        .map(|r| {
            let six = |cols: &[usize]| -> Result<[f64; 6], ReportError> {
                let mut out = [0.0; 6];
                for (o, &c) in out.iter_mut().zip(cols) {
                    *o = table.number(r, c)?;
                }
                Ok(out)
            };
            Ok(RealisedRow {
                t: table.number(r, t)?,
                twist: six(&twist)?,
                integral: integral.as_deref().map(six).transpose()?,
            })
        })
        .collect()
}

/// A CSV file's header and rows, as text.
struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Result<Self, ReportError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_path(path)
            .map_err(|e| ReportError::parse(path, 1, e.to_string()))?;
        let header = reader
            .headers()
            .map_err(|e| ReportError::parse(path, 1, e.to_string()))?
            .iter()
            .map(|h| h.trim().to_string())
            .collect();
        let rows = reader
            .records()
            .enumerate()
            .map(|(i, r)| {
                r.map(|r| r.iter().map(|c| c.trim().to_string()).collect())
                    .map_err(|e| ReportError::parse(path, i + 2, e.to_string()))
            })
            .collect::<Result<Vec<Vec<String>>, _>>()?;
        if rows.is_empty() {
            return Err(ReportError::parse(path, 2, "the file has no rows"));
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    fn column(&self, name: &str) -> Result<usize, ReportError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| {
            ReportError::parse(
                &self.path,
                1,
                format!(
                    "no column `{name}` in the header ({})",
                    self.header.join(",")
                ),
            )
        })
    }

    /// Row `r`'s cell in column `c` as a finite number.
    fn number(&self, r: usize, c: usize) -> Result<f64, ReportError> {
        let cell = self.rows[r].get(c).map_or("", |s| s.as_str());
        match cell.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(ReportError::parse(
                &self.path,
                r + 2,
                format!(
                    "column `{}`: `{cell}` is not a finite number",
                    self.header[c]
                ),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::temp_dir;

    #[test]
    fn raw_frames_and_motion_round_trip_exactly() {
        let dir = temp_dir("raw");
        let path = dir.join("motion.csv");
        let mut w = RawFrameWriter::create(&path).unwrap();
        let img = image::RgbaImage::from_pixel(3, 2, image::Rgba([1, 2, 3, 255]));
        let twist = [0.1, -0.2, 1.0 / 3.0, 1e-17, -5.0, 0.0];
        let integral = [std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0, -1e-300];
        w.write(0, 0.0, &img, (twist, integral)).unwrap();
        w.write(1, 1.0 / 30.0, &img, (twist, integral)).unwrap();
        assert!(!path.exists(), "motion.csv is partial until finished");
        let files = w.finish().unwrap();
        assert_eq!(files.len(), 3);
        assert_eq!(image::open(&files[1]).unwrap().to_rgba8(), img);
        let rows = read_twists(&path).unwrap();
        assert_eq!(rows[1].t, 1.0 / 30.0);
        assert_eq!(rows[1].twist, twist);
        assert_eq!(rows[1].integral, Some(integral));
        assert_eq!(read_times(&path).unwrap(), vec![0.0, 1.0 / 30.0]);
    }

    #[test]
    fn a_twists_file_without_a_column_or_with_a_nan_is_refused_by_name() {
        let dir = temp_dir("raw-bad");
        let path = dir.join("twists.csv");
        std::fs::write(&path, "t,vreal_x\n0,1\n").unwrap();
        let e = read_twists(&path).unwrap_err().to_string();
        assert!(
            e.contains("no column `vreal_y`") && e.contains("twists.csv"),
            "{e}"
        );
        let cols = std::iter::once("t")
            .chain(REALISED_COLUMNS)
            .collect::<Vec<_>>()
            .join(",");
        std::fs::write(&path, format!("{cols}\n0,1,2,3,4,5,NaN\n")).unwrap();
        let e = read_twists(&path).unwrap_err().to_string();
        assert!(
            e.contains(":2:") && e.contains("wreal_z") && e.contains("NaN"),
            "{e}"
        );
        std::fs::write(&path, "t\n").unwrap();
        let e = read_times(&path).unwrap_err().to_string();
        assert!(e.contains("no rows"), "{e}");
        let rows = read_twists(&{
            std::fs::write(&path, format!("{cols}\n0.5,1,2,3,4,5,6\n")).unwrap();
            path.clone()
        })
        .unwrap();
        assert_eq!(rows[0].integral, None);
    }
}
