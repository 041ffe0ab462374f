//! `scene.ply`: the scene a picture run reconstructed, as an ASCII PLY point cloud that
//! MeshLab and CloudCompare open: every reconstructed point in the picture's colour there,
//! then the same points' true positions in one marker colour, so the two clouds can be
//! told apart and compared.

use std::io::Write;
use std::path::Path;

use super::ReportError;

/// The colour of the true points in `scene.ply` (magenta: absent from most pictures).
pub const TRUTH_RGB: [u8; 3] = [255, 0, 255];

/// One point of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenePlyPoint {
    /// The reconstructed point, metres.
    pub reconstructed: [f64; 3],
    /// The true point, metres (same frame).
    pub truth: [f64; 3],
    /// The picture's colour at the point (sRGB).
    pub rgb: [u8; 3],
}

/// The PLY text: a header, the reconstructed vertices, then the true ones. Points with
/// a non-finite coordinate are left out.
pub fn scene_ply(points: &[ScenePlyPoint], frame: &str) -> String {
    let finite = |p: &[f64; 3]| p.iter().all(|v| v.is_finite());
    let kept: Vec<&ScenePlyPoint> = points
        .iter()
        .filter(|p| finite(&p.reconstructed) && finite(&p.truth))
        .collect();
    let mut s = String::new();
    s.push_str("ply\nformat ascii 1.0\n");
    s.push_str(&format!(
        "comment homography-servo scene, metres, {frame}: {n} reconstructed points coloured from the picture, then their {n} true positions in magenta\n",
        n = kept.len()
    ));
    s.push_str(&format!("element vertex {}\n", 2 * kept.len()));
    for axis in ["x", "y", "z"] {
        s.push_str(&format!("property double {axis}\n"));
    }
    for c in ["red", "green", "blue"] {
        s.push_str(&format!("property uchar {c}\n"));
    }
    s.push_str("end_header\n");
    let mut vertex = |xyz: &[f64; 3], rgb: &[u8; 3]| {
        s.push_str(&format!(
            "{} {} {} {} {} {}\n",
            xyz[0], xyz[1], xyz[2], rgb[0], rgb[1], rgb[2]
        ));
    };
    for p in &kept {
        vertex(&p.reconstructed, &p.rgb);
    }
    for p in &kept {
        vertex(&p.truth, &TRUTH_RGB);
    }
    s
}

/// Write [`scene_ply`] to `path`.
pub fn write_scene_ply(
    path: &Path,
    points: &[ScenePlyPoint],
    frame: &str,
) -> Result<(), ReportError> {
    let text = scene_ply(points, frame);
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| ReportError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ply_has_a_consistent_header_and_both_clouds() {
        let pts = [
            ScenePlyPoint {
                reconstructed: [0.1, -0.2, 0.5],
                truth: [0.1005, -0.2, 0.5],
                rgb: [10, 20, 30],
            },
            ScenePlyPoint {
                reconstructed: [f64::NAN, 0.0, 0.5],
                truth: [0.0, 0.0, 0.5],
                rgb: [0, 0, 0],
            },
            ScenePlyPoint {
                reconstructed: [0.0, 0.1, 0.52],
                truth: [0.0, 0.1, 0.5],
                rgb: [200, 100, 0],
            },
        ];
        let text = scene_ply(&pts, "world frame");
        let (header, body) = text.split_once("end_header\n").unwrap();
        assert!(header.starts_with("ply\nformat ascii 1.0\n"));
        assert!(header.contains("element vertex 4\n"), "{header}");
        let rows: Vec<Vec<f64>> = body
            .lines()
            .map(|l| l.split(' ').map(|c| c.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 4);
        assert!(rows.iter().all(|r| r.len() == 6));
        assert_eq!(rows[0], vec![0.1, -0.2, 0.5, 10.0, 20.0, 30.0]);
        assert_eq!(rows[3], vec![0.0, 0.1, 0.5, 255.0, 0.0, 255.0]);
    }
}
