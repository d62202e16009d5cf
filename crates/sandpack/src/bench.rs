//! `sandpack bench`: the benchmark problems of BENCHMARKS.md, run exactly as documented there.
//!
//! `bench dem` is the shared DEM problem of the benchmark README (Hertz–Mindlin, restitution
//! damping, six walls, platens closing at 0.1 m/s, 1,000 steps of 2.2e-8 s). `--variant`
//! adds, on the same problem, parallel bonds on every touching pair and/or rolling
//! resistance on every contact, to show what cementation and grain shape cost.

use anyhow::{Context, Result};
use clap::ValueEnum;
use sandpack_dem::World;
use sandpack_dem::bond::BondParams;
use sandpack_dem::rolling::RollingParams;
use std::path::Path;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Variant {
    /// The shared problem as specified.
    Plain,
    /// Plus unbreakable parallel bonds on every touching pair.
    Bonds,
    /// Plus elastic–plastic rolling resistance on every contact (walls too).
    Rolling,
    /// Both.
    BondsRolling,
    /// The plain problem with the PFC simplified Hertz–Mindlin law of the laboratory tests.
    PfcHertz,
}

/// Bonds soft enough that the benchmark's fixed step stays below the critical step, and
/// strong enough never to break, so the cost of carrying them is what is measured.
fn bench_bond() -> BondParams {
    BondParams {
        kn: 1e11,
        ks: 1e11,
        radius_multiplier: 1.0,
        tensile_strength: f64::INFINITY,
        shear_strength: f64::INFINITY,
    }
}

fn bench_rolling() -> RollingParams {
    RollingParams {
        mu_r: 0.1,
        stiffness_factor: 0.25,
        damping_ratio: 0.0,
        twisting: false,
    }
}

struct Figures {
    threads: usize,
    seconds: f64,
    cpu_seconds: Option<f64>,
    rate: f64,
    contacts: f64,
    top_force: f64,
    kinetic: f64,
    bytes: f64,
    bonds: usize,
}

fn one(pack: &sandpack_pack::Pack, threads: usize, steps: u64, v: Variant) -> Result<Figures> {
    let mut w: World = if v == Variant::PfcHertz {
        sandpack_dem::bench::benchmark_world_with_law(
            pack,
            threads,
            sandpack_dem::ContactLaw::SimplifiedHertzMindlin {
                wall_overlap_factor: 2.0,
            },
        )
    } else {
        sandpack_dem::bench::benchmark_world(pack, threads)
    };
    let mut bonds = 0;
    if matches!(v, Variant::Bonds | Variant::BondsRolling) {
        bonds = w.install_bonds(bench_bond(), 0.0);
    }
    if matches!(v, Variant::Rolling | Variant::BondsRolling) {
        w.set_rolling(0, 0, Some(bench_rolling()));
        for i in 0..w.walls.len() {
            w.set_wall_rolling(i, Some(bench_rolling()))?;
        }
    }
    let c0 = sandpack_dem::bench::process_cpu_seconds();
    let t0 = Instant::now();
    w.run(steps, &mut [])
        .with_context(|| format!("benchmark variant {v:?}"))?;
    let seconds = t0.elapsed().as_secs_f64();
    let cpu_seconds = match (c0, sandpack_dem::bench::process_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let n = w.particles.len();
    Ok(Figures {
        threads,
        seconds,
        cpu_seconds,
        rate: n as f64 * steps as f64 / seconds,
        contacts: w.coordination_number(),
        top_force: w.walls[sandpack_dem::bench::TOP_WALL].force.z,
        kinetic: w.kinetic_energy(),
        bytes: w.bytes_per_particle(),
        bonds,
    })
}

/// The DEM benchmark on one thread and on all threads (or `--threads`), each variant asked.
pub fn dem(
    pack_path: &Path,
    steps: u64,
    threads: Option<usize>,
    variants: &[Variant],
) -> Result<()> {
    let pack = sandpack_io::read_pack(pack_path)
        .with_context(|| format!("reading the benchmark pack {}", pack_path.display()))?;
    let all =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut counts = vec![1];
    if all > 1 {
        counts.push(all);
    }
    println!(
        "DEM benchmark: {} spheres, {} steps (Hertz–Mindlin, e = 0.5, dt = 2.2e-8 s)",
        pack.len(),
        steps
    );
    println!(
        "{:>13} {:>7} {:>9} {:>9} {:>16} {:>13} {:>13} {:>11} {:>11} {:>8}",
        "variant",
        "threads",
        "wall [s]",
        "CPU [s]",
        "particle-steps/s",
        "contacts/sph.",
        "top force [N]",
        "KE [J]",
        "bytes/part.",
        "bonds"
    );
    for &v in variants {
        let mut base = None;
        for &t in &counts {
            let f = one(&pack, t, steps, v)?;
            println!(
                "{:>13} {:>7} {:>9.3} {:>9} {:>16.4e} {:>13.4} {:>13.4} {:>11.4e} {:>11.0} {:>8}",
                v.to_possible_value()
                    .map_or(String::new(), |p| p.get_name().to_string()),
                f.threads,
                f.seconds,
                f.cpu_seconds.map_or("-".to_string(), |c| format!("{c:.3}")),
                f.rate,
                f.contacts,
                f.top_force,
                f.kinetic,
                f.bytes,
                f.bonds
            );
            match base {
                None => base = Some(f.rate),
                Some(b) => println!("{:>13} speed-up from {t} threads: {:.2}x", "", f.rate / b),
            }
        }
    }
    Ok(())
}
