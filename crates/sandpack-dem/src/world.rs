//! The simulation world: particles, walls, persistent contacts and the time step.
//!
//! One step (physics.md §4, PFC central difference): (1) rebuild the Verlet neighbour list
//! if any particle moved more than half the skin since the last build; (2) contact forces
//! for every wall candidate and every neighbour pair, summed into the particles by blocks
//! of particles, one per thread, each particle's sum in a fixed order (gravity, pairs by
//! ascending partner index, walls; see `compute_forces`); (3) controllers (their kinetic
//! energy changes and force work go into the ledger); (4) local damping (§3.1), velocity
//! and position update; (5) move the walls. Reductions run over fixed-size chunks in a
//! fixed order, so results are bit-identical whatever the thread count.

use crate::bond::{self, BondKinematics, BondOutcome, BondParams, BondState};
use crate::error::DemError;
use crate::law::{self, PairConst};
use crate::model::{Elasticity, Material, SimParams, TimeStep};
use crate::particles::{FLAG_FIXED_SPIN, FLAG_FIXED_VEL, ParticleId, Particles};
use crate::rolling::{self, RollingKinematics, RollingParams, RollingState};
use crate::wall::{Wall, WallShape};
use glam::DVec3;
use rayon::prelude::*;
use sandpack_pack::{Crack, CrackMode};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Hook run at a fixed point of every step: after contact forces/torques are gathered into
/// `particles.force/torque` (gravity included), before local damping and integration.
/// A controller may add to `particles.force/torque`, zero spins and set `FLAG_FIXED_SPIN`,
/// and set wall positions and velocities. It must be deterministic.
pub trait Controller {
    fn after_forces(&mut self, world: &mut World);
}

pub(crate) const ACTIVE: u8 = 1;
pub(crate) const SLIDING: u8 = 2;
const CHUNK: usize = 1024;

/// History of one neighbour pair (A = the smaller id).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct PairSlot {
    pub a: u32,
    pub b: u32,
    /// Elastic shear force on B, world frame, N.
    pub shear: DVec3,
    /// Elastic normal force of the last step, N (0 when not touching).
    pub fn_: f64,
    pub flags: u8,
}

/// Per-step output of a pair: force on B and the torque direction −n × F_s, whose lever
/// arms la, lb (centre to contact point) give the torques on A and B. One cache line, so
/// the per-particle gather reads one line per contact.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(crate) struct PairOut {
    f: DVec3,
    tq: DVec3,
    la: f64,
    lb: f64,
}

/// Contact history that only bonded or rolling-resistant runs need.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Extra {
    pub prev_n: DVec3,
    pub rolling: RollingState,
    pub bond: Option<BondState>,
}

/// History of one wall–particle candidate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct WallSlot {
    pub wall: u32,
    pub p: u32,
    pub shear: DVec3,
    pub fn_: f64,
    /// Tangent normal stiffness of the last step, N/m.
    pub kn: f64,
    pub flags: u8,
    /// Contact normal of the last step (carries the rolling moment with the contact frame).
    pub prev_n: DVec3,
    /// Rolling history (only when the wall has rolling resistance).
    pub rolling: RollingState,
}

#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct WallOut {
    f: DVec3,
    t: DVec3,
}

/// Energy bookkeeping (J). `kinetic` and `elastic` refer to the time of the last force
/// evaluation; kinetic is the leap-frog product ½m v(t−½Δt)·v(t+½Δt), the quantity central
/// differences conserve for linear springs. Work terms are cumulative since the start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyLedger {
    pub kinetic: f64,
    pub elastic: f64,
    /// Work done by gravity on the particles.
    pub gravity_work: f64,
    /// Work done by the moving walls on the particles.
    pub wall_work: f64,
    /// Energy removed by Coulomb sliding.
    pub friction: f64,
    /// Energy removed by local (non-viscous) damping.
    pub local_damping: f64,
    /// Energy removed by contact dashpots.
    pub viscous_damping: f64,
    /// Energy released by bond breakage (elastic energy of the broken bond is not tracked
    /// separately; bond springs are not in `elastic`).
    #[serde(default)]
    pub reserved: f64,
    /// Kinetic energy removed by controllers that set velocities or spins directly (spin
    /// curbing, zeroed or fixed spins): Σ ½m(|v|² − |v'|²) + ½I(|ω|² − |ω'|²) over the
    /// changes they make, J.
    #[serde(default)]
    pub controller_kinetic: f64,
    /// Work done by the forces and torques controllers add (membrane, servo loads), J:
    /// ΔF·v(t−½Δt)·Δt per step, which for a constant force matches the leap-frog kinetic
    /// product ½m v(t−½Δt)·v(t+½Δt) exactly (first order in Δt for a varying one).
    #[serde(default)]
    pub external_work: f64,
}

impl EnergyLedger {
    /// kinetic + elastic + losses − work input: constant for an isolated system.
    pub fn total(&self) -> f64 {
        self.kinetic
            + self.elastic
            + self.friction
            + self.local_damping
            + self.viscous_damping
            + self.controller_kinetic
            - self.gravity_work
            - self.wall_work
            - self.external_work
    }
}

/// Critical step figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepReport {
    pub dt: f64,
    /// Critical step with the current (scaled) masses.
    pub critical: f64,
    /// Critical step without density scaling.
    pub critical_unscaled: f64,
    pub density_scaling: f64,
}

/// Private state: everything that must survive a checkpoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Core {
    pub next_id: u64,
    /// id → storage slot (u32::MAX when removed).
    pub id_to_index: Vec<u32>,
    pub slots: Vec<PairSlot>,
    pub pair_ids: Vec<[u64; 2]>,
    pub extras: Vec<Extra>,
    pub wslots: Vec<WallSlot>,
    /// (wall, particle id) of each wall slot.
    pub wall_ids: Vec<(u32, u64)>,
    /// Prefix sums of the slot count per particle (pair sides, then wall slots).
    pub csr_start: Vec<u32>,
    /// Unused since the force sums run by particle blocks; empty, kept for the layout.
    pub csr: Vec<u32>,
    pub pos_at_build: Vec<DVec3>,
    pub radius_at_build: Vec<f64>,
    pub wall_at_build: Vec<(DVec3, f64)>,
    pub growth_max: f64,
    pub disp_max: f64,
    pub rebuild_needed: bool,
    pub rebuilds: u64,
    pub skin_used: f64,
    pub rolling: Vec<((u16, u16), RollingParams)>,
    /// Pair slots carry `Extra` history (rolling resistance or bonds were asked for). Kept
    /// as a flag, not inferred from `extras`, because a request made while there are no
    /// slots (before the first step, or a dilute state) must survive every rebuild.
    pub extras_wanted: bool,
    /// Rolling resistance of ball–wall contacts per wall index (sorted by wall). Walls carry
    /// no material id, so the rule is set per wall rather than per material pair.
    pub wall_rolling: Vec<(u32, RollingParams)>,
    pub ledger: EnergyLedger,
    pub pending_gravity: f64,
    pub pending_wall: f64,
    pub broken_tensile: u64,
    pub broken_shear: u64,
    pub dt_valid: bool,
    /// The time-step rule `dt` was computed from (a change forces a recomputation).
    pub dt_source: Option<TimeStep>,
}

/// Wall-clock seconds spent per stage since the world was made (not checkpointed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub rebuild: f64,
    pub contacts: f64,
    pub gather: f64,
    pub controllers: f64,
    pub integrate: f64,
}

/// Buffers rebuilt every step (not part of the state).
#[derive(Default)]
pub(crate) struct Scratch {
    pub plan: Plan,
    pub bufs: Vec<BlockBuf>,
    /// Contact energies of this step (elastic, friction, viscous) per particle, each pair's
    /// on its lower particle (in slot order that index only grows, so the writes stream).
    pub pe: Vec<[f64; 3]>,
    pub pesum: Vec<[f64; 3]>,
    pub wout: Vec<WallOut>,
    pub table: Vec<PairConst>,
    pub wtable: Vec<PairConst>,
    pub rtable: Vec<Option<RollingParams>>,
    /// Rolling parameters per wall index.
    pub wrtable: Vec<Option<RollingParams>>,
    pub iacc: Vec<IntAcc>,
    /// Velocities, spins, forces and torques before the controllers ran (forces and torques
    /// become the controllers' additions), only when there are controllers.
    pub ctl_v: Vec<DVec3>,
    pub ctl_w: Vec<DVec3>,
    pub ctl_f: Vec<DVec3>,
    pub ctl_t: Vec<DVec3>,
    pub wacc: Vec<ChunkAcc>,
    pub times: StageTimes,
}

/// Read-only particle arrays for the contact kernel (force and torque stay writable).
struct Ctx<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    spin: &'a [DVec3],
    radius: &'a [f64],
    mass: &'a [f64],
    inertia: &'a [f64],
    material: &'a [u16],
}

#[derive(Debug, Default, Clone)]
pub(crate) struct ChunkAcc {
    elastic: f64,
    friction: f64,
    viscous: f64,
    /// Work the walls will do on the particles during this step's wall motion.
    wall_work: f64,
}

#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct IntAcc {
    kinetic: f64,
    damping: f64,
    gravity: f64,
    external: f64,
    disp2: f64,
    bad: Option<(usize, &'static str)>,
}

/// The simulation.
pub struct World {
    pub particles: Particles,
    pub walls: Vec<Wall>,
    /// Materials, re-read every step (friction may be changed after packing).
    pub materials: Vec<Material>,
    pub params: SimParams,
    pub time: f64,
    pub step: u64,
    /// Current time step, s (set at the first step).
    pub dt: f64,
    /// Cracks, appended on bond breakage in slot order within a step.
    pub cracks: Vec<Crack>,
    /// Set by procedures; copied into crack records.
    pub axial_strain_tag: Option<f64>,
    pub(crate) core: Core,
    pub(crate) scratch: Scratch,
    pool: Option<Arc<rayon::ThreadPool>>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("particles", &self.particles.len())
            .field("walls", &self.walls.len())
            .field("step", &self.step)
            .field("time", &self.time)
            .field("dt", &self.dt)
            .finish()
    }
}

fn make_pool(threads: Option<usize>) -> Result<Option<Arc<rayon::ThreadPool>>, DemError> {
    match threads {
        None => Ok(None),
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map(|p| Some(Arc::new(p)))
            .map_err(|e| DemError::ThreadPool {
                threads: t,
                reason: e.to_string(),
            }),
    }
}

#[inline(always)]
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[inline(always)]
fn damp(f: DVec3, v: DVec3, alpha: f64) -> DVec3 {
    DVec3::new(
        f.x - alpha * f.x.abs() * sgn(v.x),
        f.y - alpha * f.y.abs() * sgn(v.y),
        f.z - alpha * f.z.abs() * sgn(v.z),
    )
}

impl World {
    pub fn new(params: SimParams) -> Result<World, DemError> {
        params.validate()?;
        let pool = make_pool(params.threads)?;
        Ok(World {
            particles: Particles::default(),
            walls: Vec::new(),
            materials: Vec::new(),
            params,
            time: 0.0,
            step: 0,
            dt: 0.0,
            cracks: Vec::new(),
            axial_strain_tag: None,
            core: Core {
                rebuild_needed: true,
                ..Core::default()
            },
            scratch: Scratch::default(),
            pool,
        })
    }

    fn check_elasticity(&self, e: &Elasticity, field: &'static str) -> Result<(), DemError> {
        e.validate()?;
        let lin = matches!(e, Elasticity::Linear { .. });
        if lin != self.params.law.wants_linear() {
            return Err(DemError::ElasticityMismatch {
                field,
                found: e.kind_name(),
                law: self.params.law.name(),
            });
        }
        Ok(())
    }

    pub fn add_material(&mut self, m: Material) -> Result<u16, DemError> {
        m.validate()?;
        self.check_elasticity(&m.elasticity, "material.elasticity")?;
        if self.materials.len() >= u16::MAX as usize {
            return Err(DemError::OutOfRange {
                field: "materials",
                value: self.materials.len() as f64,
                allowed: "< 65535 materials",
            });
        }
        self.materials.push(m);
        self.core.dt_valid = false;
        Ok((self.materials.len() - 1) as u16)
    }

    pub fn add_particle(
        &mut self,
        pos: DVec3,
        radius: f64,
        material: u16,
    ) -> Result<ParticleId, DemError> {
        for (f, v) in [("pos.x", pos.x), ("pos.y", pos.y), ("pos.z", pos.z)] {
            if !v.is_finite() {
                return Err(DemError::NotFinite { field: f, value: v });
            }
        }
        crate::model::positive("radius", radius)?;
        let Some(mat) = self.materials.get(material as usize) else {
            return Err(DemError::UnknownMaterial {
                field: "material",
                value: material,
                count: self.materials.len(),
            });
        };
        if self.particles.len() >= (u32::MAX >> 2) as usize {
            return Err(DemError::OutOfRange {
                field: "particles",
                value: self.particles.len() as f64,
                allowed: "< 2^30 particles",
            });
        }
        let m = mat.density * 4.0 / 3.0
            * std::f64::consts::PI
            * radius.powi(3)
            * self.params.density_scaling;
        let id = self.core.next_id;
        self.core.next_id += 1;
        self.core.id_to_index.push(self.particles.len() as u32);
        self.particles.push(id, pos, radius, m, material);
        self.core.rebuild_needed = true;
        self.core.dt_valid = false;
        Ok(id)
    }

    /// Remove particles by id (unknown ids are ignored); their contacts go with them.
    pub fn remove_particles(&mut self, ids: &[ParticleId]) {
        let mut keep = vec![true; self.particles.len()];
        let mut any = false;
        for &id in ids {
            if let Some(i) = self.index_of(id) {
                keep[i] = false;
                any = true;
            }
        }
        if !any {
            return;
        }
        for (i, &k) in keep.iter().enumerate() {
            if !k {
                let id = self.particles.id[i];
                self.core.id_to_index[id as usize] = u32::MAX;
            }
        }
        self.particles.retain(&keep);
        for (i, &id) in self.particles.id.iter().enumerate() {
            self.core.id_to_index[id as usize] = i as u32;
        }
        self.core.dt_valid = false;
        // Slot indices are stale now: rebuild at once so measurements stay valid.
        self.rebuild(0.0);
    }

    pub fn add_wall(&mut self, mut w: Wall) -> Result<usize, DemError> {
        w.validate()?;
        self.check_elasticity(&w.elasticity, "wall.elasticity")?;
        w.force = DVec3::ZERO;
        w.contact_count = 0;
        w.stiffness_sum = 0.0;
        self.walls.push(w);
        self.core.rebuild_needed = true;
        Ok(self.walls.len() - 1)
    }

    /// Change a radius (radius expansion); mass and inertia follow.
    pub fn set_radius(&mut self, index: usize, r: f64) -> Result<(), DemError> {
        crate::model::positive("radius", r)?;
        if index >= self.particles.len() {
            return Err(DemError::OutOfRange {
                field: "index",
                value: index as f64,
                allowed: "< number of particles",
            });
        }
        let mat = &self.materials[self.particles.material[index] as usize];
        let m = mat.density * 4.0 / 3.0
            * std::f64::consts::PI
            * r.powi(3)
            * self.params.density_scaling;
        self.particles.radius[index] = r;
        self.particles.mass[index] = m;
        self.particles.inertia[index] = 0.4 * m * r * r;
        if let Some(&r0) = self.core.radius_at_build.get(index) {
            self.core.growth_max = self.core.growth_max.max(r - r0);
        }
        self.core.dt_valid = false;
        Ok(())
    }

    pub fn index_of(&self, id: ParticleId) -> Option<usize> {
        match self.core.id_to_index.get(id as usize) {
            Some(&i) if i != u32::MAX => Some(i as usize),
            _ => None,
        }
    }

    /// Rolling resistance for contacts between materials `mat_a` and `mat_b` (None = off).
    pub fn set_rolling(&mut self, mat_a: u16, mat_b: u16, p: Option<RollingParams>) {
        let key = (mat_a.min(mat_b), mat_a.max(mat_b));
        self.core.rolling.retain(|(k, _)| *k != key);
        if let Some(p) = p {
            self.core.rolling.push((key, p));
            self.core.rolling.sort_by_key(|(k, _)| *k);
            self.enable_extras();
        }
        self.core.dt_valid = false;
    }

    /// Rolling resistance (physics.md §6.2) for every ball in contact with wall `wall`
    /// (None = off), with R* = R_ball and the wall's rotational inertia infinite. The law
    /// uses the contact's own shear stiffness, as for sphere–sphere contacts.
    pub fn set_wall_rolling(
        &mut self,
        wall: usize,
        p: Option<RollingParams>,
    ) -> Result<(), DemError> {
        if wall >= self.walls.len() {
            return Err(DemError::OutOfRange {
                field: "wall",
                value: wall as f64,
                allowed: "< number of walls",
            });
        }
        if let Some(rp) = &p {
            rp.validate().map_err(|e| match e {
                rolling::RollingParamError::OutOfRange {
                    field,
                    value,
                    allowed,
                } => DemError::OutOfRange {
                    field,
                    value,
                    allowed,
                },
            })?;
        }
        let key = wall as u32;
        self.core.wall_rolling.retain(|(k, _)| *k != key);
        if let Some(rp) = p {
            self.core.wall_rolling.push((key, rp));
            self.core.wall_rolling.sort_by_key(|(k, _)| *k);
        }
        self.core.dt_valid = false;
        Ok(())
    }

    fn enable_extras(&mut self) {
        self.core.extras_wanted = true;
        self.ensure_extras();
    }

    /// Whether pair slots carry rolling/bond history.
    pub fn extras_wanted(&self) -> bool {
        self.core.extras_wanted
    }

    /// Gives every pair slot its `Extra` when they are wanted (fresh history, normal from
    /// the current positions); a no-op when they already match the slots.
    fn ensure_extras(&mut self) {
        if !self.core.extras_wanted || self.core.extras.len() == self.core.slots.len() {
            return;
        }
        let pos = &self.particles.pos;
        self.core.extras = self
            .core
            .slots
            .iter()
            .map(|s| Extra {
                prev_n: (pos[s.b as usize] - pos[s.a as usize]).normalize_or_zero(),
                ..Extra::default()
            })
            .collect();
    }

    /// Bond every particle pair in contact or with a surface gap ≤ `gap_tolerance`
    /// (physics.md §5). Returns the number of bonds created.
    pub fn install_bonds(&mut self, params: BondParams, gap_tolerance: f64) -> usize {
        let gap_tolerance = gap_tolerance.max(0.0);
        let extra = (gap_tolerance - self.effective_skin()).max(0.0) * 1.01;
        self.rebuild(extra);
        self.enable_extras();
        let mut count = 0;
        // Bond stiffness enters the critical step.
        self.core.dt_valid = false;
        let p = &self.particles;
        for (s, ex) in self.core.slots.iter().zip(self.core.extras.iter_mut()) {
            let (a, b) = (s.a as usize, s.b as usize);
            let d = (p.pos[b] - p.pos[a]).length();
            let gap = d - p.radius[a] - p.radius[b];
            if gap <= gap_tolerance && ex.bond.is_none() {
                ex.bond = Some(bond::bond_new(params, p.radius[a], p.radius[b]));
                ex.prev_n = (p.pos[b] - p.pos[a]) / d;
                count += 1;
            }
        }
        count
    }

    /// (intact, broken in tension, broken in shear).
    pub fn bond_counts(&self) -> (usize, u64, u64) {
        let intact = self.core.extras.iter().filter(|e| e.bond.is_some()).count();
        (intact, self.core.broken_tensile, self.core.broken_shear)
    }

    pub(crate) fn effective_skin(&self) -> f64 {
        if self.params.skin > 0.0 {
            self.params.skin
        } else {
            0.5 * self
                .particles
                .radius
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .min(1e300)
        }
    }

    /// Critical time step with the current masses (physics.md §2.3).
    ///
    /// Contacts: the Rayleigh step of the smallest sphere of each material for the Hertz
    /// laws; √(m/k) of the lightest sphere of each material against its own stiffness
    /// max(kn, ks) for the linear law (the contact stiffness of two such balls in series is
    /// half of it).
    ///
    /// Rolling springs (k_r = f·k_s·R*² ≤ f·k_s·R², I = 0.4 m R²): a material with rolling
    /// resistance of stiffness factor f (any pair it belongs to, or any wall) gets
    /// Δt_mat·min(1, √(0.4/f)).
    ///
    /// Parallel bonds (PFC per-ball rule, §2.3 and §5.1): ball i with bonds b has
    /// k_tran = Σ_b (k̄ⁿA + k̄ˢA) and k_rot = Σ_b (k̄ⁿI + k̄ˢJ + k̄ˢA R_i²) (the last term is
    /// the shear spring acting at the lever arm R_i). The bond acts in parallel with the
    /// contact, so the squared frequencies add:
    /// Δt_i = min(1/√(Δt_mat⁻² + k_tran/m_i), 1/√(Δt_mat⁻² + k_rot/I_i)).
    ///
    /// Infinite when there are no particles.
    pub fn critical_dt(&self) -> f64 {
        self.critical_dt_with(self.params.density_scaling)
    }

    fn critical_dt_with(&self, scaling: f64) -> f64 {
        let nm = self.materials.len();
        let mut rmin = vec![f64::INFINITY; nm];
        let mut mmin = vec![f64::INFINITY; nm];
        let p = &self.particles;
        for i in 0..p.len() {
            let m = p.material[i] as usize;
            rmin[m] = rmin[m].min(p.radius[i]);
            mmin[m] = mmin[m].min(p.mass[i] / self.params.density_scaling * scaling);
        }
        // Largest rolling stiffness factor per material.
        let mut froll = vec![0.0f64; nm];
        for &((a, b), rp) in &self.core.rolling {
            for m in [a as usize, b as usize] {
                if m < nm {
                    froll[m] = froll[m].max(rp.stiffness_factor);
                }
            }
        }
        for &(w, rp) in &self.core.wall_rolling {
            if (w as usize) < self.walls.len() {
                for f in froll.iter_mut() {
                    *f = f.max(rp.stiffness_factor);
                }
            }
        }
        let mut dt_mat = vec![f64::INFINITY; nm];
        let mut dt = f64::INFINITY;
        for (k, mat) in self.materials.iter().enumerate() {
            if !rmin[k].is_finite() {
                continue;
            }
            let d = match mat.elasticity {
                Elasticity::Linear { kn, ks } => (mmin[k] / kn.max(ks)).sqrt(),
                Elasticity::Hertz {
                    shear_modulus,
                    poisson,
                } => {
                    std::f64::consts::PI * rmin[k] * (mat.density * scaling / shear_modulus).sqrt()
                        / (0.1631 * poisson + 0.8766)
                }
            };
            let d = if froll[k] > 0.4 {
                d * (0.4 / froll[k]).sqrt()
            } else {
                d
            };
            dt_mat[k] = d;
            dt = dt.min(d);
        }
        if self.core.extras.len() == self.core.slots.len()
            && self.core.extras.iter().any(|e| e.bond.is_some())
        {
            let n = p.len();
            let mut kt = vec![0.0f64; n];
            let mut kr = vec![0.0f64; n];
            for (s, e) in self.core.slots.iter().zip(self.core.extras.iter()) {
                let Some(b) = &e.bond else { continue };
                let k = b.stiffness();
                let (ia, ib) = (s.a as usize, s.b as usize);
                if ia >= n || ib >= n {
                    continue;
                }
                let tran = k.normal + k.shear;
                let rot = k.bending + k.twisting;
                kt[ia] += tran;
                kt[ib] += tran;
                kr[ia] += rot + k.shear * p.radius[ia] * p.radius[ia];
                kr[ib] += rot + k.shear * p.radius[ib] * p.radius[ib];
            }
            let to_scaled = scaling / self.params.density_scaling;
            for i in 0..n {
                if kt[i] <= 0.0 && kr[i] <= 0.0 {
                    continue;
                }
                let d0 = dt_mat[p.material[i] as usize];
                let w0 = if d0.is_finite() { 1.0 / (d0 * d0) } else { 0.0 };
                let m = p.mass[i] * to_scaled;
                let inertia = p.inertia[i] * to_scaled;
                let dt_t = 1.0 / (w0 + kt[i] / m).sqrt();
                let dt_r = 1.0 / (w0 + kr[i] / inertia).sqrt();
                dt = dt.min(dt_t).min(dt_r);
            }
        }
        dt
    }

    pub fn time_step_report(&self) -> TimeStepReport {
        TimeStepReport {
            dt: self.dt,
            critical: self.critical_dt(),
            critical_unscaled: self.critical_dt_with(1.0),
            density_scaling: self.params.density_scaling,
        }
    }

    fn prepare(&mut self) -> Result<(), DemError> {
        // Materials and walls are public: re-validate and rebuild the pair tables each step
        // (a few dozen entries).
        for m in &self.materials {
            m.validate()?;
            self.check_elasticity(&m.elasticity, "material.elasticity")?;
        }
        for w in &self.walls {
            w.validate()?;
            self.check_elasticity(&w.elasticity, "wall.elasticity")?;
        }
        let nm = self.materials.len();
        let law = self.params.law;
        let visc = self.params.viscous;
        let sc = &mut self.scratch;
        sc.table.clear();
        sc.rtable.clear();
        for a in 0..nm {
            for b in 0..nm {
                let (ma, mb) = (&self.materials[a], &self.materials[b]);
                sc.table.push(law::pair_const(
                    &law,
                    &visc,
                    &ma.elasticity,
                    &mb.elasticity,
                    ma.friction,
                    mb.friction,
                    false,
                ));
                let key = ((a.min(b)) as u16, (a.max(b)) as u16);
                sc.rtable.push(
                    self.core
                        .rolling
                        .iter()
                        .find(|(k, _)| *k == key)
                        .map(|(_, p)| *p),
                );
            }
        }
        sc.wrtable.clear();
        sc.wrtable.resize(self.walls.len(), None);
        for &(k, rp) in &self.core.wall_rolling {
            if let Some(e) = sc.wrtable.get_mut(k as usize) {
                *e = Some(rp);
            }
        }
        sc.wtable.clear();
        for w in &self.walls {
            for m in &self.materials {
                sc.wtable.push(law::pair_const(
                    &law,
                    &visc,
                    &m.elasticity,
                    &w.elasticity,
                    m.friction,
                    w.friction,
                    true,
                ));
            }
        }
        if !self.core.dt_valid
            || self.dt <= 0.0
            || self.core.dt_source != Some(self.params.time_step)
        {
            let crit = self.critical_dt();
            self.dt = match self.params.time_step {
                TimeStep::Auto { safety } => {
                    if crit.is_finite() {
                        safety * crit
                    } else {
                        1e-6
                    }
                }
                TimeStep::Fixed { dt, allow_unstable } => {
                    if dt > crit && !allow_unstable {
                        return Err(DemError::UnstableTimeStep { dt, limit: crit });
                    }
                    dt
                }
            };
            self.core.dt_valid = true;
            self.core.dt_source = Some(self.params.time_step);
        }
        Ok(())
    }

    fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }

    /// One time step.
    pub fn step(&mut self, controllers: &mut [&mut dyn Controller]) -> Result<(), DemError> {
        self.params.validate()?;
        self.prepare()?;
        let t0 = std::time::Instant::now();
        if self.core.rebuild_needed {
            self.rebuild(0.0);
        }
        self.ensure_extras();
        let t1 = std::time::Instant::now();
        let pool = self.pool.clone();
        let run = |w: &mut World| w.compute_forces();
        let tg = match &pool {
            Some(p) => p.install(|| run(self)),
            None => run(self),
        };
        let t2 = std::time::Instant::now();
        let watch = !controllers.is_empty();
        let n_before = self.particles.len();
        if watch {
            let (p, sc) = (&self.particles, &mut self.scratch);
            for (dst, src) in [
                (&mut sc.ctl_v, &p.vel),
                (&mut sc.ctl_w, &p.spin),
                (&mut sc.ctl_f, &p.force),
                (&mut sc.ctl_t, &p.torque),
            ] {
                dst.clear();
                dst.extend_from_slice(src);
            }
        }
        for c in controllers.iter_mut() {
            c.after_forces(self);
        }
        // A controller that removed or added particles leaves nothing to compare with.
        let external = watch && self.particles.len() == n_before;
        if external {
            let (p, sc) = (&self.particles, &mut self.scratch);
            let mut removed = 0.0;
            for i in 0..p.len() {
                let (v0, v1) = (sc.ctl_v[i], p.vel[i]);
                let (w0, w1) = (sc.ctl_w[i], p.spin[i]);
                removed += 0.5
                    * (p.mass[i] * (v0.length_squared() - v1.length_squared())
                        + p.inertia[i] * (w0.length_squared() - w1.length_squared()));
                sc.ctl_f[i] = p.force[i] - sc.ctl_f[i];
                sc.ctl_t[i] = p.torque[i] - sc.ctl_t[i];
            }
            self.core.ledger.controller_kinetic += removed;
        }
        let t3 = std::time::Instant::now();
        let res = match &pool {
            Some(p) => p.install(|| self.integrate(external)),
            None => self.integrate(external),
        };
        let t4 = std::time::Instant::now();
        let st = &mut self.scratch.times;
        st.rebuild += (t1 - t0).as_secs_f64();
        st.contacts += (tg - t1).as_secs_f64();
        st.gather += (t2 - tg).as_secs_f64();
        st.controllers += (t3 - t2).as_secs_f64();
        st.integrate += (t4 - t3).as_secs_f64();
        res?;
        self.after_step();
        Ok(())
    }

    pub fn run(
        &mut self,
        steps: u64,
        controllers: &mut [&mut dyn Controller],
    ) -> Result<(), DemError> {
        for _ in 0..steps {
            self.step(controllers)?;
        }
        Ok(())
    }

    /// Computes contact forces and sums them into the particles; returns when the second
    /// phase (cross-block pairs and walls) started.
    ///
    /// The particles are split into contiguous blocks, one per thread, balanced on pair
    /// slots (after the spatial reorder most pairs lie inside a block). A block owns the
    /// pair slots whose lower particle index it holds and sums them straight into its own
    /// particles. A pair reaching into a later block (a cross pair) is computed by the block
    /// holding its upper particle, before its own pairs, on a copy of the pair's history;
    /// the lower particle receives it in phase 2 from that copy, which is also written back.
    /// Every particle's sum therefore runs: gravity, pairs in ascending partner index, walls
    /// in wall-slot order — the order a single block gives — so the bits do not depend on
    /// the number of threads. Contact energies are summed on the lower particle of each pair
    /// (own pairs in phase 1, cross pairs in phase 2, so ascending partner again), then over
    /// fixed particle chunks in chunk order.
    fn compute_forces(&mut self) -> std::time::Instant {
        let n = self.particles.len();
        let dt = self.dt;
        let nm = self.materials.len();
        let step = self.step;
        let time = self.time;
        let tag = self.axial_strain_tag;
        // Commit the work of the previous step's motion (it brought the state to now).
        self.core.ledger.gravity_work += self.core.pending_gravity;
        self.core.ledger.wall_work += self.core.pending_wall;
        self.core.pending_gravity = 0.0;
        self.core.pending_wall = 0.0;

        let threads = rayon::current_num_threads().max(1);
        let has_extras = self.core.extras_wanted;
        debug_assert!(!has_extras || self.core.extras.len() == self.core.slots.len());
        let key = (
            self.core.rebuilds,
            threads,
            n,
            self.core.slots.len(),
            self.core.wslots.len(),
        );
        if self.scratch.plan.key != Some(key) {
            self.scratch.plan = Plan::new(&self.core.slots, &self.core.wslots, n, threads);
            self.scratch.plan.key = Some(key);
        }
        let sc = &mut self.scratch;
        let nb = sc.plan.pb.len() - 1;
        sc.bufs.resize_with(nb, BlockBuf::default);
        sc.wout.resize(self.core.wslots.len(), WallOut::default());
        sc.pe.resize(n, [0.0; 3]);
        let parts = &mut self.particles;
        let force = &mut parts.force;
        let torque = &mut parts.torque;
        let p = Ctx {
            pos: &parts.pos,
            vel: &parts.vel,
            spin: &parts.spin,
            radius: &parts.radius,
            mass: &parts.mass,
            inertia: &parts.inertia,
            material: &parts.material,
        };
        let g = self.params.gravity;
        let inv_scale = 1.0 / self.params.density_scaling;
        let table = &sc.table;
        let rtable = &sc.rtable;
        let core = &mut self.core;

        // Wall contacts first: they are summed last into each particle, in phase 2.
        let walls = &self.walls;
        let wtable = &sc.wtable;
        let wrtable = &sc.wrtable;
        let wbody = |ws: &mut [WallSlot], outs: &mut [WallOut]| {
            let mut acc = ChunkAcc::default();
            for k in 0..ws.len() {
                let s = &mut ws[k];
                let w = &walls[s.wall as usize];
                let i = s.p as usize;
                let x = p.pos[i];
                let r = p.radius[i];
                let geo = w.distance(x).filter(|&(dist, _)| dist > -r && dist < r);
                let Some((dist, nrm)) = geo else {
                    if s.flags != 0 {
                        s.flags = 0;
                        s.shear = DVec3::ZERO;
                        s.fn_ = 0.0;
                        s.kn = 0.0;
                        s.rolling = RollingState::default();
                    }
                    outs[k] = WallOut::default();
                    continue;
                };
                let delta = r - dist;
                if s.flags & ACTIVE == 0 {
                    s.shear = DVec3::ZERO;
                    s.rolling = RollingState::default();
                    s.prev_n = nrm;
                }
                let lb = r - 0.5 * delta;
                let wi = p.spin[i];
                let vw = w.surface_velocity(nrm);
                let v = (p.vel[i] - wi.cross(nrm) * lb) - vw;
                let twist = 0.5 * wi.dot(nrm) * dt;
                let fs_rot = law::rotate_shear(s.shear, nrm, twist);
                let c = &wtable[s.wall as usize * nm + p.material[i] as usize];
                let o = law::contact_force(c, delta, r, p.mass[i], nrm, v, fs_rot, dt);
                s.shear = o.fs;
                s.fn_ = o.fn_elastic;
                s.kn = o.kn;
                s.flags = if o.sliding { ACTIVE | SLIDING } else { ACTIVE };
                let f = nrm * o.fn_total + o.fs_total;
                acc.wall_work += f.dot(vw) * dt;
                let mut t = -nrm.cross(o.fs_total) * lb;
                // The wall is side A (normal wall → ball) and does not spin.
                if let Some(Some(rp)) = wrtable.get(s.wall as usize) {
                    let kin = RollingKinematics {
                        normal: nrm,
                        prev_normal: s.prev_n,
                        rel_spin: wi,
                        r_eff: r,
                        normal_force: o.fn_elastic.max(0.0),
                        ks: o.ks,
                        inertia_eff: rolling::rolling_inertia(
                            f64::INFINITY,
                            f64::INFINITY,
                            r,
                            p.inertia[i],
                            p.mass[i],
                            r,
                        ),
                        dt,
                    };
                    t += rolling::rolling_update(&mut s.rolling, rp, &kin);
                }
                s.prev_n = nrm;
                outs[k] = WallOut { f, t };
                acc.elastic += o.elastic_energy;
                acc.friction += o.friction_loss;
                acc.viscous += o.viscous_loss;
            }
            acc
        };
        core.wslots
            .par_chunks_mut(CHUNK)
            .zip(sc.wout.par_chunks_mut(CHUNK))
            .map(|(s, o)| wbody(s, o))
            .collect_into_vec(&mut sc.wacc);

        let kern = Kern {
            p: &p,
            table,
            rtable,
            nm,
            dt,
            has_extras,
        };

        // Copies of the cross pairs' history for the blocks that compute them.
        {
            let slots = &core.slots;
            let extras = &core.extras;
            sc.bufs
                .par_iter_mut()
                .zip(sc.plan.xin.par_iter())
                .for_each(|(b, xin)| {
                    b.xs.clear();
                    b.xs.extend(xin.iter().map(|&k| slots[k as usize]));
                    b.xe.clear();
                    if has_extras {
                        b.xe.extend(xin.iter().map(|&k| extras[k as usize]));
                    }
                    b.xo.resize(xin.len(), PairOut::default());
                    b.xen.resize(xin.len(), [0.0; 3]);
                    b.xt.resize(xin.len(), false);
                    b.act.resize(CHUNK, [0; 2]);
                    b.xm.resize(if has_extras { xin.len() } else { 0 }, DVec3::ZERO);
                    b.outs.resize(CHUNK, PairOut::default());
                    b.mouts
                        .resize(if has_extras { CHUNK } else { 0 }, DVec3::ZERO);
                    b.cracks.clear();
                });
        }

        // Phase 1: per block, gravity, then the cross pairs it computes (upper side), then
        // its own pairs (both sides).
        let plan = &sc.plan;
        let zero_bounds = vec![0usize; nb + 1];
        {
            let fs = split_by(&mut force[..], &plan.pb);
            let ts = split_by(&mut torque[..], &plan.pb);
            let pes = split_by(&mut sc.pe[..], &plan.pb);
            let ss = split_by(&mut core.slots[..], &plan.sb);
            let es = if has_extras {
                split_by(&mut core.extras[..], &plan.sb)
            } else {
                split_by(&mut [][..], &zero_bounds)
            };
            fs.into_par_iter()
                .zip(ts)
                .zip(pes)
                .zip(ss)
                .zip(es)
                .zip(sc.bufs.par_iter_mut())
                .enumerate()
                .for_each(|(b, (((((fo, to), pe), sl), ex), buf))| {
                    let p0 = plan.pb[b];
                    let p1 = plan.pb[b + 1];
                    let s0 = plan.sb[b];
                    for k in 0..fo.len() {
                        fo[k] = g * (p.mass[p0 + k] * inv_scale);
                        to[k] = DVec3::ZERO;
                        pe[k] = [0.0; 3];
                    }
                    let mut dummy = Extra::default();
                    for q in 0..buf.xs.len() {
                        let s = &mut buf.xs[q];
                        let b_is_hi = s.b > s.a;
                        let hi = s.a.max(s.b) as usize - p0;
                        let e = if has_extras {
                            &mut buf.xe[q]
                        } else {
                            &mut dummy
                        };
                        buf.xen[q] = [0.0; 3];
                        let Some((o, m, cr)) = kern.pair(s, e, &mut buf.xen[q]) else {
                            buf.xt[q] = false;
                            continue;
                        };
                        buf.xt[q] = true;
                        if let Some((mode, ns, ss)) = cr {
                            buf.cracks.push((plan.xin[b][q], mode, ns, ss));
                        }
                        if b_is_hi {
                            side_b(&mut fo[hi], &mut to[hi], &o, m, has_extras);
                        } else {
                            side_a(&mut fo[hi], &mut to[hi], &o, m, has_extras);
                        }
                        buf.xo[q] = o;
                        if has_extras {
                            buf.xm[q] = m;
                        }
                    }
                    // Own slots come in ascending lower index: sum each particle's run of
                    // energies in registers and store it when the run ends.
                    let mut run_lo = usize::MAX;
                    let mut run = [0.0f64; 3];
                    for (c, chunk) in sl.chunks_mut(CHUNK).enumerate() {
                        let base = c * CHUNK;
                        // Only touching pairs are summed (a pair out of reach adds nothing),
                        // so their outputs are packed with the particle indices.
                        let mut na = 0;
                        for k in 0..chunk.len() {
                            let s = &mut chunk[k];
                            let hi = s.a.max(s.b) as usize;
                            if hi >= p1 {
                                continue;
                            }
                            let e = if has_extras {
                                &mut ex[base + k]
                            } else {
                                &mut dummy
                            };
                            let lo = s.a.min(s.b) as usize - p0;
                            if lo != run_lo {
                                if run_lo != usize::MAX {
                                    pe[run_lo] = run;
                                }
                                run_lo = lo;
                                run = [0.0; 3];
                            }
                            let Some((o, m, cr)) = kern.pair(s, e, &mut run) else {
                                continue;
                            };
                            if let Some((mode, ns, ss)) = cr {
                                buf.cracks.push(((s0 + base + k) as u32, mode, ns, ss));
                            }
                            buf.outs[na] = o;
                            buf.act[na] = [s.a, s.b];
                            if has_extras {
                                buf.mouts[na] = m;
                            }
                            na += 1;
                        }
                        for ((o, ij), q) in buf.outs[..na].iter().zip(&buf.act[..na]).zip(0..) {
                            let (i, j) = (ij[0] as usize, ij[1] as usize);
                            let m = if has_extras {
                                buf.mouts[q]
                            } else {
                                DVec3::ZERO
                            };
                            side_a(&mut fo[i - p0], &mut to[i - p0], o, m, has_extras);
                            side_b(&mut fo[j - p0], &mut to[j - p0], o, m, has_extras);
                        }
                    }
                    if run_lo != usize::MAX {
                        pe[run_lo] = run;
                    }
                });
        }

        // Phase 2: per block, the lower side of its cross pairs (their history written
        // back), then the walls.
        let t_gather = std::time::Instant::now();
        {
            let bufs = &sc.bufs;
            let wout = &sc.wout;
            let wslots = &core.wslots;
            let fs = split_by(&mut force[..], &plan.pb);
            let ts = split_by(&mut torque[..], &plan.pb);
            let pes = split_by(&mut sc.pe[..], &plan.pb);
            let ss = split_by(&mut core.slots[..], &plan.sb);
            let es = if has_extras {
                split_by(&mut core.extras[..], &plan.sb)
            } else {
                split_by(&mut [][..], &zero_bounds)
            };
            fs.into_par_iter()
                .zip(ts)
                .zip(pes)
                .zip(ss)
                .zip(es)
                .enumerate()
                .for_each(|(b, ((((fo, to), pe), sl), ex))| {
                    let p0 = plan.pb[b];
                    let s0 = plan.sb[b];
                    for &(k, hb, q) in &plan.xout[b] {
                        let src = &bufs[hb as usize];
                        let (k, q) = (k as usize - s0, q as usize);
                        let s = src.xs[q];
                        sl[k] = s;
                        let m = if has_extras {
                            ex[k] = src.xe[q];
                            src.xm[q]
                        } else {
                            DVec3::ZERO
                        };
                        let lo = s.a.min(s.b) as usize - p0;
                        let en = &src.xen[q];
                        pe[lo][0] += en[0];
                        pe[lo][1] += en[1];
                        pe[lo][2] += en[2];
                        if !src.xt[q] {
                            continue;
                        }
                        if s.a < s.b {
                            side_a(&mut fo[lo], &mut to[lo], &src.xo[q], m, has_extras);
                        } else {
                            side_b(&mut fo[lo], &mut to[lo], &src.xo[q], m, has_extras);
                        }
                    }
                    for &k in &plan.wl[b] {
                        let k = k as usize;
                        let i = wslots[k].p as usize - p0;
                        fo[i] += wout[k].f;
                        to[i] += wout[k].t;
                    }
                });
        }
        debug_assert_eq!(force.len(), n);

        // Energies: per particle, then fixed particle chunks in order, then walls.
        sc.pe
            .par_chunks(CHUNK)
            .map(|c| {
                let mut a = [0.0; 3];
                for e in c {
                    a[0] += e[0];
                    a[1] += e[1];
                    a[2] += e[2];
                }
                a
            })
            .collect_into_vec(&mut sc.pesum);
        let mut elastic = 0.0;
        for a in &sc.pesum {
            elastic += a[0];
            core.ledger.friction += a[1];
            core.ledger.viscous_damping += a[2];
        }
        for a in sc.wacc.iter() {
            elastic += a.elastic;
            core.ledger.friction += a.friction;
            core.ledger.viscous_damping += a.viscous;
            core.pending_wall += a.wall_work;
        }
        core.ledger.elastic = elastic;

        // Cracks in slot order.
        let mut cracks: Vec<(u32, CrackMode, f64, f64)> = sc
            .bufs
            .iter()
            .flat_map(|b| b.cracks.iter().copied())
            .collect();
        cracks.sort_unstable_by_key(|c| c.0);
        for (slot, mode, ns, ss) in cracks {
            let s = &core.slots[slot as usize];
            let (i, j) = (s.a as usize, s.b as usize);
            let d = p.pos[j] - p.pos[i];
            let dist = d.length();
            let nrm = d / dist;
            let gap = dist - p.radius[i] - p.radius[j];
            let c = p.pos[i] + nrm * (p.radius[i] + 0.5 * gap);
            match mode {
                CrackMode::Tensile => core.broken_tensile += 1,
                CrackMode::Shear => core.broken_shear += 1,
            }
            self.cracks.push(Crack {
                step,
                time,
                axial_strain: tag,
                position: c.to_array(),
                normal: nrm.to_array(),
                radius: 0.5 * (p.radius[i] + p.radius[j]),
                thickness: gap.max(0.0),
                mode,
                ids: core.pair_ids[slot as usize],
                normal_stress: ns,
                shear_stress: ss,
            });
        }

        // Wall outputs in slot order.
        let wout = &sc.wout;
        for w in self.walls.iter_mut() {
            w.force = DVec3::ZERO;
            w.contact_count = 0;
            w.stiffness_sum = 0.0;
        }
        for (s, o) in core.wslots.iter().zip(wout.iter()) {
            if s.flags & ACTIVE != 0 {
                let w = &mut self.walls[s.wall as usize];
                w.force -= o.f;
                w.contact_count += 1;
                w.stiffness_sum += s.kn;
            }
        }
        t_gather
    }

    /// `external`: scratch.ctl_f/ctl_t hold the controllers' added forces and torques.
    fn integrate(&mut self, external: bool) -> Result<(), DemError> {
        let dt = self.dt;
        let mut iacc = std::mem::take(&mut self.scratch.iacc);
        let (ext_f, ext_t): (&[DVec3], &[DVec3]) = if external {
            (&self.scratch.ctl_f, &self.scratch.ctl_t)
        } else {
            (&[], &[])
        };
        let alpha = self.params.local_damping;
        let g = self.params.gravity;
        let inv_scale = 1.0 / self.params.density_scaling;
        let p = &mut self.particles;
        let (force, torque, mass, inertia, flags) =
            (&p.force, &p.torque, &p.mass, &p.inertia, &p.flags);
        let pab = &self.core.pos_at_build;
        p.pos
            .par_chunks_mut(CHUNK)
            .zip(p.vel.par_chunks_mut(CHUNK))
            .zip(p.spin.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((pos, vel), spin))| {
                let mut a = IntAcc::default();
                for k in 0..pos.len() {
                    let i = c * CHUNK + k;
                    let m = mass[i];
                    let fl = flags[i];
                    let v0 = vel[k];
                    let w0 = spin[k];
                    let mut f = force[i];
                    let mut t = torque[i];
                    if alpha > 0.0 {
                        f = damp(f, v0, alpha);
                        t = damp(t, w0, alpha);
                    }
                    let v1 = if fl & FLAG_FIXED_VEL == 0 {
                        v0 + f * (dt / m)
                    } else {
                        v0
                    };
                    let w1 = if fl & FLAG_FIXED_SPIN == 0 {
                        w0 + t * (dt / inertia[i])
                    } else {
                        w0
                    };
                    if alpha > 0.0 {
                        let fd = f - force[i];
                        let td = t - torque[i];
                        a.damping -= (fd.dot(v0 + v1) + td.dot(w0 + w1)) * 0.5 * dt;
                    }
                    a.kinetic += 0.5 * (m * v0.dot(v1) + inertia[i] * w0.dot(w1));
                    if external {
                        a.external += (ext_f[i].dot(v0) + ext_t[i].dot(w0)) * dt;
                    }
                    let x = pos[k] + v1 * dt;
                    a.gravity += m * inv_scale * g.dot(v1) * dt;
                    if !(x.is_finite() && w1.is_finite()) && a.bad.is_none() {
                        a.bad = Some((i, if x.is_finite() { "spin" } else { "position" }));
                    }
                    a.disp2 = a.disp2.max((x - pab[i]).length_squared());
                    pos[k] = x;
                    vel[k] = v1;
                    spin[k] = w1;
                }
                a
            })
            .collect_into_vec(&mut iacc);
        self.scratch.iacc = iacc;
        let mut kin = 0.0;
        let mut d2: f64 = 0.0;
        for a in &self.scratch.iacc {
            self.core.ledger.external_work += a.external;
            kin += a.kinetic;
            self.core.ledger.local_damping += a.damping;
            self.core.pending_gravity += a.gravity;
            d2 = d2.max(a.disp2);
            if let Some((i, field)) = a.bad {
                return Err(DemError::Diverged {
                    id: self.particles.id[i],
                    field,
                    step: self.step,
                });
            }
        }
        self.core.ledger.kinetic = kin;
        self.core.disp_max = d2.sqrt();
        Ok(())
    }

    fn after_step(&mut self) {
        let dt = self.dt;
        for w in self.walls.iter_mut() {
            w.advance(dt);
        }
        self.step += 1;
        self.time += dt;
        let half = 0.5 * self.core.skin_used;
        let mut wmax: f64 = 0.0;
        for (w, &(c, r)) in self.walls.iter().zip(self.core.wall_at_build.iter()) {
            let (c1, r1) = w.placement();
            wmax = wmax.max((c1 - c).length() + (r1 - r).abs());
        }
        if self.core.disp_max + self.core.growth_max > half
            || wmax > half
            || self.walls.len() != self.core.wall_at_build.len()
        {
            self.core.rebuild_needed = true;
        }
    }

    /// Rebuild the neighbour lists (pairs within the skin, wall candidates), carrying
    /// contact history over by a merge on the stable key.
    pub(crate) fn rebuild(&mut self, extra: f64) {
        let skin = self.effective_skin();
        let range = skin + extra;
        let n = self.particles.len();
        if n == 0 {
            self.core.slots.clear();
            self.core.pair_ids.clear();
            self.core.extras.clear();
            self.core.wslots.clear();
            self.core.wall_ids.clear();
            self.core.csr_start = vec![0];
            self.core.csr.clear();
            self.core.pos_at_build.clear();
            self.core.radius_at_build.clear();
            self.core.wall_at_build = self.walls.iter().map(|w| w.placement()).collect();
            self.core.skin_used = skin;
            self.core.rebuild_needed = false;
            return;
        }
        let grid = crate::grid::Grid::build(&self.particles.pos, &self.particles.radius, range);
        if self.params.reorder {
            let perm = grid.order();
            if perm.iter().enumerate().any(|(k, &p)| p as usize != k) {
                self.particles.permute(perm);
                for (i, &id) in self.particles.id.iter().enumerate() {
                    self.core.id_to_index[id as usize] = i as u32;
                }
            }
        }
        let grid = if self.params.reorder {
            crate::grid::Grid::build(&self.particles.pos, &self.particles.radius, range)
        } else {
            grid
        };
        let p = &self.particles;
        let pos = &p.pos;
        let rad = &p.radius;
        let ids = &p.id;
        let cands = self.install(|| grid.pairs(pos, rad, ids, range));

        // Merge on the id key.
        let core = &mut self.core;
        let has_extras = core.extras_wanted;
        let old_extras = core.extras.len() == core.slots.len();
        let mut old_order: Vec<u32> = (0..core.slots.len() as u32).collect();
        old_order.sort_unstable_by_key(|&k| core.pair_ids[k as usize]);
        let mut new: Vec<([u64; 2], PairSlot, Extra)> = cands
            .iter()
            .map(|&(i, j)| {
                (
                    [ids[i as usize], ids[j as usize]],
                    PairSlot {
                        a: i,
                        b: j,
                        ..PairSlot::default()
                    },
                    Extra {
                        prev_n: (pos[j as usize] - pos[i as usize]).normalize_or_zero(),
                        ..Extra::default()
                    },
                )
            })
            .collect();
        new.sort_unstable_by_key(|e| e.0);
        let mut kept: Vec<([u64; 2], PairSlot, Extra)> = Vec::new();
        let mut oi = 0;
        for e in new.iter_mut() {
            while oi < old_order.len() && core.pair_ids[old_order[oi] as usize] < e.0 {
                let k = old_order[oi] as usize;
                keep_bonded(core, k, &mut kept);
                oi += 1;
            }
            if oi < old_order.len() && core.pair_ids[old_order[oi] as usize] == e.0 {
                let k = old_order[oi] as usize;
                let o = core.slots[k];
                e.1.shear = o.shear;
                e.1.fn_ = o.fn_;
                e.1.flags = o.flags;
                if has_extras && old_extras {
                    e.2 = core.extras[k];
                }
                oi += 1;
            }
        }
        while oi < old_order.len() {
            let k = old_order[oi] as usize;
            keep_bonded(core, k, &mut kept);
            oi += 1;
        }
        new.extend(kept);
        // Storage order for locality.
        new.sort_unstable_by_key(|e| (e.1.a.min(e.1.b), e.1.a.max(e.1.b)));
        core.pair_ids.clear();
        core.slots.clear();
        let mut extras = Vec::new();
        for (k, s, x) in new {
            core.pair_ids.push(k);
            core.slots.push(s);
            if has_extras {
                extras.push(x);
            }
        }
        core.extras = extras;
        core.pair_ids.shrink_to_fit();
        core.slots.shrink_to_fit();

        // Wall candidates, keyed by (wall, id).
        let mut wnew: Vec<((u32, u64), WallSlot)> = Vec::new();
        for (wi, w) in self.walls.iter().enumerate() {
            let we = enlarged(w, range);
            for i in 0..n {
                if let Some((dist, _)) = we.distance(pos[i])
                    && dist - rad[i] < range
                    && dist > -rad[i] - range
                {
                    wnew.push((
                        (wi as u32, ids[i]),
                        WallSlot {
                            wall: wi as u32,
                            p: i as u32,
                            ..WallSlot::default()
                        },
                    ));
                }
            }
        }
        wnew.sort_unstable_by_key(|e| e.0);
        let mut old: Vec<((u32, u64), WallSlot)> = core
            .wslots
            .iter()
            .zip(core.wall_ids.iter())
            .filter(|(s, _)| s.flags != 0)
            .map(|(s, k)| (*k, *s))
            .collect();
        old.sort_unstable_by_key(|e| e.0);
        let mut oi = 0;
        for e in wnew.iter_mut() {
            while oi < old.len() && old[oi].0 < e.0 {
                oi += 1;
            }
            if oi < old.len() && old[oi].0 == e.0 {
                e.1.shear = old[oi].1.shear;
                e.1.fn_ = old[oi].1.fn_;
                e.1.kn = old[oi].1.kn;
                e.1.flags = old[oi].1.flags;
                e.1.prev_n = old[oi].1.prev_n;
                e.1.rolling = old[oi].1.rolling;
            }
        }
        core.wslots = wnew.iter().map(|e| e.1).collect();
        core.wall_ids = wnew.iter().map(|e| e.0).collect();

        // Slot counts per particle, as prefix sums (the force sums no longer go through a
        // per-particle slot list; `csr` stays empty and is kept for the checkpoint layout).
        let mut count = vec![0u32; n + 1];
        for s in &core.slots {
            count[s.a as usize + 1] += 1;
            count[s.b as usize + 1] += 1;
        }
        for s in &core.wslots {
            count[s.p as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        core.csr_start = count;
        core.csr = Vec::new();
        core.pos_at_build = self.particles.pos.clone();
        core.radius_at_build = self.particles.radius.clone();
        core.wall_at_build = self.walls.iter().map(|w| w.placement()).collect();
        core.growth_max = 0.0;
        core.disp_max = 0.0;
        core.skin_used = range;
        core.rebuild_needed = false;
        core.rebuilds += 1;
    }
}

fn keep_bonded(core: &Core, k: usize, kept: &mut Vec<([u64; 2], PairSlot, Extra)>) {
    if core.extras.is_empty() || core.extras[k].bond.is_none() {
        return;
    }
    let key = core.pair_ids[k];
    let (Some(&a), Some(&b)) = (
        core.id_to_index.get(key[0] as usize),
        core.id_to_index.get(key[1] as usize),
    ) else {
        return;
    };
    if a == u32::MAX || b == u32::MAX {
        return;
    }
    let mut s = core.slots[k];
    s.a = a;
    s.b = b;
    kept.push((key, s, core.extras[k]));
}

/// The wall with its finite extents grown by `m`, for candidate search.
fn enlarged(w: &Wall, m: f64) -> Wall {
    let mut e = *w;
    match &mut e.shape {
        WallShape::Plane { .. } => {}
        WallShape::Rect { half_u, half_v, .. } => {
            *half_u += m;
            *half_v += m;
        }
        WallShape::CylinderInside { half_height, .. } => *half_height += m,
    }
    e
}

impl World {
    /// Wall-clock time per stage since this world was created or restored.
    pub fn stage_times(&self) -> StageTimes {
        self.scratch.times
    }

    pub(crate) fn scratch_bytes(&self) -> usize {
        let s = &self.scratch;
        let bufs: usize = s
            .bufs
            .iter()
            .map(|b| {
                b.xs.capacity() * std::mem::size_of::<PairSlot>()
                    + b.xe.capacity() * std::mem::size_of::<Extra>()
                    + (b.xo.capacity() + b.outs.capacity()) * std::mem::size_of::<PairOut>()
                    + (b.xm.capacity() + b.mouts.capacity()) * std::mem::size_of::<DVec3>()
                    + b.xt.capacity()
                    + b.act.capacity() * std::mem::size_of::<[u32; 2]>()
            })
            .sum();
        bufs + s.wout.capacity() * std::mem::size_of::<WallOut>()
            + s.pe.capacity() * std::mem::size_of::<[f64; 3]>()
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
        particles: Particles,
        walls: Vec<Wall>,
        materials: Vec<Material>,
        params: SimParams,
        time: f64,
        step: u64,
        dt: f64,
        cracks: Vec<Crack>,
        axial_strain_tag: Option<f64>,
        core: Core,
    ) -> Result<World, DemError> {
        params.validate()?;
        let pool = make_pool(params.threads)?;
        Ok(World {
            particles,
            walls,
            materials,
            params,
            time,
            step,
            dt,
            cracks,
            axial_strain_tag,
            core,
            scratch: Scratch::default(),
            pool,
        })
    }
}

/// Side A of a pair output into particle A's sums (force on A = −f).
#[inline(always)]
fn side_a(f: &mut DVec3, t: &mut DVec3, o: &PairOut, m: DVec3, has_m: bool) {
    *f -= o.f;
    *t += o.tq * o.la;
    if has_m {
        *t -= m;
    }
}

/// Side B of a pair output into particle B's sums.
#[inline(always)]
fn side_b(f: &mut DVec3, t: &mut DVec3, o: &PairOut, m: DVec3, has_m: bool) {
    *f += o.f;
    *t += o.tq * o.lb;
    if has_m {
        *t += m;
    }
}

/// `s` cut at the ascending `bounds` (first 0 … last `s.len()`) into disjoint pieces.
fn split_by<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, rest) = std::mem::take(&mut s).split_at_mut(w[1] - w[0]);
        out.push(a);
        s = rest;
    }
    out
}

/// Work split of the force computation over blocks of particles (see `compute_forces`).
#[derive(Debug, Default, Clone)]
pub(crate) struct Plan {
    /// (rebuilds, threads, particles, pair slots, wall slots) it was made for.
    pub key: Option<(u64, usize, usize, usize, usize)>,
    /// Particle bounds of the blocks.
    pub pb: Vec<usize>,
    /// Pair-slot bounds: block b owns slots whose lower particle lies in block b.
    pub sb: Vec<usize>,
    /// Per block: cross slots whose upper particle it holds, in slot order.
    pub xin: Vec<Vec<u32>>,
    /// Per block: (slot, computing block, position in its `xin`) of the cross slots whose
    /// lower particle it holds, in slot order.
    pub xout: Vec<Vec<(u32, u32, u32)>>,
    /// Per block: wall slots of its particles, in wall-slot order.
    pub wl: Vec<Vec<u32>>,
}

impl Plan {
    fn new(slots: &[PairSlot], wslots: &[WallSlot], n: usize, threads: usize) -> Plan {
        let np = slots.len();
        let lo = |s: &PairSlot| s.a.min(s.b) as usize;
        let t = threads.clamp(1, n.max(1));
        let mut pb = vec![0usize];
        for k in 1..t {
            let target = k * np / t;
            let b = if target < np {
                lo(&slots[target])
            } else {
                n * k / t
            };
            let prev = *pb.last().unwrap_or(&0);
            pb.push(b.clamp(prev, n));
        }
        pb.push(n);
        let sb: Vec<usize> = pb
            .iter()
            .map(|&b| slots.partition_point(|s| lo(s) < b))
            .collect();
        let block_of = |i: usize| pb[1..].partition_point(|&e| e <= i);
        let nb = pb.len() - 1;
        let mut xin = vec![Vec::new(); nb];
        let mut xout = vec![Vec::new(); nb];
        for blo in 0..nb {
            for (k, s) in slots.iter().enumerate().take(sb[blo + 1]).skip(sb[blo]) {
                let hi = s.a.max(s.b) as usize;
                if hi >= pb[blo + 1] {
                    let bhi = block_of(hi);
                    xout[blo].push((k as u32, bhi as u32, xin[bhi].len() as u32));
                    xin[bhi].push(k as u32);
                }
            }
        }
        let mut wl = vec![Vec::new(); nb];
        for (k, w) in wslots.iter().enumerate() {
            wl[block_of(w.p as usize)].push(k as u32);
        }
        Plan {
            key: None,
            pb,
            sb,
            xin,
            xout,
            wl,
        }
    }
}

/// Per-block buffers of the force computation.
#[derive(Default)]
pub(crate) struct BlockBuf {
    /// Copies of the cross slots this block computes, and their outputs.
    xs: Vec<PairSlot>,
    xe: Vec<Extra>,
    xo: Vec<PairOut>,
    xm: Vec<DVec3>,
    xen: Vec<[f64; 3]>,
    /// Whether each cross slot touched (only touching pairs are summed).
    xt: Vec<bool>,
    /// Outputs of the touching own slots of one chunk, packed, with their particles.
    outs: Vec<PairOut>,
    act: Vec<[u32; 2]>,
    mouts: Vec<DVec3>,
    cracks: Vec<(u32, CrackMode, f64, f64)>,
}

/// A touching pair's output, its contact moment on B, and the crack when its bond broke.
type PairResult = (PairOut, DVec3, Option<(CrackMode, f64, f64)>);

/// Everything the pair kernel reads besides the slot itself.
struct Kern<'a> {
    p: &'a Ctx<'a>,
    table: &'a [PairConst],
    rtable: &'a [Option<RollingParams>],
    nm: usize,
    dt: f64,
    has_extras: bool,
}

impl Kern<'_> {
    /// One pair slot: output (force on B, torque direction, lever arms), contact moment on
    /// B, energies added to `en`, and a crack when its bond broke; `None` when the pair is
    /// out of reach (it then adds nothing to any sum).
    #[inline(always)]
    fn pair(&self, s: &mut PairSlot, ex: &mut Extra, en: &mut [f64; 3]) -> Option<PairResult> {
        let (p, table, rtable, nm, dt, has_extras) = (
            self.p,
            self.table,
            self.rtable,
            self.nm,
            self.dt,
            self.has_extras,
        );
        let (i, j) = (s.a as usize, s.b as usize);
        let xa = p.pos[i];
        let xb = p.pos[j];
        let d = xb - xa;
        let (ra, rb) = (p.radius[i], p.radius[j]);
        let sumr = ra + rb;
        let dist2 = d.length_squared();
        let bonded = has_extras && ex.bond.is_some();
        if dist2 >= sumr * sumr && !bonded {
            if s.flags != 0 {
                s.flags = 0;
                s.shear = DVec3::ZERO;
                s.fn_ = 0.0;
                if has_extras {
                    ex.rolling = RollingState::default();
                }
            }
            return None;
        }
        let dist = dist2.sqrt();
        let nrm = d * (1.0 / dist);
        let delta = sumr - dist;
        let la = ra - 0.5 * delta;
        let lb = rb - 0.5 * delta;
        let (wa, wb) = (p.spin[i], p.spin[j]);
        let v = (p.vel[j] - wb.cross(nrm) * lb) - (p.vel[i] + wa.cross(nrm) * la);
        let mut f = DVec3::ZERO;
        let mut ft = DVec3::ZERO;
        let mut moment = DVec3::ZERO;
        let mut crack = None;
        let (ma, mb) = (p.material[i] as usize, p.material[j] as usize);
        if delta > 0.0 {
            if s.flags & ACTIVE == 0 {
                s.flags = ACTIVE;
                s.shear = DVec3::ZERO;
                if has_extras {
                    ex.rolling = RollingState::default();
                    if !bonded {
                        ex.prev_n = nrm;
                    }
                }
            }
            let twist = 0.5 * (wa + wb).dot(nrm) * dt;
            let fs_rot = law::rotate_shear(s.shear, nrm, twist);
            let c = &table[ma * nm + mb];
            let r_eff = ra * rb / sumr;
            let (m1, m2) = (p.mass[i], p.mass[j]);
            let m_eff = m1 * m2 / (m1 + m2);
            let o = law::contact_force(c, delta, r_eff, m_eff, nrm, v, fs_rot, dt);
            s.shear = o.fs;
            s.fn_ = o.fn_elastic;
            s.flags = if o.sliding { ACTIVE | SLIDING } else { ACTIVE };
            f = nrm * o.fn_total + o.fs_total;
            ft = o.fs_total;
            en[0] += o.elastic_energy;
            en[1] += o.friction_loss;
            en[2] += o.viscous_loss;
            if has_extras && let Some(rp) = &rtable[ma * nm + mb] {
                let ia = p.inertia[i] + m1 * ra * ra;
                let ib = p.inertia[j] + m2 * rb * rb;
                let kin = RollingKinematics {
                    normal: nrm,
                    prev_normal: ex.prev_n,
                    rel_spin: wb - wa,
                    r_eff,
                    normal_force: o.fn_elastic.max(0.0),
                    ks: o.ks,
                    inertia_eff: ia * ib / (ia + ib),
                    dt,
                };
                moment += rolling::rolling_update(&mut ex.rolling, rp, &kin);
            }
        } else if s.flags != 0 {
            s.flags = 0;
            s.shear = DVec3::ZERO;
            s.fn_ = 0.0;
            if has_extras {
                ex.rolling = RollingState::default();
            }
        }
        if bonded {
            let kin = BondKinematics {
                normal: nrm,
                prev_normal: ex.prev_n,
                rel_vel: v,
                rel_spin: wb - wa,
                mean_spin: 0.5 * (wa + wb),
                dt,
            };
            if let Some(bs) = ex.bond.as_mut() {
                match bond::bond_update(bs, &kin) {
                    BondOutcome::Intact {
                        force_on_b,
                        moment_on_b,
                    } => {
                        f += force_on_b;
                        ft += force_on_b;
                        moment += moment_on_b;
                    }
                    BondOutcome::Broken {
                        mode,
                        normal_stress,
                        shear_stress,
                    } => {
                        ex.bond = None;
                        crack = Some((mode, normal_stress, shear_stress));
                    }
                }
            }
        }
        if has_extras {
            ex.prev_n = nrm;
        }
        Some((
            PairOut {
                f,
                tq: -nrm.cross(ft),
                la,
                lb,
            },
            moment,
            crack,
        ))
    }
}
