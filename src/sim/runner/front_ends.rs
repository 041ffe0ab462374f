//! The picture front ends a scenario names (`features.front_end`), as the factories the
//! rendered picture source calls on its reference image and the picture's outline there.
//!
//! The direct trackers warp through the lens the controller believes in: the believed
//! intrinsics (`[calibration]` over `[camera]`) and `calibration.distortion`, falling back
//! to `camera.distortion` — the lens the pipeline undistorts their correspondences with.

use super::build::{believed_intrinsics_of, camera_model_of};
use crate::features::direct::{DirectError, DirectTracker, Method};
use crate::features::front_end::{FrontEnd, TrackError};
use crate::features::points::{PointTracker, PointsError};
use crate::scenario::{FrontEndKind, Scenario};
use crate::sim::FrontEndFactory;

/// A direct tracker's construction error as the front end's [`TrackError`].
fn direct_error(e: DirectError) -> TrackError {
    match e {
        DirectError::Reference(t) => t,
        other => TrackError::Reference {
            reason: other.to_string(),
        },
    }
}

/// The point tracker's construction error as the front end's [`TrackError`].
fn points_error(e: PointsError) -> TrackError {
    match e {
        PointsError::Track(t) => t,
        other => TrackError::Reference {
            reason: other.to_string(),
        },
    }
}

/// The factory of a picture front end of scenario `s` (`None` for the dots, which have
/// their own source).
pub(super) fn factory_of(kind: FrontEndKind, s: &Scenario) -> Option<FrontEndFactory> {
    let features = &s.features;
    let intrinsics = believed_intrinsics_of(s);
    let distortion = camera_model_of(s).believed_distortion;
    let direct = |method: Method| -> FrontEndFactory {
        let config = features.direct.clone();
        Box::new(move |grey, region| {
            DirectTracker::through_lens(
                method,
                grey,
                region,
                config.clone(),
                intrinsics,
                distortion,
            )
            .map(|t| Box::new(t) as Box<dyn FrontEnd>)
            .map_err(direct_error)
        })
    };
    match kind {
        FrontEndKind::Dots => None,
        FrontEndKind::Esm => Some(direct(Method::Esm)),
        FrontEndKind::InverseCompositional => Some(direct(Method::InverseCompositional)),
        FrontEndKind::Points => {
            let config = features.points_config();
            Some(Box::new(move |grey, region| {
                PointTracker::new(grey, region, config.clone())
                    .map(|t| Box::new(t) as Box<dyn FrontEnd>)
                    .map_err(points_error)
            }))
        }
    }
}
