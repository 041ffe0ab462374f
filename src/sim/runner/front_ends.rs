//! The picture front ends a scenario names (`features.front_end`), as the factories the
//! rendered picture source calls on its reference image and the picture's outline there:
//! [`crate::servo::picture_front_end`], the same construction a servo built without a
//! scenario uses.
//!
//! The direct trackers warp through the lens the controller believes in: the believed
//! intrinsics (`[calibration]` over `[camera]`) and `calibration.distortion`, falling back
//! to `camera.distortion` — the lens the pipeline undistorts their correspondences with.

use super::build::{believed_intrinsics_of, camera_model_of};
use crate::scenario::{FrontEndKind, Scenario};
use crate::sim::FrontEndFactory;

/// The factory of a picture front end of scenario `s` (`None` for the dots, which have
/// their own source).
pub(super) fn factory_of(kind: FrontEndKind, s: &Scenario) -> Option<FrontEndFactory> {
    if !kind.is_picture() {
        return None;
    }
    let features = s.features.clone();
    let lens = (
        believed_intrinsics_of(s),
        camera_model_of(s).believed_distortion,
    );
    Some(Box::new(move |grey, region| {
        crate::servo::picture_front_end(kind, &features, lens, grey, region)
    }))
}
