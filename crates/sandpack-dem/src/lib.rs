//! sandpack-dem: the discrete-element engine.

pub mod bond;
pub mod rolling;
pub mod spin_curb;
