//! VTK PolyData files: written by hand, read back with `vtkio` (an independent parser that
//! decodes the same base64 header+data layout VTK 9 reads). Checked: the file parses, has
//! the right numbers of points and cells, the cell connectivity is what we meant, and the
//! arrays carry the exact values (binary Float64, so equality is exact). Crack disks: every
//! polygon vertex lies at distance r from the centre in the plane normal to n (to round-off,
//! 1e-15 relative).

use std::path::PathBuf;

use sandpack_io::vtk::*;
use sandpack_pack::{Crack, CrackMode, Pack};
use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, PolyDataPiece, VertexNumbers};

fn path(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vtk");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn read(p: &std::path::Path) -> PolyDataPiece {
    let text = std::fs::read_to_string(p).unwrap();
    assert!(text.starts_with("<?xml") && text.trim_end().ends_with("</VTKFile>"));
    let vtk = vtkio::Vtk::parse_xml(text.as_bytes()).unwrap();
    match vtk.data {
        DataSet::PolyData { mut pieces, .. } => match pieces.remove(0) {
            Piece::Inline(p) => *p,
            _ => panic!("not inline"),
        },
        _ => panic!("not PolyData"),
    }
}

fn f64s(b: &IOBuffer) -> Vec<f64> {
    match b {
        IOBuffer::F64(v) => v.clone(),
        other => panic!("expected Float64, got {:?}", other.scalar_type()),
    }
}

fn i64s(b: &IOBuffer) -> Vec<i64> {
    match b {
        IOBuffer::I64(v) => v.clone(),
        other => panic!("expected Int64, got {:?}", other.scalar_type()),
    }
}

fn array<'a>(attrs: &'a [Attribute], name: &str) -> &'a IOBuffer {
    attrs
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => Some(&d.data),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no array {name}"))
}

fn xml_cells(v: &Option<VertexNumbers>) -> (Vec<u64>, Vec<u64>) {
    match v {
        Some(VertexNumbers::XML {
            connectivity,
            offsets,
        }) => (connectivity.clone(), offsets.clone()),
        other => panic!("unexpected cells {other:?}"),
    }
}

#[test]
fn spheres_with_extra_arrays() {
    let mut pack = Pack::new(
        vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.1, 1e-9, -5.0]],
        vec![0.5, 0.25, 1.0 / 3.0],
    )
    .unwrap();
    pack.ids = Some(vec![10, 11, 42]);
    pack.classes = Some(vec![0, 1, 2]);
    let disp = [[1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0], [0.0, 0.0, -1e-6]];
    let p = path("spheres.vtp");
    write_spheres_vtp(&p, &pack, &[Field::vector("displacement", &disp)]).unwrap();
    let piece = read(&p);
    assert_eq!(piece.num_points(), 3);
    assert_eq!(
        f64s(&piece.points),
        pack.centres.iter().flatten().copied().collect::<Vec<_>>()
    );
    let (conn, offs) = xml_cells(&piece.verts);
    assert_eq!((conn, offs), (vec![0, 1, 2], vec![1, 2, 3]));
    assert_eq!(f64s(array(&piece.data.point, "radius")), pack.radii);
    assert_eq!(i64s(array(&piece.data.point, "id")), vec![10, 11, 42]);
    assert_eq!(i64s(array(&piece.data.point, "class")), vec![0, 1, 2]);
    let d = f64s(array(&piece.data.point, "displacement"));
    assert_eq!(d.len(), 9);
    assert!(d[4].is_nan() && d[8] == -1e-6);

    let short = [1.0];
    let e = write_spheres_vtp(path("bad.vtp"), &pack, &[Field::scalar("v", &short)]).unwrap_err();
    assert!(
        e.to_string()
            .contains("'v' has 1 values but there are 3 spheres"),
        "{e}"
    );
}

#[test]
fn network_lines_and_cell_data() {
    let pores = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let throats = [[0, 1], [1, 2], [2, 3], [0, 3], [1, 3]];
    let radius = [0.1, 0.2, 0.3, 0.4, 0.5];
    let cond = [1e-12, 2e-12, 3e-12, 4e-12, 5e-12];
    let pressure = [1.0, 0.5, 0.25, 0.0];
    let p = path("network.vtp");
    write_network_vtp(
        &p,
        &pores,
        &throats,
        &[Field::scalar("pressure", &pressure)],
        &[
            Field::scalar("radius", &radius),
            Field::scalar("conductance", &cond),
        ],
    )
    .unwrap();
    let piece = read(&p);
    assert_eq!(piece.num_points(), 4);
    let (conn, offs) = xml_cells(&piece.lines);
    assert_eq!(conn, vec![0, 1, 1, 2, 2, 3, 0, 3, 1, 3]);
    assert_eq!(offs, vec![2, 4, 6, 8, 10]);
    assert_eq!(f64s(array(&piece.data.cell, "conductance")), cond);
    assert_eq!(f64s(array(&piece.data.point, "pressure")), pressure);

    let e = write_network_vtp(path("badnet.vtp"), &pores, &[[0, 9]], &[], &[]).unwrap_err();
    assert!(matches!(e, VtkError::BadThroat { pore: 9, .. }));
    assert!(!path("badnet.vtp").exists());
}

#[test]
fn crack_disks_are_planar_polygons_of_the_right_radius() {
    let crack = |i: u64, n: [f64; 3], mode| Crack {
        step: 100 * i,
        time: i as f64 * 1e-6,
        axial_strain: if i == 0 { None } else { Some(0.01 * i as f64) },
        position: [i as f64, 0.5, -0.5],
        normal: n,
        radius: 0.1 + 0.01 * i as f64,
        thickness: 0.0,
        mode,
        ids: [i, i + 1],
        normal_stress: 1e6,
        shear_stress: 2e6,
    };
    let cracks = [
        crack(0, [0.0, 0.0, 1.0], CrackMode::Tensile),
        crack(1, [1.0, 1.0, 0.0], CrackMode::Shear),
        crack(2, [0.3, -0.2, 0.9], CrackMode::Tensile),
    ];
    let p = path("cracks.vtp");
    write_cracks_vtp(&p, &cracks).unwrap();
    let piece = read(&p);
    assert_eq!(piece.num_points(), 3 * 16);
    let (conn, offs) = xml_cells(&piece.polys);
    assert_eq!(conn.len(), 48);
    assert_eq!(offs, vec![16, 32, 48]);
    assert_eq!(i64s(array(&piece.data.cell, "mode")), vec![0, 1, 0]);
    assert_eq!(i64s(array(&piece.data.cell, "step")), vec![0, 100, 200]);
    let strain = f64s(array(&piece.data.cell, "axial_strain"));
    assert!(strain[0].is_nan() && strain[2] == 0.02);
    let pts = f64s(&piece.points);
    for (k, c) in cracks.iter().enumerate() {
        let l = c.normal.iter().map(|v| v * v).sum::<f64>().sqrt();
        for j in 0..16 {
            let q = &pts[3 * (16 * k + j)..3 * (16 * k + j) + 3];
            let d: Vec<f64> = (0..3).map(|i| q[i] - c.position[i]).collect();
            let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            let along = (0..3).map(|i| d[i] * c.normal[i] / l).sum::<f64>();
            assert!(
                (r - c.radius).abs() < 1e-15 * 10.0,
                "radius {r} vs {}",
                c.radius
            );
            assert!(along.abs() < 1e-15 * 10.0, "off-plane {along}");
        }
    }
    let bad = [Disk {
        centre: [0.0; 3],
        normal: [0.0; 3],
        radius: 1.0,
    }];
    assert!(matches!(
        write_disks_vtp(path("bad-disk.vtp"), &bad, 16, &[]),
        Err(VtkError::BadNormal { index: 0, .. })
    ));
}
