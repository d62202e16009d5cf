//! The permeability tensor from the three forcings (docs/physics.md §17.5): column `j` is
//! `μ⟨u⟩_j / f_j`; the symmetric part gives principal values and axes, the antisymmetric
//! part is an error measure (Onsager: the exact tensor is symmetric).

use serde::{Deserialize, Serialize};

/// Same fields as the pore-network tensor (`sandpack_pnm::TensorFit`), so both can be read
/// by the same code; `rel_residual` has no meaning here and is absent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PermeabilityTensor {
    /// `k_ij = μ ⟨u_i⟩_j / f_j`, m² (not symmetrised).
    pub k_raw_m2: [[f64; 3]; 3],
    /// Symmetric part, m².
    pub k_m2: [[f64; 3]; 3],
    /// `‖K − Kᵀ‖_F / ‖K + Kᵀ‖_F`.
    pub asymmetry: f64,
    /// Eigenvalues of the symmetric part, largest first, m².
    pub principal_m2: [f64; 3],
    /// Matching unit eigenvectors (`principal_axes[k]` belongs to `principal_m2[k]`).
    pub principal_axes: [[f64; 3]; 3],
}

impl PermeabilityTensor {
    pub fn from_raw(k: [[f64; 3]; 3]) -> Self {
        let mut s = [[0.0; 3]; 3];
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] = 0.5 * (k[i][j] + k[j][i]);
                num += (k[i][j] - k[j][i]).powi(2);
                den += (k[i][j] + k[j][i]).powi(2);
            }
        }
        let (vals, vecs) = sym_eigen(s);
        PermeabilityTensor {
            k_raw_m2: k,
            k_m2: s,
            asymmetry: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
            principal_m2: vals,
            principal_axes: vecs,
        }
    }

    /// The tensor with every entry multiplied by `s` (voxel² → m²).
    pub fn scaled(k: [[f64; 3]; 3], s: f64) -> Self {
        Self::from_raw(k.map(|row| row.map(|v| v * s)))
    }
}

/// Eigenvalues (largest first) and unit eigenvectors of a symmetric 3×3 matrix, by cyclic
/// Jacobi rotations (exact to round-off, no dependencies). Each eigenvector's sign is fixed
/// so its largest component is positive, which makes axes comparable between runs.
pub fn sym_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J with J the rotation in the (p, q) plane.
            for row in a.iter_mut() {
                let akp = row[p];
                let akq = row[q];
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in &mut v {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| {
        let mut e = [v[0][i], v[1][i], v[2][i]];
        let big = (0..3)
            .max_by(|&x, &y| e[x].abs().total_cmp(&e[y].abs()))
            .unwrap_or(0);
        if e[big] < 0.0 {
            e = e.map(|c| -c);
        }
        e
    });
    (vals, vecs)
}

/// Angle in degrees between two axes (directions without sign).
pub fn axis_angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let nb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    let c = ((a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb))
        .abs()
        .min(1.0);
    c.acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_of_rotated_diagonal() {
        // R diag(3, 2, 1) Rᵀ with R a rotation about z by 30° then about x by 40°.
        let (a, b) = (30f64.to_radians(), 40f64.to_radians());
        let rz = [
            [a.cos(), -a.sin(), 0.0],
            [a.sin(), a.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, b.cos(), -b.sin()],
            [0.0, b.sin(), b.cos()],
        ];
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| rx[i][k] * rz[k][j]).sum();
            }
        }
        let d = [3.0, 2.0, 1.0];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum();
            }
        }
        let (vals, vecs) = sym_eigen(m);
        for k in 0..3 {
            assert!((vals[k] - d[k]).abs() < 1e-12, "{vals:?}");
            let col = [r[0][k], r[1][k], r[2][k]];
            assert!(axis_angle_deg(vecs[k], col) < 1e-6);
        }
    }

    #[test]
    fn asymmetry_measure() {
        let t = PermeabilityTensor::from_raw([[1.0, 0.1, 0.0], [-0.1, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(t.asymmetry > 0.0 && t.k_m2[0][1] == 0.0);
        assert_eq!(t.principal_m2, [1.0, 1.0, 1.0]);
    }
}
