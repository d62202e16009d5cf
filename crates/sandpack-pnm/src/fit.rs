//! Fits of the directional permeabilities (thesis 2.5.2; docs/physics.md §10.6).
//!
//! - [`sphere_fit`]: the isotropic value. The points `√k_d n_d` are fitted by a sphere about
//!   the origin in least squares, `ρ = mean √k_d`; `K_iso = ρ²`, error = rms(√k_d − ρ)/ρ.
//! - [`ellipsoid_fit`]: the thesis's permeability ellipsoid. The points `x_d = √(k_d/K0) n_d`
//!   are fitted by a centred quadric `xᵀ M x = 1` (6 unknowns, least squares); its semi-axes
//!   `1/√λ_i` are the principal values of `√(K/K0)`, its eigenvectors the principal directions.
//!   The data are symmetric under `n → −n`, so the linear terms of the thesis's general
//!   ellipsoid vanish and are not fitted.
//! - [`tensor_fit`]: beyond the thesis, the permeability tensor from the volume-averaged flux
//!   and gradient vectors of every direction: `μ q̄_d = K g_d` in least squares over a general
//!   3×3 `K` (9 unknowns); its asymmetry `‖K − Kᵀ‖/‖K + Kᵀ‖` is an error measure, the
//!   symmetric part gives principal permeabilities and directions.
//!
//! Which is which (docs/physics.md §10.6): the scalar 58-sector value is neither the gradient-
//! direction `nᵀKn` nor the flux-direction `1/(nᵀK⁻¹n)` exactly, so the √K surface is only
//! approximately an ellipsoid, and its principal ratios are compressed relative to the
//! tensor's. The tensor fit measures `K` itself.

use serde::{Deserialize, Serialize};

use crate::PnmError;

/// Sphere fitted to `√k_d n_d`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereFit {
    /// Isotropic permeability `ρ²`, in the unit of the values fitted (m² for raw values).
    pub k_iso: f64,
    /// Relative rms deviation of `√k_d` from the sphere.
    pub rel_rms_error: f64,
}

/// Ellipsoid fitted to `√(k_d / K0) n_d`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EllipsoidFit {
    /// The quadric `M` of `xᵀ M x = 1`.
    pub quadric: [[f64; 3]; 3],
    /// Semi-axes (principal values of √(K/K0)), largest first.
    pub semi_axes: [f64; 3],
    /// Unit principal directions, `axes[k]` belongs to `semi_axes[k]`.
    pub axes: [[f64; 3]; 3],
    /// Principal values of K/K0 (`semi_axes²`).
    pub k_ratio: [f64; 3],
    /// Principal permeabilities `K0 · k_ratio`, m², when K0 is one value; `None` for a
    /// per-direction K0 (the ratios have no single scale).
    pub k_m2: Option<[f64; 3]>,
    /// Relative rms radial deviation of the points from the ellipsoid.
    pub rel_rms_error: f64,
}

/// Permeability tensor fitted to flux and gradient vectors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TensorFit {
    /// General least-squares `K`, m² (not symmetrised).
    pub k_raw_m2: [[f64; 3]; 3],
    /// Symmetric part, m².
    pub k_m2: [[f64; 3]; 3],
    /// `‖K − Kᵀ‖_F / ‖K + Kᵀ‖_F`.
    pub asymmetry: f64,
    /// Eigenvalues of the symmetric part, largest first, m².
    pub principal_m2: [f64; 3],
    /// Matching unit eigenvectors.
    pub principal_axes: [[f64; 3]; 3],
    /// `‖K g − μ q̄‖ / ‖μ q̄‖` over all directions.
    pub rel_residual: f64,
}

/// Isotropic fit of the values `k` (any positive unit).
pub fn sphere_fit(k: &[f64]) -> Result<SphereFit, PnmError> {
    if k.is_empty() || k.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(PnmError::Fit {
            what: "sphere",
            reason: "needs finite positive directional values".into(),
        });
    }
    let n = k.len() as f64;
    let rho = k.iter().map(|v| v.sqrt()).sum::<f64>() / n;
    let rms = (k.iter().map(|v| (v.sqrt() - rho).powi(2)).sum::<f64>() / n).sqrt();
    Ok(SphereFit {
        k_iso: rho * rho,
        rel_rms_error: rms / rho,
    })
}

fn sorted_desc(vals: [f64; 3], vecs: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    ([vals[2], vals[1], vals[0]], [vecs[2], vecs[1], vecs[0]])
}

/// Ellipsoid through the points `ρ_d n_d` (`ρ_d = √(k_d/K0)`); `k0` converts the ratios back
/// to m².
pub fn ellipsoid_fit(
    dirs: &[[f64; 3]],
    rho: &[f64],
    k0: Option<f64>,
) -> Result<EllipsoidFit, PnmError> {
    if dirs.len() != rho.len() || dirs.len() < 6 {
        return Err(PnmError::Fit {
            what: "ellipsoid",
            reason: format!("needs ≥ 6 points, got {}", dirs.len().min(rho.len())),
        });
    }
    let n = dirs.len();
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, 6);
    let b = nalgebra::DVector::<f64>::from_element(n, 1.0);
    for (i, (d, &r)) in dirs.iter().zip(rho).enumerate() {
        let x = [d[0] * r, d[1] * r, d[2] * r];
        let row = [
            x[0] * x[0],
            x[1] * x[1],
            x[2] * x[2],
            2.0 * x[0] * x[1],
            2.0 * x[0] * x[2],
            2.0 * x[1] * x[2],
        ];
        for (j, v) in row.iter().enumerate() {
            a[(i, j)] = *v;
        }
    }
    let m = a
        .svd(true, true)
        .solve(&b, 1e-13)
        .map_err(|e| PnmError::Fit {
            what: "ellipsoid",
            reason: e.to_string(),
        })?;
    let q = [[m[0], m[3], m[4]], [m[3], m[1], m[5]], [m[4], m[5], m[2]]];
    let (vals, vecs) = sandpack_pack::sym3_eigen(q);
    if vals[0] <= 0.0 {
        return Err(PnmError::Fit {
            what: "ellipsoid",
            reason: format!("quadric is not an ellipsoid (eigenvalues {vals:?})"),
        });
    }
    // Smallest eigenvalue ↔ longest semi-axis.
    let semi = [
        1.0 / vals[0].sqrt(),
        1.0 / vals[1].sqrt(),
        1.0 / vals[2].sqrt(),
    ];
    let mut err = 0.0;
    for (d, &r) in dirs.iter().zip(rho) {
        let mut qn = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                qn += d[i] * q[i][j] * d[j];
            }
        }
        err += (r - 1.0 / qn.sqrt()).powi(2);
    }
    let mean_r = rho.iter().sum::<f64>() / n as f64;
    let ratio = semi.map(|s| s * s);
    Ok(EllipsoidFit {
        quadric: q,
        semi_axes: semi,
        axes: vecs,
        k_ratio: ratio,
        k_m2: k0.map(|k0| ratio.map(|r| r * k0)),
        rel_rms_error: (err / n as f64).sqrt() / mean_r,
    })
}

/// Least-squares `K` from `μ q̄_d = K g_d` (`g` = mean −∇p in Pa/m, `q̄` in m/s).
pub fn tensor_fit(
    grad: &[[f64; 3]],
    flux: &[[f64; 3]],
    viscosity: f64,
) -> Result<TensorFit, PnmError> {
    if grad.len() != flux.len() || grad.len() < 3 {
        return Err(PnmError::Fit {
            what: "tensor",
            reason: format!("needs ≥ 3 directions, got {}", grad.len().min(flux.len())),
        });
    }
    let mut gg = nalgebra::Matrix3::<f64>::zeros();
    let mut qg = nalgebra::Matrix3::<f64>::zeros();
    for (g, q) in grad.iter().zip(flux) {
        let gv = nalgebra::Vector3::from(*g);
        let qv = nalgebra::Vector3::from(*q) * viscosity;
        gg += gv * gv.transpose();
        qg += qv * gv.transpose();
    }
    let inv = gg.try_inverse().ok_or_else(|| PnmError::Fit {
        what: "tensor",
        reason: "the gradients do not span three dimensions".into(),
    })?;
    let k = qg * inv;
    let sym = (k + k.transpose()) * 0.5;
    let asym = (k - k.transpose()).norm() / (k + k.transpose()).norm().max(f64::MIN_POSITIVE);
    let mut res = 0.0;
    let mut tot = 0.0;
    for (g, q) in grad.iter().zip(flux) {
        let qv = nalgebra::Vector3::from(*q) * viscosity;
        res += (k * nalgebra::Vector3::from(*g) - qv).norm_squared();
        tot += qv.norm_squared();
    }
    let to_arr = |m: nalgebra::Matrix3<f64>| {
        [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ]
    };
    let (vals, vecs) = sandpack_pack::sym3_eigen(to_arr(sym));
    let (vals, vecs) = sorted_desc(vals, vecs);
    Ok(TensorFit {
        k_raw_m2: to_arr(k),
        k_m2: to_arr(sym),
        asymmetry: asym,
        principal_m2: vals,
        principal_axes: vecs,
        rel_residual: (res / tot.max(f64::MIN_POSITIVE)).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    //! Manufactured data: points exactly on a known ellipsoid are fitted back to 1e-10
    //! (a 6-unknown linear least-squares problem, round-off only); flux vectors generated
    //! by a known symmetric K return that K to 1e-12 with zero asymmetry.
    use super::*;

    fn dirs() -> Vec<[f64; 3]> {
        crate::regions::regions()
            .iter()
            .map(|r| r.direction)
            .collect()
    }

    #[test]
    fn ellipsoid_recovers_axes() {
        let axes = [3.0, 2.0, 1.5];
        let d = dirs();
        let rho: Vec<f64> = d
            .iter()
            .map(|n| {
                1.0 / (n[0] * n[0] / (axes[0] * axes[0])
                    + n[1] * n[1] / (axes[1] * axes[1])
                    + n[2] * n[2] / (axes[2] * axes[2]))
                    .sqrt()
            })
            .collect();
        let f = ellipsoid_fit(&d, &rho, Some(2.0)).unwrap();
        for (k, a) in axes.iter().enumerate() {
            assert!((f.semi_axes[k] - a).abs() < 1e-10, "{f:?}");
            assert!((f.axes[k][k].abs() - 1.0).abs() < 1e-10);
            assert!((f.k_m2.unwrap()[k] - 2.0 * a * a).abs() < 1e-9);
        }
        assert!(f.rel_rms_error < 1e-12);
    }

    #[test]
    fn tensor_recovers_k() {
        let k = nalgebra::Matrix3::new(4.0, 0.5, 0.2, 0.5, 2.0, -0.3, 0.2, -0.3, 1.0) * 1e-12;
        let d = dirs();
        let mu = 1e-3;
        let q: Vec<[f64; 3]> = d
            .iter()
            .map(|g| {
                let v = k * nalgebra::Vector3::from(*g) / mu;
                [v[0], v[1], v[2]]
            })
            .collect();
        let f = tensor_fit(&d, &q, mu).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((f.k_m2[i][j] - k[(i, j)]).abs() < 1e-24);
            }
        }
        assert!(f.asymmetry < 1e-12);
        assert!(f.principal_m2[0] > f.principal_m2[1] && f.principal_m2[1] > f.principal_m2[2]);
    }

    #[test]
    fn sphere_of_equal_values() {
        let f = sphere_fit(&[2.0; 10]).unwrap();
        assert!((f.k_iso - 2.0).abs() < 1e-15 && f.rel_rms_error < 1e-15);
        assert!(sphere_fit(&[1.0, -1.0]).is_err());
    }
}
