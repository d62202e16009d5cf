//! Radius-expansion specimens (thesis 2.3.1, Apacking/Bpacking/Cprops.dat).
//!
//! Scenario: the Table 2.1 sand (210/297/420/500 µm; 0.11/0.24/0.36/0.29) at porosity 0.40
//! in a ~2,000-grain cuboid (3.5 × 3.5 × 5.05 mm) and a ~2,000-grain cylinder (D 3.75 mm,
//! H 5.6 mm), placed at 0.7 of full size, grown frictionless to full size.
//!
//! Closed forms and tolerances:
//! - porosity `1 − Σ 4/3 π r³ / V` equals the target within ±0.005 (the brief's bound; the
//!   expansion factor makes it exact up to round-off, so this also catches a wrong volume);
//! - no grain outside the walls: every centre lies at least `r − δ_wall` inside each wall,
//!   with δ_wall < 1 % of r (a grain may press into a wall by its overlap only);
//! - max grain–grain overlap < 1 % of the smaller radius (the brief's bound for a relaxed,
//!   nearly force-free pack);
//! - every wall stress below the stress tolerance (the convergence criterion);
//! - same seed → identical bits (on 2 threads and on 1); another seed → different positions;
//! - fabric of a cuboid pack: λ_max/λ_min of ⟨n ⊗ n⟩ < 1.2 (a random isotropic pack gives
//!   1/3 each; with ~2,000 contacts sampling noise is a few per cent, so 1.2 fails only for
//!   a systematic anisotropy such as layering or growth along one axis).
//! - floaters: the thesis's packs kept their skeleton after removing grains with fewer than
//!   4 contacts (Cprops.dat); at porosity 0.40, below jamming for frictionless spheres, the
//!   relaxed pack keeps few overlapping pairs, so counting overlaps only must remove most
//!   grains (> 50 %, the failure this guards against), while the default gap tolerance
//!   (20 % of the smaller radius) must remove under 10 % ("a few per class"; measured 5–7 %),
//!   and the fabric over those near contacts must be isotropic within the 1.2 bound above.

use sandpack_lab::gsd::{Geometry, Gsd, GsdError};
use sandpack_lab::specimen::*;

fn sand() -> Gsd {
    Gsd::from_bins(&sandpack_lab::gsd::MEDIUM_OTTAWA, 0.0).unwrap()
}

fn cuboid() -> Geometry {
    Geometry::Cuboid {
        width_x: 3.5e-3,
        width_y: 3.5e-3,
        height: 5.05e-3,
    }
}

fn cylinder() -> Geometry {
    Geometry::Cylinder {
        height: 5.6e-3,
        diameter: 3.75e-3,
    }
}

fn run(geometry: Geometry, seed: u64) -> Specimen {
    run_on(geometry, seed, None)
}

fn run_on(geometry: Geometry, seed: u64, threads: Option<usize>) -> Specimen {
    let mut packing = PackingParams::new(geometry, 0.40, seed);
    packing.threads = threads;
    let params = SpecimenParams {
        packing,
        floaters: None,
        material: None,
    };
    let mut last = None;
    let s = make_specimen(&sand(), &params, &mut |p| last = Some(p)).unwrap();
    eprintln!("{:?}", s.summary);
    assert!(last.is_some(), "progress was reported");
    s
}

fn check_pack(s: &Specimen, geometry: Geometry, tol: f64) {
    let sum = &s.summary;
    let n: usize = sum.classes.iter().map(|c| c.remaining as usize).sum();
    assert!(n > 1800 && n < 2300, "{n} grains");
    assert_eq!(s.pack.len(), n);
    let solid = s.pack.solid_volume();
    let porosity = 1.0 - solid / geometry.volume();
    assert!((porosity - 0.40).abs() < 0.005, "porosity {porosity}");
    assert!((sum.porosity - porosity).abs() < 1e-12);
    assert!(
        sum.overlap.max_over_radius < 0.01,
        "max overlap {}",
        sum.overlap.max_over_radius
    );
    for w in &sum.wall_stresses {
        assert!(w.stress < tol, "wall {} at {} Pa", w.name, w.stress);
    }
    for (c, &r) in s.pack.centres.iter().zip(&s.pack.radii) {
        let slack = 0.01 * r;
        match geometry {
            Geometry::Cuboid {
                width_x,
                width_y,
                height,
            } => {
                for (x, l) in c.iter().zip([width_x, width_y, height]) {
                    assert!(x.abs() + r <= 0.5 * l + slack, "{c:?} r {r}");
                }
            }
            Geometry::Cylinder { height, diameter } => {
                assert!(c[2].abs() + r <= 0.5 * height + slack, "{c:?} r {r}");
                let rho = (c[0] * c[0] + c[1] * c[1]).sqrt();
                assert!(rho + r <= 0.5 * diameter + slack, "{c:?} r {r}");
            }
        }
    }
}

#[test]
fn cuboid_pack_reaches_target_and_is_isotropic() {
    let g = cuboid();
    let s = run(g, 7);
    check_pack(&s, g, 1.0);
    assert!(
        s.summary.fabric_ratio < 1.2,
        "fabric eigenvalues {:?}",
        s.summary.fabric_eigenvalues
    );
    // Another seed gives another pack.
    let t = run(g, 8);
    assert_ne!(s.pack.centres, t.pack.centres);
}

#[test]
fn cylinder_pack_reaches_target_and_repeats_bit_for_bit() {
    let g = cylinder();
    let s = run_on(g, 11, Some(2));
    check_pack(&s, g, 1.0);
    let t = run_on(g, 11, Some(1));
    assert_eq!(
        s.pack, t.pack,
        "same seed, same bits, on 2 threads and on 1"
    );
}

#[test]
fn floater_gap_tolerance_keeps_the_skeleton() {
    let g = cuboid();
    let s = run(g, 5);
    let n = s.world.particles.len() as f64;
    let removed = |f: FloaterParams| {
        contact_counts(&s.world, &g, f.gap, f.count_walls)
            .iter()
            .filter(|&&c| c < f.min_contacts)
            .count() as f64
            / n
    };
    let strict = removed(FloaterParams::strict());
    let default = removed(FloaterParams::default());
    let (_, ratio, pairs) = near_fabric(&s.world, &g, FloaterParams::DEFAULT_GAP);
    eprintln!(
        "removed: strict {strict:.3}, gap {} {default:.3}; coordination overlap {:.2}, near {:.2}; near fabric ratio {ratio:.3}",
        FloaterParams::DEFAULT_GAP,
        s.summary.coordination_number,
        2.0 * pairs as f64 / n
    );
    for gap in [0.002, 0.005, 0.02, 0.05, 0.1, 0.2] {
        let f = FloaterParams {
            gap,
            ..FloaterParams::default()
        };
        let (_, r, k) = near_fabric(&s.world, &g, gap);
        let c = contact_counts(&s.world, &g, gap, true);
        let mut by_class = [0u32; 4];
        for (i, &n) in c.iter().enumerate() {
            if n < 4 {
                by_class[s.pack.classes.as_ref().unwrap()[i] as usize] += 1;
            }
        }
        eprintln!("gap {gap}: removed per class {by_class:?}");
        eprintln!(
            "gap {gap}: removed {:.3}, near coordination {:.2}, fabric ratio {r:.3}",
            removed(f),
            2.0 * k as f64 / n
        );
    }
    assert!(strict > 0.5, "strict rule removed only {strict}");
    assert!(default < 0.10, "default gap removed {default}");
    assert!(ratio < 1.2, "near-contact fabric ratio {ratio}");
    assert_eq!(s.summary.near_gap, FloaterParams::DEFAULT_GAP);
    assert_eq!(s.summary.near_coordination_number, 2.0 * pairs as f64 / n);
}

#[test]
fn floaters_and_materials() {
    // Floaters: every grain with fewer than 4 contacts (grain and wall) is deleted, counted
    // per class; counts must balance (placed = removed + remaining) and the porosity is
    // recomputed from the remaining grains. Materials: friction 0.75 and the walls' 0.25 are in
    // place afterwards, and the pack is cycled until the walls feel < 1 Pa.
    let g = cuboid();
    let params = SpecimenParams {
        packing: PackingParams::new(g, 0.40, 3),
        floaters: Some(FloaterParams::default()),
        material: Some(MaterialParams::thesis()),
    };
    let s = make_specimen(&sand(), &params, &mut |_| {}).unwrap();
    eprintln!("{:?}", s.summary);
    let sum = &s.summary;
    for c in &sum.classes {
        assert_eq!(c.placed, c.requested);
        assert_eq!(c.placed, c.removed + c.remaining);
    }
    let removed: u64 = sum.classes.iter().map(|c| c.removed).sum();
    assert!(removed > 0);
    let porosity = 1.0 - s.pack.solid_volume() / g.volume();
    assert!((sum.porosity - porosity).abs() < 1e-12);
    assert!(sum.porosity > sum.porosity_packed);
    assert!(s.world.materials.iter().all(|m| m.friction == 0.75));
    assert!(s.world.walls.iter().all(|w| w.friction == 0.25));
    assert!(sum.converged);
    for w in &sum.wall_stresses {
        assert!(w.stress < 1.0, "wall {} at {} Pa", w.name, w.stress);
    }
}

/// A distribution whose coarsest class holds a mass fraction too small for one grain in this
/// specimen (count 0): the floater bookkeeping keeps a row for it (requested = placed =
/// removed = remaining = 0) and the other rows balance, instead of indexing past the classes
/// that have grains.
#[test]
fn a_class_with_no_grain_keeps_its_row_through_floater_removal() {
    let g = Geometry::Cuboid {
        width_x: 2.2e-3,
        width_y: 2.2e-3,
        height: 3e-3,
    };
    let gsd = Gsd::from_bins(&[(300e-6, 0.5), (400e-6, 0.499), (1000e-6, 0.001)], 0.0).unwrap();
    let params = SpecimenParams {
        packing: PackingParams::new(g, 0.40, 2),
        floaters: Some(FloaterParams::default()),
        material: None,
    };
    let s = make_specimen(&gsd, &params, &mut |_| {}).unwrap();
    let classes = &s.summary.classes;
    assert_eq!(classes.len(), 3);
    let last = &classes[2];
    assert_eq!(
        (last.requested, last.placed, last.removed, last.remaining),
        (0, 0, 0, 0)
    );
    for c in classes {
        assert_eq!(c.placed, c.removed + c.remaining);
    }
    assert_eq!(
        classes.iter().map(|c| c.remaining).sum::<u64>(),
        s.pack.len() as u64
    );
}

#[test]
fn bad_input_is_rejected() {
    let g = cuboid();
    let mut p = PackingParams::new(g, 0.40, 1);
    p.initial_radius_factor = 1.5;
    let params = SpecimenParams {
        packing: p,
        floaters: None,
        material: None,
    };
    assert!(matches!(
        make_specimen(&sand(), &params, &mut |_| {}),
        Err(SpecimenError::OutOfRange {
            field: "initial_radius_factor",
            ..
        })
    ));
    let mut params = params;
    params.packing = PackingParams::new(g, 0.95, 1);
    assert!(matches!(
        make_specimen(&sand(), &params, &mut |_| {}),
        Err(SpecimenError::Gsd(GsdError::PorosityOutOfRange { .. }))
    ));
    // Near full size random sequential addition cannot reach a solid fraction of 0.6.
    params.packing = PackingParams::new(g, 0.40, 1);
    params.packing.initial_radius_factor = 0.99;
    params.packing.max_tries = 1000;
    assert!(matches!(
        make_specimen(&sand(), &params, &mut |_| {}),
        Err(SpecimenError::PlacementFailed { .. })
    ));
    params.packing = PackingParams::new(g, 0.40, 1);
    params.packing.stiffness = -1.0;
    assert!(matches!(
        make_specimen(&sand(), &params, &mut |_| {}),
        Err(SpecimenError::OutOfRange {
            field: "stiffness",
            ..
        })
    ));
}

#[test]
fn class_by_class_growth_reaches_target() {
    // Bpacking.dat's order: the smallest class grows to full size first, then the next.
    // Same bounds as above: porosity within ±0.005 of the target, overlaps < 1 % of r, walls
    // below the 1 Pa tolerance.
    let g = cuboid();
    let mut packing = PackingParams::new(g, 0.40, 5);
    packing.growth = GrowthOrder::ByClass;
    packing.stages = 3;
    let params = SpecimenParams {
        packing,
        floaters: None,
        material: None,
    };
    let s = make_specimen(&sand(), &params, &mut |_| {}).unwrap();
    eprintln!("{:?}", s.summary);
    // 4 classes × 3 stages, plus placement.
    assert_eq!(s.summary.stages.len(), 13);
    assert!(s.summary.converged);
    check_pack(&s, g, 1.0);
}
