//! Servo-controlled platens and walls (docs/physics.md §7).
//!
//! Scenario 1: a cylinder (~1000 spheres, μ = 0.5) consolidated isotropically to P = 100 kPa
//! with the membrane and servo platens. Closed form: the servo drives the platen stress to its
//! target, so at the end |σzz − P| < tolerance · P (5 %, the thesis's `sig_tol`); and when the
//! servo stops with the platens held still, static equilibrium of an isotropically loaded
//! specimen keeps σzz equal to the membrane pressure. Tolerance 5 %: the pack relaxes a little
//! once the servo stops (creep of sliding contacts), a fraction of a per cent here.
//! Scenario 2: a cuboid with four servo-controlled lateral walls and servo platens, consolidated
//! to σxx = 50, σyy = 100, σzz = 150 kPa: every wall stress within 5 % of its target.

mod common;

use common::{Cell, config, dense_pack, rigged};
use sandpack_lab::membrane::MembraneScheme;
use sandpack_lab::procedure::{
    LabError, Lateral, MemorySink, Procedure, ProcedureKind, Progress, StressTarget,
};
use sandpack_lab::servo::wall_normal_force;

#[test]
fn consolidation_reaches_target_and_holds_after_servo_stops() {
    let p = 1e5;
    let pack = dense_pack(Cell::Cylinder, 0.024, 0.036, 5);
    let (mut w, rig) = rigged(&pack, 0.5, 0.25, ProcedureKind::Triaxial, Lateral::Membrane);
    let cfg = config(
        ProcedureKind::Triaxial,
        Lateral::Membrane,
        StressTarget::isotropic(p),
        0.02,
        0.02,
        MembraneScheme::Scaled,
    );
    let mut proc = Procedure::new(cfg, &w, rig).unwrap();
    let mut sink = MemorySink::default();
    assert_eq!(
        proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap(),
        Progress::Consolidated
    );
    let row = proc.history_row(&w);
    eprintln!(
        "consolidated at step {}: σzz/P = {:.4}, ubf = {:.4}",
        w.step,
        row.sigma_zz_platens / p,
        row.unbalanced_force_ratio
    );
    assert!((row.sigma_zz_platens / p - 1.0).abs() < 0.05);
    assert!(row.unbalanced_force_ratio < 0.02);
    // The ramp went up in increments: the platen stress in the first history rows is well
    // below the target.
    assert!(
        sink.rows[2].sigma_zz_platens < 0.5 * p,
        "{}",
        sink.rows[2].sigma_zz_platens
    );

    // Servo off, platens still: σzz stays at the membrane stress.
    let mut membrane = proc.membrane().unwrap().clone();
    for i in [proc.rig.bottom, proc.rig.top] {
        w.walls[i].velocity = sandpack_dem::DVec3::ZERO;
    }
    let requested = membrane.requested_stress()[0];
    w.run(3000, &mut [&mut membrane]).unwrap();
    let area = membrane.widths().cross_section(membrane.shape);
    let szz = 0.5
        * (wall_normal_force(&w.walls[proc.rig.bottom])
            + wall_normal_force(&w.walls[proc.rig.top]))
        / area;
    eprintln!(
        "after 3000 servo-free steps: σzz / σ_membrane = {:.4}",
        szz / requested
    );
    assert!((szz / requested - 1.0).abs() < 0.05);
}

/// The cuboid of scenarios 2 and 3: four servo walls and servo platens toward `t`, grains of
/// friction `friction` (walls 0.25).
fn servo_cuboid(t: StressTarget, friction: f64) -> (sandpack_dem::World, Procedure) {
    let pack = dense_pack(Cell::Cuboid, 0.020, 0.030, 6);
    let (w, rig) = rigged(
        &pack,
        friction,
        0.25,
        ProcedureKind::TrueTriaxial,
        Lateral::ServoWalls,
    );
    let cfg = config(
        ProcedureKind::TrueTriaxial,
        Lateral::ServoWalls,
        t,
        0.02,
        0.02,
        MembraneScheme::Scaled,
    );
    let proc = Procedure::new(cfg, &w, rig).unwrap();
    (w, proc)
}

#[test]
fn servo_walls_reach_an_anisotropic_target() {
    let t = StressTarget {
        xx: 5e4,
        yy: 1e5,
        zz: 1.5e5,
    };
    let (mut w, mut proc) = servo_cuboid(t, 0.5);
    let mut sink = MemorySink::default();
    assert_eq!(
        proc.advance(&mut w, u64::MAX, &mut [], &mut sink).unwrap(),
        Progress::Consolidated
    );
    let m = proc.measure(&w);
    let szz = 0.5 * (m.platens[0] + m.platens[1]);
    eprintln!(
        "servo walls: σxx {:.4e} σyy {:.4e} σzz {:.4e}",
        m.lateral[0], m.lateral[1], szz
    );
    for (got, want) in [(m.lateral[0], t.xx), (m.lateral[1], t.yy), (szz, t.zz)] {
        assert!((got / want - 1.0).abs() < 0.05, "{got} vs {want}");
    }
}

/// Scenario 3: the same cuboid asked for σyy = σzz = 15 σxx with grain friction 0.3. A
/// cohesionless frictional pack carries at most (1 + sin φ)/(1 − sin φ) ≈ 2–3 for its
/// friction angle φ of 20–30°, so at 15 it cannot settle: it flows along x. The consolidation
/// must say so once the strain since the last increment passes the limit (5 %), long before
/// `max_steps`, instead of running to it.
#[test]
fn a_target_beyond_the_specimens_strength_stops_as_flow_not_at_max_steps() {
    let t = StressTarget {
        xx: 1e4,
        yy: 1.5e5,
        zz: 1.5e5,
    };
    let (mut w, mut proc) = servo_cuboid(t, 0.3);
    let max_steps = proc.config.consolidation.max_steps;
    let mut sink = MemorySink::default();
    let err = proc
        .advance(&mut w, u64::MAX, &mut [], &mut sink)
        .unwrap_err();
    let text = err.to_string();
    eprintln!("stopped at step {}: {text}", w.step);
    assert!(
        text.contains("consolidation.max_strain_after_ramp") && text.contains("along x"),
        "{text}"
    );
    match err {
        LabError::FlowsUnderTarget {
            axis,
            strain_pct,
            limit_pct,
            ratio,
            ..
        } => {
            assert_eq!(axis, "x", "the pack flows along its least stress");
            assert!(strain_pct > limit_pct && limit_pct == 5.0);
            assert!((ratio - 15.0).abs() < 1e-9);
        }
        other => panic!("expected FlowsUnderTarget, got {other}"),
    }
    assert!(w.step < max_steps, "{} steps", w.step);
}
