//! Helpers shared by the binary's end-to-end tests.
#![allow(dead_code)] // each test file uses its own subset

use std::path::PathBuf;
use std::process::{Command, Output};

/// About 600 grains of Medium Ottawa sand in a 2.5 × 3.75 mm cylinder, consolidated to
/// 50 psi and sheared to 1 % with snapshots at 0.5 % and 1 %, no permeability: seconds.
pub const TINY: &str = include_str!("../data/tiny.toml");

/// A fresh, empty folder for one test (`<suite>-<pid>-<name>` under the temp dir).
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sandpack-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn sandpack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sandpack"))
        .args(args)
        .output()
        .expect("binary runs")
}

pub fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "sandpack failed:\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A JSON file sandpack wrote.
pub fn read_json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}
