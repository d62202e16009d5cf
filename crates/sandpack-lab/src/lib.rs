//! sandpack-lab: laboratory procedures on top of the engine — specimen generation, servo
//! platens, the flexible membrane, oedometer / triaxial / true-triaxial procedures, their
//! histories, and the experiment in SI (`experiment`: the specifications with their defaults).
//! It knows nothing of files, not even the experiment file's format (that is
//! `sandpack-config`): it takes parameter structs and the engine `World`, and hands out plain
//! data through a sink.

// Range checks are written `!(x > 0.0)` on purpose: the negation also rejects NaN,
// which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod calm;
pub mod experiment;
pub mod gsd;
pub mod history;
pub mod membrane;
pub mod procedure;
pub mod servo;
pub mod specimen;
