//! Specimen generation (pending).
