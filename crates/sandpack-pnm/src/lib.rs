//! Directional permeability of a sphere pack from a Delaunay pore network, as in the thesis
//! (chapter 2.5, appendix C `Perm_Pack_Sphere.m`) with the formulas of docs/physics.md §10.
//!
//! Pipeline ([`analyze`]): Delaunay tetrahedra of the sphere centres (`sandpack-delaunay`)
//! → pores (tetrahedra with centre in the control sphere) and throats (shared faces, radius of
//! the circle inscribed between the three spheres, §10.3) → conductance `r⁴/d` (§10.4) → for
//! each of 58 shell regions a Kirchhoff solve with `+P` on it and `−P` on the opposite region
//! (§10.5) → directional `K = C μ L / A` → sphere and ellipsoid fits of `√(K/K0)` (thesis) and
//! the permeability tensor from volume-averaged flux and gradient vectors (§10.6).
//!
//! Networks from other sources enter at [`directional_permeability`] with a [`Network`].

pub mod fit;
pub mod geometry;
pub mod network;
pub mod regions;
pub mod solve;
pub mod uncertainty;

use std::time::Instant;

use crate::regions::regions as all_regions;

use sandpack_pack::{Pack, PackError};
use serde::{Deserialize, Serialize};

pub use fit::{EllipsoidFit, SphereFit, TensorFit, ellipsoid_fit, sphere_fit, tensor_fit};
pub use geometry::{ThroatRule, throat_radius};
pub use network::{ConductanceModel, Network, NetworkStats, network_from_tessellation};
pub use regions::{N_REGIONS, Region, equal_area_lower, regions};
pub use solve::{
    DirectionResult, DirectionalResults, FlowField, SolveOptions, SolverKind,
    directional_permeability, flow_field,
};
pub use uncertainty::{
    DEFAULT_OFFSET_TOLERANCE, K0Choice, Principal, PrincipalStats, SphereEstimate, SphereSet,
    Uncertainty, UncertaintyOptions,
};

/// Errors of the pore-network analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PnmError {
    #[error("invalid pack: {0}")]
    InvalidPack(#[from] PackError),
    #[error("a pore network needs at least {min} spheres, got {got}")]
    TooFewSpheres { got: usize, min: usize },
    #[error("spheres {first} and {second} have the same centre")]
    DuplicateCentre { first: usize, second: usize },
    #[error("all {spheres} sphere centres are coplanar: no tetrahedron, no pore network")]
    Coplanar { spheres: usize },
    #[error("tessellation failed: {0}")]
    Tessellation(#[from] sandpack_delaunay::DelaunayError),
    #[error(
        "control sphere of radius {radius_m} m about {centre_m:?} does not fit in the pack bounds; the largest radius that fits is {max_radius_m} m"
    )]
    ControlVolumeTooLarge {
        radius_m: f64,
        centre_m: [f64; 3],
        max_radius_m: f64,
    },
    #[error("{field} = {value} is invalid: must be {allowed}")]
    InvalidOption {
        field: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("network: {what} has {got} entries, expected {expected}")]
    NetworkLength {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("network: {what}[{index}] = {value} is not allowed (finite, ≥ 0)")]
    NetworkValue {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("network: throat {index} joins pores {a} and {b}; pores are 0..{pores} and distinct")]
    BadThroat {
        index: usize,
        a: u32,
        b: u32,
        pores: usize,
    },
    #[error(
        "shell region {region} holds no pore ({shell_pores} shell pores in all): the control sphere is too small for the 58 regions"
    )]
    EmptyRegion { region: usize, shell_pores: usize },
    #[error("region {region}: no open path joins the inlet to the outlet")]
    NoFlowPath { region: usize },
    #[error("linear solver failed: {message}")]
    Solver { message: String },
    #[error("{what} fit failed: {reason}")]
    Fit { what: &'static str, reason: String },
    #[error("reference has {got} directional values, expected {expected}")]
    ReferenceLength { got: usize, expected: usize },
    #[error(
        "the control spheres '{set}' do not fit inside the specimen about the control sphere of radius {radius_m} m (even shrunk to twice the shell thickness); choose --spheres centre or a smaller --radius"
    )]
    SphereSetDoesNotFit { set: &'static str, radius_m: f64 },
    #[error(
        "the reference's control sphere (radius {radius_m} m about {centre_m:?}) does not lie inside the grains of this pack; the two states must share one control sphere"
    )]
    ReferenceSphereOutside { radius_m: f64, centre_m: [f64; 3] },
}

/// The spherical control volume and its shell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlVolume {
    /// Centre, m.
    pub centre: [f64; 3],
    /// Radius R_cv, m.
    pub radius: f64,
    /// Shell thickness (the inlet/outlet pores lie within it of the surface), m.
    pub shell: f64,
}

impl ControlVolume {
    fn check(&self) -> Result<(), PnmError> {
        if self.centre.iter().any(|v| !v.is_finite()) {
            return Err(PnmError::InvalidOption {
                field: "control volume centre",
                value: self
                    .centre
                    .iter()
                    .copied()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f64::NAN),
                allowed: "finite",
            });
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(PnmError::InvalidOption {
                field: "control volume radius",
                value: self.radius,
                allowed: "finite and > 0",
            });
        }
        if !(self.shell.is_finite() && self.shell > 0.0 && self.shell <= self.radius) {
            return Err(PnmError::InvalidOption {
                field: "shell thickness",
                value: self.shell,
                allowed: "> 0 and ≤ the control-sphere radius",
            });
        }
        Ok(())
    }
}

/// Which tessellation of the pack gives the pores (docs/physics.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Tessellation {
    /// Delaunay tetrahedra of the sphere centres (the thesis).
    #[default]
    Delaunay,
    /// The regular (power, weighted Delaunay) triangulation of the centres weighted by r²,
    /// dual to the power diagram (YADE's flow engine, through CGAL).
    Power,
}

impl Tessellation {
    pub fn name(self) -> &'static str {
        match self {
            Tessellation::Delaunay => "delaunay",
            Tessellation::Power => "power",
        }
    }
}

/// The tessellation of `pack` of the chosen kind.
pub fn tessellate(
    pack: &Pack,
    kind: Tessellation,
) -> Result<sandpack_delaunay::Tetrahedralization, PnmError> {
    Ok(match kind {
        Tessellation::Delaunay => sandpack_delaunay::tetrahedralize(&pack.centres)?,
        Tessellation::Power => {
            sandpack_delaunay::regular_tetrahedralize(&pack.centres, &pack.radii)?
        }
    })
}

/// Options of [`analyze`]. Defaults are the thesis's choices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PermOptions {
    /// Control-sphere centre, m; `None` = the pack's centroid.
    pub centre: Option<[f64; 3]>,
    /// Control-sphere radius, m; `None` = `radius_factor · r_max`.
    pub radius: Option<f64>,
    /// Thesis: 12.
    pub radius_factor: f64,
    /// Shell thickness, m; `None` = `r_max` (thesis).
    pub shell: Option<f64>,
    pub throat_rule: ThroatRule,
    pub conductance: ConductanceModel,
    pub solve: SolveOptions,
    /// Delaunay (thesis, default) or power tessellation.
    #[serde(default)]
    pub tessellation: Tessellation,
}

impl Default for PermOptions {
    fn default() -> Self {
        PermOptions {
            centre: None,
            radius: None,
            radius_factor: 12.0,
            shell: None,
            throat_rule: ThroatRule::InFace,
            conductance: ConductanceModel::R4OverD,
            solve: SolveOptions::default(),
            tessellation: Tessellation::Delaunay,
        }
    }
}

/// The K0 that normalises the ellipsoid fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum K0Reference {
    /// One isotropic value, m² (the sphere fit of a reference pack).
    Isotropic(f64),
    /// One value per region, m² (normalise direction by direction).
    Directional(Vec<f64>),
}

impl K0Reference {
    /// Direction-by-direction reference from an earlier report (e.g. the undeformed pack).
    pub fn directional_from(report: &PermeabilityReport) -> K0Reference {
        K0Reference::Directional(report.directions.iter().map(|d| d.k_m2).collect())
    }
    /// Isotropic reference from an earlier report's sphere fit.
    pub fn isotropic_from(report: &PermeabilityReport) -> K0Reference {
        K0Reference::Isotropic(report.sphere.k_iso)
    }
}

/// Seconds per stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PermTimings {
    pub tessellation_s: f64,
    pub network_s: f64,
    /// Symbolic analysis plus the 29 factorisations and solves.
    pub solves_s: f64,
    /// Of which the symbolic analysis (ordering and elimination tree).
    pub symbolic_s: f64,
    pub fits_s: f64,
    pub total_s: f64,
    /// Conjugate-gradient iterations of the shared-factor solver on the main sphere.
    #[serde(default)]
    pub solver_iterations: usize,
}

/// Everything [`analyze`] measures. Lengths in m, permeabilities in m², flows in m³/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PermeabilityReport {
    pub spheres: usize,
    pub r_max_m: f64,
    pub control_volume: ControlVolume,
    pub viscosity_pa_s: f64,
    pub network: NetworkStats,
    pub pores_in_cv: usize,
    pub open_throats: usize,
    pub shell_pores: usize,
    pub isolated_pores: usize,
    /// Largest relative inflow/outflow mismatch over the 58 directions.
    pub max_imbalance: f64,
    /// The 58 directional values (thesis method), region by region.
    pub directions: Vec<DirectionResult>,
    /// Thesis: isotropic fit of √K (K_iso in m²).
    pub sphere: SphereFit,
    /// K0 used for the ellipsoid (m²): `None` when normalised direction by direction.
    pub reference_k0_m2: Option<f64>,
    /// Whether K0 came from this pack (`"self"`), an isotropic reference or a directional one.
    pub reference_kind: String,
    /// Thesis: ellipsoid fitted to √(K/K0) n; principal values of K/K0 and directions.
    pub ellipsoid: EllipsoidFit,
    /// Beyond the thesis: permeability tensor from flux and gradient vectors (docs/physics.md
    /// §10.6), m².
    pub tensor: TensorFit,
    /// The tensor's principal values over K0 along each principal axis, K0 from the
    /// reference state (`reference_kind`): per-direction = `aᵀ K_ref a`, sphere-fit = the
    /// reference's sphere fit. `None` without a reference.
    #[serde(default)]
    pub tensor_k_over_k0: Option<[f64; 3]>,
    pub timings: PermTimings,
}

/// Geometry for visualisation (VTK): pore points and throat lines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkGeometry {
    pub pore_pos_m: Vec<[f64; 3]>,
    pub pore_volume_m3: Vec<f64>,
    pub throats: Vec<(u32, u32)>,
    pub throat_radius_m: Vec<f64>,
    /// Flows of the chosen direction, m³/s, and pore pressures, Pa.
    pub flow: FlowField,
}

fn check_pack(pack: &Pack) -> Result<(), PnmError> {
    pack.validate()?;
    if pack.len() < 5 {
        return Err(PnmError::TooFewSpheres {
            got: pack.len(),
            min: 5,
        });
    }
    let mut idx: Vec<usize> = (0..pack.len()).collect();
    idx.sort_by(|&a, &b| {
        let (p, q) = (pack.centres[a], pack.centres[b]);
        p[0].total_cmp(&q[0])
            .then(p[1].total_cmp(&q[1]))
            .then(p[2].total_cmp(&q[2]))
    });
    for w in idx.windows(2) {
        if pack.centres[w[0]] == pack.centres[w[1]] {
            return Err(PnmError::DuplicateCentre {
                first: w[0].min(w[1]),
                second: w[0].max(w[1]),
            });
        }
    }
    if coplanar(&pack.centres) {
        return Err(PnmError::Coplanar {
            spheres: pack.len(),
        });
    }
    Ok(())
}

/// Exact test (Shewchuk's predicates) that all points lie in one plane.
fn coplanar(p: &[[f64; 3]]) -> bool {
    let c = |a: [f64; 3]| robust::Coord3D {
        x: a[0],
        y: a[1],
        z: a[2],
    };
    let c2 = |a: [f64; 3], i: usize, j: usize| robust::Coord { x: a[i], y: a[j] };
    let Some(&p0) = p.first() else {
        return true;
    };
    let Some(&p1) = p.iter().find(|&&q| q != p0) else {
        return true;
    };
    let collinear = |q: [f64; 3]| {
        [(0, 1), (1, 2), (0, 2)]
            .iter()
            .all(|&(i, j)| robust::orient2d(c2(p0, i, j), c2(p1, i, j), c2(q, i, j)) == 0.0)
    };
    let Some(&p2) = p.iter().find(|&&q| !collinear(q)) else {
        return true;
    };
    p.iter()
        .all(|&q| robust::orient3d(c(p0), c(p1), c(p2), c(q)) == 0.0)
}

/// The control volume of `pack` under `opts`, checked against the pack's bounds.
pub fn control_volume(pack: &Pack, opts: &PermOptions) -> Result<ControlVolume, PnmError> {
    let r_max = pack.r_max();
    if !(opts.radius_factor.is_finite() && opts.radius_factor > 0.0) {
        return Err(PnmError::InvalidOption {
            field: "radius_factor",
            value: opts.radius_factor,
            allowed: "finite and > 0",
        });
    }
    let cv = ControlVolume {
        centre: opts.centre.unwrap_or_else(|| pack.centroid()),
        radius: opts.radius.unwrap_or(opts.radius_factor * r_max),
        shell: opts.shell.unwrap_or(r_max),
    };
    cv.check()?;
    let (lo, hi) = pack.bounds();
    let fit = (0..3)
        .map(|k| (cv.centre[k] - lo[k]).min(hi[k] - cv.centre[k]))
        .fold(f64::INFINITY, f64::min);
    if cv.radius > fit {
        return Err(PnmError::ControlVolumeTooLarge {
            radius_m: cv.radius,
            centre_m: cv.centre,
            max_radius_m: fit.max(0.0),
        });
    }
    Ok(cv)
}

/// Tessellate `pack` and build the control-sphere network.
pub fn build_network(
    pack: &Pack,
    opts: &PermOptions,
) -> Result<(Network, NetworkStats, ControlVolume, PermTimings), PnmError> {
    check_pack(pack)?;
    let cv = control_volume(pack, opts)?;
    let t0 = Instant::now();
    let tess = tessellate(pack, opts.tessellation)?;
    let tessellation_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (net, stats) = network_from_tessellation(pack, &tess.tets, &tess.neighbors, &cv, opts);
    let timings = PermTimings {
        tessellation_s,
        network_s: t1.elapsed().as_secs_f64(),
        ..PermTimings::default()
    };
    Ok((net, stats, cv, timings))
}

/// Directional permeability of `pack`; the ellipsoid is normalised by this pack's own sphere
/// fit (K0 = K_iso).
pub fn analyze(pack: &Pack, opts: &PermOptions) -> Result<PermeabilityReport, PnmError> {
    run(pack, None, opts)
}

/// As [`analyze`], with the ellipsoid fitted to √(K/K0) for a reference K0 (the undeformed
/// specimen).
pub fn analyze_with_reference(
    pack: &Pack,
    reference_k0: &K0Reference,
    opts: &PermOptions,
) -> Result<PermeabilityReport, PnmError> {
    run(pack, Some(reference_k0), opts)
}

/// Pores, throats with radii, and the flow field of inlet region `inlet` (for VTK output).
pub fn network_geometry(
    pack: &Pack,
    opts: &PermOptions,
    inlet: usize,
) -> Result<NetworkGeometry, PnmError> {
    let (net, _, cv, _) = build_network(pack, opts)?;
    let flow = flow_field(&net, &cv, &opts.solve, inlet)?;
    Ok(NetworkGeometry {
        pore_pos_m: net.pore_pos,
        pore_volume_m3: net.pore_volume,
        throats: net.throats,
        throat_radius_m: net.throat_radius,
        flow,
    })
}

/// Thesis ellipsoid and tensor fits of 58 directional values.
pub fn fit_directions(
    directions: &[DirectionResult],
    reference: Option<&K0Reference>,
    viscosity: f64,
) -> Result<(SphereFit, Option<f64>, String, EllipsoidFit, TensorFit), PnmError> {
    let k: Vec<f64> = directions.iter().map(|d| d.k_m2).collect();
    let sphere = sphere_fit(&k)?;
    let dirs: Vec<[f64; 3]> = directions.iter().map(|d| d.region.direction).collect();
    let (rho, k0, kind): (Vec<f64>, Option<f64>, String) = match reference {
        None => (
            k.iter().map(|v| (v / sphere.k_iso).sqrt()).collect(),
            Some(sphere.k_iso),
            "self".into(),
        ),
        Some(K0Reference::Isotropic(k0)) => {
            if !(k0.is_finite() && *k0 > 0.0) {
                return Err(PnmError::InvalidOption {
                    field: "reference K0",
                    value: *k0,
                    allowed: "finite and > 0",
                });
            }
            (
                k.iter().map(|v| (v / k0).sqrt()).collect(),
                Some(*k0),
                "isotropic".into(),
            )
        }
        Some(K0Reference::Directional(k0)) => {
            if k0.len() != k.len() {
                return Err(PnmError::ReferenceLength {
                    got: k0.len(),
                    expected: k.len(),
                });
            }
            if let Some(bad) = k0.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(PnmError::InvalidOption {
                    field: "reference K0",
                    value: *bad,
                    allowed: "finite and > 0",
                });
            }
            (
                k.iter().zip(k0).map(|(v, r)| (v / r).sqrt()).collect(),
                None,
                "directional".into(),
            )
        }
    };
    let ellipsoid = ellipsoid_fit(&dirs, &rho, k0)?;
    // Each opposite pair carries the same information; fit the solved half.
    let solved: Vec<&DirectionResult> = directions.iter().filter(|d| d.solved).collect();
    let grad: Vec<[f64; 3]> = solved.iter().map(|d| d.mean_neg_grad_pa_per_m).collect();
    let flux: Vec<[f64; 3]> = solved.iter().map(|d| d.mean_flux_m_per_s).collect();
    let tensor = tensor_fit(&grad, &flux, viscosity)?;
    Ok((sphere, k0, kind, ellipsoid, tensor))
}

fn run(
    pack: &Pack,
    reference: Option<&K0Reference>,
    opts: &PermOptions,
) -> Result<PermeabilityReport, PnmError> {
    let t_all = Instant::now();
    let (net, stats, cv, mut timings) = build_network(pack, opts)?;
    let t_solve = Instant::now();
    let dir = directional_permeability(&net, &cv, &opts.solve)?;
    timings.solves_s = t_solve.elapsed().as_secs_f64();
    timings.symbolic_s = dir.symbolic_s;
    timings.solver_iterations = dir.iterations;
    let t_fit = Instant::now();
    let (sphere, k0, kind, ellipsoid, tensor) =
        fit_directions(&dir.directions, reference, opts.solve.viscosity_pa_s)?;
    timings.fits_s = t_fit.elapsed().as_secs_f64();
    timings.total_s = t_all.elapsed().as_secs_f64();
    Ok(PermeabilityReport {
        spheres: pack.len(),
        r_max_m: pack.r_max(),
        control_volume: cv,
        viscosity_pa_s: opts.solve.viscosity_pa_s,
        network: stats,
        pores_in_cv: dir.pores_in_cv,
        open_throats: dir.open_throats,
        shell_pores: dir.shell_pores,
        isolated_pores: dir.isolated_pores,
        max_imbalance: dir.max_imbalance,
        directions: dir.directions,
        sphere,
        reference_k0_m2: k0,
        reference_kind: kind,
        ellipsoid,
        tensor,
        tensor_k_over_k0: None,
        timings,
    })
}

/// Whether spheres lie inside the grains of a pack: every sample point of the sphere (its
/// surface and half radius along 58 directions and its centre) has a grain centre within
/// `2 r_max`, and the sphere lies in the pack's bounding box. A cylinder's empty box corners
/// and holes in an imported pack are caught by the first test.
pub struct Coverage {
    lo: [f64; 3],
    hi: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    occupied: Vec<bool>,
}

impl Coverage {
    pub fn new(pack: &Pack) -> Coverage {
        let (lo, hi) = pack.bounds();
        let cell = (2.0 * pack.r_max()).max(f64::MIN_POSITIVE);
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).ceil() as usize).clamp(1, 1024));
        let mut occupied = vec![false; dims[0] * dims[1] * dims[2]];
        for c in &pack.centres {
            let i = [0, 1, 2].map(|k| (((c[k] - lo[k]) / cell) as usize).min(dims[k] - 1));
            occupied[(i[0] * dims[1] + i[1]) * dims[2] + i[2]] = true;
        }
        Coverage {
            lo,
            hi,
            cell,
            dims,
            occupied,
        }
    }

    fn near_grain(&self, p: [f64; 3]) -> bool {
        let i = [0, 1, 2].map(|k| ((p[k] - self.lo[k]) / self.cell).floor() as i64);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let j = [i[0] + dx, i[1] + dy, i[2] + dz];
                    if (0..3).all(|k| j[k] >= 0 && (j[k] as usize) < self.dims[k])
                        && self.occupied[(j[0] as usize * self.dims[1] + j[1] as usize)
                            * self.dims[2]
                            + j[2] as usize]
                    {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Does the sphere of radius `r` about `c` lie inside the pack?
    pub fn contains(&self, c: [f64; 3], r: f64) -> bool {
        if !(0..3).all(|k| c[k] - r >= self.lo[k] && c[k] + r <= self.hi[k]) {
            return false;
        }
        if !self.near_grain(c) {
            return false;
        }
        all_regions().iter().all(|reg| {
            [r, 0.5 * r].iter().all(|&s| {
                self.near_grain([
                    c[0] + s * reg.direction[0],
                    c[1] + s * reg.direction[1],
                    c[2] + s * reg.direction[2],
                ])
            })
        })
    }
}

/// One state's directional results on its control spheres: what a later state is compared
/// with (the consolidated specimen of `sandpack run`, the `--reference` pack of `perm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceState {
    /// The main control sphere and its 58 directional values.
    pub main: ControlVolume,
    pub directions: Vec<DirectionResult>,
    /// The uncertainty's control spheres and their directional values (empty without).
    pub spheres: Vec<ControlVolume>,
    pub sphere_directions: Vec<Vec<DirectionResult>>,
    pub sphere_set: Option<SphereSet>,
    /// Sphere fit of the main sphere, m².
    pub k_iso_m2: f64,
    /// The reference pack itself, kept so that the offset control spheres can be chosen
    /// again (and the reference solved on them) when a later state has shrunk so that the
    /// reference's spheres no longer lie inside it.
    pub pack: Option<Pack>,
}

/// A full analysis: the main report, its uncertainty and this state as a reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    pub report: PermeabilityReport,
    pub uncertainty: Option<Uncertainty>,
    pub state: ReferenceState,
    /// When the reference's offset control spheres did not fit this state, the reference
    /// solved on the new sphere set (which fits both): keep it as the reference of later
    /// states so that they need not solve it again.
    pub refreshed_reference: Option<ReferenceState>,
}

/// The offset control spheres re-chosen to fit the current state leave this many shells of
/// room on it, so that a state deformed a little further can still use them.
const REFRESH_MARGIN_SHELLS: f64 = 0.5;

/// The main control sphere (as [`analyze`]) plus, with `unc`, the sphere set and the
/// bootstrap of [`uncertainty`](crate::uncertainty). With a reference state both states use
/// the same control spheres and regions, and `k0` chooses the ellipsoid's K0: the main
/// sphere is the reference's; the offset spheres are the reference's when they lie inside
/// this pack, otherwise a set chosen to lie inside both packs, on which the reference is
/// solved again (it keeps its pack for that; see [`Analysis::refreshed_reference`]).
/// The tessellation is built once per pack.
pub fn analyze_set(
    pack: &Pack,
    opts: &PermOptions,
    unc: Option<&UncertaintyOptions>,
    reference: Option<(&ReferenceState, K0Choice)>,
) -> Result<Analysis, PnmError> {
    analyze_inner(pack, opts, unc, reference, &[])
}

/// The reference state of a comparison whose other states are known in advance
/// (`sandpack perm --reference`): as [`analyze_set`] without a reference, with the offset
/// control spheres chosen to lie inside `reference` and every pack of `others` too, so that
/// the later analyses of `others` reuse them.
pub fn analyze_reference(
    reference: &Pack,
    others: &[&Pack],
    opts: &PermOptions,
    unc: Option<&UncertaintyOptions>,
) -> Result<Analysis, PnmError> {
    for p in others {
        check_pack(p)?;
    }
    let cov: Vec<Coverage> = others.iter().map(|p| Coverage::new(p)).collect();
    analyze_inner(reference, opts, unc, None, &cov)
}

/// The options the uncertainty's offset spheres are solved with: the shared-factor solver
/// at the looser [`UncertaintyOptions::offset_tolerance`] (their values only feed the
/// intervals); an exact solver stays exact.
fn offset_options(opts: &PermOptions, unc: &UncertaintyOptions) -> PermOptions {
    let mut o = *opts;
    if let SolverKind::SharedPcg { tol, max_iter } = o.solve.solver {
        o.solve.solver = SolverKind::SharedPcg {
            tol: tol.max(unc.offset_tolerance),
            max_iter,
        };
    }
    o
}

/// The 58 directional values of `pack` on each control sphere of `spheres` (`known` gives
/// the values of a sphere already solved), spheres in parallel.
fn solve_spheres(
    pack: &Pack,
    tess: &sandpack_delaunay::Tetrahedralization,
    opts: &PermOptions,
    spheres: &[ControlVolume],
    known: Option<(&ControlVolume, &[DirectionResult])>,
) -> Result<Vec<Vec<DirectionResult>>, PnmError> {
    use rayon::prelude::*;
    spheres
        .par_iter()
        .map(|cv| match known {
            Some((k, d)) if k == cv => Ok(d.to_vec()),
            _ => {
                let (net, _) =
                    network_from_tessellation(pack, &tess.tets, &tess.neighbors, cv, opts);
                Ok(directional_permeability(&net, cv, &opts.solve)?.directions)
            }
        })
        .collect()
}

/// The uncertainty's control spheres of a state and the set they form: the reference's when
/// they lie inside this pack (and every pack of `also_inside`), otherwise a new set about the
/// main sphere; when a reference's set had to be replaced, the reference solved on the new
/// one goes to `refreshed`.
fn choose_set(
    main: &ControlVolume,
    u: &UncertaintyOptions,
    reference: Option<&ReferenceState>,
    coverage: &Coverage,
    also_inside: &[Coverage],
    opts: &PermOptions,
    refreshed: &mut Option<ReferenceState>,
) -> Result<(Vec<ControlVolume>, SphereSet), PnmError> {
    let set_kind = reference.and_then(|r| r.sphere_set).unwrap_or(u.spheres);
    let fits_all = |c: [f64; 3], rad: f64, margin: f64| {
        coverage.contains(c, rad + margin) && also_inside.iter().all(|a| a.contains(c, rad))
    };
    let new_set = |extra: Option<&Coverage>| {
        let both = |c: [f64; 3], rad: f64, margin: f64| {
            fits_all(c, rad, margin) && extra.is_none_or(|e| e.contains(c, rad))
        };
        // Room left on a deformed state only: the reference (or a state without one) keeps
        // the largest set that fits.
        let margin = if extra.is_some() {
            REFRESH_MARGIN_SHELLS * main.shell
        } else {
            0.0
        };
        uncertainty::sphere_set(main, set_kind, |c, rad| both(c, rad, margin))
            .or_else(|_| uncertainty::sphere_set(main, set_kind, |c, rad| both(c, rad, 0.0)))
    };
    let set = match reference {
        Some(r) if !r.spheres.is_empty() => {
            if r.spheres
                .iter()
                .all(|cv| fits_all(cv.centre, cv.radius, 0.0))
            {
                r.spheres.clone()
            } else {
                let Some(rp) = r.pack.as_ref() else {
                    let cv = r
                        .spheres
                        .iter()
                        .find(|cv| !fits_all(cv.centre, cv.radius, 0.0))
                        .unwrap_or(&r.main);
                    return Err(PnmError::ReferenceSphereOutside {
                        radius_m: cv.radius,
                        centre_m: cv.centre,
                    });
                };
                let rcov = Coverage::new(rp);
                let set = new_set(Some(&rcov))?;
                let rtess = tessellate(rp, opts.tessellation)?;
                let rdirs = solve_spheres(
                    rp,
                    &rtess,
                    &offset_options(opts, u),
                    &set,
                    Some((&r.main, &r.directions)),
                )?;
                *refreshed = Some(ReferenceState {
                    spheres: set.clone(),
                    sphere_directions: rdirs,
                    ..r.clone()
                });
                set
            }
        }
        _ => new_set(None)?,
    };
    Ok((set, set_kind))
}

fn analyze_inner(
    pack: &Pack,
    opts: &PermOptions,
    unc: Option<&UncertaintyOptions>,
    reference: Option<(&ReferenceState, K0Choice)>,
    also_inside: &[Coverage],
) -> Result<Analysis, PnmError> {
    let t_all = Instant::now();
    check_pack(pack)?;
    if let Some(u) = unc
        && !(u.offset_tolerance > 0.0 && u.offset_tolerance <= 1e-2)
    {
        return Err(PnmError::InvalidOption {
            field: "offset_tolerance",
            value: u.offset_tolerance,
            allowed: "0 < offset_tolerance ≤ 0.01",
        });
    }
    let coverage = Coverage::new(pack);
    let main = match reference {
        Some((r, _)) => {
            r.main.check()?;
            if !coverage.contains(r.main.centre, r.main.radius) {
                return Err(PnmError::ReferenceSphereOutside {
                    radius_m: r.main.radius,
                    centre_m: r.main.centre,
                });
            }
            r.main
        }
        None => control_volume(pack, opts)?,
    };
    // A reference that cannot be solved again on spheres inside this pack fails before any
    // work is done.
    if let (Some(_), Some((r, _))) = (unc, reference)
        && r.pack.is_none()
        && let Some(cv) = r
            .spheres
            .iter()
            .find(|cv| !coverage.contains(cv.centre, cv.radius))
    {
        return Err(PnmError::ReferenceSphereOutside {
            radius_m: cv.radius,
            centre_m: cv.centre,
        });
    }
    let t0 = Instant::now();
    let tess = tessellate(pack, opts.tessellation)?;
    let tessellation_s = t0.elapsed().as_secs_f64();
    // The uncertainty's spheres (the reference's, or a new set about the main sphere) are
    // chosen before anything is solved, so that the main sphere and the offset spheres can
    // be solved side by side.
    let mut refreshed = None;
    let set = match unc {
        Some(u) => Some(choose_set(
            &main,
            u,
            reference.map(|(r, _)| r),
            &coverage,
            also_inside,
            opts,
            &mut refreshed,
        )?),
        None => None,
    };
    let offsets: Vec<ControlVolume> = set
        .iter()
        .flat_map(|(cvs, _)| cvs.iter().filter(|cv| **cv != main).copied())
        .collect();
    let main_solve = || -> Result<_, PnmError> {
        let t_solve = Instant::now();
        let (net, stats) =
            network_from_tessellation(pack, &tess.tets, &tess.neighbors, &main, opts);
        let network_s = t_solve.elapsed().as_secs_f64();
        let dir = directional_permeability(&net, &main, &opts.solve)?;
        let solves_s = t_solve.elapsed().as_secs_f64() - network_s;
        Ok((stats, dir, network_s, solves_s))
    };
    // Each solve is sequential inside, so the results do not depend on how the two are
    // shared between threads.
    let (main_res, offset_res) = match unc {
        Some(u) if !offsets.is_empty() => {
            let o = offset_options(opts, u);
            rayon::join(main_solve, || {
                solve_spheres(pack, &tess, &o, &offsets, None)
            })
        }
        _ => (main_solve(), Ok(Vec::new())),
    };
    let (stats, dir, network_s, solves_s) = main_res?;
    let mut offset_dirs = offset_res?.into_iter();
    let t_fit = Instant::now();
    let ref_k0 = reference.map(|(r, k0)| match k0 {
        K0Choice::PerDirection => {
            K0Reference::Directional(r.directions.iter().map(|d| d.k_m2).collect())
        }
        K0Choice::SphereFit => K0Reference::Isotropic(r.k_iso_m2),
    });
    let (sphere, k0, kind, ellipsoid, tensor) =
        fit_directions(&dir.directions, ref_k0.as_ref(), opts.solve.viscosity_pa_s)?;
    let kind = match reference {
        Some((_, K0Choice::PerDirection)) => "per-direction".to_string(),
        Some((_, K0Choice::SphereFit)) => "sphere-fit".to_string(),
        None => kind,
    };
    let tensor_k_over_k0 = match reference {
        Some((r, K0Choice::PerDirection)) => {
            let solved: Vec<&DirectionResult> = r.directions.iter().filter(|d| d.solved).collect();
            let g: Vec<[f64; 3]> = solved.iter().map(|d| d.mean_neg_grad_pa_per_m).collect();
            let q: Vec<[f64; 3]> = solved.iter().map(|d| d.mean_flux_m_per_s).collect();
            let kr = tensor_fit(&g, &q, opts.solve.viscosity_pa_s)?.k_m2;
            Some([0, 1, 2].map(|c| {
                let a = tensor.principal_axes[c];
                let along: f64 = (0..3)
                    .map(|i| (0..3).map(|j| a[i] * kr[i][j] * a[j]).sum::<f64>())
                    .sum();
                tensor.principal_m2[c] / along
            }))
        }
        Some((r, K0Choice::SphereFit)) => Some(tensor.principal_m2.map(|v| v / r.k_iso_m2)),
        None => None,
    };
    let fits_s = t_fit.elapsed().as_secs_f64();
    let mut spheres: Vec<ControlVolume> = Vec::new();
    let mut sphere_dirs: Vec<Vec<DirectionResult>> = Vec::new();
    let mut uncertainty_out = None;
    let mut set_used = None;
    if let (Some(u), Some((set, set_kind))) = (unc, set) {
        sphere_dirs = set
            .iter()
            .map(|cv| {
                if *cv == main {
                    dir.directions.clone()
                } else {
                    offset_dirs.next().expect("one solve per offset sphere")
                }
            })
            .collect();
        spheres = set;
        let ref_dirs = refreshed.as_ref().or(reference.map(|(r, _)| r));
        let data: Vec<uncertainty::SphereData> = spheres
            .iter()
            .zip(&sphere_dirs)
            .enumerate()
            .map(|(i, (cv, d))| uncertainty::SphereData {
                control_volume: *cv,
                directions: d,
                reference: ref_dirs.and_then(|r| r.sphere_directions.get(i).map(Vec::as_slice)),
            })
            .collect();
        let k0c = reference.map_or(K0Choice::PerDirection, |(_, k)| k);
        set_used = Some(set_kind);
        uncertainty_out = Some(uncertainty::uncertainty(
            &data,
            k0c,
            u,
            opts.solve.viscosity_pa_s,
            set_kind,
        )?);
    }
    let timings = PermTimings {
        tessellation_s,
        network_s,
        solves_s,
        symbolic_s: dir.symbolic_s,
        fits_s,
        total_s: t_all.elapsed().as_secs_f64(),
        solver_iterations: dir.iterations,
    };
    let state = ReferenceState {
        main,
        directions: dir.directions.clone(),
        spheres,
        sphere_directions: sphere_dirs,
        sphere_set: set_used,
        k_iso_m2: sphere.k_iso,
        pack: Some(pack.clone()),
    };
    let report = PermeabilityReport {
        spheres: pack.len(),
        r_max_m: pack.r_max(),
        control_volume: main,
        viscosity_pa_s: opts.solve.viscosity_pa_s,
        network: stats,
        pores_in_cv: dir.pores_in_cv,
        open_throats: dir.open_throats,
        shell_pores: dir.shell_pores,
        isolated_pores: dir.isolated_pores,
        max_imbalance: dir.max_imbalance,
        directions: dir.directions,
        sphere,
        reference_k0_m2: k0,
        reference_kind: kind,
        ellipsoid,
        tensor,
        tensor_k_over_k0,
        timings,
    };
    Ok(Analysis {
        report,
        uncertainty: uncertainty_out,
        state,
        refreshed_reference: refreshed,
    })
}
