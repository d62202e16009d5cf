//! The shared sphere-pack type.
//!
//! A [`Pack`] is what every stage after the engine consumes: sphere centres and radii (SI,
//! metres), with optional stable ids and size classes. The pore network (`sandpack-pnm`) and
//! the failure analysis (`sandpack-analysis`) take a `Pack`, never the engine's state, so they
//! run unchanged on packs written by YADE, LIGGGHTS, PFC or a micro-CT segmentation.

use serde::{Deserialize, Serialize};

pub mod grid;

/// One error type for invalid packs; file-level context (file name, line) is added by the
/// reader in `sandpack-io`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PackError {
    #[error("sphere {index}: {field} = {value} is not finite")]
    NotFinite {
        index: usize,
        field: &'static str,
        value: f64,
    },
    #[error("sphere {index}: radius {value} must be > 0")]
    NonPositiveRadius { index: usize, value: f64 },
    #[error("{what} has {got} entries but the pack has {expected} spheres")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}

/// A set of spheres. Centres and radii in metres.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Pack {
    pub centres: Vec<[f64; 3]>,
    pub radii: Vec<f64>,
    /// Stable particle ids (the engine's ids); `None` for packs from elsewhere.
    pub ids: Option<Vec<u64>>,
    /// Size class (bin index of the grain-size distribution), when known.
    pub classes: Option<Vec<u32>>,
}

impl Pack {
    /// A pack from centres and radii, checked: every value finite, every radius > 0.
    pub fn new(centres: Vec<[f64; 3]>, radii: Vec<f64>) -> Result<Self, PackError> {
        let p = Pack {
            centres,
            radii,
            ids: None,
            classes: None,
        };
        p.validate()?;
        Ok(p)
    }

    /// Check the invariants that every consumer relies on.
    pub fn validate(&self) -> Result<(), PackError> {
        let n = self.centres.len();
        if self.radii.len() != n {
            return Err(PackError::LengthMismatch {
                what: "radii",
                got: self.radii.len(),
                expected: n,
            });
        }
        if let Some(ids) = &self.ids
            && ids.len() != n
        {
            return Err(PackError::LengthMismatch {
                what: "ids",
                got: ids.len(),
                expected: n,
            });
        }
        if let Some(c) = &self.classes
            && c.len() != n
        {
            return Err(PackError::LengthMismatch {
                what: "classes",
                got: c.len(),
                expected: n,
            });
        }
        for (i, (c, &r)) in self.centres.iter().zip(&self.radii).enumerate() {
            for (k, &v) in c.iter().enumerate() {
                if !v.is_finite() {
                    return Err(PackError::NotFinite {
                        index: i,
                        field: ["x", "y", "z"][k],
                        value: v,
                    });
                }
            }
            if !r.is_finite() {
                return Err(PackError::NotFinite {
                    index: i,
                    field: "r",
                    value: r,
                });
            }
            if r <= 0.0 {
                return Err(PackError::NonPositiveRadius { index: i, value: r });
            }
        }
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.centres.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Largest radius (0 for an empty pack).
    pub fn r_max(&self) -> f64 {
        self.radii.iter().copied().fold(0.0, f64::max)
    }

    /// Smallest radius (`f64::INFINITY` for an empty pack).
    pub fn r_min(&self) -> f64 {
        self.radii.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Unweighted mean of the centres.
    pub fn centroid(&self) -> [f64; 3] {
        let n = self.len().max(1) as f64;
        let mut s = [0.0; 3];
        for c in &self.centres {
            for k in 0..3 {
                s[k] += c[k];
            }
        }
        [s[0] / n, s[1] / n, s[2] / n]
    }

    /// Axis-aligned bounds of the spheres (centre ± radius): (min, max).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (c, &r) in self.centres.iter().zip(&self.radii) {
            for k in 0..3 {
                lo[k] = lo[k].min(c[k] - r);
                hi[k] = hi[k].max(c[k] + r);
            }
        }
        (lo, hi)
    }

    /// Total solid volume Σ 4/3 π r³ (overlaps not subtracted).
    pub fn solid_volume(&self) -> f64 {
        self.radii
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum()
    }

    /// A copy with every coordinate and radius multiplied by `s`.
    pub fn scaled(&self, s: f64) -> Pack {
        let mut p = self.clone();
        for c in &mut p.centres {
            for v in c.iter_mut() {
                *v *= s;
            }
        }
        for r in &mut p.radii {
            *r *= s;
        }
        p
    }

    /// A copy with every centre mapped by the 3×3 matrix `m` (row-major) about `origin`.
    pub fn transformed(&self, m: [[f64; 3]; 3], origin: [f64; 3]) -> Pack {
        let mut p = self.clone();
        for c in &mut p.centres {
            let d = [c[0] - origin[0], c[1] - origin[1], c[2] - origin[2]];
            for (k, row) in m.iter().enumerate() {
                c[k] = origin[k] + row[0] * d[0] + row[1] * d[1] + row[2] * d[2];
            }
        }
        p
    }
}

/// Eigen-decomposition of a symmetric 3×3 matrix: eigenvalues in ascending order and the
/// matching unit eigenvectors (columns, as rows of the returned array: `vecs[k]` belongs to
/// `vals[k]`). Shared by fabric, stress and permeability tensors.
pub fn sym3_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let a = nalgebra::Matrix3::from_fn(|i, j| 0.5 * (m[i][j] + m[j][i]));
    let e = a.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| e.eigenvalues[i].total_cmp(&e.eigenvalues[j]));
    let mut vals = [0.0; 3];
    let mut vecs = [[0.0; 3]; 3];
    for (k, &i) in idx.iter().enumerate() {
        vals[k] = e.eigenvalues[i];
        let v = e.eigenvectors.column(i);
        vecs[k] = [v[0], v[1], v[2]];
    }
    (vals, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_nan_and_negative_radius() {
        assert!(matches!(
            Pack::new(vec![[0.0, f64::NAN, 0.0]], vec![1.0]),
            Err(PackError::NotFinite { field: "y", .. })
        ));
        assert!(matches!(
            Pack::new(vec![[0.0; 3]], vec![-1.0]),
            Err(PackError::NonPositiveRadius { index: 0, .. })
        ));
    }

    #[test]
    fn eigen_of_diagonal_is_sorted() {
        let (v, e) = sym3_eigen([[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]);
        assert_eq!(v, [1.0, 2.0, 3.0]);
        assert!((e[0][1].abs() - 1.0).abs() < 1e-12);
        assert!((e[2][0].abs() - 1.0).abs() < 1e-12);
    }
}

/// How a bond failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrackMode {
    Tensile,
    Shear,
}

/// One broken parallel bond (a micro-crack), as the engine records it and the analysis reads
/// it (thesis 2.4.4; docs/physics.md §5.4). Stresses tension-positive for `normal_stress`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crack {
    pub step: u64,
    pub time: f64,
    /// Axial strain of the running procedure at breakage, when a procedure sets one.
    pub axial_strain: Option<f64>,
    /// Bond centre, m.
    pub position: [f64; 3],
    /// Unit normal of the crack plane: the line of centres.
    pub normal: [f64; 3],
    /// Disk radius (mean of the two particle radii, as in the thesis), m.
    pub radius: f64,
    /// Disk thickness: the gap between the two surfaces at breakage (≥ 0), m.
    pub thickness: f64,
    pub mode: CrackMode,
    pub ids: [u64; 2],
    /// Maximum normal stress on the bond periphery at failure, Pa (tension positive).
    pub normal_stress: f64,
    /// Maximum shear stress on the bond periphery at failure, Pa.
    pub shear_stress: f64,
}

/// What a contact touches on its second side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Other {
    Particle(u64),
    Wall(u32),
}

/// A contact as seen from outside the engine (for sliding maps, fabric, snapshots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactRecord {
    /// Stable id of the first particle (the smaller id for particle pairs).
    pub a: u64,
    pub b: Other,
    /// Contact point, m.
    pub point: [f64; 3],
    /// Unit normal from `a` to `b`.
    pub normal: [f64; 3],
    /// Normal force, N, compression positive.
    pub normal_force: f64,
    /// Shear force vector, N.
    pub shear_force: [f64; 3],
    /// At the Coulomb limit (|Fs| ≥ μ Fn within round-off).
    pub sliding: bool,
    /// Carries an intact parallel bond.
    pub bonded: bool,
}

/// The specimen's current outer boundary as an axis-aligned box (for a cylinder, the box
/// around it), used to build the affine displacement field between two snapshots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

/// A saved state of an experiment that the analysis can work on without the engine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub step: u64,
    pub time: f64,
    pub axial_strain: f64,
    pub pack: Pack,
    pub contacts: Vec<ContactRecord>,
    pub boundary: Boundary,
}

/// A lower-hemisphere projection of directions (axes, plane poles) onto the unit circle, the
/// one used by the crack statistics, the permeability axes and every stereonet figure
/// (docs/physics.md §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Projection {
    /// Stereographic (Wulff net), r = tan(θ/2): angles preserved; the thesis's.
    EqualAngle,
    /// Lambert azimuthal (Schmidt net), r = √2·sin(θ/2): areas preserved, for densities.
    #[default]
    EqualArea,
}

impl Projection {
    /// Radius in the unit circle of a direction at angle `theta` (rad) from the downward
    /// vertical.
    pub fn radius(self, theta: f64) -> f64 {
        match self {
            Projection::EqualArea => std::f64::consts::SQRT_2 * (theta / 2.0).sin(),
            Projection::EqualAngle => (theta / 2.0).tan(),
        }
    }

    /// Position in the unit circle of the line along `d` (any length, either sense): its
    /// lower-hemisphere end `l` maps to `(l_x, l_y)·s` with `s = 1/(1 − l_z)` (equal angle)
    /// or `1/√(1 − l_z)` (equal area). None for a zero or non-finite vector.
    pub fn project(self, d: [f64; 3]) -> Option<[f64; 2]> {
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(len.is_finite() && len > 0.0) {
            return None;
        }
        let u = [d[0] / len, d[1] / len, d[2] / len];
        // Up first, then down: a horizontal line keeps the end opposite to `d`.
        let up = if u[2] < 0.0 { [-u[0], -u[1], -u[2]] } else { u };
        let l = [-up[0], -up[1], -up[2]];
        let s = match self {
            Projection::EqualAngle => 1.0 / (1.0 - l[2]),
            Projection::EqualArea => 1.0 / (1.0 - l[2]).sqrt(),
        };
        Some([l[0] * s, l[1] * s])
    }

    /// The lower-hemisphere unit vector that projects to `p` (|p| ≤ 1), or None outside.
    pub fn unproject(self, p: [f64; 2]) -> Option<[f64; 3]> {
        let r2 = p[0] * p[0] + p[1] * p[1];
        if r2 > 1.0 + 1e-12 {
            return None;
        }
        let r2 = r2.min(1.0);
        Some(match self {
            Projection::EqualAngle => {
                let d = 1.0 + r2;
                [2.0 * p[0] / d, 2.0 * p[1] / d, (r2 - 1.0) / d]
            }
            Projection::EqualArea => {
                let s = (2.0 - r2).sqrt();
                [p[0] * s, p[1] * s, r2 - 1.0]
            }
        })
    }
}
