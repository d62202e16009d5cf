//! `sandpack convert <in> <out>`: a sphere pack from one program's format to another's
//! (sandpack `x y z r`, CSV, YADE text, LAMMPS/LIGGGHTS data and dump files; any of them
//! gzipped). The formats themselves live in `sandpack_io::formats`.

use anyhow::{Context, Result, bail};
use sandpack_io::formats::{self, LammpsOptions, PackFormat};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// Pack file to read.
    pub input: PathBuf,
    /// Pack file to write (refused if it exists, unless --force).
    pub output: PathBuf,
    /// Input format: xyzr, csv, yade, lammps-data, lammps-dump (default: from the name or
    /// the content).
    #[arg(long)]
    pub from: Option<String>,
    /// Output format (default: from the output name; `x y z r` text otherwise).
    #[arg(long)]
    pub to: Option<String>,
    /// Multiply every coordinate and radius by this factor (e.g. 0.001 for a file in mm).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Grain density written into a LAMMPS data file, kg/m³.
    #[arg(long, default_value_t = 2650.0)]
    pub density: f64,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// The format named on the command line, or the one the file name suggests.
fn format_of(name: Option<&str>, path: &Path) -> Result<Option<PackFormat>> {
    Ok(match name {
        Some(n) => Some(
            n.parse()
                .with_context(|| format!("format for {}", path.display()))?,
        ),
        None => PackFormat::from_name(path),
    })
}

pub fn run(args: &ConvertArgs) -> Result<()> {
    if !(args.scale.is_finite() && args.scale > 0.0) {
        bail!("--scale {}: must be a finite number > 0", args.scale);
    }
    if !(args.density.is_finite() && args.density > 0.0) {
        bail!(
            "--density {}: must be a finite number > 0 (kg/m³)",
            args.density
        );
    }
    let from = format_of(args.from.as_deref(), &args.input)?;
    let to = format_of(args.to.as_deref(), &args.output)?.unwrap_or(PackFormat::Xyzr);
    if args.output.exists() && !args.force {
        bail!(
            "{} exists: choose another output name or pass --force to replace it",
            args.output.display()
        );
    }
    let read = formats::read_pack_as(&args.input, from)?;
    let pack = if args.scale == 1.0 {
        read.pack
    } else {
        read.pack.scaled(args.scale)
    };
    let container = read.container.map(|c| c.scaled(args.scale));
    formats::write_pack_as(
        &args.output,
        &pack,
        to,
        &LammpsOptions {
            density: args.density,
            container,
        },
    )?;
    println!(
        "{} spheres: {} ({}) → {} ({})",
        pack.len(),
        args.input.display(),
        read.format,
        args.output.display(),
        to
    );
    Ok(())
}

/// What `[specimen] pack = "file"` brought in (`specimen/specimen.json` of the run).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ImportSummary {
    pub source: String,
    pub format: String,
    pub unit_m: f64,
    pub spheres_read: usize,
    pub floaters_removed: usize,
    pub particles: usize,
    /// The container after the shift, in sandpack's coordinates (centred on the origin).
    pub container: String,
    /// Added to every centre so the container is centred on the origin, m.
    pub shift_m: [f64; 3],
    /// Porosity of the pack in its container (overlaps not subtracted).
    pub porosity: f64,
    pub r_min_m: f64,
    pub r_max_m: f64,
}

/// An imported specimen: the pack in sandpack's frame and what was done to it.
pub struct Imported {
    pub pack: sandpack_pack::Pack,
    pub summary: ImportSummary,
    /// The walls file's container after the shift (lower and upper corners, m): where the
    /// rig puts its walls. None without a walls file (the walls then touch the grains).
    pub walls_m: Option<([f64; 3], [f64; 3])>,
}

/// Largest overlap of a grain with a wall of its container, as a fraction of its radius: a
/// pack equilibrated under stress presses on its walls (at 50 psi with Hertz contacts the
/// overlap is of order 10⁻³ r), a pack from another container does not fit.
pub const WALL_OVERLAP_ALLOWED: f64 = 0.02;

/// Where the files an experiment imports (`[specimen] pack`, `walls`) are found.
#[derive(Debug, Clone, Copy)]
pub enum Inputs<'a> {
    /// Relative to this folder, the experiment file's own (absolute paths as they are).
    Beside(&'a Path),
    /// The copies a run keeps in its results folder's `input/` (see [`input_copy`]), so a
    /// run restarted from the folder alone finds them wherever the originals went.
    Copied(&'a Path),
}

/// The kind of an imported file, which names its copy in a results folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputRole {
    Pack,
    Walls,
}

/// Folder of a results folder that keeps the imported files.
pub const INPUT_DIR: &str = "input";

/// The copy of an imported file in the results folder `dir`: `input/pack-<name>` or
/// `input/walls-<name>` (the name keeps its extension, which may name its format).
pub fn input_copy(dir: &Path, file: &str, role: InputRole) -> PathBuf {
    let name = Path::new(file)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let prefix = match role {
        InputRole::Pack => "pack-",
        InputRole::Walls => "walls-",
    };
    dir.join(INPUT_DIR).join(format!("{prefix}{name}"))
}

impl Inputs<'_> {
    pub fn path(&self, file: &str, role: InputRole) -> PathBuf {
        match *self {
            Inputs::Beside(base) => {
                let p = Path::new(file);
                if p.is_absolute() {
                    p.to_path_buf()
                } else {
                    base.join(p)
                }
            }
            Inputs::Copied(dir) => input_copy(dir, file, role),
        }
    }
}

/// Read, check and place an imported pack (`[specimen] pack`, `pack_format`, `pack_unit`,
/// `walls`): the pack must lie inside its container (the walls file, or the experiment's
/// geometry centred on the pack's bounds), the container must fit the pack, and the
/// geometry's shape and sizes must agree with the walls file. The pack is shifted so the
/// container is centred on the origin (sandpack's frame) and floaters are removed when the
/// experiment asks for it. Nothing is written; the files are found through `inputs`.
pub fn import_pack(
    exp: &sandpack_lab::experiment::Experiment,
    imp: &sandpack_lab::experiment::ImportSpec,
    inputs: Inputs,
) -> Result<Imported> {
    use formats::Container;
    use sandpack_lab::experiment::Geometry;
    let path = inputs.path(&imp.pack, InputRole::Pack);
    let key = |k: &str, v: &str| format!("specimen.{k} = {v:?} ({})", path.display());
    let format = imp
        .format
        .as_deref()
        .map(str::parse::<PackFormat>)
        .transpose()
        .with_context(|| key("pack_format", imp.format.as_deref().unwrap_or("")))?;
    let read = formats::read_pack_as(&path, format).with_context(|| key("pack", &imp.pack))?;
    let spheres_read = read.pack.len();
    let pack = if imp.unit == 1.0 {
        read.pack
    } else {
        read.pack.scaled(imp.unit)
    };
    sandpack_config::check_stiffness_for(exp, pack.r_max())
        .with_context(|| format!("the grains of {}", path.display()))?;
    let (lo, hi) = pack.bounds();
    let mid = [
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    ];
    let geometry = exp.specimen.geometry;
    let container = match &imp.walls {
        Some(w) => {
            let wp = inputs.path(w, InputRole::Walls);
            let c = formats::read_container(&wp)
                .with_context(|| format!("[specimen] walls = {w:?} ({})", wp.display()))?
                .scaled(imp.unit);
            let agree = |what: &str, geo: f64, walls: f64| -> Result<()> {
                if (geo - walls).abs() > 0.01 * walls {
                    bail!(
                        "[specimen] geometry {what} = {geo:e} m but the walls file {w:?} gives {walls:e} m; make them agree (within 1 %)"
                    );
                }
                Ok(())
            };
            match (c, geometry) {
                (
                    Container::Box { lo, hi },
                    Geometry::Cuboid {
                        width_x,
                        width_y,
                        height,
                    },
                ) => {
                    agree("width_x", width_x, hi[0] - lo[0])?;
                    agree("width_y", width_y, hi[1] - lo[1])?;
                    agree("height", height, hi[2] - lo[2])?;
                }
                (
                    Container::Cylinder {
                        radius, z_lo, z_hi, ..
                    },
                    Geometry::Cylinder { diameter, height },
                ) => {
                    agree("diameter", diameter, 2.0 * radius)?;
                    agree("height", height, z_hi - z_lo)?;
                }
                (c, g) => bail!(
                    "[specimen] walls = {w:?} describes a {} but geometry is a {}",
                    if matches!(c, Container::Box { .. }) {
                        "box"
                    } else {
                        "cylinder"
                    },
                    if matches!(g, Geometry::Cuboid { .. }) {
                        "cuboid"
                    } else {
                        "cylinder"
                    }
                ),
            }
            c
        }
        None => match geometry {
            Geometry::Cuboid {
                width_x,
                width_y,
                height,
            } => {
                let h = [0.5 * width_x, 0.5 * width_y, 0.5 * height];
                Container::Box {
                    lo: [mid[0] - h[0], mid[1] - h[1], mid[2] - h[2]],
                    hi: [mid[0] + h[0], mid[1] + h[1], mid[2] + h[2]],
                }
            }
            Geometry::Cylinder { diameter, height } => Container::Cylinder {
                centre: [mid[0], mid[1]],
                radius: 0.5 * diameter,
                z_lo: mid[2] - 0.5 * height,
                z_hi: mid[2] + 0.5 * height,
            },
        },
    };
    formats::check_enclosed(&pack, &container, WALL_OVERLAP_ALLOWED).with_context(|| {
        format!(
            "[specimen] pack = {:?} in {}",
            imp.pack,
            match &imp.walls {
                Some(w) => format!("the walls of {w:?}"),
                None => "the [specimen] geometry centred on the pack".to_string(),
            }
        )
    })?;
    let centre = match container {
        Container::Box { lo, hi } => [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ],
        Container::Cylinder {
            centre, z_lo, z_hi, ..
        } => [centre[0], centre[1], 0.5 * (z_lo + z_hi)],
    };
    let shift = centre.map(|c| -c);
    let mut pack = pack;
    for c in &mut pack.centres {
        for k in 0..3 {
            c[k] += shift[k];
        }
    }
    let mut removed = 0;
    if let Some(fl) = exp.floater_params() {
        let world =
            sandpack_lab::procedure::world_from_pack(&pack, exp.sim_params(), exp.material())?;
        // No step has run, so storage order is the pack's order.
        let counts =
            sandpack_lab::specimen::contact_counts(&world, &geometry, fl.gap, fl.count_walls);
        let keep: Vec<bool> = counts.iter().map(|&n| n >= fl.min_contacts).collect();
        removed = keep.iter().filter(|k| !**k).count();
        if removed == pack.len() {
            bail!(
                "[specimen] floaters: every one of the {} grains of {:?} has fewer than {} contacts; the pack is not dense enough for this rule",
                pack.len(),
                imp.pack,
                fl.min_contacts
            );
        }
        retain_by(&mut pack.centres, &keep);
        retain_by(&mut pack.radii, &keep);
        if let Some(ids) = pack.ids.as_mut() {
            retain_by(ids, &keep);
        }
        if let Some(cl) = pack.classes.as_mut() {
            retain_by(cl, &keep);
        }
    }
    let shifted = match container {
        Container::Box { lo, hi } => Container::Box {
            lo: [lo[0] + shift[0], lo[1] + shift[1], lo[2] + shift[2]],
            hi: [hi[0] + shift[0], hi[1] + shift[1], hi[2] + shift[2]],
        },
        Container::Cylinder {
            radius, z_lo, z_hi, ..
        } => Container::Cylinder {
            centre: [0.0, 0.0],
            radius,
            z_lo: z_lo + shift[2],
            z_hi: z_hi + shift[2],
        },
    };
    let volume = match shifted {
        Container::Box { lo, hi } => (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]),
        Container::Cylinder {
            radius, z_lo, z_hi, ..
        } => std::f64::consts::PI * radius * radius * (z_hi - z_lo),
    };
    let summary = ImportSummary {
        source: path.display().to_string(),
        format: read.format.to_string(),
        unit_m: imp.unit,
        spheres_read,
        floaters_removed: removed,
        particles: pack.len(),
        container: format!("{shifted:?}"),
        shift_m: shift,
        porosity: 1.0 - pack.solid_volume() / volume,
        r_min_m: pack.r_min(),
        r_max_m: pack.r_max(),
    };
    let walls_m = imp.walls.as_ref().map(|_| {
        let (lo, hi) = match container {
            Container::Box { lo, hi } => (lo, hi),
            Container::Cylinder {
                centre,
                radius,
                z_lo,
                z_hi,
            } => (
                [centre[0] - radius, centre[1] - radius, z_lo],
                [centre[0] + radius, centre[1] + radius, z_hi],
            ),
        };
        (
            [0, 1, 2].map(|k| lo[k] + shift[k]),
            [0, 1, 2].map(|k| hi[k] + shift[k]),
        )
    });
    Ok(Imported {
        pack,
        summary,
        walls_m,
    })
}

fn retain_by<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        keep[i - 1]
    });
}

/// Write the imported specimen like a generated one: `pack.txt`, `pack.csv`, `pack.vtp` and
/// `specimen.json` in `dir`.
pub fn write_imported(dir: &Path, imp: &Imported) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    sandpack_io::write_pack_xyzr(dir.join("pack.txt"), &imp.pack)?;
    sandpack_io::write_pack_csv(dir.join("pack.csv"), &imp.pack)?;
    sandpack_io::vtk::write_spheres_vtp(dir.join("pack.vtp"), &imp.pack, &[])?;
    sandpack_io::table::write_json(dir.join("specimen.json"), &imp.summary)?;
    let s = &imp.summary;
    println!(
        "specimen: imported {} ({}): {} spheres read, {} floaters removed, {} particles, porosity {:.4}, shifted by {:?} m",
        s.source, s.format, s.spheres_read, s.floaters_removed, s.particles, s.porosity, s.shift_m
    );
    Ok(())
}
