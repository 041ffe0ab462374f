//! A scenario's servo fed from outside: the run's own set-up (the arm placed, the reference
//! and desired images drawn and measured, the front end carried to the start), then the
//! front end and the pipeline handed to a [`Servo`] that takes camera images instead of
//! the simulator's views. `replay`, Python's `Servo` and a user's own loop build it here.

use std::path::Path;

use crate::scenario::{Scenario, SimMode};
use crate::servo::{Servo, ServoParts};
use crate::sim::arm::ArmLoop;
use crate::sim::{FeatureSource, SimError};

use super::build::arm_loop_config_of;
use super::session::{name_the_untrackable, SceneSource};
use super::{check_options, FeatureMode, Plan, RunError, RunOptions};

/// The servo of scenario `s` (paths relative to `base_dir`): the preflight of `check` and
/// `run`, then the set-up of a run up to its first frame, so that the first image handed
/// to [`Servo::update`] is measured as the run measures its frame 0. Arm scenarios only
/// (the reference and desired cameras come from the arm's set-up).
pub fn servo_of_scenario(s: &Scenario, base_dir: &Path) -> Result<Servo, RunError> {
    check_options(s, &RunOptions::default())?;
    if s.sim.mode != SimMode::Arm {
        return Err(RunError::Options(
            "a servo built from a scenario needs sim.mode = \"arm\" (its reference and desired \
             cameras come from the arm's set-up)"
                .into(),
        ));
    }
    let mut plan = Plan::new(s, base_dir)?;
    let mut arm = plan.take_arm()?;
    let cfg = arm_loop_config_of(s, plan.target(), &arm)?;
    let scene_target = cfg.configuration.scene_target(plan.target());
    let scene = (&cfg.points_world[..], cfg.picture.as_ref());
    let mut source = SceneSource::of(s, FeatureMode::Rendered, &scene_target, scene)?;
    let blame = |e: SimError| {
        let e = name_the_untrackable(e, s, FeatureMode::Rendered, &scene_target);
        super::first_frame::blame_set_up(s, base_dir, FeatureMode::Rendered, e)
    };
    let (prepared, _truth, timing) =
        ArmLoop::prepare(&mut arm, &mut source, &cfg, None).map_err(&blame)?;
    let (pipeline, _desired) = prepared.map_err(&blame)?;
    source.keep_images(false);
    let front_end = source
        .take_front_end(pipeline.reference_pixels())
        .ok_or_else(|| {
            RunError::Options(
                "a projected scene has no camera images: a servo fed with images needs the \
                 rendered camera"
                    .into(),
            )
        })?;
    Servo::new(ServoParts {
        front_end,
        pipeline,
        believed: cfg.servo.intrinsics,
        lens: cfg.camera.believed_distortion,
        frame_dt: timing.frame_dt,
    })
    .map_err(|e| RunError::Options(e.to_string()))
}
