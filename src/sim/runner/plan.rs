//! A scenario's set-up, planned once ([`Plan`]): the scenario validated, its target built
//! with the picture decoded once, the arm loaded once and placed at its initial joints by
//! one inverse-kinematics solve, and the checks `check` and `run` both make before anything
//! is drawn. `check`, `run`, `render`, [`Session`](super::Session) and
//! [`servo_of_scenario`](super::servo_of_scenario) each start from one plan, so no fact of
//! the set-up is computed twice in one of them.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::na::Isometry3;
use crate::pattern::Target;
use crate::robot::Arm;
use crate::scenario::{Scenario, SimMode};

use super::build::{configuration_of, desired_of, initial_camera_pose, reference_pose};
use super::build::{intrinsics_of, load_arm, start_camera};
use super::{picture_view_note, reach, RunError};

/// A scenario ready to run: see the module documentation.
pub struct Plan {
    scenario: Scenario,
    base_dir: PathBuf,
    /// The target in the world as the scenario places it (its picture shared, not copied).
    target: Target,
    /// The arm at its initial joints (`None` on the free-flying bed).
    arm: Option<Arm>,
    /// The initial joints (arm bed).
    q0: Vec<f64>,
    /// The arm's tool frame (or the free-flying camera) at t = 0.
    tool0: Isometry3<f64>,
    /// What the checks found, in words (`check` prints them).
    notes: Vec<String>,
    /// When the planning began (a run's wall time counts from it).
    started: Instant,
}

impl Plan {
    /// The plan of `s` (paths relative to `base_dir`) after the checks `check` and `run`
    /// both make: the scenario's validation, the target, the robot, reachability of the
    /// initial and desired poses (the notes give the chosen joints and their margins), the
    /// arm's links in the camera's view, and the target in view of every camera.
    pub fn new(s: &Scenario, base_dir: &Path) -> Result<Self, RunError> {
        let started = Instant::now();
        let target = s.validated_target(base_dir)?;
        let mut plan = Self::unchecked(s, base_dir, target)?;
        plan.notes = plan.preflight()?;
        plan.started = started;
        Ok(plan)
    }

    /// The plan of a scenario known to pass [`Plan::new`]'s checks but for a camera
    /// imperfection removed (the blame of a failing set-up tries such scenarios): built
    /// without checking again.
    pub(super) fn without_checks(s: &Scenario, base_dir: &Path) -> Result<Self, RunError> {
        Self::unchecked(s, base_dir, s.target.to_target(base_dir))
    }

    /// The target checked, the arm loaded and placed at its initial joints.
    fn unchecked(s: &Scenario, base_dir: &Path, target: Target) -> Result<Self, RunError> {
        target.validate().map_err(RunError::Target)?;
        let mut arm = match s.sim.mode {
            SimMode::Arm => Some(load_arm(s, base_dir)?),
            SimMode::FreeFlying => None,
        };
        let tool0 = initial_camera_pose(s, arm.as_mut())?;
        let q0 = arm.as_ref().map_or_else(Vec::new, |a| a.joint_state().0);
        Ok(Self {
            scenario: s.clone(),
            base_dir: base_dir.to_path_buf(),
            target,
            arm,
            q0,
            tool0,
            notes: Vec::new(),
            started: Instant::now(),
        })
    }

    /// The checks of the initial and desired poses on the arm, and of the target in view
    /// of the reference, initial and desired cameras; the arm is left at its initial
    /// joints.
    fn preflight(&mut self) -> Result<Vec<String>, RunError> {
        let s = &self.scenario;
        let mut notes = Vec::new();
        let intr = intrinsics_of(s);
        let conf = configuration_of(s, &self.tool0);
        let desired = desired_of(s)?;
        if let Some(arm) = self.arm.as_mut() {
            notes.push(format!("robot: {} joints from {}", arm.dof(), arm.source()));
            let (reach, sampled) = reach::reach_notes(s, arm, &self.q0, &desired)?;
            notes.extend(reach);
            notes.extend(reach::occlusion_notes(
                arm,
                ((&intr, &s.camera.distortion), &conf),
                &self.target,
                (&self.q0, &self.tool0),
                &sampled,
                &desired,
            )?);
        }
        let start = start_camera(&conf, &self.tool0);
        let reference = reference_pose(s, &start);
        let dur = s.sim.duration_s;
        // The cameras of the loop's scene (eye-in-hand the world itself; eye-to-hand the
        // target held at its start pose and the camera that sees it as the fixed one does).
        let scene = conf.scene_target(&self.target);
        let cameras = [
            ("reference", reference),
            ("initial", start),
            ("desired (t = 0)", conf.desired_view_at(&desired, 0.0)),
            ("desired (end)", conf.desired_view_at(&desired, dur)),
        ];
        for (which, pose) in cameras {
            scene
                .check_in_view(&intr, &pose)
                .map_err(|reason| RunError::NotInView { which, reason })?;
        }
        if self.target.picture().is_some() {
            notes.push(picture_view_note(s, &scene, &cameras)?);
        } else {
            notes.push(format!(
                "target in view of the reference, initial and desired cameras ({} features)",
                self.target.dot_centers_world().len()
            ));
        }
        Ok(notes)
    }

    /// The scenario planned.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The directory the scenario's paths are relative to.
    pub fn base_dir(&self) -> &Path {
        &self.base_dir
    }

    /// The target in the world, as the scenario places it.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// What the checks found, in words.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// When the planning began.
    pub fn started(&self) -> Instant {
        self.started
    }

    /// The arm's tool frame (the free-flying camera) at t = 0.
    pub fn tool0(&self) -> Isometry3<f64> {
        self.tool0
    }

    /// The scenario, the target and the arm put back at its initial joints (`None` on the
    /// free-flying bed), lent together for a run (after an earlier run on the same plan,
    /// say).
    pub(super) fn at_start(&mut self) -> Result<(&Scenario, &Target, Option<&mut Arm>), RunError> {
        if let Some(arm) = self.arm.as_mut() {
            arm.set_configuration(&self.q0)
                .map_err(|source| RunError::Unreachable {
                    what: "[initial] joints".into(),
                    source,
                })?;
        }
        Ok((&self.scenario, &self.target, self.arm.as_mut()))
    }

    /// The arm at its initial joints, taken out of the plan (for a loop that owns it).
    pub(super) fn take_arm(&mut self) -> Result<Arm, RunError> {
        self.at_start()?;
        self.arm.take().ok_or_else(no_arm)
    }
}

/// The error of an arm scenario without an arm (validation refuses it first).
pub(super) fn no_arm() -> RunError {
    RunError::Incomplete {
        section: "[robot]",
        why: "sim.mode = \"arm\" needs a [robot] section",
    }
}
