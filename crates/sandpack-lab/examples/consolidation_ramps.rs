//! The fixed and the adaptive consolidation ramp side by side on small dense cylinders
//! (about 1,000 spheres, linear contacts, membrane), three specimen seeds, two confining
//! pressures, then a short shear: steps, wall and CPU time, the consolidated state and the
//! shear's macro results. One line per run, tab-separated.
//!
//!     cargo run --release -p sandpack-lab --example consolidation_ramps [increments] [strain] [split]

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{Cell, config, dense_pack, rigged};
use sandpack_lab::history::StageName;
use sandpack_lab::membrane::MembraneScheme;
use sandpack_lab::procedure::{
    Lateral, MemorySink, Procedure, ProcedureKind, Progress, Ramp, StressTarget,
};

/// CPU seconds of this process (user + system): the engine's own measure.
fn cpu_seconds() -> f64 {
    sandpack_dem::bench::process_cpu_seconds().unwrap_or(0.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let increments: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(50.0);
    let strain: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0.05);
    println!(
        "pressure_psi\tseed\tgrains\tramp\tconsolidation_steps\twall_s\tcpu_s\tporosity\tcoordination\tsigma_zz_pa\tsigma_lateral_pa\tubf\tpeak_q_pa\tstrain_at_peak\tev_end"
    );
    // `split` separates the two changes: the fixed ramp with calm, the adaptive one without.
    let split = args.get(3).is_some_and(|a| a == "split");
    let pressures: &[f64] = if split { &[50.0] } else { &[50.0, 400.0] };
    let variants: &[(&str, Ramp, u64)] = if split {
        &[
            ("fixed+calm10", Ramp::Fixed, 10),
            ("adaptive-nocalm", Ramp::THESIS, 0),
        ]
    } else {
        &[("fixed", Ramp::Fixed, 0), ("adaptive", Ramp::THESIS, 10)]
    };
    for &psi in pressures {
        let target = psi * 6894.757293168361;
        for seed in 1..=3u64 {
            let pack = dense_pack(Cell::Cylinder, 0.024, 0.036, seed);
            for &(name, ramp, calm) in variants {
                let kind = ProcedureKind::Triaxial;
                let (mut w, rig) = rigged(&pack, 0.5, 0.25, kind, Lateral::Membrane);
                let mut cfg = config(
                    kind,
                    Lateral::Membrane,
                    StressTarget::isotropic(target),
                    0.05,
                    strain,
                    MembraneScheme::Scaled,
                );
                cfg.consolidation.increment = target / increments;
                cfg.consolidation.increment_steps = 1000;
                cfg.consolidation.ramp = ramp;
                cfg.consolidation.calm_every = calm;
                cfg.consolidation.max_steps = 5_000_000;
                cfg.consolidation.unbalanced_force = 0.01;
                cfg.consolidation.servo.max_speed = 1.0;
                let mut proc = Procedure::new(cfg, &w, rig).unwrap();
                let mut sink = MemorySink::default();
                let (t0, c0) = (Instant::now(), cpu_seconds());
                while proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap()
                    != Progress::Consolidated
                {}
                let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
                let steps = proc.reference().unwrap().step;
                let row = proc.history_row(&w);
                while proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap() != Progress::Done
                {
                }
                let shear: Vec<_> = sink
                    .rows
                    .iter()
                    .filter(|r| r.stage != StageName::Consolidation)
                    .collect();
                let pk = shear
                    .iter()
                    .fold(
                        None::<&&sandpack_lab::history::HistoryRow>,
                        |a, r| match a {
                            Some(b) if b.deviatoric_stress >= r.deviatoric_stress => Some(b),
                            _ => Some(r),
                        },
                    )
                    .unwrap();
                let last = shear.last().unwrap();
                println!(
                    "{psi}\t{seed}\t{}\t{name}\t{steps}\t{wall:.1}\t{cpu:.1}\t{:.4}\t{:.3}\t{:.4e}\t{:.4e}\t{:.2e}\t{:.4e}\t{:.4}\t{:.4}",
                    pack.len(),
                    row.porosity,
                    row.coordination_number,
                    row.sigma_zz_platens,
                    row.sigma_xx_boundary,
                    row.unbalanced_force_ratio,
                    pk.deviatoric_stress,
                    pk.axial_strain,
                    last.volumetric_strain
                );
            }
        }
    }
}
