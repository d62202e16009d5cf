//! sandpack-lab: laboratory procedures on top of the engine.

pub mod gsd;
pub mod specimen;
