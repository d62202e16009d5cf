//! The compiled part of the `sandpack` Python package (`sandpack._sandpack`).
//!
//! It wraps the library, never re-implements it: packs and their file formats
//! (`sandpack_io::formats`), the pore-network permeability (`sandpack_pnm`), the experiment
//! runner (`sandpack::run`) and the engine (`sandpack_dem::World`). Arrays go out as NumPy
//! arrays that own the Rust buffer (no copy); arrays come in as float64 NumPy arrays or
//! sequences and are checked for dtype, dimension and length before anything is built.
//! Errors become `sandpack.SandpackError` with the message the command line prints; wrong
//! argument types become `TypeError`. Long engine runs release the GIL and stop on Ctrl-C.
//! The pure-Python layer (`python/sandpack/__init__.py`) adds dict and DataFrame conveniences.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use sandpack_dem::{
    ContactLaw, DVec3, Elasticity, Material, SimParams, TimeStep, ViscousDamping, Wall, WallShape,
};
use sandpack_io::formats::{self, LammpsOptions, PackFormat};
use sandpack_pack::{Other, Pack};
use std::path::PathBuf;

create_exception!(
    _sandpack,
    SandpackError,
    PyException,
    "An error of sandpack: bad input (the message names the file, key or item, its value and the allowed range) or a simulation that cannot continue."
);

/// The message the command line prints for an error (`error: {e:#}` there).
fn err(e: impl Into<anyhow::Error>) -> PyErr {
    SandpackError::new_err(format!("{:#}", e.into()))
}

fn fmt_of(name: Option<&str>) -> PyResult<Option<PackFormat>> {
    name.map(|n| n.parse::<PackFormat>().map_err(err))
        .transpose()
}

/// A 1-D float64 input, named `item` in errors: a NumPy float64 array (read in place) or a
/// sequence of numbers.
fn floats(obj: &Bound<'_, PyAny>, item: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(match a.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => a.as_array().iter().copied().collect(),
        });
    }
    if let Ok(dtype) = obj.getattr("dtype") {
        let shape = obj
            .getattr("shape")
            .map(|s| s.to_string())
            .unwrap_or_default();
        return Err(PyTypeError::new_err(format!(
            "{item}: expected a 1-D float64 array, got an array of dtype {dtype} and shape {shape} \
             (convert with numpy.asarray({item}, dtype=float).ravel())"
        )));
    }
    obj.extract::<Vec<f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{item}: expected a 1-D float64 array or a sequence of numbers, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })
}

fn vec3(obj: &Bound<'_, PyAny>, item: &str) -> PyResult<[f64; 3]> {
    let v = floats(obj, item)?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{item}: expected three finite numbers, got {v:?}"
        )));
    }
    Ok([v[0], v[1], v[2]])
}

fn array_n3<'py>(py: Python<'py>, v: impl Iterator<Item = [f64; 3]>) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.flat_map(|a| a.into_iter()).collect();
    let n = flat.len() / 3;
    PyArray1::from_vec(py, flat)
        .reshape([n, 3])
        .expect("length is a multiple of 3")
}

// ------------------------------------------------------------------------------------------
// Packs
// ------------------------------------------------------------------------------------------

/// A set of spheres (centres and radii in metres), optionally with particle ids and size
/// classes.
///
/// ``Pack(x, y, z, r, ids=None, classes=None)``: four 1-D float64 arrays of equal length;
/// every value finite and every radius > 0.
#[pyclass(module = "sandpack._sandpack", name = "Pack", from_py_object)]
#[derive(Clone)]
pub struct PyPack {
    pub inner: Pack,
}

#[pymethods]
impl PyPack {
    #[new]
    #[pyo3(signature = (x, y, z, r, ids=None, classes=None))]
    fn new(
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        z: &Bound<'_, PyAny>,
        r: &Bound<'_, PyAny>,
        ids: Option<Vec<u64>>,
        classes: Option<Vec<u32>>,
    ) -> PyResult<Self> {
        let (x, y, z, r) = (
            floats(x, "x")?,
            floats(y, "y")?,
            floats(z, "z")?,
            floats(r, "r")?,
        );
        for (name, len) in [("y", y.len()), ("z", z.len()), ("r", r.len())] {
            if len != x.len() {
                return Err(PyValueError::new_err(format!(
                    "Pack: '{name}' has {len} values but 'x' has {}; x, y, z and r must have equal length",
                    x.len()
                )));
            }
        }
        for (name, v) in [
            ("ids", ids.as_ref().map(Vec::len)),
            ("classes", classes.as_ref().map(Vec::len)),
        ] {
            if let Some(len) = v
                && len != x.len()
            {
                return Err(PyValueError::new_err(format!(
                    "Pack: '{name}' has {len} values but the pack has {} spheres",
                    x.len()
                )));
            }
        }
        if x.is_empty() {
            return Err(PyValueError::new_err("Pack: no spheres (x is empty)"));
        }
        let centres = (0..x.len()).map(|i| [x[i], y[i], z[i]]).collect();
        let mut p =
            Pack::new(centres, r).map_err(|e| PyValueError::new_err(format!("Pack: {e}")))?;
        if let Some(ids) = &ids {
            let mut seen = std::collections::HashSet::new();
            if let Some(d) = ids.iter().find(|i| !seen.insert(**i)) {
                return Err(PyValueError::new_err(format!("Pack: id {d} appears twice")));
            }
        }
        p.ids = ids;
        p.classes = classes;
        Ok(PyPack { inner: p })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        let (lo, hi) = self.inner.bounds();
        format!(
            "Pack({} spheres, radius {:.4e}–{:.4e} m, bounds {:?}–{:?} m)",
            self.inner.len(),
            self.inner.r_min(),
            self.inner.r_max(),
            lo,
            hi
        )
    }

    /// x coordinates of the centres, m (a new array).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.centres.iter().map(|c| c[0]).collect())
    }
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.centres.iter().map(|c| c[1]).collect())
    }
    #[getter]
    fn z<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.centres.iter().map(|c| c[2]).collect())
    }
    /// Radii, m.
    #[getter]
    fn r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.radii.clone())
    }
    /// Centres as an (n, 3) array, m.
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.inner.centres.iter().copied())
    }
    /// Particle ids (uint64), or None.
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<u64>>> {
        self.inner.ids.clone().map(|v| PyArray1::from_vec(py, v))
    }
    /// Size classes (uint32), or None.
    #[getter]
    fn classes<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<u32>>> {
        self.inner
            .classes
            .clone()
            .map(|v| PyArray1::from_vec(py, v))
    }
    /// Axis-aligned bounds of the spheres: ((xmin, ymin, zmin), (xmax, ymax, zmax)), m.
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        self.inner.bounds()
    }
    /// Σ 4/3 π r³, m³ (overlaps not subtracted).
    fn solid_volume(&self) -> f64 {
        self.inner.solid_volume()
    }
    /// A copy with every length multiplied by `factor` (e.g. 1e-3 for a pack in mm).
    fn scaled(&self, factor: f64) -> PyResult<Self> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(PyValueError::new_err(format!(
                "scaled: factor {factor} must be finite and > 0"
            )));
        }
        Ok(PyPack {
            inner: self.inner.scaled(factor),
        })
    }
    /// Write the pack (see `sandpack.write_pack`).
    #[pyo3(signature = (path, format=None, density=2650.0))]
    fn write(&self, path: PathBuf, format: Option<&str>, density: f64) -> PyResult<()> {
        write_pack(self, path, format, density)
    }
    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// Read a pack: ``xyzr``, ``csv``, ``yade``, ``lammps-data`` or ``lammps-dump`` (default:
/// from the name or the content), gzipped or not. Lengths are multiplied by `scale`.
#[pyfunction]
#[pyo3(signature = (path, format=None, scale=1.0))]
fn read_pack(path: PathBuf, format: Option<&str>, scale: f64) -> PyResult<PyPack> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(PyValueError::new_err(format!(
            "read_pack: scale {scale} must be finite and > 0"
        )));
    }
    let r = formats::read_pack_as(&path, fmt_of(format)?).map_err(err)?;
    Ok(PyPack {
        inner: if scale == 1.0 {
            r.pack
        } else {
            r.pack.scaled(scale)
        },
    })
}

/// The container (box bounds) a LAMMPS file or walls file gives, as a dict, or None.
#[pyfunction]
fn read_container(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let c = formats::read_container(&path).map_err(err)?;
    let d = PyDict::new(py);
    match c {
        formats::Container::Box { lo, hi } => {
            d.set_item("shape", "box")?;
            d.set_item("lo", lo)?;
            d.set_item("hi", hi)?;
        }
        formats::Container::Cylinder {
            centre,
            radius,
            z_lo,
            z_hi,
        } => {
            d.set_item("shape", "cylinder")?;
            d.set_item("centre", centre)?;
            d.set_item("radius", radius)?;
            d.set_item("z_lo", z_lo)?;
            d.set_item("z_hi", z_hi)?;
        }
    }
    Ok(d)
}

/// Write a pack atomically, in `format` or the one the name suggests (``x y z r`` text
/// otherwise); gzipped when the name ends in ``.gz``. `density` goes into LAMMPS data files.
#[pyfunction]
#[pyo3(signature = (pack, path, format=None, density=2650.0))]
fn write_pack(pack: &PyPack, path: PathBuf, format: Option<&str>, density: f64) -> PyResult<()> {
    let f = fmt_of(format)?
        .or_else(|| PackFormat::from_name(&path))
        .unwrap_or(PackFormat::Xyzr);
    formats::write_pack_as(
        &path,
        &pack.inner,
        f,
        &LammpsOptions {
            density,
            container: None,
        },
    )
    .map_err(err)
}

/// The names of the pack formats.
#[pyfunction]
fn pack_formats() -> Vec<&'static str> {
    PackFormat::ALL.iter().map(|f| f.name()).collect()
}

// ------------------------------------------------------------------------------------------
// Permeability and runs
// ------------------------------------------------------------------------------------------

/// The permeability of `pack` as JSON text, the same object `sandpack perm` writes to
/// `permeability.json` (options, report, uncertainty, warnings); the Python layer turns it
/// into dicts and arrays, so fields added to the report pass through unchanged.
#[pyfunction]
#[pyo3(signature = (pack, throat="in-face", centre=None, radius=None, reference=None, k0="per-direction", spheres="centre+6", bootstrap=200, seed=1, solver="shared-pcg", conductance="r4-over-d", offset_tolerance=sandpack_pnm::DEFAULT_OFFSET_TOLERANCE))]
#[allow(clippy::too_many_arguments)]
fn permeability_json(
    py: Python<'_>,
    pack: &PyPack,
    throat: &str,
    centre: Option<&Bound<'_, PyAny>>,
    radius: Option<f64>,
    reference: Option<&PyPack>,
    k0: &str,
    spheres: &str,
    bootstrap: usize,
    seed: u64,
    solver: &str,
    conductance: &str,
    offset_tolerance: f64,
) -> PyResult<String> {
    use sandpack::perm;
    let mut opts = sandpack_pnm::PermOptions {
        throat_rule: perm::parse_throat_rule(throat).map_err(err)?,
        conductance: perm::parse_conductance(conductance).map_err(err)?,
        ..sandpack_pnm::PermOptions::default()
    };
    opts.solve.solver = perm::parse_solver(solver).map_err(err)?;
    let k0 = perm::parse_k0(k0).map_err(err)?;
    let unc = perm::parse_spheres(spheres).map_err(err)?.map(|spheres| {
        sandpack_pnm::UncertaintyOptions {
            spheres,
            bootstrap,
            seed,
            offset_tolerance,
        }
    });
    if let Some(c) = centre {
        opts.centre = Some(vec3(c, "centre")?);
    }
    if let Some(r) = radius {
        // As `sandpack perm --radius`: the shell of one largest radius must hold pores in
        // each of the 58 regions.
        let least = 3.0 * pack.inner.r_max();
        if !(r.is_finite() && r >= least) {
            return Err(PyValueError::new_err(format!(
                "radius {r:e} m: the control sphere must be at least 3 of the pack's largest \
                 radii ({least:.4e} m) to hold pores in all 58 regions; the default is 12 r_max \
                 ({:.4e} m)",
                12.0 * pack.inner.r_max()
            )));
        }
        opts.radius = Some(r);
    }
    let pack = pack.inner.clone();
    let rp = reference.map(|p| p.inner.clone());
    py.detach(move || -> anyhow::Result<String> {
        use anyhow::Context;
        // The reference first: its control spheres are the ones both states share.
        let state = match &rp {
            Some(rp) => Some(
                sandpack_pnm::analyze_set(rp, &opts, unc.as_ref(), None)
                    .context("permeability of the reference pack")?
                    .state,
            ),
            None => None,
        };
        let a =
            sandpack_pnm::analyze_set(&pack, &opts, unc.as_ref(), state.as_ref().map(|s| (s, k0)))
                .context("permeability of the pack")?;
        #[derive(serde::Serialize)]
        struct Out<'a> {
            options: &'a sandpack_pnm::PermOptions,
            headline: &'static str,
            k0_used: &'static str,
            #[serde(flatten)]
            report: &'a sandpack_pnm::PermeabilityReport,
            uncertainty: Option<&'a sandpack_pnm::Uncertainty>,
            warnings: Vec<String>,
        }
        Ok(serde_json::to_string(&Out {
            options: &opts,
            headline: "tensor",
            k0_used: perm::k0_label(&a.report.reference_kind),
            report: &a.report,
            uncertainty: a.uncertainty.as_ref(),
            warnings: perm::warnings(&a.report),
        })?)
    })
    .map_err(err)
}

/// An experiment given as TOML text, as a TOML text (checked by the experiment reader).
#[pyfunction]
fn experiment_from_json(json: &str) -> PyResult<String> {
    let v: serde_json::Value = serde_json::from_str(json).map_err(err)?;
    let t: toml::Value = serde_json::from_value(v).map_err(|e| {
        SandpackError::new_err(format!(
            "experiment dict: {e} (values must be strings, numbers, booleans, lists or dicts; None is not allowed)"
        ))
    })?;
    let text = toml::to_string(&t).map_err(err)?;
    sandpack_config::from_toml(&text)
        .map_err(|e| err(anyhow::Error::new(e).context("experiment dict")))?;
    Ok(text)
}

/// Run an experiment file into the results folder `out` (``sandpack run``).
#[pyfunction]
#[pyo3(signature = (experiment, out, force=false, no_permeability=false, checkpoint_every=20000))]
fn run_file(
    py: Python<'_>,
    experiment: Option<PathBuf>,
    out: PathBuf,
    force: bool,
    no_permeability: bool,
    checkpoint_every: u64,
) -> PyResult<()> {
    let options = sandpack::run::RunOptions {
        no_permeability,
        checkpoint_every,
        stop_after: 0,
    };
    py.detach(move || sandpack::run::run_experiment(experiment.as_deref(), &out, force, options))
        .map_err(err)
}

/// Continue a killed run (``sandpack resume``).
#[pyfunction]
fn resume(py: Python<'_>, folder: PathBuf) -> PyResult<()> {
    py.detach(move || sandpack::run::resume_folder(&folder, 0))
        .map_err(err)
}

// ------------------------------------------------------------------------------------------
// The engine
// ------------------------------------------------------------------------------------------

/// A grain (or wall) material.
///
/// ``Material(density, friction, shear_modulus=None, poisson=None, kn=None, ks=None)``: give
/// ``shear_modulus`` (Pa) and ``poisson`` for the Hertz–Mindlin laws, or ``kn`` and ``ks``
/// (N/m) for the linear law. ``density`` in kg/m³.
#[pyclass(module = "sandpack._sandpack", name = "Material", from_py_object)]
#[derive(Clone)]
pub struct PyMaterial {
    inner: Material,
}

fn elasticity(
    shear_modulus: Option<f64>,
    poisson: Option<f64>,
    kn: Option<f64>,
    ks: Option<f64>,
) -> PyResult<Elasticity> {
    let e = match (shear_modulus, poisson, kn, ks) {
        (Some(g), Some(nu), None, None) => Elasticity::Hertz {
            shear_modulus: g,
            poisson: nu,
        },
        (None, None, Some(kn), ks) => Elasticity::Linear {
            kn,
            ks: ks.unwrap_or(kn),
        },
        _ => {
            return Err(PyValueError::new_err(
                "give shear_modulus and poisson (Hertz–Mindlin) or kn (and ks) (linear), not both",
            ));
        }
    };
    e.validate().map_err(err)?;
    Ok(e)
}

#[pymethods]
impl PyMaterial {
    #[new]
    #[pyo3(signature = (density, friction, shear_modulus=None, poisson=None, kn=None, ks=None))]
    fn new(
        density: f64,
        friction: f64,
        shear_modulus: Option<f64>,
        poisson: Option<f64>,
        kn: Option<f64>,
        ks: Option<f64>,
    ) -> PyResult<Self> {
        let m = Material {
            density,
            elasticity: elasticity(shear_modulus, poisson, kn, ks)?,
            friction,
        };
        m.validate().map_err(err)?;
        Ok(PyMaterial { inner: m })
    }
    #[getter]
    fn density(&self) -> f64 {
        self.inner.density
    }
    #[getter]
    fn friction(&self) -> f64 {
        self.inner.friction
    }
    fn __repr__(&self) -> String {
        format!("Material({:?})", self.inner)
    }
}

fn law_of(name: &str) -> PyResult<ContactLaw> {
    Ok(match name {
        "hertz-mindlin" | "full-hertz-mindlin" => ContactLaw::HertzMindlin,
        "simplified-hertz-mindlin" | "pfc-hertz" => ContactLaw::SimplifiedHertzMindlin {
            wall_overlap_factor: 2.0,
        },
        "linear" => ContactLaw::Linear,
        other => {
            return Err(PyValueError::new_err(format!(
                "law '{other}' is not known; allowed: hertz-mindlin (full, LAMMPS/YADE), simplified-hertz-mindlin (PFC), linear"
            )));
        }
    })
}

/// The engine: spheres, walls and persistent contacts, stepped from Python.
///
/// ``World(pack, material, law="hertz-mindlin", damping=0.7, gravity=(0, 0, 0),
/// dt=None, safety=0.2, threads=None)``: every sphere of `pack` gets `material`. The step is
/// `safety` × the critical step unless a fixed `dt` (s) is given. `damping` is the local
/// (Cundall) damping coefficient. Walls are added with `add_plane`, `add_box` and
/// `add_cylinder`; their velocities can be set between calls to `step`, which is how a
/// Python-side servo drives them.
#[pyclass(module = "sandpack._sandpack", name = "World")]
pub struct PyWorld {
    w: sandpack_dem::World,
}

fn check_index(i: usize, n: usize, what: &str) -> PyResult<()> {
    if i >= n {
        return Err(PyIndexError::new_err(format!(
            "{what} {i} does not exist (there are {n})"
        )));
    }
    Ok(())
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (pack, material, law="hertz-mindlin", damping=0.7, gravity=None, dt=None, safety=0.2, threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        pack: &PyPack,
        material: &PyMaterial,
        law: &str,
        damping: f64,
        gravity: Option<&Bound<'_, PyAny>>,
        dt: Option<f64>,
        safety: f64,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let gravity = match gravity {
            Some(g) => DVec3::from_array(vec3(g, "gravity")?),
            None => DVec3::ZERO,
        };
        let params = SimParams {
            law: law_of(law)?,
            viscous: ViscousDamping::None,
            local_damping: damping,
            gravity,
            time_step: match dt {
                Some(dt) => TimeStep::Fixed {
                    dt,
                    allow_unstable: false,
                },
                None => TimeStep::Auto { safety },
            },
            threads,
            ..SimParams::default()
        };
        let w = sandpack_lab::procedure::world_from_pack(&pack.inner, params, material.inner)
            .map_err(err)?;
        Ok(PyWorld { w })
    }

    /// Run `n` steps with the GIL released; Ctrl-C stops between chunks of steps.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        const CHUNK: u64 = 500;
        let mut left = n;
        while left > 0 {
            let k = left.min(CHUNK);
            let w = &mut self.w;
            py.detach(|| w.run(k, &mut [])).map_err(err)?;
            left -= k;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Add an infinite plane through `point` whose `normal` points into the domain; returns
    /// its index. Wall elasticity defaults to the first material's.
    #[pyo3(signature = (point, normal, friction=0.0, material=None))]
    fn add_plane(
        &mut self,
        point: &Bound<'_, PyAny>,
        normal: &Bound<'_, PyAny>,
        friction: f64,
        material: Option<&PyMaterial>,
    ) -> PyResult<usize> {
        let p = DVec3::from_array(vec3(point, "point")?);
        let n = DVec3::from_array(vec3(normal, "normal")?);
        if n.length() == 0.0 {
            return Err(PyValueError::new_err("normal: must not be zero"));
        }
        let e = self.wall_elasticity(material)?;
        self.w
            .add_wall(Wall::new(
                WallShape::Plane {
                    point: p,
                    normal: n.normalize(),
                },
                e,
                friction,
            ))
            .map_err(err)
    }

    /// Six planes bounding the box `lo`–`hi` (inward normals), returned as indices in the
    /// order −x, +x, −y, +y, −z (bottom), +z (top). Every sphere must lie inside the box (an
    /// overlap of at most 5 % of its radius is accepted).
    #[pyo3(signature = (lo, hi, friction=0.0, material=None))]
    fn add_box(
        &mut self,
        lo: &Bound<'_, PyAny>,
        hi: &Bound<'_, PyAny>,
        friction: f64,
        material: Option<&PyMaterial>,
    ) -> PyResult<Vec<usize>> {
        let lo = vec3(lo, "lo")?;
        let hi = vec3(hi, "hi")?;
        for k in 0..3 {
            if hi[k] <= lo[k] {
                return Err(PyValueError::new_err(format!(
                    "add_box: hi {hi:?} must exceed lo {lo:?} on every axis"
                )));
            }
        }
        let c = formats::Container::Box { lo, hi };
        formats::check_enclosed(&self.w.to_pack(), &c, 0.05).map_err(err)?;
        let e = self.wall_elasticity(material)?;
        let mut out = Vec::new();
        for k in 0..3 {
            for (v, sign) in [(lo[k], 1.0), (hi[k], -1.0)] {
                let mut p = [
                    0.5 * (lo[0] + hi[0]),
                    0.5 * (lo[1] + hi[1]),
                    0.5 * (lo[2] + hi[2]),
                ];
                p[k] = v;
                let mut n = [0.0; 3];
                n[k] = sign;
                out.push(
                    self.w
                        .add_wall(Wall::new(
                            WallShape::Plane {
                                point: DVec3::from_array(p),
                                normal: DVec3::from_array(n),
                            },
                            e,
                            friction,
                        ))
                        .map_err(err)?,
                );
            }
        }
        Ok(out)
    }

    /// The inside of a cylinder (axis through `centre`, `radius`, `height`); returns its index.
    #[pyo3(signature = (centre, axis, radius, height, friction=0.0, material=None))]
    fn add_cylinder(
        &mut self,
        centre: &Bound<'_, PyAny>,
        axis: &Bound<'_, PyAny>,
        radius: f64,
        height: f64,
        friction: f64,
        material: Option<&PyMaterial>,
    ) -> PyResult<usize> {
        let c = DVec3::from_array(vec3(centre, "centre")?);
        let a = DVec3::from_array(vec3(axis, "axis")?);
        if a.length() == 0.0 {
            return Err(PyValueError::new_err("axis: must not be zero"));
        }
        let e = self.wall_elasticity(material)?;
        self.w
            .add_wall(Wall::new(
                WallShape::CylinderInside {
                    centre: c,
                    axis: a.normalize(),
                    radius,
                    half_height: 0.5 * height,
                },
                e,
                friction,
            ))
            .map_err(err)
    }

    /// Number of spheres.
    fn __len__(&self) -> usize {
        self.w.particles.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "World({} spheres, {} walls, step {}, time {:.6e} s, dt {:.3e} s)",
            self.w.particles.len(),
            self.w.walls.len(),
            self.w.step,
            self.w.time,
            self.w.dt
        )
    }
    /// Steps done so far (YADE's ``O.iter``).
    #[getter]
    fn iteration(&self) -> u64 {
        self.w.step
    }
    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.w.time
    }
    /// Current time step, s (0 before the first step).
    #[getter]
    fn dt(&self) -> f64 {
        self.w.dt
    }
    /// The critical time step of the current state, s.
    fn critical_dt(&self) -> f64 {
        self.w.critical_dt()
    }
    /// Sphere ids (stable; storage order may change at neighbour rebuilds).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_vec(py, self.w.particles.id.clone())
    }
    /// Centres, (n, 3), m.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.w.particles.pos.iter().map(|v| v.to_array()))
    }
    /// Velocities, (n, 3), m/s.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.w.particles.vel.iter().map(|v| v.to_array()))
    }
    /// Angular velocities, (n, 3), rad/s.
    #[getter]
    fn spins<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.w.particles.spin.iter().map(|v| v.to_array()))
    }
    /// Resultant forces of the last step, (n, 3), N.
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.w.particles.force.iter().map(|v| v.to_array()))
    }
    /// Radii, m.
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.w.particles.radius.clone())
    }
    /// Set every sphere's velocity from an (n, 3) float64 array, m/s.
    fn set_velocities(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.w.particles.len();
        let flat = floats(
            &v.call_method0("ravel").unwrap_or_else(|_| v.clone()),
            "velocities",
        )?;
        if flat.len() != 3 * n || flat.iter().any(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "set_velocities: expected {n} × 3 finite values, got {}",
                flat.len()
            )));
        }
        for (i, c) in flat.chunks_exact(3).enumerate() {
            self.w.particles.vel[i] = DVec3::new(c[0], c[1], c[2]);
        }
        Ok(())
    }

    /// Contacts (touching or bonded) as a dict of arrays: ``a`` (id), ``b`` (id, or −1 for a
    /// wall), ``wall`` (wall index, or −1), ``point`` (n, 3), ``normal`` (n, 3, from a to b),
    /// ``normal_force`` (N, compression positive), ``shear_force`` (n, 3), ``sliding``,
    /// ``bonded``.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let recs = self.w.contact_records();
        let d = PyDict::new(py);
        d.set_item(
            "a",
            PyArray1::from_vec(py, recs.iter().map(|c| c.a as i64).collect()),
        )?;
        let (b, wall): (Vec<i64>, Vec<i64>) = recs
            .iter()
            .map(|c| match c.b {
                Other::Particle(id) => (id as i64, -1),
                Other::Wall(w) => (-1, w as i64),
            })
            .unzip();
        d.set_item("b", PyArray1::from_vec(py, b))?;
        d.set_item("wall", PyArray1::from_vec(py, wall))?;
        d.set_item("point", array_n3(py, recs.iter().map(|c| c.point)))?;
        d.set_item("normal", array_n3(py, recs.iter().map(|c| c.normal)))?;
        d.set_item(
            "normal_force",
            PyArray1::from_vec(py, recs.iter().map(|c| c.normal_force).collect()),
        )?;
        d.set_item(
            "shear_force",
            array_n3(py, recs.iter().map(|c| c.shear_force)),
        )?;
        d.set_item(
            "sliding",
            PyArray1::from_vec(py, recs.iter().map(|c| c.sliding).collect()),
        )?;
        d.set_item(
            "bonded",
            PyArray1::from_vec(py, recs.iter().map(|c| c.bonded).collect()),
        )?;
        Ok(d)
    }

    /// Number of walls.
    #[getter]
    fn wall_count(&self) -> usize {
        self.w.walls.len()
    }
    /// Force the spheres exerted on each wall in the last step, (walls, 3), N.
    #[getter]
    fn wall_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        array_n3(py, self.w.walls.iter().map(|w| w.force.to_array()))
    }
    /// Sum of the contact normal stiffnesses on each wall in the last step, N/m (servo gain).
    #[getter]
    fn wall_stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.w.walls.iter().map(|w| w.stiffness_sum).collect())
    }
    /// Reference point of wall `i` (plane point, rectangle or cylinder centre), m.
    fn wall_position(&self, i: usize) -> PyResult<[f64; 3]> {
        check_index(i, self.w.walls.len(), "wall")?;
        Ok(match self.w.walls[i].shape {
            WallShape::Plane { point, .. } => point.to_array(),
            WallShape::Rect { centre, .. } | WallShape::CylinderInside { centre, .. } => {
                centre.to_array()
            }
        })
    }
    /// Velocity of wall `i`, m/s.
    fn wall_velocity(&self, i: usize) -> PyResult<[f64; 3]> {
        check_index(i, self.w.walls.len(), "wall")?;
        Ok(self.w.walls[i].velocity.to_array())
    }
    /// Set the translation velocity of wall `i` (m/s); it holds until changed.
    fn set_wall_velocity(&mut self, i: usize, velocity: &Bound<'_, PyAny>) -> PyResult<()> {
        check_index(i, self.w.walls.len(), "wall")?;
        self.w.walls[i].velocity = DVec3::from_array(vec3(velocity, "velocity")?);
        Ok(())
    }
    /// Set d(radius)/dt of cylinder wall `i`, m/s.
    fn set_wall_radial_velocity(&mut self, i: usize, rate: f64) -> PyResult<()> {
        check_index(i, self.w.walls.len(), "wall")?;
        if !matches!(self.w.walls[i].shape, WallShape::CylinderInside { .. }) {
            return Err(PyValueError::new_err(format!("wall {i} is not a cylinder")));
        }
        if !rate.is_finite() {
            return Err(PyValueError::new_err(format!("rate {rate} must be finite")));
        }
        self.w.walls[i].radial_velocity = rate;
        Ok(())
    }

    /// Love–Weber average stress of all contacts, 3 × 3, Pa, compression positive, over
    /// `volume` m³ (default: the box of the spheres' bounds).
    #[pyo3(signature = (volume=None))]
    fn stress<'py>(
        &self,
        py: Python<'py>,
        volume: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = match volume {
            Some(v) if v.is_finite() && v > 0.0 => v,
            Some(v) => {
                return Err(PyValueError::new_err(format!(
                    "volume {v} m³ must be finite and > 0"
                )));
            }
            None => {
                let (lo, hi) = self.w.to_pack().bounds();
                (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2])
            }
        };
        let s = self.w.stress_tensor(&|_| true, v);
        Ok(array_n3(py, s.into_iter()))
    }
    /// Kinetic energy, J.
    fn kinetic_energy(&self) -> f64 {
        self.w.kinetic_energy()
    }
    /// Mean unbalanced force over mean contact force (YADE's ``unbalancedForce()``).
    fn unbalanced_force(&self) -> f64 {
        self.w.unbalanced_force_ratio()
    }
    /// Mean contacts per sphere.
    fn coordination_number(&self) -> f64 {
        self.w.coordination_number()
    }
    /// The energy ledger (J) as a dict.
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.w.energy();
        let d = PyDict::new(py);
        d.set_item("kinetic", e.kinetic)?;
        d.set_item("elastic", e.elastic)?;
        d.set_item("gravity_work", e.gravity_work)?;
        d.set_item("wall_work", e.wall_work)?;
        d.set_item("friction", e.friction)?;
        d.set_item("local_damping", e.local_damping)?;
        d.set_item("viscous_damping", e.viscous_damping)?;
        d.set_item("total", e.total())?;
        Ok(d)
    }
    /// The spheres now, as a Pack (with ids).
    fn to_pack(&self) -> PyPack {
        PyPack {
            inner: self.w.to_pack(),
        }
    }
    /// The whole state as bytes; `World.restore(bytes)` continues bit for bit.
    fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.w.to_checkpoint())
    }
    /// A world from `checkpoint()` bytes.
    #[staticmethod]
    fn restore(data: &[u8]) -> PyResult<Self> {
        Ok(PyWorld {
            w: sandpack_dem::World::from_checkpoint(data).map_err(err)?,
        })
    }
    /// Write the state atomically to `path` (a checksummed checkpoint file).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        sandpack_io::write_checkpoint(&path, &self.w.to_checkpoint()).map_err(err)
    }
    /// A world from a file written by `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let bytes = sandpack_io::read_checkpoint(&path).map_err(err)?;
        Self::restore(&bytes)
    }
}

impl PyWorld {
    fn wall_elasticity(&self, m: Option<&PyMaterial>) -> PyResult<Elasticity> {
        match m {
            Some(m) => Ok(m.inner.elasticity),
            None => self
                .w
                .materials
                .first()
                .map(|m| m.elasticity)
                .ok_or_else(|| PyValueError::new_err("the world has no material")),
        }
    }
}

#[pymodule]
fn _sandpack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SandpackError", m.py().get_type::<SandpackError>())?;
    m.add_class::<PyPack>()?;
    m.add_class::<PyMaterial>()?;
    m.add_class::<PyWorld>()?;
    m.add_function(wrap_pyfunction!(read_pack, m)?)?;
    m.add_function(wrap_pyfunction!(write_pack, m)?)?;
    m.add_function(wrap_pyfunction!(read_container, m)?)?;
    m.add_function(wrap_pyfunction!(pack_formats, m)?)?;
    m.add_function(wrap_pyfunction!(permeability_json, m)?)?;
    m.add_function(wrap_pyfunction!(experiment_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_file, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
