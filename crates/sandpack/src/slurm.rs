//! `sandpack study <file> --slurm`: the cases of a study as a Slurm job array, one case per
//! task, and a dependent job that builds the comparison table and the report when every task
//! has ended (whether it finished or failed).
//!
//! Nothing is scheduled by sandpack itself: it writes two batch scripts into
//! `<study>/slurm/` and hands them to `sbatch`. Each array task runs
//! `sandpack study <file> --out <study> --case <label>`, the same code that runs a case on one
//! machine, so a task that was killed (time limit, pre-emption, node failure) resumes from
//! its last checkpoint when the study is submitted again, finished cases are kept and only
//! the unfinished ones are resubmitted. Tasks are submitted with `--requeue`, so a
//! pre-empted task continues by itself.
//!
//! Resources per task come from the flags, else from the study file's `[slurm]` table
//! (`partition`, `time`, `cpus_per_task`, `mem`, `account`), else from the defaults below.
//! The case runs on `cpus_per_task` threads; its results do not depend on the count.

use crate::study::{Case, StudyArgs};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Default time limit per case: a thesis-scale case takes 25–90 minutes on two cores.
pub const DEFAULT_TIME: &str = "04:00:00";
pub const DEFAULT_CPUS: u32 = 2;
pub const DEFAULT_MEM: &str = "4G";

/// Slurm resources of one case.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Resources {
    pub partition: Option<String>,
    pub time: Option<String>,
    pub cpus_per_task: Option<u32>,
    pub mem: Option<String>,
    pub account: Option<String>,
}

impl Resources {
    /// The `[slurm]` table of a study file; `what` names it in messages.
    pub fn from_toml(v: toml::Value, what: &str) -> Result<Self> {
        let toml::Value::Table(t) = v else {
            bail!("{what}: must be a table (partition, time, cpus_per_task, mem, account)");
        };
        let mut r = Resources::default();
        for (k, v) in t {
            let text = |v: &toml::Value| -> Result<String> {
                match v {
                    toml::Value::String(s) => Ok(s.clone()),
                    other => bail!("{what}: '{k}' = {other} must be a string"),
                }
            };
            match k.as_str() {
                "partition" => r.partition = Some(check_name(&text(&v)?, what, "partition")?),
                "account" => r.account = Some(check_name(&text(&v)?, what, "account")?),
                "time" => r.time = Some(check_time(&text(&v)?, what)?),
                "mem" => r.mem = Some(check_mem(&text(&v)?, what)?),
                "cpus_per_task" => match v {
                    toml::Value::Integer(n) if (1..=4096).contains(&n) => {
                        r.cpus_per_task = Some(n as u32)
                    }
                    other => {
                        bail!("{what}: 'cpus_per_task' = {other} must be an integer in 1..=4096")
                    }
                },
                _ => bail!(
                    "{what}: unknown key '{k}' (allowed: partition, time, cpus_per_task, mem, \
                     account)"
                ),
            }
        }
        Ok(r)
    }
}

fn check_name(s: &str, what: &str, key: &str) -> Result<String> {
    let ok = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.,".contains(c));
    if !ok {
        bail!("{what}: {key} '{s}' is not a Slurm name (letters, digits, '-', '_', '.', ',')");
    }
    Ok(s.to_string())
}

/// Slurm time formats: minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS.
fn check_time(s: &str, what: &str) -> Result<String> {
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let digits = |p: &str| !p.is_empty() && p.len() <= 4 && p.chars().all(|c| c.is_ascii_digit());
    let ok = days.is_none_or(digits) && parts.len() <= 3 && parts.iter().all(|p| digits(p));
    if !ok {
        bail!("{what}: time '{s}' is not a Slurm time limit (e.g. 90, 02:00:00, 1-12:00:00)");
    }
    Ok(s.to_string())
}

/// Memory: a number with an optional K, M, G or T suffix.
fn check_mem(s: &str, what: &str) -> Result<String> {
    let num = s.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    let ok = !num.is_empty() && num.chars().all(|c| c.is_ascii_digit()) && num != "0";
    if !ok {
        bail!("{what}: mem '{s}' is not a Slurm memory size (e.g. 4G, 2000M)");
    }
    Ok(s.to_string())
}

/// A submission checked before anything is written: `sbatch` found, resources resolved.
#[derive(Debug, Clone)]
pub struct SlurmPlan {
    pub sbatch: PathBuf,
    pub resources: Resources,
}

/// Finds `sbatch` on PATH and resolves the resources (flags over the study file over
/// defaults), refusing bad values.
pub fn check(args: &StudyArgs, file: &Resources) -> Result<SlurmPlan> {
    let sbatch = find_on_path("sbatch").with_context(|| {
        "--slurm: no Slurm on PATH (`sbatch` not found). Run on a cluster's login node, load \
         its Slurm module, or run the study here without --slurm; nothing was written"
            .to_string()
    })?;
    let flag = "--slurm";
    let resources = Resources {
        partition: match &args.partition {
            Some(p) => Some(check_name(p, flag, "--partition")?),
            None => file.partition.clone(),
        },
        time: Some(match &args.time {
            Some(t) => check_time(t, flag)?,
            None => file.time.clone().unwrap_or_else(|| DEFAULT_TIME.into()),
        }),
        cpus_per_task: Some(match args.cpus_per_task {
            Some(0) => bail!("--cpus-per-task 0: at least 1"),
            Some(n) => n,
            None => file.cpus_per_task.unwrap_or(DEFAULT_CPUS),
        }),
        mem: Some(match &args.mem {
            Some(m) => check_mem(m, flag)?,
            None => file.mem.clone().unwrap_or_else(|| DEFAULT_MEM.into()),
        }),
        account: file.account.clone(),
    };
    Ok(SlurmPlan { sbatch, resources })
}

fn find_on_path(program: &str) -> Result<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        let p = dir.join(program);
        if p.is_file() {
            return Ok(p);
        }
    }
    bail!("'{program}' is not on PATH")
}

/// Single-quoted for the shell.
fn sh(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// Writes the scripts and submits the array of unfinished cases and the collecting job.
pub fn submit(args: &StudyArgs, plan: &SlurmPlan, cases: &[Case]) -> Result<()> {
    let out = std::fs::canonicalize(&args.out)
        .with_context(|| format!("resolving {}", args.out.display()))?;
    let study = std::fs::canonicalize(&args.study)
        .with_context(|| format!("resolving {}", args.study.display()))?;
    let exe = std::env::current_exe().context("locating the sandpack program")?;
    let dir = out.join("slurm");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;

    let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
    let mut list = labels.join("\n");
    list.push('\n');
    sandpack_io::atomic_write(dir.join("cases.txt"), list.as_bytes())?;
    let todo: Vec<usize> = cases
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            !out.join("cases")
                .join(&c.label)
                .join("summary.json")
                .is_file()
        })
        .map(|(i, _)| i)
        .collect();

    let r = &plan.resources;
    let mut common = String::new();
    if let Some(p) = &r.partition {
        common.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(a) = &r.account {
        common.push_str(&format!("#SBATCH --account={a}\n"));
    }
    let mut pass = String::new();
    if let Some(f) = args.preview {
        pass.push_str(&format!(" --preview {f}"));
    }
    let job = format!(
        "sandpack-{}",
        study
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("study")
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || "-_.".contains(*c))
            .collect::<String>()
    );
    let array = format!(
        "#!/bin/bash\n\
         # One case of the study per array task (written by `sandpack study --slurm`).\n\
         #SBATCH --job-name={job}\n\
         #SBATCH --output={logs}/%A_%a.out\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --time={time}\n\
         #SBATCH --mem={mem}\n\
         #SBATCH --requeue\n\
         {common}\
         set -euo pipefail\n\
         label=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {cases})\n\
         exec {exe} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" study {study} --out {out} \
         --case \"$label\" --checkpoint-every {every}{perm}{pass}\n",
        logs = logs.display(),
        cpus = r.cpus_per_task.unwrap_or(DEFAULT_CPUS),
        time = r.time.as_deref().unwrap_or(DEFAULT_TIME),
        mem = r.mem.as_deref().unwrap_or(DEFAULT_MEM),
        cases = sh(&dir.join("cases.txt")),
        exe = sh(&exe),
        study = sh(&study),
        out = sh(&out),
        every = args.checkpoint_every,
        perm = if args.no_permeability {
            " --no-permeability"
        } else {
            ""
        },
    );
    let collect = format!(
        "#!/bin/bash\n\
         # Comparison table and report once every case has ended (`sandpack study --slurm`).\n\
         #SBATCH --job-name={job}-collect\n\
         #SBATCH --output={logs}/collect_%j.out\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --time=00:30:00\n\
         #SBATCH --mem={mem}\n\
         {common}\
         exec {exe} --threads 1 study {study} --out {out} --collect{pass}\n",
        logs = logs.display(),
        // Reading the cases' summaries needs no more than a case.
        mem = r.mem.as_deref().unwrap_or(DEFAULT_MEM),
        exe = sh(&exe),
        study = sh(&study),
        out = sh(&out),
    );
    let array_sh = dir.join("array.sh");
    let collect_sh = dir.join("collect.sh");
    sandpack_io::atomic_write(&array_sh, array.as_bytes())?;
    sandpack_io::atomic_write(&collect_sh, collect.as_bytes())?;

    if todo.is_empty() {
        println!(
            "every case has finished; build the table and report with `sandpack study {} --out {} --collect`",
            args.study.display(),
            args.out.display()
        );
        return Ok(());
    }
    let indices = todo
        .iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(",");
    println!(
        "{} of {} cases to run: {}",
        todo.len(),
        cases.len(),
        todo.iter()
            .map(|&i| labels[i])
            .collect::<Vec<_>>()
            .join(", ")
    );
    if args.no_submit {
        println!(
            "scripts written (not submitted): {} --array={indices} {}, then {} with \
             --dependency=afterany:<array job>",
            plan.sbatch.display(),
            array_sh.display(),
            collect_sh.display()
        );
        return Ok(());
    }
    let array_arg = format!("--array={indices}");
    let array_path = array_sh.display().to_string();
    let array_id = sbatch(&plan.sbatch, &[array_arg.as_str(), array_path.as_str()])?;
    let dep_arg = format!("--dependency=afterany:{array_id}");
    let collect_path = collect_sh.display().to_string();
    let collect_id = sbatch(&plan.sbatch, &[dep_arg.as_str(), collect_path.as_str()])
        .with_context(|| {
            format!(
                "the cases are submitted (job {array_id}) but not the collecting job; run \
             `sandpack study {} --out {} --collect` when they are done",
                args.study.display(),
                args.out.display()
            )
        })?;
    let record = format!(
        "{{\"array_job\": \"{array_id}\", \"collect_job\": \"{collect_id}\", \"tasks\": [{}]}}\n",
        todo.iter()
            .map(|&i| format!("\"{}\"", labels[i]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    sandpack_io::atomic_write(
        dir.join(format!("submitted-{array_id}.json")),
        record.as_bytes(),
    )?;
    println!(
        "submitted job array {array_id} ({} tasks) and collecting job {collect_id}; watch with \
         `squeue -j {array_id},{collect_id}`; logs in {}; the report will be {}",
        todo.len(),
        logs.display(),
        out.join("report.html").display()
    );
    Ok(())
}

/// Runs `sbatch --parsable …` and returns the job id.
fn sbatch(program: &Path, args: &[&str]) -> Result<String> {
    let o = Command::new(program)
        .arg("--parsable")
        .args(args)
        .output()
        .with_context(|| format!("running {}", program.display()))?;
    if !o.status.success() {
        bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&o.stdout);
    // `--parsable` prints "id" or "id;cluster".
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed '{}', not a job id", text.trim());
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resources_are_checked() {
        let t: toml::Value = toml::from_str(
            "partition = \"short\"\ntime = \"1-02:00:00\"\ncpus_per_task = 4\nmem = \"8G\"",
        )
        .unwrap();
        let r = Resources::from_toml(t, "s").unwrap();
        assert_eq!(r.cpus_per_task, Some(4));
        assert_eq!(r.time.as_deref(), Some("1-02:00:00"));
        for bad in [
            "partition = \"a b\"",
            "time = \"2h\"",
            "mem = \"lots\"",
            "cpus_per_task = 0",
            "nodes = 2",
        ] {
            let t: toml::Value = toml::from_str(bad).unwrap();
            let e = Resources::from_toml(t, "s.toml: [slurm]").unwrap_err();
            assert!(format!("{e:#}").contains("s.toml: [slurm]"), "{bad}: {e:#}");
        }
        for ok in ["90", "30:00", "02:00:00", "1-12", "1-12:00:00"] {
            check_time(ok, "t").unwrap();
        }
    }

    #[test]
    fn shell_quoting_survives_quotes_and_spaces() {
        assert_eq!(sh(Path::new("/a b/it's")), r"'/a b/it'\''s'");
    }
}
