//! `[features]`: which front end measures the target, and how many well-spread inliers an
//! image needs (picture targets).

use serde::{Deserialize, Serialize};

use crate::features::direct::DirectConfig;
use crate::features::points::PointsConfig;

/// A front end: what turns each camera image into a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrontEndKind {
    /// The dot detector (dot patterns only).
    Dots,
    /// Corners tracked by pyramidal Lucas–Kanade, G by RANSAC + LM (pictures).
    Points,
    /// Direct tracking of the picture's pixels by efficient second-order minimisation.
    Esm,
    /// Direct tracking by the inverse-compositional Gauss–Newton (Baker–Matthews).
    InverseCompositional,
}

impl FrontEndKind {
    /// The name as written in a scenario.
    pub fn name(&self) -> &'static str {
        match self {
            FrontEndKind::Dots => "dots",
            FrontEndKind::Points => "points",
            FrontEndKind::Esm => "esm",
            FrontEndKind::InverseCompositional => "inverse-compositional",
        }
    }

    /// Whether it measures a picture (rather than dots).
    pub fn is_picture(&self) -> bool {
        !matches!(self, FrontEndKind::Dots)
    }
}

/// `[features]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeaturesConfig {
    /// The front end; by default "dots" for dot patterns and "points" for pictures.
    pub front_end: Option<FrontEndKind>,
    /// Fewest inliers an image of a picture may have (at least 4). Default 12.
    pub min_points: usize,
    /// Least fraction of the image the inliers' convex hull must span, in [0, 1).
    /// Default 0.05 (15 360 px² of a 640×480 image).
    pub min_area_fraction: f64,
    /// RANSAC inlier threshold on the transfer error when the pipeline estimates G from
    /// correspondences (the projected source; through a lens), pixels. Default 1.0.
    pub ransac_threshold_px: f64,
    /// Points per side of the plane grid the projected picture source reports
    /// (`--projected`), [across, down]. Default [16, 12].
    pub grid: [usize; 2],
    /// `[features.direct]`: the settings of "esm" and "inverse-compositional"
    /// ([`DirectConfig`]; its defaults need no tuning).
    pub direct: DirectConfig,
    /// `[features.points]`: the settings of "points" ([`PointsConfig`]); its `min_points`
    /// and `min_area_fraction` are taken from this section's, so that every front end
    /// needs the same.
    pub points: PointsConfig,
}

impl Default for FeaturesConfig {
    fn default() -> Self {
        Self {
            front_end: None,
            min_points: 12,
            min_area_fraction: 0.05,
            ransac_threshold_px: 1.0,
            grid: [16, 12],
            direct: DirectConfig::default(),
            points: PointsConfig::default(),
        }
    }
}

impl FeaturesConfig {
    /// The point tracker's settings, with this section's minimum count and area.
    pub fn points_config(&self) -> PointsConfig {
        PointsConfig {
            min_points: self.min_points,
            min_area_fraction: self.min_area_fraction,
            ..self.points.clone()
        }
    }

    /// The front end used on a target that is (`picture`) or is not a picture: the
    /// configured one, or the pattern's default. A front end that cannot run on the
    /// pattern is an error naming both.
    pub fn front_end_for(&self, picture: bool) -> Result<FrontEndKind, String> {
        let default = if picture {
            FrontEndKind::Points
        } else {
            FrontEndKind::Dots
        };
        let chosen = self.front_end.unwrap_or(default);
        match (chosen.is_picture(), picture) {
            (true, false) => Err(format!(
                "the {} front end tracks a picture; this target is a dot pattern (use \"dots\", or target.pattern = \"picture\")",
                chosen.name()
            )),
            (false, true) => Err(
                "the dots front end finds dots; a picture target needs \"points\", \"esm\" or \"inverse-compositional\"".into(),
            ),
            _ => Ok(chosen),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_pattern_and_mismatches_are_refused() {
        let f = FeaturesConfig::default();
        assert_eq!(f.front_end_for(false), Ok(FrontEndKind::Dots));
        assert_eq!(f.front_end_for(true), Ok(FrontEndKind::Points));
        let esm = FeaturesConfig {
            front_end: Some(FrontEndKind::Esm),
            ..f.clone()
        };
        assert_eq!(esm.front_end_for(true), Ok(FrontEndKind::Esm));
        assert!(esm
            .front_end_for(false)
            .unwrap_err()
            .contains("esm front end"));
        let dots = FeaturesConfig {
            front_end: Some(FrontEndKind::Dots),
            ..f
        };
        assert!(dots.front_end_for(true).unwrap_err().contains("picture"));
    }

    #[test]
    fn names_round_trip_through_toml() {
        for kind in [
            FrontEndKind::Dots,
            FrontEndKind::Points,
            FrontEndKind::Esm,
            FrontEndKind::InverseCompositional,
        ] {
            let text = format!("front_end = \"{}\"", kind.name());
            let f: FeaturesConfig = toml::from_str(&text).unwrap();
            assert_eq!(f.front_end, Some(kind));
        }
        assert!(toml::from_str::<FeaturesConfig>("front_ends = \"dots\"").is_err());
    }
}
