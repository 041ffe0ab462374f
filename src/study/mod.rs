//! Studies of many runs: [`compare()`] runs one scenario under several control laws side
//! by side; [`sweep`] runs grids and random draws of a scenario on all cores, in shards.

pub mod compare;
pub mod sweep;

pub use compare::{compare, parse_laws, CompareError, CompareOptions, Comparison, LawOutcome};
