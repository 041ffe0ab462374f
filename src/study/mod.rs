//! Many runs of one scenario: parameter sweeps over grids and random draws.

pub mod sweep;
