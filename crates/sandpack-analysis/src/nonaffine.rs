//! Non-affine particle displacements between two snapshots (thesis §2.4.2, Fig. 2.13 and 3.23;
//! docs/physics.md §13.2) and the local D²_min of Falk & Langer (1998, Phys. Rev. E 57:7192).
//!
//! The homogeneous (affine) deformation is the one the boundaries impose: each axis of the
//! reference boundary box is stretched about its centre to the current box and the centre is
//! translated, `x_aff = c₁ + diag(L₁/L₀)(x₀ − c₀)` — docs/physics.md §13.2 with
//! `F = diag(1−ε_x, 1−ε_y, 1−ε_z)`, `ε_k = (L₀−L₁)/L₀`, `u_c = c₁ − c₀`. The thesis's
//! displacement map draws, for each particle, the vector from this "virtual" affine position
//! to the real final position: `δu = x₁ − x_aff`.
//!
//! D²_min (docs/physics.md §13.2): for particle 0 with neighbours n within a cut-off in the
//! reference snapshot, `X = Σ r(t)⊗r(0)`, `Y = Σ r(0)⊗r(0)`, `J = X Y⁻¹`,
//! `D² = Σ |r(t) − J r(0)|²`; undefined (None) with fewer than three neighbours or coplanar
//! neighbours (Y singular).

use std::collections::HashMap;

use rayon::prelude::*;
use sandpack_pack::{Boundary, Pack, Snapshot};
use serde::Serialize;

use crate::grid::RangeGrid;
use crate::{AnalysisError, Axis, Result, check_boundary, check_positive};

/// The homogeneous deformation between two boundary boxes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AffineMap {
    /// `L₁/L₀` along x, y, z.
    pub stretch: [f64; 3],
    pub centre0: [f64; 3],
    pub centre1: [f64; 3],
}

impl AffineMap {
    pub fn from_boundaries(b0: &Boundary, b1: &Boundary) -> Result<Self> {
        check_boundary(b0)?;
        check_boundary(b1)?;
        let mut stretch = [0.0; 3];
        let mut centre0 = [0.0; 3];
        let mut centre1 = [0.0; 3];
        for k in 0..3 {
            stretch[k] = (b1.hi[k] - b1.lo[k]) / (b0.hi[k] - b0.lo[k]);
            centre0[k] = 0.5 * (b0.lo[k] + b0.hi[k]);
            centre1[k] = 0.5 * (b1.lo[k] + b1.hi[k]);
        }
        Ok(AffineMap {
            stretch,
            centre0,
            centre1,
        })
    }

    /// Where the homogeneous deformation takes the reference point `x0`.
    pub fn apply(&self, x0: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| self.centre1[k] + self.stretch[k] * (x0[k] - self.centre0[k]))
    }

    /// Boundary strains `(L₀ − L₁)/L₀` per axis, compression positive.
    pub fn strains(&self) -> [f64; 3] {
        self.stretch.map(|s| 1.0 - s)
    }
}

/// Displacements of the particles present in both snapshots, in reference order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisplacementField {
    pub map: AffineMap,
    /// Particle ids (or reference indices for packs without ids).
    pub ids: Vec<u64>,
    pub reference: Vec<[f64; 3]>,
    pub current: Vec<[f64; 3]>,
    /// The affine ("virtual") position `x_aff`.
    pub affine: Vec<[f64; 3]>,
    /// Total displacement `x₁ − x₀`.
    pub displacement: Vec<[f64; 3]>,
    /// Non-affine displacement `x₁ − x_aff`.
    pub nonaffine: Vec<[f64; 3]>,
    /// Mean |δu|, m.
    pub mean_nonaffine: f64,
    /// Mean |δu| / (d̄ ε_max): the dimensionless fluctuation of docs/physics.md §13.2 (None when
    /// the boundaries did not move).
    pub fluctuation: Option<f64>,
    /// Current boundary, for slice checks.
    pub boundary: Boundary,
}

/// Particles of one slab of a displacement field, with in-plane coordinates for a quiver plot:
/// arrows from the affine position `(u, v)` by `(du, dv)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisplacementSlice {
    pub normal: Axis,
    pub position: f64,
    pub half_thickness: f64,
    pub u_axis: Axis,
    pub v_axis: Axis,
    /// Indices into the field's vectors.
    pub indices: Vec<usize>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub du: Vec<f64>,
    pub dv: Vec<f64>,
    /// Out-of-plane component of δu.
    pub dn: Vec<f64>,
}

fn ids_of(p: &Pack) -> Vec<u64> {
    match &p.ids {
        Some(ids) => ids.clone(),
        None => (0..p.len() as u64).collect(),
    }
}

/// Non-affine displacements between two snapshots, particles matched by id.
pub fn displacements(s0: &Snapshot, s1: &Snapshot) -> Result<DisplacementField> {
    displacements_between(&s0.pack, &s0.boundary, &s1.pack, &s1.boundary)
}

/// Non-affine displacements between two packs and their boundaries, particles matched by id
/// (by index when a pack has no ids; then both must have the same length).
pub fn displacements_between(
    p0: &Pack,
    b0: &Boundary,
    p1: &Pack,
    b1: &Boundary,
) -> Result<DisplacementField> {
    p0.validate()?;
    p1.validate()?;
    let map = AffineMap::from_boundaries(b0, b1)?;
    if p0.ids.is_none() != p1.ids.is_none() || (p0.ids.is_none() && p0.len() != p1.len()) {
        return Err(AnalysisError::NoCommonParticles {
            detail: "one pack has ids and the other not, or index matching with unequal sizes",
        });
    }
    let ids0 = ids_of(p0);
    let lookup: HashMap<u64, usize> = ids_of(p1)
        .into_iter()
        .enumerate()
        .map(|(i, id)| (id, i))
        .collect();
    let mut f = DisplacementField {
        map,
        ids: Vec::new(),
        reference: Vec::new(),
        current: Vec::new(),
        affine: Vec::new(),
        displacement: Vec::new(),
        nonaffine: Vec::new(),
        mean_nonaffine: 0.0,
        fluctuation: None,
        boundary: *b1,
    };
    let mut dsum = 0.0;
    for (i, id) in ids0.iter().enumerate() {
        let Some(&j) = lookup.get(id) else { continue };
        let x0 = p0.centres[i];
        let x1 = p1.centres[j];
        let xa = map.apply(x0);
        f.ids.push(*id);
        f.reference.push(x0);
        f.current.push(x1);
        f.affine.push(xa);
        f.displacement.push(std::array::from_fn(|k| x1[k] - x0[k]));
        f.nonaffine.push(std::array::from_fn(|k| x1[k] - xa[k]));
        dsum += 2.0 * p0.radii[i];
    }
    if f.ids.is_empty() {
        return Err(AnalysisError::NoCommonParticles {
            detail: "no id of the reference pack is in the current pack",
        });
    }
    let n = f.ids.len() as f64;
    f.mean_nonaffine = f.nonaffine.iter().map(|d| norm(*d)).sum::<f64>() / n;
    let eps = map.strains().iter().fold(0.0f64, |m, e| m.max(e.abs()));
    if eps > 0.0 {
        f.fluctuation = Some(f.mean_nonaffine / (dsum / n * eps));
    }
    Ok(f)
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

impl DisplacementField {
    /// The particles whose affine position lies within `half_thickness` of the plane
    /// `x_normal = position`. The plane must cut the current boundary.
    pub fn slice(
        &self,
        normal: Axis,
        position: f64,
        half_thickness: f64,
    ) -> Result<DisplacementSlice> {
        check_positive("half_thickness", half_thickness)?;
        crate::check_finite("position", position)?;
        let n = normal.index();
        let (lo, hi) = (self.boundary.lo[n], self.boundary.hi[n]);
        if position < lo || position > hi {
            return Err(AnalysisError::OutOfRange {
                field: "position",
                value: position,
                min: lo,
                max: hi,
            });
        }
        let (ua, va) = normal.in_plane();
        let (iu, iv) = (ua.index(), va.index());
        let mut s = DisplacementSlice {
            normal,
            position,
            half_thickness,
            u_axis: ua,
            v_axis: va,
            indices: Vec::new(),
            u: Vec::new(),
            v: Vec::new(),
            du: Vec::new(),
            dv: Vec::new(),
            dn: Vec::new(),
        };
        for (i, (xa, d)) in self.affine.iter().zip(&self.nonaffine).enumerate() {
            if (xa[n] - position).abs() <= half_thickness {
                s.indices.push(i);
                s.u.push(xa[iu]);
                s.v.push(xa[iv]);
                s.du.push(d[iu]);
                s.dv.push(d[iv]);
                s.dn.push(d[n]);
            }
        }
        Ok(s)
    }
}

/// Indices of the points whose coordinate along `normal` is within `half_thickness` of
/// `position`.
pub fn slab_indices(
    points: &[[f64; 3]],
    normal: Axis,
    position: f64,
    half_thickness: f64,
) -> Vec<usize> {
    let n = normal.index();
    points
        .iter()
        .enumerate()
        .filter(|(_, p)| (p[n] - position).abs() <= half_thickness)
        .map(|(i, _)| i)
        .collect()
}

/// D²_min per particle of a displacement field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct D2Min {
    pub cutoff: f64,
    /// `D²_min`, m² (None: fewer than 3 neighbours or coplanar neighbours).
    pub d2min: Vec<Option<f64>>,
    /// `D²_min / (N_n d̄²)`, with d̄ the mean diameter of the pack (dimensionless).
    pub normalised: Vec<Option<f64>>,
    pub neighbours: Vec<u32>,
}

/// D²_min of every particle of `field` over its neighbours within `cutoff` (centre distance)
/// in the reference configuration. `mean_diameter` normalises (docs/physics.md §13.2).
pub fn d2min(field: &DisplacementField, cutoff: f64, mean_diameter: f64) -> Result<D2Min> {
    check_positive("cutoff", cutoff)?;
    check_positive("mean_diameter", mean_diameter)?;
    let x0 = &field.reference;
    let x1 = &field.current;
    let grid = RangeGrid::new(x0, cutoff);
    let c2 = cutoff * cutoff;
    let res: Vec<(Option<f64>, u32)> = (0..x0.len())
        .into_par_iter()
        .map(|i| {
            let p = x0[i];
            let mut nb = Vec::new();
            grid.visit(
                [p[0] - cutoff, p[1] - cutoff, p[2] - cutoff],
                [p[0] + cutoff, p[1] + cutoff, p[2] + cutoff],
                |j| {
                    if j != i {
                        let r0: [f64; 3] = std::array::from_fn(|k| x0[j][k] - p[k]);
                        if r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2] <= c2 {
                            let r1: [f64; 3] = std::array::from_fn(|k| x1[j][k] - x1[i][k]);
                            nb.push((r0, r1));
                        }
                    }
                },
            );
            (d2min_of(&nb), nb.len() as u32)
        })
        .collect();
    let normalised = res
        .iter()
        .map(|(d, n)| d.map(|d| d / (*n as f64 * mean_diameter * mean_diameter)))
        .collect();
    Ok(D2Min {
        cutoff,
        d2min: res.iter().map(|r| r.0).collect(),
        normalised,
        neighbours: res.iter().map(|r| r.1).collect(),
    })
}

fn d2min_of(nb: &[([f64; 3], [f64; 3])]) -> Option<f64> {
    use nalgebra::{Matrix3, Vector3};
    if nb.len() < 3 {
        return None;
    }
    let mut x = Matrix3::zeros();
    let mut y = Matrix3::zeros();
    for (r0, r1) in nb {
        let a = Vector3::from(*r0);
        let b = Vector3::from(*r1);
        x += b * a.transpose();
        y += a * a.transpose();
    }
    // Reject near-coplanar neighbourhoods: Y's determinant against its trace³ scale.
    let tr = y.trace();
    if y.determinant().abs() <= 1e-10 * tr * tr * tr {
        return None;
    }
    let j = x * y.try_inverse()?;
    let d: f64 = nb
        .iter()
        .map(|(r0, r1)| (Vector3::from(*r1) - j * Vector3::from(*r0)).norm_squared())
        .sum();
    Some(d)
}
