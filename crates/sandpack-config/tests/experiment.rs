//! Experiment files: the shipped examples resolve, and bad files are refused with a message
//! that names the key, the value and what is allowed.
//!
//! Closed forms: unit conversions (50 psi = 344,737.86 Pa, 0.45 in = 11.43 mm); the thesis's
//! Medium Ottawa specimen (0.30 × 0.45 in, porosity 0.40) holds about 16,850 grains (thesis
//! Table 2.1); tolerance 1 % because the table rounds its bin volumes.

use sandpack_config::{Experiment, ExperimentError, from_toml};
use sandpack_lab::membrane::MembraneScheme;
use sandpack_lab::procedure::{Lateral, Loading, ProcedureKind};

fn examples() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

const MINIMAL: &str = r#"
procedure = "triaxial"
[specimen]
geometry = { shape = "cylinder", diameter = "0.30 in", height = "0.45 in" }
porosity = 0.40
distribution = "medium-ottawa"
[material]
contact = "hertz-mindlin"
shear_modulus = "30 GPa"
poisson = 0.064
density = "2650 kg/m3"
friction = 0.75
wall_friction = 0.25
[consolidation]
confining = "50 psi"
[shear]
rate = "0.1 m/s"
axial_strain = "10 %"
"#;

fn err(text: &str) -> String {
    match from_toml(text) {
        Ok(_) => panic!("accepted a bad file:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_examples_resolve() {
    let mut n = 0;
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let e = from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let summary = sandpack_config::summary(&e);
            eprintln!("{}\n{summary}", path.display());
            assert!(summary.contains("critical step"));
            n += 1;
        }
    }
    assert!(n >= 5, "expected the five shipped examples, found {n}");
}

#[test]
fn minimal_file_gets_thesis_defaults_in_si() {
    let e = from_toml(MINIMAL).unwrap();
    let c = &e.procedure.consolidation;
    assert!((c.target.xx - 344_737.86).abs() < 0.01);
    assert_eq!(c.target.xx, c.target.zz);
    assert_eq!(c.increment, 3447.0);
    assert_eq!(c.increment_steps, 1000);
    assert_eq!(c.tolerance, 0.05);
    assert_eq!(e.procedure.kind, ProcedureKind::Triaxial);
    assert_eq!(e.procedure.lateral, Lateral::Membrane);
    assert_eq!(e.procedure.membrane.scheme, MembraneScheme::Scaled);
    assert_eq!(e.procedure.shear.loading, Loading::PlatenSpeed(0.1));
    assert!((e.procedure.shear.axial_strain - 0.1).abs() < 1e-15);
    assert_eq!(
        e.procedure.output.snapshot_strains,
        vec![0.02, 0.04, 0.06, 0.08, 0.10]
    );
    let n = e.particle_estimate();
    assert!((n - 16_852.0).abs() < 0.01 * 16_852.0, "{n}");
    // The ramp: ⌈344,738 / 3,447⌉ = 101 increments of 1000 steps; the shear stage at a
    // 2.2e-8 s step: ε H / (2 v Δt) = 0.1 × 11.43 mm / (2 × 0.1 m/s × 2.2e-8 s) ≈ 259,773.
    let (steps_ramp, steps_shear) = e.expected_steps(2.2e-8);
    assert_eq!(steps_ramp, 101 * 1000);
    assert!(
        (steps_shear as f64 / 259_773.0 - 1.0).abs() < 1e-4,
        "{steps_shear}"
    );
}

#[test]
fn resolved_experiment_round_trips_through_toml() {
    // The runner writes the resolved experiment beside the results; it must read back equal.
    let e =
        from_toml(&std::fs::read_to_string(examples().join("thesis-cuboid-case2.toml")).unwrap())
            .unwrap();
    let text = toml::to_string(&e).unwrap();
    let back: Experiment = toml::from_str(&text).unwrap();
    assert_eq!(back, e);
}

#[test]
fn permeability_is_on_unless_switched_off() {
    let on = from_toml(MINIMAL).unwrap();
    let p = on
        .permeability
        .expect("no [permeability] table means the defaults");
    assert_eq!(p.control_radius, 12.0);
    let off = from_toml(&format!("{MINIMAL}[permeability]\nenabled = false\n")).unwrap();
    assert!(off.permeability.is_none());
    let r = from_toml(&format!("{MINIMAL}[permeability]\ncontrol_radius = 8\n")).unwrap();
    assert_eq!(r.permeability.unwrap().control_radius, 8.0);
}

/// `permeability.viscosity` is a viscosity: "1 mPa s" is water's 1e-3 Pa s, a pressure is
/// refused by name.
#[test]
fn viscosity_is_a_viscosity() {
    for written in ["1 mPa s", "1 mPa.s", "0.001 Pa s", "1 cP"] {
        let e = from_toml(&format!(
            "{MINIMAL}[permeability]\nconductance = \"poiseuille\"\nviscosity = \"{written}\"\n"
        ))
        .unwrap_or_else(|e| panic!("{written}: {e}"));
        let mu = e.permeability.unwrap().viscosity;
        assert!((mu - 1e-3).abs() < 1e-15, "{written}: {mu}");
    }
    let m = err(&format!("{MINIMAL}[permeability]\nviscosity = \"1 kPa\"\n"));
    assert!(m.contains("permeability.viscosity"), "{m}");
}

#[test]
fn permeability_uncertainty_keys() {
    use sandpack_lab::experiment::{K0Key, SolverKey, SpheresKey};
    let d = from_toml(MINIMAL).unwrap().permeability.unwrap();
    assert_eq!(
        (d.k0, d.spheres, d.bootstrap, d.seed, d.solver),
        (
            K0Key::PerDirection,
            SpheresKey::Centre6,
            200,
            1,
            SolverKey::SharedPcg
        )
    );
    let p = from_toml(&format!(
        "{MINIMAL}[permeability]\nk0 = \"scalar\"\nspheres = \"centre+8\"\nbootstrap = 0\nseed = 7\nsolver = \"cholesky\"\nconductance = \"area-hydraulic-radius\"\n"
    ))
    .unwrap()
    .permeability
    .unwrap();
    assert_eq!(
        (p.k0, p.spheres, p.bootstrap, p.seed, p.solver),
        (
            K0Key::Scalar,
            SpheresKey::Centre8,
            0,
            7,
            SolverKey::Cholesky
        )
    );
    let none = from_toml(&format!("{MINIMAL}[permeability]\nspheres = \"none\"\n")).unwrap();
    assert_eq!(none.permeability.unwrap().spheres, SpheresKey::None);
    let m = err(&format!("{MINIMAL}[permeability]\nbootstrap = 1000000\n"));
    assert!(
        m.contains("permeability.bootstrap") && m.contains("100000"),
        "{m}"
    );
    let m = err(&format!(
        "{MINIMAL}[permeability]\nspheres = \"centre+5\"\n"
    ));
    assert!(m.contains("centre+6"), "{m}");
}

#[test]
fn strain_rate_is_accepted() {
    let e = from_toml(&MINIMAL.replace("\"0.1 m/s\"", "\"0.5 /s\"")).unwrap();
    assert_eq!(e.procedure.shear.loading, Loading::StrainRate(0.5));
    assert!((e.platen_speed() - 0.5 * 0.01143 / 2.0).abs() < 1e-12);
}

#[test]
fn unknown_key_is_named() {
    let m = err(&MINIMAL.replace("friction = 0.75", "friction = 0.75\nfrictoin = 0.5"));
    assert!(m.contains("frictoin"), "{m}");
}

#[test]
fn missing_field_is_named() {
    let m = err(&MINIMAL.replace("density = \"2650 kg/m3\"\n", ""));
    assert!(m.contains("density"), "{m}");
}

#[test]
fn misspelt_unit_lists_the_allowed_units() {
    let m = err(&MINIMAL.replace("\"50 psi\"", "\"50 psu\""));
    assert!(
        m.contains("consolidation.confining")
            && m.contains("psu")
            && m.contains("psi")
            && m.contains("kPa"),
        "{m}"
    );
}

#[test]
fn negative_pressure_is_refused() {
    let m = err(&MINIMAL.replace("\"50 psi\"", "\"-50 psi\""));
    assert!(
        m.contains("consolidation.confining") && m.contains("out of range") && m.contains("> 0"),
        "{m}"
    );
}

#[test]
fn strain_target_above_half_is_refused() {
    let m = err(&MINIMAL.replace("\"10 %\"", "\"60 %\""));
    assert!(
        m.contains("shear.axial_strain") && m.contains("60 %") && m.contains("0.5"),
        "{m}"
    );
}

#[test]
fn unknown_choice_lists_the_choices() {
    let m = err(&MINIMAL.replace("procedure = \"triaxial\"", "procedure = \"triax\""));
    assert!(
        m.contains("triax") && m.contains("true-triaxial") && m.contains("oedometer"),
        "{m}"
    );
}

#[test]
fn dimensional_number_without_unit_is_refused() {
    let m = err(&MINIMAL.replace("\"30 GPa\"", "30e9"));
    assert!(
        m.contains("material.shear_modulus") && m.contains("needs a unit"),
        "{m}"
    );
}

#[test]
fn anisotropic_cylinder_and_wrong_lateral_are_refused() {
    let m = err(&MINIMAL.replace(
        "confining = \"50 psi\"",
        "confining = \"50 psi\"\nsigma_yy = \"150 psi\"",
    ));
    assert!(m.contains("sigma_yy"), "{m}");
    let m = err(&MINIMAL.replace(
        "procedure = \"triaxial\"",
        "procedure = \"triaxial\"\nlateral = \"servo-walls\"",
    ));
    assert!(m.contains("lateral"), "{m}");
}

#[test]
fn errors_are_typed() {
    assert!(matches!(
        from_toml("procedure = 3"),
        Err(ExperimentError::Syntax(_))
    ));
    assert!(matches!(
        from_toml(&MINIMAL.replace("porosity = 0.40", "porosity = 0.9")),
        Err(ExperimentError::Invalid { key, .. }) if key == "specimen.porosity"
    ));
}

#[test]
fn floaters_are_read_range_checked_and_round_trip() {
    // `[specimen] floaters = { ... }`: absent = no removal; a gap of "2 %" is 0.02 of the
    // smaller radius; defaults fill the rest (4 contacts, walls counted); a gap above 100 %
    // is refused with the key named; the resolved value survives the TOML round trip.
    let e = from_toml(MINIMAL).unwrap();
    assert_eq!(e.floater_params(), None);
    let with = MINIMAL.replace(
        "distribution = \"medium-ottawa\"",
        "distribution = \"medium-ottawa\"\nfloaters = { gap = \"2 %\" }",
    );
    let e = from_toml(&with).unwrap();
    let f = e.floater_params().unwrap();
    assert_eq!((f.min_contacts, f.count_walls), (4, true));
    assert!((f.gap - 0.02).abs() < 1e-15);
    let back: Experiment = toml::from_str(&toml::to_string(&e).unwrap()).unwrap();
    assert_eq!(back.floater_params(), Some(f));
    let bad = with.replace("\"2 %\"", "\"150 %\"");
    let msg = err(&bad);
    assert!(msg.contains("specimen.floaters.gap"), "{msg}");
    let bad = with.replace("gap = \"2 %\"", "min_contacts = 40");
    let msg = err(&bad);
    assert!(msg.contains("specimen.floaters.min_contacts"), "{msg}");
}

#[test]
fn quantities_go_through_the_project_unit_parser() {
    // One parser for the project (sandpack_units): a value reads exactly as that parser
    // reads it, and its units are the ones offered: "0.5 atm" is 50,662.5 Pa (1 atm =
    // 101,325 Pa by definition); "50 psi" is bit-identical to the shared parser's value.
    use sandpack_units::{Dimension, parse_quantity};
    let e = from_toml(&MINIMAL.replace("\"50 psi\"", "\"0.5 atm\"")).unwrap();
    assert_eq!(e.procedure.consolidation.target.xx, 0.5 * 101_325.0);
    let e = from_toml(MINIMAL).unwrap();
    assert_eq!(
        e.procedure.consolidation.target.xx,
        parse_quantity("50 psi", Dimension::Pressure).unwrap()
    );
    let m = err(&MINIMAL.replace("\"50 psi\"", "\"50 psu\""));
    assert!(m.contains("atm"), "{m}");
}

#[test]
fn ratios_take_percentages_and_viscosity_takes_its_units() {
    let e = from_toml(&MINIMAL.replace("porosity = 0.40", "porosity = \"40 %\"")).unwrap();
    assert!((e.specimen.porosity - 0.40).abs() < 1e-15);
    let e = from_toml(&format!(
        "{MINIMAL}[permeability]\nconductance = \"poiseuille\"\nviscosity = \"1 mPa s\"\n"
    ))
    .unwrap();
    assert!((e.permeability.unwrap().viscosity - 1e-3).abs() < 1e-18);
    let msg = err(&format!("{MINIMAL}[permeability]\nviscosity = \"1 Pa\"\n"));
    assert!(msg.contains("permeability.viscosity"), "{msg}");
}

#[test]
fn keys_of_another_contact_law_are_refused_by_name() {
    let msg = err(&MINIMAL.replace("poisson = 0.064", "poisson = 0.064\nkn = \"1 MN/m\""));
    assert!(
        msg.contains("material.kn") && msg.contains("not used by contact = \"hertz-mindlin\""),
        "{msg}"
    );
    let full = MINIMAL.replace("\"hertz-mindlin\"", "\"full-hertz-mindlin\"");
    let msg = err(&full.replace(
        "poisson = 0.064",
        "poisson = 0.064\nwall_overlap_factor = 1",
    ));
    assert!(msg.contains("material.wall_overlap_factor"), "{msg}");
}

#[test]
fn range_table_is_well_formed() {
    use sandpack_config::keys;
    let mut names: Vec<&str> = keys::ALL.iter().map(|k| k.name).collect();
    for k in keys::ALL {
        assert!(k.lo < k.hi, "{}: empty range", k.name);
        assert!(k.name.contains('.'), "{}: keys are section.key", k.name);
    }
    names.sort_unstable();
    let n = names.len();
    names.dedup();
    assert_eq!(names.len(), n, "a key is listed twice");
}

#[test]
fn random_close_packing_of_equal_spheres_is_the_classic_value() {
    use sandpack_lab::gsd::random_close_porosity;
    // Monodisperse: φ_rcp = 0.634, porosity 0.366 (Desmond & Weeks 2014, δ = 0).
    assert!((random_close_porosity(&[(1e-3, 1.0)]) - 0.366).abs() < 1e-12);
    // A wider distribution packs denser.
    let wide = random_close_porosity(&[(1e-4, 0.5), (1e-3, 0.5)]);
    assert!(wide < 0.366, "{wide}");
}

#[test]
fn syntax_errors_name_the_line_and_cut_it() {
    let long = format!("name = \"{}\" x\n{MINIMAL}", "a".repeat(100_000));
    let msg = err(&long);
    assert!(
        msg.contains("line 1") && msg.len() < 1000,
        "{} bytes: {}",
        msg.len(),
        &msg[..200.min(msg.len())]
    );
    let msg = err(&MINIMAL.replace(
        "geometry = { shape = \"cylinder\", diameter = \"0.30 in\", height = \"0.45 in\" }",
        "geometry = 5",
    ));
    assert!(
        !msg.contains("GeometrySection") && !msg.contains("enum"),
        "{msg}"
    );
    let msg = err(&MINIMAL.replace(
        "geometry = { shape = \"cylinder\", diameter = \"0.30 in\", height = \"0.45 in\" }",
        "geometry = { shape = \"cylinder\", width_x = \"1 mm\", height = \"0.45 in\" }",
    ));
    assert!(msg.contains("specimen.geometry.width_x"), "{msg}");
}
