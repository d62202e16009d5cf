//! Units: every accepted unit once against its definition (NIST SP 811 appendix B for the
//! inch-pound units: 1 in = 0.0254 m exactly, 1 lbf = 4.4482216152605 N exactly, hence
//! 1 psi = 6894.757293168361 Pa; 1 atm = 101325 Pa; 1 darcy = 9.869233e-13 m²). The
//! tolerance is 1 ulp-level relative (4e-16) because each conversion is one multiplication
//! of exactly-parsed numbers. Errors must name the text, the unit and the allowed units.

use sandpack_io::units::*;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 4e-16 * b.abs().max(f64::MIN_POSITIVE)
}

fn check(dim: Dimension, cases: &[(&str, f64)]) {
    for &(text, si) in cases {
        let v = parse_quantity(text, dim).unwrap_or_else(|e| panic!("{text}: {e}"));
        assert!(close(v, si), "{text}: {v} vs {si}");
    }
}

#[test]
fn every_unit_against_its_definition() {
    use Dimension::*;
    check(
        Length,
        &[
            ("2 m", 2.0),
            ("3 cm", 0.03),
            ("0.2 mm", 2e-4),
            ("150 um", 150e-6),
            ("150 µm", 150e-6),
            ("150 μm", 150e-6),
            ("1 in", 0.0254),
            ("1 ft", 0.3048),
        ],
    );
    check(
        Pressure,
        &[
            ("1 Pa", 1.0),
            ("100 kPa", 1e5),
            ("1.5 MPa", 1.5e6),
            ("2 GPa", 2e9),
            ("1 psi", 6894.757293168361),
            ("1 ksi", 6894757.293168361),
            ("1 bar", 1e5),
            ("1 atm", 101325.0),
        ],
    );
    check(
        Velocity,
        &[
            ("1 m/s", 1.0),
            ("5 mm/s", 5e-3),
            ("2 um/s", 2e-6),
            ("2 µm/s", 2e-6),
            ("1 in/s", 0.0254),
            ("1 ft/s", 0.3048),
        ],
    );
    check(
        StrainRate,
        &[
            ("0.5 1/s", 0.5),
            ("0.5 /s", 0.5),
            ("2 s^-1", 2.0),
            ("1 %/s", 0.01),
        ],
    );
    check(
        Time,
        &[
            ("1 s", 1.0),
            ("3 ms", 3e-3),
            ("4 us", 4e-6),
            ("4 µs", 4e-6),
            ("4 μs", 4e-6),
            ("2 min", 120.0),
            ("1 h", 3600.0),
        ],
    );
    check(
        Density,
        &[
            ("2650 kg/m3", 2650.0),
            ("2650 kg/m^3", 2650.0),
            ("2650 kg/m³", 2650.0),
            ("2.65 g/cm3", 2650.0),
            ("2.65 g/cm^3", 2650.0),
            ("2.65 g/cm³", 2650.0),
        ],
    );
    check(
        Dimensionless,
        &[
            ("0.3", 0.3),
            ("0.3 1", 0.3),
            ("0.3 -", 0.3),
            ("10 %", 0.1),
            ("10%", 0.1),
        ],
    );
    check(
        Stiffness,
        &[
            ("1e8 N/m", 1e8),
            ("2 kN/m", 2e3),
            ("3 MN/m", 3e6),
            ("4 N/mm", 4e3),
        ],
    );
    check(
        AreaStiffness,
        &[
            ("1 Pa/m", 1.0),
            ("1 kPa/m", 1e3),
            ("1 MPa/m", 1e6),
            ("1 GPa/m", 1e9),
            ("1 N/m3", 1.0),
            ("1 N/m^3", 1.0),
            ("1 N/m³", 1.0),
        ],
    );
    check(
        Force,
        &[
            ("1 N", 1.0),
            ("1 kN", 1e3),
            ("1 MN", 1e6),
            ("1 lbf", 4.4482216152605),
        ],
    );
    check(
        Angle,
        &[
            ("1 rad", 1.0),
            ("180 deg", std::f64::consts::PI),
            ("90 °", std::f64::consts::FRAC_PI_2),
        ],
    );
    check(
        Viscosity,
        &[
            ("1 Pa s", 1.0),
            ("1 Pa.s", 1.0),
            ("1 Pa·s", 1.0),
            ("1 mPa s", 1e-3),
            ("1 mPa.s", 1e-3),
            ("1 mPa·s", 1e-3),
            ("1 cP", 1e-3),
            ("1 P", 0.1),
        ],
    );
    check(
        Permeability,
        &[
            ("1 m2", 1.0),
            ("1 m^2", 1.0),
            ("1 m²", 1.0),
            ("1 um2", 1e-12),
            ("1 µm²", 1e-12),
            ("1 D", 9.869233e-13),
            ("1 darcy", 9.869233e-13),
            ("1 mD", 9.869233e-16),
        ],
    );
    // Every listed unit is covered above: the tables and the test cannot drift apart.
    let tested = 8 + 8 + 6 + 4 + 7 + 6 + 3 + 4 + 7 + 4 + 3 + 8 + 8;
    let listed: usize = [
        Length,
        Pressure,
        Velocity,
        StrainRate,
        Time,
        Density,
        Dimensionless,
        Stiffness,
        AreaStiffness,
        Force,
        Angle,
        Viscosity,
        Permeability,
    ]
    .iter()
    .map(|d| d.units().len())
    .sum();
    assert_eq!(tested, listed);
}

#[test]
fn number_forms() {
    let d = Dimension::Pressure;
    assert_eq!(parse_quantity("  -2.5e3 Pa ", d).unwrap(), -2500.0);
    assert_eq!(parse_quantity("+.5 kPa", d).unwrap(), 500.0);
    assert_eq!(parse_quantity("7MPa", d).unwrap(), 7e6);
    assert_eq!(parse_quantity("1E2 Pa", d).unwrap(), 100.0);
}

#[test]
fn unknown_unit_names_text_unit_and_allowed() {
    let e = parse_quantity("50 psu", Dimension::Pressure)
        .unwrap_err()
        .to_string();
    for f in [
        "'50 psu'",
        "'psu'",
        "pressure",
        "Pa, kPa, MPa, GPa, psi, ksi, bar, atm",
    ] {
        assert!(e.contains(f), "'{f}' missing in: {e}");
    }
    // Case matters: mPa is not a pressure unit here (it would be 1e-3 Pa, almost surely a typo).
    assert!(matches!(
        parse_quantity("5 mpa", Dimension::Pressure),
        Err(UnitError::UnknownUnit { .. })
    ));
    // A unit of the wrong dimension.
    let e = parse_quantity("5 mm", Dimension::Time)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'mm'") && e.contains("time") && e.contains("ms"),
        "{e}"
    );
}

#[test]
fn bare_numbers_need_an_explicit_default() {
    let e = parse_quantity("50", Dimension::Pressure).unwrap_err();
    assert!(matches!(e, UnitError::MissingUnit { .. }));
    assert!(e.to_string().contains("'50'") && e.to_string().contains("psi"));
    assert_eq!(
        parse_quantity_or("50", Dimension::Pressure, "kPa").unwrap(),
        5e4
    );
    assert_eq!(
        parse_quantity_or("50 Pa", Dimension::Pressure, "kPa").unwrap(),
        50.0
    );
    assert!(matches!(
        parse_quantity_or("50", Dimension::Pressure, "mm"),
        Err(UnitError::BadDefault { .. })
    ));
}

#[test]
fn non_numbers_and_non_finite_rejected() {
    for t in ["", "   ", "psi", "NaN Pa", "inf Pa", "1e400 Pa", "abc"] {
        assert!(parse_quantity(t, Dimension::Pressure).is_err(), "{t}");
    }
}

#[derive(serde::Deserialize, serde::Serialize, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
struct Experiment {
    confining: Pressure,
    radius: Length,
    porosity: Ratio,
    damping: Ratio,
    #[serde(deserialize_with = "de::strain_rate")]
    rate: f64,
}

#[test]
fn serde_quantities_from_toml() {
    let toml_text = r#"
        confining = "50 psi"
        radius = "0.2 mm"
        porosity = "38 %"
        damping = 0.7
        rate = "1 %/s"
    "#;
    let e: Experiment = toml::from_str(toml_text).unwrap();
    assert!(close(e.confining.si(), 50.0 * 6894.757293168361));
    assert!(close(e.radius.si(), 2e-4));
    assert!(close(e.porosity.si(), 0.38));
    assert_eq!(e.damping.si(), 0.7);
    assert_eq!(e.rate, 0.01);

    let err = toml::from_str::<Experiment>(&toml_text.replace("50 psi", "50 psu"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("psu") && err.contains("allowed"), "{err}");
    let err = toml::from_str::<Experiment>(&toml_text.replace("\"50 psi\"", "50"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("needs a unit"), "{err}");
}

#[test]
fn quantity_serialises_to_exact_si_text() {
    let q = Pressure::from_si(0.1 + 0.2);
    let s = serde_json::to_string(&q).unwrap();
    let back: Pressure = serde_json::from_str(&s).unwrap();
    assert_eq!(back.si().to_bits(), q.si().to_bits());
    assert!(s.contains(" Pa"));
}
