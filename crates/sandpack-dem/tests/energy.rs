//! Energy balance of a dense elastic pack in a closed frictionless box (physics.md §4).
//!
//! Without friction and damping the system is conservative: kinetic + spring energy is
//! constant; central differences conserve it to O((ωΔt)²) without drift (contact opening and
//! closing adds O(Δt²) jumps), so at a step of 0.02 √(m/k) the total must stay within 1e-4
//! of its start over 10,000 steps. With local damping and friction, kinetic + elastic energy
//! can only fall (per step it may not rise by more than 1e-6 of the start, the round-off and
//! O(Δt²) level), and the ledger with the losses counted balances to 1e-3 (the slip and
//! damping work are integrated with the trapezoidal rule, first-order at contact events).

mod common;
use common::*;
use sandpack_dem::{ContactLaw, DVec3, Elasticity, TimeStep, World};

fn pack(friction: f64, local_damping: f64, safety: f64) -> World {
    let el = Elasticity::Linear { kn: 1e4, ks: 1e4 };
    let mut p = params(ContactLaw::Linear, 0.0);
    p.time_step = TimeStep::Auto { safety };
    p.local_damping = local_damping;
    let (mut w, m) = world(p, el, friction, 2650.0);
    let l = DVec3::new(9.5e-3, 9.5e-3, 9.5e-3);
    add_box(&mut w, l, el, friction);
    let mut rng = Rng::new(11);
    // 6 × 6 × 6 lattice at 1.5 mm with radii 0.72–0.78 mm: every neighbour pair overlaps.
    for iz in 0..6 {
        for iy in 0..6 {
            for ix in 0..6 {
                let c = DVec3::new(ix as f64, iy as f64, iz as f64) * 1.5e-3 + DVec3::splat(1.0e-3);
                w.add_particle(c, 0.72e-3 + 0.06e-3 * rng.uniform(), m)
                    .unwrap();
            }
        }
    }
    for v in w.particles.vel.iter_mut() {
        *v = DVec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
        ) * 0.2;
    }
    for s in w.particles.spin.iter_mut() {
        *s = DVec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
        ) * 100.0;
    }
    w
}

#[test]
fn conservative_pack_keeps_its_energy() {
    let mut w = pack(0.0, 0.0, 0.02);
    w.step(&mut []).unwrap();
    let e0 = w.energy();
    let t0 = e0.kinetic + e0.elastic;
    let mut worst: f64 = 0.0;
    let mut contacts = 0usize;
    for _ in 0..10_000 {
        w.step(&mut []).unwrap();
        let e = w.energy();
        worst = worst.max(((e.kinetic + e.elastic) - t0).abs() / t0);
        contacts = contacts.max(w.contact_records().len());
    }
    assert!(
        contacts > 200,
        "the pack must be colliding ({contacts} contacts)"
    );
    eprintln!("worst relative energy change {worst:e}, {contacts} contacts");
    assert!(worst < 1e-4, "relative energy change {worst:e}");
}

#[test]
fn damped_frictional_pack_loses_energy_and_ledger_balances() {
    let mut w = pack(0.5, 0.3, 0.05);
    w.step(&mut []).unwrap();
    let e0 = w.energy();
    let mech0 = e0.kinetic + e0.elastic;
    let total0 = e0.total();
    let mut prev = mech0;
    for _ in 0..10_000 {
        w.step(&mut []).unwrap();
        let e = w.energy();
        let mech = e.kinetic + e.elastic;
        assert!(
            mech <= prev + 1e-6 * mech0,
            "energy rose: {prev:e} -> {mech:e}"
        );
        prev = mech;
    }
    let e = w.energy();
    assert!(e.friction > 0.0 && e.local_damping > 0.0);
    assert!(prev < 0.5 * mech0);
    assert!(
        ((e.total() - total0) / mech0).abs() < 1e-3,
        "ledger off by {:e}",
        (e.total() - total0) / mech0
    );
}
