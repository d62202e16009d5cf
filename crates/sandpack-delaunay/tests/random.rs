//! Random points in general position (uniform in the unit cube, a named seeded generator).
//!
//! For points with no five on one sphere the Delaunay tetrahedralization is unique, so the
//! result is compared exactly, as a set of vertex quadruples, with an O(n⁵) brute-force
//! enumeration of all empty-circumsphere tetrahedra (exact predicates), and must not depend
//! on the input order. Larger sets are checked by the full validator (every tet positive by
//! exact `orient3d`, every face in one or two tets, neighbour symmetry, Euler characteristic
//! V − E + F − T = 1, every vertex used, a closed locally convex hull, Σ volume = hull volume to
//! a relative 1e-9 — both sums carry ~1e-16 round-off per term — and exact `insphere`
//! emptiness). With the 8 cube corners added the hull is the unit cube, so the total volume
//! has the closed form 1 (relative 1e-12: a sum of ~10⁵ positive terms).

mod common;

use common::{brute_force_delaunay, random_points, tet_set};
use sandpack_delaunay::{NONE, tetrahedralize};

#[test]
fn matches_brute_force_on_small_sets() {
    for seed in 0..6 {
        let p = random_points(24 + 4 * seed as usize, 100 + seed);
        let tz = tetrahedralize(&p).unwrap();
        tz.validate().unwrap();
        assert_eq!(tet_set(&tz), brute_force_delaunay(&p), "seed {seed}");
    }
}

#[test]
fn random_1k_is_valid_and_order_independent() {
    let p = random_points(1000, 7);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.vertices, 1000);
    assert_eq!(r.euler, 1);
    assert_eq!(r.cospherical, 0);

    // Reverse the input: the same tetrahedra, renamed.
    let n = p.len() as u32;
    let rev: Vec<[f64; 3]> = p.iter().rev().copied().collect();
    let tz2 = tetrahedralize(&rev).unwrap();
    let mut renamed = tz2.clone();
    for t in &mut renamed.tets {
        *t = t.map(|v| n - 1 - v);
    }
    assert_eq!(tet_set(&renamed), tet_set(&tz));
}

#[test]
fn random_20k_is_valid() {
    let p = random_points(20_000, 8);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.tets, tz.tets.len());
    // A Poisson–Delaunay tetrahedralization has about 6.77 tets per point (Møller 1989).
    let per_point = r.tets as f64 / 20_000.0;
    assert!(
        (6.3..7.0).contains(&per_point),
        "{per_point} tets per point"
    );
}

#[test]
fn hull_is_the_unit_cube_when_corners_are_added() {
    let mut p = random_points(3000, 9);
    for c in 0..8 {
        p.push([c & 1, (c >> 1) & 1, (c >> 2) & 1].map(|b| b as f64));
    }
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    let total: f64 = (0..tz.tets.len()).map(|t| tz.volume(t)).sum();
    assert!((total - 1.0).abs() < 1e-12, "total volume {total}");
    assert!((r.hull_volume - 1.0).abs() < 1e-12);
}

#[test]
fn same_input_gives_same_tets() {
    let p = random_points(5000, 10);
    let a = tetrahedralize(&p).unwrap();
    let b = tetrahedralize(&p).unwrap();
    assert_eq!(a, b);
}

/// `faces()` lists every interior face once, oriented from tet a into tet b, and
/// `hull_faces()` the rest, oriented outward.
#[test]
fn face_iterators_are_consistent() {
    let p = random_points(500, 11);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    let faces: Vec<_> = tz.faces().collect();
    let hull: Vec<_> = tz.hull_faces().collect();
    assert_eq!(faces.len(), r.interior_faces);
    assert_eq!(hull.len(), r.hull_faces);
    assert_eq!(4 * tz.tets.len(), 2 * faces.len() + hull.len());
    let apex = |t: u32, f: &[u32; 3]| {
        tz.tets[t as usize]
            .into_iter()
            .find(|v| !f.contains(v))
            .unwrap()
    };
    let pt = |v: u32| tz.points[v as usize];
    for (f, a, b) in &faces {
        assert!(a < b);
        assert!(tz.neighbors[*a as usize].contains(b));
        assert!(common::orient(pt(f[0]), pt(f[1]), pt(f[2]), pt(apex(*a, f))) > 0.0);
        assert!(common::orient(pt(f[0]), pt(f[1]), pt(f[2]), pt(apex(*b, f))) < 0.0);
    }
    for (f, t) in &hull {
        assert!(tz.neighbors[*t as usize].contains(&NONE));
        assert!(common::orient(pt(f[0]), pt(f[1]), pt(f[2]), pt(apex(*t, f))) > 0.0);
        // No input point is beyond a hull face.
        assert!(
            p.iter()
                .all(|&q| common::orient(pt(f[0]), pt(f[1]), pt(f[2]), q) >= 0.0)
        );
    }
}
