//! Rotation: rotating a pack by Q rotates its permeability tensor, K' = Q K Qᵀ.
//!
//! Scenario: an RSA pack of ~10,000 spheres (radii uniform in [0.5, 1] r_max, cube of side
//! 40 r_max) and the same pack rotated by Q (30° about (1, 2, 3)/√14) about its centroid;
//! control sphere 12 r_max about the centroid.
//! Closed form: the network is rotated exactly (Delaunay is rotation-covariant), so the true
//! tensor obeys K' = Q K Qᵀ. The 58 sectors do not rotate with the pack, so different pores
//! become inlets and outlets: the fitted tensor changes by the sampling noise of the sector
//! method, a few percent for ~7,000 pores (measured 0.6 %). Tolerance 3 % of ‖K‖ (Frobenius); the
//! tensor's own asymmetry is reported as the scale of that noise.
mod common;

use common::{fro, rsa_pack};
use sandpack_pnm::{PermOptions, analyze};

#[test]
fn rotated_pack_rotates_the_tensor() {
    let rm = 1e-4;
    let p = rsa_pack(40.0 * rm, 0.5 * rm, rm, 10_000, 11);
    let axis = {
        let n = 14f64.sqrt();
        [1.0 / n, 2.0 / n, 3.0 / n]
    };
    let th = 30f64.to_radians();
    let (s, c) = th.sin_cos();
    let mut q = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let cross = match (i, j) {
                (0, 1) => -axis[2],
                (0, 2) => axis[1],
                (1, 0) => axis[2],
                (1, 2) => -axis[0],
                (2, 0) => -axis[1],
                (2, 1) => axis[0],
                _ => 0.0,
            };
            q[i][j] =
                c * if i == j { 1.0 } else { 0.0 } + s * cross + (1.0 - c) * axis[i] * axis[j];
        }
    }
    let rotated = p.transformed(q, p.centroid());
    let opts = PermOptions::default();
    let a = analyze(&p, &opts).unwrap();
    let b = analyze(&rotated, &opts).unwrap();
    let k = a.tensor.k_m2;
    let mut qkq = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            for m in 0..3 {
                for n in 0..3 {
                    qkq[i][j] += q[i][m] * k[m][n] * q[j][n];
                }
            }
        }
    }
    let mut diff = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            diff[i][j] = b.tensor.k_m2[i][j] - qkq[i][j];
        }
    }
    let rel = fro(&diff) / fro(&k);
    eprintln!(
        "{} spheres, {} pores; ‖K' − QKQᵀ‖/‖K‖ = {rel:.4}; asymmetry {:.4} / {:.4}; principal {:?} vs {:?}",
        p.len(),
        a.pores_in_cv,
        a.tensor.asymmetry,
        b.tensor.asymmetry,
        a.tensor.principal_m2,
        b.tensor.principal_m2
    );
    assert!(rel < 0.03, "{rel}");
}
