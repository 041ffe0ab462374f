//! Studies of many runs: [`compare()`] runs one scenario under several control laws side
//! by side.

pub mod compare;

pub use compare::{compare, parse_laws, CompareError, CompareOptions, Comparison, LawOutcome};
