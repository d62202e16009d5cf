//! An experiment in SI, ready to run: the specimen, material, bond, rolling and permeability
//! specifications with the defaults of their optional values (each default in one place, the
//! struct it belongs to), and the adapters that turn them into the engine's parameter types.
//!
//! Reading an experiment file into these structs (the TOML schema, units, range checks) is
//! the job of `sandpack-config`; this crate only consumes the result.

use sandpack_dem::bond::BondParams;
use sandpack_dem::rolling::RollingParams;
use sandpack_dem::spin_curb::CurbMode;
use sandpack_dem::{ContactLaw, Elasticity, Material, SimParams, TimeStep, ViscousDamping};
use serde::{Deserialize, Serialize};

use crate::procedure::{Loading, ProcedureConfig};
use crate::specimen::FloaterParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BondInstall {
    /// Bond the contacts of the packed specimen before consolidation (thesis).
    #[default]
    BeforeConsolidation,
    /// Bond the contacts of the consolidated specimen, before shear.
    AfterConsolidation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConductanceChoice {
    /// `r⁴/d`, Hagen–Poiseuille without its constant (thesis).
    R4OverD,
    /// `π r⁴ / (8 μ d)`.
    Poiseuille,
    /// `A_t r_h² / (2 μ d)` from the void area and hydraulic radius of the throat face.
    AreaHydraulicRadius,
}

/// K0 of the ellipsoid's √(K/K0) against the consolidated state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum K0Key {
    /// K(n)/K0(n) region by region on the same control sphere.
    PerDirection,
    /// The thesis's one scalar, the consolidated state's sphere fit.
    #[serde(alias = "sphere-fit")]
    Scalar,
}

/// Control spheres sampled for the uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SpheresKey {
    #[serde(rename = "centre+6", alias = "center+6")]
    Centre6,
    #[serde(rename = "centre+8", alias = "center+8")]
    Centre8,
    #[serde(rename = "centre", alias = "center")]
    Centre,
    /// No uncertainty analysis.
    #[serde(rename = "none")]
    None,
}

/// Tessellation of the pore network (docs/physics.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TessellationKey {
    /// Delaunay tetrahedra of the centres (thesis).
    #[default]
    Delaunay,
    /// The regular triangulation of the centres weighted by r².
    Power,
}

impl TessellationKey {
    /// The default is left out of the resolved experiment, so that adding the key changes no
    /// earlier experiment's fingerprint (checkpoints stay resumable).
    pub fn is_default(&self) -> bool {
        *self == TessellationKey::Delaunay
    }
}

/// Linear solver of the Kirchhoff systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKey {
    SharedPcg,
    Cholesky,
}

/// Specimen geometry, SI: the packing's own type, so the experiment, the packing and the
/// walls share one description.
pub use crate::gsd::Geometry;

/// Grain-size bins: diameter (m) and mass fraction (normalised to sum 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecimenSpec {
    pub geometry: Geometry,
    pub porosity: f64,
    pub seed: u64,
    pub bins: Vec<(f64, f64)>,
    /// Floater removal; None = keep every grain.
    #[serde(default)]
    pub floaters: Option<FloaterParams>,
    /// Start from a pack file (then `porosity` is NaN and `bins` empty).
    #[serde(default)]
    pub import: Option<ImportSpec>,
    /// How the exact counts per bin become whole grains (the thesis: floor).
    #[serde(default, skip_serializing_if = "crate::gsd::Rounding::is_floor")]
    pub rounding: crate::gsd::Rounding,
}

impl SpecimenSpec {
    /// Estimated number of grains of a generated specimen: its solid volume shared among
    /// the bins by mass, over each bin's grain volume.
    pub fn particle_estimate(&self) -> f64 {
        let solid = self.geometry.volume() * (1.0 - self.porosity);
        self.bins
            .iter()
            .map(|&(d, f)| f * solid / (std::f64::consts::PI / 6.0 * d * d * d))
            .sum()
    }
}

/// `[specimen] pack = "file"`: the pack file, its format and unit, and the walls file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportSpec {
    pub pack: String,
    /// A format name of `sandpack_io::formats::PackFormat` (checked where the pack is read,
    /// since the laboratory does not depend on file formats), or None.
    pub format: Option<String>,
    /// Metres per unit of the file.
    pub unit: f64,
    pub walls: Option<String>,
}

/// Contact elasticity, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Elastic {
    Linear {
        kn: f64,
        ks: f64,
        wall_kn: f64,
    },
    Hertz {
        shear_modulus: f64,
        poisson: f64,
        full: bool,
        wall_overlap_factor: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaterialSpec {
    pub elastic: Elastic,
    pub density: f64,
    pub friction: f64,
    pub wall_friction: f64,
    pub local_damping: f64,
    pub density_scaling: f64,
    pub time_step_safety: f64,
}

impl MaterialSpec {
    /// Local damping when none is given: the engine's own default.
    pub fn default_local_damping() -> f64 {
        SimParams::default().local_damping
    }

    /// Density scaling when none is given: the engine's own default (none).
    pub fn default_density_scaling() -> f64 {
        SimParams::default().density_scaling
    }
}

impl Elastic {
    /// The grains' elasticity as the engine takes it.
    pub fn grains(&self) -> Elasticity {
        match *self {
            Elastic::Linear { kn, ks, .. } => Elasticity::Linear { kn, ks },
            Elastic::Hertz {
                shear_modulus,
                poisson,
                ..
            } => Elasticity::Hertz {
                shear_modulus,
                poisson,
            },
        }
    }

    /// Simplified Hertz–Mindlin ball–wall overlap factor when none is given (PFC's, docs/physics.md
    /// §2.1).
    pub const DEFAULT_WALL_OVERLAP_FACTOR: f64 = 2.0;

    /// Fraction of the critical time step when none is given. The engine's critical step is
    /// √(m/k) for linear contacts and the Rayleigh step for Hertz (docs/physics.md §2.3). For
    /// Hertz 0.3 was chosen from measurements (BENCHMARKS.md, "Time step"): energy drift below
    /// 1e-4 of the work put in, peak deviator within 1 % of the 0.2 run's.
    pub fn default_time_step_safety(&self) -> f64 {
        match self {
            Elastic::Linear { .. } => 0.4,
            Elastic::Hertz { .. } => 0.3,
        }
    }
}

/// Parallel bonds (docs/physics.md §5), SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondSpec {
    pub kn: f64,
    pub ks: f64,
    pub radius_multiplier: f64,
    pub tensile_strength: f64,
    pub shear_strength: f64,
    pub install: BondInstall,
}

impl BondSpec {
    /// Bond radius over the smaller grain radius when none is given.
    pub const DEFAULT_RADIUS_MULTIPLIER: f64 = 1.0;
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RollingSpec {
    None,
    Curb {
        crf: u32,
    },
    ElasticPlastic {
        mu_r: f64,
        stiffness_factor: f64,
        damping_ratio: f64,
        twisting: bool,
    },
}

impl RollingSpec {
    /// The elastic–plastic law with rolling friction `mu_r` and the other parameters at their
    /// defaults (stiffness factor 2.25, Ai et al. 2011; no dashpot; no twisting resistance).
    pub fn elastic_plastic(mu_r: f64) -> RollingSpec {
        RollingSpec::ElasticPlastic {
            mu_r,
            stiffness_factor: 2.25,
            damping_ratio: 0.0,
            twisting: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PermeabilitySpec {
    pub control_radius: f64,
    pub conductance: ConductanceChoice,
    pub viscosity: f64,
    pub k0: K0Key,
    pub spheres: SpheresKey,
    pub bootstrap: usize,
    /// Relative residual of the offset spheres' solves (shared-factor solver).
    #[serde(default = "default_offset_tolerance")]
    pub offset_tolerance: f64,
    pub seed: u64,
    pub solver: SolverKey,
    #[serde(default, skip_serializing_if = "TessellationKey::is_default")]
    pub tessellation: TessellationKey,
}

/// The defaults of the `[permeability]` keys: the thesis's control sphere of 12 maximum radii
/// and `r⁴/d` conductance, water's viscosity, per-direction K0, the centre and six more
/// spheres with 200 bootstrap resamples each.
impl Default for PermeabilitySpec {
    fn default() -> Self {
        PermeabilitySpec {
            control_radius: 12.0,
            conductance: ConductanceChoice::R4OverD,
            viscosity: 1e-3,
            k0: K0Key::PerDirection,
            spheres: SpheresKey::Centre6,
            bootstrap: 200,
            offset_tolerance: default_offset_tolerance(),
            seed: 1,
            solver: SolverKey::SharedPcg,
            tessellation: TessellationKey::Delaunay,
        }
    }
}

fn default_offset_tolerance() -> f64 {
    1e-6
}

/// An experiment in SI, ready to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    pub name: String,
    pub specimen: SpecimenSpec,
    pub material: MaterialSpec,
    pub bonds: Option<BondSpec>,
    pub rolling: RollingSpec,
    pub procedure: ProcedureConfig,
    /// None: switched off (`[permeability] enabled = false`); a missing table means the defaults.
    pub permeability: Option<PermeabilitySpec>,
}

impl Experiment {
    /// The name of an experiment whose file gives none.
    pub const DEFAULT_NAME: &'static str = "experiment";

    /// Floater removal for [`crate::specimen::SpecimenParams::floaters`]; None = keep every
    /// grain.
    pub fn floater_params(&self) -> Option<FloaterParams> {
        self.specimen.floaters
    }

    /// Engine parameters: contact law, local damping, time-step safety, density scaling;
    /// gravity along −z as in the thesis's Dtriaxial.dat.
    pub fn sim_params(&self) -> SimParams {
        let law = match self.material.elastic {
            Elastic::Linear { .. } => ContactLaw::Linear,
            Elastic::Hertz {
                full: false,
                wall_overlap_factor,
                ..
            } => ContactLaw::SimplifiedHertzMindlin {
                wall_overlap_factor,
            },
            Elastic::Hertz { full: true, .. } => ContactLaw::HertzMindlin,
        };
        SimParams {
            law,
            viscous: ViscousDamping::None,
            local_damping: self.material.local_damping,
            gravity: glam::DVec3::new(0.0, 0.0, -9.81),
            time_step: TimeStep::Auto {
                safety: self.material.time_step_safety,
            },
            density_scaling: self.material.density_scaling,
            ..SimParams::default()
        }
    }

    /// The grain material.
    pub fn material(&self) -> Material {
        Material {
            density: self.material.density,
            elasticity: self.material.elastic.grains(),
            friction: self.material.friction,
        }
    }

    /// Elasticity of the platens and lateral walls (linear: `wall_stiffness`; Hertz: the
    /// grains' G and ν).
    pub fn wall_elasticity(&self) -> Elasticity {
        match self.material.elastic {
            Elastic::Linear { wall_kn, ks, kn } => Elasticity::Linear {
                kn: wall_kn,
                ks: ks * wall_kn / kn,
            },
            Elastic::Hertz { .. } => self.material.elastic.grains(),
        }
    }

    /// Parallel-bond parameters for `World::install_bonds`.
    pub fn bond_params(&self) -> Option<BondParams> {
        self.bonds.map(|b| BondParams {
            kn: b.kn,
            ks: b.ks,
            radius_multiplier: b.radius_multiplier,
            tensile_strength: b.tensile_strength,
            shear_strength: b.shear_strength,
        })
    }

    /// Rolling-resistance law parameters for `World::set_rolling`, if that law is chosen.
    pub fn rolling_params(&self) -> Option<RollingParams> {
        match self.rolling {
            RollingSpec::ElasticPlastic {
                mu_r,
                stiffness_factor,
                damping_ratio,
                twisting,
            } => Some(RollingParams {
                mu_r,
                stiffness_factor,
                damping_ratio,
                twisting,
            }),
            _ => None,
        }
    }

    /// The spin-curbing mode (thesis CRF), if chosen; run it as an extra controller.
    pub fn curb_mode(&self) -> Option<CurbMode> {
        match self.rolling {
            RollingSpec::Curb { crf } => Some(CurbMode::Factor { crf }),
            _ => None,
        }
    }

    /// Smallest and largest grain radius, m.
    pub fn radius_range(&self) -> (f64, f64) {
        let d = self.specimen.bins.iter().map(|b| b.0);
        let lo = d.clone().fold(f64::INFINITY, f64::min);
        let hi = d.fold(0.0, f64::max);
        (lo / 2.0, hi / 2.0)
    }
    /// Estimated number of particles: solid volume over the mass-weighted grain volume.
    pub fn particle_estimate(&self) -> f64 {
        self.specimen.particle_estimate()
    }

    /// Platen speed (each platen), m/s.
    pub fn platen_speed(&self) -> f64 {
        match self.procedure.shear.loading {
            Loading::PlatenSpeed(v) => v,
            Loading::StrainRate(r) => r * self.specimen.geometry.height() / 2.0,
        }
    }

    /// Expected steps at the engine's time step `dt` (`World::dt`, the one home of the
    /// critical step): the consolidation ramp (increments × steps each) and the shear stage
    /// (`ε H / (2 v Δt)`).
    pub fn expected_steps(&self, dt: f64) -> (u64, u64) {
        let ramp = self.procedure.consolidation.ramp_steps().0;
        (ramp, self.shear_steps(dt).ceil() as u64)
    }

    /// Steps of the shear stage at the time step `dt`: `ε H / (2 v Δt)`, both platens
    /// moving at `v`.
    pub fn shear_steps(&self, dt: f64) -> f64 {
        let h = self.specimen.geometry.height();
        self.procedure.shear.axial_strain * h / (2.0 * self.platen_speed() * dt)
    }
}
