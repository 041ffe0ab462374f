//! Simulation beds that own time: the ideal free-flying camera ([`run_free_flying`]) and
//! the camera-in-hand arm with dynamics ([`arm::run_arm`]). Both return one
//! [`RunOutcome`] and decide their endings with [`crate::outcome`].

pub mod arm;
mod configuration;
pub(crate) mod core;
mod free_flying;
mod outcome;
mod picture;
mod rendered;
mod rendered_picture;
pub mod runner;
mod source;
pub mod stepper;

pub use configuration::{adjoint, Configuration, EyeToHand};
pub use free_flying::*;
pub use outcome::{
    FrameEvent, NoObserver, OnFrame, PictureOutcome, RunObserver, RunOutcome, ScenePoint,
};
pub use picture::ProjectedPicture;
pub use rendered_picture::{FrontEndFactory, RenderedPicture};
pub use source::{teaching_path, FeatureLoss, FeatureSource, PictureSetup, View};
