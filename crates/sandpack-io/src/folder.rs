//! Results folders that sandpack may replace, and input files it may read.
//!
//! A folder sandpack creates for its results gets a marker file, [`MARKER`], naming the kind
//! of output (`run`, `pack`, `perm`, …). `--force` may clear a non-empty folder only when
//!
//! * the marker is there and names the same kind of output,
//! * the folder is not `/`, the home folder, the current folder or one that contains it,
//! * every entry in it is one that sandpack writes for that kind (the names of
//!   [`OutputKind::entries`]; inside its sub-folders only files with the extensions sandpack
//!   writes), so a user's `paper.tex` or `notes/` anywhere in it stops the clearing;
//!
//! and then it removes exactly those entries. Everything is checked before anything is
//! removed ([`check_output`] has no side effects), so a refusal leaves the folder as it was.
//!
//! Inputs are read only from regular files of bounded size ([`read_input`]): a FIFO or a
//! device would block or never end, and a file far larger than any sandpack input is a
//! mistake better named than loaded.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Name of the marker file in every folder sandpack creates for results.
pub const MARKER: &str = ".sandpack-results";

/// What a results folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// `sandpack run`: a whole experiment.
    Run,
    /// `sandpack pack`: a specimen only.
    Pack,
    /// `sandpack perm`: the permeability of one pack.
    Perm,
    /// `sandpack envelope`: a failure envelope.
    Envelope,
    /// `sandpack analyze`: the `analysis/` folder of a run.
    Analysis,
    /// `sandpack study`: a family of runs.
    Study,
}

/// Figure stems are written as both `.svg` and `.png`.
const FIGURE_EXTENSIONS: [&str; 2] = ["svg", "png"];

/// Extensions of the files sandpack writes inside the sub-folders it owns.
const OWNED_EXTENSIONS: [&str; 10] = [
    "json", "csv", "txt", "vtp", "svg", "png", "bin", "toml", "gz", "html",
];

impl OutputKind {
    pub fn name(self) -> &'static str {
        match self {
            OutputKind::Run => "run",
            OutputKind::Pack => "pack",
            OutputKind::Perm => "perm",
            OutputKind::Envelope => "envelope",
            OutputKind::Analysis => "analysis",
            OutputKind::Study => "study",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        [
            OutputKind::Run,
            OutputKind::Pack,
            OutputKind::Perm,
            OutputKind::Envelope,
            OutputKind::Analysis,
            OutputKind::Study,
        ]
        .into_iter()
        .find(|k| k.name() == s)
    }

    /// Files (exact names) sandpack writes at the top of a folder of this kind.
    fn files(self) -> &'static [&'static str] {
        match self {
            OutputKind::Run => &[
                "experiment.toml",
                "experiment.resolved.json",
                "history.csv",
                "summary.json",
                "cracks.json",
                "cracks.csv",
                "cracks.vtp",
                "report.html",
            ],
            OutputKind::Pack => &["pack.txt", "pack.csv", "pack.vtp", "specimen.json"],
            OutputKind::Perm => &[
                "permeability.json",
                "directions.csv",
                "network.vtp",
                "stokes.json",
                "stokes_velocity.vtk",
            ],
            OutputKind::Envelope => &["peaks.csv", "envelope.json", "true_triaxial.csv"],
            OutputKind::Analysis => &["summary.json"],
            OutputKind::Study => &["study.toml", "study.csv", "study.json", "report.html"],
        }
    }

    /// Figures (stems, each as `.svg` and `.png`) at the top of a folder of this kind.
    fn figures(self) -> &'static [&'static str] {
        match self {
            OutputKind::Perm => &[
                "directional_permeability",
                "principal_from_x",
                "principal_from_y",
                "principal_from_z",
                "tensor_axes",
                "ellipsoid_axes",
            ],
            OutputKind::Envelope => &["envelope", "true_triaxial_sigma2", "mogi_coulomb"],
            _ => &[],
        }
    }

    /// Sub-folders sandpack writes at the top of a folder of this kind; `None` for the
    /// analysis folder, whose sub-folders are named after the run's snapshots.
    fn folders(self) -> Option<&'static [&'static str]> {
        match self {
            OutputKind::Run => {
                Some(&["specimen", "checkpoint", "snapshots", "figures", "analysis"])
            }
            OutputKind::Study => Some(&["experiments", "cases", "figures", "envelope"]),
            OutputKind::Analysis => None,
            _ => Some(&[]),
        }
    }

    /// Whether `name` is an entry sandpack writes at the top of a folder of this kind.
    fn owns(self, name: &str, is_dir: bool) -> bool {
        if is_dir {
            return self.folders().is_none_or(|f| f.contains(&name));
        }
        name == MARKER
            || is_temp(name)
            || self.files().contains(&name)
            || name.rsplit_once('.').is_some_and(|(stem, ext)| {
                FIGURE_EXTENSIONS.contains(&ext) && self.figures().contains(&stem)
            })
    }
}

impl std::fmt::Display for OutputKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a folder cannot take sandpack's results, or an input cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The operating system refused; its message once.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("{}: exists and is not a folder", path.display())]
    NotAFolder { path: PathBuf },
    #[error(
        "{}: the folder is not empty (it holds '{entry}'); choose another --out, or pass --force to replace sandpack's {kind} results in it",
        path.display()
    )]
    NotEmpty {
        path: PathBuf,
        entry: String,
        kind: OutputKind,
    },
    #[error("{}: --force clears only a folder sandpack created for {kind} results: {reason}; nothing was removed", path.display())]
    Refused {
        path: PathBuf,
        kind: OutputKind,
        reason: String,
    },
    #[error("{}: {problem}", path.display())]
    Input { path: PathBuf, problem: String },
}

fn io_error(path: &Path, e: &io::Error) -> FolderError {
    FolderError::Io {
        path: path.to_path_buf(),
        message: os_message(e),
    }
}

/// An I/O error's text without the `(os error N)` suffix the standard library adds, so a
/// message shows the operating system's words once.
pub fn os_message(e: &io::Error) -> String {
    let s = e.to_string();
    match s.rfind(" (os error ") {
        Some(k) if s.ends_with(')') => s[..k].to_string(),
        _ => s,
    }
}

/// Whether `name` is a temporary file of the atomic writers (`.<name>.tmp-<pid>-<n>`).
pub fn is_temp(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.') else {
        return false;
    };
    let Some((_, tail)) = rest.rsplit_once(".tmp-") else {
        return false;
    };
    let mut parts = tail.split('-');
    let digits =
        |p: Option<&str>| p.is_some_and(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()));
    digits(parts.next()) && digits(parts.next()) && parts.next().is_none()
}

/// What [`prepare_output`] will do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputPlan {
    pub dir: PathBuf,
    pub kind: OutputKind,
    /// Entries of an earlier result that `--force` removes.
    pub clear: Vec<PathBuf>,
}

/// The kind named by the marker of `dir`, if it has one.
pub fn marker_kind(dir: &Path) -> Option<OutputKind> {
    let text = fs::read_to_string(dir.join(MARKER)).ok()?;
    OutputKind::from_name(text.lines().next()?.trim())
}

/// Check that `dir` can take results of `kind` (see the module doc), without touching
/// anything.
pub fn check_output(dir: &Path, kind: OutputKind, force: bool) -> Result<OutputPlan, FolderError> {
    let plan = |clear| OutputPlan {
        dir: dir.to_path_buf(),
        kind,
        clear,
    };
    let meta = match fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(plan(Vec::new())),
        Err(e) => return Err(io_error(dir, &e)),
    };
    if !dir.is_dir() {
        return Err(FolderError::NotAFolder {
            path: dir.to_path_buf(),
        });
    }
    let _ = meta;
    let mut entries = Vec::new();
    for e in fs::read_dir(dir).map_err(|e| io_error(dir, &e))? {
        let e = e.map_err(|e| io_error(dir, &e))?;
        entries.push(e);
    }
    // A folder holding only sandpack's marker (a run that failed before writing anything)
    // is as good as empty and does not block a rerun.
    let own_kind = marker_kind(dir);
    let only_marker = entries.iter().all(|e| {
        let n = e.file_name().to_string_lossy().into_owned();
        n == MARKER || is_temp(&n)
    });
    if entries.is_empty() || (only_marker && own_kind == Some(kind)) {
        return Ok(plan(Vec::new()));
    }
    let refuse = |reason: String| FolderError::Refused {
        path: dir.to_path_buf(),
        kind,
        reason,
    };
    if !force {
        let mut names: Vec<String> = entries
            .iter()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        return Err(FolderError::NotEmpty {
            path: dir.to_path_buf(),
            entry: names[0].clone(),
            kind,
        });
    }
    let canonical = dir.canonicalize().map_err(|e| io_error(dir, &e))?;
    if canonical.parent().is_none() {
        return Err(refuse("it is the root folder".into()));
    }
    if let Some(home) = std::env::var_os("HOME").map(PathBuf::from)
        && home.canonicalize().is_ok_and(|h| h == canonical)
    {
        return Err(refuse("it is the home folder".into()));
    }
    if let Ok(cwd) = std::env::current_dir().and_then(|c| c.canonicalize())
        && cwd.starts_with(&canonical)
    {
        return Err(refuse(
            "it is the current folder or contains it (give a sub-folder to --out)".into(),
        ));
    }
    match own_kind {
        Some(k) if k == kind => {}
        Some(k) => {
            return Err(refuse(format!(
                "its {MARKER} marks it as {k} results, not {kind}"
            )));
        }
        None => {
            return Err(refuse(format!(
                "it has no {MARKER} marker, so sandpack did not create it (or an older version did; remove it yourself)"
            )));
        }
    }
    let mut clear = Vec::new();
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        let ft = e.file_type().map_err(|err| io_error(&e.path(), &err))?;
        if ft.is_symlink() {
            return Err(refuse(format!("'{name}' is a symbolic link")));
        }
        if !kind.owns(&name, ft.is_dir()) {
            return Err(refuse(format!(
                "'{name}' is not something sandpack writes there"
            )));
        }
        if ft.is_dir() {
            check_owned_tree(&e.path(), &refuse)?;
        }
        if name != MARKER {
            clear.push(e.path());
        }
    }
    clear.sort();
    Ok(plan(clear))
}

/// Every file below `dir` must be one sandpack writes (by extension), with no links.
fn check_owned_tree(dir: &Path, refuse: &dyn Fn(String) -> FolderError) -> Result<(), FolderError> {
    for e in fs::read_dir(dir).map_err(|e| io_error(dir, &e))? {
        let e = e.map_err(|e| io_error(dir, &e))?;
        let p = e.path();
        let ft = e.file_type().map_err(|err| io_error(&p, &err))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if ft.is_symlink() {
            return Err(refuse(format!("'{}' is a symbolic link", p.display())));
        }
        if ft.is_dir() {
            check_owned_tree(&p, refuse)?;
        } else {
            let ext = name.rsplit_once('.').map(|(_, x)| x.to_ascii_lowercase());
            let ok = ft.is_file()
                && (name == MARKER
                    || is_temp(&name)
                    || ext.is_some_and(|x| OWNED_EXTENSIONS.contains(&x.as_str())));
            if !ok {
                return Err(refuse(format!(
                    "'{}' is not a file sandpack writes",
                    p.display()
                )));
            }
        }
    }
    Ok(())
}

/// Apply a plan from [`check_output`]: remove the earlier result's entries, create the
/// folder, and write the marker.
pub fn prepare_output(plan: &OutputPlan) -> Result<(), FolderError> {
    for p in &plan.clear {
        let r = if p.is_dir() {
            fs::remove_dir_all(p)
        } else {
            fs::remove_file(p)
        };
        r.map_err(|e| io_error(p, &e))?;
    }
    fs::create_dir_all(&plan.dir).map_err(|e| io_error(&plan.dir, &e))?;
    mark(&plan.dir, plan.kind)
}

/// Write the marker of a folder sandpack created for results of `kind`.
pub fn mark(dir: &Path, kind: OutputKind) -> Result<(), FolderError> {
    let text = format!(
        "{kind}\n# sandpack created this folder for its {kind} results; `--force` may replace \
         only the files sandpack writes in a folder marked so.\n"
    );
    crate::atomic::atomic_write(dir.join(MARKER), text.as_bytes()).map_err(|e| FolderError::Io {
        path: e.path.clone(),
        message: os_message(&e.cause),
    })
}

/// Remove the atomic writers' temporary files left below `dir` by a killed process; returns
/// how many. Only names of the writers' pattern are touched.
pub fn remove_stale_temps(dir: &Path) -> Result<usize, FolderError> {
    let mut n = 0;
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) => return Err(io_error(dir, &e)),
    };
    for e in rd {
        let e = e.map_err(|e| io_error(dir, &e))?;
        let ft = e.file_type().map_err(|err| io_error(&e.path(), &err))?;
        if ft.is_dir() {
            n += remove_stale_temps(&e.path())?;
        } else if ft.is_file() && is_temp(&e.file_name().to_string_lossy()) {
            fs::remove_file(e.path()).map_err(|err| io_error(&e.path(), &err))?;
            n += 1;
        }
    }
    Ok(n)
}

/// Check that `path` is a regular file of at most `limit` bytes; `what` names it in errors
/// ("experiment", "pack", …).
pub fn check_input(path: &Path, what: &str, limit: u64) -> Result<u64, FolderError> {
    let problem = |p: String| FolderError::Input {
        path: path.to_path_buf(),
        problem: p,
    };
    let meta = match fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(problem("no such file".into()));
        }
        Err(e) => return Err(io_error(path, &e)),
    };
    if meta.is_dir() {
        return Err(problem(format!("is a folder, not a {what} file")));
    }
    if !meta.is_file() {
        return Err(problem(format!(
            "is not a regular file (a pipe, socket or device?); give a {what} file"
        )));
    }
    if meta.len() > limit {
        return Err(problem(format!(
            "is {} bytes; a {what} file may hold at most {} bytes",
            meta.len(),
            limit
        )));
    }
    Ok(meta.len())
}

/// Read a regular file of at most `limit` bytes (see [`check_input`]).
pub fn read_input(path: &Path, what: &str, limit: u64) -> Result<Vec<u8>, FolderError> {
    check_input(path, what, limit)?;
    fs::read(path).map_err(|e| io_error(path, &e))
}

/// Read a regular UTF-8 text file of at most `limit` bytes.
pub fn read_input_text(path: &Path, what: &str, limit: u64) -> Result<String, FolderError> {
    let bytes = read_input(path, what, limit)?;
    String::from_utf8(bytes).map_err(|e| FolderError::Input {
        path: path.to_path_buf(),
        problem: format!(
            "is not UTF-8 text (invalid byte at offset {}); a {what} file is text",
            e.utf8_error().valid_up_to()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sandpack-folder-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn temp_names() {
        assert!(is_temp(".state.bin.tmp-123-4"));
        assert!(is_temp(".a.tmp-1-0"));
        assert!(!is_temp("state.bin.tmp-123-4"));
        assert!(!is_temp(".state.bin.tmp-12a-4"));
        assert!(!is_temp(".state.bin.tmp-12"));
        assert!(!is_temp(".paper.tex"));
    }

    #[test]
    fn force_clears_only_a_marked_folder_of_sandpack_entries() {
        let d = tmp("force");
        let out = d.join("out");
        // A new folder: nothing to clear.
        let p = check_output(&out, OutputKind::Pack, false).unwrap();
        assert!(p.clear.is_empty());
        prepare_output(&p).unwrap();
        assert_eq!(marker_kind(&out), Some(OutputKind::Pack));
        fs::write(out.join("pack.txt"), "1 2 3 4").unwrap();
        // Not empty: refused without force.
        let e = check_output(&out, OutputKind::Pack, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not empty") && e.contains("--force"), "{e}");
        // Another kind: refused even with force.
        let e = check_output(&out, OutputKind::Perm, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pack results, not perm"), "{e}");
        // A user's file: refused, and kept.
        fs::write(out.join("paper.tex"), "x").unwrap();
        let e = check_output(&out, OutputKind::Pack, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("paper.tex") && e.contains("nothing was removed"),
            "{e}"
        );
        fs::remove_file(out.join("paper.tex")).unwrap();
        // Sandpack's entries only: cleared.
        let p = check_output(&out, OutputKind::Pack, true).unwrap();
        assert_eq!(p.clear, vec![out.join("pack.txt")]);
        prepare_output(&p).unwrap();
        assert!(!out.join("pack.txt").exists() && out.join(MARKER).is_file());
        // An unmarked folder: refused.
        let plain = d.join("plain");
        fs::create_dir_all(&plain).unwrap();
        fs::write(plain.join("pack.txt"), "x").unwrap();
        let e = check_output(&plain, OutputKind::Pack, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no .sandpack-results marker"), "{e}");
        // A foreign file deep in an owned sub-folder: refused.
        let run = d.join("run");
        prepare_output(&check_output(&run, OutputKind::Run, false).unwrap()).unwrap();
        fs::create_dir_all(run.join("snapshots/strain-0.010")).unwrap();
        fs::write(run.join("snapshots/strain-0.010/notes.md"), "x").unwrap();
        let e = check_output(&run, OutputKind::Run, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("notes.md"), "{e}");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn root_and_current_folder_are_never_cleared() {
        let e = check_output(Path::new("/"), OutputKind::Run, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("root folder") || e.contains("current folder"),
            "{e}"
        );
    }

    #[test]
    fn inputs_must_be_regular_files() {
        let d = tmp("input");
        let e = check_input(&d, "experiment", 10).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let e = check_input(&d.join("none"), "experiment", 10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no such file"), "{e}");
        fs::write(d.join("big"), vec![b'a'; 100]).unwrap();
        let e = check_input(&d.join("big"), "experiment", 10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("100 bytes") && e.contains("at most 10"), "{e}");
        #[cfg(unix)]
        {
            let fifo = d.join("fifo");
            let ok = std::process::Command::new("mkfifo").arg(&fifo).status();
            if ok.is_ok_and(|s| s.success()) {
                let e = check_input(&fifo, "pack", 10).unwrap_err().to_string();
                assert!(e.contains("not a regular file"), "{e}");
            }
        }
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn os_text_once() {
        let e = io::Error::from_raw_os_error(2);
        assert!(!os_message(&e).contains("os error"));
    }
}
