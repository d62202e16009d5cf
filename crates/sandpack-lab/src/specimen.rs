//! Specimen generation: the thesis's modified radius expansion (chapter 2.3.1; appendix A
//! files Apacking.dat, Bpacking.dat, Cprops.dat), then floater removal and material
//! assignment.
//!
//! 1. Counts per size class from the grain-size distribution, the target porosity and the
//!    sample geometry (docs/physics.md §14, [`crate::gsd`]).
//! 2. Placement: every grain at a reduced radius `initial_radius_factor · r` at a random
//!    position inside the walls, without overlap (random sequential addition, largest grains
//!    first, Xoshiro256PlusPlus from the seed).
//! 3. Growth: friction zero, linear springs of a stiffness chosen for this stage, PFC local
//!    damping (docs/physics.md §3.1) and a calm (velocities zeroed: every few steps as the thesis's
//!    `cycle 1000 calm 10`, or at each kinetic-energy peak, the default); the radii grow in stages — all classes together, or
//!    one class after another as in Bpacking.dat — and each stage is cycled until the walls
//!    feel less than a tolerance stress and the unbalanced force ratio is small. The last
//!    stage ends at the radii that give the target porosity exactly (an expansion factor
//!    within 0.1 % of 1, since the floored counts nearly fill it; docs/physics.md §14: "record
//!    both").
//! 4. Floaters: grains with fewer than a set number of contacts (4 in Cprops.dat, which counts
//!    wall contacts too) are deleted; a contact is a surface gap of at most a tolerance times
//!    the smaller radius (default 20 %, [`FloaterParams`]), since a pack relaxed below jamming
//!    keeps few overlapping pairs.
//! 5. Materials (Cprops.dat): the contact law, grain and wall properties are set and the
//!    assembly is cycled to equilibrium.
//!
//! Growth-stage mass: when `equal_mass` is set every class gets the mass of the smallest
//! grain during placement and growth (densities ρ·(d_min/d_k)³). Mass plays no part in the
//! static pack a relaxation reaches, but it sets how many steps large grains take to move;
//! equal masses let every grain relax at the pace of the time step. The real density is
//! restored in step 5.
//!
//! Porosity is `1 − Σ 4/3 π r³ / V` (overlaps not subtracted, as PFC reports it).

use crate::calm::Calm;
pub use crate::calm::CalmMode;
use crate::gsd::{Counts, Geometry, Gsd, GsdError, Rounding};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use sandpack_dem::{
    ContactLaw, Controller, DVec3, DemError, Elasticity, Material, SimParams, TimeStep,
    ViscousDamping, Wall, WallShape, World,
};
use sandpack_pack::grid::{CellBuckets, CellGrid, Cells};
use sandpack_pack::{Other, Pack, sym3_eigen};
use serde::Serialize;
use std::f64::consts::PI;
use std::time::Instant;

/// Invalid parameters, failed placement, or an engine error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecimenError {
    #[error(transparent)]
    Gsd(#[from] GsdError),
    #[error(transparent)]
    Dem(#[from] DemError),
    #[error("{field} = {value} is out of range: must be {allowed}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error(
        "placement failed: {placed} of {total} grains placed at radius factor {radius_factor} \
         after {tries} tries for one grain; lower initial_radius_factor"
    )]
    PlacementFailed {
        placed: usize,
        total: usize,
        tries: u64,
        radius_factor: f64,
    },
}

/// Which grains grow in a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum GrowthOrder {
    /// Every class grows in every stage.
    #[default]
    AllTogether,
    /// One class after another, smallest first (Bpacking.dat); `stages` stages per class.
    ByClass,
}

/// Placement and radius-expansion parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PackingParams {
    /// Target porosity after growth (before floater removal).
    pub porosity: f64,
    pub geometry: Geometry,
    pub rounding: Rounding,
    pub seed: u64,
    /// Placement radius / final radius, in (0, 1). The thesis used 1/2 of the smallest
    /// radius for every grain; 0.7 leaves a solid fraction of 0.2 at placement.
    pub initial_radius_factor: f64,
    /// Attempts to place one grain before giving up.
    pub max_tries: u64,
    pub growth: GrowthOrder,
    /// Growth stages (per class for [`GrowthOrder::ByClass`]).
    pub stages: u32,
    /// Steps over which one stage's radius increase is spread.
    pub growth_steps: u64,
    /// Normal (= shear) spring stiffness of grains and walls during growth, N/m.
    pub stiffness: f64,
    /// Grain density, kg/m³ (the real one; see `equal_mass`).
    pub density: f64,
    pub equal_mass: bool,
    /// PFC local damping α during growth.
    pub local_damping: f64,
    /// Fraction of the critical step.
    pub safety: f64,
    /// Kinetic-energy removal during growth. The thesis calmed every 10 steps, an
    /// overdamped descent that creeps near the end; never calming lets the frictionless
    /// grains bounce apart (coordination ≈ 0).
    pub calm: CalmMode,
    /// Radii grow in increments this many steps apart.
    pub grow_every: u64,
    /// Wall stress below which a stage counts as relaxed, Pa.
    pub stress_tolerance: f64,
    /// Unbalanced force below which a stage counts as relaxed: mean |F| over grains divided
    /// by the larger of the mean contact force and `stress_tolerance · d̄²`.
    pub unbalanced_tolerance: f64,
    /// Steps between convergence checks.
    pub check_interval: u64,
    /// Most relaxation steps after an intermediate stage.
    pub max_stage_steps: u64,
    /// Most relaxation steps after the last stage.
    pub max_final_steps: u64,
    /// Engine threads (None = all cores).
    pub threads: Option<usize>,
}

impl PackingParams {
    /// Defaults for a geometry and porosity.
    pub fn new(geometry: Geometry, porosity: f64, seed: u64) -> PackingParams {
        PackingParams {
            porosity,
            geometry,
            rounding: Rounding::Floor,
            seed,
            initial_radius_factor: 0.7,
            max_tries: 1_000_000,
            growth: GrowthOrder::AllTogether,
            stages: 10,
            growth_steps: 400,
            stiffness: 1e6,
            density: 2650.0,
            equal_mass: true,
            local_damping: 0.7,
            safety: 0.5,
            calm: CalmMode::KineticEnergyPeak,
            grow_every: 100,
            stress_tolerance: 1.0,
            unbalanced_tolerance: 0.1,
            check_interval: 100,
            max_stage_steps: 2000,
            max_final_steps: 100_000,
            threads: None,
        }
    }

    fn validate(&self) -> Result<(), SpecimenError> {
        let bad = |field, value: f64, allowed| {
            Err(SpecimenError::OutOfRange {
                field,
                value,
                allowed,
            })
        };
        let f = self.initial_radius_factor;
        if !(f > 0.0 && f < 1.0) {
            return bad("initial_radius_factor", f, "in (0, 1)");
        }
        if self.stages == 0 {
            return bad("stages", 0.0, ">= 1");
        }
        if self.growth_steps == 0 {
            return bad("growth_steps", 0.0, ">= 1");
        }
        if self.check_interval == 0 {
            return bad("check_interval", 0.0, ">= 1");
        }
        if self.max_tries == 0 {
            return bad("max_tries", 0.0, ">= 1");
        }
        for (field, v) in [
            ("stiffness", self.stiffness),
            ("density", self.density),
            ("stress_tolerance", self.stress_tolerance),
            ("unbalanced_tolerance", self.unbalanced_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "finite and > 0");
            }
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return bad("safety", self.safety, "in (0, 1]");
        }
        if !(self.local_damping >= 0.0 && self.local_damping < 1.0) {
            return bad("local_damping", self.local_damping, "in [0, 1)");
        }
        Ok(())
    }
}

/// Floater removal (Cprops.dat `removal`).
///
/// A grain counts as touching a neighbour when their surface gap is at most
/// `gap · min(r_a, r_b)` (a wall: `gap · r`). With `gap = 0` ([`FloaterParams::strict`]) only
/// overlapping pairs count, the literal reading of the thesis's rule; but a frictionless pack
/// relaxed below jamming (porosity 0.40) keeps almost no overlapping pairs, and that rule then
/// deletes most of the grains (79 % of the 2,000-grain test cuboid). The default gap of 20 %
/// of the smaller radius (a shell of a tenth of its diameter) removes 5–7 % of that pack,
/// nearly all from the 210 µm class, as the thesis removed a few grains and kept the
/// skeleton. Tighter gaps are physically closer to contact but leave the rattlers the
/// unjammed pack really has: 1 % removes 26 %, 5 % removes 17 %, about half of the smallest
/// class caged in the pores of the larger grains (measured in tests/specimen.rs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct FloaterParams {
    /// Grains with fewer contacts are removed (the thesis: 4).
    pub min_contacts: u32,
    /// Count wall contacts too (PFC's ball contact list, as the thesis did).
    pub count_walls: bool,
    /// Largest surface gap that still counts as a contact, as a fraction of the smaller
    /// radius; 0 = overlapping pairs only.
    pub gap: f64,
}

impl FloaterParams {
    /// Default gap tolerance, fraction of the smaller radius.
    pub const DEFAULT_GAP: f64 = 0.2;

    /// The strict rule: only overlapping pairs (and wall penetrations) count.
    pub fn strict() -> FloaterParams {
        FloaterParams {
            gap: 0.0,
            ..FloaterParams::default()
        }
    }

    fn validate(&self) -> Result<(), SpecimenError> {
        if !(self.gap.is_finite() && (0.0..=1.0).contains(&self.gap)) {
            return Err(SpecimenError::OutOfRange {
                field: "floaters.gap",
                value: self.gap,
                allowed: "in [0, 1] (fraction of the smaller radius)",
            });
        }
        if self.min_contacts > 26 {
            return Err(SpecimenError::OutOfRange {
                field: "floaters.min_contacts",
                value: self.min_contacts as f64,
                allowed: "in [0, 26]",
            });
        }
        Ok(())
    }
}

impl Default for FloaterParams {
    fn default() -> Self {
        FloaterParams {
            min_contacts: 4,
            count_walls: true,
            gap: FloaterParams::DEFAULT_GAP,
        }
    }
}

/// Material assignment after packing (Cprops.dat `applyprops`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MaterialParams {
    pub law: ContactLaw,
    pub material: Material,
    pub wall_elasticity: Elasticity,
    pub wall_friction: f64,
    pub viscous: ViscousDamping,
    pub local_damping: f64,
    pub gravity: DVec3,
    pub safety: f64,
    pub calm: CalmMode,
    /// Steps cycled unconditionally (Cprops.dat: 5000).
    pub equilibrium_steps: u64,
    /// Then cycle until every wall stress is below this, Pa ...
    pub stress_tolerance: f64,
    /// ... or this many more steps have run.
    pub max_steps: u64,
}

impl MaterialParams {
    /// Cprops.dat: linear springs 1e6 N/m, friction 0.75; walls 1e6 N/m, friction 0.25;
    /// density 2650 kg/m³; 5000 steps with calm every 10, then until the walls feel < 1 Pa.
    pub fn thesis() -> MaterialParams {
        MaterialParams {
            law: ContactLaw::Linear,
            material: Material {
                density: 2650.0,
                elasticity: Elasticity::Linear { kn: 1e6, ks: 1e6 },
                friction: 0.75,
            },
            wall_elasticity: Elasticity::Linear { kn: 1e6, ks: 1e6 },
            wall_friction: 0.25,
            viscous: ViscousDamping::None,
            local_damping: 0.7,
            gravity: DVec3::ZERO,
            safety: 0.5,
            calm: CalmMode::Every { steps: 10 },
            equilibrium_steps: 5000,
            stress_tolerance: 1.0,
            max_steps: 50_000,
        }
    }
}

/// Everything a specimen needs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecimenParams {
    pub packing: PackingParams,
    /// None = keep every grain.
    pub floaters: Option<FloaterParams>,
    /// None = leave the growth-stage properties in place.
    pub material: Option<MaterialParams>,
}

/// Reported to the caller's progress callback at every convergence check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GrowthProgress {
    pub stage: &'static str,
    /// Index of the growth stage within the run, and how many there are.
    pub stage_index: u32,
    pub stage_count: u32,
    pub porosity: f64,
    /// Largest wall stress, Pa.
    pub wall_stress: f64,
    pub step: u64,
}

/// Grains placed at reduced radius: final radii, positions and classes, in id order
/// (classes ascending as in the thesis's ids).
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    pub centres: Vec<DVec3>,
    /// Final (full-size) radii, m.
    pub radii: Vec<f64>,
    pub classes: Vec<u32>,
    pub radius_factor: f64,
}

/// Counts per size class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassSummary {
    pub diameter: f64,
    pub requested: u64,
    pub placed: u64,
    pub removed: u64,
    pub remaining: u64,
}

/// Overlaps δ = r_a + r_b − |x_a − x_b| (grain pairs) and r − distance (walls).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct OverlapStats {
    pub pairs: usize,
    /// Mean and max of δ / min(r_a, r_b) over overlapping grain pairs.
    pub mean_over_radius: f64,
    pub max_over_radius: f64,
    pub wall_contacts: usize,
    /// Max of δ / r over grain–wall contacts.
    pub wall_max_over_radius: f64,
}

/// Normal stress a wall carries: Σ F_n / area, Pa.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WallStress {
    pub name: &'static str,
    pub stress: f64,
}

/// Wall-clock time and steps of one stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GrowthStage {
    pub name: String,
    pub seconds: f64,
    pub steps: u64,
    /// Relaxed within the step limit.
    pub converged: bool,
}

/// What a specimen run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecimenSummary {
    pub seed: u64,
    pub classes: Vec<ClassSummary>,
    pub target_porosity: f64,
    /// Porosity of the floored counts at nominal size (docs/physics.md §14).
    pub counts_porosity: f64,
    /// Final radius / nominal radius that makes the porosity the target exactly.
    pub expansion_factor: f64,
    /// After growth, before floater removal.
    pub porosity_packed: f64,
    /// After floater removal (the final porosity).
    pub porosity: f64,
    /// Grain–grain contacts per grain, 2 N_c / N (overlapping pairs), at the end.
    pub coordination_number: f64,
    pub wall_stresses: Vec<WallStress>,
    pub overlap: OverlapStats,
    /// Eigenvalues (ascending) of the fabric tensor ⟨n ⊗ n⟩ over grain–grain contacts, and
    /// the ratio largest / smallest (1 = isotropic).
    pub fabric_eigenvalues: [f64; 3],
    pub fabric_ratio: f64,
    /// Gap tolerance of the near-contact measures below (the floater gap, or
    /// [`FloaterParams::DEFAULT_GAP`] without floater removal), fraction of the smaller radius.
    pub near_gap: f64,
    /// Grain–grain pairs within the gap tolerance per grain, 2 N_near / N.
    pub near_coordination_number: f64,
    /// Fabric over the near contacts: eigenvalues (ascending) and largest / smallest.
    pub near_fabric_eigenvalues: [f64; 3],
    pub near_fabric_ratio: f64,
    /// The engine's unbalanced force ratio (mean |F| / mean contact force) at the end.
    pub unbalanced_force_ratio: f64,
    /// Time step of the growth stage, s, and its stiffness, N/m.
    pub growth_dt: f64,
    pub growth_stiffness: f64,
    /// All growth and relaxation stages converged.
    pub converged: bool,
    pub stages: Vec<GrowthStage>,
}

/// A finished specimen: the engine state, its summary and the pack (classes filled in).
pub struct Specimen {
    pub world: World,
    pub summary: SpecimenSummary,
    pub pack: Pack,
}

/// Uniform in [0, 1) from the top 53 bits, fixed across crate versions.
fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn bounds(g: &Geometry) -> (DVec3, DVec3) {
    match *g {
        Geometry::Cylinder { height, diameter } => {
            let h = DVec3::new(0.5 * diameter, 0.5 * diameter, 0.5 * height);
            (-h, h)
        }
        Geometry::Cuboid {
            width_x,
            width_y,
            height,
        } => {
            let h = DVec3::new(0.5 * width_x, 0.5 * width_y, 0.5 * height);
            (-h, h)
        }
    }
}

/// A random point where a sphere of radius `r` lies inside the sample (centred at the
/// origin; a cylinder's axis is z).
fn random_inside(g: &Geometry, r: f64, rng: &mut Xoshiro256PlusPlus) -> Option<DVec3> {
    let (lo, hi) = bounds(g);
    let lo = lo + DVec3::splat(r);
    let hi = hi - DVec3::splat(r);
    let p = DVec3::new(
        lo.x + unit(rng) * (hi.x - lo.x),
        lo.y + unit(rng) * (hi.y - lo.y),
        lo.z + unit(rng) * (hi.z - lo.z),
    );
    if let Geometry::Cylinder { diameter, .. } = *g {
        let rr = 0.5 * diameter - r;
        if p.x * p.x + p.y * p.y > rr * rr {
            return None;
        }
    }
    Some(p)
}

/// Place the grains of `counts` at `radius_factor` times their size, without overlap,
/// largest first (random sequential addition). Deterministic from `seed`.
pub fn place(
    counts: &Counts,
    geometry: &Geometry,
    radius_factor: f64,
    seed: u64,
    max_tries: u64,
) -> Result<Placement, SpecimenError> {
    if !(radius_factor > 0.0 && radius_factor < 1.0) {
        return Err(SpecimenError::OutOfRange {
            field: "initial_radius_factor",
            value: radius_factor,
            allowed: "in (0, 1)",
        });
    }
    let total: usize = counts.bins.iter().map(|b| b.count as usize).sum();
    let r_max = counts
        .bins
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| 0.5 * b.diameter)
        .fold(0.0, f64::max);
    let (lo, hi) = bounds(geometry);
    let edge = (2.0 * r_max * radius_factor).max(1e-12);
    let mut grid = CellBuckets::new(Cells::over_box(lo.into(), hi.into(), edge));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut pos: Vec<DVec3> = Vec::with_capacity(total);
    let mut rad: Vec<f64> = Vec::with_capacity(total);
    let mut cls: Vec<u32> = Vec::with_capacity(total);
    for (k, b) in counts.bins.iter().enumerate().rev() {
        let r = 0.5 * b.diameter * radius_factor;
        for _ in 0..b.count {
            let mut tries = 0;
            loop {
                tries += 1;
                if tries > max_tries {
                    return Err(SpecimenError::PlacementFailed {
                        placed: pos.len(),
                        total,
                        tries: max_tries,
                        radius_factor,
                    });
                }
                let Some(x) = random_inside(geometry, r, &mut rng) else {
                    continue;
                };
                let free = grid.all_near(x.into(), |j| {
                    let j = j as usize;
                    let s = r + rad[j];
                    (pos[j] - x).length_squared() >= s * s
                });
                if free {
                    grid.insert(x.into(), pos.len() as u32);
                    pos.push(x);
                    rad.push(r);
                    cls.push(k as u32);
                    break;
                }
            }
        }
    }
    // Id order: classes ascending (the thesis's ids), placement order within a class.
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.sort_by_key(|&i| (cls[i], i));
    Ok(Placement {
        centres: order.iter().map(|&i| pos[i]).collect(),
        radii: order
            .iter()
            .map(|&i| 0.5 * counts.bins[cls[i] as usize].diameter)
            .collect(),
        classes: order.iter().map(|&i| cls[i]).collect(),
        radius_factor,
    })
}

fn wall_names(g: &Geometry) -> Vec<&'static str> {
    match g {
        Geometry::Cylinder { .. } => vec!["bottom", "top", "lateral"],
        Geometry::Cuboid { .. } => vec!["x-", "x+", "y-", "y+", "z-", "z+"],
    }
}

fn wall_areas(g: &Geometry) -> Vec<f64> {
    match *g {
        Geometry::Cylinder { height, diameter } => {
            let a = PI * 0.25 * diameter * diameter;
            vec![a, a, PI * diameter * height]
        }
        Geometry::Cuboid {
            width_x,
            width_y,
            height,
        } => {
            vec![
                width_y * height,
                width_y * height,
                width_x * height,
                width_x * height,
                width_x * width_y,
                width_x * width_y,
            ]
        }
    }
}

fn make_walls(g: &Geometry, e: Elasticity, friction: f64) -> Vec<Wall> {
    let plane =
        |point: DVec3, normal: DVec3| Wall::new(WallShape::Plane { point, normal }, e, friction);
    match *g {
        Geometry::Cylinder { height, diameter } => vec![
            plane(DVec3::new(0.0, 0.0, -0.5 * height), DVec3::Z),
            plane(DVec3::new(0.0, 0.0, 0.5 * height), -DVec3::Z),
            Wall::new(
                WallShape::CylinderInside {
                    centre: DVec3::ZERO,
                    axis: DVec3::Z,
                    radius: 0.5 * diameter,
                    // Reach past the platens so grains at the rim always see the side wall.
                    half_height: 0.5 * height + 0.5 * diameter,
                },
                e,
                friction,
            ),
        ],
        Geometry::Cuboid {
            width_x,
            width_y,
            height,
        } => {
            let (hx, hy, hz) = (0.5 * width_x, 0.5 * width_y, 0.5 * height);
            vec![
                plane(DVec3::new(-hx, 0.0, 0.0), DVec3::X),
                plane(DVec3::new(hx, 0.0, 0.0), -DVec3::X),
                plane(DVec3::new(0.0, -hy, 0.0), DVec3::Y),
                plane(DVec3::new(0.0, hy, 0.0), -DVec3::Y),
                plane(DVec3::new(0.0, 0.0, -hz), DVec3::Z),
                plane(DVec3::new(0.0, 0.0, hz), -DVec3::Z),
            ]
        }
    }
}

/// Normal stress on each wall, Σ F_n / area, Pa, from the last step's contacts.
pub fn wall_stresses(world: &World, geometry: &Geometry) -> Vec<WallStress> {
    let areas = wall_areas(geometry);
    let mut sum = vec![0.0; world.walls.len()];
    for c in world.contact_records() {
        if let Other::Wall(w) = c.b
            && let Some(s) = sum.get_mut(w as usize)
        {
            *s += c.normal_force.max(0.0);
        }
    }
    wall_names(geometry)
        .into_iter()
        .zip(sum.iter().zip(&areas))
        .map(|(name, (f, a))| WallStress {
            name,
            stress: f / a,
        })
        .collect()
}

fn max_stress(s: &[WallStress]) -> f64 {
    s.iter().map(|w| w.stress).fold(0.0, f64::max)
}

fn porosity_of(world: &World, volume: f64) -> f64 {
    let solid: f64 = world
        .particles
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * PI * r * r * r)
        .sum();
    1.0 - solid / volume
}

/// Grain–grain overlapping pairs (i < j, storage indices) with their unit normals, found
/// geometrically so that the statistics do not depend on engine bookkeeping.
fn overlapping_pairs(world: &World, geometry: &Geometry) -> Vec<(usize, usize, f64, DVec3)> {
    near_pairs(world, geometry, 0.0)
}

/// Pairs whose surface gap is at most `gap · min(r_a, r_b)` (overlapping pairs only for
/// `gap = 0`): (i, j, δ, normal), δ = r_a + r_b − |x_a − x_b| (negative for a gap).
fn near_pairs(world: &World, geometry: &Geometry, gap: f64) -> Vec<(usize, usize, f64, DVec3)> {
    let p = &world.particles;
    let r_max = p.radius.iter().copied().fold(0.0, f64::max);
    let (lo, hi) = bounds(geometry);
    let reach = 2.0 * r_max * (1.0 + gap);
    let pad = DVec3::splat(reach);
    let cells = Cells::over_box((lo - pad).into(), (hi + pad).into(), reach.max(1e-12));
    let grid = CellGrid::new(cells, &p.pos);
    let mut out = Vec::new();
    for i in 0..p.len() {
        grid.for_each_near(p.pos[i].into(), |run| {
            for &j in run {
                let j = j as usize;
                if j > i {
                    let d = p.pos[j] - p.pos[i];
                    let dist = d.length();
                    let delta = p.radius[i] + p.radius[j] - dist;
                    let near = if gap > 0.0 {
                        delta >= -gap * p.radius[i].min(p.radius[j])
                    } else {
                        delta > 0.0
                    };
                    if near && dist > 0.0 {
                        out.push((i, j, delta, d / dist));
                    }
                }
            }
        });
    }
    out
}

/// Penetration r − distance of each grain into each wall, when positive: (grain, depth).
fn wall_overlaps(world: &World, geometry: &Geometry) -> Vec<(usize, f64)> {
    near_walls(world, geometry, 0.0)
}

/// Grain–wall pairs with a gap of at most `gap · r` (penetrating only for `gap = 0`):
/// (grain, r − distance).
fn near_walls(world: &World, geometry: &Geometry, gap: f64) -> Vec<(usize, f64)> {
    let (lo, hi) = bounds(geometry);
    let mut out = Vec::new();
    for (i, (&x, &r)) in world
        .particles
        .pos
        .iter()
        .zip(&world.particles.radius)
        .enumerate()
    {
        let mut gaps = vec![x.z - lo.z, hi.z - x.z];
        match *geometry {
            Geometry::Cylinder { diameter, .. } => {
                gaps.push(0.5 * diameter - (x.x * x.x + x.y * x.y).sqrt())
            }
            Geometry::Cuboid { .. } => {
                gaps.extend([x.x - lo.x, hi.x - x.x, x.y - lo.y, hi.y - x.y])
            }
        }
        for g in gaps {
            let near = if gap > 0.0 {
                r - g >= -gap * r
            } else {
                r - g > 0.0
            };
            if near {
                out.push((i, r - g));
            }
        }
    }
    out
}

/// Overlap statistics of the current state.
pub fn overlap_stats(world: &World, geometry: &Geometry) -> OverlapStats {
    let p = &world.particles;
    let pairs = overlapping_pairs(world, geometry);
    let mut s = OverlapStats {
        pairs: pairs.len(),
        ..OverlapStats::default()
    };
    for &(i, j, d, _) in &pairs {
        let q = d / p.radius[i].min(p.radius[j]);
        s.mean_over_radius += q;
        s.max_over_radius = s.max_over_radius.max(q);
    }
    if !pairs.is_empty() {
        s.mean_over_radius /= pairs.len() as f64;
    }
    let walls = wall_overlaps(world, geometry);
    s.wall_contacts = walls.len();
    for (i, d) in walls {
        s.wall_max_over_radius = s.wall_max_over_radius.max(d / p.radius[i]);
    }
    s
}

/// Fabric tensor ⟨n ⊗ n⟩ over overlapping grain pairs: eigenvalues (ascending) and the
/// ratio largest / smallest.
pub fn fabric(world: &World, geometry: &Geometry) -> ([f64; 3], f64) {
    let (vals, ratio, _) = near_fabric(world, geometry, 0.0);
    (vals, ratio)
}

/// Fabric tensor ⟨n ⊗ n⟩ over near contacts (surface gap ≤ `gap · min(r_a, r_b)`):
/// eigenvalues (ascending), the ratio largest / smallest, and the number of pairs. A pack
/// relaxed below jamming keeps few overlapping pairs, whose fabric is sampling noise; its
/// near contacts describe the skeleton.
pub fn near_fabric(world: &World, geometry: &Geometry, gap: f64) -> ([f64; 3], f64, usize) {
    let pairs = near_pairs(world, geometry, gap);
    let mut f = [[0.0; 3]; 3];
    for &(_, _, _, n) in &pairs {
        let n = n.to_array();
        for a in 0..3 {
            for b in 0..3 {
                f[a][b] += n[a] * n[b];
            }
        }
    }
    let k = pairs.len().max(1) as f64;
    for row in f.iter_mut() {
        for v in row.iter_mut() {
            *v /= k;
        }
    }
    let (vals, _) = sym3_eigen(f);
    let ratio = if vals[0] > 0.0 {
        vals[2] / vals[0]
    } else {
        f64::INFINITY
    };
    (vals, ratio, pairs.len())
}

/// Contacts per grain (storage order): grain pairs with a surface gap of at most
/// `gap · min(r_a, r_b)`, plus walls within `gap · r` if asked. `gap = 0`: overlaps only.
pub fn contact_counts(world: &World, geometry: &Geometry, gap: f64, walls: bool) -> Vec<u32> {
    let mut c = vec![0u32; world.particles.len()];
    for (i, j, _, _) in near_pairs(world, geometry, gap) {
        c[i] += 1;
        c[j] += 1;
    }
    if walls {
        for (i, _) in near_walls(world, geometry, gap) {
            c[i] += 1;
        }
    }
    c
}

/// The unbalanced force test: mean |F| over grains divided by the larger of the mean contact
/// force and the force `σ_tol d̄²` the stress tolerance puts on a grain of mean diameter d̄.
/// A pack below jamming relaxes to contacts of vanishing force, where the engine's plain ratio
/// (mean |F| / mean contact force) is noise; against the tolerance's force scale it is not.
fn unbalanced(world: &World, stress_tol: f64) -> f64 {
    let n = world.particles.len();
    if n == 0 {
        return 0.0;
    }
    let mean_f = world
        .particles
        .force
        .iter()
        .map(|f| f.length())
        .sum::<f64>()
        / n as f64;
    let ratio = world.unbalanced_force_ratio();
    let contact = if ratio > 0.0 { mean_f / ratio } else { 0.0 };
    let d = 2.0 * world.particles.radius.iter().sum::<f64>() / n as f64;
    let scale = contact.max(stress_tol * d * d);
    if scale > 0.0 { mean_f / scale } else { 0.0 }
}

struct Runner<'a> {
    geometry: Geometry,
    volume: f64,
    progress: &'a mut dyn FnMut(GrowthProgress),
    stages: Vec<GrowthStage>,
}

impl Runner<'_> {
    /// Cycle in chunks of `check` steps until the walls and the unbalanced force are below
    /// tolerance (at least `min_steps` first), at most `max_steps`. Returns (steps, converged).
    #[allow(clippy::too_many_arguments)]
    fn relax(
        &mut self,
        world: &mut World,
        calm: &mut Calm,
        name: &'static str,
        (stage_index, stage_count): (u32, u32),
        min_steps: u64,
        max_steps: u64,
        check: u64,
        (stress_tol, ub_tol): (f64, f64),
    ) -> Result<(u64, bool), SpecimenError> {
        let mut steps = 0;
        loop {
            let n = check.min(max_steps.saturating_sub(steps)).max(1);
            world.run(n, &mut [calm as &mut dyn Controller])?;
            steps += n;
            let ws = max_stress(&wall_stresses(world, &self.geometry));
            let ub = unbalanced(world, stress_tol);
            (self.progress)(GrowthProgress {
                stage: name,
                stage_index,
                stage_count,
                porosity: porosity_of(world, self.volume),
                wall_stress: ws,
                step: world.step,
            });
            let ok = ws < stress_tol && ub < ub_tol;
            if steps >= min_steps && ok {
                return Ok((steps, true));
            }
            if steps >= max_steps {
                return Ok((steps, false));
            }
        }
    }
}

/// Make a specimen: counts, placement, radius expansion, floater removal, materials.
pub fn make_specimen(
    gsd: &Gsd,
    params: &SpecimenParams,
    progress: &mut dyn FnMut(GrowthProgress),
) -> Result<Specimen, SpecimenError> {
    let p = &params.packing;
    p.validate()?;
    if let Some(fl) = &params.floaters {
        fl.validate()?;
    }
    let t0 = Instant::now();
    // 1. Counts, and the radii that give the target porosity exactly.
    let counts = gsd.counts(p.porosity, p.geometry, p.rounding)?;
    let volume = p.geometry.volume();
    let nominal_solid: f64 = counts
        .bins
        .iter()
        .map(|b| b.count as f64 * b.grain_volume)
        .sum();
    let expansion_factor = ((1.0 - p.porosity) * volume / nominal_solid).cbrt();
    // 2. Placement at reduced radius.
    let placement = place(
        &counts,
        &p.geometry,
        p.initial_radius_factor,
        p.seed,
        p.max_tries,
    )?;
    let mut runner = Runner {
        geometry: p.geometry,
        volume,
        progress,
        stages: vec![GrowthStage {
            name: "placement".into(),
            seconds: t0.elapsed().as_secs_f64(),
            steps: 0,
            converged: true,
        }],
    };
    // 3. Growth to the final radii.
    let mut grown = grow(&counts, &placement, p, expansion_factor, &mut runner)?;
    let porosity_packed = porosity_of(&grown.world, volume);
    // 4. Floaters.
    let removed = match params.floaters {
        Some(fl) => remove_floaters(&mut grown, counts.bins.len(), &fl, &p.geometry, &mut runner),
        None => vec![0; counts.bins.len()],
    };
    let porosity = porosity_of(&grown.world, volume);
    // 5. Materials.
    if let Some(m) = &params.material {
        grown.converged &= assign_materials(&mut grown.world, m, p, &mut runner)?;
    }
    let summary = summarise(
        &grown,
        &counts,
        &placement,
        &removed,
        params,
        (expansion_factor, porosity_packed, porosity),
        runner.stages,
    );
    let Grown {
        world, class_of_id, ..
    } = grown;
    let mut pack = world.to_pack();
    pack.classes = Some(
        world
            .particles
            .id
            .iter()
            .map(|&id| class_of_id[id as usize])
            .collect(),
    );
    Ok(Specimen {
        world,
        summary,
        pack,
    })
}

/// The growth stage's result: the world at full radii and each id's size class.
struct Grown {
    world: World,
    /// Class of each id (ids are assigned 0, 1, 2, ... in insertion order).
    class_of_id: Vec<u32>,
    /// Time step of the growth stage, s.
    growth_dt: f64,
    /// The last growth stage (and, later, the materials stage) relaxed.
    converged: bool,
}

/// Stage 3: the placed grains in a growth-stage world (linear springs, no friction, no
/// gravity, equal masses if asked), grown in stages to `f_end` times their radii, each stage
/// relaxed.
fn grow(
    counts: &Counts,
    placement: &Placement,
    p: &PackingParams,
    f_end: f64,
    runner: &mut Runner<'_>,
) -> Result<Grown, SpecimenError> {
    // Growth-stage world: linear springs, no friction, no gravity.
    let mut world = World::new(SimParams {
        law: ContactLaw::Linear,
        viscous: ViscousDamping::None,
        local_damping: p.local_damping,
        gravity: DVec3::ZERO,
        time_step: TimeStep::Auto { safety: p.safety },
        threads: p.threads,
        ..SimParams::default()
    })?;
    let lin = Elasticity::Linear {
        kn: p.stiffness,
        ks: p.stiffness,
    };
    let d_min = counts
        .bins
        .iter()
        .map(|b| b.diameter)
        .fold(f64::INFINITY, f64::min);
    let mut mats = Vec::new();
    for b in &counts.bins {
        let density = if p.equal_mass {
            p.density * (d_min / b.diameter).powi(3)
        } else {
            p.density
        };
        mats.push(world.add_material(Material {
            density,
            elasticity: lin,
            friction: 0.0,
        })?);
    }
    for w in make_walls(&p.geometry, lin, 0.0) {
        world.add_wall(w)?;
    }
    let f0 = placement.radius_factor;
    // Class of each id (ids are assigned 0, 1, 2, ... in insertion order).
    let mut class_of_id = Vec::with_capacity(placement.radii.len());
    for ((&x, &r), &k) in placement
        .centres
        .iter()
        .zip(&placement.radii)
        .zip(&placement.classes)
    {
        let id = world.add_particle(x, r * f0, mats[k as usize])?;
        debug_assert_eq!(id as usize, class_of_id.len());
        class_of_id.push(k);
    }
    let nominal_of_id: Vec<f64> = placement.radii.clone();

    // Growth stages: each is a list of (classes growing, start factor, end factor).
    let n_classes = counts.bins.len() as u32;
    let groups: Vec<Vec<u32>> = match p.growth {
        GrowthOrder::AllTogether => vec![(0..n_classes).collect()],
        GrowthOrder::ByClass => (0..n_classes)
            .filter(|&k| counts.bins[k as usize].count > 0)
            .map(|k| vec![k])
            .collect(),
    };
    let stage_count = groups.len() as u32 * p.stages;
    let ratio = (f_end / f0).powf(1.0 / p.stages as f64);
    let mut calm = Calm { mode: p.calm };
    let mut all_converged = true;
    let mut stage_index = 0;
    let mut growth_dt = 0.0;
    // Radius increments are applied every `grow_every` steps, spread over `growth_steps`.
    let grow_every = p.grow_every.clamp(1, p.growth_steps);
    let increments = (p.growth_steps / grow_every).max(1);
    for group in &groups {
        let mut growing = vec![false; n_classes as usize];
        for &k in group {
            growing[k as usize] = true;
        }
        let mut factor = f0;
        for s in 0..p.stages {
            let ts = Instant::now();
            let step0 = world.step;
            let target = if s + 1 == p.stages {
                f_end
            } else {
                factor * ratio
            };
            for inc in 1..=increments {
                let f = factor * (target / factor).powf(inc as f64 / increments as f64);
                for i in 0..world.particles.len() {
                    let id = world.particles.id[i] as usize;
                    if growing[class_of_id[id] as usize] {
                        world.set_radius(i, nominal_of_id[id] * f)?;
                    }
                }
                world.run(grow_every, &mut [&mut calm as &mut dyn Controller])?;
            }
            factor = target;
            growth_dt = world.dt;
            stage_index += 1;
            let last = stage_index == stage_count;
            let (_, ok) = runner.relax(
                &mut world,
                &mut calm,
                "growth",
                (stage_index, stage_count),
                0,
                if last {
                    p.max_final_steps
                } else {
                    p.max_stage_steps
                },
                p.check_interval,
                (p.stress_tolerance, p.unbalanced_tolerance),
            )?;
            // Intermediate stages may stop at their step limit; only the last must relax.
            if last {
                all_converged &= ok;
            }
            runner.stages.push(GrowthStage {
                name: format!("growth {stage_index}/{stage_count}"),
                seconds: ts.elapsed().as_secs_f64(),
                steps: world.step - step0,
                converged: ok,
            });
        }
    }
    Ok(Grown {
        world,
        class_of_id,
        growth_dt,
        converged: all_converged,
    })
}

/// Stage 4: deletes the grains with fewer than `fl.min_contacts` contacts; returns how many
/// of each class went.
/// Deletes the floaters and counts them per class: one entry for every class of the counts,
/// including the coarse classes whose count rounded to no grain at all.
fn remove_floaters(
    grown: &mut Grown,
    n_classes: usize,
    fl: &FloaterParams,
    geometry: &Geometry,
    runner: &mut Runner<'_>,
) -> Vec<u64> {
    let mut removed = vec![0u64; n_classes];
    let world = &mut grown.world;
    let ts = Instant::now();
    let c = contact_counts(world, geometry, fl.gap, fl.count_walls);
    let ids: Vec<u64> = c
        .iter()
        .enumerate()
        .filter(|&(_, &n)| n < fl.min_contacts)
        .map(|(i, _)| world.particles.id[i])
        .collect();
    for &id in &ids {
        removed[grown.class_of_id[id as usize] as usize] += 1;
    }
    world.remove_particles(&ids);
    runner.stages.push(GrowthStage {
        name: "floaters".into(),
        seconds: ts.elapsed().as_secs_f64(),
        steps: 0,
        converged: true,
    });
    removed
}

/// Stage 5: the contact law, grain and wall properties of `m`, masses at the real density,
/// and a relaxation to equilibrium; returns whether it relaxed.
fn assign_materials(
    world: &mut World,
    m: &MaterialParams,
    p: &PackingParams,
    runner: &mut Runner<'_>,
) -> Result<bool, SpecimenError> {
    let ts = Instant::now();
    let step0 = world.step;
    if !(m.safety > 0.0 && m.safety <= 1.0) {
        return Err(SpecimenError::OutOfRange {
            field: "material.safety",
            value: m.safety,
            allowed: "in (0, 1]",
        });
    }
    m.material.validate()?;
    world.params.law = m.law;
    world.params.viscous = m.viscous;
    world.params.local_damping = m.local_damping;
    world.params.gravity = m.gravity;
    world.params.time_step = TimeStep::Auto { safety: m.safety };
    world.params.validate()?;
    for mat in world.materials.iter_mut() {
        *mat = m.material;
    }
    for w in world.walls.iter_mut() {
        w.elasticity = m.wall_elasticity;
        w.friction = m.wall_friction;
    }
    // Masses follow the real density.
    for i in 0..world.particles.len() {
        let r = world.particles.radius[i];
        world.set_radius(i, r)?;
    }
    let mut calm = Calm { mode: m.calm };
    let (_, ok) = runner.relax(
        world,
        &mut calm,
        "materials",
        (0, 0),
        m.equilibrium_steps,
        m.equilibrium_steps + m.max_steps,
        p.check_interval,
        (m.stress_tolerance, p.unbalanced_tolerance),
    )?;
    runner.stages.push(GrowthStage {
        name: "materials".into(),
        seconds: ts.elapsed().as_secs_f64(),
        steps: world.step - step0,
        converged: ok,
    });
    Ok(ok)
}

/// The specimen's summary: counts per class, porosities, contacts, fabric, wall stresses.
fn summarise(
    grown: &Grown,
    counts: &Counts,
    placement: &Placement,
    removed: &[u64],
    params: &SpecimenParams,
    (expansion_factor, porosity_packed, porosity): (f64, f64, f64),
    stages: Vec<GrowthStage>,
) -> SpecimenSummary {
    let p = &params.packing;
    let world = &grown.world;
    let n_classes = counts.bins.len();
    let mut remaining = vec![0u64; n_classes];
    for &id in &world.particles.id {
        remaining[grown.class_of_id[id as usize] as usize] += 1;
    }
    let mut placed = vec![0u64; n_classes];
    for &k in &placement.classes {
        placed[k as usize] += 1;
    }
    let classes = counts
        .bins
        .iter()
        .enumerate()
        .map(|(k, b)| ClassSummary {
            diameter: b.diameter,
            requested: b.count,
            placed: placed[k],
            removed: removed[k],
            remaining: remaining[k],
        })
        .collect();
    let overlap = overlap_stats(world, &p.geometry);
    let (fabric_eigenvalues, fabric_ratio) = fabric(world, &p.geometry);
    let near_gap = params
        .floaters
        .map_or(FloaterParams::DEFAULT_GAP, |f| f.gap);
    let (near_fabric_eigenvalues, near_fabric_ratio, near_pairs_n) =
        near_fabric(world, &p.geometry, near_gap);
    let n = world.particles.len().max(1) as f64;
    SpecimenSummary {
        seed: p.seed,
        classes,
        target_porosity: p.porosity,
        counts_porosity: counts.achieved_porosity,
        expansion_factor,
        porosity_packed,
        porosity,
        coordination_number: 2.0 * overlap.pairs as f64 / n,
        wall_stresses: wall_stresses(world, &p.geometry),
        overlap,
        fabric_eigenvalues,
        fabric_ratio,
        near_gap,
        near_coordination_number: 2.0 * near_pairs_n as f64 / n,
        near_fabric_eigenvalues,
        near_fabric_ratio,
        unbalanced_force_ratio: world.unbalanced_force_ratio(),
        growth_dt: grown.growth_dt,
        growth_stiffness: p.stiffness,
        converged: grown.converged,
        stages,
    }
}
