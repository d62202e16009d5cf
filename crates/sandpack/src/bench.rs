//! `sandpack bench`: the benchmark problems of BENCHMARKS.md, run exactly as documented there.

use anyhow::{Context, Result};
use std::path::Path;

/// The DEM benchmark on one thread and on all threads (or `--threads`).
pub fn dem(pack_path: &Path, steps: u64, threads: Option<usize>) -> Result<()> {
    let pack = sandpack_io::read_pack(pack_path)
        .with_context(|| format!("reading the benchmark pack {}", pack_path.display()))?;
    let all = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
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
        "{:>7} {:>10} {:>16} {:>14} {:>14} {:>13} {:>11}",
        "threads", "seconds", "particle-steps/s", "contacts/sph.", "top force [N]", "KE [J]", "bytes/part."
    );
    let mut base = None;
    for t in counts {
        let r = sandpack_dem::bench::seed_benchmark(&pack, t, steps);
        println!(
            "{:>7} {:>10.3} {:>16.4e} {:>14.4} {:>14.4} {:>13.4e} {:>11.0}",
            r.threads,
            r.seconds,
            r.particle_steps_per_second,
            r.contacts_per_sphere,
            -r.top_wall_force_z,
            r.kinetic_energy,
            r.bytes_per_particle
        );
        match base {
            None => base = Some(r.particle_steps_per_second),
            Some(b) => println!("speed-up from {t} threads: {:.2}x", r.particle_steps_per_second / b),
        }
    }
    Ok(())
}
