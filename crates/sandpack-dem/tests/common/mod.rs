//! Shared builders for the engine tests.
#![allow(dead_code)]

use sandpack_dem::{
    ContactLaw, DVec3, Elasticity, Material, SimParams, TimeStep, ViscousDamping, Wall, WallShape,
    World,
};

pub const G: f64 = 30e9;
pub const NU: f64 = 0.064;

pub fn hertz() -> Elasticity {
    Elasticity::Hertz {
        shear_modulus: G,
        poisson: NU,
    }
}

pub fn params(law: ContactLaw, dt: f64) -> SimParams {
    SimParams {
        law,
        viscous: ViscousDamping::None,
        local_damping: 0.0,
        gravity: DVec3::ZERO,
        time_step: TimeStep::Fixed {
            dt,
            allow_unstable: false,
        },
        skin: 0.0,
        density_scaling: 1.0,
        threads: Some(1),
        reorder: true,
    }
}

pub fn world(p: SimParams, el: Elasticity, friction: f64, density: f64) -> (World, u16) {
    let mut w = World::new(p).unwrap();
    let m = w
        .add_material(Material {
            density,
            elasticity: el,
            friction,
        })
        .unwrap();
    (w, m)
}

pub fn plane(point: DVec3, normal: DVec3, el: Elasticity, friction: f64) -> Wall {
    Wall::new(WallShape::Plane { point, normal }, el, friction)
}

/// Deterministic uniform numbers in [0, 1) from a 64-bit LCG-free generator.
pub struct Rng(pub rand_xoshiro::Xoshiro256PlusPlus);
impl Rng {
    pub fn new(seed: u64) -> Rng {
        use rand::SeedableRng;
        Rng(rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed))
    }
    pub fn uniform(&mut self) -> f64 {
        use rand::Rng as _;
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A box of side `l` with its lower corner at the origin, six frictionless planes.
pub fn add_box(w: &mut World, l: DVec3, el: Elasticity, friction: f64) {
    let walls = [
        (DVec3::ZERO, DVec3::X),
        (DVec3::new(l.x, 0.0, 0.0), -DVec3::X),
        (DVec3::ZERO, DVec3::Y),
        (DVec3::new(0.0, l.y, 0.0), -DVec3::Y),
        (DVec3::ZERO, DVec3::Z),
        (DVec3::new(0.0, 0.0, l.z), -DVec3::Z),
    ];
    for (p, n) in walls {
        w.add_wall(plane(p, n, el, friction)).unwrap();
    }
}

/// Particles on a jittered lattice inside the box `l`, radii uniform in [r0, r1].
pub fn fill_lattice(w: &mut World, m: u16, l: DVec3, r0: f64, r1: f64, n: usize, rng: &mut Rng) {
    let s = 2.0 * r1 * 1.02;
    let nx = (l.x / s).floor() as usize;
    let ny = (l.y / s).floor() as usize;
    let mut k = 0;
    'outer: for iz in 0.. {
        for iy in 0..ny {
            for ix in 0..nx {
                if k == n {
                    break 'outer;
                }
                let c = DVec3::new(
                    (ix as f64 + 0.5) * s,
                    (iy as f64 + 0.5) * s,
                    (iz as f64 + 0.5) * s,
                );
                let r = r0 + (r1 - r0) * rng.uniform();
                w.add_particle(c, r, m).unwrap();
                k += 1;
            }
        }
    }
}
