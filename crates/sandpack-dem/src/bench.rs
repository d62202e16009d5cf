//! The shared DEM benchmark (bench README): the seed pack in a six-wall box under the full
//! Hertz–Mindlin law with restitution damping, top and bottom walls closing at 0.1 m/s.

use crate::model::{ContactLaw, Elasticity, Material, SimParams, TimeStep, ViscousDamping};
use crate::wall::{Wall, WallShape};
use crate::world::World;
use glam::DVec3;

/// Figures of one benchmark run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchReport {
    pub threads: usize,
    pub particles: usize,
    pub steps: u64,
    /// Wall-clock seconds of stepping only.
    pub seconds: f64,
    pub particle_steps_per_second: f64,
    /// Mean sphere–sphere contacts per sphere at the end (2 N_c / N).
    pub contacts_per_sphere: f64,
    /// z force the particles exert on the top wall at the end, N.
    pub top_wall_force_z: f64,
    /// Translational + rotational kinetic energy at the end, J.
    pub kinetic_energy: f64,
    /// Translational kinetic energy only, J.
    pub translational_kinetic_energy: f64,
    /// CPU seconds of the process during stepping (all threads), when the OS reports it.
    pub cpu_seconds: Option<f64>,
    /// Wall-clock seconds per stage: rebuild, contacts, gather, integrate.
    pub stages: crate::world::StageTimes,
    /// Engine storage estimate, bytes per particle.
    pub bytes_per_particle: f64,
    pub rebuilds: u64,
}

/// Build the benchmark world from a pack (metres).
pub fn benchmark_world(pack: &sandpack_pack::Pack, threads: usize) -> World {
    benchmark_world_with_law(pack, threads, ContactLaw::HertzMindlin)
}

/// The benchmark problem with another contact law (same material, walls, damping and step),
/// e.g. the PFC simplified Hertz–Mindlin the thesis's laboratory tests use.
pub fn benchmark_world_with_law(
    pack: &sandpack_pack::Pack,
    threads: usize,
    law: ContactLaw,
) -> World {
    let g = 30e9;
    let nu = 0.064;
    let el = Elasticity::Hertz {
        shear_modulus: g,
        poisson: nu,
    };
    let params = SimParams {
        law,
        viscous: ViscousDamping::Restitution { e: 0.5 },
        local_damping: 0.0,
        gravity: DVec3::new(0.0, 0.0, -9.81),
        time_step: TimeStep::Fixed {
            dt: 2.2e-8,
            allow_unstable: false,
        },
        skin: 52.5e-6,
        density_scaling: 1.0,
        threads: Some(threads.max(1)),
        reorder: true,
    };
    let mut w = World::new(params).expect("benchmark parameters are valid");
    let m = w
        .add_material(Material {
            density: 2650.0,
            elasticity: el,
            friction: 0.75,
        })
        .expect("valid material");
    for (c, &r) in pack.centres.iter().zip(&pack.radii) {
        // A validated pack has finite centres and positive radii.
        let _ = w.add_particle(DVec3::from_array(*c), r, m);
    }
    let (hx, hy, hz) = (3.81e-3, 3.81e-3, 5.715e-3);
    let planes = [
        (DVec3::new(-hx, 0.0, 0.0), DVec3::X, DVec3::ZERO),
        (DVec3::new(hx, 0.0, 0.0), -DVec3::X, DVec3::ZERO),
        (DVec3::new(0.0, -hy, 0.0), DVec3::Y, DVec3::ZERO),
        (DVec3::new(0.0, hy, 0.0), -DVec3::Y, DVec3::ZERO),
        (
            DVec3::new(0.0, 0.0, -hz),
            DVec3::Z,
            DVec3::new(0.0, 0.0, 0.1),
        ),
        (
            DVec3::new(0.0, 0.0, hz),
            -DVec3::Z,
            DVec3::new(0.0, 0.0, -0.1),
        ),
    ];
    for (point, normal, vel) in planes {
        let mut wall = Wall::new(WallShape::Plane { point, normal }, el, 0.25);
        wall.velocity = vel;
        w.add_wall(wall).expect("valid wall");
    }
    w
}

/// Index of the top wall in [`benchmark_world`].
pub const TOP_WALL: usize = 5;

/// Run the benchmark and report (stepping time only).
pub fn seed_benchmark(pack: &sandpack_pack::Pack, threads: usize, steps: u64) -> BenchReport {
    let mut w = benchmark_world(pack, threads);
    let c0 = process_cpu_seconds();
    let t0 = std::time::Instant::now();
    let ok = w.run(steps, &mut []);
    let seconds = t0.elapsed().as_secs_f64();
    let c1 = process_cpu_seconds();
    let n = w.particles.len();
    BenchReport {
        threads,
        particles: n,
        steps: if ok.is_ok() { steps } else { w.step },
        seconds,
        particle_steps_per_second: n as f64 * w.step as f64 / seconds.max(1e-12),
        contacts_per_sphere: w.coordination_number(),
        top_wall_force_z: w.walls[TOP_WALL].force.z,
        kinetic_energy: w.kinetic_energy(),
        translational_kinetic_energy: (0..n)
            .map(|i| 0.5 * w.particles.mass[i] * w.particles.vel[i].length_squared())
            .sum(),
        cpu_seconds: c0.zip(c1).map(|(a, b)| b - a),
        stages: w.stage_times(),
        bytes_per_particle: w.bytes_per_particle(),
        rebuilds: w.rebuild_count(),
    }
}

/// User + system CPU time of this process from /proc/self/stat (Linux), in seconds. On a
/// shared machine this, not wall-clock time, measures the engine's cost.
pub fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    // The kernel reports clock ticks, 100 per second on every mainstream Linux build.
    Some((ut + st) / 100.0)
}
