// Parallel bond law (physics.md §5; Potyondy & Cundall 2004, section 2.2), driven directly
// through `bond_update` with prescribed relative motion, so every expected value is a closed
// form of the bond alone:
//
// - stiffness: a relative displacement Δ applied in N equal increments gives Fⁿ = k̄ⁿ A Δ
//   (axial), |Fˢ| = k̄ˢ A Δ (lateral), |Mˢ| = k̄ⁿ I θ (bending), |Mⁿ| = k̄ˢ J θ (twist), with
//   A = πR̄², I = πR̄⁴/4, J = πR̄⁴/2 (§5.1–§5.2). The update is a sum of exact increments, so
//   the tolerance is round-off (1e-12 relative);
// - breakage (§5.3): σ_max = Fⁿ/A + |Mˢ|R̄/I (tension positive) ≥ σ_c breaks in tension,
//   τ_max = |Fˢ|/A + |Mⁿ|R̄/J ≥ τ_c in shear. Loads are ramped in increments of 1/1000 of the
//   failure load, so the force at failure lies within 0.1 % above the closed form; the
//   assertion allows 0.5 % as the task specifies. Strengths are the thesis's (Cprops.dat:
//   pb_nstrength = 689.4 Pa = 0.1 psi, pb_sstrength = 275.76 Pa = 0.04 psi) and 0.03 psi;
// - the stored shear force and bending moment turn with a rigidly rotating pair (§1.3): after
//   the pair turns by 90° in 900 steps they equal the initial vectors turned by 90°, to 1e-9,
//   and stay in the contact plane.

use glam::DVec3;
use sandpack_dem::bond::{
    BondKinematics, BondOutcome, BondParams, BondState, bond_new, bond_update, rotate_with_contact,
};
use sandpack_pack::CrackMode;
use std::f64::consts::PI;

const PSI: f64 = 6894.757;

fn params(tensile: f64, shear: f64) -> BondParams {
    BondParams {
        kn: 1e6 / 1e-6, // 1 MN/m over a (1 mm)² patch, Pa/m
        ks: 0.4e6 / 1e-6,
        radius_multiplier: 1.0,
        tensile_strength: tensile,
        shear_strength: shear,
    }
}

fn kin(n: DVec3, rel_vel: DVec3, rel_spin: DVec3, dt: f64) -> BondKinematics {
    BondKinematics {
        normal: n,
        prev_normal: n,
        rel_vel,
        rel_spin,
        mean_spin: DVec3::ZERO,
        dt,
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
}

/// Apply `steps` identical increments; panics if the bond breaks.
fn drive(b: &mut BondState, k: &BondKinematics, steps: usize) -> (DVec3, DVec3) {
    let mut out = (DVec3::ZERO, DVec3::ZERO);
    for _ in 0..steps {
        match bond_update(b, k) {
            BondOutcome::Intact {
                force_on_b,
                moment_on_b,
            } => out = (force_on_b, moment_on_b),
            BondOutcome::Broken { .. } => panic!("bond broke in the elastic range"),
        }
    }
    out
}

const R: f64 = 0.5e-3;

#[test]
fn section_properties() {
    let b = bond_new(params(1.0, 1.0), 0.7e-3, R);
    assert_eq!(b.radius, R);
    assert!(close(b.area(), PI * R * R, 1e-15));
    assert!(close(b.inertia(), PI * R.powi(4) / 4.0, 1e-15));
    assert!(close(b.polar_inertia(), PI * R.powi(4) / 2.0, 1e-15));
    let mut p = params(1.0, 1.0);
    p.radius_multiplier = 0.5;
    assert_eq!(bond_new(p, R, 2.0 * R).radius, 0.5 * R);
}

#[test]
fn axial_and_lateral_stiffness() {
    let n = DVec3::new(1.0, 2.0, -0.5).normalize();
    let t = n.any_orthonormal_vector();
    let (dt, steps) = (1e-6, 100);
    let delta = 1e-9;
    let v = delta / (dt * steps as f64);

    let mut b = bond_new(params(f64::INFINITY, f64::INFINITY), R, R);
    let (f, m) = drive(&mut b, &kin(n, v * n, DVec3::ZERO, dt), steps);
    let a = PI * R * R;
    let expected = params(1.0, 1.0).kn * a * delta;
    assert!(close(b.normal_force, expected, 1e-12), "{} vs {expected}", b.normal_force);
    // Tension pulls B back towards A.
    assert!(close(f.dot(n), -expected, 1e-12));
    assert!(m.length() < 1e-30);

    let mut b = bond_new(params(f64::INFINITY, f64::INFINITY), R, R);
    let (f, _) = drive(&mut b, &kin(n, v * t, DVec3::ZERO, dt), steps);
    let expected = params(1.0, 1.0).ks * a * delta;
    assert!(close(f.dot(t), -expected, 1e-12), "{} vs {expected}", f.dot(t));
    assert!(f.dot(n).abs() < 1e-12 * expected);

    // Compression: approaching spheres push B away.
    let mut b = bond_new(params(1.0, f64::INFINITY), R, R);
    let (f, _) = drive(&mut b, &kin(n, -v * n, DVec3::ZERO, dt), steps);
    assert!(close(f.dot(n), params(1.0, 1.0).kn * a * delta, 1e-12));
}

#[test]
fn bending_and_twisting_stiffness() {
    let n = DVec3::Z;
    let (dt, steps) = (1e-6, 200);
    let theta = 1e-6;
    let w = theta / (dt * steps as f64);
    let i = PI * R.powi(4) / 4.0;
    let j = 2.0 * i;

    let mut b = bond_new(params(f64::INFINITY, f64::INFINITY), R, R);
    let (_, m) = drive(&mut b, &kin(n, DVec3::ZERO, w * DVec3::X, dt), steps);
    let expected = params(1.0, 1.0).kn * i * theta;
    assert!(close(m.x, -expected, 1e-12), "{} vs {expected}", m.x);
    assert!(m.y.abs() + m.z.abs() < 1e-12 * expected);

    let mut b = bond_new(params(f64::INFINITY, f64::INFINITY), R, R);
    let (_, m) = drive(&mut b, &kin(n, DVec3::ZERO, w * DVec3::Z, dt), steps);
    let expected = params(1.0, 1.0).ks * j * theta;
    assert!(close(m.z, -expected, 1e-12), "{} vs {expected}", m.z);
    assert!(close(b.twist_moment, -expected, 1e-12));
}

/// Ramp one relative motion until the bond breaks; returns the state just before the
/// breaking step, the outcome and the number of steps.
fn ramp_to_failure(p: BondParams, k: BondKinematics) -> (BondState, BondOutcome, usize) {
    let mut b = bond_new(p, R, R);
    for step in 1..100_000 {
        let before = b;
        let out = bond_update(&mut b, &k);
        if let BondOutcome::Broken { .. } = out {
            return (before, out, step);
        }
    }
    panic!("bond never broke");
}

#[test]
fn tensile_failure_at_thesis_strength() {
    for sigma_t in [0.1 * PSI, 0.03 * PSI] {
        let p = params(sigma_t, f64::INFINITY);
        let a = PI * R * R;
        let f_fail = sigma_t * a;
        let dt = 1e-6;
        // 1000 increments to failure.
        let v = f_fail / (p.kn * a * dt * 1000.0);
        let n = DVec3::new(0.0, 1.0, 1.0).normalize();
        let (before, out, steps) = ramp_to_failure(p, kin(n, v * n, DVec3::ZERO, dt));
        let BondOutcome::Broken {
            mode,
            normal_stress,
            shear_stress,
        } = out
        else {
            unreachable!()
        };
        assert_eq!(mode, CrackMode::Tensile);
        let f_at_break = normal_stress * a;
        assert!(close(f_at_break, f_fail, 5e-3), "{f_at_break} vs {f_fail}");
        assert!(normal_stress >= sigma_t);
        assert!(before.max_stresses().0 < sigma_t);
        assert!(shear_stress.abs() < 1e-9 * sigma_t);
        assert!((999..=1001).contains(&steps), "{steps}");
    }
}

#[test]
fn shear_failure_at_thesis_strength() {
    let tau = 0.04 * PSI;
    let p = params(f64::INFINITY, tau);
    let a = PI * R * R;
    let f_fail = tau * a;
    let dt = 1e-6;
    let v = f_fail / (p.ks * a * dt * 1000.0);
    let (_, out, _) = ramp_to_failure(p, kin(DVec3::X, v * DVec3::Y, DVec3::ZERO, dt));
    let BondOutcome::Broken {
        mode, shear_stress, ..
    } = out
    else {
        unreachable!()
    };
    assert_eq!(mode, CrackMode::Shear);
    assert!(close(shear_stress * a, f_fail, 5e-3));
    assert!(shear_stress >= tau);
}

#[test]
fn bending_breaks_in_tension_and_twist_in_shear() {
    // Pure bending: σ_max = |M| R̄ / I reaches σ_c at M = σ_c I / R̄.
    let sigma_t = 0.1 * PSI;
    let p = params(sigma_t, f64::INFINITY);
    let i = PI * R.powi(4) / 4.0;
    let m_fail = sigma_t * i / R;
    let dt = 1e-6;
    let w = m_fail / (p.kn * i * dt * 1000.0);
    let (before, out, _) = ramp_to_failure(p, kin(DVec3::Z, DVec3::ZERO, w * DVec3::Y, dt));
    let BondOutcome::Broken {
        mode,
        normal_stress,
        ..
    } = out
    else {
        unreachable!()
    };
    assert_eq!(mode, CrackMode::Tensile);
    assert!(close(normal_stress * i / R, m_fail, 5e-3));
    assert!(before.normal_force.abs() < 1e-30);

    // Pure twist: τ_max = |Mⁿ| R̄ / J.
    let tau = 0.04 * PSI;
    let p = params(f64::INFINITY, tau);
    let j = 2.0 * i;
    let t_fail = tau * j / R;
    let w = t_fail / (p.ks * j * dt * 1000.0);
    let (_, out, _) = ramp_to_failure(p, kin(DVec3::Z, DVec3::ZERO, w * DVec3::Z, dt));
    let BondOutcome::Broken {
        mode, shear_stress, ..
    } = out
    else {
        unreachable!()
    };
    assert_eq!(mode, CrackMode::Shear);
    assert!(close(shear_stress * j / R, t_fail, 5e-3));
}

#[test]
fn compression_does_not_break_in_tension_and_tension_wins_ties() {
    let p = params(0.1 * PSI, 0.04 * PSI);
    let a = PI * R * R;
    let dt = 1e-6;
    // Compress to a hundred times the tensile failure force: no breakage.
    let v = 100.0 * p.tensile_strength / (p.kn * dt * 1000.0);
    let mut b = bond_new(p, R, R);
    drive(&mut b, &kin(DVec3::X, -v * DVec3::X, DVec3::ZERO, dt), 1000);
    assert!(close(b.normal_force, -100.0 * p.tensile_strength * a, 1e-9));

    // One step that exceeds both strengths is recorded as tensile.
    let mut b = bond_new(p, R, R);
    let big = 1e3 * v;
    let out = bond_update(&mut b, &kin(DVec3::X, big * (DVec3::X + DVec3::Y), DVec3::ZERO, dt));
    let BondOutcome::Broken {
        mode,
        normal_stress,
        shear_stress,
    } = out
    else {
        panic!("expected breakage")
    };
    assert_eq!(mode, CrackMode::Tensile);
    assert!(normal_stress > p.tensile_strength && shear_stress > p.shear_strength);
}

#[test]
fn stored_vectors_turn_with_a_rigidly_rotating_pair() {
    // Preload shear and bending with the normal along x, then turn the pair about z by 90°
    // in 900 steps with no relative motion: the stored vectors turn with it.
    let p = params(f64::INFINITY, f64::INFINITY);
    let mut b = bond_new(p, R, R);
    let dt = 1e-6;
    drive(&mut b, &kin(DVec3::X, 1e-3 * DVec3::Y + 2e-3 * DVec3::Z, 1e-2 * DVec3::Y, dt), 10);
    let fs0 = b.shear_force;
    let mb0 = b.bending_moment;
    let steps = 900;
    let dphi = 0.5 * PI / steps as f64;
    let omega = dphi / dt;
    let mut prev = DVec3::X;
    for s in 1..=steps {
        let phi = dphi * s as f64;
        let n = DVec3::new(phi.cos(), phi.sin(), 0.0);
        let k = BondKinematics {
            normal: n,
            prev_normal: prev,
            rel_vel: DVec3::ZERO,
            rel_spin: DVec3::ZERO,
            mean_spin: omega * DVec3::Z,
            dt,
        };
        let _ = bond_update(&mut b, &k);
        prev = n;
    }
    // Rotation by 90° about z: (x, y, z) → (−y, x, z).
    let turn = |v: DVec3| DVec3::new(-v.y, v.x, v.z);
    assert!((b.shear_force - turn(fs0)).length() < 1e-9 * fs0.length());
    assert!((b.bending_moment - turn(mb0)).length() < 1e-9 * mb0.length());
    assert!(b.shear_force.dot(DVec3::Y).abs() < 1e-9 * fs0.length());
}

#[test]
fn twist_of_the_pair_turns_the_shear_force_about_the_normal() {
    let v = DVec3::new(0.0, 3.0, 0.0);
    let w = rotate_with_contact(v, DVec3::X, DVec3::X, 0.5 * PI);
    assert!((w - DVec3::new(0.0, 0.0, 3.0)).length() < 1e-12);
    // A tilt of the normal keeps the magnitude and the plane.
    let n = DVec3::new(1.0, 0.3, -0.2).normalize();
    let w = rotate_with_contact(DVec3::new(0.0, 1.0, 2.0), DVec3::X, n, 0.0);
    assert!(close(w.length(), 5f64.sqrt(), 1e-12));
    assert!(w.dot(n).abs() < 1e-14);
}

#[test]
fn invalid_parameters_are_rejected() {
    let good = params(1.0, 1.0);
    assert!(good.validate().is_ok());
    let mut p = good;
    p.kn = -1.0;
    assert!(p.validate().is_err());
    let mut p = good;
    p.radius_multiplier = 0.0;
    assert!(p.validate().is_err());
    let mut p = good;
    p.tensile_strength = f64::NAN;
    assert!(p.validate().is_err());
    let mut p = good;
    p.shear_strength = f64::INFINITY;
    assert!(p.validate().is_ok());
}
