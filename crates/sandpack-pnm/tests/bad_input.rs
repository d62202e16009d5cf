//! Bad input gives a clear error, never a panic: fewer than 5 spheres, all centres coplanar,
//! a NaN coordinate, two identical centres, a control sphere larger than the pack, a
//! malformed network, a network with no open path. Each case checks the error variant and the values it carries.
mod common;

use sandpack_pack::Pack;
use sandpack_pnm::{
    ControlVolume, Network, PermOptions, PnmError, SolveOptions, SolverKind, analyze,
    directional_permeability,
};

fn unchecked(centres: Vec<[f64; 3]>, radii: Vec<f64>) -> Pack {
    Pack {
        centres,
        radii,
        ids: None,
        classes: None,
    }
}

#[test]
fn too_few_spheres() {
    let p = unchecked(
        vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        vec![0.1; 4],
    );
    assert!(matches!(
        analyze(&p, &PermOptions::default()),
        Err(PnmError::TooFewSpheres { got: 4, min: 5 })
    ));
}

#[test]
fn coplanar_centres() {
    let c: Vec<[f64; 3]> = (0..50)
        .map(|i| [(i % 7) as f64, (i / 7) as f64, 0.0])
        .collect();
    let p = unchecked(c, vec![0.1; 50]);
    let e = analyze(&p, &PermOptions::default()).unwrap_err();
    assert!(matches!(e, PnmError::Coplanar { spheres: 50 }), "{e}");
}

#[test]
fn nan_coordinate() {
    let mut p = common::rsa_pack(1.0, 0.05, 0.06, 20, 1);
    p.centres[3][1] = f64::NAN;
    assert!(matches!(
        analyze(&p, &PermOptions::default()),
        Err(PnmError::InvalidPack(sandpack_pack::PackError::NotFinite {
            index: 3,
            field: "y",
            ..
        }))
    ));
}

#[test]
fn duplicated_centre() {
    let mut p = common::rsa_pack(1.0, 0.05, 0.06, 20, 1);
    p.centres[9] = p.centres[2];
    assert!(matches!(
        analyze(&p, &PermOptions::default()),
        Err(PnmError::DuplicateCentre {
            first: 2,
            second: 9
        })
    ));
}

#[test]
fn control_sphere_larger_than_pack() {
    let p = common::rsa_pack(10.0, 0.5, 1.0, 300, 3);
    let e = analyze(&p, &PermOptions::default()).unwrap_err();
    match e {
        PnmError::ControlVolumeTooLarge {
            radius_m,
            max_radius_m,
            ..
        } => {
            assert!((radius_m - 12.0 * p.r_max()).abs() < 1e-12);
            assert!(max_radius_m < radius_m && max_radius_m > 0.0);
        }
        other => panic!("{other}"),
    }
    let opts = PermOptions {
        radius: Some(-1.0),
        ..PermOptions::default()
    };
    assert!(matches!(
        analyze(&p, &opts),
        Err(PnmError::InvalidOption { .. })
    ));
}

#[test]
fn malformed_networks() {
    let bad = Network::from_throats(vec![[0.0; 3], [1.0, 0.0, 0.0]], vec![(0, 2)], vec![1.0]);
    assert!(matches!(
        bad,
        Err(PnmError::BadThroat { index: 0, b: 2, .. })
    ));
    let bad = Network::from_throats(
        vec![[0.0; 3], [1.0, 0.0, 0.0]],
        vec![(0, 1)],
        vec![f64::NAN],
    );
    assert!(matches!(
        bad,
        Err(PnmError::NetworkValue {
            what: "conductance",
            ..
        })
    ));
    // A sphere too small for 58 regions.
    let net = common::cubic_lattice(3, 1.0, [1.0; 3]);
    let cv = ControlVolume {
        centre: [0.0; 3],
        radius: 2.0,
        shell: 1.0,
    };
    assert!(matches!(
        directional_permeability(&net, &cv, &SolveOptions::default()),
        Err(PnmError::EmptyRegion { .. })
    ));
}

#[test]
fn network_with_no_open_path_is_refused() {
    // Every throat closed (zero conductance): no region's inlet reaches its outlet.
    let net = common::cubic_lattice(8, 1.0, [0.0; 3]);
    let cv = ControlVolume {
        centre: [0.0; 3],
        radius: 7.5,
        shell: 1.5,
    };
    for solver in [SolverKind::Cholesky, SolverKind::SHARED_PCG] {
        let opts = SolveOptions {
            solver,
            ..SolveOptions::default()
        };
        let e = directional_permeability(&net, &cv, &opts).unwrap_err();
        assert!(matches!(e, PnmError::NoFlowPath { .. }), "{e}");
        assert!(e.to_string().contains("no open path"), "{e}");
    }
}
