//! Random packs through the whole pipeline (tessellation → network → 58 solves → fits).
//!
//! Scenario: a random sequential addition of ~2,600 non-overlapping spheres, radii uniform in
//! [0.6, 1.0]·r_max (r_max = 0.1 mm), in a cube of side 26 r_max; control sphere 12 r_max
//! about the centroid.
//! Closed forms and tolerances:
//! - Mass balance (Kirchhoff): inflow = outflow in every direction, 1e-8 relative; the exact
//!   Cholesky solve leaves ~1e-13.
//! - Scaling: multiplying every coordinate and radius by s multiplies throat radii by s, pore
//!   distances by s, conductances r⁴/d by s³, L/A by 1/s, so K by s² exactly; only round-off
//!   differs (1e-9 relative). The exact Delaunay predicates give the same tessellation.
//! - Affine stretch (x × 1.05, z × 0.95 about the centroid, radii fixed), normalised
//!   direction by direction by the unstretched pack: faces normal to z contain x-edges that
//!   open, faces normal to x contain z-edges that close (and the pore spacing shrinks along z,
//!   grows along x), so K/K0 is largest along z and smallest along x. This needs a dense pack:
//!   in the loose RSA pack (porosity 0.66) a 5 % strain moves K by only ~3 %, within the
//!   sector noise. The test therefore uses a 4,553-sphere block of the dense seed pack
//!   (`tests/data/seed_block.txt.gz`, porosity 0.40) with a control sphere of 9 r_max, where
//!   the effect is about ±8 %; it asserts the ordering and the axis directions of the
//!   √(K/K0) ellipsoid (|cos| > 0.8) and of the tensor ratio.
mod common;

use common::rsa_pack;
use sandpack_pnm::{K0Reference, PermOptions, analyze, analyze_with_reference};

const R: f64 = 1e-4;

fn pack() -> sandpack_pack::Pack {
    rsa_pack(26.0 * R, 0.6 * R, R, 2600, 7)
}

#[test]
fn mass_balance_and_sane_values() {
    let p = pack();
    let rep = analyze(&p, &PermOptions::default()).unwrap();
    eprintln!(
        "{} spheres, {} pores in CV, {} throats, fallback {:.3}, closed {}, max imbalance {:.2e}, K_iso {:.3e} m², ellipsoid ratios {:?}, tensor {:?}",
        p.len(),
        rep.pores_in_cv,
        rep.open_throats,
        rep.network.fallback_fraction,
        rep.network.closed_throats,
        rep.max_imbalance,
        rep.sphere.k_iso,
        rep.ellipsoid.k_ratio,
        rep.tensor.principal_m2
    );
    assert_eq!(rep.directions.len(), 58);
    for d in &rep.directions {
        assert!(
            d.imbalance < 1e-8,
            "region {}: {:e}",
            d.region.index,
            d.imbalance
        );
        assert!(d.k_m2 > 0.0 && d.k_m2.is_finite());
        assert!(d.inlet_pores > 0 && d.outlet_pores > 0);
    }
    // Opposite regions carry the same value.
    for d in &rep.directions {
        assert_eq!(d.k_m2, rep.directions[d.region.opposite].k_m2);
    }
    assert!(rep.tensor.principal_m2[2] > 0.0);
    // The CLI writes the report as JSON.
    let json = serde_json::to_string(&rep).unwrap();
    assert!(json.contains("k_m2"));
}

#[test]
fn scaling_multiplies_k_by_s_squared() {
    let p = pack();
    let s = 3.7;
    let a = analyze(&p, &PermOptions::default()).unwrap();
    let b = analyze(&p.scaled(s), &PermOptions::default()).unwrap();
    for (x, y) in a.directions.iter().zip(&b.directions) {
        let rel = (y.k_m2 / (x.k_m2 * s * s) - 1.0).abs();
        assert!(rel < 1e-9, "region {}: {rel:e}", x.region.index);
    }
    let rel = (b.tensor.principal_m2[0] / (a.tensor.principal_m2[0] * s * s) - 1.0).abs();
    assert!(rel < 1e-9, "{rel:e}");
}

#[test]
fn affine_stretch_gains_most_along_z() {
    let p = common::data_pack("seed_block.txt.gz");
    let opts = PermOptions {
        radius_factor: 9.0,
        ..PermOptions::default()
    };
    let base = analyze(&p, &opts).unwrap();
    let stretched = p.transformed(
        [[1.05, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.95]],
        p.centroid(),
    );
    let rep =
        analyze_with_reference(&stretched, &K0Reference::directional_from(&base), &opts).unwrap();
    let mean_ratio = |axis: usize| {
        let v: Vec<f64> = rep
            .directions
            .iter()
            .zip(&base.directions)
            .filter(|(d, _)| d.region.direction[axis].abs() > 0.85)
            .map(|(d, b)| d.k_m2 / b.k_m2)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    eprintln!(
        "mean K/K0 along x {:.3}, y {:.3}, z {:.3}",
        mean_ratio(0),
        mean_ratio(1),
        mean_ratio(2)
    );
    eprintln!(
        "tensor K/K0 {:?} vs {:?}",
        rep.tensor.principal_m2, base.tensor.principal_m2
    );
    eprintln!("tensor axes {:?}", rep.tensor.principal_axes);
    let e = &rep.ellipsoid;
    eprintln!("stretch: K/K0 principal {:?}, axes {:?}", e.k_ratio, e.axes);
    assert!(
        e.axes[0][2].abs() > 0.8,
        "largest gain not along z: {:?}",
        e.axes
    );
    assert!(
        e.axes[2][0].abs() > 0.8,
        "smallest gain not along x: {:?}",
        e.axes
    );
    assert!(e.k_ratio[0] > e.k_ratio[2]);
    assert!(mean_ratio(2) > mean_ratio(0));
    let t = &rep.tensor;
    assert!(
        t.principal_axes[0][2].abs() > 0.9 && t.principal_axes[2][0].abs() > 0.9,
        "{t:?}"
    );
}
