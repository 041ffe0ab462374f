//! Simulation beds that own time: the ideal free-flying camera ([`run_free_flying`]) and
//! the camera-in-hand arm with dynamics ([`arm::run_arm`]).

pub mod arm;
mod free_flying;
mod rendered;
pub mod runner;
mod source;

pub use free_flying::*;
