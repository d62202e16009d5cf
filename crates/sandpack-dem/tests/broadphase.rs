//! Broad phase against brute force: 2,000 spheres with radii spanning 1:5, in motion; at
//! every checked step the set of touching pairs the engine used equals the O(N²) set
//! computed from the same positions. Exact equality: the two use the same test r_A + r_B > d.

mod common;
use common::*;
use sandpack_dem::{ContactLaw, DVec3, Elasticity, TimeStep};
use std::collections::HashMap;

#[test]
fn contact_set_equals_brute_force() {
    let el = Elasticity::Linear { kn: 1e3, ks: 1e3 };
    let mut p = params(ContactLaw::Linear, 0.0);
    p.time_step = TimeStep::Auto { safety: 0.2 };
    p.skin = 0.05e-3;
    let (mut w, m) = world(p, el, 0.3, 2650.0);
    let mut rng = Rng::new(3);
    let l = 30e-3;
    let n = 2000;
    for _ in 0..n {
        let c = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * l;
        let r = 0.18e-3 + 0.82e-3 * rng.uniform().powi(3);
        w.add_particle(c, r, m).unwrap();
    }
    for v in w.particles.vel.iter_mut() {
        *v = DVec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
        ) * 0.5;
    }
    let (rmin, rmax) = w
        .particles
        .radius
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(rmax / rmin > 5.0);
    let mut checked_nonempty = 0;
    for s in 0..600 {
        let before: HashMap<u64, (DVec3, f64)> = (0..w.particles.len())
            .map(|i| {
                (
                    w.particles.id[i],
                    (w.particles.pos[i], w.particles.radius[i]),
                )
            })
            .collect();
        w.step(&mut []).unwrap();
        if s % 20 != 0 {
            continue;
        }
        let mut ids: Vec<u64> = before.keys().copied().collect();
        ids.sort_unstable();
        let mut brute = Vec::new();
        for (a, &ia) in ids.iter().enumerate() {
            for &ib in &ids[a + 1..] {
                let (pa, ra) = before[&ia];
                let (pb, rb) = before[&ib];
                let sumr = ra + rb;
                let d2 = (pb - pa).length_squared();
                if d2 < sumr * sumr && sumr - d2.sqrt() > 0.0 {
                    brute.push([ia, ib]);
                }
            }
        }
        let engine = w.touching_pair_ids();
        assert_eq!(engine, brute, "step {s}");
        if !brute.is_empty() {
            checked_nonempty += 1;
        }
    }
    assert!(checked_nonempty > 10);
    assert!(w.rebuild_count() > 3, "rebuilds {}", w.rebuild_count());
}
