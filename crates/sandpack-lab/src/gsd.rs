//! Grain-size distributions: bins or a cumulative passing curve, particle counts per bin for a
//! target porosity and sample geometry, characteristic sizes (d10, d30, d50, d60, Cu, Cc, mean
//! diameter), and distributions generated for a target uniformity coefficient at a fixed d50.
//!
//! Implements docs/physics.md §14 (thesis chapter 2.3.1, Table 2.1 and Table 3.9):
//!
//! - counts `N_k = f_k V_s / (π d_k³ / 6)` with `V_s = (1 - n) V`, floored per bin as the
//!   thesis did ([`Rounding::Floor`]);
//! - `Cu = d60 / d10`, `Cc = d30² / (d10 d60)`, where `dp` is the size with a fraction `p` of
//!   the mass finer. The thesis reads `dp` from the discrete bins (a step cumulative curve,
//!   [`Percentile::Step`]): for Table 2.1 that gives Cu = 2.00, its Table 3.9 case 2.
//!   [`Percentile::LogLinear`] interpolates the cumulative curve in log-size between sieves;
//! - the mean diameter is the thesis's "total particle volume divided by the number of
//!   particles", expressed as the diameter of a sphere of that mean volume,
//!   `d̄ = (Σ f_k / Σ (f_k / d_k³))^{1/3}`. Table 3.9's "mean diameter" is something else: the
//!   radius of a sphere of volume 0.6 V_s / N (it reuses Table 2.1's mislabelled "particle
//!   volume"), 138.5 µm for case 2, whose `d̄` is 328.5 µm.
//!
//! Fractions are by mass; grains share one density, so mass fraction = volume fraction.
//! Sizes are diameters in metres.

use serde::{Deserialize, Serialize};

/// Lower limit (exclusive) of the target porosity: below it no random sphere pack exists.
pub const POROSITY_MIN: f64 = 0.2;
/// Upper limit (exclusive) of the target porosity: above it grains do not touch.
pub const POROSITY_MAX: f64 = 0.9;
/// Mass fractions must sum to 1 within this.
pub const FRACTION_SUM_TOL: f64 = 1e-6;
/// The sample's smallest extent must be at least this many largest grain diameters.
pub const MIN_EXTENT_IN_DIAMETERS: f64 = 2.0;
/// Flooring the counts may move the achieved porosity away from the target; beyond this
/// (absolute) the target is reported unreachable (the sample holds too few grains).
pub const POROSITY_REACH_TOL: f64 = 0.005;

/// US standard sieve openings (ASTM E11), m, from No. 400 (37 µm) to No. 10 (2 mm): the
/// default sieve set of [`Gsd::for_uniformity`].
pub const US_SIEVES: [f64; 24] = [
    37e-6, 44e-6, 53e-6, 63e-6, 74e-6, 88e-6, 105e-6, 125e-6, 149e-6, 177e-6, 210e-6, 250e-6,
    297e-6, 354e-6, 420e-6, 500e-6, 595e-6, 707e-6, 841e-6, 1000e-6, 1190e-6, 1410e-6, 1680e-6,
    2000e-6,
];

/// Medium Ottawa sand, the thesis's Table 2.1 (fines below 210 µm rejected): diameter (m)
/// and mass fraction of each bin (`distribution = "medium-ottawa"`).
pub const MEDIUM_OTTAWA: [(f64, f64); 4] = [
    (210e-6, 0.11),
    (297e-6, 0.24),
    (420e-6, 0.36),
    (500e-6, 0.29),
];

/// Loosest porosity of a generated specimen: random loose packing of spheres, solid fraction
/// about 0.55 in the limit of vanishing gravity (Onoda & Liniger 1990, Phys. Rev. Lett. 64,
/// 2727; docs/physics.md §14), with a small margin. A looser frictionless pack is no skeleton.
pub const RLP_POROSITY: f64 = 0.48;

/// How far below the random-close-packing estimate a porosity may be asked for (the
/// estimate's own scatter is about ±0.01).
pub const RCP_MARGIN: f64 = 0.02;

/// Porosity of random close packing of spheres with the bins' size distribution, from the
/// number-weighted polydispersity δ = σ_r/⟨r⟩ and skewness S of the radii:
/// `φ_rcp = 0.634 + 0.0658 δ + 0.0857 S δ²` (Desmond & Weeks 2014, Phys. Rev. E 90, 022204;
/// docs/physics.md §14). Returns `1 − φ_rcp`.
pub fn random_close_porosity(bins: &[(f64, f64)]) -> f64 {
    let n: Vec<(f64, f64)> = bins
        .iter()
        .map(|&(d, f)| (d / 2.0, f / (d * d * d)))
        .collect();
    let total: f64 = n.iter().map(|x| x.1).sum();
    if !(total > 0.0) {
        return 1.0 - 0.634;
    }
    let mean = n.iter().map(|&(r, w)| w * r).sum::<f64>() / total;
    let moment = |k: i32| n.iter().map(|&(r, w)| w * (r - mean).powi(k)).sum::<f64>() / total;
    let sigma = moment(2).sqrt();
    let delta = sigma / mean;
    let skew = if sigma > 0.0 {
        moment(3) / sigma.powi(3)
    } else {
        0.0
    };
    1.0 - (0.634 + 0.0658 * delta + 0.0857 * skew * delta * delta)
}

/// Invalid distributions, geometries and targets. Every variant names the field, the value
/// and what was allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GsdError {
    #[error("the distribution has no bins")]
    Empty,
    #[error("mass fractions sum to {sum}, not 1 (tolerance {FRACTION_SUM_TOL})")]
    FractionSum { sum: f64 },
    #[error("bin {index}: {field} = {value} must be finite and > 0")]
    BadSize {
        index: usize,
        field: &'static str,
        value: f64,
    },
    #[error("bin {index}: mass fraction {value} must be finite and in [0, 1]")]
    BadFraction { index: usize, value: f64 },
    #[error("bin {index}: diameter {value} is not larger than the previous bin's {previous}")]
    NotAscending {
        index: usize,
        value: f64,
        previous: f64,
    },
    #[error("curve point {index}: percent passing {value} must be in [0, 100] and not decrease")]
    BadPassing { index: usize, value: f64 },
    #[error("the passing curve must end at 100 % passing (it ends at {value} %)")]
    CurveNotComplete { value: f64 },
    #[error("every bin is finer than the fines cut-off {cutoff} m")]
    AllFines { cutoff: f64 },
    #[error("porosity {value} must be in ({POROSITY_MIN}, {POROSITY_MAX})")]
    PorosityOutOfRange { value: f64 },
    #[error(
        "porosity {target} is unreachable: the whole-grain counts give {achieved} (allowed ±{POROSITY_REACH_TOL}); enlarge the sample"
    )]
    PorosityUnreachable { target: f64, achieved: f64 },
    #[error("geometry {field} = {value} m must be finite and > 0")]
    BadGeometry { field: &'static str, value: f64 },
    #[error(
        "geometry {field} = {value} m is smaller than {MIN_EXTENT_IN_DIAMETERS} largest grain diameters ({d_max} m)"
    )]
    GeometryTooSmall {
        field: &'static str,
        value: f64,
        d_max: f64,
    },
    #[error(
        "percentile {p} lies below the curve's first point ({first}); the lowest bin has no lower sieve size"
    )]
    NoLowerEdge { p: f64, first: f64 },
    #[error("percentile {p} must be in (0, 1]")]
    BadPercentile { p: f64 },
    #[error("uniformity coefficient {value} must be in [1, {max}] for these sieves")]
    UniformityOutOfRange { value: f64, max: f64 },
    #[error("d50 = {value} m must lie inside the sieve range [{lo}, {hi}] m")]
    D50OutOfRange { value: f64, lo: f64, hi: f64 },
}

/// One size class: a representative diameter (m) and its mass fraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bin {
    pub diameter: f64,
    pub mass_fraction: f64,
}

/// How a percentile size `dp` is read from the distribution (docs/physics.md §14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum Percentile {
    /// The smallest bin diameter whose cumulative mass fraction reaches `p` (the thesis).
    #[default]
    Step,
    /// Log-linear interpolation of the cumulative curve between its points. Needs the lower
    /// sieve size of the lowest bin, so only for distributions built from a passing curve.
    LogLinear,
}

/// How exact (fractional) counts become whole particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Rounding {
    /// Truncate per bin: the thesis's Table 2.1.
    #[default]
    Floor,
    /// To the nearest whole grain per bin: at a coarse size scale the floor drops most of a
    /// coarse bin's mass (up to one grain per bin), the nearest count at most half a grain.
    Nearest,
}

impl Rounding {
    pub fn is_floor(&self) -> bool {
        *self == Rounding::Floor
    }
}

/// The sample space that the grains must fill, centred on the origin with its axis along z;
/// the one description of a specimen's shape, from the experiment file (`[specimen]
/// geometry`, whose key names the fields use) to the packing and the walls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    /// Upright cylinder, axis along z.
    Cylinder { diameter: f64, height: f64 },
    /// Box with edges along x, y, z.
    Cuboid {
        width_x: f64,
        width_y: f64,
        height: f64,
    },
}

impl Geometry {
    /// Bulk volume, m³.
    pub fn volume(&self) -> f64 {
        match *self {
            Geometry::Cylinder { height, diameter } => {
                std::f64::consts::PI * 0.25 * diameter * diameter * height
            }
            Geometry::Cuboid {
                width_x,
                width_y,
                height,
            } => width_x * width_y * height,
        }
    }

    /// Bulk volume of this shape stretched to fill the box `lo`–`hi` (a cylinder inscribed in
    /// it, its diameter the box's width), m³: the volume of a deformed specimen from its
    /// bounding box, as the snapshots' porosity is measured (docs/outputs.md §1.5).
    pub fn volume_in_box(&self, lo: [f64; 3], hi: [f64; 3]) -> f64 {
        let bulk = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
        match self {
            Geometry::Cylinder { .. } => bulk * std::f64::consts::FRAC_PI_4,
            Geometry::Cuboid { .. } => bulk,
        }
    }

    /// Extent along the axis (z), m.
    pub fn height(&self) -> f64 {
        match *self {
            Geometry::Cylinder { height, .. } | Geometry::Cuboid { height, .. } => height,
        }
    }

    /// Diameter for the membrane's 38/D scaling (a cuboid: its mean width), m.
    pub fn diameter(&self) -> f64 {
        match *self {
            Geometry::Cylinder { diameter, .. } => diameter,
            Geometry::Cuboid {
                width_x, width_y, ..
            } => 0.5 * (width_x + width_y),
        }
    }

    fn extents(&self) -> Vec<(&'static str, f64)> {
        match *self {
            Geometry::Cylinder { height, diameter } => {
                vec![("height", height), ("diameter", diameter)]
            }
            Geometry::Cuboid {
                width_x,
                width_y,
                height,
            } => vec![
                ("width_x", width_x),
                ("width_y", width_y),
                ("height", height),
            ],
        }
    }

    /// Check every extent is finite and positive and holds `MIN_EXTENT_IN_DIAMETERS` grains of
    /// diameter `d_max`.
    pub fn validate(&self, d_max: f64) -> Result<(), GsdError> {
        for (field, value) in self.extents() {
            if !(value.is_finite() && value > 0.0) {
                return Err(GsdError::BadGeometry { field, value });
            }
            if value < MIN_EXTENT_IN_DIAMETERS * d_max {
                return Err(GsdError::GeometryTooSmall {
                    field,
                    value,
                    d_max,
                });
            }
        }
        Ok(())
    }
}

/// A grain-size distribution: bins ascending in diameter, fractions summing to 1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gsd {
    bins: Vec<Bin>,
    /// Cumulative curve (size, fraction finer) from the lower sieve of the first bin, when the
    /// distribution came from a passing curve; used by [`Percentile::LogLinear`].
    curve: Option<Vec<(f64, f64)>>,
}

/// Counts for one bin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BinCount {
    pub diameter: f64,
    pub mass_fraction: f64,
    /// Volume of one grain, m³.
    pub grain_volume: f64,
    /// Solid volume the bin should hold, `f_k V_s`, m³.
    pub bin_volume: f64,
    /// `f_k V_s / grain_volume` before rounding.
    pub exact: f64,
    pub count: u64,
}

/// The particle counts of a sample (Table 2.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Counts {
    pub bins: Vec<BinCount>,
    /// Bulk volume of the sample, m³.
    pub bulk_volume: f64,
    /// Target solid volume `(1 - n) V`, m³.
    pub solid_volume: f64,
    pub target_porosity: f64,
    /// Porosity of the rounded counts at full size: `1 - Σ N_k π d_k³/6 / V`.
    pub achieved_porosity: f64,
    pub total: u64,
}

fn check_sizes(sizes: impl Iterator<Item = f64>, field: &'static str) -> Result<(), GsdError> {
    let mut previous = 0.0;
    for (index, value) in sizes.enumerate() {
        if !(value.is_finite() && value > 0.0) {
            return Err(GsdError::BadSize {
                index,
                field,
                value,
            });
        }
        if index > 0 && value <= previous {
            return Err(GsdError::NotAscending {
                index,
                value,
                previous,
            });
        }
        previous = value;
    }
    Ok(())
}

impl Gsd {
    /// Bins of (diameter m, mass fraction), diameters strictly ascending, fractions summing to
    /// 1 within [`FRACTION_SUM_TOL`]. Bins finer than `fines_cutoff` (m; 0 for none) are
    /// rejected as fines and the remaining fractions renormalised, as the thesis did.
    pub fn from_bins(bins: &[(f64, f64)], fines_cutoff: f64) -> Result<Gsd, GsdError> {
        if bins.is_empty() {
            return Err(GsdError::Empty);
        }
        check_sizes(bins.iter().map(|b| b.0), "diameter")?;
        let mut sum = 0.0;
        for (index, &(_, f)) in bins.iter().enumerate() {
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                return Err(GsdError::BadFraction { index, value: f });
            }
            sum += f;
        }
        if (sum - 1.0).abs() > FRACTION_SUM_TOL {
            return Err(GsdError::FractionSum { sum });
        }
        let kept: Vec<Bin> = bins
            .iter()
            .filter(|b| b.0 >= fines_cutoff)
            .map(|&(diameter, mass_fraction)| Bin {
                diameter,
                mass_fraction,
            })
            .collect();
        let kept_sum: f64 = kept.iter().map(|b| b.mass_fraction).sum();
        if kept.is_empty() || kept_sum <= 0.0 {
            return Err(GsdError::AllFines {
                cutoff: fines_cutoff,
            });
        }
        let bins = kept
            .into_iter()
            .map(|b| Bin {
                mass_fraction: b.mass_fraction / kept_sum,
                ..b
            })
            .collect();
        Ok(Gsd { bins, curve: None })
    }

    /// A cumulative passing curve: sieve sizes (m, strictly ascending) with percent passing
    /// (non-decreasing, ending at 100). The mass between two consecutive sieves forms a bin
    /// represented by its upper sieve size (the convention that gives the thesis's Table 2.1
    /// bins from the Medium Ottawa curve). The mass passing the first sieve has no lower edge
    /// and is rejected as fines, as are bins whose upper sieve is below `fines_cutoff`.
    pub fn from_passing(curve: &[(f64, f64)], fines_cutoff: f64) -> Result<Gsd, GsdError> {
        if curve.len() < 2 {
            return Err(GsdError::Empty);
        }
        check_sizes(curve.iter().map(|c| c.0), "sieve size")?;
        let mut previous = 0.0;
        for (index, &(_, p)) in curve.iter().enumerate() {
            if !(p.is_finite() && (0.0..=100.0).contains(&p) && p >= previous) {
                return Err(GsdError::BadPassing { index, value: p });
            }
            previous = p;
        }
        let last = curve[curve.len() - 1].1;
        if (last - 100.0).abs() > 100.0 * FRACTION_SUM_TOL {
            return Err(GsdError::CurveNotComplete { value: last });
        }
        // First kept sieve pair: the upper sieve must reach the cut-off.
        let start = (1..curve.len())
            .find(|&i| curve[i].0 >= fines_cutoff && curve[i].1 > curve[i - 1].1)
            .ok_or(GsdError::AllFines {
                cutoff: fines_cutoff,
            })?;
        let base = curve[start - 1].1;
        let span = 100.0 - base;
        let mut bins = Vec::new();
        let mut cum = vec![(curve[start - 1].0, 0.0)];
        for i in start..curve.len() {
            let f = (curve[i].1 - curve[i - 1].1) / span;
            cum.push((curve[i].0, (curve[i].1 - base) / span));
            if f > 0.0 {
                bins.push(Bin {
                    diameter: curve[i].0,
                    mass_fraction: f,
                });
            }
        }
        Ok(Gsd {
            bins,
            curve: Some(cum),
        })
    }

    pub fn bins(&self) -> &[Bin] {
        &self.bins
    }

    /// Largest bin diameter, m.
    pub fn d_max(&self) -> f64 {
        self.bins.last().map_or(0.0, |b| b.diameter)
    }

    /// Smallest bin diameter, m.
    pub fn d_min(&self) -> f64 {
        self.bins.first().map_or(0.0, |b| b.diameter)
    }

    /// The size `dp` with a mass fraction `p` (0 < p ≤ 1) finer.
    pub fn percentile(&self, p: f64, how: Percentile) -> Result<f64, GsdError> {
        if !(p > 0.0 && p <= 1.0) {
            return Err(GsdError::BadPercentile { p });
        }
        // A cumulative fraction within round-off of p counts as reaching it.
        let eps = 1e-12;
        match how {
            Percentile::Step => {
                let mut cum = 0.0;
                for b in &self.bins {
                    cum += b.mass_fraction;
                    if cum >= p - eps {
                        return Ok(b.diameter);
                    }
                }
                Ok(self.d_max())
            }
            Percentile::LogLinear => {
                let curve = self.curve.clone().unwrap_or_else(|| {
                    let mut cum = 0.0;
                    self.bins
                        .iter()
                        .map(|b| {
                            cum += b.mass_fraction;
                            (b.diameter, cum)
                        })
                        .collect()
                });
                let (s0, f0) = curve[0];
                if p < f0 - eps {
                    return Err(GsdError::NoLowerEdge { p, first: s0 });
                }
                for w in curve.windows(2) {
                    let ((sa, fa), (sb, fb)) = (w[0], w[1]);
                    if p <= fb + eps && fb > fa {
                        let t = ((p - fa) / (fb - fa)).clamp(0.0, 1.0);
                        return Ok((sa.ln() + t * (sb.ln() - sa.ln())).exp());
                    }
                    if p <= fa + eps {
                        return Ok(sa);
                    }
                }
                Ok(curve[curve.len() - 1].0)
            }
        }
    }

    pub fn d10(&self, how: Percentile) -> Result<f64, GsdError> {
        self.percentile(0.10, how)
    }
    pub fn d30(&self, how: Percentile) -> Result<f64, GsdError> {
        self.percentile(0.30, how)
    }
    pub fn d50(&self, how: Percentile) -> Result<f64, GsdError> {
        self.percentile(0.50, how)
    }
    pub fn d60(&self, how: Percentile) -> Result<f64, GsdError> {
        self.percentile(0.60, how)
    }

    /// Uniformity coefficient `Cu = d60 / d10`.
    pub fn uniformity(&self, how: Percentile) -> Result<f64, GsdError> {
        Ok(self.d60(how)? / self.d10(how)?)
    }

    /// Coefficient of curvature `Cc = d30² / (d10 d60)`.
    pub fn curvature(&self, how: Percentile) -> Result<f64, GsdError> {
        let d30 = self.d30(how)?;
        Ok(d30 * d30 / (self.d10(how)? * self.d60(how)?))
    }

    /// Volume-equivalent mean diameter of the grains, `(Σ f_k / Σ (f_k / d_k³))^{1/3}`, m:
    /// total grain volume over grain number, as a diameter.
    pub fn mean_diameter(&self) -> f64 {
        let s: f64 = self
            .bins
            .iter()
            .map(|b| b.mass_fraction / (b.diameter * b.diameter * b.diameter))
            .sum();
        (1.0 / s).cbrt()
    }

    /// Particles per bin for a target porosity `porosity` of `geometry` (docs/physics.md §14).
    pub fn counts(
        &self,
        porosity: f64,
        geometry: Geometry,
        rounding: Rounding,
    ) -> Result<Counts, GsdError> {
        if !(porosity > POROSITY_MIN && porosity < POROSITY_MAX) {
            return Err(GsdError::PorosityOutOfRange { value: porosity });
        }
        geometry.validate(self.d_max())?;
        let bulk_volume = geometry.volume();
        let solid_volume = (1.0 - porosity) * bulk_volume;
        let mut bins = Vec::with_capacity(self.bins.len());
        let mut placed = 0.0;
        for b in &self.bins {
            let grain_volume = std::f64::consts::PI * b.diameter.powi(3) / 6.0;
            let bin_volume = b.mass_fraction * solid_volume;
            let exact = bin_volume / grain_volume;
            let count = match rounding {
                Rounding::Floor => exact.floor(),
                Rounding::Nearest => exact.round(),
            } as u64;
            placed += count as f64 * grain_volume;
            bins.push(BinCount {
                diameter: b.diameter,
                mass_fraction: b.mass_fraction,
                grain_volume,
                bin_volume,
                exact,
                count,
            });
        }
        let achieved_porosity = 1.0 - placed / bulk_volume;
        if (achieved_porosity - porosity).abs() > POROSITY_REACH_TOL {
            return Err(GsdError::PorosityUnreachable {
                target: porosity,
                achieved: achieved_porosity,
            });
        }
        let total = bins.iter().map(|b| b.count).sum();
        Ok(Counts {
            bins,
            bulk_volume,
            solid_volume,
            target_porosity: porosity,
            achieved_porosity,
            total,
        })
    }

    /// A distribution over the sieves `sieves` (m, ascending; [`US_SIEVES`] is the usual
    /// set) whose cumulative curve, read with [`Percentile::LogLinear`], has uniformity
    /// coefficient `uniformity` and median `d50`.
    ///
    /// The passing curve is log-normal in size, `P(s) = Φ((ln s − μ) / σ)`, sampled at the
    /// sieves and renormalised between the first and last sieve (mass outside is dropped, as
    /// fines or oversize); μ and σ are solved so that the sampled curve has exactly the target
    /// `d50` and `Cu` (both are monotone in μ and σ respectively). Used to generate the
    /// thesis's Table 3.9 family (Cu 1.53 to 3.34 at one d50).
    pub fn for_uniformity(uniformity: f64, d50: f64, sieves: &[f64]) -> Result<Gsd, GsdError> {
        check_sizes(sieves.iter().copied(), "sieve size")?;
        if sieves.len() < 3 {
            return Err(GsdError::Empty);
        }
        let (lo, hi) = (sieves[0], sieves[sieves.len() - 1]);
        if !(d50.is_finite() && d50 > lo && d50 < hi) {
            return Err(GsdError::D50OutOfRange { value: d50, lo, hi });
        }
        // The widest a curve spanning these sieves can get is bounded well below hi/lo.
        let max_cu = (hi / lo).sqrt();
        if !(uniformity.is_finite() && uniformity > 1.0 && uniformity <= max_cu) {
            return Err(GsdError::UniformityOutOfRange {
                value: uniformity,
                max: max_cu,
            });
        }
        let build = |mu: f64, sigma: f64| -> Option<Gsd> {
            let curve: Vec<(f64, f64)> = sieves
                .iter()
                .map(|&s| (s, 100.0 * normal_cdf((s.ln() - mu) / sigma)))
                .collect();
            let p0 = curve[0].1;
            let span = curve[curve.len() - 1].1 - p0;
            if span <= 1e-9 {
                return None;
            }
            // The erfc fit is monotone only to its 1e-7 accuracy: enforce it.
            let mut run = 0.0f64;
            let curve: Vec<(f64, f64)> = curve
                .iter()
                .map(|&(s, p)| {
                    run = run.max((100.0 * (p - p0) / span).min(100.0));
                    (s, run)
                })
                .collect();
            Gsd::from_passing(&curve, 0.0).ok()
        };
        let d50_of = |g: &Gsd| g.d50(Percentile::LogLinear).unwrap_or(f64::NAN);
        // For a given σ, place the median: the sampled d50 rises with μ.
        let fit_mu = |sigma: f64| -> Option<(f64, Gsd)> {
            let (mut a, mut b) = (lo.ln() - 3.0 * sigma, hi.ln() + 3.0 * sigma);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                match build(m, sigma) {
                    Some(g) if d50_of(&g) < d50 => a = m,
                    Some(_) => b = m,
                    // All mass beyond one end of the sieves: step back towards the middle.
                    None if m < 0.5 * (lo.ln() + hi.ln()) => a = m,
                    None => b = m,
                }
            }
            build(0.5 * (a + b), sigma).map(|g| (0.5 * (a + b), g))
        };
        let cu_of = |g: &Gsd| g.uniformity(Percentile::LogLinear).unwrap_or(f64::NAN);
        let (mut a, mut b) = (1e-4, 3.0);
        let mut best = None;
        for _ in 0..100 {
            let s = 0.5 * (a + b);
            match fit_mu(s) {
                Some((_, g)) => {
                    if cu_of(&g) < uniformity {
                        a = s;
                    } else {
                        b = s;
                    }
                    best = Some(g);
                }
                None => b = s,
            }
        }
        let g = best.ok_or(GsdError::UniformityOutOfRange {
            value: uniformity,
            max: max_cu,
        })?;
        if (cu_of(&g) - uniformity).abs() > 1e-6 * uniformity {
            return Err(GsdError::UniformityOutOfRange {
                value: uniformity,
                max: cu_of(&g),
            });
        }
        Ok(g)
    }
}

/// Standard normal CDF, Φ(x) = erfc(−x/√2)/2.
fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    // Numerical Recipes (2nd ed.) §6.2 `erfcc`: fractional error < 1.2e-7.
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let ans = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { ans } else { 2.0 - ans }
}
