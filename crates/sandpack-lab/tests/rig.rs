//! Where the rig puts its walls: touching the outermost grains, or at the faces of a
//! container given with an imported pack (a pack equilibrated by another program keeps the
//! walls that held it, overlaps and all).

mod common;

use common::{elasticity, material, params};
use glam::DVec3;
use sandpack_dem::WallShape;
use sandpack_lab::procedure::{Lateral, LateralRig, ProcedureKind, Rig, world_from_pack};
use sandpack_pack::Pack;

fn two_grains() -> Pack {
    Pack::new(
        vec![[-1e-3, 0.0, -2e-3], [1e-3, 0.5e-3, 2e-3]],
        vec![0.5e-3, 0.5e-3],
    )
    .unwrap()
}

fn plane(shape: &WallShape) -> (DVec3, DVec3) {
    match shape {
        WallShape::Plane { point, normal } => (*point, *normal),
        other => panic!("not a plane: {other:?}"),
    }
}

#[test]
fn walls_touch_the_grains_or_sit_on_the_container() {
    for container in [
        None,
        Some((
            DVec3::new(-2e-3, -2e-3, -3e-3),
            DVec3::new(2e-3, 2e-3, 3e-3),
        )),
    ] {
        let mut w = world_from_pack(&two_grains(), params(), material(0.5)).unwrap();
        let rig = Rig::install_at(
            &mut w,
            ProcedureKind::TrueTriaxial,
            Lateral::ServoWalls,
            elasticity(),
            0.0,
            container,
        )
        .unwrap();
        // The grains' extent: x −1.5…1.5 mm, y −0.5…1 mm, z −2.5…2.5 mm.
        let (lo, hi) = container.unwrap_or((
            DVec3::new(-1.5e-3, -0.5e-3, -2.5e-3),
            DVec3::new(1.5e-3, 1.0e-3, 2.5e-3),
        ));
        let (pb, nb) = plane(&w.walls[rig.bottom].shape);
        let (pt, nt) = plane(&w.walls[rig.top].shape);
        assert_eq!((nb, nt), (DVec3::Z, DVec3::NEG_Z));
        assert!(
            (pb.z - lo.z).abs() < 1e-15 && (pt.z - hi.z).abs() < 1e-15,
            "{pb} {pt}"
        );
        let LateralRig::Walls {
            walls: [px, mx, py, my],
        } = rig.lateral
        else {
            panic!("servo walls expected")
        };
        for (i, want) in [(px, hi.x), (mx, lo.x)] {
            assert!((plane(&w.walls[i].shape).0.x - want).abs() < 1e-15);
        }
        for (i, want) in [(py, hi.y), (my, lo.y)] {
            assert!((plane(&w.walls[i].shape).0.y - want).abs() < 1e-15);
        }
    }
}

#[test]
fn an_inverted_container_is_refused() {
    let mut w = world_from_pack(&two_grains(), params(), material(0.5)).unwrap();
    let e = Rig::install_at(
        &mut w,
        ProcedureKind::TrueTriaxial,
        Lateral::ServoWalls,
        elasticity(),
        0.0,
        Some((DVec3::splat(1e-3), DVec3::splat(-1e-3))),
    )
    .unwrap_err();
    assert!(e.to_string().contains("container"), "{e}");
}
