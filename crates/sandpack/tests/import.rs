//! `sandpack convert` and experiments that start from a pack file (`[specimen] pack`).

mod common;
use common::{ok, sandpack, tmp};
use std::path::Path;

const CUBOID: &str = r#"
name = "tiny-cuboid"
procedure = "true-triaxial"
lateral = "servo-walls"

[specimen]
geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "2.5 mm", height = "3.75 mm" }
porosity = 0.40
distribution = "medium-ottawa"
seed = 4

[material]
contact = "linear"
kn = "1 MN/m"
ks = "1 MN/m"
density = "2650 kg/m3"
friction = 0.5
wall_friction = 0.0
local_damping = 0.7

[consolidation]
confining = "50 psi"
increment = "50 kPa"
increment_steps = 200
tolerance = "5 %"
unbalanced_force = 0.05

[shear]
rate = "10 /s"
axial_strain = "0.5 %"

[output]
history_interval = 100

[permeability]
enabled = false
"#;

/// The cuboid experiment starting from `pack` (and `extra` keys in `[specimen]`).
fn imported(pack: &Path, extra: &str, geometry: &str) -> String {
    CUBOID
        .replace(
            "porosity = 0.40\ndistribution = \"medium-ottawa\"\nseed = 4\n",
            &format!("pack = {:?}\n{extra}\n", pack.display().to_string()),
        )
        .replace(
            r#"geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "2.5 mm", height = "3.75 mm" }"#,
            geometry,
        )
}

const GEOMETRY: &str = r#"geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "2.5 mm", height = "3.75 mm" }"#;

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn convert_between_formats_and_refuse_to_overwrite() {
    let d = tmp("import", "convert");
    let src = d.join("a.txt");
    std::fs::write(&src, "# x y z r\n1 2 3 0.5\n4 5 6 0.25\n").unwrap();
    ok(&sandpack(&[
        "convert",
        src.to_str().unwrap(),
        d.join("a.dump").to_str().unwrap(),
    ]));
    let dump = std::fs::read_to_string(d.join("a.dump")).unwrap();
    assert!(dump.contains("ITEM: ATOMS id type x y z radius"), "{dump}");
    ok(&sandpack(&[
        "convert",
        d.join("a.dump").to_str().unwrap(),
        d.join("b.data.gz").to_str().unwrap(),
        "--scale",
        "0.001",
    ]));
    ok(&sandpack(&[
        "convert",
        d.join("b.data.gz").to_str().unwrap(),
        d.join("c.txt").to_str().unwrap(),
        "--to",
        "yade",
    ]));
    let c = std::fs::read_to_string(d.join("c.txt")).unwrap();
    assert!(
        c.starts_with("#format x_y_z_r\n1e-3 2e-3 3e-3 5e-4\n"),
        "{c}"
    );
    let again = sandpack(&[
        "convert",
        src.to_str().unwrap(),
        d.join("c.txt").to_str().unwrap(),
    ]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("exists"), "{}", stderr(&again));
    assert_eq!(std::fs::read_to_string(d.join("c.txt")).unwrap(), c);
    let bad = sandpack(&[
        "convert",
        src.to_str().unwrap(),
        d.join("d.txt").to_str().unwrap(),
        "--to",
        "pfc",
    ]);
    assert!(
        stderr(&bad).contains("pack format 'pfc' is not known"),
        "{}",
        stderr(&bad)
    );
}

#[test]
fn a_cuboid_pack_from_a_file_runs_with_servo_walls_and_floater_removal() {
    let d = tmp("import", "run");
    let exp = d.join("make.toml");
    std::fs::write(&exp, CUBOID).unwrap();
    ok(&sandpack(&[
        "pack",
        exp.to_str().unwrap(),
        "--out",
        d.join("spec").to_str().unwrap(),
    ]));
    // As another program would hand it over: a LAMMPS dump in millimetres, shifted.
    let pack = d.join("spec").join("pack.txt");
    let dump = d.join("in.dump");
    ok(&sandpack(&[
        "convert",
        pack.to_str().unwrap(),
        dump.to_str().unwrap(),
        "--scale",
        "1000",
    ]));
    let text = imported(
        Path::new("in.dump"),
        "pack_unit = \"1 mm\"\nfloaters = { min_contacts = 2, gap = \"20 %\" }",
        GEOMETRY,
    );
    let e2 = d.join("from-pack.toml");
    std::fs::write(&e2, text).unwrap();
    let out = d.join("res");
    ok(&sandpack(&[
        "run",
        e2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("specimen/specimen.json")).unwrap())
            .unwrap();
    let read = spec["spheres_read"].as_u64().unwrap();
    let kept = spec["particles"].as_u64().unwrap();
    assert_eq!(read, sandpack_lines(&pack));
    assert!(kept <= read && kept > read / 2, "{spec}");
    assert_eq!(
        read - kept,
        spec["floaters_removed"].as_u64().unwrap(),
        "{spec}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["particles"].as_u64().unwrap(), kept);
    assert!(summary["final_axial_strain"].as_f64().unwrap() >= 0.005 - 1e-9);
    // The servo walls held the lateral stress at 50 psi through the shear.
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = hist.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == "sigma_xx_boundary").unwrap();
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    let sxx: f64 = last[col].parse().unwrap();
    assert!((sxx - 344_738.0).abs() < 0.05 * 344_738.0, "σxx = {sxx}");
    // The results folder keeps what it imported, byte for byte.
    assert_eq!(
        std::fs::read(out.join("input").join("pack-in.dump")).unwrap(),
        std::fs::read(&dump).unwrap()
    );

    // Killed before its first checkpoint (simulated: stopped early, checkpoint removed), with
    // the original pack moved away since: the folder alone starts the run again.
    let again = d.join("again");
    ok(&sandpack(&[
        "run",
        e2.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "--stop-after",
        "50",
    ]));
    std::fs::remove_file(again.join("checkpoint").join("state.bin")).unwrap();
    std::fs::rename(&dump, d.join("moved.dump")).unwrap();
    let o = sandpack(&["resume", again.to_str().unwrap()]);
    ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("starting it again"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert_eq!(
        std::fs::read(again.join("history.csv")).unwrap(),
        std::fs::read(out.join("history.csv")).unwrap(),
        "the restarted run is the uninterrupted one"
    );
}

fn sandpack_lines(p: &Path) -> u64 {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .count() as u64
}

#[test]
fn bad_imported_packs_are_refused_before_anything_is_written() {
    let d = tmp("import", "bad");
    let pack = d.join("p.txt");
    // Two grains in a 2.5 mm × 2.5 mm × 3.75 mm box around them.
    std::fs::write(
        &pack,
        "# x y z r\n0 0 -1.5e-3 3e-4\n0 0 1.5e-3 3e-4\n1e-3 1e-3 0 2.4e-4\n-1e-3 -1e-3 0 2.4e-4\n",
    )
    .unwrap();
    let zero = d.join("zero.txt");
    std::fs::write(&zero, "# x y z r\n0 0 0 3e-4\n0 0 1e-3 0\n").unwrap();
    let walls = d.join("walls.txt");
    let case = |name: &str, text: String, needles: &[&str]| {
        let e = d.join(format!("{name}.toml"));
        std::fs::write(&e, text).unwrap();
        let out = d.join(format!("out-{name}"));
        let r = sandpack(&["run", e.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(!r.status.success(), "{name} should fail");
        for n in needles {
            assert!(
                stderr(&r).contains(n),
                "{name}: no '{n}' in:\n{}",
                stderr(&r)
            );
        }
        assert!(!out.exists(), "{name}: the results folder was created");
    };
    case(
        "zero-radius",
        imported(&zero, "", GEOMETRY),
        &["zero.txt:3: field 'r' = '0': a radius must be > 0"],
    );
    case(
        "too-small",
        imported(
            &pack,
            "",
            r#"geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "2.5 mm", height = "3.5 mm" }"#,
        ),
        &["sphere 0", "overlaps the wall z", "(low z)"],
    );
    case(
        "too-large",
        imported(
            &pack,
            "",
            r#"geometry = { shape = "cuboid", width_x = "5 mm", width_y = "2.5 mm", height = "3.75 mm" }"#,
        ),
        &["does not enclose the pack", "low x"],
    );
    std::fs::write(
        &walls,
        "box -1.25e-3 -1.25e-3 -1.875e-3 1.25e-3 1.25e-3 1.875e-3\n",
    )
    .unwrap();
    case(
        "walls-disagree",
        imported(
            &pack,
            &format!("walls = {:?}", walls.display().to_string()),
            r#"geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "3 mm", height = "3.75 mm" }"#,
        ),
        &["geometry width_y = 3e-3 m but the walls file"],
    );
    std::fs::write(
        &walls,
        "box -1.25e-3 -1.25e-3 -1.875e-3 1.25e-3 1.25e-3 1.0e-3\n",
    )
    .unwrap();
    case(
        "walls-cut-the-pack",
        imported(
            &pack,
            &format!("walls = {:?}", walls.display().to_string()),
            r#"geometry = { shape = "cuboid", width_x = "2.5 mm", width_y = "2.5 mm", height = "2.875 mm" }"#,
        ),
        &["sphere 1", "centre outside the wall z", "high z"],
    );
    case(
        "unknown-format",
        imported(&pack, "pack_format = \"pfc\"", GEOMETRY),
        &["specimen.pack_format", "pfc"],
    );
    case(
        "walls-without-pack",
        CUBOID.replace("seed = 4\n", "seed = 4\nwalls = \"w.txt\"\n"),
        &["specimen.walls/pack_format/pack_unit"],
    );
}

/// `rate = "10 /s"` on an imported cuboid held by servo walls is the true (logarithmic)
/// strain rate: between two shear rows `(1 − ε₂)/(1 − ε₁) = exp(−ε̇ (t₂ − t₁))`. A constant
/// platen speed (engineering rate) would give `1 − ε̇ (t₂ − t₁)/(1 − ε₁)` instead; the test
/// checks it can tell the two apart.
#[test]
fn the_strain_rate_of_an_imported_cuboid_is_the_true_rate() {
    let d = tmp("import", "rate");
    let exp = d.join("make.toml");
    std::fs::write(&exp, CUBOID).unwrap();
    ok(&sandpack(&[
        "pack",
        exp.to_str().unwrap(),
        "--out",
        d.join("spec").to_str().unwrap(),
    ]));
    let text = imported(&d.join("spec").join("pack.txt"), "", GEOMETRY)
        .replace("axial_strain = \"0.5 %\"", "axial_strain = \"1 %\"");
    let e2 = d.join("rate.toml");
    std::fs::write(&e2, text).unwrap();
    let out = d.join("res");
    ok(&sandpack(&[
        "run",
        e2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = hist.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (stage, time, eps) = (col("stage"), col("time"), col("axial_strain"));
    let shear: Vec<(f64, f64)> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[stage] == "shear")
        .map(|r| (r[time].parse().unwrap(), r[eps].parse().unwrap()))
        .collect();
    assert!(shear.len() >= 3, "{} shear rows", shear.len());
    let (t1, e1) = shear[0];
    let (t2, e2) = *shear.last().unwrap();
    assert!(e2 > 0.009 && e1 < 0.5 * e2, "ε from {e1} to {e2}");
    let rate = 10.0;
    let measured = (1.0 - e2) / (1.0 - e1);
    let exact = (-rate * (t2 - t1)).exp();
    let engineering = 1.0 - rate * (t2 - t1) / (1.0 - e1);
    let gap = (exact - engineering).abs();
    let err = (measured - exact).abs();
    assert!(gap > 1e-6, "the rates must be told apart: {gap:e}");
    assert!(
        err < 0.05 * gap,
        "(1-ε2)/(1-ε1) = {measured}, exp(-ε̇Δt) = {exact}, engineering {engineering}"
    );
}

/// Every format `sandpack convert` writes reads back to the same spheres, gzipped or not,
/// through a chain of conversions (text → each format → text).
#[test]
fn convert_round_trips_through_every_format() {
    let d = tmp("import", "roundtrip");
    let src = d.join("src.txt");
    std::fs::write(
        &src,
        "# x y z r\n0.1 0.2 0.3 0.05\n0.3333333333333333 -2.5e-3 7 0.125\n4 5 6 0.14285714285714285\n",
    )
    .unwrap();
    for fmt in ["xyzr", "csv", "yade", "lammps-data", "lammps-dump"] {
        for gz in ["", ".gz"] {
            let mid = d.join(format!("mid-{fmt}{gz}"));
            ok(&sandpack(&[
                "convert",
                src.to_str().unwrap(),
                mid.to_str().unwrap(),
                "--to",
                fmt,
            ]));
            if !gz.is_empty() {
                assert_eq!(&std::fs::read(&mid).unwrap()[..2], &[0x1f, 0x8b], "{fmt}");
            }
            let back = d.join(format!("back-{fmt}{gz}.txt"));
            ok(&sandpack(&[
                "convert",
                mid.to_str().unwrap(),
                back.to_str().unwrap(),
                "--from",
                fmt,
            ]));
            let spheres = |p: &Path| -> Vec<Vec<f64>> {
                std::fs::read_to_string(p)
                    .unwrap()
                    .lines()
                    .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
                    .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
                    .collect()
            };
            assert_eq!(spheres(&back), spheres(&src), "{fmt}{gz}");
        }
    }
}
