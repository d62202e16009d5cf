//! `sandpack run`, `sandpack resume` and `sandpack pack`: one experiment file in, one results
//! folder out (layout in the README).
//!
//! The run is specimen → consolidation → shear → permeability of the consolidated reference
//! and of every snapshot. The whole state (engine, procedure, spin curbing, history, the
//! permeability results so far) is checkpointed every `--checkpoint-every` steps, at the end
//! of consolidation and at every snapshot, so a killed run resumes where its last checkpoint
//! left it and ends with the same numbers as an uninterrupted run: the engine and the
//! procedure are deterministic, and nothing the writers do feeds back into them.

use crate::convert::Inputs;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sandpack_dem::spin_curb::SpinCurb;
use sandpack_dem::{Controller, World};
use sandpack_io::folder::{self, OutputKind};
use sandpack_io::plot::{self, Axes, Series};
use sandpack_lab::experiment::{
    BondInstall, ConductanceChoice, Experiment, ImportSpec, RollingSpec,
};
use sandpack_lab::history::HistoryRow;
use sandpack_lab::procedure::{
    LabSink, Procedure, ProcedureKind, Progress, Rig, Stage, world_from_pack,
};
use sandpack_lab::{gsd, specimen};
use sandpack_pack::Snapshot;
use sandpack_pnm::{ConductanceModel, PermOptions};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The built-in default experiment: a small, fast triaxial test.
pub const DEFAULT_EXPERIMENT: &str = include_str!("../../../examples/quick.toml");

/// Version of the run-state layout inside `checkpoint/state.bin` (8: the procedure records the
/// geometry at the end of its ramp, the uncertainty its offset tolerance; 6: the procedure keeps its
/// lateral load in one place, the permeability reference carries its pack, failed analyses
/// are recorded).
const STATE_VERSION: u32 = 8;

/// Largest experiment file read, bytes (the shipped ones are a few kB).
const MAX_EXPERIMENT_BYTES: u64 = 1 << 20;

#[derive(clap::Args)]
pub struct RunArgs {
    /// Experiment file (TOML with units). Without one, the built-in small triaxial test runs.
    pub experiment: Option<PathBuf>,
    /// Results folder (created; must not hold another run unless --force).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Replace the results of an earlier run in --out: only a folder sandpack created for a
    /// run (it holds a `.sandpack-results` marker), and only the files sandpack writes there.
    #[arg(long)]
    pub force: bool,
    /// Steps between checkpoints.
    #[arg(long, default_value_t = 20_000)]
    pub checkpoint_every: u64,
    /// Stop after this many mechanical steps (leaving a resumable checkpoint), e.g. to test
    /// resuming; 0 = run to the end.
    #[arg(long, default_value_t = 0, hide = true)]
    pub stop_after: u64,
    /// Skip the permeability analyses.
    #[arg(long)]
    pub no_permeability: bool,
}

#[derive(clap::Args)]
pub struct ResumeArgs {
    /// Results folder of a killed run.
    pub folder: PathBuf,
    #[arg(long, default_value_t = 0, hide = true)]
    pub stop_after: u64,
}

#[derive(clap::Args)]
pub struct PackArgs {
    /// Experiment file; only its `[specimen]` and `[material]` sections are used.
    pub experiment: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "specimen")]
    pub out: PathBuf,
    /// Replace an earlier `sandpack pack` result in --out (only a folder sandpack created
    /// for a pack, and only its files).
    #[arg(long)]
    pub force: bool,
}

/// Permeability of one state of the run. The tensor is the headline; the thesis's
/// ellipsoid of √(K/K0) stands beside it (docs/permeability-uncertainty.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PermEntry {
    pub label: String,
    pub axial_strain: f64,
    /// Always "tensor".
    pub headline: String,
    /// Principal values of the permeability tensor (flux/gradient fit), m², largest first.
    pub tensor_principal_m2: [f64; 3],
    pub tensor_directions: [[f64; 3]; 3],
    /// The tensor's principal values over K0 along each axis (1 for the reference itself).
    pub tensor_k_over_k0: [f64; 3],
    /// The K0 of `tensor_k_over_k0` and `k_over_k0`: "per-direction", "sphere-fit" or
    /// "self" (the consolidated state, normalised by its own sphere fit).
    pub k0_used: String,
    pub k_iso_m2: f64,
    /// Principal values of K/K0 and their directions (thesis ellipsoid of √(K/K0)).
    pub k_over_k0: [f64; 3],
    /// The same principal values times K0, m², when K0 is one value (the thesis's sphere fit,
    /// or the state's own); `None` with a per-direction K0, which has no single value.
    pub k_principal_m2: Option<[f64; 3]>,
    pub directions: [[f64; 3]; 3],
    /// 95 % intervals, axis cones and the isotropy test of both (several control spheres and
    /// a bootstrap over regions); `None` when the analysis ran without.
    pub uncertainty: Option<sandpack_pnm::Uncertainty>,
    /// Labelled warnings of the analysis (non-converged solves, cut-off pores).
    pub warnings: Vec<String>,
    pub porosity: f64,
}

/// Everything needed to continue a run (serialised with postcard into `checkpoint/state.bin`).
#[derive(Serialize, Deserialize)]
struct RunState {
    version: u32,
    /// Identity of the run: fingerprints of the resolved experiment and of the specimen, so
    /// a checkpoint that strays into another results folder is refused.
    experiment_id: u64,
    specimen_id: u64,
    experiment_text: String,
    no_permeability: bool,
    checkpoint_every: u64,
    world: Vec<u8>,
    procedure: Vec<u8>,
    curb: Option<SpinCurb>,
    rows: Vec<HistoryRow>,
    snapshots: Vec<String>,
    perm: Vec<PermEntry>,
    /// The consolidated state's directional values on its control spheres: the reference
    /// of every later snapshot (K0 per direction, same spheres and regions).
    perm_reference: Option<sandpack_pnm::ReferenceState>,
    /// Permeability analyses that failed, with why (the run goes on without them).
    perm_errors: Vec<String>,
    bonds_installed: bool,
    seconds: f64,
    timings: RunTimings,
}

/// Wall time, processor time and engine steps spent in one stage of a run.
#[derive(Debug, Default, Clone, Copy, Serialize, Deserialize)]
pub struct StageTime {
    pub wall_seconds: f64,
    /// Processor time of the whole process (all threads), where the platform reports it.
    pub cpu_seconds: f64,
    pub steps: u64,
    /// Particle-steps per wall-clock second (steps × particles / wall seconds).
    pub particle_steps_per_second: f64,
}

/// Where a run spent its time, summed over resumes (`summary.json`, BENCHMARKS.md).
#[derive(Debug, Default, Clone, Serialize, Deserialize)]
pub struct RunTimings {
    pub specimen: StageTime,
    pub consolidation: StageTime,
    pub shear: StageTime,
    /// The pore-network analyses of the reference state and the snapshots.
    pub permeability: StageTime,
    /// Snapshots, checkpoints, history and the final files and figures.
    pub output: StageTime,
}

/// Measures one piece of work and adds it to a stage.
struct Stopwatch {
    wall: Instant,
    cpu: Option<f64>,
}

impl Stopwatch {
    fn start() -> Self {
        Self {
            wall: Instant::now(),
            cpu: sandpack_dem::bench::process_cpu_seconds(),
        }
    }

    fn add_to(self, stage: &mut StageTime, steps: u64, particles: usize) {
        stage.wall_seconds += self.wall.elapsed().as_secs_f64();
        if let (Some(a), Some(b)) = (self.cpu, sandpack_dem::bench::process_cpu_seconds()) {
            stage.cpu_seconds += b - a;
        }
        stage.steps += steps;
        if stage.wall_seconds > 0.0 {
            stage.particle_steps_per_second =
                stage.steps as f64 * particles as f64 / stage.wall_seconds;
        }
    }
}

/// The end-of-run figures (`summary.json`).
#[derive(Debug, Serialize, Deserialize)]
pub struct RunSummary {
    pub name: String,
    pub procedure: String,
    pub particles: usize,
    pub sigma_xx_pa: f64,
    pub sigma_yy_pa: f64,
    pub sigma_zz_consolidation_pa: f64,
    /// σ3: the smaller lateral stress (triaxial), or the lateral wall stress (oedometer).
    pub confining_pa: f64,
    pub peak_deviatoric_pa: f64,
    pub peak_axial_stress_pa: f64,
    pub axial_strain_at_peak: f64,
    pub final_axial_strain: f64,
    pub final_deviatoric_pa: f64,
    /// Most dilative volumetric strain (compression positive, so the most negative value).
    pub max_dilation: f64,
    pub final_volumetric_strain: f64,
    pub initial_porosity: f64,
    pub final_porosity: f64,
    pub porosity_ratio: f64,
    /// Lateral-to-axial stress ratio at the end (the oedometer's K0).
    pub k0_lateral: f64,
    pub cracks_tensile: u64,
    pub cracks_shear: u64,
    pub permeability: Vec<PermEntry>,
    /// Permeability analyses that failed, each with why; the run went on without them.
    #[serde(default)]
    pub permeability_errors: Vec<String>,
    pub steps: u64,
    pub wall_seconds: f64,
    pub timings: RunTimings,
    /// The program that finished the run (a resumed run: the one that resumed it last).
    #[serde(default)]
    pub provenance: Provenance,
}

/// Which program made a result: enough to find its source again.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Provenance {
    /// "sandpack <version>".
    pub program: String,
    /// The git commit it was built from, when built from a checkout.
    pub commit: Option<String>,
    /// Worker threads it ran with (the results do not depend on them).
    pub threads: usize,
}

impl Provenance {
    /// This program, in the thread pool it runs in now.
    pub fn current() -> Provenance {
        Provenance {
            program: format!("sandpack {}", env!("CARGO_PKG_VERSION")),
            commit: option_env!("SANDPACK_GIT_COMMIT").map(str::to_string),
            threads: rayon::current_num_threads(),
        }
    }
}

pub fn run(args: &RunArgs) -> Result<()> {
    run_experiment(
        args.experiment.as_deref(),
        &args.out,
        args.force,
        RunOptions {
            no_permeability: args.no_permeability,
            checkpoint_every: args.checkpoint_every,
            stop_after: args.stop_after,
        },
    )
}

/// The library runner behind `sandpack run`, `sandpack study` and the Python module: runs
/// the experiment file (None: the built-in default experiment) into the results folder
/// `out` (refused if it holds anything but an earlier run, which `force` replaces).
pub fn run_experiment(
    experiment: Option<&Path>,
    out: &Path,
    force: bool,
    options: RunOptions,
) -> Result<()> {
    let (text, source) = experiment_text(experiment)?;
    let exp = sandpack_config::from_toml(&text).with_context(|| format!("experiment {source}"))?;
    anyhow::ensure!(
        options.checkpoint_every > 0,
        "--checkpoint-every 0: give at least 1 step"
    );
    let plan = match folder::check_output(out, OutputKind::Run, force) {
        Err(e @ folder::FolderError::NotEmpty { .. })
            if out.join("checkpoint").join("state.bin").is_file() =>
        {
            bail!(
                "{e}; or `sandpack resume {}` to continue the killed run",
                out.display()
            )
        }
        other => other?,
    };
    println!("experiment {source}:\n{}", sandpack_config::summary(&exp));
    // A pack file named by the experiment is relative to the experiment file.
    let base = experiment.and_then(Path::parent).unwrap_or(Path::new(""));
    start(out, Some(&plan), Inputs::Beside(base), exp, text, options)
}

/// How a run is carried out (not what it computes); a resume keeps the first two.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Skip the permeability analyses.
    pub no_permeability: bool,
    /// Steps between checkpoints (at least 1).
    pub checkpoint_every: u64,
    /// Stop after this many mechanical steps, leaving a resumable checkpoint; 0 = to the end.
    pub stop_after: u64,
}

/// A run from its specimen on. Everything that can fail on the experiment's values (the
/// specimen, its quality, the rig, the history interval against the engine's time step)
/// happens before the results folder is made; the first checkpoint follows right after.
fn start(
    dir: &Path,
    plan: Option<&folder::OutputPlan>,
    inputs: Inputs,
    exp: Experiment,
    text: String,
    options: RunOptions,
) -> Result<()> {
    let t0 = Instant::now();
    let watch = Stopwatch::start();
    let mut timings = RunTimings::default();
    // `[specimen] pack = "file"`: the pack is read, checked against its walls and placed
    // before anything is created, like a generated one.
    let spec = match &exp.specimen.import {
        Some(imp) => {
            let imported = crate::convert::import_pack(&exp, imp, inputs)?;
            watch.add_to(&mut timings.specimen, 0, imported.pack.len());
            StartSpecimen::Imported(imported)
        }
        None => {
            let spec = make_specimen(&exp)?;
            check_specimen(&exp, &spec)?;
            // Most specimen steps ran before the floaters were removed.
            let placed: u64 = spec.summary.classes.iter().map(|c| c.placed).sum();
            watch.add_to(&mut timings.specimen, spec.world.step, placed as usize);
            StartSpecimen::Generated(spec)
        }
    };
    let pack = spec.pack();
    let container = match &spec {
        StartSpecimen::Imported(i) => i
            .walls_m
            .map(|(lo, hi)| (glam::DVec3::from_array(lo), glam::DVec3::from_array(hi))),
        StartSpecimen::Generated(_) => None,
    };
    let (mut world, proc, curb) = lab_world(&exp, pack, container)?;
    // The engine settles its time step when it is first asked to step; the checks and the
    // printed figures need it now.
    world.prepare()?;
    check_history_interval(&exp, &world)?;
    let (ramp, shear) = exp.expected_steps(world.dt);
    println!(
        "engine: time step {:.4e} s ({} × the critical step {:.4e} s); expected steps: \
         consolidation ramp ≥ {ramp}, shear ≈ {shear}",
        world.dt,
        exp.material.time_step_safety,
        world.critical_dt()
    );
    if let Some(plan) = plan {
        folder::prepare_output(plan)?;
    }
    sandpack_io::atomic_write(dir.join("experiment.toml"), text.as_bytes())?;
    if let (Some(imp), Inputs::Beside(_)) = (&exp.specimen.import, inputs) {
        keep_inputs(dir, imp, inputs)?;
    }
    let mut state = RunState {
        version: STATE_VERSION,
        experiment_id: experiment_id(&exp),
        specimen_id: specimen_id(pack),
        experiment_text: text,
        // `[permeability] enabled = false` and the flag both switch the analyses off.
        no_permeability: options.no_permeability || exp.permeability.is_none(),
        checkpoint_every: options.checkpoint_every,
        world: Vec::new(),
        procedure: Vec::new(),
        curb,
        rows: Vec::new(),
        snapshots: Vec::new(),
        perm: Vec::new(),
        perm_reference: None,
        perm_errors: Vec::new(),
        bonds_installed: false,
        seconds: t0.elapsed().as_secs_f64(),
        timings,
    };
    match &spec {
        StartSpecimen::Generated(s) => write_specimen(&dir.join("specimen"), s)?,
        StartSpecimen::Imported(i) => crate::convert::write_imported(&dir.join("specimen"), i)?,
    }
    sandpack_io::table::write_json(dir.join("experiment.resolved.json"), &exp)?;
    if let Some(b) = exp.bonds
        && b.install == BondInstall::BeforeConsolidation
    {
        let n = world.install_bonds(bond_params(&exp)?, bond_gap(&exp, pack));
        println!("installed {n} parallel bonds on the packed specimen");
        state.bonds_installed = true;
    }
    // The specimen is the first checkpoint: a run killed from here on resumes.
    save_state(dir, &mut state, &world, &proc)?;
    drive(dir, &exp, &mut world, proc, state, options.stop_after)
}

/// The specimen a run starts from: made by the packing procedure or read from a pack file.
// One value per run, built once and borrowed: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum StartSpecimen {
    Generated(specimen::Specimen),
    Imported(crate::convert::Imported),
}

impl StartSpecimen {
    fn pack(&self) -> &sandpack_pack::Pack {
        match self {
            StartSpecimen::Generated(s) => &s.pack,
            StartSpecimen::Imported(i) => &i.pack,
        }
    }
}

/// Fingerprint of a resolved experiment (its JSON form: every value in SI).
fn experiment_id(exp: &Experiment) -> u64 {
    sandpack_io::atomic::fnv1a64(&serde_json::to_vec(exp).unwrap_or_default())
}

/// Fingerprint of a specimen: every centre and radius, bit for bit.
fn specimen_id(pack: &sandpack_pack::Pack) -> u64 {
    let mut bytes = Vec::with_capacity(pack.len() * 32);
    for (c, r) in pack.centres.iter().zip(&pack.radii) {
        for x in [c[0], c[1], c[2], *r] {
            bytes.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
    sandpack_io::atomic::fnv1a64(&bytes)
}

/// A specimen that did not reach its target, or that floater removal gutted, is no
/// specimen to test: stop with what happened and what works instead.
fn check_specimen(exp: &Experiment, spec: &specimen::Specimen) -> Result<()> {
    let s = &spec.summary;
    let placed: u64 = s.classes.iter().map(|c| c.placed).sum();
    let removed: u64 = s.classes.iter().map(|c| c.removed).sum();
    let left = spec.pack.len() as u64;
    let porosity = exp.specimen.porosity;
    let rule = exp
        .specimen
        .floaters
        .map(|f| {
            format!(
                "specimen.floaters.min_contacts = {} (the thesis: 4)",
                f.min_contacts
            )
        })
        .unwrap_or_default();
    if left < MIN_GRAINS || removed as f64 > MAX_REMOVED_FRACTION * placed as f64 {
        bail!(
            "the specimen lost {removed} of its {placed} grains to floater removal ({rule}), \
             leaving {left}: a specimen needs at least {MIN_GRAINS} grains and may lose at \
             most {:.0} % of them; lower min_contacts, widen specimen.floaters.gap, or pack \
             denser (specimen.porosity = {porosity}; this sand packs at about 0.35–0.45)",
            100.0 * MAX_REMOVED_FRACTION
        );
    }
    // Without floater removal, a loose pack keeps grains that touch nothing.
    let loose = s.near_coordination_number < MIN_NEAR_COORDINATION;
    if loose {
        bail!(
            "the specimen at porosity {porosity} is too loose to carry load: {:.2} near \
             contacts per grain (at least {MIN_NEAR_COORDINATION} make a skeleton); lower \
             specimen.porosity (this sand packs at about 0.35–0.45) or remove floaters \
             (specimen.floaters = {{ min_contacts = 4 }})",
            s.near_coordination_number
        );
    }
    // The stages' convergence flag alone is no failure: a pack at its porosity with small
    // overlaps is a specimen even when a relaxation stage ran out of steps. The porosity the
    // packing aims at is the grown pack's; removing floaters loosens it on purpose.
    if (s.porosity_packed - porosity).abs() > MAX_POROSITY_MISS
        || s.overlap.max_over_radius > MAX_SPECIMEN_OVERLAP
    {
        bail!(
            "the packing did not reach specimen.porosity = {porosity}: it stopped at porosity \
             {:.4} with overlaps up to {:.3} r (at most {MAX_SPECIMEN_OVERLAP} r is a \
             specimen); radius expansion packs sands like this between about 0.35 and 0.45 \
             (random close to random loose packing)",
            s.porosity_packed,
            s.overlap.max_over_radius
        );
    }
    Ok(())
}

/// Fewest grains a specimen may keep after floater removal.
const MIN_GRAINS: u64 = 50;
/// Largest share of the grains floater removal may take (the thesis removed a few percent).
const MAX_REMOVED_FRACTION: f64 = 0.25;
/// Largest overlap of a finished specimen, in radii of the smaller grain.
const MAX_SPECIMEN_OVERLAP: f64 = 0.05;
/// Largest difference between the specimen's porosity and its target.
const MAX_POROSITY_MISS: f64 = 0.01;
/// Fewest near contacts per grain of a load-bearing specimen.
const MIN_NEAR_COORDINATION: f64 = 3.0;

/// The history must sample the shear stage: an interval longer than it leaves one row, and
/// the peak would be read from nothing. The length comes from the engine's own time step.
fn check_history_interval(exp: &Experiment, world: &World) -> Result<()> {
    let shear_steps = exp.shear_steps(world.dt);
    let hi = exp.procedure.output.history_interval;
    if (hi as f64) * 10.0 > shear_steps {
        bail!(
            "output.history_interval = {hi} steps: the shear stage takes about {:.0} steps at \
             the engine's time step {:.3e} s, so the history would hold fewer than 10 rows of \
             it; choose at most {:.0}",
            shear_steps,
            world.dt,
            (shear_steps / 10.0).floor().max(1.0)
        );
    }
    Ok(())
}

pub fn resume(args: &ResumeArgs) -> Result<()> {
    resume_folder(&args.folder, args.stop_after)
}

/// The library side of `sandpack resume`: continues the run in `dir` from its checkpoint
/// (or restarts a run killed before its first one), stopping after `stop_after` steps if
/// that is not 0.
pub fn resume_folder(dir: &Path, stop_after: u64) -> Result<()> {
    if !dir.is_dir() {
        bail!(
            "{}: {}",
            dir.display(),
            if dir.exists() {
                "is a file, not a results folder"
            } else {
                "no such results folder"
            }
        );
    }
    let stale = folder::remove_stale_temps(dir)?;
    if stale > 0 {
        println!("removed {stale} temporary file(s) of an interrupted write");
    }
    let path = dir.join("checkpoint").join("state.bin");
    let exp_path = dir.join("experiment.toml");
    if !path.exists() {
        if folder::marker_kind(dir) == Some(OutputKind::Run) && exp_path.is_file() {
            // Killed before its first checkpoint: nothing to continue, so start again.
            let text = read_text(&exp_path)?;
            let exp = sandpack_config::from_toml(&text)
                .with_context(|| format!("experiment {}", exp_path.display()))?;
            println!(
                "{} has no checkpoint (the run stopped before its first); starting it again",
                dir.display()
            );
            let options = RunOptions {
                no_permeability: false,
                checkpoint_every: 20_000,
                stop_after,
            };
            // An imported pack's path was relative to the original experiment file, which
            // may have moved since: the run kept copies of what it imported.
            return start(dir, None, Inputs::Copied(dir), exp, text, options);
        }
        bail!(
            "{}: no checkpoint/state.bin to resume from, and not a folder `sandpack run` \
             created; run the experiment with `sandpack run <file> --out {}`",
            dir.display(),
            dir.display()
        );
    }
    let bytes = sandpack_io::read_checkpoint(&path)?;
    // The version leads the encoding, so an older layout is named before it fails to decode.
    #[derive(Deserialize)]
    struct Version {
        version: u32,
    }
    let (v, _) = postcard::take_from_bytes::<Version>(&bytes)
        .with_context(|| format!("{}: not a sandpack run state", path.display()))?;
    anyhow::ensure!(
        v.version == STATE_VERSION,
        "{}: run-state version {} (this sandpack reads {STATE_VERSION}); rerun the experiment \
         with this version or resume it with the sandpack that wrote it",
        path.display(),
        v.version
    );
    let state: RunState = postcard::from_bytes(&bytes)
        .with_context(|| format!("{}: not a sandpack run state", path.display()))?;
    let exp = sandpack_config::from_toml(&state.experiment_text)
        .with_context(|| format!("experiment stored in {}", path.display()))?;
    check_identity(dir, &path, &exp, &state)?;
    let mut world = World::from_checkpoint(&state.world)
        .with_context(|| format!("{}: engine state", path.display()))?;
    let proc = Procedure::from_bytes(&state.procedure)
        .with_context(|| format!("{}: procedure state", path.display()))?;
    println!(
        "resuming {} at step {} ({:?})",
        dir.display(),
        world.step,
        proc.stage
    );
    drive(dir, &exp, &mut world, proc, state, stop_after)
}

/// The checkpoint must be this folder's: its experiment and specimen fingerprints must be
/// those of the folder's `experiment.toml` and `specimen/pack.txt`.
fn check_identity(dir: &Path, path: &Path, exp: &Experiment, state: &RunState) -> Result<()> {
    let exp_path = dir.join("experiment.toml");
    let own_text = read_text(&exp_path)?;
    let own = sandpack_config::from_toml(&own_text)
        .with_context(|| format!("experiment {}", exp_path.display()))?;
    let (a, b) = (state.experiment_id, experiment_id(&own));
    if a != b || experiment_id(exp) != a {
        bail!(
            "{} belongs to another run: its experiment is '{}' (fingerprint {a:016x}), this \
             folder's {} is '{}' ({b:016x}); nothing was changed. Resume the folder the \
             checkpoint came from, or start this one again with `sandpack run {} --out {} --force`",
            path.display(),
            exp.name,
            exp_path.display(),
            own.name,
            exp_path.display(),
            dir.display()
        );
    }
    let pack_path = dir.join("specimen").join("pack.txt");
    let pack = sandpack_io::read_pack(&pack_path)?;
    let (a, b) = (state.specimen_id, specimen_id(&pack));
    if a != b {
        bail!(
            "{} belongs to another specimen: its fingerprint is {a:016x}, {} gives {b:016x} \
             ({} grains); nothing was changed. Resume the folder the checkpoint came from, or \
             start this one again with `sandpack run {} --out {} --force`",
            path.display(),
            pack_path.display(),
            pack.len(),
            exp_path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Copies of the imported pack and walls files into the results folder's `input/`, byte for
/// byte, so that the folder alone can start the run again (`sandpack resume` before the
/// first checkpoint) and says exactly what was tested.
fn keep_inputs(dir: &Path, imp: &ImportSpec, inputs: Inputs) -> Result<()> {
    use crate::convert::{INPUT_DIR, InputRole, input_copy};
    let folder = dir.join(INPUT_DIR);
    std::fs::create_dir_all(&folder).with_context(|| format!("creating {}", folder.display()))?;
    let files = std::iter::once((imp.pack.as_str(), InputRole::Pack))
        .chain(imp.walls.as_deref().map(|w| (w, InputRole::Walls)));
    for (file, role) in files {
        let src = inputs.path(file, role);
        let bytes = std::fs::read(&src).with_context(|| format!("reading {}", src.display()))?;
        sandpack_io::atomic_write(input_copy(dir, file, role), &bytes)?;
    }
    Ok(())
}

fn read_text(path: &Path) -> Result<String> {
    Ok(folder::read_input_text(
        path,
        "experiment",
        MAX_EXPERIMENT_BYTES,
    )?)
}

pub fn pack(args: &PackArgs) -> Result<()> {
    let (text, source) = experiment_text(args.experiment.as_deref())?;
    let exp = sandpack_config::from_toml(&text).with_context(|| format!("experiment {source}"))?;
    let plan = folder::check_output(&args.out, OutputKind::Pack, args.force)?;
    if let Some(imp) = &exp.specimen.import {
        let base = args
            .experiment
            .as_deref()
            .and_then(Path::parent)
            .unwrap_or(Path::new(""));
        let imported = crate::convert::import_pack(&exp, imp, Inputs::Beside(base))?;
        folder::prepare_output(&plan)?;
        return crate::convert::write_imported(&args.out, &imported);
    }
    let spec = make_specimen(&exp)?;
    check_specimen(&exp, &spec)?;
    folder::prepare_output(&plan)?;
    write_specimen(&args.out, &spec)?;
    println!(
        "{} particles, porosity {:.4}, coordination {:.2}; written to {}",
        spec.pack.len(),
        spec.summary.porosity,
        spec.summary.coordination_number,
        args.out.display()
    );
    Ok(())
}

/// The experiment file's text and a name for messages; the built-in default without a file.
fn experiment_text(path: Option<&Path>) -> Result<(String, String)> {
    Ok(match path {
        Some(p) => (read_text(p)?, p.display().to_string()),
        None => (
            DEFAULT_EXPERIMENT.to_string(),
            "built-in default".to_string(),
        ),
    })
}

/// Specimen stage: counts, radius expansion, floaters, material assignment (in memory).
fn make_specimen(exp: &Experiment) -> Result<specimen::Specimen> {
    let gsd = gsd::Gsd::from_bins(&exp.specimen.bins, 0.0).context("grain-size distribution")?;
    let mut packing = specimen::PackingParams::new(
        exp.specimen.geometry,
        exp.specimen.porosity,
        exp.specimen.seed,
    );
    packing.rounding = exp.specimen.rounding;
    packing.density = exp.material.density;
    let sim = exp.sim_params();
    packing.threads = sim.threads;
    let mut material = specimen::MaterialParams::thesis();
    material.law = sim.law;
    material.material = exp.material();
    material.wall_elasticity = exp.wall_elasticity();
    material.wall_friction = exp.material.wall_friction;
    material.viscous = sim.viscous;
    material.local_damping = exp.material.local_damping;
    let params = specimen::SpecimenParams {
        packing,
        floaters: exp.floater_params(),
        material: Some(material),
    };
    let bar = bar("{spinner} specimen: {msg} [{elapsed_precise}]");
    let spec = specimen::make_specimen(&gsd, &params, &mut |p| {
        bar.set_message(format!(
            "{} {}/{}  porosity {:.4}  wall stress {:.3e} Pa  step {}",
            p.stage, p.stage_index, p.stage_count, p.porosity, p.wall_stress, p.step
        ));
        bar.tick();
    })
    .context("specimen generation")?;
    bar.finish_and_clear();
    Ok(spec)
}

/// The pack (`pack.txt`, `pack.csv`, `pack.vtp`) and `specimen.json` into `dir`.
fn write_specimen(dir: &Path, spec: &specimen::Specimen) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    sandpack_io::write_pack_xyzr(dir.join("pack.txt"), &spec.pack)?;
    sandpack_io::write_pack_csv(dir.join("pack.csv"), &spec.pack)?;
    sandpack_io::vtk::write_spheres_vtp(dir.join("pack.vtp"), &spec.pack, &[])?;
    sandpack_io::table::write_json(dir.join("specimen.json"), &spec.summary)?;
    println!(
        "specimen: {} particles, porosity {:.4} (target {:.4}), coordination {:.2}, max overlap {:.2e} r, fabric ratio {:.3}",
        spec.pack.len(),
        spec.summary.porosity,
        spec.summary.target_porosity,
        spec.summary.coordination_number,
        spec.summary.overlap.max_over_radius,
        spec.summary.fabric_ratio
    );
    Ok(())
}

/// Largest surface gap bonded on the packed specimen, m. A radius-expansion pack at the
/// thesis's porosity is nearly stress-free, so few pairs overlap; the pairs the floater rule
/// counts as touching (gap ≤ its fraction of the smaller radius, taken here with the
/// smallest radius) are the ones cemented, as PFC bonded the contacts of its packs.
fn bond_gap(exp: &Experiment, pack: &sandpack_pack::Pack) -> f64 {
    let fraction = exp
        .floater_params()
        .map_or(specimen::FloaterParams::DEFAULT_GAP, |f| f.gap);
    fraction * pack.r_min()
}

fn bond_params(exp: &Experiment) -> Result<sandpack_dem::bond::BondParams> {
    exp.bond_params()
        .context("the experiment has no [bonds] section")
}

/// The engine world of the laboratory test: the specimen's grains with the experiment's
/// material, the rig's walls, rolling resistance and spin curbing.
/// The engine, the rig and the procedure for `pack`; the walls at `container`'s faces when
/// an imported pack came with its walls, otherwise touching the outermost grains.
fn lab_world(
    exp: &Experiment,
    pack: &sandpack_pack::Pack,
    container: Option<(glam::DVec3, glam::DVec3)>,
) -> Result<(World, Procedure, Option<SpinCurb>)> {
    let mut world = world_from_pack(pack, exp.sim_params(), exp.material())?;
    let rig = Rig::install_at(
        &mut world,
        exp.procedure.kind,
        exp.procedure.lateral,
        exp.wall_elasticity(),
        exp.material.wall_friction,
        container,
    )?;
    if let Some(p) = exp.rolling_params() {
        world.set_rolling(0, 0, Some(p));
    }
    let curb = match exp.rolling {
        RollingSpec::Curb { crf } => Some(SpinCurb::new(crf)?),
        _ => None,
    };
    let proc = Procedure::new(exp.procedure.clone(), &world, rig)?;
    Ok((world, proc, curb))
}

fn bar(template: &str) -> ProgressBar {
    let b = ProgressBar::new_spinner();
    b.set_style(ProgressStyle::with_template(template).unwrap_or(ProgressStyle::default_spinner()));
    b
}

/// Writes what the procedure hands over; errors are kept and reported after the step.
struct RunSink<'a> {
    dir: &'a Path,
    rows: &'a mut Vec<HistoryRow>,
    snapshots: &'a mut Vec<String>,
    pending: Vec<(Snapshot, String)>,
    error: Option<anyhow::Error>,
}

impl LabSink for RunSink<'_> {
    fn history(&mut self, row: &HistoryRow) {
        self.rows.push(row.clone());
    }
    fn snapshot(&mut self, snapshot: Snapshot, checkpoint: Vec<u8>) {
        let label = format!("strain-{:.3}", snapshot.axial_strain);
        if let Err(e) = write_snapshot(self.dir, &label, &snapshot, Some(&checkpoint)) {
            self.error.get_or_insert(e);
        }
        self.snapshots.push(label.clone());
        self.pending.push((snapshot, label));
    }
}

fn write_snapshot(dir: &Path, label: &str, s: &Snapshot, checkpoint: Option<&[u8]>) -> Result<()> {
    let d = dir.join("snapshots").join(label);
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    sandpack_io::table::write_json(d.join("snapshot.json"), s)?;
    sandpack_io::write_pack_xyzr(d.join("pack.txt"), &s.pack)?;
    sandpack_io::vtk::write_spheres_vtp(d.join("particles.vtp"), &s.pack, &[])?;
    if let Some(c) = checkpoint {
        sandpack_io::write_checkpoint(d.join("world.bin"), c)?;
    }
    Ok(())
}

fn perm_options(exp: &Experiment) -> PermOptions {
    use sandpack_lab::experiment::SolverKey;
    let mut o = PermOptions::default();
    o.solve.solver = sandpack_pnm::SolverKind::SHARED_PCG;
    if let Some(p) = &exp.permeability {
        o.radius_factor = p.control_radius;
        o.conductance = match p.conductance {
            ConductanceChoice::R4OverD => ConductanceModel::R4OverD,
            ConductanceChoice::Poiseuille => ConductanceModel::HagenPoiseuille,
            ConductanceChoice::AreaHydraulicRadius => ConductanceModel::AreaHydraulicRadius,
        };
        o.solve.viscosity_pa_s = p.viscosity;
        o.solve.solver = match p.solver {
            SolverKey::SharedPcg => sandpack_pnm::SolverKind::SHARED_PCG,
            SolverKey::Cholesky => sandpack_pnm::SolverKind::Cholesky,
        };
        o.tessellation = match p.tessellation {
            sandpack_lab::experiment::TessellationKey::Delaunay => {
                sandpack_pnm::Tessellation::Delaunay
            }
            sandpack_lab::experiment::TessellationKey::Power => sandpack_pnm::Tessellation::Power,
        };
    }
    o
}

/// The uncertainty options and the K0 of `[permeability]` (`None` = `spheres = "none"`).
fn perm_uncertainty(
    exp: &Experiment,
) -> (
    Option<sandpack_pnm::UncertaintyOptions>,
    sandpack_pnm::K0Choice,
) {
    use sandpack_lab::experiment::{K0Key, SpheresKey};
    use sandpack_pnm::{K0Choice, SphereSet, UncertaintyOptions};
    let Some(p) = &exp.permeability else {
        return (Some(UncertaintyOptions::default()), K0Choice::PerDirection);
    };
    let spheres = match p.spheres {
        SpheresKey::Centre6 => Some(SphereSet::Centre6),
        SpheresKey::Centre8 => Some(SphereSet::Centre8),
        SpheresKey::Centre => Some(SphereSet::Centre),
        SpheresKey::None => None,
    };
    let k0 = match p.k0 {
        K0Key::PerDirection => K0Choice::PerDirection,
        K0Key::Scalar => K0Choice::SphereFit,
    };
    let unc = spheres.map(|spheres| UncertaintyOptions {
        spheres,
        bootstrap: p.bootstrap,
        seed: p.seed,
        offset_tolerance: p.offset_tolerance,
    });
    (unc, k0)
}

/// Permeability of a snapshot with its uncertainty; with the consolidated reference, both
/// states on the same control spheres and regions and K0 per direction.
fn permeability(
    dir: &Path,
    exp: &Experiment,
    label: &str,
    s: &Snapshot,
    reference: Option<&sandpack_pnm::ReferenceState>,
) -> Result<(PermEntry, sandpack_pnm::Analysis)> {
    let mut opts = perm_options(exp);
    let (unc, k0) = perm_uncertainty(exp);
    let analyze = |opts: &PermOptions| {
        sandpack_pnm::analyze_set(&s.pack, opts, unc.as_ref(), reference.map(|r| (r, k0)))
    };
    let analysis = match analyze(&opts) {
        // A specimen narrower than the thesis's keeps the largest control sphere that fits,
        // shrunk by one grain so the shell stays inside the pack; said in the output.
        Err(sandpack_pnm::PnmError::ControlVolumeTooLarge { max_radius_m, .. })
            if exp
                .permeability
                .as_ref()
                .is_none_or(|p| p.control_radius == PermOptions::default().radius_factor) =>
        {
            opts.radius = Some(max_radius_m - s.pack.r_max());
            eprintln!(
                "note: {label}: the default control sphere (12 r_max) does not fit this specimen; using radius {:.4e} m",
                max_radius_m - s.pack.r_max()
            );
            analyze(&opts)
        }
        other => other,
    }
    .with_context(|| format!("permeability of snapshot {label}"))?;
    let d = dir.join("snapshots").join(label);
    crate::perm::write_outputs(&d.join("permeability"), &s.pack, &analysis, &opts, 0)?;
    let report = &analysis.report;
    let solid = s.pack.solid_volume();
    let bulk = exp
        .specimen
        .geometry
        .volume_in_box(s.boundary.lo, s.boundary.hi);
    let warnings = crate::perm::warnings(report);
    for w in &warnings {
        eprintln!("WARNING: {label}: permeability: {w}");
    }
    Ok((
        PermEntry {
            label: label.to_string(),
            axial_strain: s.axial_strain,
            headline: "tensor".into(),
            tensor_principal_m2: report.tensor.principal_m2,
            tensor_directions: report.tensor.principal_axes,
            tensor_k_over_k0: report.tensor_k_over_k0.unwrap_or([1.0; 3]),
            k0_used: report.reference_kind.clone(),
            k_iso_m2: report.sphere.k_iso,
            k_over_k0: report.ellipsoid.k_ratio,
            k_principal_m2: report.ellipsoid.k_m2,
            directions: report.ellipsoid.axes,
            uncertainty: analysis.uncertainty.clone(),
            warnings,
            porosity: 1.0 - solid / bulk,
        },
        analysis,
    ))
}

fn save_state(dir: &Path, state: &mut RunState, world: &World, proc: &Procedure) -> Result<()> {
    state.world = world.to_checkpoint();
    state.procedure = proc.to_bytes();
    let bytes = postcard::to_allocvec(state).context("encoding the run state")?;
    let d = dir.join("checkpoint");
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    sandpack_io::write_checkpoint(d.join("state.bin"), &bytes)?;
    write_history(dir, &state.rows)?;
    Ok(())
}

fn write_history(dir: &Path, rows: &[HistoryRow]) -> Result<()> {
    sandpack_io::table::write_csv_records(dir.join("history.csv"), rows)?;
    Ok(())
}

/// Consolidation and shear with checkpoints, snapshots, permeability and the final outputs.
fn drive(
    dir: &Path,
    exp: &Experiment,
    world: &mut World,
    mut proc: Procedure,
    mut state: RunState,
    stop_after: u64,
) -> Result<()> {
    let t0 = Instant::now() - std::time::Duration::from_secs_f64(state.seconds);
    let start_step = world.step;
    let target = exp.procedure.shear.axial_strain;
    let bar = bar("{spinner} {msg} [{elapsed_precise}]");
    loop {
        let chunk = state.checkpoint_every;
        let budget = if stop_after > 0 {
            let left = (start_step + stop_after).saturating_sub(world.step);
            if left == 0 {
                save_state(dir, &mut state, world, &proc)?;
                bar.finish_and_clear();
                println!(
                    "stopped at step {} as asked; continue with `sandpack resume {}`",
                    world.step,
                    dir.display()
                );
                return Ok(());
            }
            left.min(chunk)
        } else {
            chunk
        };
        let mut sink = RunSink {
            dir,
            rows: &mut state.rows,
            snapshots: &mut state.snapshots,
            pending: Vec::new(),
            error: None,
        };
        let stage_before = proc.stage;
        let step_before = world.step;
        let watch = Stopwatch::start();
        let progress = {
            let mut extra: Vec<&mut dyn Controller> = Vec::new();
            if let Some(c) = state.curb.as_mut() {
                extra.push(c);
            }
            proc.advance(world, budget, &mut extra, &mut sink)
                .with_context(|| format!("{stage_before:?} stage, near step {}", world.step))?
        };
        let n = world.particles.len();
        let stage_time = match stage_before {
            Stage::Consolidation => &mut state.timings.consolidation,
            _ => &mut state.timings.shear,
        };
        watch.add_to(stage_time, world.step - step_before, n);
        let pending = std::mem::take(&mut sink.pending);
        if let Some(e) = sink.error.take() {
            return Err(e);
        }
        for (snap, label) in pending {
            if !state.no_permeability {
                let watch = Stopwatch::start();
                match permeability(dir, exp, &label, &snap, state.perm_reference.as_ref()) {
                    Ok((entry, analysis)) => {
                        state.perm.push(entry);
                        // The specimen outgrew the reference's offset spheres: later snapshots
                        // reuse the set chosen inside both states (and the reference solved
                        // on it).
                        if analysis.refreshed_reference.is_some() {
                            state.perm_reference = analysis.refreshed_reference;
                        }
                    }
                    // The mechanical test is worth more than one analysis: say why, record
                    // it in the summary, go on.
                    Err(e) => {
                        let msg = format!("{e:#}");
                        bar.suspend(|| eprintln!("WARNING: {msg}; the run goes on"));
                        state.perm_errors.push(msg);
                    }
                }
                watch.add_to(&mut state.timings.permeability, 0, n);
            }
        }
        if let Some(row) = state.rows.last() {
            let eta = if row.axial_strain > 0.0 && proc.stage == Stage::Shear {
                // The shear stage runs at a constant platen speed, so its strain grows
                // linearly in steps and the time left scales with the strain left.
                let sheared = state.timings.shear.wall_seconds;
                let left = sheared * (target - row.axial_strain).max(0.0) / row.axial_strain;
                format!(
                    "  {:.0}% of shear, ETA {}",
                    100.0 * row.axial_strain / target,
                    clock(left)
                )
            } else {
                String::new()
            };
            bar.set_message(format!(
                "{:?}  step {}  εa {:.4}  σzz {:.4e} Pa  q {:.4e} Pa  εv {:+.4}{eta}",
                proc.stage,
                row.step,
                row.axial_strain,
                row.sigma_zz_platens,
                row.deviatoric_stress,
                row.volumetric_strain
            ));
            bar.tick();
        }
        match progress {
            Progress::Running => {}
            Progress::Consolidated => {
                bar.suspend(|| println!("consolidated at step {}", world.step));
                // The summary's reference is this state, not the last sampled row.
                if state.rows.last().is_none_or(|r| r.step != world.step) {
                    state.rows.push(proc.history_row(world));
                }
                let watch = Stopwatch::start();
                let snap = proc.snapshot(world, 0.0);
                write_snapshot(dir, "consolidated", &snap, Some(&world.to_checkpoint()))?;
                watch.add_to(&mut state.timings.output, 0, n);
                state.snapshots.push("consolidated".into());
                if !state.no_permeability {
                    let watch = Stopwatch::start();
                    match permeability(dir, exp, "consolidated", &snap, None) {
                        Ok((entry, analysis)) => {
                            state.perm_reference = Some(analysis.state);
                            state.perm.push(entry);
                        }
                        // Without the reference state no later K/K0 means anything: the
                        // analyses stop here, and the summary says why.
                        Err(e) => {
                            let msg = format!("{e:#}");
                            bar.suspend(|| {
                                eprintln!(
                                    "WARNING: {msg}; the run goes on without permeability \
                                     analyses"
                                )
                            });
                            state.perm_errors.push(msg);
                            state.no_permeability = true;
                        }
                    }
                    watch.add_to(&mut state.timings.permeability, 0, n);
                }
                if let Some(b) = exp.bonds
                    && b.install == BondInstall::AfterConsolidation
                    && !state.bonds_installed
                {
                    let n = world.install_bonds(bond_params(exp)?, 0.0);
                    bar.suspend(|| {
                        println!("installed {n} parallel bonds on the consolidated specimen")
                    });
                    state.bonds_installed = true;
                }
            }
            Progress::Done => break,
        }
        state.seconds = t0.elapsed().as_secs_f64();
        let watch = Stopwatch::start();
        save_state(dir, &mut state, world, &proc)?;
        watch.add_to(&mut state.timings.output, 0, n);
    }
    bar.finish_and_clear();
    state.seconds = t0.elapsed().as_secs_f64();
    save_state(dir, &mut state, world, &proc)?;
    finish(dir, exp, world, &mut state)
}

/// The headline tensor K/K0 against strain with 95 % error bars, the thesis's ellipsoid
/// K/K0 beside it, and the tensor's principal axes on a net.
fn permeability_figures(figs: &Path, perm: &[PermEntry]) -> Result<()> {
    let x = |p: &PermEntry| 100.0 * p.axial_strain;
    let tensor: Vec<Series> = (0..3)
        .map(|k| {
            Series::new(
                format!("tensor k{}/K0", k + 1),
                perm.iter().map(|p| (x(p), p.tensor_k_over_k0[k])).collect(),
            )
        })
        .collect();
    let bars = |f: &dyn Fn(&sandpack_pnm::Uncertainty) -> Option<[[f64; 2]; 3]>| {
        (0..3)
            .map(|k| {
                perm.iter()
                    .filter_map(|p| {
                        let ci = p.uncertainty.as_ref().and_then(f)?;
                        Some((x(p), ci[k][0], ci[k][1]))
                    })
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    let tensor_bars = bars(&|u| u.tensor_ratio.as_ref().map(|t| t.ci95));
    // The reference normalised by itself per direction is 1 exactly.
    let ell = |p: &PermEntry, k: usize| {
        if p.k0_used == "self" {
            1.0
        } else {
            p.k_over_k0[k]
        }
    };
    let ellipsoid: Vec<Series> = (0..3)
        .map(|k| {
            Series::new(
                format!("ellipsoid K{}/K0 (thesis)", k + 1),
                perm.iter().map(|p| (x(p), ell(p, k))).collect(),
            )
        })
        .collect();
    let ellipsoid_bars: Vec<Vec<(f64, f64, f64)>> = (0..3)
        .map(|k| {
            perm.iter()
                .filter(|p| p.k0_used != "self")
                .filter_map(|p| {
                    let ci = p.uncertainty.as_ref()?.ellipsoid_ratio.ci95;
                    Some((x(p), ci[k][0], ci[k][1]))
                })
                .collect()
        })
        .collect();
    let k0 = perm
        .iter()
        .find(|p| p.k0_used != "self")
        .map_or("per-direction", |p| p.k0_used.as_str())
        .to_string();
    plot::error_bar_chart(
        figs.join("permeability_ratio"),
        &Axes::new(
            format!("Permeability tensor (K0 {k0}, 95 % intervals)"),
            "axial strain [%]",
            "K / K0 along each principal axis",
        ),
        &tensor,
        &tensor_bars,
    )?;
    plot::error_bar_chart(
        figs.join("permeability_ratio_ellipsoid"),
        &Axes::new(
            format!("√(K/K0) ellipsoid, thesis view (K0 {k0}, 95 % intervals)"),
            "axial strain [%]",
            "K / K0",
        ),
        &ellipsoid,
        &ellipsoid_bars,
    )?;
    // Principal axes of every state: the path of k1 and k3 through the test.
    plot::axis_net(
        figs.join("permeability_axes"),
        &plot::AxisNet {
            title: "Tensor principal axes through the test".into(),
            class_names: (1..=3).map(|k| format!("k{k} axis")).collect(),
            samples: (0..3)
                .map(|k| perm.iter().map(|p| p.tensor_directions[k]).collect())
                .collect(),
            means: perm
                .last()
                .map_or(vec![[0.0, 0.0, 1.0]; 3], |p| p.tensor_directions.to_vec()),
            note: "small dots: every snapshot; large dots: the last".into(),
        },
    )?;
    Ok(())
}

/// The permeability lines of the printed summary: the tensor first. With the uncertainty,
/// the headline is its mean over every control sphere and bootstrap replicate with the 95 %
/// interval (one sphere's value can lie outside the interval of all of them, so the two are
/// never printed as one figure); the centre sphere's values follow, named as such.
fn print_permeability(perm: &[PermEntry]) {
    let triple = |v: [f64; 3]| format!("{:.3} {:.3} {:.3}", v[0], v[1], v[2]);
    for p in perm {
        let u = p.uncertainty.as_ref();
        match u {
            Some(u) => {
                let r = u.tensor_ratio.as_ref();
                let ratio = match r {
                    Some(r) => (0..3)
                        .map(|k| {
                            format!(
                                "{:.3} [{:.3}, {:.3}]",
                                r.mean[k], r.ci95[k][0], r.ci95[k][1]
                            )
                        })
                        .collect::<Vec<_>>()
                        .join(" "),
                    None => "1 1 1".into(),
                };
                let t = &u.tensor_m2;
                let a = t.axes[0];
                println!(
                    "  {:>16}: tensor k/K0 = {ratio} (K0 {}; mean and 95 % interval of {} control spheres × bootstrap)",
                    p.label,
                    p.k0_used,
                    u.spheres.len()
                );
                println!(
                    "  {:>16}  k1 = {:.4e} m² [{:.4e}, {:.4e}] along ({:+.2}, {:+.2}, {:+.2}) within {:.0}°; anisotropy k1/k3 = {:.3} [{:.3}, {:.3}]: {}",
                    "",
                    t.mean[0],
                    t.ci95[0][0],
                    t.ci95[0][1],
                    a[0],
                    a[1],
                    a[2],
                    t.cone95_deg[0],
                    t.anisotropy_mean,
                    t.anisotropy_ci95[0],
                    t.anisotropy_ci95[1],
                    if t.anisotropic {
                        "anisotropic"
                    } else {
                        "not distinguishable from isotropic"
                    }
                );
                println!(
                    "  {:>16}  centre sphere: tensor k/K0 = {}, ellipsoid K/K0 = {} (thesis view), K_iso {:.4e} m²",
                    "",
                    triple(p.tensor_k_over_k0),
                    triple(p.k_over_k0),
                    p.k_iso_m2
                );
            }
            None => {
                let a = p.tensor_directions[0];
                println!(
                    "  {:>16}: tensor k/K0 = {} (K0 {}; one control sphere, no interval), k1 = {:.4e} m² along ({:+.2}, {:+.2}, {:+.2})",
                    p.label,
                    triple(p.tensor_k_over_k0),
                    p.k0_used,
                    p.tensor_principal_m2[0],
                    a[0],
                    a[1],
                    a[2]
                );
                println!(
                    "  {:>16}  ellipsoid K/K0 = {} (thesis view), K_iso {:.4e} m²",
                    "",
                    triple(p.k_over_k0),
                    p.k_iso_m2
                );
            }
        }
        for w in &p.warnings {
            println!("  {:>16}  WARNING: {w}", "");
        }
    }
}

/// Seconds as `1h02m03s`, `4m05s` or `6s`.
fn clock(seconds: f64) -> String {
    let s = seconds.round().max(0.0) as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

/// Cracks, figures and `summary.json`.
fn finish(dir: &Path, exp: &Experiment, world: &World, state: &mut RunState) -> Result<()> {
    let watch = Stopwatch::start();
    sandpack_io::table::write_json(dir.join("cracks.json"), &world.cracks)?;
    sandpack_io::table::write_cracks_csv(dir.join("cracks.csv"), &world.cracks)?;
    sandpack_io::vtk::write_cracks_vtp(dir.join("cracks.vtp"), &world.cracks)?;
    let shear: Vec<&HistoryRow> = state
        .rows
        .iter()
        .filter(|r| r.stage != sandpack_lab::history::StageName::Consolidation)
        .collect();
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs).with_context(|| format!("creating {}", figs.display()))?;
    let pts = |f: &dyn Fn(&HistoryRow) -> f64| -> Vec<(f64, f64)> {
        shear
            .iter()
            .map(|r| (100.0 * r.axial_strain, f(r)))
            .collect()
    };
    plot::line_chart(
        figs.join("deviatoric_stress"),
        &Axes::new(
            "Deviatoric stress",
            "axial strain [%]",
            "q = σzz − σlateral [kPa]",
        ),
        &[Series::new(
            exp.name.clone(),
            pts(&|r| r.deviatoric_stress / 1e3),
        )],
        false,
    )?;
    plot::line_chart(
        figs.join("volumetric_strain"),
        &Axes::new(
            "Volumetric strain (compression positive)",
            "axial strain [%]",
            "volumetric strain [%]",
        ),
        &[Series::new(
            exp.name.clone(),
            pts(&|r| 100.0 * r.volumetric_strain),
        )],
        false,
    )?;
    plot::line_chart(
        figs.join("cracks"),
        &Axes::new("Micro-cracks (broken bonds)", "axial strain [%]", "cracks"),
        &[
            Series::new("tensile", pts(&|r| r.bonds_broken_tensile as f64)),
            Series::new("shear", pts(&|r| r.bonds_broken_shear as f64)),
        ],
        false,
    )?;
    if state.perm.len() > 1 {
        permeability_figures(&figs, &state.perm)?;
    }
    // Everything but summary.json itself is in the output time it reports.
    watch.add_to(&mut state.timings.output, 0, world.particles.len());
    let summary = summarize(exp, world, state);
    sandpack_io::table::write_json(dir.join("summary.json"), &summary)?;
    println!(
        "peak deviatoric stress {:.4e} Pa at axial strain {:.4}; max dilation {:+.4}; porosity {:.4} → {:.4}; {} tensile and {} shear cracks; {:.1} s",
        summary.peak_deviatoric_pa,
        summary.axial_strain_at_peak,
        summary.max_dilation,
        summary.initial_porosity,
        summary.final_porosity,
        summary.cracks_tensile,
        summary.cracks_shear,
        summary.wall_seconds
    );
    print_permeability(&summary.permeability);
    for e in &summary.permeability_errors {
        println!("permeability analysis failed: {e}");
    }
    let t = &summary.timings;
    println!(
        "time: specimen {:.1} s, consolidation {:.1} s ({} steps, {:.3e} particle-steps/s), shear {:.1} s ({} steps, {:.3e} particle-steps/s), permeability {:.1} s, output {:.1} s",
        t.specimen.wall_seconds,
        t.consolidation.wall_seconds,
        t.consolidation.steps,
        t.consolidation.particle_steps_per_second,
        t.shear.wall_seconds,
        t.shear.steps,
        t.shear.particle_steps_per_second,
        t.permeability.wall_seconds,
        t.output.wall_seconds
    );
    // The one-page report (`sandpack report`); one that cannot be drawn loses nothing.
    match crate::report::write(dir) {
        Ok(p) => println!("report: {}", p.display()),
        Err(e) => eprintln!("warning: no report written: {e:#}"),
    }
    println!("results in {}", dir.display());
    Ok(())
}

fn summarize(exp: &Experiment, world: &World, state: &RunState) -> RunSummary {
    let shear: Vec<&HistoryRow> = state
        .rows
        .iter()
        .filter(|r| r.stage != sandpack_lab::history::StageName::Consolidation)
        .collect();
    let peak = shear
        .iter()
        .copied()
        .max_by(|a, b| a.deviatoric_stress.total_cmp(&b.deviatoric_stress));
    let last = state.rows.last();
    let t = exp.procedure.consolidation.target;
    let (tensile, shear_cracks) = world.cracks.iter().fold((0, 0), |(a, b), c| match c.mode {
        sandpack_pack::CrackMode::Tensile => (a + 1, b),
        sandpack_pack::CrackMode::Shear => (a, b + 1),
    });
    // Both ends from the history (widths method), so the ratio compares like with like
    // whether or not the permeability analyses ran; the reference is the consolidated state.
    let initial = state
        .rows
        .iter()
        .rev()
        .find(|r| r.stage == sandpack_lab::history::StageName::Consolidation)
        .or(shear.first().copied())
        .map_or(f64::NAN, |r| r.porosity);
    let final_porosity = last.map_or(f64::NAN, |r| r.porosity);
    let confining = match exp.procedure.kind {
        ProcedureKind::Oedometer => last.map_or(f64::NAN, |r| r.sigma_xx_boundary),
        _ => t.xx.min(t.yy),
    };
    RunSummary {
        name: exp.name.clone(),
        procedure: match exp.procedure.kind {
            ProcedureKind::Oedometer => "oedometer",
            ProcedureKind::Triaxial => "triaxial",
            ProcedureKind::TrueTriaxial => "true-triaxial",
        }
        .to_string(),
        particles: world.particles.len(),
        sigma_xx_pa: t.xx,
        sigma_yy_pa: t.yy,
        sigma_zz_consolidation_pa: t.zz,
        confining_pa: confining,
        peak_deviatoric_pa: peak.map_or(f64::NAN, |r| r.deviatoric_stress),
        peak_axial_stress_pa: peak.map_or(f64::NAN, |r| r.sigma_zz_platens),
        axial_strain_at_peak: peak.map_or(f64::NAN, |r| r.axial_strain),
        final_axial_strain: last.map_or(f64::NAN, |r| r.axial_strain),
        final_deviatoric_pa: last.map_or(f64::NAN, |r| r.deviatoric_stress),
        max_dilation: shear
            .iter()
            .map(|r| r.volumetric_strain)
            .fold(f64::INFINITY, f64::min),
        final_volumetric_strain: last.map_or(f64::NAN, |r| r.volumetric_strain),
        initial_porosity: initial,
        final_porosity,
        porosity_ratio: final_porosity / initial,
        k0_lateral: last.map_or(f64::NAN, |r| {
            0.5 * (r.sigma_xx_boundary + r.sigma_yy_boundary) / r.sigma_zz_platens
        }),
        cracks_tensile: tensile,
        cracks_shear: shear_cracks,
        permeability: state.perm.clone(),
        permeability_errors: state.perm_errors.clone(),
        steps: world.step,
        wall_seconds: state.seconds,
        timings: state.timings.clone(),
        provenance: Provenance::current(),
    }
}
