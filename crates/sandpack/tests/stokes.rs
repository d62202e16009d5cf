//! `sandpack perm --method stokes` end to end: a simple-cubic array of spheres read from a
//! pack file, one periodic cell of it voxelised, against the drag of Zick & Homsy (1982,
//! Table 2; docs/stokes.md §4); and a run stopped before convergence either refused or, when
//! allowed, labelled in the printout and in `stokes.json`.

mod common;
use common::*;
use std::path::Path;

/// Solid fraction 0.216 of the simple-cubic array, Zick & Homsy's drag K = 7.442.
const C: f64 = 0.216;
const K_ZH: f64 = 7.442;
/// Lattice spacing, m.
const A: f64 = 1e-3;

/// A 3 × 3 × 3 simple-cubic pack about the origin; the cube [0, a]³ is one periodic cell.
fn write_lattice(dir: &Path) -> std::path::PathBuf {
    let r = A * (3.0 * C / (4.0 * std::f64::consts::PI)).cbrt();
    let mut s = String::from("# x y z r (m)\n");
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                let (x, y, z) = (i as f64 * A, j as f64 * A, k as f64 * A);
                s.push_str(&format!("{x:e} {y:e} {z:e} {r:e}\n"));
            }
        }
    }
    let p = dir.join("lattice.txt");
    std::fs::write(&p, s).unwrap();
    p
}

/// `sandpack perm` of the lattice with one periodic cell [0, a]³ at 20 voxels per spacing.
fn perm_cell(pack: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let (pack, out) = (pack.display().to_string(), out.display().to_string());
    let mut args = vec![
        "--threads",
        "2",
        "perm",
        &pack,
        "--method",
        "stokes",
        "--cube-centre",
        "0.5,0.5,0.5 mm",
        "--cube-edge",
        "1 mm",
        "--voxel",
        "0.05 mm",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    sandpack(&args)
}

#[test]
fn stokes_cell_of_a_simple_cubic_array_matches_zick_homsy() {
    let d = tmp("stokes", "zick-homsy");
    let pack = write_lattice(&d);
    let out = d.join("st");
    let o = perm_cell(&pack, &out, &[]);
    ok(&o);
    let j = read_json(&out.join("stokes.json"));
    assert_eq!(j["converged"], true, "{j}");
    let r = A * (3.0 * C / (4.0 * std::f64::consts::PI)).cbrt();
    // Darcy with the drag of one sphere per cell: k = a³ / (6π r K).
    let k_zh = A.powi(3) / (6.0 * std::f64::consts::PI * r * K_ZH);
    let k = &j["tensor"]["k_m2"];
    for i in 0..3 {
        let kii = k[i][i].as_f64().unwrap();
        assert!(
            (kii / k_zh - 1.0).abs() < 0.02,
            "k_{i}{i} = {kii:e}, Zick & Homsy {k_zh:e}"
        );
        for jj in 0..3 {
            if jj != i {
                let kij = k[i][jj].as_f64().unwrap();
                assert!(kij.abs() < 0.01 * kii, "k_{i}{jj} = {kij:e}");
            }
        }
    }
    // Cubic symmetry: one permeability, not an anisotropy.
    assert!(
        j["anisotropy"].as_f64().unwrap() < 1.01,
        "{}",
        j["anisotropy"]
    );
    for f in j["forcings"].as_array().unwrap() {
        assert_eq!(f["converged"], true);
        assert!(f["rel_error"].as_f64().unwrap() <= 1e-5, "{f}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_stokes_run_stopped_before_convergence_is_refused_or_labelled() {
    let d = tmp("stokes", "unconverged");
    let pack = write_lattice(&d);
    let refused = d.join("refused");
    let o = perm_cell(&pack, &refused, &["--max-steps", "200"]);
    assert!(!o.status.success(), "a run that did not converge must fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("200"), "the error names the step limit: {err}");
    assert!(!refused.join("stokes.json").exists(), "nothing written");

    let kept = d.join("kept");
    let o = perm_cell(&pack, &kept, &["--max-steps", "200", "--allow-unconverged"]);
    ok(&o);
    let printed =
        String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(printed.contains("NOT CONVERGED"), "{printed}");
    let j = read_json(&kept.join("stokes.json"));
    assert_eq!(j["converged"], false);
    // Its own results are sandpack's to replace.
    ok(&perm_cell(
        &pack,
        &kept,
        &["--max-steps", "200", "--allow-unconverged", "--force"],
    ));
    assert!(
        j["warning"]
            .as_str()
            .is_some_and(|w| w.contains("NOT CONVERGED")),
        "{}",
        j["warning"]
    );
    let _ = std::fs::remove_dir_all(&d);
}
