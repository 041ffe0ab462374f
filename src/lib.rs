//! homography-servo: homography-based (2.5D) visual servoing of a camera-in-hand arm with
//! concurrent-learning identification of the unknown depth z₁* and scene reconstruction
//! (Parikh, Kamalapurkar, Chen, Dixon), simulated end to end.
//!
//! The loop, one module per stage: physics state ([`robot`]) → render ([`render`]) →
//! features ([`features`]) → homography ([`homography`]) → controller ([`control`]) →
//! joint mapping ([`robot`]) → physics. [`sim`] wires the stages and owns time.

// `!(x > y)` is the crate's NaN-safe range check (it is true for NaN); keep it readable.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// nalgebra as used by `k` (0.30): the one linear-algebra type family of the crate.
pub use k::nalgebra as na;

pub mod camera;
pub mod control;
pub mod error_text;
pub mod features;
pub mod geometry;
pub mod homography;
pub mod mesh;
pub mod occlusion;
pub mod outcome;
pub mod parallel;
pub mod pattern;
pub mod render;
pub mod report;
pub mod robot;
pub mod scenario;
pub mod sensor;
pub mod servo;
pub mod sim;
pub mod study;

/// The README's Rust blocks (its library example) as doctests: `cargo test --doc` compiles
/// and runs them. The README's other blocks are labelled (`sh`, `text`, `toml`, `console`)
/// so that they are not taken for Rust.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
