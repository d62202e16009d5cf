//! Voxel geometry: a periodic box of solid and fluid voxels, built from a sphere pack
//! (docs/physics.md §17.1) or from closed-form shapes for validation.
//!
//! A voxel is solid when its centre lies inside or on a sphere (`|x − c|² ≤ r²`). That rule
//! is exact for the voxel centres, needs no partial-volume weights (the bounce-back wall sits
//! half-way between a fluid and a solid node either way) and makes the voxel porosity converge
//! to the true one as the voxel shrinks.

use rayon::prelude::*;
use sandpack_pack::Pack;
use serde::{Deserialize, Serialize};

use crate::StokesError;

/// Solid (`true`) and fluid voxels of a box, x fastest: index `x + nx (y + ny z)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    pub n: [usize; 3],
    pub solid: Vec<bool>,
    /// The exact grain surfaces behind the solid voxels, when known (spheres): the solver's
    /// interpolated bounce-back places each wall where the link actually crosses the surface
    /// instead of half-way between nodes (docs/stokes.md §2, "Walls").
    pub surface: Option<Surface>,
}

/// Spheres in voxel units (voxel `(i, j, k)` has its centre at `(i + ½, j + ½, k + ½)`) and,
/// per voxel, one sphere that contains its centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Centre and radius, voxel units.
    pub spheres: Vec<([f64; 3], f64)>,
    /// Per voxel: an index into `spheres` of a sphere containing the voxel's centre, or
    /// [`NO_SPHERE`] for fluid.
    pub owner: Vec<u32>,
}

/// [`Surface::owner`] of a fluid voxel.
pub const NO_SPHERE: u32 = u32::MAX;

/// Where the link from the fluid node at voxel `p` along `d` (lattice units) first enters
/// the spheres of the lattice's surface, as a fraction of the link in `[0, 1]`; `None` when no
/// surface is known. The candidates are the owners of `p`'s solid neighbours (each taken at
/// the periodic image next to `p`): the neighbour the link points at has a sphere that
/// certainly crosses it, another one may cross it earlier near a contact.
pub(crate) fn link_fraction(lat: &Lattice, p: [usize; 3], d: [i64; 3]) -> Option<f64> {
    let s = lat.surface.as_ref()?;
    let n = lat.n;
    let x = p.map(|v| v as f64 + 0.5);
    let dd = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64;
    let mut best: Option<f64> = None;
    for c in crate::lbm::C.iter().skip(1) {
        let un = [0, 1, 2].map(|k| p[k] as i64 + c[k] as i64);
        let w = [0, 1, 2].map(|k| un[k].rem_euclid(n[k] as i64) as usize);
        let owner = s.owner[w[0] + n[0] * (w[1] + n[1] * w[2])];
        if owner == NO_SPHERE {
            continue;
        }
        let (c, r) = s.spheres[owner as usize];
        let c = [0, 1, 2].map(|k| c[k] + (un[k] - w[k] as i64) as f64);
        let e = [0, 1, 2].map(|k| x[k] - c[k]);
        let b = d[0] as f64 * e[0] + d[1] as f64 * e[1] + d[2] as f64 * e[2];
        let cc = e[0] * e[0] + e[1] * e[1] + e[2] * e[2] - r * r;
        let disc = b * b - dd * cc;
        if disc < 0.0 {
            continue;
        }
        let t = (-b - disc.sqrt()) / dd;
        if (0.0..=1.0).contains(&t) && best.is_none_or(|v| t < v) {
            best = Some(t);
        }
    }
    best
}

impl Lattice {
    /// An all-fluid box.
    pub fn fluid(n: [usize; 3]) -> Self {
        Lattice {
            n,
            solid: vec![false; n[0] * n[1] * n[2]],
            surface: None,
        }
    }

    /// A box whose voxel `(x, y, z)` is solid when `f(x, y, z)` (voxel indices).
    pub fn from_fn(n: [usize; 3], f: impl Fn(usize, usize, usize) -> bool + Sync) -> Self {
        let mut solid = vec![false; n[0] * n[1] * n[2]];
        solid
            .par_chunks_mut(n[0] * n[1])
            .enumerate()
            .for_each(|(z, slab)| {
                for y in 0..n[1] {
                    for x in 0..n[0] {
                        slab[x + n[0] * y] = f(x, y, z);
                    }
                }
            });
        Lattice {
            n,
            solid,
            surface: None,
        }
    }

    pub fn len(&self) -> usize {
        self.solid.len()
    }

    pub fn is_empty(&self) -> bool {
        self.solid.is_empty()
    }

    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.n[0] * (y + self.n[1] * z)
    }

    pub fn fluid_count(&self) -> usize {
        self.solid.iter().filter(|s| !**s).count()
    }

    /// Fluid fraction of the box.
    pub fn porosity(&self) -> f64 {
        self.fluid_count() as f64 / self.len().max(1) as f64
    }

    /// The box reflected about its upper face in each direction (2n per side), so a cut that
    /// does not match across opposite faces becomes periodic. The reflection planes are
    /// symmetry planes of the geometry, so the permeability tensor of a mirrored box is
    /// diagonal in the box axes by construction.
    pub fn mirrored(&self) -> Lattice {
        let [nx, ny, nz] = self.n;
        let src = |i: usize, n: usize| if i < n { i } else { 2 * n - 1 - i };
        let mut m = Lattice::from_fn([2 * nx, 2 * ny, 2 * nz], |x, y, z| {
            self.solid[self.index(src(x, nx), src(y, ny), src(z, nz))]
        });
        if let Some(s) = &self.surface {
            // Sphere images, one set per octant (bit k set: reflected along axis k, centre
            // coordinate c → 2n − c, the image of voxel i → 2n − 1 − i).
            let count = s.spheres.len();
            let mut spheres = Vec::with_capacity(8 * count);
            for o in 0..8 {
                for &(c, r) in &s.spheres {
                    let c = [0, 1, 2].map(|k| {
                        if o >> k & 1 == 1 {
                            2.0 * self.n[k] as f64 - c[k]
                        } else {
                            c[k]
                        }
                    });
                    spheres.push((c, r));
                }
            }
            let mut owner = vec![NO_SPHERE; m.len()];
            for z in 0..2 * nz {
                for y in 0..2 * ny {
                    for x in 0..2 * nx {
                        let o = (x >= nx) as usize
                            | ((y >= ny) as usize) << 1
                            | ((z >= nz) as usize) << 2;
                        let v = s.owner[self.index(src(x, nx), src(y, ny), src(z, nz))];
                        if v != NO_SPHERE {
                            owner[m.index(x, y, z)] = v + (o * count) as u32;
                        }
                    }
                }
            }
            m.surface = Some(Surface { spheres, owner });
        }
        m
    }

    /// The box with its axes permuted: new axis `a` is old axis `perm[a]`. Used to check that
    /// the tensor permutes with the geometry.
    pub fn permuted(&self, perm: [usize; 3]) -> Lattice {
        let n = [self.n[perm[0]], self.n[perm[1]], self.n[perm[2]]];
        let old_of = |x: usize, y: usize, z: usize| {
            let new = [x, y, z];
            let mut old = [0; 3];
            for a in 0..3 {
                old[perm[a]] = new[a];
            }
            self.index(old[0], old[1], old[2])
        };
        let mut p = Lattice::from_fn(n, |x, y, z| self.solid[old_of(x, y, z)]);
        if let Some(s) = &self.surface {
            let spheres = s
                .spheres
                .iter()
                .map(|&(c, r)| ([c[perm[0]], c[perm[1]], c[perm[2]]], r))
                .collect();
            let mut owner = vec![NO_SPHERE; p.len()];
            for z in 0..n[2] {
                for y in 0..n[1] {
                    for x in 0..n[0] {
                        owner[p.index(x, y, z)] = s.owner[old_of(x, y, z)];
                    }
                }
            }
            p.surface = Some(Surface { spheres, owner });
        }
        p
    }
}

/// Where the voxel cube sits in the pack and how fine it is (all SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cube {
    /// Centre of the cube, m.
    pub centre_m: [f64; 3],
    /// Edge actually voxelised (`voxels × voxel_m`), m.
    pub edge_m: f64,
    /// Voxel edge, m.
    pub voxel_m: f64,
    /// Voxels along each edge.
    pub voxels: usize,
}

/// The cube request: what the user gave, the rest defaulted from the pack.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CubeOptions {
    /// Centre, m (default: the centre of the pack's bounding box).
    pub centre_m: Option<[f64; 3]>,
    /// Edge, m (default: the largest cube about the centre that stays `margin` inside the
    /// bounding box).
    pub edge_m: Option<f64>,
    /// Voxel edge, m (default: the smallest grain diameter / 10).
    pub voxel_m: Option<f64>,
    /// Distance the default cube keeps from the bounding box, m (default: the largest grain
    /// diameter, which excludes the loose layer next to the walls).
    pub margin_m: Option<f64>,
}

/// The smallest grain diameter divided by this is the default voxel.
pub const DEFAULT_VOXELS_PER_DIAMETER: f64 = 10.0;
/// A voxel coarser than the smallest grain diameter divided by this is refused.
pub const MIN_VOXELS_PER_DIAMETER: f64 = 8.0;

impl CubeOptions {
    /// Resolve the defaults and check that the cube fits in the pack and is fine enough.
    pub fn resolve(&self, pack: &Pack) -> Result<Cube, StokesError> {
        if pack.is_empty() {
            return Err(StokesError::EmptyPack);
        }
        pack.validate()?;
        let (lo, hi) = pack.bounds();
        let d_min = 2.0 * pack.r_min();
        let voxel = self.voxel_m.unwrap_or(d_min / DEFAULT_VOXELS_PER_DIAMETER);
        if !(voxel.is_finite() && voxel > 0.0) {
            return Err(StokesError::InvalidOption {
                field: "voxel",
                value: voxel,
                allowed: "a finite length > 0".into(),
            });
        }
        if voxel > d_min / MIN_VOXELS_PER_DIAMETER * (1.0 + 1e-12) {
            return Err(StokesError::VoxelTooCoarse {
                voxel_m: voxel,
                d_min_m: d_min,
                max_voxel_m: d_min / MIN_VOXELS_PER_DIAMETER,
            });
        }
        let centre = self
            .centre_m
            .unwrap_or([0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])));
        if centre.iter().any(|c| !c.is_finite()) {
            return Err(StokesError::InvalidOption {
                field: "cube centre",
                value: centre
                    .iter()
                    .copied()
                    .find(|c| !c.is_finite())
                    .unwrap_or(0.0),
                allowed: "finite coordinates".into(),
            });
        }
        // The largest edge about this centre that stays `margin` inside the bounds.
        let margin = self.margin_m.unwrap_or(2.0 * pack.r_max());
        let fit_edge = (0..3)
            .map(|k| 2.0 * ((centre[k] - lo[k]).min(hi[k] - centre[k]) - margin))
            .fold(f64::INFINITY, f64::min);
        let edge_req = match self.edge_m {
            Some(e) => {
                if !(e.is_finite() && e > 0.0) {
                    return Err(StokesError::InvalidOption {
                        field: "cube edge",
                        value: e,
                        allowed: "a finite length > 0".into(),
                    });
                }
                e
            }
            None => fit_edge,
        };
        let voxels = (edge_req / voxel).round();
        if voxels < 4.0 {
            return Err(StokesError::CubeTooSmall {
                edge_m: edge_req,
                voxel_m: voxel,
            });
        }
        let voxels = voxels as usize;
        let edge = voxels as f64 * voxel;
        // The cube must lie inside the bounding box (the margin is only for the default).
        let tol = 1e-9 * (hi[0] - lo[0]).abs().max(edge);
        let max_edge = (0..3)
            .map(|k| 2.0 * (centre[k] - lo[k]).min(hi[k] - centre[k]))
            .fold(f64::INFINITY, f64::min);
        if edge > max_edge + tol {
            return Err(StokesError::CubeDoesNotFit {
                centre_m: centre,
                edge_m: edge,
                max_edge_m: max_edge.max(0.0),
                lo_m: lo,
                hi_m: hi,
            });
        }
        Ok(Cube {
            centre_m: centre,
            edge_m: edge,
            voxel_m: voxel,
            voxels,
        })
    }
}

/// Voxelise the spheres of `pack` in `cube` (voxel centre inside a sphere ⇒ solid).
pub fn voxelise(pack: &Pack, cube: &Cube) -> Lattice {
    let n = cube.voxels;
    let h = cube.voxel_m;
    let lo = [0, 1, 2].map(|k| cube.centre_m[k] - 0.5 * cube.edge_m);
    // Spheres binned by the z slabs they touch, so each slab is filled independently.
    let mut by_slab: Vec<Vec<usize>> = vec![Vec::new(); n];
    let range = |c: f64, r: f64, k: usize| -> Option<(usize, usize)> {
        // Voxel i has centre lo + (i + ½) h; it can be inside when |centre − c| ≤ r.
        let a = ((c - r - lo[k]) / h - 0.5).ceil();
        let b = ((c + r - lo[k]) / h - 0.5).floor();
        let a = a.max(0.0);
        let b = b.min(n as f64 - 1.0);
        (a <= b).then_some((a as usize, b as usize))
    };
    for (i, (c, &r)) in pack.centres.iter().zip(&pack.radii).enumerate() {
        if range(c[0], r, 0).is_none() || range(c[1], r, 1).is_none() {
            continue;
        }
        if let Some((z0, z1)) = range(c[2], r, 2) {
            for slab in &mut by_slab[z0..=z1] {
                slab.push(i);
            }
        }
    }
    let mut solid = vec![false; n * n * n];
    let mut owner = vec![NO_SPHERE; n * n * n];
    solid
        .par_chunks_mut(n * n)
        .zip(owner.par_chunks_mut(n * n))
        .zip(by_slab.par_iter())
        .enumerate()
        .for_each(|(z, ((slab, own), spheres))| {
            let zc = lo[2] + (z as f64 + 0.5) * h;
            for &i in spheres {
                let c = pack.centres[i];
                let r = pack.radii[i];
                let dz = zc - c[2];
                let rr = r * r - dz * dz;
                if rr < 0.0 {
                    continue;
                }
                let rc = rr.sqrt();
                let (Some((y0, y1)), Some((x0, x1))) = (range(c[1], rc, 1), range(c[0], rc, 0))
                else {
                    continue;
                };
                for y in y0..=y1 {
                    let dy = lo[1] + (y as f64 + 0.5) * h - c[1];
                    for x in x0..=x1 {
                        let dx = lo[0] + (x as f64 + 0.5) * h - c[0];
                        if dx * dx + dy * dy + dz * dz <= r * r {
                            slab[y * n + x] = true;
                            own[y * n + x] = i as u32;
                        }
                    }
                }
            }
        });
    let spheres = pack
        .centres
        .iter()
        .zip(&pack.radii)
        .map(|(c, &r)| ([0, 1, 2].map(|k| (c[k] - lo[k]) / h), r / h))
        .collect();
    Lattice {
        n: [n, n, n],
        solid,
        surface: Some(Surface { spheres, owner }),
    }
}

/// Whether a fluid cluster joins the two opposite faces normal to each axis (18-neighbour
/// connectivity, the links of the D3Q19 lattice; the box taken as non-periodic so the check
/// asks for a path through the pack itself, not one closed by the periodic wrap).
pub fn spanning(lat: &Lattice) -> [bool; 3] {
    let [nx, ny, _] = lat.n;
    const NONE: u32 = u32::MAX;
    let mut label = vec![NONE; lat.len()];
    let mut out = [false; 3];
    let mut stack = Vec::new();
    let mut next = 0u32;
    for start in 0..lat.len() {
        if lat.solid[start] || label[start] != NONE {
            continue;
        }
        let mut lo = [false; 3];
        let mut hi = [false; 3];
        label[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let p = [i % nx, (i / nx) % ny, i / (nx * ny)];
            for k in 0..3 {
                lo[k] |= p[k] == 0;
                hi[k] |= p[k] + 1 == lat.n[k];
            }
            for c in crate::lbm::C.iter().skip(1) {
                let q = [0, 1, 2].map(|k| p[k] as i64 + c[k] as i64);
                if (0..3).any(|k| q[k] < 0 || q[k] >= lat.n[k] as i64) {
                    continue;
                }
                let j = q[0] as usize + nx * (q[1] as usize + ny * q[2] as usize);
                if !lat.solid[j] && label[j] == NONE {
                    label[j] = next;
                    stack.push(j);
                }
            }
        }
        for k in 0..3 {
            out[k] |= lo[k] && hi[k];
        }
        next += 1;
    }
    out
}

/// A simple-cubic cell of side `n` voxels with one sphere of radius `a` voxels at its centre
/// (the voxel-centre rule), for the Zick & Homsy check.
pub fn sc_sphere_cell(n: usize, a: f64) -> Lattice {
    let c = 0.5 * n as f64;
    let mut lat = Lattice::from_fn([n, n, n], |x, y, z| {
        let d = [x, y, z].map(|i| i as f64 + 0.5 - c);
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= a * a
    });
    let owner = lat
        .solid
        .iter()
        .map(|&s| if s { 0 } else { NO_SPHERE })
        .collect();
    lat.surface = Some(Surface {
        spheres: vec![([c; 3], a)],
        owner,
    });
    lat
}
