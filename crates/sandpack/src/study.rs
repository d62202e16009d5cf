//! `sandpack study`: a family of experiments that differ in a few keys, run one after another
//! into one folder, with the comparison table and figures the thesis reports for its sweeps
//! (chapter 3.3–3.4: confining pressure with its curbing factor, horizontal stress anisotropy,
//! cohesion, grain-size distribution; Tables 3.4–3.10).
//!
//! A study file names a base experiment (a file, relative to the study file, or an inline
//! `[base]` table) and what to vary:
//!
//! ```toml
//! name = "confining-pressure"
//! base = "thesis-cylinder-50psi.toml"
//!
//! # Keys listed in one sweep vary together (value i of every key makes case i) ...
//! [[sweep]]
//! labels = ["50psi", "200psi", "400psi"]
//! set = { "consolidation.confining" = ["50 psi", "200 psi", "400 psi"], "rolling.crf" = [10, 15, 50] }
//!
//! # ... and several sweeps combine every case of one with every case of the next.
//! # Single cases can be added by hand:
//! [[case]]
//! label = "400psi-no-curb"
//! set = { "consolidation.confining" = "400 psi", "rolling.crf" = 0 }
//! ```
//!
//! Keys are dotted paths into the experiment file; every case is checked as a whole
//! experiment before anything runs, so a bad value is reported with its case and key and
//! nothing is written. Each case is an ordinary results folder (`cases/<label>/`): a killed
//! study continues where it stopped — finished cases are kept, a case with a checkpoint is
//! resumed, one killed before its first checkpoint starts again.
//!
//! Per-case figures of merit in `study.csv` / `study.json`: peak deviatoric stress and the
//! strain at peak, the mobilised friction angle sin φ = (σ1 − σ3)/(σ1 + σ3), the largest
//! dilatancy angle from total strains sin ψ = −ε̇v/(2ε̇a − ε̇v) (triaxial compression,
//! compression positive; Vermeer & de Borst 1984), the porosity change, micro-cracks and the
//! final principal permeability ratios; and, when two or more confining pressures were run,
//! the failure envelope of `sandpack envelope`.

use crate::analyze::envelope;
use crate::run::{self, RunSummary};
use anyhow::{Context, Result, bail};
use sandpack_analysis::strength;
use sandpack_io::plot::{self, Axes, Series};
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct StudyArgs {
    /// Study file (TOML): a base experiment and the keys to vary.
    pub study: PathBuf,
    /// Study folder (one results folder per case under `cases/`).
    #[arg(long, default_value = "study")]
    pub out: PathBuf,
    /// Steps between checkpoints of each case.
    #[arg(long, default_value_t = 20_000)]
    pub checkpoint_every: u64,
    /// Skip the permeability analyses.
    #[arg(long)]
    pub no_permeability: bool,
    /// Check the study and write the cases' experiment files, run nothing.
    #[arg(long)]
    pub plan: bool,
    /// A labelled preview: every grain diameter multiplied by this factor
    /// (`specimen.size_scale`), so the same specimen holds about factor³ fewer grains. Every
    /// output of the study says it is a preview.
    #[arg(long, value_name = "SIZE_SCALE")]
    pub preview: Option<f64>,
    /// Do not write `report.html` at the end.
    #[arg(long)]
    pub no_report: bool,
    /// Run the cases as a Slurm job array (one case per task) instead of here, followed by
    /// a job that builds the comparison and the report when they are done.
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition (default: the study file's [slurm] partition, else the cluster's).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Slurm time limit per case, e.g. 02:00:00 (default: the study file's, else 04:00:00).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// CPUs per case (default: the study file's, else 2); the case runs on as many threads.
    #[arg(long, requires = "slurm")]
    pub cpus_per_task: Option<u32>,
    /// Memory per case, e.g. 4G (default: the study file's, else 4G).
    #[arg(long, requires = "slurm")]
    pub mem: Option<String>,
    /// Write the Slurm scripts but do not submit them.
    #[arg(long, requires = "slurm")]
    pub no_submit: bool,
    /// Build the comparison table and the report from the cases finished so far; run nothing.
    #[arg(long, conflicts_with = "slurm")]
    pub collect: bool,
    /// Run only this case (its label, as `--plan` lists them), e.g. to share the cases of a
    /// study between machines or processes; also the Slurm array task's entry point.
    #[arg(long)]
    pub case: Option<String>,
    /// Stop the running case after this many mechanical steps (leaving it resumable); the
    /// study then stops too. 0 = run to the end.
    #[arg(long, default_value_t = 0, hide = true)]
    pub stop_after: u64,
}

/// Top-level keys of a study file.
const STUDY_KEYS: [&str; 6] = ["name", "base", "sweep", "case", "reference", "slurm"];

/// What a study file says besides its cases: the thesis tables it is compared with and the
/// Slurm resources of one case.
#[derive(Debug, Clone, Default)]
pub struct StudyMeta {
    pub references: Vec<PathBuf>,
    pub slurm: crate::slurm::Resources,
}

/// The `reference` and `[slurm]` keys of a study file; `dir` resolves relative paths.
pub fn meta(text: &str, dir: &Path, source: &str) -> Result<StudyMeta> {
    let mut root: toml::Table =
        toml::from_str(text).with_context(|| format!("{source}: not a study file"))?;
    let references = match root.remove("reference") {
        None => vec![],
        Some(toml::Value::String(p)) => vec![dir.join(p)],
        Some(toml::Value::Array(a)) => a
            .into_iter()
            .map(|v| match v {
                toml::Value::String(p) => Ok(dir.join(p)),
                other => {
                    bail!("{source}: 'reference' holds {other}; it is a file or a list of files")
                }
            })
            .collect::<Result<_>>()?,
        Some(v) => bail!("{source}: 'reference' = {v} must be a file or a list of files"),
    };
    for r in &references {
        crate::reference::load(r).with_context(|| format!("{source}: 'reference'"))?;
    }
    let slurm = match root.remove("slurm") {
        None => crate::slurm::Resources::default(),
        Some(v) => crate::slurm::Resources::from_toml(v, &format!("{source}: [slurm]"))?,
    };
    Ok(StudyMeta { references, slurm })
}

/// Dotted keys and the values a case gives them.
type Settings = Vec<(String, toml::Value)>;

/// Shear-stage history of a case: (axial strain, deviatoric stress Pa, volumetric strain).
type Curve = Vec<(f64, f64, f64)>;

/// One experiment of the study: its label, the keys it sets and the resolved experiment text.
#[derive(Debug, Clone)]
pub struct Case {
    pub label: String,
    pub set: Vec<(String, toml::Value)>,
    /// Keys removed from the base (e.g. `specimen.distribution` when a case gives `bins`).
    pub unset: Vec<String>,
    pub text: String,
}

/// Study file → cases, each checked as a complete experiment. `dir` resolves a relative
/// `base` path; `source` names the file in messages.
pub fn plan(text: &str, dir: &Path, source: &str) -> Result<(String, Vec<Case>)> {
    let mut root: toml::Table =
        toml::from_str(text).with_context(|| format!("{source}: not a study file"))?;
    for key in root.keys() {
        if !STUDY_KEYS.contains(&key.as_str()) {
            bail!(
                "{source}: unknown key '{key}' (allowed: {})",
                STUDY_KEYS.join(", ")
            );
        }
    }
    root.remove("reference");
    root.remove("slurm");
    let name = match root.remove("name") {
        Some(toml::Value::String(s)) if !s.trim().is_empty() => s,
        Some(v) => bail!("{source}: 'name' = {v} must be a non-empty string"),
        None => bail!("{source}: missing 'name' (a string naming the study)"),
    };
    let base: toml::Table = match root.remove("base") {
        Some(toml::Value::String(p)) => {
            let path = dir.join(&p);
            let t = std::fs::read_to_string(&path).with_context(|| {
                format!("{source}: 'base' = \"{p}\": reading {}", path.display())
            })?;
            toml::from_str(&t).with_context(|| format!("{}: not TOML", path.display()))?
        }
        Some(toml::Value::Table(t)) => t,
        Some(v) => bail!("{source}: 'base' = {v} must be a file name or a table"),
        None => bail!("{source}: missing 'base' (an experiment file or an inline [base] table)"),
    };

    // Every sweep is a list of alternatives; the study is their product.
    type CasePlan = (Vec<String>, Vec<(String, toml::Value)>, Vec<String>);
    let mut cases: Vec<CasePlan> = vec![(vec![], vec![], vec![])];
    let sweeps = match root.remove("sweep") {
        None => vec![],
        Some(toml::Value::Array(a)) => a,
        Some(v) => bail!("{source}: 'sweep' = {v} must be an array of tables ([[sweep]])"),
    };
    for (i, sw) in sweeps.into_iter().enumerate() {
        let alts = sweep_alternatives(sw, &format!("{source}: sweep {}", i + 1))?;
        let mut next = Vec::with_capacity(cases.len() * alts.len());
        for (labels, set, _) in &cases {
            for (label, alt) in &alts {
                let mut l = labels.clone();
                l.push(label.clone());
                let mut s = set.clone();
                s.extend(alt.iter().cloned());
                next.push((l, s, vec![]));
            }
        }
        cases = next;
    }
    if cases.len() == 1 && cases[0].1.is_empty() {
        cases.clear();
    }
    let extra = match root.remove("case") {
        None => vec![],
        Some(toml::Value::Array(a)) => a,
        Some(v) => bail!("{source}: 'case' = {v} must be an array of tables ([[case]])"),
    };
    for (i, c) in extra.into_iter().enumerate() {
        let what = format!("{source}: case {}", i + 1);
        let toml::Value::Table(mut t) = c else {
            bail!("{what}: must be a table with 'label' and 'set'");
        };
        let label = match t.remove("label") {
            Some(toml::Value::String(s)) => s,
            _ => bail!("{what}: needs 'label' (a string)"),
        };
        let set = match t.remove("set") {
            Some(toml::Value::Table(s)) => s.into_iter().collect::<Vec<_>>(),
            None => vec![],
            _ => bail!("{what}: 'set' must be a table of dotted keys and values"),
        };
        let unset = string_list(t.remove("unset"), &what, "unset")?.unwrap_or_default();
        if let Some(k) = t.keys().next() {
            bail!("{what}: unknown key '{k}' (allowed: label, set, unset)");
        }
        if set.is_empty() && unset.is_empty() {
            bail!("{what}: sets nothing");
        }
        cases.push((vec![label], set, unset));
    }
    if cases.is_empty() {
        bail!("{source}: no cases (add a [[sweep]] or a [[case]])");
    }

    let mut seen = BTreeSet::new();
    let mut out = Vec::with_capacity(cases.len());
    for (labels, set, unset) in cases {
        let label = labels.join("_");
        check_label(&label, source)?;
        if !seen.insert(label.clone()) {
            bail!("{source}: two cases are labelled '{label}' (labels name folders)");
        }
        let mut exp = base.clone();
        for key in &unset {
            unset_path(&mut exp, key)
                .with_context(|| format!("{source}: case '{label}', unset '{key}'"))?;
        }
        for (key, value) in &set {
            set_path(&mut exp, key, value.clone())
                .with_context(|| format!("{source}: case '{label}', key '{key}'"))?;
        }
        exp.insert(
            "name".into(),
            toml::Value::String(format!("{name}-{label}")),
        );
        let text = toml::to_string(&exp).context("writing a case's experiment")?;
        let case = Case {
            label,
            set,
            unset,
            text,
        };
        sandpack_config::from_toml(&case.text)
            .with_context(|| format!("{source}: case '{}' ({})", case.label, settings(&case)))?;
        out.push(case);
    }
    Ok((name, out))
}

/// The alternatives of one `[[sweep]]`: value i of every key, labelled.
fn sweep_alternatives(sw: toml::Value, what: &str) -> Result<Vec<(String, Settings)>> {
    let toml::Value::Table(mut t) = sw else {
        bail!("{what}: must be a table with 'set' (and optionally 'labels')");
    };
    let set = match t.remove("set") {
        Some(toml::Value::Table(s)) if !s.is_empty() => s,
        _ => bail!("{what}: needs 'set', a table of dotted keys each with a list of values"),
    };
    let labels = string_list(t.remove("labels"), what, "labels")?;
    if let Some(k) = t.keys().next() {
        bail!("{what}: unknown key '{k}' (allowed: set, labels)");
    }
    let mut n = None;
    let mut columns = Vec::new();
    for (key, v) in set {
        let toml::Value::Array(values) = v else {
            bail!("{what}: '{key}' = {v} must be a list of values (one per case)");
        };
        match n {
            None => n = Some(values.len()),
            Some(m) if m != values.len() => bail!(
                "{what}: '{key}' has {} values, the other keys {m}; keys of one sweep vary \
                 together, so their lists must be equally long",
                values.len()
            ),
            _ => {}
        }
        columns.push((key, values));
    }
    let n = n.unwrap_or(0);
    if n == 0 {
        bail!("{what}: the value lists are empty");
    }
    if let Some(l) = &labels
        && l.len() != n
    {
        bail!("{what}: {} labels for {n} cases", l.len());
    }
    Ok((0..n)
        .map(|i| {
            let set: Settings = columns
                .iter()
                .map(|(k, vs)| (k.clone(), vs[i].clone()))
                .collect();
            let label = match &labels {
                Some(l) => l[i].clone(),
                None => default_label(&set),
            };
            (label, set)
        })
        .collect())
}

/// An optional list of strings (`labels`, `unset`).
fn string_list(v: Option<toml::Value>, what: &str, key: &str) -> Result<Option<Vec<String>>> {
    match v {
        None => Ok(None),
        Some(toml::Value::Array(a)) => a
            .into_iter()
            .map(|v| match v {
                toml::Value::String(s) => Ok(s),
                other => bail!("{what}: '{key}' holds {other}; it is a list of strings"),
            })
            .collect::<Result<Vec<_>>>()
            .map(Some),
        Some(v) => bail!("{what}: '{key}' = {v} must be a list of strings"),
    }
}

/// `consolidation.confining = "50 psi"` → `confining-50psi`.
fn default_label(set: &[(String, toml::Value)]) -> String {
    set.iter()
        .map(|(k, v)| {
            let key = k.rsplit('.').next().unwrap_or(k);
            let value = match v {
                toml::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            let value: String = value
                .chars()
                .filter(|c| !c.is_whitespace())
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' {
                        c
                    } else {
                        '-'
                    }
                })
                .collect();
            format!("{key}-{value}")
        })
        .collect::<Vec<_>>()
        .join("_")
}

fn check_label(label: &str, source: &str) -> Result<()> {
    let ok = !label.is_empty()
        && label != "."
        && label != ".."
        && label
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
    if !ok {
        bail!(
            "{source}: case label '{label}' is not a folder name (allowed: letters, digits, \
             '-', '_', '.')"
        );
    }
    Ok(())
}

/// Sets `a.b.c` in a TOML table, creating the tables on the way.
fn set_path(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("not a dotted key path");
    }
    let mut t = table;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            other => bail!(
                "'{}' is {other} in the base experiment, not a table",
                parts[..=i].join(".")
            ),
        };
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Removes `a.b.c` from a TOML table; the key must be there.
fn unset_path(table: &mut toml::Table, key: &str) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        t = match t.get_mut(*p) {
            Some(toml::Value::Table(inner)) => inner,
            _ => bail!("the base experiment has no table '{p}'"),
        };
    }
    if t.remove(parts[parts.len() - 1]).is_none() {
        bail!("the base experiment has no such key");
    }
    Ok(())
}

/// One row of `study.csv`.
#[derive(Debug, Serialize)]
pub struct StudyRow {
    pub label: String,
    /// The keys this case sets, `key = value; …`.
    pub settings: String,
    pub particles: usize,
    pub sigma_xx_pa: f64,
    pub sigma_yy_pa: f64,
    pub peak_deviatoric_pa: f64,
    pub axial_strain_at_peak: f64,
    pub final_deviatoric_pa: f64,
    /// Mobilised friction angle at peak, degrees.
    pub peak_friction_angle_deg: f64,
    /// Largest dilatancy angle from total strains over any 1 % of axial strain, degrees.
    pub max_dilatancy_angle_deg: f64,
    pub max_dilation: f64,
    pub final_volumetric_strain: f64,
    pub initial_porosity: f64,
    pub final_porosity: f64,
    pub porosity_ratio: f64,
    pub cracks_tensile: u64,
    pub cracks_shear: u64,
    /// Principal K/K0 at the last permeability snapshot (largest first); NaN without one.
    pub k1_over_k0: f64,
    pub k2_over_k0: f64,
    pub k3_over_k0: f64,
    pub wall_seconds: f64,
}

#[derive(Serialize)]
struct StudyFile<'a> {
    name: &'a str,
    /// Set when the study ran as a preview (grain diameters multiplied by it).
    preview_size_scale: Option<f64>,
    cases: &'a [StudyRow],
    /// Every case: finished, failed (with why) or not finished yet.
    status: &'a [CaseStatus],
    envelope: Option<String>,
    envelope_error: Option<String>,
    /// sandpack against the thesis's published numbers (`comparison.csv`).
    comparison: &'a [crate::reference::ComparisonRow],
}

/// Folder of the error message of a case that failed (`<study>/failed/<label>.txt`).
pub const FAILED_DIR: &str = "failed";

/// How one case ended in this invocation.
enum Outcome {
    Finished,
    /// Stopped on purpose (`--stop-after`), resumable.
    Stopped,
}

pub fn study(args: &StudyArgs) -> Result<()> {
    let source = args.study.display().to_string();
    let text = sandpack_io::folder::read_input_text(&args.study, "study", 1 << 20)?;
    let dir = args.study.parent().unwrap_or(Path::new("."));
    let (name, mut cases) = plan(&text, dir, &source)?;
    let meta = meta(&text, dir, &source)?;
    anyhow::ensure!(args.checkpoint_every > 0, "--checkpoint-every must be ≥ 1");
    let mut stored_text = text.clone();
    if let Some(f) = args.preview {
        anyhow::ensure!(
            f.is_finite() && f > 1.0 && f <= 10.0,
            "--preview {f}: the size scale of a preview must be in (1, 10]"
        );
        preview_cases(&mut cases, f, &source)?;
        // A preview and a full study never share a folder: the stored text differs.
        stored_text = format!("# PREVIEW: specimen.size_scale = {f}\n{text}");
    }
    if let Some(only) = &args.case
        && !cases.iter().any(|c| &c.label == only)
    {
        bail!("{source}: no case labelled '{only}'");
    }
    // Everything that can be refused is refused before a file is written.
    let slurm_plan = if args.slurm {
        Some(crate::slurm::check(args, &meta.slurm)?)
    } else {
        None
    };

    let stored = args.out.join("study.toml");
    if stored.exists() {
        let old = std::fs::read_to_string(&stored)
            .with_context(|| format!("reading {}", stored.display()))?;
        if old != stored_text {
            bail!(
                "{} holds another study (its study.toml differs from {source}{}); choose \
                 another --out",
                args.out.display(),
                if args.preview.is_some() {
                    " as a preview"
                } else {
                    ""
                }
            );
        }
        println!("continuing study {name} in {}", args.out.display());
    } else if args.collect {
        bail!(
            "{}: no study to collect (no study.toml)",
            args.out.display()
        );
    } else if args.out.exists()
        && std::fs::read_dir(&args.out)
            .with_context(|| format!("reading {}", args.out.display()))?
            .next()
            .is_some()
    {
        bail!(
            "{} exists and is not a study folder; choose another --out",
            args.out.display()
        );
    }
    let exp_dir = args.out.join("experiments");
    std::fs::create_dir_all(&exp_dir).with_context(|| format!("creating {}", exp_dir.display()))?;
    if sandpack_io::folder::marker_kind(&args.out).is_none() {
        sandpack_io::folder::mark(&args.out, sandpack_io::folder::OutputKind::Study)?;
    }
    for c in &cases {
        sandpack_io::atomic_write(exp_dir.join(format!("{}.toml", c.label)), c.text.as_bytes())?;
    }
    sandpack_io::atomic_write(&stored, stored_text.as_bytes())?;
    if args.case.is_none() {
        println!(
            "study {name}: {} cases{}",
            cases.len(),
            match args.preview {
                Some(f) => format!(" — PREVIEW, grain sizes ×{f}"),
                None => String::new(),
            }
        );
        for c in &cases {
            let settings = settings(c);
            println!("  {:<24} {settings}", c.label);
        }
    }
    if args.plan {
        println!("plan written to {}", exp_dir.display());
        return Ok(());
    }
    if let Some(p) = slurm_plan {
        return crate::slurm::submit(args, &p, &cases);
    }
    if args.collect {
        return collect(
            &args.out,
            &name,
            &cases,
            &meta,
            args.preview,
            !args.no_report,
        );
    }

    let case_dir = args.out.join("cases");
    std::fs::create_dir_all(&case_dir)
        .with_context(|| format!("creating {}", case_dir.display()))?;
    let chosen: Vec<&Case> = match &args.case {
        Some(only) => cases.iter().filter(|c| &c.label == only).collect(),
        None => cases.iter().collect(),
    };
    let mut failed = Vec::new();
    for (i, c) in chosen.iter().enumerate() {
        println!("[{}/{}] {}", i + 1, chosen.len(), c.label);
        match run_case(args, c) {
            Ok(Outcome::Finished) => {}
            Ok(Outcome::Stopped) => {
                println!(
                    "study stopped in case '{}'; continue with the same `sandpack study` command",
                    c.label
                );
                return Ok(());
            }
            Err(e) => {
                let msg = format!("{e:#}");
                eprintln!("case '{}' failed: {msg}", c.label);
                let f = args.out.join(FAILED_DIR);
                std::fs::create_dir_all(&f).with_context(|| format!("creating {}", f.display()))?;
                sandpack_io::atomic_write(f.join(format!("{}.txt", c.label)), msg.as_bytes())?;
                failed.push((c.label.clone(), msg));
            }
        }
    }
    if args.case.is_some() {
        return match failed.first() {
            None => Ok(()),
            Some((label, msg)) => bail!("case '{label}' failed: {msg}"),
        };
    }
    collect(
        &args.out,
        &name,
        &cases,
        &meta,
        args.preview,
        !args.no_report,
    )?;
    if !failed.is_empty() {
        bail!(
            "{} of {} cases failed ({}); the others' results are kept in {} and the same \
             command retries the failed ones",
            failed.len(),
            cases.len(),
            failed
                .iter()
                .map(|(l, _)| l.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            args.out.display()
        );
    }
    Ok(())
}

/// Every case of a study as a preview at size scale `f` ([`preview_text`]), each checked as
/// an experiment. A case whose floored counts cannot reach its porosity at the coarser scale
/// (the per-bin floor drops up to a whole grain of each coarse bin) and that does not choose
/// its rounding itself is rounded to the nearest grain instead, and said so.
fn preview_cases(cases: &mut [Case], f: f64, source: &str) -> Result<()> {
    for c in cases.iter_mut() {
        let scaled = preview_text(&c.text, f, false)
            .with_context(|| format!("{source}: case '{}' as a preview", c.label))?;
        c.text = match sandpack_config::from_toml(&scaled) {
            Ok(_) => scaled,
            // At the coarser scale the thesis's per-bin floor can drop most of the coarse
            // bins' mass (a whole grain each). A case that does not choose its rounding and
            // passes with the nearest grain instead failed on its counts alone: it rounds.
            Err(e) => {
                let nearest = preview_text(&c.text, f, true)?;
                if sets_rounding(&c.text) || sandpack_config::from_toml(&nearest).is_err() {
                    return Err(anyhow::Error::new(e).context(format!(
                        "{source}: case '{}' as a preview (size scale {f})",
                        c.label
                    )));
                }
                println!(
                    "note: case '{}' as a preview: the floored counts miss the porosity at size scale {f} ({e}); its counts are rounded to the nearest grain",
                    c.label
                );
                nearest
            }
        };
    }
    Ok(())
}

/// Whether a case's experiment sets `specimen.rounding` itself.
fn sets_rounding(text: &str) -> bool {
    toml::from_str::<toml::Table>(text)
        .ok()
        .and_then(|t| t.get("specimen")?.get("rounding").cloned())
        .is_some()
}

/// The case's experiment as a preview: grain diameters multiplied by `f` (and, with
/// `nearest`, counts rounded to the nearest grain) and the name marked, so every output of
/// the run says what it is.
fn preview_text(text: &str, f: f64, nearest: bool) -> Result<String> {
    let mut t: toml::Table = toml::from_str(text).context("a case's experiment")?;
    let base = match t.get("specimen").and_then(|s| s.get("size_scale")) {
        None => 1.0,
        Some(toml::Value::Float(x)) => *x,
        Some(toml::Value::Integer(n)) => *n as f64,
        Some(v) => bail!("specimen.size_scale = {v} is not a number"),
    };
    set_path(&mut t, "specimen.size_scale", toml::Value::Float(base * f))?;
    if nearest {
        set_path(
            &mut t,
            "specimen.rounding",
            toml::Value::String("nearest".into()),
        )?;
    }
    let name = t
        .get("name")
        .and_then(|v| v.as_str())
        .unwrap_or("case")
        .to_string();
    t.insert(
        "name".into(),
        toml::Value::String(if nearest {
            format!("{name}-PREVIEW-x{f}-nearest-counts")
        } else {
            format!("{name}-PREVIEW-x{f}")
        }),
    );
    toml::to_string(&t).context("writing a preview experiment")
}

/// Runs (or resumes) one case into `cases/<label>/`; a finished case is kept.
fn run_case(args: &StudyArgs, c: &Case) -> Result<Outcome> {
    let folder = args.out.join("cases").join(&c.label);
    let failed = args.out.join(FAILED_DIR).join(format!("{}.txt", c.label));
    if folder.join("summary.json").is_file() {
        println!("  finished earlier; kept");
        let _ = std::fs::remove_file(&failed);
        return Ok(Outcome::Finished);
    }
    if folder.join("checkpoint").join("state.bin").is_file() {
        run::resume_folder(&folder, args.stop_after)
            .with_context(|| format!("case '{}'", c.label))?;
    } else {
        let experiment = args
            .out
            .join("experiments")
            .join(format!("{}.toml", c.label));
        // Only a case killed before its first checkpoint (or one that failed) gets here with
        // a folder; it holds nothing worth keeping.
        let force = folder.exists();
        let options = run::RunOptions {
            no_permeability: args.no_permeability,
            checkpoint_every: args.checkpoint_every,
            stop_after: args.stop_after,
        };
        run::run_experiment(Some(&experiment), &folder, force, options)
            .with_context(|| format!("case '{}'", c.label))?;
    }
    if folder.join("summary.json").is_file() {
        let _ = std::fs::remove_file(&failed);
        Ok(Outcome::Finished)
    } else {
        Ok(Outcome::Stopped)
    }
}

/// Where a case stands, for the table and the report.
#[derive(Debug, Clone, Serialize)]
pub struct CaseStatus {
    pub label: String,
    pub settings: String,
    /// "finished", "failed" or "not finished".
    pub status: String,
    pub error: Option<String>,
}

/// Table, figures, envelope, comparison with the thesis and report from the finished cases.
fn collect(
    out: &Path,
    name: &str,
    cases: &[Case],
    meta: &StudyMeta,
    preview: Option<f64>,
    report: bool,
) -> Result<()> {
    let case_dir = out.join("cases");
    let mut rows = Vec::with_capacity(cases.len());
    let mut curves = Vec::with_capacity(cases.len());
    let mut status = Vec::with_capacity(cases.len());
    let mut finished = Vec::new();
    for c in cases {
        let folder = case_dir.join(&c.label);
        let err_file = out.join(FAILED_DIR).join(format!("{}.txt", c.label));
        let (st, error) = if folder.join("summary.json").is_file() {
            let s = read_summary(&folder)?;
            let h = read_shear_history(&folder.join("history.csv"))?;
            rows.push(row(c, &s, &h));
            curves.push((c.label.clone(), h));
            finished.push(c.label.clone());
            ("finished", None)
        } else if let Ok(e) = std::fs::read_to_string(&err_file) {
            ("failed", Some(e))
        } else {
            ("not finished", None)
        };
        status.push(CaseStatus {
            label: c.label.clone(),
            settings: settings(c),
            status: st.to_string(),
            error,
        });
    }
    if rows.is_empty() {
        sandpack_io::table::write_json(
            out.join("study.json"),
            &StudyFile {
                name,
                preview_size_scale: preview,
                cases: &rows,
                status: &status,
                envelope: None,
                envelope_error: Some("no finished case".into()),
                comparison: &[],
            },
        )?;
        if report {
            write_report(out);
        }
        bail!("{}: no case has finished yet", out.display());
    }
    sandpack_io::table::write_csv_records(out.join("study.csv"), &rows)?;
    figures(&out.join("figures"), &curves)?;

    let sigma3: BTreeSet<u64> = rows
        .iter()
        .map(|r| r.sigma_xx_pa.min(r.sigma_yy_pa).to_bits())
        .collect();
    let (env, env_err) = if sigma3.len() >= 2 {
        let env_out = out.join("envelope");
        let folders: Vec<PathBuf> = finished.iter().map(|l| case_dir.join(l)).collect();
        // The study's own envelope, redrawn when the study is finished again.
        match envelope(&folders, &env_out, true) {
            Ok(()) => (Some("envelope/envelope.json".to_string()), None),
            Err(e) => (None, Some(format!("{e:#}"))),
        }
    } else {
        (
            None,
            Some("one confining pressure: no envelope to fit".to_string()),
        )
    };

    let refs = meta
        .references
        .iter()
        .map(|p| crate::reference::load(p))
        .collect::<Result<Vec<_>>>()?;
    let by_label: std::collections::BTreeMap<&str, &CaseStatus> =
        status.iter().map(|s| (s.label.as_str(), s)).collect();
    let comparison = crate::reference::compare(&refs, &|label: &str| match by_label.get(label) {
        Some(s) if s.status == "finished" => Ok(case_dir.join(label)),
        Some(s) => Err(match &s.error {
            Some(e) => format!("case failed: {e}"),
            None => format!("case {}", s.status),
        }),
        None => Err("no case of this label in the study".into()),
    });
    if !refs.is_empty() {
        sandpack_io::table::write_csv_records(out.join("comparison.csv"), &comparison)?;
        sandpack_io::table::write_json(out.join("reference.json"), &refs)?;
    }
    sandpack_io::table::write_json(
        out.join("study.json"),
        &StudyFile {
            name,
            preview_size_scale: preview,
            cases: &rows,
            status: &status,
            envelope: env,
            envelope_error: env_err,
            comparison: &comparison,
        },
    )?;
    if let Some(f) = preview {
        println!(
            "\nPREVIEW (grain sizes ×{f}, about {:.0}× fewer grains than the thesis's specimens)",
            f * f * f
        );
    }
    println!(
        "\n{:<24} {:>12} {:>9} {:>7} {:>7} {:>9} {:>8}",
        "case", "peak q [Pa]", "εa peak", "φ [°]", "ψ [°]", "εv max", "K1/K0"
    );
    for r in &rows {
        println!(
            "{:<24} {:>12.4e} {:>9.4} {:>7.1} {:>7.1} {:>+9.4} {:>8.3}",
            r.label,
            r.peak_deviatoric_pa,
            r.axial_strain_at_peak,
            r.peak_friction_angle_deg,
            r.max_dilatancy_angle_deg,
            r.max_dilation,
            r.k1_over_k0
        );
    }
    for s in status.iter().filter(|s| s.status != "finished") {
        println!(
            "{:<24} {}{}",
            s.label,
            s.status,
            s.error
                .as_deref()
                .map(|e| format!(": {e}"))
                .unwrap_or_default()
        );
    }
    if !comparison.is_empty() {
        println!(
            "\n{:<10} {:<14} {:<26} {:>12} {:>10} {:>8}",
            "table", "case", "quantity", "sandpack", "thesis", "ratio"
        );
        for c in &comparison {
            println!(
                "{:<10} {:<14} {:<26} {:>12} {:>10} {:>8}",
                c.table,
                c.case,
                c.quantity,
                c.sandpack.map_or("—".into(), |v| format!("{v:.4}")),
                format!("{}{}", c.relation.as_deref().unwrap_or(""), c.thesis),
                c.ratio.map_or("—".into(), |v| format!("{v:.3}"))
            );
        }
    }
    if report {
        write_report(out);
    }
    println!("study results in {}", out.display());
    Ok(())
}

/// The study's report; a report that cannot be written is a warning, not a lost study.
fn write_report(out: &Path) {
    match crate::report::write(out) {
        Ok(p) => println!("report: {}", p.display()),
        Err(e) => eprintln!("warning: no report written: {e:#}"),
    }
}

fn settings(c: &Case) -> String {
    c.unset
        .iter()
        .map(|k| format!("{k} unset"))
        .chain(c.set.iter().map(|(k, v)| format!("{k} = {v}")))
        .collect::<Vec<_>>()
        .join("; ")
}

fn read_summary(folder: &Path) -> Result<RunSummary> {
    let p = folder.join("summary.json");
    let t = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&t).with_context(|| format!("{}: not a run summary", p.display()))
}

/// Shear-stage history: (axial strain, deviatoric stress, volumetric strain).
fn read_shear_history(path: &Path) -> Result<Curve> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let headers = r
        .headers()
        .with_context(|| format!("{}: no header", path.display()))?
        .clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column '{name}'", path.display()))
    };
    let (stage, ea, q, ev) = (
        col("stage")?,
        col("axial_strain")?,
        col("deviatoric_stress")?,
        col("volumetric_strain")?,
    );
    let mut out = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), line + 2))?;
        if rec.get(stage) == Some("consolidation") {
            continue;
        }
        let num = |i: usize| -> Result<f64> {
            rec.get(i)
                .and_then(|s| s.parse().ok())
                .with_context(|| format!("{}: row {}: not a number", path.display(), line + 2))
        };
        out.push((num(ea)?, num(q)?, num(ev)?));
    }
    Ok(out)
}

fn row(c: &Case, s: &RunSummary, h: &[(f64, f64, f64)]) -> StudyRow {
    let s1 = s.peak_axial_stress_pa;
    let s3 = s.confining_pa;
    let k = s
        .permeability
        .last()
        .filter(|p| p.axial_strain > 0.0)
        .map_or([f64::NAN; 3], |p| p.k_over_k0);
    StudyRow {
        label: c.label.clone(),
        settings: settings(c),
        particles: s.particles,
        sigma_xx_pa: s.sigma_xx_pa,
        sigma_yy_pa: s.sigma_yy_pa,
        peak_deviatoric_pa: s.peak_deviatoric_pa,
        axial_strain_at_peak: s.axial_strain_at_peak,
        final_deviatoric_pa: s.final_deviatoric_pa,
        peak_friction_angle_deg: strength::mobilised_friction_angle_deg(s1, s3),
        max_dilatancy_angle_deg: strength::max_dilatancy_angle_deg(h, 0.01),
        max_dilation: s.max_dilation,
        final_volumetric_strain: s.final_volumetric_strain,
        initial_porosity: s.initial_porosity,
        final_porosity: s.final_porosity,
        porosity_ratio: s.porosity_ratio,
        cracks_tensile: s.cracks_tensile,
        cracks_shear: s.cracks_shear,
        k1_over_k0: k[0],
        k2_over_k0: k[1],
        k3_over_k0: k[2],
        wall_seconds: s.wall_seconds,
    }
}

fn figures(dir: &Path, curves: &[(String, Curve)]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let series = |f: &dyn Fn(&(f64, f64, f64)) -> f64| -> Vec<Series> {
        curves
            .iter()
            .map(|(l, h)| Series::new(l.clone(), h.iter().map(|p| (100.0 * p.0, f(p))).collect()))
            .collect()
    };
    plot::line_chart(
        dir.join("deviatoric_stress"),
        &Axes::new(
            "Deviatoric stress",
            "axial strain [%]",
            "q = σzz − σlateral [kPa]",
        ),
        &series(&|p| p.1 / 1e3),
        false,
    )?;
    plot::line_chart(
        dir.join("volumetric_strain"),
        &Axes::new(
            "Volumetric strain (compression positive)",
            "axial strain [%]",
            "volumetric strain [%]",
        ),
        &series(&|p| 100.0 * p.2),
        false,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tiny experiment the binary's end-to-end tests run.
    const BASE: &str = include_str!("../tests/data/tiny.toml");

    fn study_with(body: &str) -> Result<(String, Vec<Case>)> {
        let mut base = String::from("[base]\n");
        // Re-root the base experiment under [base] (its tables become base.*).
        for line in BASE.lines() {
            if let Some(t) = line.strip_prefix('[') {
                base.push_str(&format!("[base.{t}\n"));
            } else {
                base.push_str(line);
                base.push('\n');
            }
        }
        plan(
            &format!("name = \"s\"\n{body}\n{base}"),
            Path::new("."),
            "s.toml",
        )
    }

    /// The shipped grain-size study as a preview at ×2: the wide distributions' floored
    /// counts miss the porosity (cu-3.34: 0.427 for 0.40), so those cases round to the
    /// nearest grain and reach it; a case whose floor works keeps the thesis's floor.
    #[test]
    fn a_preview_rounds_to_the_nearest_grain_only_where_the_floor_misses_the_porosity() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/studies");
        let text = std::fs::read_to_string(dir.join("table-3.9-3.11-grain-size.toml")).unwrap();
        let (_, mut cases) = plan(&text, &dir, "table-3.9-3.11-grain-size.toml").unwrap();
        preview_cases(&mut cases, 2.0, "table-3.9-3.11-grain-size.toml").unwrap();
        let by = |label: &str| cases.iter().find(|c| c.label == label).unwrap();
        for label in ["cu-2.53", "cu-3.03", "cu-3.34"] {
            let e = sandpack_config::from_toml(&by(label).text).unwrap();
            assert_eq!(
                e.specimen.rounding,
                sandpack_lab::gsd::Rounding::Nearest,
                "{label}"
            );
            let g = sandpack_lab::gsd::Gsd::from_bins(&e.specimen.bins, 0.0).unwrap();
            let n = g
                .counts(
                    e.specimen.porosity,
                    e.specimen.geometry,
                    e.specimen.rounding,
                )
                .unwrap();
            assert!(
                (n.achieved_porosity - e.specimen.porosity).abs() <= 0.005,
                "{label}: {}",
                n.achieved_porosity
            );
            assert!(
                e.name.contains("PREVIEW") && e.name.contains("nearest"),
                "{}",
                e.name
            );
        }
        let e = sandpack_config::from_toml(&by("cu-2.00").text).unwrap();
        assert_eq!(e.specimen.rounding, sandpack_lab::gsd::Rounding::Floor);
    }

    #[test]
    fn keys_of_one_sweep_vary_together_and_sweeps_multiply() {
        let (_, cases) = study_with(
            r#"
[[sweep]]
set = { "consolidation.confining" = ["50 psi", "200 psi"], "material.friction" = [0.5, 0.75] }
[[sweep]]
labels = ["a", "b", "c"]
set = { "specimen.seed" = [1, 2, 3] }
[[case]]
label = "extra"
set = { "specimen.geometry.diameter" = "3 mm" }
[[case]]
label = "uniform"
unset = ["specimen.distribution"]
set = { "specimen.bins" = [{ diameter = "300 um", mass_fraction = 1.0 }] }
"#,
        )
        .unwrap();
        let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels.len(), 8);
        assert_eq!(labels[0], "confining-50psi_friction-0.5_a");
        assert_eq!(labels[5], "confining-200psi_friction-0.75_c");
        assert_eq!(labels[6], "extra");
        let e = sandpack_config::from_toml(&cases[5].text).unwrap();
        assert!((e.procedure.consolidation.target.xx - 200.0 * 6894.757).abs() < 1.0);
        assert_eq!(e.specimen.seed, 3);
        assert!(cases[6].text.contains("3 mm"));
        assert!(cases[6].text.contains("s-extra"));
        let u = sandpack_config::from_toml(&cases[7].text).unwrap();
        assert_eq!(u.specimen.bins, vec![(300e-6, 1.0)]);
    }

    #[test]
    fn bad_studies_name_the_case_and_key() {
        let e = study_with(
            r#"[[sweep]]
set = { "consolidation.confining" = ["50 psi", "50 psu"] }"#,
        )
        .unwrap_err();
        let m = format!("{e:#}");
        assert!(m.contains("confining-50psu") && m.contains("psu"), "{m}");
        let e = study_with(
            r#"[[sweep]]
set = { "consolidation.confining" = ["50 psi"], "rolling.crf" = [1, 2] }"#,
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("equally long"), "{e:#}");
        let e = study_with(
            r#"[[sweep]]
set = { "procedure.kind" = ["x"] }"#,
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("not a table"), "{e:#}");
        let e = study_with(
            r#"[[case]]
label = "../x"
set = { "specimen.seed" = 2 }"#,
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("not a folder name"), "{e:#}");
        let e = study_with("").unwrap_err();
        assert!(format!("{e:#}").contains("no cases"), "{e:#}");
    }

    #[test]
    fn shipped_studies_plan() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/studies");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            // The thesis's reference data live in a folder beside the studies.
            if path.extension().and_then(|x| x.to_str()) != Some("toml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let (_, cases) = plan(&text, &dir, &path.display().to_string())
                .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            assert!(cases.len() >= 2, "{}", path.display());
            n += 1;
        }
        assert!(n >= 3, "expected the shipped studies, found {n}");
    }
}
