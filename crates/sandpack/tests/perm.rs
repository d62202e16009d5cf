//! `sandpack perm` end to end on a pack with cubic symmetry (a jittered face-centred cubic
//! lattice, so its permeability is isotropic up to the jitter): the uncertainty's sphere set
//! is the main sphere plus offset spheres, the offset spheres' looser residual does not move
//! the intervals, a rerun with `--force` replaces sandpack's own results with the same
//! numbers, and a tolerance out of range is refused before anything is written.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// 7 × 7 × 7 FCC cells of 1 mm (1,372 grains), radii 0.95 of touching, centres moved by up
/// to ±1.5 % of the radius (a fixed linear congruential sequence).
fn write_fcc(dir: &Path) -> PathBuf {
    let a = 1e-3;
    let r = 0.95 * a / (2.0 * 2f64.sqrt());
    let mut state: u64 = 12345;
    let mut jitter = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.03 * r
    };
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut s = String::from("# x y z r (m)\n");
    for i in 0..7 {
        for j in 0..7 {
            for k in 0..7 {
                for b in basis {
                    let c = [
                        (i as f64 + b[0] - 3.5) * a + jitter(),
                        (j as f64 + b[1] - 3.5) * a + jitter(),
                        (k as f64 + b[2] - 3.5) * a + jitter(),
                    ];
                    s.push_str(&format!("{:e} {:e} {:e} {r:e}\n", c[0], c[1], c[2]));
                }
            }
        }
    }
    let p = dir.join("fcc.txt");
    std::fs::write(&p, s).unwrap();
    p
}

fn perm(pack: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let (pack, out) = (pack.display().to_string(), out.display().to_string());
    let mut args = vec![
        "--threads",
        "2",
        "perm",
        &pack,
        "--radius",
        "2.4 mm",
        "--bootstrap",
        "60",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    sandpack(&args)
}

fn ci95(j: &serde_json::Value, field: &str) -> Vec<f64> {
    j["uncertainty"][field]["ci95"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
        .collect()
}

#[test]
fn the_sphere_set_is_the_main_sphere_and_offsets_solved_to_a_looser_residual() {
    let d = tmp("perm", "fcc");
    let pack = write_fcc(&d);
    let out = d.join("p");
    ok(&perm(&pack, &out, &[]));
    let j = read_json(&out.join("permeability.json"));
    let u = &j["uncertainty"];
    assert_eq!(u["offset_tolerance"].as_f64(), Some(1e-6), "{u}");
    let spheres = u["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), 7);
    // The set's centre is the main control sphere itself, solved once.
    assert_eq!(spheres[0]["control_volume"], j["control_volume"]);
    let main_r = j["control_volume"]["radius"].as_f64().unwrap();
    for s in &spheres[1..] {
        let r = s["control_volume"]["radius"].as_f64().unwrap();
        assert!(
            r < main_r && r >= 0.5 * main_r,
            "offset radius {r} of {main_r}"
        );
    }
    // Cubic symmetry: the tensor's anisotropy does not stand out of the noise.
    assert_eq!(u["tensor_m2"]["anisotropic"], false, "{}", u["tensor_m2"]);
    let k = j["tensor"]["principal_m2"].as_array().unwrap();
    let (k1, k3) = (k[0].as_f64().unwrap(), k[2].as_f64().unwrap());
    assert!(k1 / k3 < 1.05, "FCC tensor k1/k3 = {}", k1 / k3);

    // Solved to 10⁻¹⁰ like the main sphere, the intervals move by far less than their width.
    let exact = d.join("exact");
    ok(&perm(&pack, &exact, &["--offset-tolerance", "1e-10"]));
    let je = read_json(&exact.join("permeability.json"));
    for field in ["tensor_m2", "ellipsoid_ratio"] {
        let (a, b) = (ci95(&j, field), ci95(&je, field));
        for (x, y) in a.iter().zip(&b) {
            assert!((x / y - 1.0).abs() < 2e-3, "{field}: {x} against {y}");
        }
    }
    assert_eq!(j["tensor"], je["tensor"], "the main sphere is solved alike");

    // sandpack's own results (with the uncertainty's figures) are replaced, same numbers.
    ok(&perm(&pack, &out, &["--force"]));
    let again = read_json(&out.join("permeability.json"));
    assert_eq!(again["tensor"], j["tensor"]);
    assert_eq!(again["uncertainty"], j["uncertainty"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_offset_tolerance_out_of_range_is_refused_before_anything_is_written() {
    let d = tmp("perm", "bad-tolerance");
    let pack = write_fcc(&d);
    for bad in ["0", "0.5", "NaN"] {
        let out = d.join(format!("p-{bad}"));
        let o = perm(&pack, &out, &["--offset-tolerance", bad]);
        assert!(!o.status.success(), "--offset-tolerance {bad} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--offset-tolerance") && err.contains("0.01"),
            "{err}"
        );
        assert!(!out.exists(), "{} created", out.display());
    }
    let _ = std::fs::remove_dir_all(&d);
}
