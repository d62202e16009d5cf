//! Time-step safety factor and density scaling against energy conservation and the macro
//! results, on a small dense cylinder (about 850 spheres) with the thesis's simplified
//! Hertz–Mindlin contacts (G 30 GPa, ν 0.064, μ 0.5), membrane at 50 psi, both platens at
//! 0.1 m/s to 4 % axial strain. For each setting: the step, the energy-ledger drift over the
//! shear (change of kinetic + elastic + dissipated − work, relative to the work put in), the
//! peak deviator and its strain, the volumetric strain at the end, the largest inertial
//! number, steps and wall/CPU time. One line per run, tab-separated.
//!
//!     cargo run --release -p sandpack-lab --example time_step

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{Cell, config, dense_pack};
use sandpack_dem::{ContactLaw, Elasticity, Material, TimeStep};
use sandpack_lab::history::StageName;
use sandpack_lab::membrane::MembraneScheme;
use sandpack_lab::procedure::{
    Lateral, MemorySink, Procedure, ProcedureKind, Progress, Rig, StressTarget, world_from_pack,
};

/// CPU seconds of this process (user + system): the engine's own measure.
fn cpu_seconds() -> f64 {
    sandpack_dem::bench::process_cpu_seconds().unwrap_or(0.0)
}

fn main() {
    let pack = dense_pack(Cell::Cylinder, 0.024, 0.036, 1);
    let elastic = Elasticity::Hertz {
        shear_modulus: 30e9,
        poisson: 0.064,
    };
    let target = 50.0 * 6894.757293168361;
    println!(
        "safety\tdensity_scaling\tdt_s\tshear_steps\tenergy_drift\tpeak_q_pa\tstrain_at_peak\tev_end\tmax_inertial\twall_s\tcpu_s"
    );
    for (safety, scaling) in [
        (0.2, 1.0),
        (0.3, 1.0),
        (0.4, 1.0),
        (0.5, 1.0),
        (0.2, 4.0),
        (0.2, 16.0),
    ] {
        let mut p = common::params();
        p.law = ContactLaw::SimplifiedHertzMindlin {
            wall_overlap_factor: 2.0,
        };
        p.time_step = TimeStep::Auto { safety };
        p.density_scaling = scaling;
        let mat = Material {
            density: 2650.0,
            elasticity: elastic,
            friction: 0.5,
        };
        let mut w = world_from_pack(&pack, p, mat).unwrap();
        let kind = ProcedureKind::Triaxial;
        let rig = Rig::install(&mut w, kind, Lateral::Membrane, elastic, 0.25).unwrap();
        let mut cfg = config(
            kind,
            Lateral::Membrane,
            StressTarget::isotropic(target),
            0.1,
            0.04,
            MembraneScheme::Scaled,
        );
        cfg.consolidation.servo.max_speed = 1.0;
        cfg.consolidation.max_steps = 2_000_000;
        let mut proc = Procedure::new(cfg, &w, rig).unwrap();
        let mut sink = MemorySink::default();
        while proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap() != Progress::Consolidated
        {
        }
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let (e0, s0) = (w.energy(), w.step);
        while proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap() != Progress::Done {}
        let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
        let e1 = w.energy();
        let work = (e1.wall_work - e0.wall_work)
            + (e1.external_work - e0.external_work)
            + (e1.gravity_work - e0.gravity_work);
        let drift = (e1.total() - e0.total()) / work.abs().max(f64::MIN_POSITIVE);
        let shear: Vec<_> = sink
            .rows
            .iter()
            .filter(|r| r.stage != StageName::Consolidation)
            .collect();
        let mut pk = shear[0];
        for r in &shear {
            if r.deviatoric_stress > pk.deviatoric_stress {
                pk = r;
            }
        }
        let imax = shear.iter().map(|r| r.inertial_number).fold(0.0, f64::max);
        println!(
            "{safety}\t{scaling}\t{:.4e}\t{}\t{drift:.3e}\t{:.4e}\t{:.4}\t{:.4}\t{imax:.2e}\t{wall:.1}\t{cpu:.1}",
            w.dt,
            w.step - s0,
            pk.deviatoric_stress,
            pk.axial_strain,
            shear.last().unwrap().volumetric_strain,
        );
    }
}
