//! How far the principal permeabilities and axes would move with another control sphere or
//! another set of regions (`docs/permeability-uncertainty.md`; docs/physics.md §10.7).
//!
//! One pore-network analysis samples one control sphere and 29 pairs of opposite regions. Two
//! sources of scatter follow: where the sphere sits in the specimen (the pore structure it
//! happens to contain) and which regions carry the boundary conditions. Both are sampled:
//!
//! - **Several control spheres**: the main sphere plus 6 offset spheres along ±x, ±y, ±z
//!   ([`SphereSet::Centre6`], default) or 8 along the cube diagonals ([`SphereSet::Centre8`]),
//!   the offset spheres of one radius, every one checked to lie inside the grains of the
//!   specimen, and solved to a looser residual ([`UncertaintyOptions::offset_tolerance`]).
//! - **A bootstrap over the 29 region pairs** of each sphere (Efron 1979): `B` resamples with
//!   replacement, drawn from a fixed-seed generator so the intervals are reproducible bit for
//!   bit. The tensor is refitted to the resampled flux and gradient vectors; the ellipsoid to
//!   the resampled pairs of directional values (both members of a pair, as the thesis fits 58
//!   points). With a reference state the reference is resampled with the same indices (a
//!   paired bootstrap), so per-direction ratios keep their pairing.
//!
//! The pooled replicates of all spheres describe the estimate of **one** control sphere placed
//! anywhere in the specimen. From them: the mean and the 2.5–97.5 % percentiles of each
//! principal value (eigenvalues sorted in each replicate), the mean axis (the principal
//! eigenvector of the orientation tensor `Σ a aᵀ`, axes being signless) and the 95 % cone
//! angle about it, and a test of isotropy: Hotelling's `T² = d̄ᵀ C⁺ d̄` of the mean normalised
//! deviator `d = dev K / (tr K / 3)` (5 independent components) against its replicate
//! covariance `C`, compared with χ²₅ at 95 % (11.07).

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::solve::DirectionResult;
use crate::{ControlVolume, PnmError, ellipsoid_fit, tensor_fit};

/// Which K0 normalises the thesis's ellipsoid of √(K/K0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum K0Choice {
    /// K(n)/K0(n) region by region, K0(n) from the reference state on the same control
    /// sphere and the same regions: the pack's own directional pattern divided out.
    #[default]
    PerDirection,
    /// The thesis's one scalar: the reference state's sphere fit K_iso.
    SphereFit,
}

impl K0Choice {
    pub fn name(self) -> &'static str {
        match self {
            K0Choice::PerDirection => "per-direction",
            K0Choice::SphereFit => "sphere-fit",
        }
    }
}

/// The control spheres sampled for the uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SphereSet {
    /// Only the central sphere (bootstrap over regions only).
    Centre,
    /// The centre and 6 offsets along ±x, ±y, ±z.
    #[default]
    Centre6,
    /// The centre and 8 offsets along the cube diagonals.
    Centre8,
}

impl SphereSet {
    pub fn name(self) -> &'static str {
        match self {
            SphereSet::Centre => "centre",
            SphereSet::Centre6 => "centre+6",
            SphereSet::Centre8 => "centre+8",
        }
    }
    fn offsets(self) -> Vec<[f64; 3]> {
        let mut v = vec![[0.0; 3]];
        match self {
            SphereSet::Centre => {}
            SphereSet::Centre6 => {
                for k in 0..3 {
                    for s in [1.0, -1.0] {
                        let mut o = [0.0; 3];
                        o[k] = s;
                        v.push(o);
                    }
                }
            }
            SphereSet::Centre8 => {
                let c = 1.0 / 3f64.sqrt();
                for i in 0..8 {
                    let b = |k: usize| if (i >> k) & 1 == 1 { c } else { -c };
                    v.push([b(0), b(1), b(2)]);
                }
            }
        }
        v
    }
}

/// Options of the uncertainty analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UncertaintyOptions {
    pub spheres: SphereSet,
    /// Bootstrap resamples per sphere (0 = spheres only).
    pub bootstrap: usize,
    pub seed: u64,
    /// Relative residual to which the offset spheres' systems are solved with the
    /// shared-factor solver (the main sphere keeps the solver's own). Their values only feed
    /// the intervals, which are quoted to three digits: at 10⁻⁶ a sphere's principal values
    /// move by at most 1.5·10⁻³ of themselves, a thirtieth of an interval's half-width, in
    /// 0.6 of the iterations; at 10⁻⁴ by up to 2 % on a near-regular lattice, so not less
    /// (docs/permeability-uncertainty.md §4).
    #[serde(default = "default_offset_tolerance")]
    pub offset_tolerance: f64,
}

/// The offset spheres' residual tolerance by default.
pub const DEFAULT_OFFSET_TOLERANCE: f64 = 1e-6;

fn default_offset_tolerance() -> f64 {
    DEFAULT_OFFSET_TOLERANCE
}

impl Default for UncertaintyOptions {
    fn default() -> Self {
        UncertaintyOptions {
            spheres: SphereSet::Centre6,
            bootstrap: 200,
            seed: 1,
            offset_tolerance: DEFAULT_OFFSET_TOLERANCE,
        }
    }
}

/// The control spheres of a set: the main sphere itself, then the offset spheres, all of one
/// radius `ρ` (the main radius `R` shrunk by factors 0.9 until every offset sphere fits at
/// an offset of ρ/2), at the largest offset `δ ≤ ρ` that fits. `room(c, r)` says whether
/// the sphere of radius `r` about `c` lies inside the specimen.
pub fn sphere_set(
    main: &ControlVolume,
    set: SphereSet,
    room: impl Fn([f64; 3], f64) -> bool,
) -> Result<Vec<ControlVolume>, PnmError> {
    if set == SphereSet::Centre {
        return Ok(vec![*main]);
    }
    // Largest offset at which the offset spheres of radius ρ still fit, by bisection.
    let fits = |rho: f64, delta: f64| {
        set.offsets().iter().all(|o| {
            let c = [
                main.centre[0] + delta * o[0],
                main.centre[1] + delta * o[1],
                main.centre[2] + delta * o[2],
            ];
            room(c, rho)
        })
    };
    let mut rho = main.radius;
    for _ in 0..40 {
        if fits(rho, 0.5 * rho) {
            break;
        }
        rho *= 0.9;
    }
    if !fits(rho, 0.5 * rho) || rho < 2.0 * main.shell {
        return Err(PnmError::SphereSetDoesNotFit {
            set: set.name(),
            radius_m: main.radius,
        });
    }
    let (mut lo, mut hi) = (0.5 * rho, rho);
    if fits(rho, hi) {
        lo = hi;
    } else {
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if fits(rho, mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    let delta = lo;
    // The main sphere is the set's centre: it is solved anyway, and a separate smaller
    // sphere at the same centre would repeat most of its pores.
    Ok(std::iter::once(*main)
        .chain(set.offsets().iter().skip(1).map(|o| ControlVolume {
            centre: [
                main.centre[0] + delta * o[0],
                main.centre[1] + delta * o[1],
                main.centre[2] + delta * o[2],
            ],
            radius: rho,
            shell: main.shell,
        }))
        .collect())
}

/// Mean, interval and axis cones of one estimator's principal values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrincipalStats {
    /// Mean of each principal value over the replicates, largest first (m² for the tensor,
    /// K/K0 for ratios).
    pub mean: [f64; 3],
    /// 2.5 % and 97.5 % percentiles of each principal value.
    pub ci95: [[f64; 2]; 3],
    /// Mean principal axes (unit vectors, sign arbitrary).
    pub axes: [[f64; 3]; 3],
    /// Angle about each mean axis containing 95 % of the replicate axes, degrees.
    pub cone95_deg: [f64; 3],
    /// Largest / smallest principal value: mean and 95 % interval.
    pub anisotropy_mean: f64,
    pub anisotropy_ci95: [f64; 2],
    /// Hotelling T² of the mean normalised deviator against its replicate covariance.
    pub isotropy_t2: f64,
    /// χ²₅ at 95 %.
    pub isotropy_critical_95: f64,
    /// `isotropy_t2 > isotropy_critical_95`: the anisotropy stands out of the noise of one
    /// control sphere.
    pub anisotropic: bool,
    /// Replicates used and replicates whose fit failed (left out, counted here).
    pub samples: usize,
    pub failed_samples: usize,
}

/// A symmetric tensor's principal values (largest first) and axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Principal {
    pub values: [f64; 3],
    pub axes: [[f64; 3]; 3],
}

impl Principal {
    fn from_tensor(m: [[f64; 3]; 3]) -> Principal {
        let (v, a) = sandpack_pack::sym3_eigen(m);
        Principal {
            values: [v[2], v[1], v[0]],
            axes: [a[2], a[1], a[0]],
        }
    }
    fn tensor(&self) -> [[f64; 3]; 3] {
        let mut m = [[0.0; 3]; 3];
        for (value, axis) in self.values.iter().zip(&self.axes) {
            for (row, &ai) in m.iter_mut().zip(axis) {
                for (mij, &aj) in row.iter_mut().zip(axis) {
                    *mij += value * ai * aj;
                }
            }
        }
        m
    }
}

/// One sphere's estimates without resampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SphereEstimate {
    pub control_volume: ControlVolume,
    /// Tensor principal values, m², and axes.
    pub tensor: Principal,
    /// Tensor principal values over K0 along each axis (with a reference), else `None`.
    pub tensor_ratio: Option<[f64; 3]>,
    /// Ellipsoid principal values of K/K0 and axes.
    pub ellipsoid: Principal,
}

/// The uncertainty of the tensor and of the ellipsoid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    pub sphere_set: SphereSet,
    pub bootstrap_per_sphere: usize,
    pub seed: u64,
    /// Relative residual of the offset spheres' solves.
    #[serde(default)]
    pub offset_tolerance: f64,
    /// `"per-direction"`, `"sphere-fit"` or `"self"` (no reference: the pack's own sphere fit).
    pub k0: String,
    pub spheres: Vec<SphereEstimate>,
    /// The permeability tensor, m².
    pub tensor_m2: PrincipalStats,
    /// The tensor's principal values over K0 along each axis (only with a reference).
    pub tensor_ratio: Option<PrincipalStats>,
    /// The ellipsoid's principal values of K/K0.
    pub ellipsoid_ratio: PrincipalStats,
    /// Replicate axes for the figures (not written to JSON).
    #[serde(skip)]
    pub tensor_axis_samples: Vec<[[f64; 3]; 3]>,
    #[serde(skip)]
    pub ellipsoid_axis_samples: Vec<[[f64; 3]; 3]>,
}

/// Directional results of one control sphere (and of the reference on the same sphere).
pub struct SphereData<'a> {
    pub control_volume: ControlVolume,
    pub directions: &'a [DirectionResult],
    pub reference: Option<&'a [DirectionResult]>,
}

fn reference_tensor(dirs: &[DirectionResult], pairs: &[usize], mu: f64) -> Option<[[f64; 3]; 3]> {
    let g: Vec<[f64; 3]> = pairs
        .iter()
        .map(|&i| dirs[i].mean_neg_grad_pa_per_m)
        .collect();
    let q: Vec<[f64; 3]> = pairs.iter().map(|&i| dirs[i].mean_flux_m_per_s).collect();
    tensor_fit(&g, &q, mu).ok().map(|t| t.k_m2)
}

fn along(m: &[[f64; 3]; 3], a: [f64; 3]) -> f64 {
    (0..3)
        .map(|i| (0..3).map(|j| a[i] * m[i][j] * a[j]).sum::<f64>())
        .sum()
}

/// One replicate: tensor principal, tensor ratios, ellipsoid principal.
type Replicate = (Option<Principal>, Option<[f64; 3]>, Option<Principal>);

fn replicate(s: &SphereData, solved: &[usize], pick: &[usize], k0: K0Choice, mu: f64) -> Replicate {
    let d = s.directions;
    let idx: Vec<usize> = pick.iter().map(|&p| solved[p]).collect();
    let g: Vec<[f64; 3]> = idx.iter().map(|&i| d[i].mean_neg_grad_pa_per_m).collect();
    let q: Vec<[f64; 3]> = idx.iter().map(|&i| d[i].mean_flux_m_per_s).collect();
    let tensor = tensor_fit(&g, &q, mu)
        .ok()
        .map(|t| Principal::from_tensor(t.k_m2));
    // Both members of each picked pair, as the thesis fits all 58 points.
    let mut dirs = Vec::with_capacity(2 * idx.len());
    let mut k = Vec::with_capacity(2 * idx.len());
    let mut kr = Vec::with_capacity(2 * idx.len());
    for &i in &idx {
        for j in [i, d[i].outlet_region] {
            dirs.push(d[j].region.direction);
            k.push(d[j].k_m2);
            if let Some(r) = s.reference {
                kr.push(r[j].k_m2);
            }
        }
    }
    let rho: Option<Vec<f64>> = match (s.reference, k0) {
        (None, _) => {
            let ks = crate::sphere_fit(&k).ok().map(|f| f.k_iso);
            ks.map(|k0| k.iter().map(|v| (v / k0).sqrt()).collect())
        }
        (Some(_), K0Choice::PerDirection) => {
            Some(k.iter().zip(&kr).map(|(v, r)| (v / r).sqrt()).collect())
        }
        (Some(_), K0Choice::SphereFit) => {
            let ks = crate::sphere_fit(&kr).ok().map(|f| f.k_iso);
            ks.map(|k0| k.iter().map(|v| (v / k0).sqrt()).collect())
        }
    };
    let ellipsoid = rho.and_then(|rho| {
        if rho.iter().all(|v| v.is_finite() && *v > 0.0) {
            ellipsoid_fit(&dirs, &rho, None).ok().map(|e| Principal {
                values: e.k_ratio,
                axes: e.axes,
            })
        } else {
            None
        }
    });
    let ratio = match (s.reference, &tensor) {
        (Some(r), Some(t)) => match k0 {
            K0Choice::PerDirection => reference_tensor(r, &idx, mu)
                .map(|kr| [0, 1, 2].map(|c| t.values[c] / along(&kr, t.axes[c]))),
            K0Choice::SphereFit => {
                let kv: Vec<f64> = idx
                    .iter()
                    .flat_map(|&i| [r[i].k_m2, r[r[i].outlet_region].k_m2])
                    .collect();
                crate::sphere_fit(&kv)
                    .ok()
                    .map(|f| t.values.map(|v| v / f.k_iso))
            }
        },
        _ => None,
    };
    (
        tensor,
        ratio.filter(|r| r.iter().all(|v| v.is_finite())),
        ellipsoid,
    )
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = p * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] * (1.0 - f) + sorted[j] * f
}

fn stats(samples: &[Principal], failed: usize) -> PrincipalStats {
    let n = samples.len();
    let mut mean = [0.0; 3];
    let mut ci95 = [[f64::NAN; 2]; 3];
    let mut axes = [[f64::NAN; 3]; 3];
    let mut cone = [f64::NAN; 3];
    for k in 0..3 {
        let mut v: Vec<f64> = samples.iter().map(|s| s.values[k]).collect();
        v.sort_by(f64::total_cmp);
        mean[k] = v.iter().sum::<f64>() / n.max(1) as f64;
        ci95[k] = [percentile(&v, 0.025), percentile(&v, 0.975)];
        let mut t = [[0.0; 3]; 3];
        for s in samples {
            let a = s.axes[k];
            for (row, &ai) in t.iter_mut().zip(&a) {
                for (tij, &aj) in row.iter_mut().zip(&a) {
                    *tij += ai * aj;
                }
            }
        }
        let (_, vecs) = sandpack_pack::sym3_eigen(t);
        axes[k] = vecs[2];
        let mut ang: Vec<f64> = samples
            .iter()
            .map(|s| {
                let c: f64 = (0..3).map(|i| s.axes[k][i] * axes[k][i]).sum();
                c.abs().min(1.0).acos().to_degrees()
            })
            .collect();
        ang.sort_by(f64::total_cmp);
        cone[k] = percentile(&ang, 0.95);
    }
    let mut an: Vec<f64> = samples.iter().map(|s| s.values[0] / s.values[2]).collect();
    an.sort_by(f64::total_cmp);
    // Normalised deviators, 5 independent components.
    let dev = |s: &Principal| -> [f64; 5] {
        let m = s.tensor();
        let tr = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
        [
            (m[0][0] - m[1][1]) / tr,
            (2.0 * m[2][2] - m[0][0] - m[1][1]) / (3f64.sqrt() * tr),
            2f64.sqrt() * m[0][1] / tr,
            2f64.sqrt() * m[0][2] / tr,
            2f64.sqrt() * m[1][2] / tr,
        ]
    };
    let ds: Vec<[f64; 5]> = samples.iter().map(dev).collect();
    let mut dm = [0.0; 5];
    for d in &ds {
        for k in 0..5 {
            dm[k] += d[k] / n.max(1) as f64;
        }
    }
    let mut c = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    for d in &ds {
        let v = nalgebra::SVector::<f64, 5>::from_fn(|k, _| d[k] - dm[k]);
        c += v * v.transpose();
    }
    c /= (n.max(2) - 1) as f64;
    let dmv = nalgebra::SVector::<f64, 5>::from_fn(|k, _| dm[k]);
    let t2 = c
        .pseudo_inverse(1e-12 * c.norm().max(f64::MIN_POSITIVE))
        .map(|ci| (dmv.transpose() * ci * dmv)[(0, 0)])
        .unwrap_or(f64::NAN);
    let critical = 11.0705;
    PrincipalStats {
        mean,
        ci95,
        axes,
        cone95_deg: cone,
        anisotropy_mean: an.iter().sum::<f64>() / n.max(1) as f64,
        anisotropy_ci95: [percentile(&an, 0.025), percentile(&an, 0.975)],
        isotropy_t2: t2,
        isotropy_critical_95: critical,
        anisotropic: t2 > critical,
        samples: n,
        failed_samples: failed,
    }
}

/// Pool the spheres' estimates and their bootstrap replicates.
pub fn uncertainty(
    spheres: &[SphereData],
    k0: K0Choice,
    opts: &UncertaintyOptions,
    viscosity: f64,
    set: SphereSet,
) -> Result<Uncertainty, PnmError> {
    if spheres.is_empty() {
        return Err(PnmError::Fit {
            what: "uncertainty",
            reason: "no control sphere".into(),
        });
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(opts.seed);
    let (mut ts, mut rs, mut es) = (Vec::new(), Vec::new(), Vec::new());
    let (mut tf, mut rf, mut ef) = (0usize, 0usize, 0usize);
    let mut per = Vec::with_capacity(spheres.len());
    for s in spheres {
        if let Some(r) = s.reference
            && r.len() != s.directions.len()
        {
            return Err(PnmError::ReferenceLength {
                got: r.len(),
                expected: s.directions.len(),
            });
        }
        let solved: Vec<usize> = s
            .directions
            .iter()
            .enumerate()
            .filter(|(_, d)| d.solved)
            .map(|(i, _)| i)
            .collect();
        let m = solved.len();
        let all: Vec<usize> = (0..m).collect();
        let (t, r, e) = replicate(s, &solved, &all, k0, viscosity);
        let (Some(t0), Some(e0)) = (t, e) else {
            return Err(PnmError::Fit {
                what: "uncertainty",
                reason: format!(
                    "the fits of the control sphere at {:?} failed",
                    s.control_volume.centre
                ),
            });
        };
        per.push(SphereEstimate {
            control_volume: s.control_volume,
            tensor: t0,
            tensor_ratio: r,
            ellipsoid: e0,
        });
        let mut push = |(t, r, e): Replicate, with_ref: bool| {
            match t {
                Some(t) => ts.push(t),
                None => tf += 1,
            }
            if with_ref {
                match r {
                    Some(r) => rs.push(r),
                    None => rf += 1,
                }
            }
            match e {
                Some(e) => es.push(e),
                None => ef += 1,
            }
        };
        let with_ref = s.reference.is_some();
        if opts.bootstrap == 0 {
            push((t, r, e), with_ref);
        }
        let mut pick = vec![0usize; m];
        for _ in 0..opts.bootstrap {
            for p in pick.iter_mut() {
                *p = rng.random_range(0..m);
            }
            push(replicate(s, &solved, &pick, k0, viscosity), with_ref);
        }
    }
    let with_ref = spheres.iter().all(|s| s.reference.is_some());
    // Tensor ratios pair with the tensor replicates' axes.
    let tensor_ratio = if with_ref && !rs.is_empty() && rs.len() == ts.len() {
        let pr: Vec<Principal> = rs
            .iter()
            .zip(&ts)
            .map(|(r, t)| Principal {
                values: *r,
                axes: t.axes,
            })
            .collect();
        Some(stats(&pr, rf))
    } else {
        None
    };
    Ok(Uncertainty {
        sphere_set: set,
        bootstrap_per_sphere: opts.bootstrap,
        offset_tolerance: opts.offset_tolerance,
        seed: opts.seed,
        k0: if with_ref {
            k0.name().into()
        } else {
            "self".into()
        },
        spheres: per,
        tensor_m2: stats(&ts, tf),
        tensor_ratio,
        ellipsoid_ratio: stats(&es, ef),
        tensor_axis_samples: ts.iter().map(|t| t.axes).collect(),
        ellipsoid_axis_samples: es.iter().map(|e| e.axes).collect(),
    })
}
