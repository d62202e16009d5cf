//! Rolling resistance (Ai et al. 2011 type C; physics.md §6.2). Interface fixed; physics pending.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Elastic–plastic spring–dashpot rolling resistance parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RollingParams {
    /// Rolling friction coefficient μr (dimensionless): |M| ≤ μr R* Fn.
    pub mu_r: f64,
    /// Rolling stiffness factor: k_r = stiffness_factor · k_s · R*² (physics.md §6.2).
    pub stiffness_factor: f64,
    /// Viscous rolling damping ratio (0 = none).
    pub damping_ratio: f64,
    /// Also resist twisting about the normal.
    pub twisting: bool,
}

/// Rolling history carried by the contact (world frame).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RollingState {
    /// Elastic rolling moment on B, N·m.
    pub moment: DVec3,
    /// Elastic twisting moment on B about the normal, N·m.
    pub twist: f64,
}

/// Inputs for one step of the rolling law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingKinematics {
    pub normal: DVec3,
    pub prev_normal: DVec3,
    /// ω_B − ω_A, rad/s.
    pub rel_spin: DVec3,
    /// Effective rolling radius R* = R_A R_B / (R_A + R_B), m (wall: R_A).
    pub r_eff: f64,
    /// Normal force, N (≥ 0).
    pub normal_force: f64,
    /// Tangential contact stiffness, N/m.
    pub ks: f64,
    /// Effective rotational inertia for the dashpot, kg·m².
    pub inertia_eff: f64,
    pub dt: f64,
}

/// Advance the rolling moment; returns the moment on B (the engine applies the opposite on A).
pub fn rolling_update(state: &mut RollingState, p: &RollingParams, k: &RollingKinematics) -> DVec3 {
    let _ = (state, p, k);
    DVec3::ZERO
}
