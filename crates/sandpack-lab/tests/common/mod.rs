//! Small specimens for the procedure tests, built cheaply with the engine: spheres on a
//! loose lattice inside a rigid box or cylinder, grown at zero friction (radius expansion,
//! thesis 2.3.1) to a dense pack, then copied into a fresh world with the test's friction.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sandpack_dem::{
    ContactLaw, DVec3, Elasticity, Material, SimParams, TimeStep, ViscousDamping, Wall, WallShape,
    World,
};
use sandpack_lab::membrane::{CorrectionUse, MembraneCorrection, MembraneParams, MembraneScheme};
use sandpack_lab::procedure::{
    ConsolidationParams, Lateral, Loading, OutputParams, ProcedureConfig, ProcedureKind, Ramp, Rig,
    ShearParams, StressTarget, world_from_pack,
};
use sandpack_lab::servo::ServoParams;
use sandpack_pack::Pack;

pub const R0: f64 = 1e-3;
pub const KN: f64 = 1e6;
pub const DENSITY: f64 = 2650.0;

pub fn params() -> SimParams {
    SimParams {
        law: ContactLaw::Linear,
        viscous: ViscousDamping::None,
        local_damping: 0.7,
        gravity: DVec3::ZERO,
        time_step: TimeStep::Auto { safety: 0.4 },
        skin: 0.0,
        density_scaling: 1.0,
        threads: Some(1),
        reorder: true,
    }
}

pub fn elasticity() -> Elasticity {
    Elasticity::Linear { kn: KN, ks: KN }
}

pub fn material(friction: f64) -> Material {
    Material {
        density: DENSITY,
        elasticity: elasticity(),
        friction,
    }
}

/// Cylinder (`diameter`, axis z) or cuboid (`diameter` = width in x and y).
#[derive(Clone, Copy, PartialEq)]
pub enum Cell {
    Cylinder,
    Cuboid,
}

/// A dense pack of radii uniform in [0.8, 1.2]·R0 filling a cell of the given size, grown
/// frictionless to a solid fraction of about 0.60.
pub fn dense_pack(cell: Cell, diameter: f64, height: f64, seed: u64) -> Pack {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut w = World::new(params()).unwrap();
    let m = w.add_material(material(0.0)).unwrap();
    let half = 0.5 * diameter;
    let spacing = 2.0 * 1.2 * R0 * 1.02;
    let n = (diameter / spacing).floor() as i64;
    let nz = (height / spacing).floor() as i64;
    let mut radii = Vec::new();
    let start = 0.45;
    for k in 0..nz {
        for j in 0..n {
            for i in 0..n {
                let x = -half + spacing * (i as f64 + 0.5) + (diameter - n as f64 * spacing) * 0.5;
                let y = -half + spacing * (j as f64 + 0.5) + (diameter - n as f64 * spacing) * 0.5;
                let z = -0.5 * height
                    + spacing * (k as f64 + 0.5)
                    + (height - nz as f64 * spacing) * 0.5;
                if cell == Cell::Cylinder && (x * x + y * y).sqrt() > half - 1.2 * R0 {
                    continue;
                }
                let r = R0 * (0.8 + 0.4 * rng.random::<f64>());
                let jitter = DVec3::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                ) * (0.02 * R0);
                w.add_particle(DVec3::new(x, y, z) + jitter, r * start, m)
                    .unwrap();
                radii.push(r);
            }
        }
    }
    let e = elasticity();
    let plane = |point: DVec3, normal: DVec3| Wall::new(WallShape::Plane { point, normal }, e, 0.0);
    w.add_wall(plane(DVec3::new(0.0, 0.0, -0.5 * height), DVec3::Z))
        .unwrap();
    w.add_wall(plane(DVec3::new(0.0, 0.0, 0.5 * height), DVec3::NEG_Z))
        .unwrap();
    match cell {
        Cell::Cylinder => {
            w.add_wall(Wall::new(
                WallShape::CylinderInside {
                    centre: DVec3::ZERO,
                    axis: DVec3::Z,
                    radius: half,
                    half_height: height,
                },
                e,
                0.0,
            ))
            .unwrap();
        }
        Cell::Cuboid => {
            for (p, nrm) in [
                (DVec3::X * half, DVec3::NEG_X),
                (DVec3::X * -half, DVec3::X),
                (DVec3::Y * half, DVec3::NEG_Y),
                (DVec3::Y * -half, DVec3::Y),
            ] {
                w.add_wall(plane(p, nrm)).unwrap();
            }
        }
    }
    // Grow to the target solid fraction of the cell.
    let cell_volume = match cell {
        Cell::Cylinder => std::f64::consts::PI * half * half * height,
        Cell::Cuboid => diameter * diameter * height,
    };
    let solid: f64 = radii
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let target = 0.60;
    let full = (target * cell_volume / solid).cbrt();
    let stages = 60;
    for s in 1..=stages {
        let f = start + (full - start) * s as f64 / stages as f64;
        for (i, r) in radii.iter().enumerate() {
            w.set_radius(i, r * f).unwrap();
        }
        w.run(100, &mut []).unwrap();
    }
    for _ in 0..40 {
        w.run(200, &mut []).unwrap();
        if w.unbalanced_force_ratio() < 0.01 {
            break;
        }
    }
    w.to_pack()
}

/// A procedure configuration for small test packs: increments of `increment` per 400 steps,
/// loose convergence check every 100 steps.
pub fn config(
    kind: ProcedureKind,
    lateral: Lateral,
    target: StressTarget,
    speed: f64,
    strain: f64,
    scheme: MembraneScheme,
) -> ProcedureConfig {
    ProcedureConfig {
        kind,
        lateral,
        consolidation: ConsolidationParams {
            target,
            increment: 0.25 * target.xx.max(target.yy).max(target.zz),
            increment_steps: 400,
            ramp: Ramp::Fixed,
            calm_every: 0,
            tolerance: 0.05,
            unbalanced_force: 0.02,
            max_strain_after_ramp: 0.05,
            check_interval: 100,
            max_steps: 60_000,
            servo: ServoParams {
                alpha: 0.5,
                max_speed: 0.05,
            },
        },
        shear: ShearParams {
            loading: Loading::PlatenSpeed(speed),
            axial_strain: strain,
            max_steps: 400_000,
        },
        output: OutputParams {
            history_interval: 100,
            snapshot_strains: vec![],
        },
        membrane: MembraneParams {
            scheme,
            correction: MembraneCorrection::None,
            correction_use: CorrectionUse::Lateral,
            refresh_interval: 3,
            thickness_factor: 2.0,
            reference_diameter: 0.038,
            slab_factor: None,
        },
    }
}

/// A world holding `pack` with `friction`, and the rig (walls with `wall_friction`) for the
/// procedure.
pub fn rigged(
    pack: &Pack,
    friction: f64,
    wall_friction: f64,
    kind: ProcedureKind,
    lateral: Lateral,
) -> (World, Rig) {
    let mut w = world_from_pack(pack, params(), material(friction)).unwrap();
    let rig = Rig::install(&mut w, kind, lateral, elasticity(), wall_friction).unwrap();
    (w, rig)
}
