//! Degenerate input: lattices with many co-spherical points and coplanar faces.
//!
//! Closed forms:
//! - FCC at exact half-integer coordinates in the cube [0, L]³ (L = m/2, m even): the Delaunay
//!   cells are regular tetrahedra and octahedra (6 co-spherical points), cut by the cube into
//!   pieces; any Delaunay tetrahedralization splits them into tets of volume exactly 1/24,
//!   so there are exactly 24·L³ tets (8 regular tets and 4 octahedra of 4 tets per unit cube).
//! - Simple cubic: each unit cell (8 co-spherical points) is split into 5 or 6 tets of volume
//!   1/6 or 1/3, so the count is between 5 and 6 per cell.
//! - 30 integer points on the sphere x² + y² + z² = 9: every in-sphere test is zero; the hull
//!   volume is that of their convex hull, checked by the validator.
//!
//! Tolerance on volumes: 1e-12 relative (f64 round-off of a 3×3 determinant of small integers
//! and halves is exact or within a few ulps). A lattice shifted by 1000 keeps every coordinate
//! exact but forces the predicates into their exact stages.

mod common;

use common::{cubic, fcc};
use sandpack_delaunay::tetrahedralize;

fn check_fcc(m: usize, offset: f64) {
    let p = fcc(m, offset);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    let l = (m / 2) as f64;
    assert_eq!(tz.tets.len() as f64, 24.0 * l * l * l);
    for t in 0..tz.tets.len() {
        let v = tz.volume(t);
        assert!((v - 1.0 / 24.0).abs() < 1e-12, "tet {t} volume {v}");
    }
    assert!((r.hull_volume - l * l * l).abs() < 1e-9 * l * l * l);
    assert!(
        r.cospherical > 0,
        "an FCC lattice must have co-spherical points"
    );
}

#[test]
fn fcc_2k() {
    check_fcc(16, 0.0);
}

#[test]
fn fcc_shifted() {
    check_fcc(10, 1000.0);
}

#[test]
fn simple_cubic() {
    for (m, offset) in [(12, 0.0), (7, -1000.0)] {
        let p = cubic(m, offset);
        let tz = tetrahedralize(&p).unwrap();
        let r = tz.validate().unwrap();
        let cells = ((m - 1) * (m - 1) * (m - 1)) as f64;
        let nt = tz.tets.len() as f64;
        assert!(
            nt >= 5.0 * cells && nt <= 6.0 * cells,
            "{nt} tets for {cells} cells"
        );
        for t in 0..tz.tets.len() {
            let v = tz.volume(t);
            assert!(
                (v - 1.0 / 6.0).abs() < 1e-12 || (v - 1.0 / 3.0).abs() < 1e-12,
                "tet {t} volume {v}"
            );
        }
        assert!((r.volume_sum - cells).abs() < 1e-9 * cells);
    }
}

#[test]
fn cospherical_integer_points() {
    let mut p = Vec::new();
    for a in [-3.0, 3.0] {
        p.extend([[a, 0.0, 0.0], [0.0, a, 0.0], [0.0, 0.0, a]]);
    }
    for s in 0..8 {
        let sg = [s & 1, (s >> 1) & 1, (s >> 2) & 1].map(|b| if b == 1 { -1.0 } else { 1.0 });
        for (x, y, z) in [(1.0, 2.0, 2.0), (2.0, 1.0, 2.0), (2.0, 2.0, 1.0)] {
            p.push([sg[0] * x, sg[1] * y, sg[2] * z]);
        }
    }
    assert_eq!(p.len(), 30);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(
        r.hull_faces,
        2 * 30 - 4,
        "all points on the hull: F = 2V − 4"
    );
    // With the centre added every tet is a cone from it over a hull face.
    p.push([0.0; 3]);
    let tz = tetrahedralize(&p).unwrap();
    let r2 = tz.validate().unwrap();
    assert_eq!(r2.tets, r.hull_faces);
    assert!((r2.volume_sum - r.volume_sum).abs() < 1e-12 * r.volume_sum);
}
