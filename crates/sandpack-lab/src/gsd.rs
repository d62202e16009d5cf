//! Grain-size distributions (pending).
