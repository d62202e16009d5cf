//! A pack settled under gravity on a floor inside frictionless side walls: the floor carries
//! the whole weight (static equilibrium of the pack; frictionless side walls can carry no
//! vertical load). Tolerance 0.1 %: after settling with local damping the residual
//! accelerations are orders of magnitude below that.

mod common;
use common::*;
use sandpack_dem::{ContactLaw, DVec3, Elasticity, TimeStep};

#[test]
fn floor_force_equals_weight() {
    let el = Elasticity::Linear { kn: 2e4, ks: 1e4 };
    let mut p = params(ContactLaw::Linear, 0.0);
    p.time_step = TimeStep::Auto { safety: 0.3 };
    p.local_damping = 0.7;
    p.gravity = DVec3::new(0.0, 0.0, -9.81);
    let (mut w, m) = world(p, el, 0.5, 2650.0);
    let l = DVec3::new(8e-3, 8e-3, 30e-3);
    // Frictionless walls: floor is wall 4 of the box.
    add_box(&mut w, l, el, 0.0);
    let mut rng = Rng::new(7);
    fill_lattice(&mut w, m, l, 0.5e-3, 0.9e-3, 200, &mut rng);
    let weight: f64 = w.particles.mass.iter().sum::<f64>() * 9.81;
    let mut last = 0.0;
    for _ in 0..40 {
        w.run(2_000, &mut []).unwrap();
        last = w.walls[4].force.z;
        if ((-last) / weight - 1.0).abs() < 1e-4 && w.kinetic_energy() < 1e-14 {
            break;
        }
    }
    assert!(w.walls[4].contact_count > 0);
    assert!(
        ((-last) / weight - 1.0).abs() < 1e-3,
        "floor {last} N vs weight {weight} N"
    );
    // The top wall is untouched.
    assert_eq!(w.walls[5].contact_count, 0);
}
