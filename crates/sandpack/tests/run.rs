//! End-to-end contract of `sandpack run` / `sandpack resume` on a tiny triaxial test.
//!
//! Scenario: about 600 grains of the thesis's Medium Ottawa distribution in a 2.5 mm × 3.75 mm
//! cylinder, consolidated to 50 psi and sheared to 1 % axial strain with snapshots at 0.5 % and
//! 1 %. Checks, none of which depends on numbers the code produced earlier:
//! - the results folder holds every file the README promises;
//! - consolidation reaches the confining pressure (σzz of the last consolidation row within
//!   10 % of 345 kPa: the servo tolerance is 5 %, and the row may precede convergence by up to
//!   one history interval);
//! - a run stopped part-way and resumed from its checkpoint writes the same history, byte for
//!   byte, as the uninterrupted run (the engine and the procedure are deterministic and the
//!   checkpoint holds their whole state);
//! - bad experiment files fail with the key and the allowed values, and leave no folder behind.

use std::path::{Path, PathBuf};

mod common;
use common::{TINY, ok, sandpack};

fn tmp(name: &str) -> PathBuf {
    common::tmp("run-test", name)
}

fn column(csv: &str, name: &str) -> Vec<(String, f64)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_string(), f[k].parse().unwrap())
        })
        .collect()
}

/// `sandpack run` of the experiment `text` into `dir/out`, which must succeed; its output and
/// `summary.json`.
fn run_ok(dir: &Path, text: &str) -> (std::process::Output, serde_json::Value) {
    let exp = dir.join("experiment.toml");
    std::fs::write(&exp, text).unwrap();
    let out = dir.join("out");
    let o = sandpack(&["run", exp.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    ok(&o);
    let summary =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (o, summary)
}

#[test]
fn run_and_resume_give_the_same_history() {
    let dir = tmp("resume");
    let exp = dir.join("tiny.toml");
    std::fs::write(&exp, TINY).unwrap();
    let full = dir.join("full");
    let part = dir.join("part");
    let e = exp.to_str().unwrap();
    ok(&sandpack(&[
        "run",
        e,
        "--out",
        full.to_str().unwrap(),
        "--checkpoint-every",
        "1500",
    ]));
    for f in [
        "experiment.toml",
        "summary.json",
        "history.csv",
        "cracks.json",
        "cracks.csv",
        "specimen/pack.txt",
        "specimen/specimen.json",
        "snapshots/consolidated/snapshot.json",
        "snapshots/strain-0.005/snapshot.json",
        "snapshots/strain-0.010/pack.txt",
        "figures/deviatoric_stress.svg",
        "figures/volumetric_strain.png",
        "checkpoint/state.bin",
    ] {
        assert!(full.join(f).is_file(), "missing {f}");
    }
    let hist = std::fs::read_to_string(full.join("history.csv")).unwrap();
    let szz = column(&hist, "sigma_zz_platens");
    let k = szz
        .iter()
        .position(|(s, _)| s == "shear")
        .expect("a shear row");
    assert!(k > 0, "consolidation rows come first");
    let consolidated = szz[k - 1].1;
    let target = 50.0 * 6894.757293168361;
    assert!(
        (consolidated - target).abs() < 0.10 * target,
        "σzz at the end of consolidation {consolidated} vs {target}"
    );

    // The summary's porosities are the history's: the consolidated reference and the end.
    let phi = column(&hist, "porosity");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap()).unwrap();
    let (phi0, phi1) = (
        summary["initial_porosity"].as_f64().unwrap(),
        summary["final_porosity"].as_f64().unwrap(),
    );
    assert_eq!(
        phi0,
        phi[k - 1].1,
        "initial porosity is the consolidated row's"
    );
    assert_eq!(phi1, phi.last().unwrap().1);
    assert!((summary["porosity_ratio"].as_f64().unwrap() - phi1 / phi0).abs() < 1e-15);
    // Provenance names the program and its threads; a run without bonds still writes the
    // crack table's header.
    let prov = &summary["provenance"];
    assert!(prov["program"].as_str().unwrap().starts_with("sandpack "));
    assert!(prov["threads"].as_u64().unwrap() >= 1);
    let cracks = std::fs::read_to_string(full.join("cracks.csv")).unwrap();
    assert!(
        cracks.starts_with("step,time,axial_strain,x_m,y_m,z_m,"),
        "{cracks}"
    );

    // Stop after 2,000 steps (mid-consolidation or early shear), resume, stop again, resume.
    let p = part.to_str().unwrap();
    ok(&sandpack(&[
        "run",
        e,
        "--out",
        p,
        "--checkpoint-every",
        "1500",
        "--stop-after",
        "2000",
    ]));
    assert!(
        !part.join("summary.json").exists(),
        "a stopped run has no summary yet"
    );
    ok(&sandpack(&["resume", p, "--stop-after", "2500"]));
    ok(&sandpack(&["resume", p]));
    let a = std::fs::read(full.join("history.csv")).unwrap();
    let b = std::fs::read(part.join("history.csv")).unwrap();
    assert!(a == b, "resumed history differs from the uninterrupted one");
    let sa = std::fs::read(full.join("snapshots/strain-0.010/pack.txt")).unwrap();
    let sb = std::fs::read(part.join("snapshots/strain-0.010/pack.txt")).unwrap();
    assert!(sa == sb, "resumed final snapshot differs");
    let _ = std::fs::remove_dir_all(&dir);
}

fn fails_with(text: &str, needles: &[&str]) {
    let dir = tmp("bad");
    let exp = dir.join("bad.toml");
    std::fs::write(&exp, text).unwrap();
    let out_dir = dir.join("out");
    let out = sandpack(&[
        "run",
        exp.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success(), "a bad file must fail");
    let err = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(err.contains(n), "error lacks '{n}':\n{err}");
    }
    assert!(!out_dir.exists(), "nothing may be written for a bad file");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_experiment_files_are_refused_before_anything_is_written() {
    fails_with(&TINY.replace("\"50 psi\"", "\"50 psu\""), &["psu", "psi"]);
    fails_with(
        &TINY.replace("seed = 3", "seed = 3\ncolour = 1"),
        &["colour"],
    );
    fails_with(
        &TINY.replace("\"1 %\"\n\n[output]", "\"60 %\"\n\n[output]"),
        &["axial_strain"],
    );
}

#[test]
fn an_occupied_results_folder_is_not_overwritten() {
    let dir = tmp("occupied");
    std::fs::write(dir.join("keep.txt"), "precious").unwrap();
    let out = sandpack(&["run", "--out", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not empty") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("keep.txt")).unwrap(),
        "precious"
    );
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}

#[test]
fn a_checkpoint_of_another_layout_is_named_not_misread() {
    let dir = tmp("version");
    std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
    // A run state of layout version 1 (the version is the leading varint of the encoding).
    sandpack_io::write_checkpoint(dir.join("checkpoint/state.bin"), &[1, 0, 0, 0]).unwrap();
    let out = sandpack(&["resume", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run-state version 1"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A permeability analysis that cannot work (a control sphere of one grain radius holds no
/// pore in most of the 58 regions) does not throw away the mechanical test: the run finishes,
/// and the summary and the output say what failed. The specimen has its floaters removed, so
/// it is looser than the packing's target porosity: that is no failed packing.
#[test]
fn a_failed_permeability_analysis_is_reported_and_the_run_goes_on() {
    let dir = tmp("perm-fails");
    // With the thesis's floater removal too: the specimen ends looser than the packing's
    // target porosity, as it should, and is accepted.
    let text = TINY
        .replace(
            "[permeability]\nenabled = false",
            "[permeability]\nenabled = true\ncontrol_radius = 1.0",
        )
        .replace(
            "seed = 3\n",
            "seed = 3\nfloaters = { min_contacts = 4, gap = \"20 %\" }\n",
        );
    assert_ne!(
        text, TINY,
        "the tiny experiment has a [permeability] table to change"
    );
    let (o, summary) = run_ok(&dir, &text);
    let errors = summary["permeability_errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].as_str().unwrap().contains("consolidated"),
        "{errors:?}"
    );
    assert_eq!(summary["permeability"].as_array().unwrap().len(), 0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("WARNING"));
    assert!(summary["final_axial_strain"].as_f64().unwrap() >= 0.01 - 1e-9);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A specimen narrower than the thesis's control sphere (12 r_max) is analysed on the
/// largest sphere that fits it once consolidated, and every later snapshot on that same
/// sphere (the per-direction K0 needs the same regions on both states). The built-in default
/// experiment is such a specimen: its sheared snapshots used to fail because the network
/// drawn for `network.vtp` was rebuilt from the default options, not from the sphere analysed.
#[test]
fn a_narrow_specimen_keeps_one_control_sphere_through_every_snapshot() {
    let dir = tmp("perm-narrow");
    let text = TINY
        .replace(
            "diameter = \"2.5 mm\", height = \"3.75 mm\"",
            "diameter = \"4 mm\", height = \"6 mm\"",
        )
        .replace(
            "[permeability]\nenabled = false",
            "[permeability]\nenabled = true",
        );
    assert!(text.contains("4 mm") && text.contains("enabled = true"));
    let (o, summary) = run_ok(&dir, &text);
    let out = dir.join("out");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("does not fit this specimen"),
        "the default sphere should not fit a 4 mm cylinder of 250 µm grains"
    );
    let errors = summary["permeability_errors"].as_array().unwrap();
    assert!(errors.is_empty(), "{errors:?}");
    let labels: Vec<&str> = summary["permeability"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels.len(),
        3,
        "consolidated and two snapshots: {labels:?}"
    );
    // One control sphere for all three: the one the consolidated state chose.
    let sphere = |label: &str| -> serde_json::Value {
        let p = out
            .join("snapshots")
            .join(label)
            .join("permeability")
            .join("permeability.json");
        let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            p.with_file_name("network.vtp").is_file(),
            "{label}: network.vtp"
        );
        j["control_volume"].clone()
    };
    let first = sphere(labels[0]);
    assert!(first["radius"].as_f64().unwrap() > 0.0, "{first}");
    for l in &labels[1..] {
        assert_eq!(sphere(l), first, "{l}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
