//! Simulation beds that own time: the ideal free-flying camera ([`run_free_flying`]) and
//! the camera-in-hand arm with dynamics ([`arm::run_arm`]).

pub mod arm;
pub mod runner;
mod free_flying;

pub use free_flying::*;
