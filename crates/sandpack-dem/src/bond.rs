//! Parallel bond (Potyondy & Cundall 2004; physics.md §5). Interface fixed; physics pending.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Parallel-bond properties (PFC `pb_kn`, `pb_ks` per area, `pb_radius` multiplier λ,
/// `pb_nstrength`, `pb_sstrength`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondParams {
    /// Normal stiffness per area, Pa/m.
    pub kn: f64,
    /// Shear stiffness per area, Pa/m.
    pub ks: f64,
    /// Bond radius = λ · min(R_A, R_B).
    pub radius_multiplier: f64,
    /// Tensile strength σ_c, Pa.
    pub tensile_strength: f64,
    /// Shear strength τ_c, Pa.
    pub shear_strength: f64,
}

/// The state a bond carries with its contact (incremental force and moment, world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondState {
    pub params: BondParams,
    /// Bond radius R̄, m.
    pub radius: f64,
    /// Normal force, N, tension positive.
    pub normal_force: f64,
    /// Shear force on B, world frame, N.
    pub shear_force: DVec3,
    /// Twisting moment about the normal, N·m.
    pub twist_moment: f64,
    /// Bending moment on B, world frame, N·m.
    pub bending_moment: DVec3,
}

/// Relative motion of the bonded pair for one step (B relative to A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondKinematics {
    /// Current unit normal A→B.
    pub normal: DVec3,
    /// Unit normal of the previous step (for rotating the stored vectors).
    pub prev_normal: DVec3,
    /// Velocity of B relative to A at the contact point, m/s.
    pub rel_vel: DVec3,
    /// ω_B − ω_A, rad/s.
    pub rel_spin: DVec3,
    /// ½(ω_A + ω_B), rad/s (rigid rotation of the pair).
    pub mean_spin: DVec3,
    pub dt: f64,
}

/// What a bond does in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BondOutcome {
    /// Force and moment the bond exerts on B (the engine applies the opposite on A).
    Intact { force_on_b: DVec3, moment_on_b: DVec3 },
    /// The bond broke this step; it exerts nothing from now on.
    Broken {
        mode: sandpack_pack::CrackMode,
        normal_stress: f64,
        shear_stress: f64,
    },
}

/// A new bond between spheres of radii `r_a`, `r_b`, created with zero force and moment.
pub fn bond_new(params: BondParams, r_a: f64, r_b: f64) -> BondState {
    BondState {
        params,
        radius: params.radius_multiplier * r_a.min(r_b),
        normal_force: 0.0,
        shear_force: DVec3::ZERO,
        twist_moment: 0.0,
        bending_moment: DVec3::ZERO,
    }
}

/// Advance the bond by one step.
pub fn bond_update(state: &mut BondState, k: &BondKinematics) -> BondOutcome {
    let _ = (state, k);
    BondOutcome::Intact {
        force_on_b: DVec3::ZERO,
        moment_on_b: DVec3::ZERO,
    }
}
