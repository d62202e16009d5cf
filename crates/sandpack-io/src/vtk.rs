//! ParaView-readable VTK XML PolyData (`.vtp`) for spheres, pore networks and crack disks.
//!
//! The XML is written directly rather than through `vtkio`'s model: the arrays stream from
//! the caller's slices into the atomic writer without building a second copy of the data set,
//! and the format is fixed by us (VTK file format 1.0, little-endian, `UInt64` headers).
//! Arrays are inline base64 binary ("binary" format): exact `Float64` values, NaN allowed
//! (ASCII NaN is not read back by VTK's parser), and about 3x smaller than ASCII.
//!
//! - [`write_spheres_vtp`]: one vertex per sphere with point data (radius, id, class, any
//!   extra scalar or vector arrays). In ParaView use the "Point Gaussian" representation with
//!   "Scale by array = radius" (Gaussian radius = 1, shader "Sphere"), or a Glyph filter.
//! - [`write_network_vtp`]: pores as points, throats as 2-point lines, with point and cell
//!   data.
//! - [`write_disks_vtp`] / [`write_cracks_vtp`]: crack disks as regular polygons of given
//!   centre, unit normal and radius, with cell data.

use std::io::{self, Write};
use std::path::Path;

use sandpack_pack::{Crack, CrackMode, Pack};

use crate::atomic::{AtomicError, atomic_write_with};

/// Why a VTK file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error(transparent)]
    Io(#[from] AtomicError),
    #[error("array '{name}' has {got} values but there are {expected} {what}")]
    LengthMismatch {
        name: String,
        got: usize,
        expected: usize,
        what: &'static str,
    },
    #[error("throat {index} joins pore {pore}, but there are only {pores} pores")]
    BadThroat {
        index: usize,
        pore: usize,
        pores: usize,
    },
    #[error("disk {index}: normal {normal:?} has no direction (|n| = {norm})")]
    BadNormal {
        index: usize,
        normal: [f64; 3],
        norm: f64,
    },
    #[error("polygons need at least 3 sides, got {sides}")]
    TooFewSides { sides: usize },
}

/// Values of one named data array.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    Scalar(&'a [f64]),
    Vector(&'a [[f64; 3]]),
    Int(&'a [i64]),
}

impl Values<'_> {
    fn len(&self) -> usize {
        match self {
            Values::Scalar(v) => v.len(),
            Values::Vector(v) => v.len(),
            Values::Int(v) => v.len(),
        }
    }
}

/// A named point- or cell-data array.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    pub name: &'a str,
    pub values: Values<'a>,
}

impl<'a> Field<'a> {
    pub fn scalar(name: &'a str, v: &'a [f64]) -> Self {
        Field {
            name,
            values: Values::Scalar(v),
        }
    }
    pub fn vector(name: &'a str, v: &'a [[f64; 3]]) -> Self {
        Field {
            name,
            values: Values::Vector(v),
        }
    }
    pub fn int(name: &'a str, v: &'a [i64]) -> Self {
        Field {
            name,
            values: Values::Int(v),
        }
    }
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Streaming base64 encoder (RFC 4648, padded).
struct B64Writer<'w> {
    w: &'w mut dyn Write,
    pending: [u8; 3],
    n: usize,
    out: Vec<u8>,
}

impl<'w> B64Writer<'w> {
    fn new(w: &'w mut dyn Write) -> Self {
        B64Writer {
            w,
            pending: [0; 3],
            n: 0,
            out: Vec::with_capacity(8192),
        }
    }

    fn emit(&mut self, b: [u8; 3], n: usize) {
        let v = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let c = [
            B64[(v >> 18) as usize & 63],
            B64[(v >> 12) as usize & 63],
            if n > 1 {
                B64[(v >> 6) as usize & 63]
            } else {
                b'='
            },
            if n > 2 { B64[v as usize & 63] } else { b'=' },
        ];
        self.out.extend_from_slice(&c);
    }

    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        for &b in bytes {
            self.pending[self.n] = b;
            self.n += 1;
            if self.n == 3 {
                self.emit(self.pending, 3);
                self.n = 0;
            }
        }
        if self.out.len() >= 8192 {
            self.w.write_all(&self.out)?;
            self.out.clear();
        }
        Ok(())
    }

    fn finish(mut self) -> io::Result<()> {
        if self.n > 0 {
            let mut b = [0u8; 3];
            b[..self.n].copy_from_slice(&self.pending[..self.n]);
            self.emit(b, self.n);
        }
        self.w.write_all(&self.out)
    }
}

/// One `<DataArray>`: header (byte count, UInt64) and data base64-encoded as one stream,
/// as VTK expects for uncompressed binary data.
fn data_array(
    w: &mut dyn Write,
    name: &str,
    ty: &str,
    components: usize,
    nbytes: usize,
    body: impl FnOnce(&mut B64Writer) -> io::Result<()>,
) -> io::Result<()> {
    let name = xml_escape(name);
    write!(
        w,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"binary\">"
    )?;
    let mut b = B64Writer::new(w);
    b.put(&(nbytes as u64).to_le_bytes())?;
    body(&mut b)?;
    b.finish()?;
    writeln!(w, "</DataArray>")
}

fn f64_array(w: &mut dyn Write, name: &str, v: &[f64]) -> io::Result<()> {
    data_array(w, name, "Float64", 1, v.len() * 8, |b| {
        v.iter().try_for_each(|x| b.put(&x.to_le_bytes()))
    })
}

fn vec3_array(w: &mut dyn Write, name: &str, v: &[[f64; 3]]) -> io::Result<()> {
    data_array(w, name, "Float64", 3, v.len() * 24, |b| {
        v.iter().flatten().try_for_each(|x| b.put(&x.to_le_bytes()))
    })
}

fn i64_array(
    w: &mut dyn Write,
    name: &str,
    v: impl ExactSizeIterator<Item = i64>,
) -> io::Result<()> {
    let n = v.len();
    data_array(w, name, "Int64", 1, n * 8, |b| {
        let mut v = v;
        v.try_for_each(|x| b.put(&x.to_le_bytes()))
    })
}

fn field_array(w: &mut dyn Write, f: &Field) -> io::Result<()> {
    match f.values {
        Values::Scalar(v) => f64_array(w, f.name, v),
        Values::Vector(v) => vec3_array(w, f.name, v),
        Values::Int(v) => i64_array(w, f.name, v.iter().copied()),
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn check_fields(fields: &[Field], expected: usize, what: &'static str) -> Result<(), VtkError> {
    for f in fields {
        if f.values.len() != expected {
            return Err(VtkError::LengthMismatch {
                name: f.name.to_string(),
                got: f.values.len(),
                expected,
                what,
            });
        }
    }
    Ok(())
}

/// Cells of one kind: connectivity and offsets (end index of each cell).
struct Cells<'a> {
    tag: &'static str,
    connectivity: &'a [i64],
    offsets: &'a [i64],
}

fn write_polydata(
    w: &mut dyn Write,
    points: &[[f64; 3]],
    cells: &Cells,
    point_fields: &[Field],
    cell_fields: &[Field],
) -> io::Result<()> {
    let ncell = cells.offsets.len();
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <PolyData>")?;
    let count = |t: &str| if cells.tag == t { ncell } else { 0 };
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        points.len(),
        count("Verts"),
        count("Lines"),
        count("Polys")
    )?;
    writeln!(w, "      <Points>")?;
    vec3_array(w, "Points", points)?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <{}>", cells.tag)?;
    i64_array(w, "connectivity", cells.connectivity.iter().copied())?;
    i64_array(w, "offsets", cells.offsets.iter().copied())?;
    writeln!(w, "      </{}>", cells.tag)?;
    writeln!(w, "      <PointData>")?;
    for f in point_fields {
        field_array(w, f)?;
    }
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <CellData>")?;
    for f in cell_fields {
        field_array(w, f)?;
    }
    writeln!(w, "      </CellData>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </PolyData>")?;
    writeln!(w, "</VTKFile>")
}

/// Spheres as points (one vertex cell each) with point data `radius`, `id` and `class` (when
/// the pack has them) and any `extra` per-sphere arrays (e.g. displacement, velocity).
pub fn write_spheres_vtp(
    path: impl AsRef<Path>,
    pack: &Pack,
    extra: &[Field],
) -> Result<(), VtkError> {
    let n = pack.len();
    check_fields(extra, n, "spheres")?;
    let conn: Vec<i64> = (0..n as i64).collect();
    let offs: Vec<i64> = (1..=n as i64).collect();
    let ids: Option<Vec<i64>> = pack
        .ids
        .as_ref()
        .map(|v| v.iter().map(|&i| i as i64).collect());
    let classes: Option<Vec<i64>> = pack
        .classes
        .as_ref()
        .map(|v| v.iter().map(|&c| i64::from(c)).collect());
    let mut fields = vec![Field::scalar("radius", &pack.radii)];
    if let Some(ids) = &ids {
        fields.push(Field::int("id", ids));
    }
    if let Some(c) = &classes {
        fields.push(Field::int("class", c));
    }
    fields.extend_from_slice(extra);
    check_fields(&fields, n, "spheres")?;
    let cells = Cells {
        tag: "Verts",
        connectivity: &conn,
        offsets: &offs,
    };
    atomic_write_with(path, |w| {
        write_polydata(w, &pack.centres, &cells, &fields, &[])
    })?;
    Ok(())
}

/// A pore network: `pores` as points, `throats` as lines between pore indices, with per-pore
/// `point_fields` and per-throat `cell_fields` (e.g. radius, conductance, flow).
pub fn write_network_vtp(
    path: impl AsRef<Path>,
    pores: &[[f64; 3]],
    throats: &[[usize; 2]],
    point_fields: &[Field],
    cell_fields: &[Field],
) -> Result<(), VtkError> {
    check_fields(point_fields, pores.len(), "pores")?;
    check_fields(cell_fields, throats.len(), "throats")?;
    let mut conn = Vec::with_capacity(2 * throats.len());
    for (i, t) in throats.iter().enumerate() {
        for &p in t {
            if p >= pores.len() {
                return Err(VtkError::BadThroat {
                    index: i,
                    pore: p,
                    pores: pores.len(),
                });
            }
            conn.push(p as i64);
        }
    }
    let offs: Vec<i64> = (1..=throats.len() as i64).map(|k| 2 * k).collect();
    let cells = Cells {
        tag: "Lines",
        connectivity: &conn,
        offsets: &offs,
    };
    atomic_write_with(path, |w| {
        write_polydata(w, pores, &cells, point_fields, cell_fields)
    })?;
    Ok(())
}

/// A flat disk in 3-D: centre, normal (any length > 0) and radius, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disk {
    pub centre: [f64; 3],
    pub normal: [f64; 3],
    pub radius: f64,
}

/// Two unit vectors spanning the plane normal to unit `n`.
pub(crate) fn plane_basis(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    // Cross with the axis least aligned with n for a well-conditioned first tangent.
    let a = if n[0].abs() <= n[1].abs() && n[0].abs() <= n[2].abs() {
        [1.0, 0.0, 0.0]
    } else if n[1].abs() <= n[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let u = cross(n, a);
    let l = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    let u = [u[0] / l, u[1] / l, u[2] / l];
    (u, cross(n, u))
}

pub(crate) fn unit(n: [f64; 3]) -> Option<[f64; 3]> {
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    (l.is_finite() && l > 0.0).then(|| [n[0] / l, n[1] / l, n[2] / l])
}

/// Disks as regular `sides`-gons (16 is a good default), with per-disk `cell_fields`.
pub fn write_disks_vtp(
    path: impl AsRef<Path>,
    disks: &[Disk],
    sides: usize,
    cell_fields: &[Field],
) -> Result<(), VtkError> {
    if sides < 3 {
        return Err(VtkError::TooFewSides { sides });
    }
    check_fields(cell_fields, disks.len(), "disks")?;
    let mut points = Vec::with_capacity(disks.len() * sides);
    for (i, d) in disks.iter().enumerate() {
        let n = unit(d.normal).ok_or(VtkError::BadNormal {
            index: i,
            normal: d.normal,
            norm: (d.normal.iter().map(|x| x * x).sum::<f64>()).sqrt(),
        })?;
        let (u, v) = plane_basis(n);
        for k in 0..sides {
            let t = std::f64::consts::TAU * k as f64 / sides as f64;
            let (s, c) = t.sin_cos();
            points.push(std::array::from_fn(|j| {
                d.centre[j] + d.radius * (c * u[j] + s * v[j])
            }));
        }
    }
    let conn: Vec<i64> = (0..points.len() as i64).collect();
    let offs: Vec<i64> = (1..=disks.len() as i64).map(|k| k * sides as i64).collect();
    let cells = Cells {
        tag: "Polys",
        connectivity: &conn,
        offsets: &offs,
    };
    atomic_write_with(path, |w| {
        write_polydata(w, &points, &cells, &[], cell_fields)
    })?;
    Ok(())
}

/// Micro-cracks as 16-gon disks with cell data `mode` (0 = tensile, 1 = shear), `step`,
/// `time`, `axial_strain` (NaN when the procedure set none), `thickness`, `normal_stress`,
/// `shear_stress` and `normal`.
pub fn write_cracks_vtp(path: impl AsRef<Path>, cracks: &[Crack]) -> Result<(), VtkError> {
    let disks: Vec<Disk> = cracks
        .iter()
        .map(|c| Disk {
            centre: c.position,
            normal: c.normal,
            radius: c.radius,
        })
        .collect();
    let mode: Vec<i64> = cracks
        .iter()
        .map(|c| match c.mode {
            CrackMode::Tensile => 0,
            CrackMode::Shear => 1,
        })
        .collect();
    let step: Vec<i64> = cracks.iter().map(|c| c.step as i64).collect();
    let time: Vec<f64> = cracks.iter().map(|c| c.time).collect();
    let strain: Vec<f64> = cracks
        .iter()
        .map(|c| c.axial_strain.unwrap_or(f64::NAN))
        .collect();
    let thick: Vec<f64> = cracks.iter().map(|c| c.thickness).collect();
    let sn: Vec<f64> = cracks.iter().map(|c| c.normal_stress).collect();
    let ss: Vec<f64> = cracks.iter().map(|c| c.shear_stress).collect();
    let normal: Vec<[f64; 3]> = cracks.iter().map(|c| c.normal).collect();
    write_disks_vtp(
        path,
        &disks,
        16,
        &[
            Field::int("mode", &mode),
            Field::int("step", &step),
            Field::scalar("time", &time),
            Field::scalar("axial_strain", &strain),
            Field::scalar("thickness", &thick),
            Field::scalar("normal_stress", &sn),
            Field::scalar("shear_stress", &ss),
            Field::vector("normal", &normal),
        ],
    )
}
