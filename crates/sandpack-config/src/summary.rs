//! The summary printed before a run: the resolved experiment in SI, and the contact
//! constants as the engine computes them (`sandpack_dem::law::pair_const`), so what is
//! printed is what the engine will use. The time step is printed by the runner from the
//! engine itself (`World::dt`, `World::critical_dt`) once the specimen exists.

use sandpack_dem::law::pair_const;
use sandpack_lab::experiment::Experiment;

/// A printable summary of the resolved parameters.
pub fn summary(exp: &Experiment) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let (rmin, rmax) = exp.radius_range();
    let _ = writeln!(
        s,
        "experiment {}: {:?}, lateral {:?}",
        exp.name, exp.procedure.kind, exp.procedure.lateral
    );
    if let Some(imp) = &exp.specimen.import {
        let _ = writeln!(
            s,
            "  specimen {:?}, imported from {} (unit {} m{}{})",
            exp.specimen.geometry,
            imp.pack,
            imp.unit,
            imp.format
                .as_deref()
                .map_or(String::new(), |f| format!(", format {f}")),
            imp.walls
                .as_deref()
                .map_or(String::new(), |w| format!(", walls {w}"))
        );
    } else {
        let _ = writeln!(
            s,
            "  specimen {:?}, porosity {:.3}, seed {}",
            exp.specimen.geometry, exp.specimen.porosity, exp.specimen.seed
        );
        let _ = writeln!(
            s,
            "  grains: radius {:.4e} – {:.4e} m, about {:.0} particles",
            rmin,
            rmax,
            exp.particle_estimate()
        );
    }
    let _ = writeln!(s, "  contact {:?}", exp.material.elastic);
    // What the engine will compute from these values: the pair constants of two grains and
    // of a grain and a wall.
    let sim = exp.sim_params();
    let grain = exp.material();
    let wall = exp.wall_elasticity();
    let mu = grain.friction;
    let grains = pair_const(
        &sim.law,
        &sim.viscous,
        &grain.elasticity,
        &grain.elasticity,
        mu,
        mu,
        false,
    );
    let walls = pair_const(
        &sim.law,
        &sim.viscous,
        &grain.elasticity,
        &wall,
        mu,
        exp.material.wall_friction,
        true,
    );
    let _ = writeln!(
        s,
        "  engine pair constants: grain–grain {:?}, μ {}; grain–wall {:?}, μ {}",
        grains.law, grains.mu, walls.law, walls.mu
    );
    let _ = writeln!(
        s,
        "  friction {} (walls {}), local damping {}, density {} kg/m3 × scaling {}, time step {} × the engine's critical step",
        exp.material.friction,
        exp.material.wall_friction,
        exp.material.local_damping,
        exp.material.density,
        exp.material.density_scaling,
        exp.material.time_step_safety
    );
    let t = exp.procedure.consolidation.target;
    let _ = writeln!(
        s,
        "  consolidation to σxx {:.4e}, σyy {:.4e}, σzz {:.4e} Pa, {}, tolerance {} %",
        t.xx,
        t.yy,
        t.zz,
        exp.procedure.consolidation.describe_ramp(),
        exp.procedure.consolidation.tolerance * 100.0
    );
    let _ = writeln!(
        s,
        "  shear to {} % at {:.4e} m/s per platen; snapshots at {:?}",
        exp.procedure.shear.axial_strain * 100.0,
        exp.platen_speed(),
        exp.procedure.output.snapshot_strains
    );
    let m = &exp.procedure.membrane;
    let _ = writeln!(
        s,
        "  membrane {:?}, σ_bp {:?} used {:?}, refresh every {} steps",
        m.scheme, m.correction, m.correction_use, m.refresh_interval
    );
    if let Some(b) = &exp.bonds {
        let _ = writeln!(s, "  parallel bonds {b:?}");
    }
    let _ = writeln!(s, "  rolling {:?}", exp.rolling);
    s
}
