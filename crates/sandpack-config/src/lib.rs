//! sandpack-config: the experiment file, from TOML text to the laboratory's SI structs.
//!
//! Quantities are strings with units (`confining = "50 psi"`, `height = "0.45 in"`,
//! `rate = "0.1 m/s"` or a strain rate `"0.5 /s"`); ratios may be bare numbers or
//! percentages (`axial_strain = "10 %"`). Choices are named (`procedure = "triaxial"`,
//! `contact = "hertz-mindlin"`, `lateral = "membrane"`). Unknown keys are refused, and every
//! value is range-checked with an error that names the key, the value and the allowed range.
//! The keys are listed in `docs/experiment-files.md`.
//!
//! | module | what |
//! |---|---|
//! | [`schema`] | the file as written: one serde struct per table, [`Value`], TOML errors in the file's words |
//! | [`keys`] | the range table of every checked key and [`quantity`], where a written value becomes SI |
//! | [`resolve`] | the file checked and converted into [`Experiment`] (sandpack-lab's SI structs, which hold every default) |
//! | [`summary`] | the summary printed before a run, with the engine's own pair constants |
//!
//! The laboratory (`sandpack-lab`) never reads a file format: it takes the [`Experiment`]
//! this crate makes.

// Range checks are written `!(x > 0.0)` on purpose: the negation also rejects NaN,
// which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod keys;
pub mod resolve;
pub mod schema;
pub mod summary;

pub use keys::{Key, quantity};
pub use resolve::check_stiffness_for;
pub use sandpack_lab::experiment::Experiment;
pub use schema::{ExperimentFile, Value};
pub use summary::summary;

/// What can go wrong reading an experiment file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExperimentError {
    /// TOML syntax, an unknown key, a missing field or a wrong choice name (the message from
    /// the TOML reader names the key and, for choices, the allowed values).
    #[error("experiment file: {0}")]
    Syntax(String),
    #[error("{key} = {value}: {reason}; allowed: {allowed}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
        allowed: String,
    },
}

pub(crate) fn invalid(
    key: &str,
    value: impl std::fmt::Display,
    reason: &str,
    allowed: impl Into<String>,
) -> ExperimentError {
    ExperimentError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
        allowed: allowed.into(),
    }
}

/// Read and resolve an experiment file's text in one go.
pub fn from_toml(text: &str) -> Result<Experiment, ExperimentError> {
    ExperimentFile::from_toml(text)?.resolve()
}
