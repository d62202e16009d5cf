//! Procedures end to end on small dense packs (~1000 spheres).
//!
//! - Oedometer (thesis 2.3.2): rigid cylinder, platens at constant speed. Closed forms: the
//!   lateral strain is zero (rigid wall; the widths method, a mean outer radius over a ring
//!   re-selected every few steps, resolves it to about 3e-3 ≈ r̄/(30 R̄) here);
//!   the axial stress rises monotonically with strain (confined compression has no
//!   softening; 2 % slack for stress noise); K₀ = σh/σv lies between 0.3 and 0.7 for μ = 0.5
//!   (Jáky K₀ = 1 − sin φ with φ ≈ 20–35° for frictional sphere packs; the loose bound covers
//!   the elastic start).
//! - Triaxial (2.3.3) of a dense pack with μ = 0.75 and spin curbing CRF = 10 (thesis Table 3.2)
//!   at σ₃ = 100 kPa: a peak deviator, post-peak
//!   softening (final q below 95 % of the peak) and dilation (volumetric strain negative at the
//!   end, compression positive). Shape properties of dense granular media, not numbers.
//! - Determinism: the same run twice gives the same bits (history rows and world checkpoint);
//!   a run killed mid-consolidation and mid-shear, restored from the world checkpoint plus the
//!   procedure bytes, gives the same bits as the uninterrupted run.
//! - True triaxial (2.3.4): cuboid with σyy = 3σxx; the specimen bulges more along the minor
//!   stress, so the lateral (compression-positive) strain εxx is below εyy.

mod common;

use std::sync::OnceLock;

use common::{Cell, config, dense_pack, rigged};
use sandpack_dem::World;
use sandpack_lab::history::HistoryRow;
use sandpack_lab::membrane::MembraneScheme;
use sandpack_lab::procedure::{
    Lateral, MemorySink, Procedure, ProcedureKind, Progress, StressTarget,
};
use sandpack_pack::Pack;

fn cylinder() -> &'static Pack {
    static PACK: OnceLock<Pack> = OnceLock::new();
    PACK.get_or_init(|| dense_pack(Cell::Cylinder, 0.024, 0.036, 3))
}

fn run_to_end(proc: &mut Procedure, w: &mut World, sink: &mut MemorySink) {
    run_with(proc, w, sink, &mut [])
}

fn run_with(
    proc: &mut Procedure,
    w: &mut World,
    sink: &mut MemorySink,
    extra: &mut [&mut dyn sandpack_dem::Controller],
) {
    loop {
        match proc.advance(w, u64::MAX, extra, sink).unwrap() {
            Progress::Done => return,
            Progress::Consolidated | Progress::Running => {}
        }
    }
}

#[test]
fn oedometer_k0_and_monotone_curve() {
    let (mut w, rig) = rigged(
        cylinder(),
        0.5,
        0.25,
        ProcedureKind::Oedometer,
        Lateral::RigidWall,
    );
    let cfg = config(
        ProcedureKind::Oedometer,
        Lateral::RigidWall,
        StressTarget::isotropic(2e4),
        0.005,
        0.01,
        MembraneScheme::Scaled,
    );
    let mut proc = Procedure::new(cfg, &w, rig).unwrap();
    let mut sink = MemorySink::default();
    run_to_end(&mut proc, &mut w, &mut sink);
    let shear: Vec<&HistoryRow> = sink
        .rows
        .iter()
        .filter(|r| r.stage != sandpack_lab::history::StageName::Consolidation)
        .collect();
    assert!(shear.len() > 20);
    let last = shear.last().unwrap();
    let k0 = last.sigma_xx_boundary / last.sigma_zz_platens;
    eprintln!(
        "oedometer: ε_a {:.4}, σv {:.4e}, σh {:.4e}, K0 {k0:.3}, ε_xx {:.2e}, ε_yy {:.2e}",
        last.axial_strain,
        last.sigma_zz_platens,
        last.sigma_xx_boundary,
        last.strain_xx,
        last.strain_yy
    );
    let peak = shear.iter().map(|r| r.sigma_zz_platens).fold(0.0, f64::max);
    let mut running = 0.0f64;
    for r in &shear {
        assert!(
            r.strain_xx.abs() < 3e-3 && r.strain_yy.abs() < 3e-3,
            "lateral strain {} {}",
            r.strain_xx,
            r.strain_yy
        );
        assert!(
            r.sigma_zz_platens >= running - 0.02 * peak,
            "σv fell from {running} to {} at ε {}",
            r.sigma_zz_platens,
            r.axial_strain
        );
        running = running.max(r.sigma_zz_platens);
    }
    assert!(
        last.sigma_zz_platens > 5.0 * 2e4,
        "the oedometer stiffened: {}",
        last.sigma_zz_platens
    );
    assert!((0.3..=0.7).contains(&k0), "K0 = {k0}");
}

fn triaxial(strain: f64) -> (Procedure, World) {
    let (w, rig) = rigged(
        cylinder(),
        0.75,
        0.25,
        ProcedureKind::Triaxial,
        Lateral::Membrane,
    );
    let mut cfg = config(
        ProcedureKind::Triaxial,
        Lateral::Membrane,
        StressTarget::isotropic(1e5),
        0.02,
        strain,
        MembraneScheme::Scaled,
    );
    cfg.output.snapshot_strains = [0.02, 0.04, 0.06, 0.08, 0.10]
        .into_iter()
        .filter(|&e| e <= strain)
        .collect();
    (Procedure::new(cfg, &w, rig).unwrap(), w)
}

#[test]
fn triaxial_peak_softening_dilation() {
    let (mut proc, mut w) = triaxial(0.10);
    let mut sink = MemorySink::default();
    // The thesis's spin curbing (CRF = 10, Table 3.2) as an extra controller.
    let mut curb = sandpack_dem::spin_curb::SpinCurb::new(10).unwrap();
    run_with(&mut proc, &mut w, &mut sink, &mut [&mut curb]);
    let shear: Vec<&HistoryRow> = sink
        .rows
        .iter()
        .filter(|r| r.stage != sandpack_lab::history::StageName::Consolidation)
        .collect();
    let (ipk, pk) = shear
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r.deviatoric_stress))
        .fold((0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
    let last = shear.last().unwrap();
    let ev_min = shear
        .iter()
        .map(|r| r.volumetric_strain)
        .fold(f64::MIN, f64::max);
    eprintln!(
        "triaxial: peak q = {:.4e} Pa ({:.3} σ3) at ε_a = {:.4}; final q = {:.4e} at {:.4}; max contraction ε_v = {:.4}, final ε_v = {:.4}; I_final = {:.2e}",
        pk,
        pk / 1e5,
        shear[ipk].axial_strain,
        last.deviatoric_stress,
        last.axial_strain,
        ev_min,
        last.volumetric_strain,
        last.inertial_number
    );
    assert!(pk > 1e5, "peak deviator {pk}");
    assert!(ipk < shear.len() - 5, "the peak is not at the end");
    assert!(
        last.deviatoric_stress < 0.95 * pk,
        "no softening: final {} vs peak {pk}",
        last.deviatoric_stress
    );
    assert!(
        last.volumetric_strain < 0.0,
        "no dilation: ε_v = {}",
        last.volumetric_strain
    );
    assert!(last.axial_strain >= 0.10 - 1e-9);
    // Snapshots at 2, 4, …, 10 %: each taken at the first step past its strain.
    let got: Vec<f64> = sink.snapshots.iter().map(|s| s.axial_strain).collect();
    assert_eq!(got.len(), 5, "{got:?}");
    for (s, want) in sink.snapshots.iter().zip([0.02, 0.04, 0.06, 0.08, 0.10]) {
        assert!(
            s.axial_strain >= want - 1e-12 && s.axial_strain < want + 1e-4,
            "{} for {want}",
            s.axial_strain
        );
        assert_eq!(s.pack.len(), cylinder().len());
        assert!(!s.contacts.is_empty());
    }
}

fn bits(rows: &[HistoryRow]) -> Vec<u64> {
    rows.iter()
        .flat_map(|r| {
            [
                r.step,
                r.sigma_zz_platens.to_bits(),
                r.volumetric_strain.to_bits(),
                r.sigma_xx_interior.to_bits(),
                r.kinetic_energy.to_bits(),
            ]
        })
        .collect()
}

#[test]
fn same_run_twice_and_killed_resumed_give_same_bits() {
    let strain = 0.01;
    let (mut p1, mut w1) = triaxial(strain);
    let mut s1 = MemorySink::default();
    run_to_end(&mut p1, &mut w1, &mut s1);

    let (mut p2, mut w2) = triaxial(strain);
    let mut s2 = MemorySink::default();
    run_to_end(&mut p2, &mut w2, &mut s2);
    assert_eq!(bits(&s1.rows), bits(&s2.rows));
    assert_eq!(w1.to_checkpoint(), w2.to_checkpoint());

    // Killed twice: once during consolidation (step 700), once during shear.
    let (mut p3, mut w3) = triaxial(strain);
    let mut s3 = MemorySink::default();
    let mut kills = 0;
    loop {
        let budget = if kills < 2 { 700 } else { u64::MAX };
        let progress = p3.advance(&mut w3, budget, &mut [], &mut s3).unwrap();
        if progress == Progress::Done {
            break;
        }
        if progress == Progress::Running && kills < 2 {
            let (wb, pb) = (w3.to_checkpoint(), p3.to_bytes());
            drop(w3);
            w3 = World::from_checkpoint(&wb).unwrap();
            p3 = Procedure::from_bytes(&pb).unwrap();
            kills += 1;
            if kills == 1 {
                // Second kill once the shear has started.
                while p3.stage != sandpack_lab::procedure::Stage::Shear {
                    p3.advance(&mut w3, 100, &mut [], &mut s3).unwrap();
                }
            }
        }
    }
    assert_eq!(kills, 2);
    assert_eq!(bits(&s1.rows), bits(&s3.rows));
    assert_eq!(w1.to_checkpoint(), w3.to_checkpoint());
}

#[test]
fn true_triaxial_bulges_along_the_minor_stress() {
    let t = StressTarget {
        xx: 5e4,
        yy: 1.5e5,
        zz: 1.5e5,
    };
    let pack = dense_pack(Cell::Cuboid, 0.022, 0.033, 4);
    let (mut w, rig) = rigged(
        &pack,
        0.5,
        0.25,
        ProcedureKind::TrueTriaxial,
        Lateral::Membrane,
    );
    let cfg = config(
        ProcedureKind::TrueTriaxial,
        Lateral::Membrane,
        t,
        0.02,
        0.04,
        MembraneScheme::Scaled,
    );
    let mut proc = Procedure::new(cfg, &w, rig).unwrap();
    let mut sink = MemorySink::default();
    run_to_end(&mut proc, &mut w, &mut sink);
    let last = sink.rows.last().unwrap();
    eprintln!(
        "true triaxial: ε_a {:.4}, ε_xx {:.4}, ε_yy {:.4}, ε_v {:.4}, q {:.4e}",
        last.axial_strain,
        last.strain_xx,
        last.strain_yy,
        last.volumetric_strain,
        last.deviatoric_stress
    );
    assert!(
        last.strain_xx < last.strain_yy,
        "ε_xx {} should be below ε_yy {}",
        last.strain_xx,
        last.strain_yy
    );
    assert!(last.strain_xx < 0.0, "the specimen expands along x");
}
