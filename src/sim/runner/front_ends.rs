//! The picture front ends a scenario names (`features.front_end`), as the factories the
//! rendered picture source calls on its reference image and the picture's outline there.

use crate::features::direct::{DirectError, DirectTracker, Method};
use crate::features::front_end::{FrontEnd, TrackError};
use crate::features::points::{PointTracker, PointsError};
use crate::scenario::{FeaturesConfig, FrontEndKind};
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

/// The factory of a picture front end (`None` for the dots, which have their own source).
pub(super) fn factory_of(kind: FrontEndKind, features: &FeaturesConfig) -> Option<FrontEndFactory> {
    let direct = |method: Method| -> FrontEndFactory {
        let config = features.direct.clone();
        Box::new(move |grey, region| {
            DirectTracker::new(method, grey, region, config.clone())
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
