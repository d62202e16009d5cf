//! An isotropic random pack must read isotropic: 3,000 equal spheres at porosity 0.40
//! (random centres in a periodic cube, overlaps relaxed away; `common/relax.rs`), centred on
//! the origin, control spheres of 9 r (centre + 6), 60 bootstrap resamples per sphere.
//!
//! Closed form: an isotropic medium has K = k I, so the tensor's principal values must agree
//! within their own 95 % intervals (the interval of the largest reaches the smallest value's
//! interval) and Hotelling's isotropy test must not reject isotropy. This is not true by
//! construction: a bias of the flux/gradient estimator along the shell's region pattern, or
//! of the pack generator along the cube's axes, would show as a resolved anisotropy, which the
//! same estimator does resolve for a 5 % stretch (`uncertainty.rs`). The same checks run
//! with the power tessellation, which for equal radii is the Delaunay one (the same pores,
//! hence the same numbers bit for bit).

mod common;
#[path = "common/relax.rs"]
mod relax;

use sandpack_pack::Pack;
use sandpack_pnm::{PermOptions, SphereSet, Tessellation, UncertaintyOptions, analyze_set};

fn pack() -> Pack {
    let r = 1e-4;
    let (c, _) = relax::relaxed_equal_pack(3000, r, 0.40, 3);
    Pack::new(c, vec![r; 3000]).unwrap()
}

#[test]
fn isotropic_pack_reads_isotropic_within_its_intervals() {
    let p = pack();
    let centroid = p.centroid();
    assert!(centroid.iter().all(|c| c.abs() < 2e-5), "{centroid:?}");
    let unc = UncertaintyOptions {
        spheres: SphereSet::Centre6,
        bootstrap: 60,
        seed: 5,
        ..UncertaintyOptions::default()
    };
    let mut results = Vec::new();
    for tess in [Tessellation::Delaunay, Tessellation::Power] {
        let opts = PermOptions {
            radius_factor: 9.0,
            centre: Some([0.0; 3]),
            tessellation: tess,
            ..PermOptions::default()
        };
        let a = analyze_set(&p, &opts, Some(&unc), None).unwrap();
        let u = a.uncertainty.clone().unwrap();
        let t = &u.tensor_m2;
        eprintln!(
            "{tess:?}: tensor {:?} m², ci {:?}, cones {:?}, K1/K3 {:.3} {:?}, T² {:.2} (crit {:.2})",
            a.report.tensor.principal_m2,
            t.ci95,
            t.cone95_deg,
            t.anisotropy_mean,
            t.anisotropy_ci95,
            t.isotropy_t2,
            t.isotropy_critical_95
        );
        let e = &u.ellipsoid_ratio;
        eprintln!(
            "{tess:?}: ellipsoid {:?}, ci {:?}, cones {:?}, K1/K3 {:.3} {:?}, T² {:.2}",
            a.report.ellipsoid.k_ratio,
            e.ci95,
            e.cone95_deg,
            e.anisotropy_mean,
            e.anisotropy_ci95,
            e.isotropy_t2
        );
        assert!(
            !t.anisotropic,
            "tensor isotropy rejected: T² = {}",
            t.isotropy_t2
        );
        // The largest value's interval reaches down to the smallest's.
        assert!(
            t.ci95[0][0] <= t.ci95[2][1],
            "intervals {:?} do not overlap",
            t.ci95
        );
        // Each main-sphere principal value lies in the pooled interval of the smallest-to-
        // largest range.
        for v in a.report.tensor.principal_m2 {
            assert!(
                v >= t.ci95[2][0] && v <= t.ci95[0][1],
                "{v} outside {:?}",
                t.ci95
            );
        }
        assert_eq!(a.report.network.redundant_spheres, 0);
        results.push(a.report.tensor.principal_m2);
    }
    assert_eq!(results[0], results[1]);
}
