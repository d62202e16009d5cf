//! Laboratory procedures as resumable state machines (thesis 2.3.2–2.3.5, appendix A
//! Djacket.dat / Dtriaxial.dat; docs/physics.md §7–9).
//!
//! Every procedure is: **consolidation** — the lateral stresses and the platen stress are
//! raised in equal increments (thesis 3,447 Pa) while the platens servo (§7), either on a
//! fixed clock (an increment every `increment_steps`) or, as the thesis's Djacket.dat does,
//! adaptively ([`Ramp::Adaptive`]: blocks of 100 steps until the platens carry 0.9 of the
//! current target, velocities calmed every 10 steps, [`crate::calm`]), until every component
//! is within a tolerance of its target (thesis 5 %) and the unbalanced-force ratio is small;
//! that state is the reference for strains — then **shear**:
//! the platen servo is off and both platens move toward each other at a constant speed
//! (thesis 0.1 m/s each) to the target axial strain, with the lateral boundary still
//! stress-controlled. Rows of history go to a [`LabSink`] every `history_interval` steps and
//! [`Snapshot`]s at chosen axial strains.
//!
//! | procedure | geometry | lateral boundary |
//! |---|---|---|
//! | oedometer (2.3.2) | cylinder | rigid cylindrical wall, fixed (K₀ from its stress) |
//! | triaxial (2.3.3) | cylinder | membrane at σ₃ (2.3.5) |
//! | true triaxial (2.3.4) | cuboid | membrane at σxx, σyy, or servo-controlled walls |
//!
//! The whole state ([`Procedure`]: stage, counters, controller state) is serde. All decisions
//! are made per step from that state and `World::step`, so a run checkpointed (world bytes +
//! procedure bytes) and resumed gives the same bits as one never stopped.
//!
//! Driving a run (what the command-line runner does):
//!
//! ```text
//! let exp = sandpack_config::from_toml(text)?;               // the experiment file
//! let mut world = world_from_pack(&specimen_pack, exp.sim_params(), exp.material())?;
//! let rig = Rig::install(&mut world, exp.procedure.kind, exp.procedure.lateral,
//!                        exp.wall_elasticity(), exp.material.wall_friction)?;
//! // bonds "before-consolidation": world.install_bonds(exp.bond_params().unwrap(), gap)
//! let mut proc = Procedure::new(exp.procedure.clone(), &world, rig)?;
//! let mut curb = exp.curb_mode().map(...SpinCurb...);          // extra controllers
//! loop {
//!     match proc.advance(&mut world, chunk, &mut extra, &mut sink)? {
//!         Progress::Running => checkpoint(world.to_checkpoint(), proc.to_bytes(), curb),
//!         Progress::Consolidated => { /* bonds "after-consolidation" here */ }
//!         Progress::Done => break,
//!     }
//! }
//! ```

use glam::DVec3;
use sandpack_dem::{Controller, DemError, Elasticity, Material, SimParams, Wall, WallShape, World};
use sandpack_pack::{Boundary, Other, Pack, Snapshot};
use serde::{Deserialize, Serialize};

use crate::calm::{Calm, CalmMode};
use crate::history::{HistoryRow, StageName, inertial_number};
use crate::membrane::{
    CorrectionUse, LateralShape, Membrane, MembraneParams, Widths, find_boundary, platen_gap,
};
use crate::servo::{ServoParams, ServoWall, set_outward_speed, wall_normal_force, wall_point};

/// Which test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProcedureKind {
    Oedometer,
    Triaxial,
    TrueTriaxial,
}

/// The lateral boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lateral {
    /// Boundary forces standing for a flexible membrane (thesis 2.3.5).
    Membrane,
    /// Four rigid walls, each servo-controlled to its lateral stress (cuboid only).
    ServoWalls,
    /// A fixed rigid cylinder (oedometer).
    RigidWall,
}

/// Target stresses, Pa, compression positive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StressTarget {
    pub xx: f64,
    pub yy: f64,
    pub zz: f64,
}

impl StressTarget {
    pub fn isotropic(p: f64) -> Self {
        StressTarget {
            xx: p,
            yy: p,
            zz: p,
        }
    }
}

/// How the consolidation stresses are raised toward their targets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ramp {
    /// Every increment lasts `increment_steps` steps, however the specimen follows.
    Fixed,
    /// The thesis's Djacket.dat (`looping` / `iterate_sub`): the specimen is cycled in blocks
    /// of `block_steps` steps, and after each block the next increment is applied once the
    /// mean platen stress has reached `stress_fraction` of its current target and every
    /// controlled lateral stress is within the tolerance of its own (the thesis: blocks of
    /// 100, 0.9, 5 %). The test is also made right after an increment is applied, so an
    /// increment the platens already carry costs no steps. After the last increment a block
    /// of `settle_steps` steps settles the specimen before the convergence checks start.
    Adaptive {
        block_steps: u64,
        stress_fraction: f64,
        settle_steps: u64,
    },
}

impl Ramp {
    /// The thesis's adaptive ramp: blocks of 100 steps, 0.9 of the platen target, a final
    /// block of 1000 steps (the block of its closing `iterate`).
    pub const THESIS: Ramp = Ramp::Adaptive {
        block_steps: 100,
        stress_fraction: 0.9,
        settle_steps: 1000,
    };
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationParams {
    pub target: StressTarget,
    /// Stress added to every not-yet-reached component per increment, Pa (thesis 3,447).
    pub increment: f64,
    /// Steps per increment of the fixed ramp (thesis Dtriaxial's `cycle 1000`).
    pub increment_steps: u64,
    /// Fixed or adaptive increments.
    pub ramp: Ramp,
    /// Zero every particle velocity and spin every this many steps during consolidation
    /// (PFC `calm`, the thesis: 10); 0 = never. See [`crate::calm`].
    pub calm_every: u64,
    /// Relative tolerance on every component (thesis 0.05).
    pub tolerance: f64,
    /// Largest unbalanced-force ratio accepted as equilibrium.
    pub unbalanced_force: f64,
    /// Largest strain along any axis after the last increment before equilibrium: a
    /// specimen that strains further flows under the target stresses (they are at its
    /// strength) and would never settle, so the consolidation stops with
    /// [`LabError::FlowsUnderTarget`] instead of running to `max_steps`.
    pub max_strain_after_ramp: f64,
    /// Steps between convergence checks once the ramp is complete.
    pub check_interval: u64,
    /// Give up after this many consolidation steps.
    pub max_steps: u64,
    pub servo: ServoParams,
}

impl ConsolidationParams {
    /// Thesis defaults (3,447 Pa increments, the adaptive ramp with calm every 10 steps, 5 %,
    /// α = 0.7) toward `target`.
    pub fn thesis(target: StressTarget) -> Self {
        ConsolidationParams {
            target,
            increment: 3447.0,
            increment_steps: 1000,
            ramp: Ramp::THESIS,
            calm_every: 10,
            tolerance: 0.05,
            unbalanced_force: 0.01,
            max_strain_after_ramp: 0.05,
            check_interval: 100,
            max_steps: 5_000_000,
            servo: ServoParams::default(),
        }
    }

    /// Number of increments to the largest target.
    pub fn increments(&self) -> u64 {
        let t = self.target;
        (t.xx.max(t.yy).max(t.zz) / self.increment).ceil() as u64
    }

    /// Steps the ramp takes before the convergence checks: exact for the fixed ramp; for the
    /// adaptive ramp the lower bound (one block per increment plus the settling block) and
    /// the fixed ramp's count as a guide to the upper end.
    pub fn ramp_steps(&self) -> (u64, u64) {
        let n = self.increments();
        match self.ramp {
            Ramp::Fixed => (n * self.increment_steps, n * self.increment_steps),
            Ramp::Adaptive {
                block_steps,
                settle_steps,
                ..
            } => (
                settle_steps,
                (n * self.increment_steps).max(n * block_steps + settle_steps),
            ),
        }
    }

    /// One line for a run's summary.
    pub fn describe_ramp(&self) -> String {
        let calm = match self.calm_every {
            0 => "no calm".to_string(),
            n => format!("calm every {n} steps"),
        };
        match self.ramp {
            Ramp::Fixed => format!(
                "fixed ramp: {:.4e} Pa every {} steps, {calm}",
                self.increment, self.increment_steps
            ),
            Ramp::Adaptive {
                block_steps,
                stress_fraction,
                settle_steps,
            } => format!(
                "adaptive ramp: {:.4e} Pa increments, next one when the platens carry {} of the target \
                 (checked every {block_steps} steps), then {settle_steps} settling steps, {calm}",
                self.increment, stress_fraction
            ),
        }
    }
}

/// How the platens move during shear.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Loading {
    /// Each platen moves at this speed toward the other, m/s (thesis 0.1).
    PlatenSpeed(f64),
    /// True (logarithmic) axial strain rate `ε̇ = −d ln H / dt`, 1/s: each platen moves at
    /// `ε̇ H(t) / 2`, its speed updated every step from the current height, so that
    /// `H(t) = H₀ exp(−ε̇ t)` (docs/physics.md §9.5).
    StrainRate(f64),
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShearParams {
    pub loading: Loading,
    /// Final axial strain (thesis 0.10).
    pub axial_strain: f64,
    /// Safety limit on shear steps.
    pub max_steps: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputParams {
    /// Steps between history rows.
    pub history_interval: u64,
    /// Axial strains (fractions, increasing) at which a snapshot goes to the sink.
    pub snapshot_strains: Vec<f64>,
}

impl Default for OutputParams {
    fn default() -> Self {
        OutputParams {
            history_interval: 100,
            snapshot_strains: vec![0.02, 0.04, 0.06, 0.08, 0.10],
        }
    }
}

/// Everything a procedure needs, SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcedureConfig {
    pub kind: ProcedureKind,
    pub lateral: Lateral,
    pub consolidation: ConsolidationParams,
    pub shear: ShearParams,
    pub output: OutputParams,
    pub membrane: MembraneParams,
}

/// Errors of a procedure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabError {
    #[error(transparent)]
    Dem(#[from] DemError),
    #[error("{field} = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error(
        "consolidation did not converge in {steps} steps: σzz = {sigma_zz:.4e} Pa (target {target_zz:.4e}), \
         lateral {lateral:.4e}/{target_lateral:.4e} Pa, unbalanced-force ratio {ubf:.3e} (limit {ubf_limit:.1e}); \
         raise consolidation.max_steps or the tolerances"
    )]
    NotConverged {
        steps: u64,
        sigma_zz: f64,
        target_zz: f64,
        lateral: f64,
        target_lateral: f64,
        ubf: f64,
        ubf_limit: f64,
    },
    #[error(
        "consolidation stopped: the specimen flows under the target stresses instead of settling. \
         Since the last increment it has strained {strain_pct:.1} % along {axis} in {steps} steps \
         (consolidation.max_strain_after_ramp = {limit_pct:.1} %), the platens at {szz_now:.4e} Pa \
         and the unbalanced-force ratio at {ubf:.3e} (limit {ubf_limit:.1e}). The targets \
         (σxx {sxx:.4e}, σyy {syy:.4e}, σzz {szz:.4e} Pa; largest/smallest {ratio:.2}) are at \
         the specimen's strength. Lower the stress ratio, add bonds or rolling resistance, or \
         raise the limit"
    )]
    FlowsUnderTarget {
        strain_pct: f64,
        axis: &'static str,
        steps: u64,
        limit_pct: f64,
        sxx: f64,
        syy: f64,
        szz: f64,
        ratio: f64,
        szz_now: f64,
        ubf: f64,
        ubf_limit: f64,
    },
    #[error(
        "shear reached shear.max_steps = {steps} at axial strain {strain:.4} (target {target:.4})"
    )]
    ShearStalled {
        steps: u64,
        strain: f64,
        target: f64,
    },
}

/// Where each boundary of the specimen lives in `World::walls`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    pub bottom: usize,
    pub top: usize,
    pub lateral: LateralRig,
    pub shape: LateralShape,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LateralRig {
    Membrane,
    /// Rigid cylinder wall index.
    Cylinder {
        wall: usize,
    },
    /// Walls facing +x, −x, +y, −y (their normals point −x, +x, −y, +y into the sample).
    Walls {
        walls: [usize; 4],
    },
}

impl Rig {
    /// Add the platens (planes touching the lowest and highest particle) and the lateral
    /// walls the procedure needs around the particles of `world`.
    pub fn install(
        world: &mut World,
        kind: ProcedureKind,
        lateral: Lateral,
        elasticity: Elasticity,
        friction: f64,
    ) -> Result<Rig, LabError> {
        Rig::install_at(world, kind, lateral, elasticity, friction, None)
    }

    /// As [`Rig::install`], with the platens and plane walls at the faces of `container`
    /// (its lower and upper corners, m) instead of touching the outermost grains: a pack
    /// equilibrated by another program keeps its walls where they held it.
    pub fn install_at(
        world: &mut World,
        kind: ProcedureKind,
        lateral: Lateral,
        elasticity: Elasticity,
        friction: f64,
        container: Option<(DVec3, DVec3)>,
    ) -> Result<Rig, LabError> {
        let p = &world.particles;
        if p.pos.is_empty() {
            return Err(LabError::Invalid {
                field: "world.particles",
                value: "0".into(),
                reason: "a procedure needs particles",
            });
        }
        let (lo, hi) = match container {
            Some((lo, hi)) => {
                if !(lo.is_finite() && hi.is_finite() && lo.cmplt(hi).all()) {
                    return Err(LabError::Invalid {
                        field: "container",
                        value: format!("{lo} – {hi}"),
                        reason: "the container's lower corner must lie below its upper corner",
                    });
                }
                (lo, hi)
            }
            None => p.pos.iter().zip(&p.radius).fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), (x, r)| (lo.min(*x - DVec3::splat(*r)), hi.max(*x + DVec3::splat(*r))),
            ),
        };
        let c = 0.5 * (lo + hi);
        let cylinder = matches!(kind, ProcedureKind::Oedometer | ProcedureKind::Triaxial);
        let shape = if cylinder {
            LateralShape::Cylinder { centre: [c.x, c.y] }
        } else {
            LateralShape::Cuboid
        };
        let ok = matches!(
            (kind, lateral),
            (ProcedureKind::Oedometer, Lateral::RigidWall)
                | (ProcedureKind::Triaxial, Lateral::Membrane)
                | (
                    ProcedureKind::TrueTriaxial,
                    Lateral::Membrane | Lateral::ServoWalls
                )
        );
        if !ok {
            return Err(LabError::Invalid {
                field: "lateral",
                value: format!("{lateral:?} for {kind:?}"),
                reason: "oedometer needs rigid-wall, triaxial membrane, true-triaxial membrane or servo-walls",
            });
        }
        let plane = |point: DVec3, normal: DVec3| {
            Wall::new(WallShape::Plane { point, normal }, elasticity, friction)
        };
        let bottom = world.add_wall(plane(DVec3::new(c.x, c.y, lo.z), DVec3::Z))?;
        let top = world.add_wall(plane(DVec3::new(c.x, c.y, hi.z), DVec3::NEG_Z))?;
        let lateral = match lateral {
            Lateral::Membrane => LateralRig::Membrane,
            Lateral::RigidWall => {
                let p = &world.particles;
                let rmax = match container {
                    Some(_) => 0.5 * (hi.x - lo.x),
                    None => p
                        .pos
                        .iter()
                        .zip(&p.radius)
                        .map(|(x, r)| ((x.x - c.x).powi(2) + (x.y - c.y).powi(2)).sqrt() + r)
                        .fold(0.0, f64::max),
                };
                let wall = world.add_wall(Wall::new(
                    WallShape::CylinderInside {
                        centre: c,
                        axis: DVec3::Z,
                        radius: rmax,
                        half_height: 0.5 * (hi.z - lo.z) * 4.0,
                    },
                    elasticity,
                    friction,
                ))?;
                LateralRig::Cylinder { wall }
            }
            Lateral::ServoWalls => {
                let px = world.add_wall(plane(DVec3::new(hi.x, c.y, c.z), DVec3::NEG_X))?;
                let mx = world.add_wall(plane(DVec3::new(lo.x, c.y, c.z), DVec3::X))?;
                let py = world.add_wall(plane(DVec3::new(c.x, hi.y, c.z), DVec3::NEG_Y))?;
                let my = world.add_wall(plane(DVec3::new(c.x, lo.y, c.z), DVec3::Y))?;
                LateralRig::Walls {
                    walls: [px, mx, py, my],
                }
            }
        };
        Ok(Rig {
            bottom,
            top,
            lateral,
            shape,
        })
    }
}

/// A new world holding the spheres of `pack` (one material), without walls.
pub fn world_from_pack(
    pack: &Pack,
    params: SimParams,
    material: Material,
) -> Result<World, LabError> {
    let mut w = World::new(params)?;
    let m = w.add_material(material)?;
    for (c, &r) in pack.centres.iter().zip(&pack.radii) {
        w.add_particle(DVec3::from_array(*c), r, m)?;
    }
    Ok(w)
}

/// Where a procedure's output goes. The procedure never touches files.
pub trait LabSink {
    fn history(&mut self, row: &HistoryRow);
    /// A snapshot at `snapshot.axial_strain`, with the world's checkpoint bytes so the state
    /// can be restored later.
    fn snapshot(&mut self, snapshot: Snapshot, checkpoint: Vec<u8>);
}

/// A sink that keeps everything in memory (tests, small studies).
#[derive(Debug, Default, Clone)]
pub struct MemorySink {
    pub rows: Vec<HistoryRow>,
    pub snapshots: Vec<Snapshot>,
    /// Keep the checkpoint bytes too (off by default: they are large).
    pub keep_checkpoints: bool,
    pub checkpoints: Vec<Vec<u8>>,
}

impl LabSink for MemorySink {
    fn history(&mut self, row: &HistoryRow) {
        self.rows.push(row.clone());
    }
    fn snapshot(&mut self, snapshot: Snapshot, checkpoint: Vec<u8>) {
        self.snapshots.push(snapshot);
        if self.keep_checkpoints {
            self.checkpoints.push(checkpoint);
        }
    }
}

/// What [`Procedure::advance`] stopped at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// The step budget of this call is used up.
    Running,
    /// Consolidation just converged; the reference state is set. The caller may act on the
    /// world (e.g. install bonds) before the next call starts the shear stage.
    Consolidated,
    Done,
}

/// The stage of a procedure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    Consolidation,
    /// Consolidated; shear starts at the next `advance`.
    Consolidated,
    Shear,
    Done,
}

/// Geometry of a reference state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StrainReference {
    pub step: u64,
    pub height: f64,
    pub width: [f64; 2],
    pub volume: f64,
}

/// Current lateral geometry and stresses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Measure {
    pub height: f64,
    pub width: [f64; 2],
    pub volume: f64,
    pub cross_section: f64,
    /// Platen stresses (bottom, top), Pa.
    pub platens: [f64; 2],
    /// Lateral stress at the boundary along x and y, Pa.
    pub lateral: [f64; 2],
    /// Box around the specimen.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

/// A laboratory procedure in progress. Serde: checkpoint it with the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Procedure {
    pub config: ProcedureConfig,
    pub rig: Rig,
    pub stage: Stage,
    /// The lateral boundary and its load: the one owner of the lateral target.
    lateral: LateralLoad,
    servo_on: bool,
    platen_target: f64,
    /// Increments applied so far (the first is applied at the start).
    ramp: u64,
    ramp_done: bool,
    /// Adaptive ramp: step at which the current increment was applied, and the step at which
    /// the settling block after the last one ends.
    increment_start: u64,
    settle_end: u64,
    /// Geometry when the last increment was applied: the specimen's strain since then is
    /// bounded by `max_strain_after_ramp`.
    ramp_end: Option<StrainReference>,
    /// Platen gap after the last step, m: measured once per step and read by the membrane,
    /// the servo, the strain and the shear's end test.
    gap: f64,
    stage_start: u64,
    initial: StrainReference,
    reference: Option<StrainReference>,
    next_snapshot: usize,
    r_max: f64,
    mean_diameter: f64,
    solid_volume: f64,
    /// Mass density the engine integrates with (scaled), kg/m³.
    density: f64,
    platen_speed: f64,
}

/// The state of a procedure's lateral boundary, with the stress it is asked to carry (the
/// consolidation ramp's current lateral target): the membrane holds its own pressure, servo
/// walls their targets, a rigid cell wall nothing (docs/physics.md §7, §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LateralLoad {
    /// Boxed: it holds the boundary grains and their forces, the others two numbers.
    Membrane(Box<Membrane>),
    /// The rig's four lateral walls, servo-controlled to σxx on ±x and σyy on ±y, Pa.
    ServoWalls { target: [f64; 2] },
    /// The oedometer's cell: its lateral stress is whatever it carries.
    Rigid,
}

impl LateralLoad {
    fn for_rig(rig: &Rig, config: &ProcedureConfig, r_max: f64) -> LateralLoad {
        match rig.lateral {
            LateralRig::Membrane => LateralLoad::Membrane(Box::new(Membrane::new(
                config.membrane.clone(),
                rig.shape,
                [0.0, 0.0],
                [rig.bottom, rig.top],
                r_max,
            ))),
            LateralRig::Walls { .. } => LateralLoad::ServoWalls { target: [0.0; 2] },
            LateralRig::Cylinder { .. } => LateralLoad::Rigid,
        }
    }

    /// The lateral stresses asked for along x and y, Pa (a rigid wall is asked nothing: 0).
    pub fn target(&self) -> [f64; 2] {
        match self {
            LateralLoad::Membrane(m) => m.pressure,
            LateralLoad::ServoWalls { target } => *target,
            LateralLoad::Rigid => [0.0; 2],
        }
    }

    fn set_target(&mut self, t: [f64; 2]) {
        match self {
            LateralLoad::Membrane(m) => m.pressure = t,
            LateralLoad::ServoWalls { target } => *target = t,
            LateralLoad::Rigid => {}
        }
    }

    pub fn membrane(&self) -> Option<&Membrane> {
        match self {
            LateralLoad::Membrane(m) => Some(m.as_ref()),
            _ => None,
        }
    }

    fn membrane_mut(&mut self) -> Option<&mut Membrane> {
        match self {
            LateralLoad::Membrane(m) => Some(m.as_mut()),
            _ => None,
        }
    }
}

/// The per-step controller of a procedure: membrane forces, platen servo, lateral servo walls.
struct LabControl<'a> {
    lateral: &'a mut LateralLoad,
    rig: Rig,
    servo_on: bool,
    platen_target: f64,
    servo: ServoParams,
    r_area: f64,
    /// The platen gap of this step, measured once by the procedure.
    height: f64,
}

impl Controller for LabControl<'_> {
    fn after_forces(&mut self, world: &mut World) {
        let mut area = self.r_area;
        let h = self.height;
        if let Some(m) = self.lateral.membrane_mut() {
            m.apply(world, h);
            area = m.widths().cross_section(m.shape);
        }
        let dt = world.dt;
        if let (LateralRig::Walls { walls }, LateralLoad::ServoWalls { target }) =
            (self.rig.lateral, &*self.lateral)
        {
            let wx = wall_x(world, walls[0]) - wall_x(world, walls[1]);
            let wy = wall_y(world, walls[2]) - wall_y(world, walls[3]);
            area = wx * wy;
            for (k, &w) in walls.iter().enumerate() {
                let (target, a) = if k < 2 {
                    (target[0], wy * h)
                } else {
                    (target[1], wx * h)
                };
                ServoWall { wall: w, target }.update(&mut world.walls, a, dt, &self.servo);
            }
        }
        if self.servo_on {
            for w in [self.rig.bottom, self.rig.top] {
                ServoWall {
                    wall: w,
                    target: self.platen_target,
                }
                .update(&mut world.walls, area, dt, &self.servo);
            }
        }
    }
}

fn wall_x(world: &World, i: usize) -> f64 {
    wall_point(&world.walls[i]).map(|p| p.x).unwrap_or(0.0)
}
fn wall_y(world: &World, i: usize) -> f64 {
    wall_point(&world.walls[i]).map(|p| p.y).unwrap_or(0.0)
}

impl Procedure {
    /// Start a procedure on `world`, whose boundaries are `rig` (see [`Rig::install`]).
    pub fn new(config: ProcedureConfig, world: &World, rig: Rig) -> Result<Procedure, LabError> {
        let p = &world.particles;
        let n = p.radius.len();
        if n == 0 {
            return Err(LabError::Invalid {
                field: "world.particles",
                value: "0".into(),
                reason: "a procedure needs particles",
            });
        }
        for (f, v) in [
            ("shear.axial_strain", config.shear.axial_strain),
            ("consolidation.increment", config.consolidation.increment),
        ] {
            if v.is_nan() || v <= 0.0 || !v.is_finite() {
                return Err(LabError::Invalid {
                    field: f,
                    value: v.to_string(),
                    reason: "must be > 0",
                });
            }
        }
        if config.shear.axial_strain > 0.5 {
            return Err(LabError::Invalid {
                field: "shear.axial_strain",
                value: config.shear.axial_strain.to_string(),
                reason: "must be at most 0.5",
            });
        }
        let t = config.consolidation.target;
        if !(t.xx > 0.0 && t.yy > 0.0 && t.zz > 0.0) {
            return Err(LabError::Invalid {
                field: "consolidation.target",
                value: format!("{t:?}"),
                reason: "every component must be > 0",
            });
        }
        let r_max = p.radius.iter().copied().fold(0.0, f64::max);
        let mean_diameter = 2.0 * p.radius.iter().sum::<f64>() / n as f64;
        let vol: f64 = p
            .radius
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum();
        let mass: f64 = p.mass.iter().sum();
        let lateral = LateralLoad::for_rig(&rig, &config, r_max);
        let mut proc = Procedure {
            config,
            rig,
            stage: Stage::Consolidation,
            lateral,
            servo_on: true,
            platen_target: 0.0,
            ramp: 0,
            ramp_done: false,
            increment_start: world.step,
            settle_end: world.step,
            ramp_end: None,
            gap: platen_gap(world, [rig.bottom, rig.top]),
            stage_start: world.step,
            initial: StrainReference {
                step: world.step,
                height: 0.0,
                width: [0.0; 2],
                volume: 0.0,
            },
            reference: None,
            next_snapshot: 0,
            r_max,
            mean_diameter,
            solid_volume: vol,
            density: mass / vol,
            platen_speed: 0.0,
        };
        let m = proc.measure(world);
        proc.initial = StrainReference {
            step: world.step,
            height: m.height,
            width: m.width,
            volume: m.volume,
        };
        proc.apply_ramp();
        Ok(proc)
    }

    /// Serialise the state (postcard) for a checkpoint beside the world's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_allocvec(self).expect("procedure state serialises")
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Procedure, LabError> {
        postcard::from_bytes(bytes).map_err(|e| LabError::Invalid {
            field: "procedure checkpoint",
            value: e.to_string(),
            reason: "unreadable",
        })
    }

    /// The strain reference (end of consolidation), once reached.
    pub fn reference(&self) -> Option<StrainReference> {
        self.reference
    }

    /// The membrane controller, if the lateral boundary is a membrane.
    pub fn membrane(&self) -> Option<&Membrane> {
        self.lateral.membrane()
    }

    fn apply_ramp(&mut self) {
        let c = &self.config.consolidation;
        let k = (self.ramp + 1) as f64 * c.increment;
        let t = c.target;
        self.platen_target = k.min(t.zz);
        self.lateral.set_target([k.min(t.xx), k.min(t.yy)]);
        self.ramp_done = k >= t.xx.max(t.yy).max(t.zz);
    }

    /// Whether the controlled lateral stresses of `m` are within the tolerance of `target`.
    /// The membrane applies its pressure by construction and the rigid wall is not
    /// controlled, so only servo walls are tested (as the thesis's check of its requested
    /// against its current lateral stress).
    fn lateral_within(&self, m: &Measure, target: [f64; 2]) -> bool {
        let tol = self.config.consolidation.tolerance;
        match self.rig.lateral {
            LateralRig::Walls { .. } => {
                (0..2).all(|k| ((m.lateral[k] - target[k]) / target[k]).abs() < tol)
            }
            _ => true,
        }
    }

    /// The specimen's strain since the last increment, against
    /// [`ConsolidationParams::max_strain_after_ramp`].
    fn check_flow(&self, m: &Measure, ubf: f64, step: u64) -> Result<(), LabError> {
        let c = &self.config.consolidation;
        let Some(r) = self.ramp_end else {
            return Ok(());
        };
        let strain = |now: f64, then: f64| {
            if then > 0.0 {
                (1.0 - now / then).abs()
            } else {
                0.0
            }
        };
        let (axis, e) = [
            ("z", strain(m.height, r.height)),
            ("x", strain(m.width[0], r.width[0])),
            ("y", strain(m.width[1], r.width[1])),
        ]
        .into_iter()
        .fold(("z", 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if e <= c.max_strain_after_ramp {
            return Ok(());
        }
        let t = c.target;
        Err(LabError::FlowsUnderTarget {
            strain_pct: 100.0 * e,
            axis,
            steps: step - r.step,
            limit_pct: 100.0 * c.max_strain_after_ramp,
            sxx: t.xx,
            syy: t.yy,
            szz: t.zz,
            ratio: t.xx.max(t.yy).max(t.zz) / t.xx.min(t.yy).min(t.zz),
            szz_now: 0.5 * (m.platens[0] + m.platens[1]),
            ubf,
            ubf_limit: c.unbalanced_force,
        })
    }

    /// The adaptive ramp's test for the next increment: the platens carry `fraction` of
    /// their current target and the lateral stresses are within tolerance of theirs.
    fn increment_reached(&self, m: &Measure, fraction: f64) -> bool {
        let szz = 0.5 * (m.platens[0] + m.platens[1]);
        szz >= fraction * self.platen_target && self.lateral_within(m, self.lateral.target())
    }

    /// Current geometry and boundary stresses.
    pub fn measure(&self, world: &World) -> Measure {
        let walls = &world.walls;
        let zb = wall_point(&walls[self.rig.bottom])
            .map(|p| p.z)
            .unwrap_or(0.0);
        let zt = wall_point(&walls[self.rig.top]).map(|p| p.z).unwrap_or(0.0);
        let height = zt - zb;
        let mut m = Measure {
            height,
            ..Measure::default()
        };
        match self.rig.lateral {
            LateralRig::Walls { walls: w } => {
                let (xp, xm, yp, ym) = (
                    wall_x(world, w[0]),
                    wall_x(world, w[1]),
                    wall_y(world, w[2]),
                    wall_y(world, w[3]),
                );
                m.width = [xp - xm, yp - ym];
                let ax = m.width[1] * height;
                let ay = m.width[0] * height;
                let fx = 0.5 * (wall_normal_force(&walls[w[0]]) + wall_normal_force(&walls[w[1]]));
                let fy = 0.5 * (wall_normal_force(&walls[w[2]]) + wall_normal_force(&walls[w[3]]));
                m.lateral = [fx / ax, fy / ay];
                m.lo = [xm, ym, zb];
                m.hi = [xp, yp, zt];
            }
            _ => {
                let widths: Widths = match self.lateral.membrane() {
                    Some(mem) if !mem.members().is_empty() => mem.widths(),
                    _ => {
                        find_boundary(
                            &world.particles.pos,
                            &world.particles.radius,
                            self.rig.shape,
                            self.config.membrane.thickness_factor * self.r_max,
                        )
                        .1
                    }
                };
                m.width = widths.width;
                match self.rig.shape {
                    LateralShape::Cylinder { centre } => {
                        let r = widths.radius;
                        m.lo = [centre[0] - r, centre[1] - r, zb];
                        m.hi = [centre[0] + r, centre[1] + r, zt];
                    }
                    LateralShape::Cuboid => {
                        m.lo = [widths.faces[1], widths.faces[3], zb];
                        m.hi = [widths.faces[0], widths.faces[2], zt];
                    }
                }
                match (self.lateral.membrane(), self.rig.lateral) {
                    (Some(mem), _) => {
                        let s = mem.imposed_stress();
                        m.lateral = match self.rig.shape {
                            LateralShape::Cylinder { .. } => [s[0], s[0]],
                            LateralShape::Cuboid => [0.5 * (s[0] + s[1]), 0.5 * (s[2] + s[3])],
                        };
                    }
                    (None, LateralRig::Cylinder { wall }) => {
                        let rw = match walls[wall].shape {
                            WallShape::CylinderInside { radius, .. } => radius,
                            _ => 0.0,
                        };
                        let fsum: f64 = world
                            .contact_records()
                            .iter()
                            .filter(|c| c.b == Other::Wall(wall as u32))
                            .map(|c| c.normal_force)
                            .sum();
                        let s = fsum / (2.0 * std::f64::consts::PI * rw * height);
                        m.lateral = [s, s];
                    }
                    _ => {}
                }
            }
        }
        m.cross_section = match self.rig.shape {
            LateralShape::Cylinder { .. } => std::f64::consts::PI * m.width[0] * m.width[0] / 4.0,
            LateralShape::Cuboid => m.width[0] * m.width[1],
        };
        if let LateralRig::Cylinder { wall } = self.rig.lateral
            && let WallShape::CylinderInside { radius, .. } = walls[wall].shape
        {
            // The platens press on the whole cell.
            m.cross_section = std::f64::consts::PI * radius * radius;
        }
        m.volume = m.cross_section * height;
        m.platens = [
            wall_normal_force(&walls[self.rig.bottom]) / m.cross_section,
            wall_normal_force(&walls[self.rig.top]) / m.cross_section,
        ];
        m
    }

    fn control_area(&self, world: &World) -> f64 {
        match self.rig.lateral {
            LateralRig::Cylinder { wall } => match world.walls[wall].shape {
                WallShape::CylinderInside { radius, .. } => std::f64::consts::PI * radius * radius,
                _ => 0.0,
            },
            _ => self.initial.volume / self.initial.height.max(f64::MIN_POSITIVE),
        }
    }

    /// Axial strain relative to `r` (compression positive).
    fn strain_from(r: &StrainReference, height: f64) -> f64 {
        (r.height - height) / r.height
    }

    /// Run at most `max_steps` steps. `extra` controllers (e.g. spin curbing) run after the
    /// procedure's own in every step; they must be checkpointed by the caller.
    pub fn advance(
        &mut self,
        world: &mut World,
        max_steps: u64,
        extra: &mut [&mut dyn Controller],
        sink: &mut dyn LabSink,
    ) -> Result<Progress, LabError> {
        if self.stage == Stage::Consolidated {
            self.start_shear(world);
        }
        // Measured again at each call in case the caller moved a platen between calls.
        self.gap = platen_gap(world, [self.rig.bottom, self.rig.top]);
        for _ in 0..max_steps {
            match self.stage {
                Stage::Done => return Ok(Progress::Done),
                Stage::Consolidated => return Ok(Progress::Consolidated),
                _ => {}
            }
            // The membrane correction follows the strain from the start, as the thesis's
            // `membrane_forces` (zdif/height) does.
            let h = self.gap;
            let eps_total = Self::strain_from(&self.initial, h);
            if let Some(m) = self.lateral.membrane_mut() {
                m.axial_strain = eps_total;
            }
            let r_area = self.control_area(world);
            {
                let mut ctl = LabControl {
                    lateral: &mut self.lateral,
                    rig: self.rig,
                    servo_on: self.servo_on,
                    platen_target: self.platen_target,
                    servo: self.config.consolidation.servo,
                    r_area,
                    height: h,
                };
                // The calm runs only while consolidating; with `calm_every = 0` it is not in
                // the list at all.
                let calm_every = match self.stage {
                    Stage::Consolidation => self.config.consolidation.calm_every,
                    _ => 0,
                };
                let mut calm = Calm::new(CalmMode::every(calm_every));
                let mut list: Vec<&mut dyn Controller> = Vec::with_capacity(2 + extra.len());
                list.push(&mut ctl);
                if calm_every > 0 {
                    list.push(&mut calm);
                }
                for e in extra.iter_mut() {
                    list.push(&mut **e);
                }
                world.step(&mut list)?;
            }
            // The engine leaves a crack's strain to us: a crack carries the shear strain at
            // the start of the step in which its bond broke (none in the first shear step).
            // `self.gap` is still the gap measured before this step.
            if let (Stage::Shear, Some(r)) = (self.stage, &self.reference)
                && world.step > self.stage_start + 1
            {
                let eps = Self::strain_from(r, self.gap);
                let now = world.step - 1;
                for c in world.cracks.iter_mut().rev().take_while(|c| c.step == now) {
                    c.axial_strain = Some(eps);
                }
            }
            // The one measurement of the platen gap per step: the walls moved in the
            // integration, and nothing moves them before the next step's forces.
            self.gap = platen_gap(world, [self.rig.bottom, self.rig.top]);
            let step = world.step;
            if step.is_multiple_of(self.config.output.history_interval) {
                let row = self.history_row(world);
                sink.history(&row);
            }
            match self.stage {
                Stage::Consolidation => {
                    if let Some(p) = self.consolidation_step(world)? {
                        return Ok(p);
                    }
                }
                Stage::Shear => {
                    if let Some(p) = self.shear_step(world, sink)? {
                        return Ok(p);
                    }
                }
                _ => {}
            }
        }
        Ok(match self.stage {
            Stage::Done => Progress::Done,
            Stage::Consolidated => Progress::Consolidated,
            _ => Progress::Running,
        })
    }

    fn consolidation_step(&mut self, world: &mut World) -> Result<Option<Progress>, LabError> {
        let c = self.config.consolidation;
        let elapsed = world.step - self.stage_start;
        if self.ramp_done && self.ramp_end.is_none() {
            let m = self.measure(world);
            self.ramp_end = Some(StrainReference {
                step: world.step,
                height: m.height,
                width: m.width,
                volume: m.volume,
            });
        }
        let check = match c.ramp {
            Ramp::Fixed => {
                if !self.ramp_done {
                    if elapsed.is_multiple_of(c.increment_steps) {
                        self.ramp += 1;
                        self.apply_ramp();
                    }
                    false
                } else {
                    elapsed.is_multiple_of(c.check_interval)
                }
            }
            Ramp::Adaptive {
                block_steps,
                stress_fraction,
                settle_steps,
            } => {
                if !self.ramp_done {
                    if (world.step - self.increment_start).is_multiple_of(block_steps) {
                        let m = self.measure(world);
                        while !self.ramp_done && self.increment_reached(&m, stress_fraction) {
                            self.ramp += 1;
                            self.apply_ramp();
                            self.increment_start = world.step;
                        }
                        if self.ramp_done {
                            self.settle_end = world.step + settle_steps;
                        }
                    }
                    false
                } else {
                    world.step >= self.settle_end
                        && (world.step - self.settle_end).is_multiple_of(c.check_interval)
                }
            }
        };
        if check {
            let m = self.measure(world);
            let szz = 0.5 * (m.platens[0] + m.platens[1]);
            let ok_z = ((szz - c.target.zz) / c.target.zz).abs() < c.tolerance;
            let ok_lat = self.lateral_within(&m, [c.target.xx, c.target.yy]);
            let ubf = world.unbalanced_force_ratio();
            if ok_z && ok_lat && ubf < c.unbalanced_force {
                self.reference = Some(StrainReference {
                    step: world.step,
                    height: m.height,
                    width: m.width,
                    volume: m.volume,
                });
                self.stage = Stage::Consolidated;
                self.servo_on = false;
                for w in [self.rig.bottom, self.rig.top] {
                    world.walls[w].velocity = DVec3::ZERO;
                }
                return Ok(Some(Progress::Consolidated));
            }
            self.check_flow(&m, ubf, world.step)?;
        }
        if elapsed >= c.max_steps {
            let m = self.measure(world);
            return Err(LabError::NotConverged {
                steps: elapsed,
                sigma_zz: 0.5 * (m.platens[0] + m.platens[1]),
                target_zz: c.target.zz,
                lateral: m.lateral[0],
                target_lateral: c.target.xx,
                ubf: world.unbalanced_force_ratio(),
                ubf_limit: c.unbalanced_force,
            });
        }
        Ok(None)
    }

    fn start_shear(&mut self, world: &mut World) {
        let r = self.reference.expect("consolidated implies a reference");
        self.stage = Stage::Shear;
        self.stage_start = world.step;
        self.servo_on = false;
        self.platen_speed = match self.config.shear.loading {
            Loading::PlatenSpeed(v) => v,
            Loading::StrainRate(e) => e * r.height / 2.0,
        };
        set_outward_speed(&mut world.walls[self.rig.bottom], -self.platen_speed);
        set_outward_speed(&mut world.walls[self.rig.top], -self.platen_speed);
    }

    fn shear_step(
        &mut self,
        world: &mut World,
        sink: &mut dyn LabSink,
    ) -> Result<Option<Progress>, LabError> {
        let r = self.reference.expect("shear implies a reference");
        let h = self.gap;
        let eps = Self::strain_from(&r, h);
        if let Loading::StrainRate(rate) = self.config.shear.loading {
            // A true strain rate: the closing speed follows the current height.
            self.platen_speed = rate * h / 2.0;
            set_outward_speed(&mut world.walls[self.rig.bottom], -self.platen_speed);
            set_outward_speed(&mut world.walls[self.rig.top], -self.platen_speed);
        }
        let snaps = &self.config.output.snapshot_strains;
        while self.next_snapshot < snaps.len() && eps >= snaps[self.next_snapshot] - 1e-12 {
            let snap = self.snapshot(world, eps);
            sink.snapshot(snap, world.to_checkpoint());
            self.next_snapshot += 1;
        }
        if eps >= self.config.shear.axial_strain - 1e-12 {
            self.stage = Stage::Done;
            if !world
                .step
                .is_multiple_of(self.config.output.history_interval)
            {
                let row = self.history_row(world);
                sink.history(&row);
            }
            for w in [self.rig.bottom, self.rig.top] {
                world.walls[w].velocity = DVec3::ZERO;
            }
            return Ok(Some(Progress::Done));
        }
        let elapsed = world.step - self.stage_start;
        if elapsed >= self.config.shear.max_steps {
            return Err(LabError::ShearStalled {
                steps: elapsed,
                strain: eps,
                target: self.config.shear.axial_strain,
            });
        }
        Ok(None)
    }

    /// A snapshot of the current state.
    pub fn snapshot(&self, world: &World, axial_strain: f64) -> Snapshot {
        let m = self.measure(world);
        Snapshot {
            step: world.step,
            time: world.time,
            axial_strain,
            pack: world.to_pack(),
            contacts: world.contact_records(),
            boundary: Boundary { lo: m.lo, hi: m.hi },
        }
    }

    /// Love–Weber stress of the interior: the specimen shrunk by two maximum radii on every
    /// side (docs/physics.md §9.1), Pa, compression positive.
    pub fn interior_stress(&self, world: &World, m: &Measure) -> [[f64; 3]; 3] {
        let t = 2.0 * self.r_max;
        let (zlo, zhi) = (m.lo[2] + t, m.hi[2] - t);
        let hz = (zhi - zlo).max(0.0);
        match self.rig.shape {
            LateralShape::Cylinder { centre } => {
                let r = (0.5 * m.width[0] - t).max(0.0);
                let inside = move |x: DVec3| {
                    x.z > zlo
                        && x.z < zhi
                        && (x.x - centre[0]).powi(2) + (x.y - centre[1]).powi(2) < r * r
                };
                world.stress_tensor(&inside, std::f64::consts::PI * r * r * hz)
            }
            LateralShape::Cuboid => {
                let (xl, xh, yl, yh) = (m.lo[0] + t, m.hi[0] - t, m.lo[1] + t, m.hi[1] - t);
                let inside = move |x: DVec3| {
                    x.z > zlo && x.z < zhi && x.x > xl && x.x < xh && x.y > yl && x.y < yh
                };
                world.stress_tensor(&inside, (xh - xl).max(0.0) * (yh - yl).max(0.0) * hz)
            }
        }
    }

    /// A history row for the current state.
    pub fn history_row(&self, world: &World) -> HistoryRow {
        let m = self.measure(world);
        let r = self.reference.unwrap_or(self.initial);
        let eps_a = Self::strain_from(&r, m.height);
        let exx = (r.width[0] - m.width[0]) / r.width[0];
        let eyy = (r.width[1] - m.width[1]) / r.width[1];
        let ev = (r.volume - m.volume) / r.volume;
        let szz = 0.5 * (m.platens[0] + m.platens[1]);
        let (sxa, sya) = match (self.lateral.membrane(), self.rig.lateral) {
            (Some(mem), _) => {
                let q = mem.requested_stress();
                match self.rig.shape {
                    LateralShape::Cylinder { .. } => (q[0], q[0]),
                    LateralShape::Cuboid => (q[0], q[2]),
                }
            }
            (None, LateralRig::Walls { .. }) => {
                let t = self.lateral.target();
                (t[0], t[1])
            }
            // Rigid wall: the lateral stress is whatever the wall carries.
            _ => (m.lateral[0], m.lateral[1]),
        };
        let sigma_bp = self
            .lateral
            .membrane()
            .map(|x| x.correction_stress())
            .unwrap_or(0.0);
        let sub = match (self.lateral.membrane(), self.config.membrane.correction_use) {
            (Some(_), CorrectionUse::DeviatorSubtraction) => sigma_bp,
            _ => 0.0,
        };
        let interior = self.interior_stress(world, &m);
        let mean = (szz + sxa + sya) / 3.0;
        let (intact, bt, bs) = world.bond_counts();
        let intact = intact as u64;
        let vz =
            (world.walls[self.rig.top].velocity.z - world.walls[self.rig.bottom].velocity.z).abs();
        let rate = if m.height > 0.0 { vz / m.height } else { 0.0 };
        HistoryRow {
            stage: match self.stage {
                Stage::Consolidation | Stage::Consolidated => StageName::Consolidation,
                Stage::Shear => StageName::Shear,
                Stage::Done => StageName::Done,
            },
            step: world.step,
            time: world.time,
            axial_strain: eps_a,
            strain_xx: exx,
            strain_yy: eyy,
            volumetric_strain: ev,
            sigma_zz_platens: szz,
            sigma_xx_applied: sxa,
            sigma_yy_applied: sya,
            sigma_xx_boundary: m.lateral[0],
            sigma_yy_boundary: m.lateral[1],
            sigma_xx_interior: interior[0][0],
            sigma_yy_interior: interior[1][1],
            sigma_zz_interior: interior[2][2],
            deviatoric_stress: szz - 0.5 * (sxa + sya) - sub,
            mean_stress: mean,
            membrane_stress: sigma_bp,
            porosity: 1.0 - self.solid_volume / m.volume,
            coordination_number: world.coordination_number(),
            sliding_fraction: world.sliding_fraction(),
            bonds_intact: intact,
            bonds_broken_tensile: bt,
            bonds_broken_shear: bs,
            inertial_number: inertial_number(rate, self.mean_diameter, self.density, mean),
            unbalanced_force_ratio: world.unbalanced_force_ratio(),
            kinetic_energy: world.kinetic_energy(),
        }
    }
}
