//! Grain-size distribution arithmetic against closed forms.
//!
//! Scenario: the thesis's Table 2.1 (Medium Ottawa sand, porosity 0.4, cylinder 0.45 in high
//! and 0.30 in across, bins 210/297/420/500 µm with mass fractions 0.11/0.24/0.36/0.29).
//! Closed form (docs/physics.md §14): V = π (D/2)² H = 5.21250e-7 m³, V_s = (1 − n) V =
//! 3.12750e-7 m³, N_k = floor(f_k V_s / (π d_k³ / 6)) = 7094, 5471, 2902, 1385 (16,852). The
//! thesis's table labels V_s "bulk volume" and prints 0.6 V_s as "particle volume"; its counts
//! follow from the V_s above, which is what is checked. Counts are integers and must match
//! exactly; volumes are checked to the 6 significant digits the thesis prints (rel. 1e-5).
//!
//! Characteristic sizes: with the step convention (the thesis's) the Table 2.1 bins give
//! d10 = 210, d30 = 297, d60 = 420 µm, Cu = 2.00, Cc = 1.00 (docs/physics.md §14), Table 3.9 case 2.
//! Log-linear d60 between 297 µm (35 % finer) and 420 µm (71 % finer) is
//! 297 · (420/297)^{25/36} = 377.8 µm (docs/physics.md §14); exact up to round-off (rel. 1e-9).
//! The mean diameter (volume per grain as a sphere diameter) is (6 V_s / (π N))^{1/3} =
//! 328.5 µm (checked to 0.1 µm, the rounding of the figure); Table 3.9's "mean diameter" of
//! 138 µm is reproduced as the radius of a sphere of volume 0.6 V_s / N (to 0.5 µm, the
//! table's rounding).

use sandpack_lab::gsd::*;

const IN: f64 = 0.0254;

fn table_2_1() -> Gsd {
    Gsd::from_bins(&sandpack_lab::gsd::MEDIUM_OTTAWA, 0.0).unwrap()
}

fn thesis_cylinder() -> Geometry {
    Geometry::Cylinder {
        height: 0.45 * IN,
        diameter: 0.30 * IN,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn table_2_1_counts_and_volumes() {
    let c = table_2_1()
        .counts(0.4, thesis_cylinder(), Rounding::Floor)
        .unwrap();
    let counts: Vec<u64> = c.bins.iter().map(|b| b.count).collect();
    assert_eq!(counts, vec![7094, 5471, 2902, 1385]);
    assert_eq!(c.total, 16_852);
    assert!(rel(c.bulk_volume, 5.21250e-7) < 1e-5, "{}", c.bulk_volume);
    assert!(rel(c.solid_volume, 3.12750e-7) < 1e-5, "{}", c.solid_volume);
    // Per-grain and per-bin volumes of the table's columns.
    let grain = [4.84905e-12, 1.37173e-11, 3.87924e-11, 6.54498e-11];
    // The table prints 9.06905e-8 for the last bin, a slip for 0.29 · V_s = 9.06975e-8.
    let bin = [3.44025e-8, 7.506e-8, 1.1259e-7, 9.06975e-8];
    for (k, b) in c.bins.iter().enumerate() {
        assert!(rel(b.grain_volume, grain[k]) < 1e-5, "bin {k}");
        assert!(rel(b.bin_volume, bin[k]) < 1e-5, "bin {k}");
    }
    // docs/physics.md §14: the floored counts give porosity 0.40015.
    assert!((c.achieved_porosity - 0.40015).abs() < 1e-5);
    // Rounding to nearest gives docs/physics.md's "nearest" column.
    let n = table_2_1()
        .counts(0.4, thesis_cylinder(), Rounding::Nearest)
        .unwrap();
    assert_eq!(n.total, 16_855);
}

#[test]
fn apacking_cuboid_counts() {
    // Apacking.dat: the same sand in a 7.62 × 7.62 × 11.43 mm box gives 9033/6967/3695/1764
    // (its radii are the bin diameters halved). V_s = 0.6 · 6.6367e-7 m³; floor per bin.
    let c = table_2_1()
        .counts(
            0.4,
            Geometry::Cuboid {
                width_x: 0.30 * IN,
                width_y: 0.30 * IN,
                height: 0.45 * IN,
            },
            Rounding::Floor,
        )
        .unwrap();
    let counts: Vec<u64> = c.bins.iter().map(|b| b.count).collect();
    assert_eq!(counts, vec![9033, 6967, 3695, 1764]);
    assert_eq!(c.total, 21_459);
}

#[test]
fn characteristic_sizes_of_table_2_1() {
    let g = table_2_1();
    let s = Percentile::Step;
    assert_eq!(g.d10(s).unwrap(), 210e-6);
    assert_eq!(g.d30(s).unwrap(), 297e-6);
    assert_eq!(g.d50(s).unwrap(), 420e-6);
    assert_eq!(g.d60(s).unwrap(), 420e-6);
    assert!((g.uniformity(s).unwrap() - 2.0).abs() < 1e-12);
    // Cc = 297² / (210 · 420) = 1.0001 (docs/physics.md rounds it to 1.00).
    assert!((g.curvature(s).unwrap() - 297.0 * 297.0 / (210.0 * 420.0)).abs() < 1e-12);
    let d60 = g.d60(Percentile::LogLinear).unwrap();
    let expect = 297e-6 * (420.0f64 / 297.0).powf(25.0 / 36.0);
    assert!(rel(d60, expect) < 1e-9, "{d60}");
    assert!((d60 - 377.8e-6).abs() < 0.1e-6);
    // d10 needs the lower sieve of the 210 µm bin, which bins alone do not carry.
    assert!(matches!(
        g.d10(Percentile::LogLinear),
        Err(GsdError::NoLowerEdge { .. })
    ));
    // Volume per grain V_s / N as a sphere diameter: (6 · 3.1275e-7 / (π · 16852))^{1/3}.
    let c = g.counts(0.4, thesis_cylinder(), Rounding::Floor).unwrap();
    let per_grain = (6.0 * c.solid_volume / (std::f64::consts::PI * c.total as f64)).cbrt();
    assert!((g.mean_diameter() - per_grain).abs() < 0.05e-6);
    assert!((g.mean_diameter() - 328.5e-6).abs() < 0.1e-6);
    // Table 3.9's "mean diameter" (138 µm for this case) is the radius of a sphere of volume
    // 0.6 V_s / N (the table reuses Table 2.1's mislabelled "particle volume" 1.8765e-7).
    let thesis = (3.0 * 0.6 * c.solid_volume / (4.0 * std::f64::consts::PI * 16852.0)).cbrt();
    assert!((thesis - 138.5e-6).abs() < 0.5e-6, "{thesis}");
}

#[test]
fn passing_curve_with_fines() {
    // A curve on the US sieves 149/210/297/420/500 µm passing 4/15/38/72/100 %: mass passing
    // 149 µm (4 %) has no lower edge and is fines; the rest renormalises over 96 %:
    // bins 210..500 µm get 11/96, 23/96, 34/96, 28/96. With a 250 µm cut-off the 210 µm bin
    // is rejected too, leaving 23/85, 34/85, 28/85. Log-linear d50 (no cut-off) lies between
    // 297 µm (34/96 finer) and 420 µm (68/96 finer): 297 · (420/297)^{(48 − 34)/34}.
    let curve = [
        (149e-6, 4.0),
        (210e-6, 15.0),
        (297e-6, 38.0),
        (420e-6, 72.0),
        (500e-6, 100.0),
    ];
    let g = Gsd::from_passing(&curve, 0.0).unwrap();
    let f: Vec<f64> = g.bins().iter().map(|b| b.mass_fraction).collect();
    for (a, b) in f.iter().zip([11.0, 23.0, 34.0, 28.0]) {
        assert!((a - b / 96.0).abs() < 1e-12);
    }
    let d50 = g.d50(Percentile::LogLinear).unwrap();
    let expect = 297e-6 * (420.0f64 / 297.0).powf(14.0 / 34.0);
    assert!(rel(d50, expect) < 1e-9, "{d50} vs {expect}");
    // d10 now has the lower edge 149 µm: 149 · (210/149)^{(9.6 − 0)/11}, fractions of 96.
    let d10 = g.d10(Percentile::LogLinear).unwrap();
    let expect = 149e-6 * (210.0f64 / 149.0).powf(9.6 / 11.0);
    assert!(rel(d10, expect) < 1e-9, "{d10} vs {expect}");
    let g = Gsd::from_passing(&curve, 250e-6).unwrap();
    let f: Vec<f64> = g.bins().iter().map(|b| b.mass_fraction).collect();
    assert_eq!(f.len(), 3);
    for (a, b) in f.iter().zip([23.0, 34.0, 28.0]) {
        assert!((a - b / 85.0).abs() < 1e-12);
    }
}

#[test]
fn uniformity_family_at_fixed_d50() {
    // Table 3.9: five distributions, Cu 1.53 to 3.34, at one d50 (the log-linear d50 of the
    // Medium Ottawa curve, 297 · (420/297)^{15/36} = 343 µm), here over the US sieves
    // 63–1190 µm (finer mass is fines, coarser is dropped). Generated curves must have
    // exactly that Cu and d50 (solver tolerance 1e-6), and — as in the table — the number of
    // particles must rise and the mean diameter fall as Cu grows. The thesis's own curves are
    // not published, so its counts are printed for comparison, not asserted.
    let d50 = 297e-6 * (420.0f64 / 297.0).powf(15.0 / 36.0);
    let table = [
        (1.53, 13017u64),
        (2.0, 16852),
        (2.53, 21112),
        (3.03, 25855),
        (3.34, 30482),
    ];
    let mut last: Option<(u64, f64)> = None;
    for (cu, thesis_n) in table {
        let g = Gsd::for_uniformity(cu, d50, &US_SIEVES[3..21]).unwrap();
        let got_cu = g.uniformity(Percentile::LogLinear).unwrap();
        let got_d50 = g.d50(Percentile::LogLinear).unwrap();
        assert!(rel(got_cu, cu) < 1e-6, "Cu {got_cu} vs {cu}");
        assert!(rel(got_d50, d50) < 1e-6, "d50 {got_d50} vs {d50}");
        let sum: f64 = g.bins().iter().map(|b| b.mass_fraction).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        let n = g
            .counts(0.4, thesis_cylinder(), Rounding::Floor)
            .unwrap()
            .total;
        // Table 3.9's "mean diameter" convention: radius of a sphere of volume 0.6 V_s / N.
        let t = (3.0 * 0.6 * 3.1275e-7 / (4.0 * std::f64::consts::PI * n as f64)).cbrt();
        eprintln!(
            "Cu {cu}: {} bins, N = {n} (thesis {thesis_n}), d̄ {:.1} µm, table convention {:.1} µm",
            g.bins().len(),
            g.mean_diameter() * 1e6,
            t * 1e6
        );
        if let Some((n0, dm0)) = last {
            assert!(n > n0, "N must rise with Cu");
            assert!(g.mean_diameter() < dm0, "mean diameter must fall with Cu");
        }
        last = Some((n, g.mean_diameter()));
    }
}

#[test]
fn bad_input_is_rejected_with_context() {
    match Gsd::from_bins(&[(210e-6, 0.5), (297e-6, 0.4)], 0.0) {
        Err(GsdError::FractionSum { sum }) => assert!((sum - 0.9).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Gsd::from_bins(&[(-210e-6, 0.5), (297e-6, 0.5)], 0.0),
        Err(GsdError::BadSize { index: 0, .. })
    ));
    assert!(matches!(
        Gsd::from_bins(&[(297e-6, 0.5), (210e-6, 0.5)], 0.0),
        Err(GsdError::NotAscending { index: 1, .. })
    ));
    assert!(matches!(
        Gsd::from_bins(&[(210e-6, f64::NAN), (297e-6, 0.5)], 0.0),
        Err(GsdError::BadFraction { index: 0, .. })
    ));
    assert!(matches!(
        Gsd::from_bins(&[(210e-6, 1.0)], 1e-3),
        Err(GsdError::AllFines { .. })
    ));
    assert!(matches!(Gsd::from_bins(&[], 0.0), Err(GsdError::Empty)));
    let g = table_2_1();
    for n in [0.1, 0.2, 0.9, 1.5, f64::NAN] {
        assert!(
            matches!(
                g.counts(n, thesis_cylinder(), Rounding::Floor),
                Err(GsdError::PorosityOutOfRange { .. })
            ),
            "porosity {n}"
        );
    }
    // Too few grains for the floored counts to reach the target within 0.005.
    let tiny = Geometry::Cuboid {
        width_x: 1.2e-3,
        width_y: 1.2e-3,
        height: 1.2e-3,
    };
    assert!(matches!(
        g.counts(0.4, tiny, Rounding::Floor),
        Err(GsdError::PorosityUnreachable { .. })
    ));
    // Narrower than two 500 µm grains.
    let thin = Geometry::Cylinder {
        height: 0.01,
        diameter: 0.9e-3,
    };
    match g.counts(0.4, thin, Rounding::Floor) {
        Err(GsdError::GeometryTooSmall { field, d_max, .. }) => {
            assert_eq!(field, "diameter");
            assert_eq!(d_max, 500e-6);
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        g.counts(
            0.4,
            Geometry::Cuboid {
                width_x: -1.0,
                width_y: 0.01,
                height: 0.01
            },
            Rounding::Floor
        ),
        Err(GsdError::BadGeometry {
            field: "width_x",
            ..
        })
    ));
    assert!(matches!(
        Gsd::from_passing(&[(210e-6, 20.0), (297e-6, 10.0)], 0.0),
        Err(GsdError::BadPassing { index: 1, .. })
    ));
    assert!(matches!(
        Gsd::from_passing(&[(210e-6, 20.0), (297e-6, 90.0)], 0.0),
        Err(GsdError::CurveNotComplete { .. })
    ));
    assert!(matches!(
        Gsd::for_uniformity(0.9, 343e-6, &US_SIEVES),
        Err(GsdError::UniformityOutOfRange { .. })
    ));
    assert!(matches!(
        Gsd::for_uniformity(2.0, 5e-3, &US_SIEVES),
        Err(GsdError::D50OutOfRange { .. })
    ));
}
