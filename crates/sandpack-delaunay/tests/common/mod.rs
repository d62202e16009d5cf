//! Point sets and an independent brute-force Delaunay oracle shared by the test files.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sandpack_delaunay::{NONE, Tetrahedralization};

/// Uniform points in the unit cube from a named generator (value-stable).
pub fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut u = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    (0..n).map(|_| [u(), u(), u()]).collect()
}

/// FCC points `(i, j, k) / 2` with `i + j + k` even, `0 ≤ i, j, k ≤ m`, shifted by `offset`.
/// All coordinates are exact in f64.
pub fn fcc(m: usize, offset: f64) -> Vec<[f64; 3]> {
    let mut v = Vec::new();
    for i in 0..=m {
        for j in 0..=m {
            for k in 0..=m {
                if (i + j + k) % 2 == 0 {
                    v.push([i, j, k].map(|x| offset + x as f64 * 0.5));
                }
            }
        }
    }
    v
}

/// Simple-cubic points `(i, j, k)`, `0 ≤ i, j, k < m`, shifted by `offset`.
pub fn cubic(m: usize, offset: f64) -> Vec<[f64; 3]> {
    let mut v = Vec::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                v.push([i, j, k].map(|x| offset + x as f64));
            }
        }
    }
    v
}

fn co(p: [f64; 3]) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

pub fn orient(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    robust::orient3d(co(a), co(b), co(c), co(d))
}

/// Every 4-subset with non-zero volume whose circumsphere contains no other point strictly
/// (exact predicates), as sorted vertex quadruples. For points in general position (no five
/// co-spherical) this is the unique Delaunay tetrahedralization.
pub fn brute_force_delaunay(p: &[[f64; 3]]) -> Vec<[u32; 4]> {
    let n = p.len();
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                for d in c + 1..n {
                    let mut t = [a, b, c, d];
                    let o = orient(p[a], p[b], p[c], p[d]);
                    if o == 0.0 {
                        continue;
                    }
                    if o < 0.0 {
                        t.swap(0, 1);
                    }
                    let empty = (0..n).filter(|e| !t.contains(e)).all(|e| {
                        robust::insphere(
                            co(p[t[0]]),
                            co(p[t[1]]),
                            co(p[t[2]]),
                            co(p[t[3]]),
                            co(p[e]),
                        ) <= 0.0
                    });
                    if empty {
                        out.push([a as u32, b as u32, c as u32, d as u32]);
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// The tetrahedra as sorted vertex quadruples, sorted.
pub fn tet_set(tz: &Tetrahedralization) -> Vec<[u32; 4]> {
    let mut v: Vec<[u32; 4]> = tz
        .tets
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort_unstable();
            s
        })
        .collect();
    v.sort_unstable();
    v
}

/// Neighbour table of a hand-made tet list, by brute-force face matching.
pub fn neighbours_of(tets: &[[u32; 4]]) -> Vec<[u32; 4]> {
    let face = |t: &[u32; 4], k: usize| {
        let mut f: Vec<u32> = (0..4).filter(|&i| i != k).map(|i| t[i]).collect();
        f.sort_unstable();
        f
    };
    tets.iter()
        .enumerate()
        .map(|(i, t)| {
            let mut nb = [NONE; 4];
            for (k, slot) in nb.iter_mut().enumerate() {
                let f = face(t, k);
                for (j, u) in tets.iter().enumerate() {
                    if j != i && (0..4).any(|m| face(u, m) == f) {
                        *slot = j as u32;
                    }
                }
            }
            nb
        })
        .collect()
}
