//! The shared DEM benchmark: `bench_dem <pack.txt> [steps]`, the pack as `x y z r` lines in
//! metres. Prints the report for 1 and 2 threads, or for the comma-separated thread counts
//! given as the third argument (`bench_dem pack.txt 1000 1,2,1`).

use sandpack_dem::bench::seed_benchmark;
use sandpack_pack::Pack;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: bench_dem <pack.txt> [steps] [threads,threads,...]");
        std::process::exit(2);
    };
    let steps: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let thread_counts: Vec<usize> = args
        .next()
        .map(|s| s.split(',').filter_map(|t| t.parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 2]);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    };
    let mut centres = Vec::new();
    let mut radii = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|s| s.parse().ok())
            .collect();
        if v.is_empty() {
            continue;
        }
        if v.len() != 4 {
            eprintln!("{path}:{}: expected `x y z r`", k + 1);
            std::process::exit(1);
        }
        centres.push([v[0], v[1], v[2]]);
        radii.push(v[3]);
    }
    let pack = match Pack::new(centres, radii) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    };
    for threads in thread_counts {
        let r = seed_benchmark(&pack, threads, steps);
        let ps = r.particles as f64 * r.steps as f64;
        println!(
            "threads {}: {} particles, {} steps in {:.3} s wall = {:.3e} particle-steps/s; \
             CPU {} s ({} particle-steps per CPU second)",
            r.threads,
            r.particles,
            r.steps,
            r.seconds,
            r.particle_steps_per_second,
            r.cpu_seconds.map_or("?".into(), |c| format!("{c:.2}")),
            r.cpu_seconds
                .map_or("?".into(), |c| format!("{:.3e}", ps / c)),
        );
        println!(
            "  contacts/sphere {:.4}; top wall Fz {:.4} N; KE {:.4e} J (translational {:.4e}); \
             {:.0} B/particle; {} rebuilds",
            r.contacts_per_sphere,
            r.top_wall_force_z,
            r.kinetic_energy,
            r.translational_kinetic_energy,
            r.bytes_per_particle,
            r.rebuilds
        );
        let s = r.stages;
        println!(
            "  stages (wall s): rebuild {:.3}, contacts {:.3}, gather {:.3}, integrate {:.3}",
            s.rebuild, s.contacts, s.gather, s.integrate
        );
    }
}
