//! Bad input is refused with an error naming the field and value, never a panic.

mod common;
use common::*;
use sandpack_dem::{ContactLaw, DVec3, DemError, Elasticity, Material, TimeStep, World};

#[test]
fn bad_materials_are_named() {
    let mut w = World::new(params(ContactLaw::Linear, 1e-6)).unwrap();
    let e = w
        .add_material(Material {
            density: 2650.0,
            elasticity: Elasticity::Linear { kn: 0.0, ks: 1.0 },
            friction: 0.5,
        })
        .unwrap_err();
    assert!(
        matches!(e, DemError::OutOfRange { field: "elasticity.kn", value, .. } if value == 0.0)
    );
    let e = w
        .add_material(Material {
            density: 2650.0,
            elasticity: Elasticity::Linear { kn: 1.0, ks: -3.0 },
            friction: 0.5,
        })
        .unwrap_err();
    assert!(e.to_string().contains("elasticity.ks") && e.to_string().contains("-3"));
    let mut w = World::new(params(ContactLaw::HertzMindlin, 1e-9)).unwrap();
    let e = w
        .add_material(Material {
            density: 2650.0,
            elasticity: Elasticity::Hertz {
                shear_modulus: 1e9,
                poisson: 0.5,
            },
            friction: 0.5,
        })
        .unwrap_err();
    assert!(matches!(
        e,
        DemError::OutOfRange {
            field: "elasticity.poisson",
            ..
        }
    ));
    // Linear elasticity under a Hertz law.
    let e = w
        .add_material(Material {
            density: 2650.0,
            elasticity: Elasticity::Linear { kn: 1.0, ks: 1.0 },
            friction: 0.5,
        })
        .unwrap_err();
    assert!(matches!(e, DemError::ElasticityMismatch { .. }));
}

#[test]
fn bad_particles_and_time_step_are_named() {
    let el = Elasticity::Linear { kn: 1e5, ks: 1e5 };
    let (mut w, m) = world(params(ContactLaw::Linear, 1.0), el, 0.5, 2650.0);
    let e = w
        .add_particle(DVec3::new(f64::NAN, 0.0, 0.0), 1e-3, m)
        .unwrap_err();
    assert!(matches!(e, DemError::NotFinite { field: "pos.x", .. }));
    let e = w.add_particle(DVec3::ZERO, -1e-3, m).unwrap_err();
    assert!(matches!(e, DemError::OutOfRange { field: "radius", value, .. } if value == -1e-3));
    let e = w.add_particle(DVec3::ZERO, 1e-3, 7).unwrap_err();
    assert!(matches!(e, DemError::UnknownMaterial { value: 7, .. }));
    w.add_particle(DVec3::ZERO, 1e-3, m).unwrap();
    // dt = 1 s is far above √(m/k) ≈ 3e-5 s.
    let e = w.step(&mut []).unwrap_err();
    let DemError::UnstableTimeStep { dt, limit } = e else {
        panic!("expected UnstableTimeStep, got {e}")
    };
    assert_eq!(dt, 1.0);
    assert!((limit / w.critical_dt() - 1.0).abs() < 1e-12);
    // The override is honoured.
    w.params.time_step = TimeStep::Fixed {
        dt: 1e-6,
        allow_unstable: false,
    };
    w.step(&mut []).unwrap();
    assert!(w.set_radius(0, f64::NAN).is_err());
    let mut p = params(ContactLaw::Linear, 1e-6);
    p.local_damping = 1.5;
    assert!(matches!(
        World::new(p).unwrap_err(),
        DemError::OutOfRange {
            field: "local_damping",
            ..
        }
    ));
}
