//! End-to-end contract of `sandpack study` on two tiny triaxial tests (about 600 grains each,
//! 1 % axial strain, no permeability) at 50 and 100 psi.
//!
//! Checks, none of which depends on numbers the code produced earlier:
//! - every case is an ordinary results folder and the study table has one row per case, in
//!   order, with the confining pressure each case asked for;
//! - the friction angle in the table is sin⁻¹((σ1 − σ3)/(σ1 + σ3)) of that case's peak;
//! - a study stopped inside its first case and run again ends with the same case histories,
//!   byte for byte, and the same table (but for the wall time) as an uninterrupted study;
//! - a bad study file writes nothing, and a folder holding another study is refused.

use std::path::{Path, PathBuf};

mod common;
use common::{TINY as BASE, ok, sandpack};

const STUDY: &str = r#"
name = "pressure"
base = "base.toml"

[[sweep]]
labels = ["p50", "p100"]
set = { "consolidation.confining" = ["50 psi", "100 psi"] }
"#;

fn tmp(name: &str) -> PathBuf {
    common::tmp("study-test", name)
}

/// The study table without its wall-time column (the one value a resumed study may change).
fn table(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_seconds").unwrap();
    std::iter::once(header.iter().map(|s| s.to_string()).collect())
        .chain(lines.map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != wall)
                .map(|(_, s)| s.to_string())
                .collect()
        }))
        .collect()
}

fn col(t: &[Vec<String>], row: usize, name: &str) -> f64 {
    let k = t[0].iter().position(|h| h == name).unwrap();
    t[row][k].parse().unwrap()
}

#[test]
fn a_study_runs_every_case_and_resumes_where_it_stopped() {
    let dir = tmp("runs");
    std::fs::write(dir.join("base.toml"), BASE).unwrap();
    let study = dir.join("study.toml");
    std::fs::write(&study, STUDY).unwrap();
    let s = study.to_str().unwrap();
    let full = dir.join("full");
    ok(&sandpack(&[
        "--threads",
        "1",
        "study",
        s,
        "--out",
        full.to_str().unwrap(),
    ]));
    for f in [
        "study.csv",
        "study.json",
        "study.toml",
        "experiments/p50.toml",
        "cases/p50/summary.json",
        "cases/p100/history.csv",
        "figures/deviatoric_stress.svg",
        "figures/volumetric_strain.png",
        "envelope/envelope.json",
    ] {
        assert!(full.join(f).is_file(), "missing {f}");
    }
    let t = table(&full);
    assert_eq!(t.len(), 3, "a header and one row per case");
    assert_eq!(t[1][0], "p50");
    assert_eq!(t[2][0], "p100");
    let psi = 6894.757293168361;
    assert!((col(&t, 1, "sigma_xx_pa") - 50.0 * psi).abs() < 1e-6);
    assert!((col(&t, 2, "sigma_xx_pa") - 100.0 * psi).abs() < 1e-6);
    for row in 1..=2 {
        let label = &t[row][0];
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(full.join(format!("cases/{label}/summary.json"))).unwrap(),
        )
        .unwrap();
        let s1 = summary["peak_axial_stress_pa"].as_f64().unwrap();
        let s3 = summary["confining_pa"].as_f64().unwrap();
        let phi = ((s1 - s3) / (s1 + s3)).asin().to_degrees();
        let got = col(&t, row, "peak_friction_angle_deg");
        assert!((got - phi).abs() < 1e-9, "{label}: φ {got} vs {phi}");
        assert!(phi > 0.0 && phi < 90.0, "{label}: φ {phi}");
    }

    // Stopped 2,000 steps into the first case, then run again (twice: once more stopped).
    let part = dir.join("part");
    let p = part.to_str().unwrap();
    ok(&sandpack(&["study", s, "--out", p, "--stop-after", "2000"]));
    assert!(part.join("cases/p50/checkpoint/state.bin").is_file());
    assert!(
        !part.join("study.csv").exists(),
        "a stopped study has no table"
    );
    assert!(
        !part.join("cases/p100").exists(),
        "the second case has not started"
    );
    ok(&sandpack(&["study", s, "--out", p, "--stop-after", "3000"]));
    ok(&sandpack(&["--threads", "2", "study", s, "--out", p]));
    for label in ["p50", "p100"] {
        let a = std::fs::read(full.join(format!("cases/{label}/history.csv"))).unwrap();
        let b = std::fs::read(part.join(format!("cases/{label}/history.csv"))).unwrap();
        assert!(
            a == b,
            "{label}: resumed history differs from the uninterrupted one"
        );
    }
    assert_eq!(table(&full), table(&part));

    // Another study into the same folder is refused; the folder keeps its results.
    std::fs::write(&study, STUDY.replace("100 psi", "150 psi")).unwrap();
    let out = sandpack(&["study", s, "--out", p]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("another study"), "{err}");
    assert_eq!(table(&full), table(&part));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_study_writes_nothing() {
    let dir = tmp("bad");
    std::fs::write(dir.join("base.toml"), BASE).unwrap();
    let study = dir.join("study.toml");
    let out = dir.join("out");
    for (text, needles) in [
        (
            STUDY.replace("\"100 psi\"", "\"100 psu\""),
            &["p100", "psu"][..],
        ),
        (
            STUDY.replace("base.toml", "missing.toml"),
            &["missing.toml"][..],
        ),
        (
            STUDY.replace("labels", "lables"),
            &["lables", "allowed"][..],
        ),
        (
            STUDY.replace("[\"p50\", \"p100\"]", "[\"p50\"]"),
            &["1 labels for 2 cases"][..],
        ),
    ] {
        std::fs::write(&study, &text).unwrap();
        let r = sandpack(&[
            "study",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!r.status.success(), "accepted:\n{text}");
        let err = String::from_utf8_lossy(&r.stderr);
        for n in needles {
            assert!(err.contains(n), "'{n}' not in: {err}");
        }
        assert!(!out.exists(), "a refused study wrote {}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
