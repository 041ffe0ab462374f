//! Simulation beds that own time: the ideal free-flying camera ([`run_free_flying`]) and
//! the camera-in-hand arm with dynamics ([`arm::run_arm`]). Both return one
//! [`RunOutcome`] and decide their endings with [`crate::outcome`].

pub mod arm;
mod core;
mod free_flying;
mod outcome;
mod rendered;
pub mod runner;
mod source;

pub use arm::{ArmStepper, Command, StepError};
pub use free_flying::*;
pub use outcome::{FrameEvent, NoObserver, OnFrame, RunObserver, RunOutcome};
pub use source::{FeatureLoss, FeatureSource, View};
