// Rolling resistance law (physics.md §6.2, Ai et al. 2011 type C), driven directly through
// `rolling_update` with prescribed relative spins, so every expected value is a closed form:
//
// - elastic range: a relative rolling rotation θ ⊥ n applied in N increments gives the moment
//   on B M = −k_r θ with k_r = stiffness_factor · k_s · R*² (round-off tolerance 1e-12);
// - plastic cap: beyond θ_y = μr R* Fⁿ / k_r the moment stays at |M| = μr R* Fⁿ, opposing the
//   rotation (1e-12);
// - dashpot: while elastic the moment adds −2 η √(I_r k_r) ω_r, and nothing once fully
//   mobilised (Ai's f = 0);
// - twisting (optional) about n with the same stiffness and cap; spin about n gives no rolling
//   moment; an open contact (Fⁿ ≤ 0) resets the history;
// - the stored moment turns with the contact normal (90° turn in 900 steps, 1e-9).

use glam::DVec3;
use sandpack_dem::rolling::{
    RollingKinematics, RollingParams, RollingState, rolling_inertia, rolling_update,
};
use std::f64::consts::PI;

const R_EFF: f64 = 0.25e-3;
const KS: f64 = 4e5;
const FN: f64 = 2.0;

fn params(damping: f64, twisting: bool) -> RollingParams {
    RollingParams {
        mu_r: 0.1,
        stiffness_factor: 1.0,
        damping_ratio: damping,
        twisting,
    }
}

fn kin(rel_spin: DVec3, dt: f64) -> RollingKinematics {
    RollingKinematics {
        normal: DVec3::Z,
        prev_normal: DVec3::Z,
        rel_spin,
        r_eff: R_EFF,
        normal_force: FN,
        ks: KS,
        inertia_eff: 1e-10,
        dt,
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

fn kr() -> f64 {
    KS * R_EFF * R_EFF
}

fn cap() -> f64 {
    0.1 * R_EFF * FN
}

#[test]
fn elastic_then_capped() {
    let p = params(0.0, false);
    let theta_y = cap() / kr();
    let (dt, steps) = (1e-6, 100);
    // Half the yield rotation: elastic.
    let w = 0.5 * theta_y / (dt * steps as f64);
    let mut s = RollingState::default();
    let mut m = DVec3::ZERO;
    for _ in 0..steps {
        m = rolling_update(&mut s, &p, &kin(w * DVec3::X, dt));
    }
    assert!(close(m.x, -0.5 * cap(), 1e-12), "{} vs {}", m.x, -0.5 * cap());
    assert!(m.y.abs() + m.z.abs() < 1e-15);
    // Three times further: capped at μr R* Fn.
    for _ in 0..3 * steps {
        m = rolling_update(&mut s, &p, &kin(w * DVec3::X, dt));
    }
    assert!(close(m.x, -cap(), 1e-12));
    // Reversing unloads elastically from the cap: θ_y/2 back gives −cap + k_r θ_y/2.
    for _ in 0..steps {
        m = rolling_update(&mut s, &p, &kin(-w * DVec3::X, dt));
    }
    assert!(close(m.x, -0.5 * cap(), 1e-9));
}

#[test]
fn dashpot_acts_only_while_elastic() {
    let eta = 0.3;
    let p = params(eta, false);
    let k = kin(1e-3 * DVec3::Y, 1e-6);
    let c = 2.0 * eta * (k.inertia_eff * kr()).sqrt();
    let mut s = RollingState::default();
    let m = rolling_update(&mut s, &p, &k);
    let spring = -kr() * 1e-3 * 1e-6;
    assert!(close(m.y, spring - c * 1e-3, 1e-12));
    assert!(close(s.moment.y, spring, 1e-12));
    // Mobilised: a huge rotation rate in one step.
    let mut s = RollingState::default();
    let m = rolling_update(&mut s, &p, &kin(1e6 * DVec3::Y, 1e-6));
    assert!(close(m.y, -cap(), 1e-12));
}

#[test]
fn twisting_resistance_is_optional() {
    let w = 1e-2;
    let k = kin(w * DVec3::Z, 1e-6);
    let mut s = RollingState::default();
    let m = rolling_update(&mut s, &params(0.0, false), &k);
    assert_eq!(m, DVec3::ZERO);
    let mut s = RollingState::default();
    let m = rolling_update(&mut s, &params(0.0, true), &k);
    assert!(close(m.z, -kr() * w * 1e-6, 1e-12));
    assert!(m.x == 0.0 && m.y == 0.0);
    let m = rolling_update(&mut s, &params(0.0, true), &kin(1e9 * DVec3::Z, 1e-6));
    assert!(close(m.z, -cap(), 1e-12));
}

#[test]
fn open_contact_resets_history() {
    let p = params(0.0, true);
    let mut s = RollingState::default();
    rolling_update(&mut s, &p, &kin(DVec3::new(1.0, 1.0, 1.0), 1e-6));
    assert!(s.moment.length() > 0.0 && s.twist != 0.0);
    let mut k = kin(DVec3::X, 1e-6);
    k.normal_force = 0.0;
    assert_eq!(rolling_update(&mut s, &p, &k), DVec3::ZERO);
    assert_eq!(s, RollingState::default());
}

#[test]
fn stored_moment_turns_with_the_normal() {
    let p = params(0.0, false);
    let mut s = RollingState::default();
    rolling_update(&mut s, &p, &kin(1e-2 * DVec3::X, 1e-6));
    let m0 = s.moment;
    let steps = 900;
    let dphi = 0.5 * PI / steps as f64;
    let mut prev = DVec3::Z;
    for i in 1..=steps {
        let phi = dphi * i as f64;
        // Normal turns about x from z towards −y.
        let n = DVec3::new(0.0, -phi.sin(), phi.cos());
        let mut k = kin(DVec3::ZERO, 1e-6);
        k.normal = n;
        k.prev_normal = prev;
        rolling_update(&mut s, &p, &k);
        prev = n;
    }
    // The axis of turning is x, so a moment along x is unchanged.
    assert!((s.moment - m0).length() < 1e-9 * m0.length());
}

#[test]
fn effective_inertia_and_validation() {
    // Two equal spheres: 1/I_r = 2/(I + m R²).
    let (m, r) = (1e-3, 1e-3);
    let i = 0.4 * m * r * r;
    assert!(close(rolling_inertia(i, m, r, i, m, r), 0.5 * (i + m * r * r), 1e-15));
    // A wall (infinite inertia) leaves the sphere's own.
    assert!(close(
        rolling_inertia(f64::INFINITY, f64::INFINITY, r, i, m, r),
        i + m * r * r,
        1e-15
    ));
    assert!(params(0.1, false).validate().is_ok());
    let mut p = params(0.1, false);
    p.mu_r = -0.1;
    assert!(p.validate().is_err());
    let mut p = params(0.1, false);
    p.stiffness_factor = 0.0;
    assert!(p.validate().is_err());
}
