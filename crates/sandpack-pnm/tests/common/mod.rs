//! Test inputs built in memory: random sequential addition (RSA) packs of polydisperse
//! non-overlapping spheres, FCC packs of touching spheres, and cubic-lattice networks.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sandpack_pack::Pack;
use sandpack_pnm::Network;

/// RSA of radii uniform in [r_min, r_max] in the cube [0, side]³ (centres kept inside), up to
/// `target` spheres or `max_tries` attempts. Deterministic for a seed.
pub fn rsa_pack(side: f64, r_min: f64, r_max: f64, target: usize, seed: u64) -> Pack {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let cell = 2.0 * r_max;
    let nc = (side / cell).ceil() as usize + 1;
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nc * nc * nc];
    let mut centres: Vec<[f64; 3]> = Vec::new();
    let mut radii: Vec<f64> = Vec::new();
    let max_tries = target * 200;
    for _ in 0..max_tries {
        if centres.len() >= target {
            break;
        }
        let r = r_min + (r_max - r_min) * rng.random::<f64>();
        let c = [
            side * rng.random::<f64>(),
            side * rng.random::<f64>(),
            side * rng.random::<f64>(),
        ];
        let ci = [0, 1, 2].map(|k| ((c[k] / cell) as usize).min(nc - 1));
        let mut ok = true;
        'outer: for dx in -1i64..=1 {
            for dy in -1i64..=1 {
                for dz in -1i64..=1 {
                    let (x, y, z) = (ci[0] as i64 + dx, ci[1] as i64 + dy, ci[2] as i64 + dz);
                    if x < 0 || y < 0 || z < 0 || x >= nc as i64 || y >= nc as i64 || z >= nc as i64
                    {
                        continue;
                    }
                    for &j in &grid[(x as usize * nc + y as usize) * nc + z as usize] {
                        let d: f64 = (0..3)
                            .map(|k| (c[k] - centres[j][k]).powi(2))
                            .sum::<f64>()
                            .sqrt();
                        if d < r + radii[j] {
                            ok = false;
                            break 'outer;
                        }
                    }
                }
            }
        }
        if ok {
            grid[(ci[0] * nc + ci[1]) * nc + ci[2]].push(centres.len());
            centres.push(c);
            radii.push(r);
        }
    }
    Pack::new(centres, radii).unwrap()
}

/// FCC pack of touching spheres of radius `r`: `n` cubic cells of edge 2√2 r per side.
pub fn fcc_pack(n: usize, r: f64) -> Pack {
    let a = 2.0 * 2f64.sqrt() * r;
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut c = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                for b in &basis {
                    c.push([
                        (i as f64 + b[0]) * a,
                        (j as f64 + b[1]) * a,
                        (k as f64 + b[2]) * a,
                    ]);
                }
            }
        }
    }
    let m = c.len();
    Pack::new(c, vec![r; m]).unwrap()
}

/// Cubic lattice of (2h+1)³ pores of spacing `a` centred at the origin, nearest-neighbour
/// throats with conductance g[axis] (m³/(Pa·s)).
pub fn cubic_lattice(h: i64, a: f64, g: [f64; 3]) -> Network {
    let n = 2 * h + 1;
    let id = |i: i64, j: i64, k: i64| (((i + h) * n + (j + h)) * n + (k + h)) as u32;
    let mut pos = Vec::new();
    let mut throats = Vec::new();
    let mut cond = Vec::new();
    for i in -h..=h {
        for j in -h..=h {
            for k in -h..=h {
                pos.push([i as f64 * a, j as f64 * a, k as f64 * a]);
                if i < h {
                    throats.push((id(i, j, k), id(i + 1, j, k)));
                    cond.push(g[0]);
                }
                if j < h {
                    throats.push((id(i, j, k), id(i, j + 1, k)));
                    cond.push(g[1]);
                }
                if k < h {
                    throats.push((id(i, j, k), id(i, j, k + 1)));
                    cond.push(g[2]);
                }
            }
        }
    }
    Network::from_throats(pos, throats, cond).unwrap()
}

/// Frobenius norm of a 3×3 matrix.
pub fn fro(m: &[[f64; 3]; 3]) -> f64 {
    m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
}

/// A pack file of this crate's `tests/data` (`x y z r` per line, `#` comments, gzipped).
pub fn data_pack(name: &str) -> Pack {
    use std::io::{BufRead, BufReader};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    let f = std::fs::File::open(&path).unwrap();
    let mut c = Vec::new();
    let mut r = Vec::new();
    for line in BufReader::new(flate2::read::GzDecoder::new(f)).lines() {
        let line = line.unwrap();
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        c.push([v[0], v[1], v[2]]);
        r.push(v[3]);
    }
    Pack::new(c, r).unwrap()
}
