//! Points on a few planes or lines: coplanar hull faces, coplanar interior faces, collinear
//! points.
//!
//! Closed forms:
//! - Random points strictly inside the unit square at z = 0, the square's corners, and one apex
//!   above: the 3-D Delaunay tets are the cones from the apex over the 2-D Delaunay triangles
//!   (a sphere through the apex meets the plane in the triangle's circumcircle), so their
//!   number is 2N − 2 − h = 2N − 6 with N base points and h = 4 hull vertices; the volume is
//!   1/3 · base area · height.
//! - Points on three parallel planes with the square's corners in each: the hull is the box
//!   [0,1]² × [0,2], volume 2.
//! - Points on the six faces of the unit cube plus its corners: every point is on the hull,
//!   the volume is 1.
//! - Points on one line plus two points off it (not coplanar with it): every tet joins a
//!   segment between consecutive line points to the two off-line points, so there are N − 1.
//! - The 12 integer points of the circle x² + y² = 25 plus the poles (0, 0, ±5): all 14 are
//!   co-spherical and 12 coplanar; any triangulation of the bipyramid is Delaunay, and every
//!   tet must contain a pole.
//! - M points on each of two skew lines: every segment of one line joined to every segment of
//!   the other, (M − 1)² tets; the worst case of 3-D Delaunay, with cavities of O(M) tets.
//!
//! Volumes to 1e-12 relative (sums of ~10⁴ positive f64 terms).

mod common;

use common::random_points;
use sandpack_delaunay::tetrahedralize;

fn corners() -> [[f64; 2]; 4] {
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
}

#[test]
fn cone_over_a_planar_set() {
    let mut p: Vec<[f64; 3]> = random_points(400, 21)
        .into_iter()
        .map(|q| [q[0], q[1], 0.0])
        .collect();
    p.extend(corners().map(|c| [c[0], c[1], 0.0]));
    let nbase = p.len();
    p.push([0.3, 0.6, 0.5]);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.tets, 2 * nbase - 6);
    assert!((r.volume_sum - 0.5 / 3.0).abs() < 1e-12);
    let apex = (nbase) as u32;
    assert!(tz.tets.iter().all(|t| t.contains(&apex)));
}

#[test]
fn three_parallel_planes() {
    let mut p = Vec::new();
    for (i, z) in [0.0, 1.0, 2.0].into_iter().enumerate() {
        for q in random_points(700, 30 + i as u64) {
            p.push([q[0], q[1], z]);
        }
        p.extend(corners().map(|c| [c[0], c[1], z]));
    }
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert!((r.volume_sum - 2.0).abs() < 1e-12 * 2.0);
}

#[test]
fn points_on_cube_faces() {
    let mut p = Vec::new();
    for (i, q) in random_points(1200, 40).into_iter().enumerate() {
        let axis = i % 3;
        let side = ((i / 3) % 2) as f64;
        let mut v = q;
        v[axis] = side;
        p.push(v);
    }
    for c in 0..8 {
        p.push([c & 1, (c >> 1) & 1, (c >> 2) & 1].map(|b| b as f64));
    }
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert!((r.volume_sum - 1.0).abs() < 1e-12);
    // Every point is on the hull surface: a triangulated sphere has F = 2V − 4.
    assert_eq!(r.hull_faces, 2 * p.len() - 4);
}

#[test]
fn line_plus_two_points() {
    let n = 300;
    let mut p: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let t = ((i * 37) % n) as f64 / 64.0;
            [t, 2.0 * t, -t]
        })
        .collect();
    p.push([1.0, 0.0, 0.0]);
    p.push([0.0, 0.0, 3.0]);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.tets, n - 1);
    let (a, b) = (n as u32, n as u32 + 1);
    assert!(tz.tets.iter().all(|t| t.contains(&a) && t.contains(&b)));
}

#[test]
fn circle_and_poles() {
    let mut p = vec![
        [5.0, 0.0, 0.0],
        [-5.0, 0.0, 0.0],
        [0.0, 5.0, 0.0],
        [0.0, -5.0, 0.0],
    ];
    for (x, y) in [(3.0, 4.0), (4.0, 3.0)] {
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            p.push([sx * x, sy * y, 0.0]);
        }
    }
    p.push([0.0, 0.0, 5.0]);
    p.push([0.0, 0.0, -5.0]);
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.hull_faces, 24);
    assert!(tz.tets.iter().all(|t| t.contains(&12) || t.contains(&13)));
}

#[test]
fn two_skew_lines() {
    let m = 120;
    let mut p = Vec::new();
    for i in 0..m {
        p.push([i as f64 / 8.0, 0.0, 0.0]);
        p.push([0.0, i as f64 / 8.0, 1.0]);
    }
    let tz = tetrahedralize(&p).unwrap();
    let r = tz.validate().unwrap();
    assert_eq!(r.tets, (m - 1) * (m - 1));
}
