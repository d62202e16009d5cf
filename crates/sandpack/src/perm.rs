//! `sandpack perm`: the permeability ellipsoid and tensor of any sphere pack (thesis chapter
//! 2.5; docs/physics.md §10), and the writer of permeability results shared with `sandpack run`.

use anyhow::{Context, Result};
use sandpack_io::plot::{self, Axes, Series, SphereMap};
use sandpack_io::vtk::{self, Field};
use sandpack_pack::Pack;
use sandpack_pnm::{
    Analysis, K0Choice, PermOptions, PermeabilityReport, PrincipalStats, SphereSet, ThroatRule,
    Uncertainty, UncertaintyOptions,
};
use std::path::{Path, PathBuf};

/// Smallest control-sphere radius accepted, in largest radii of the pack.
const MIN_RADIUS_IN_RMAX: f64 = 3.0;

/// One darcy in m².
pub const DARCY: f64 = 9.869_233e-13;

#[derive(clap::Args)]
pub struct PermArgs {
    /// Pack file: `x y z r` (SI, whitespace or CSV, `#` comments, optional header, .gz).
    pub pack: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "perm")]
    pub out: PathBuf,
    /// Control-sphere centre "x,y,z" with a length unit, e.g. "0,0,0 mm" (default: the
    /// pack's centroid).
    #[arg(long)]
    pub centre: Option<String>,
    /// Control-sphere radius with a unit, e.g. "3 mm" (default: 12 r_max).
    #[arg(long)]
    pub radius: Option<String>,
    /// Throat rule: `in-face` (default) or `tangent-circle` (literal thesis reading).
    #[arg(long, default_value = "in-face")]
    pub throat: String,
    /// Tessellation of the pores: `delaunay` (thesis, default) or `power` (the regular
    /// triangulation of the centres weighted by r², docs/physics.md §10.1).
    #[arg(long, default_value = "delaunay")]
    pub tessellation: String,
    /// Reference pack (the undeformed specimen): analysed on the same control spheres and
    /// regions, it gives K0 for √(K/K0) and for the tensor's K/K0.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// K0 with a reference: `per-direction` (K(n)/K0(n) region by region, default) or
    /// `sphere-fit` (the thesis's one scalar, the reference's sphere fit).
    #[arg(long, default_value = "per-direction")]
    pub k0: String,
    /// Control spheres of the uncertainty: `centre+6` (default), `centre+8`, `centre`, or
    /// `none` (no uncertainty).
    #[arg(long, default_value = "centre+6")]
    pub spheres: String,
    /// Bootstrap resamples of the region pairs per control sphere.
    #[arg(long, default_value_t = 200)]
    pub bootstrap: usize,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Relative residual to which the offset control spheres of the uncertainty are solved
    /// (shared-pcg; the main sphere keeps 1e-10), 0 < t ≤ 0.01.
    #[arg(long, default_value_t = sandpack_pnm::DEFAULT_OFFSET_TOLERANCE)]
    pub offset_tolerance: f64,
    /// Linear solver: `shared-pcg` (default; one factorisation for all directions) or
    /// `cholesky` (one factorisation per direction).
    #[arg(long, default_value = "shared-pcg")]
    pub solver: String,
    /// Throat conductance: `r4-over-d` (thesis, default), `poiseuille` or
    /// `area-hydraulic-radius`.
    #[arg(long, default_value = "r4-over-d")]
    pub conductance: String,
    /// Inlet region (0–57) whose flow field goes into the network VTK file.
    #[arg(long, default_value_t = 0)]
    pub vtk_region: usize,
    /// Replace an earlier `sandpack perm` result in --out (only a folder sandpack created
    /// for one, and only its files).
    #[arg(long)]
    pub force: bool,
    /// Method: `pore-network` (Delaunay network, 58 directions) or `stokes` (direct
    /// lattice-Boltzmann solution in a voxel cube, `stokes.json`).
    #[arg(long, default_value = "pore-network")]
    pub method: String,
    #[command(flatten)]
    pub stokes: crate::stokes::StokesArgs,
}

pub fn parse_k0(s: &str) -> Result<K0Choice> {
    match s {
        "per-direction" => Ok(K0Choice::PerDirection),
        "sphere-fit" => Ok(K0Choice::SphereFit),
        other => anyhow::bail!("--k0 '{other}' is not known; allowed: per-direction, sphere-fit"),
    }
}

/// `None` = no uncertainty analysis.
pub fn parse_spheres(s: &str) -> Result<Option<SphereSet>> {
    match s {
        "centre" | "center" => Ok(Some(SphereSet::Centre)),
        "centre+6" | "center+6" => Ok(Some(SphereSet::Centre6)),
        "centre+8" | "center+8" => Ok(Some(SphereSet::Centre8)),
        "none" => Ok(None),
        other => anyhow::bail!(
            "--spheres '{other}' is not known; allowed: centre+6, centre+8, centre, none"
        ),
    }
}

pub fn parse_solver(s: &str) -> Result<sandpack_pnm::SolverKind> {
    match s {
        "shared-pcg" => Ok(sandpack_pnm::SolverKind::SHARED_PCG),
        "cholesky" => Ok(sandpack_pnm::SolverKind::Cholesky),
        other => anyhow::bail!("--solver '{other}' is not known; allowed: shared-pcg, cholesky"),
    }
}

pub fn parse_conductance(s: &str) -> Result<sandpack_pnm::ConductanceModel> {
    use sandpack_pnm::ConductanceModel as C;
    match s {
        "r4-over-d" => Ok(C::R4OverD),
        "poiseuille" => Ok(C::HagenPoiseuille),
        "area-hydraulic-radius" => Ok(C::AreaHydraulicRadius),
        other => anyhow::bail!(
            "--conductance '{other}' is not known; allowed: r4-over-d, poiseuille, area-hydraulic-radius"
        ),
    }
}

pub fn parse_tessellation(s: &str) -> Result<sandpack_pnm::Tessellation> {
    match s {
        "delaunay" => Ok(sandpack_pnm::Tessellation::Delaunay),
        "power" | "regular" => Ok(sandpack_pnm::Tessellation::Power),
        other => {
            anyhow::bail!("--tessellation '{other}' is not known; allowed: delaunay, power")
        }
    }
}

pub fn parse_throat_rule(s: &str) -> Result<ThroatRule> {
    match s {
        "in-face" => Ok(ThroatRule::InFace),
        "tangent-circle" => Ok(ThroatRule::TangentCircle),
        other => {
            anyhow::bail!("throat rule '{other}' is not known; allowed: in-face, tangent-circle")
        }
    }
}

pub(crate) fn parse_centre(s: &str) -> Result<[f64; 3]> {
    // "x,y,z unit": the unit applies to all three numbers.
    let (nums, unit) = match s.trim().rsplit_once(char::is_whitespace) {
        Some((n, u)) if u.chars().any(char::is_alphabetic) => (n, u),
        _ => {
            anyhow::bail!("--centre '{s}': give three numbers and a length unit, e.g. '0,0,1.5 mm'")
        }
    };
    let parts: Vec<&str> = nums.split(',').map(str::trim).collect();
    anyhow::ensure!(
        parts.len() == 3,
        "--centre '{s}': expected three comma-separated numbers, found {}",
        parts.len()
    );
    let mut c = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        c[k] = sandpack_io::parse_quantity(&format!("{p} {unit}"), sandpack_io::Dimension::Length)
            .with_context(|| format!("--centre '{s}'"))?;
    }
    Ok(c)
}

pub fn run(args: &PermArgs) -> Result<()> {
    anyhow::ensure!(
        args.vtk_region < sandpack_pnm::N_REGIONS,
        "--vtk-region {}: the regions are numbered 0 to {}",
        args.vtk_region,
        sandpack_pnm::N_REGIONS - 1
    );
    anyhow::ensure!(
        args.offset_tolerance > 0.0 && args.offset_tolerance <= 1e-2,
        "--offset-tolerance {}: the offset spheres' relative residual must be > 0 and at most 0.01",
        args.offset_tolerance
    );
    let plan = sandpack_io::folder::check_output(
        &args.out,
        sandpack_io::folder::OutputKind::Perm,
        args.force,
    )?;
    if crate::stokes::dispatch(args, &plan)? {
        return Ok(());
    }
    let pack = sandpack_io::read_pack(&args.pack)?;
    let mut opts = PermOptions {
        throat_rule: parse_throat_rule(&args.throat)?,
        conductance: parse_conductance(&args.conductance)?,
        tessellation: parse_tessellation(&args.tessellation)?,
        ..PermOptions::default()
    };
    opts.solve.solver = parse_solver(&args.solver)?;
    let k0 = parse_k0(&args.k0)?;
    let unc = parse_spheres(&args.spheres)?.map(|spheres| UncertaintyOptions {
        spheres,
        bootstrap: args.bootstrap,
        seed: args.seed,
        offset_tolerance: args.offset_tolerance,
    });
    if let Some(c) = &args.centre {
        opts.centre = Some(parse_centre(c)?);
    }
    if let Some(r) = &args.radius {
        opts.radius = Some(
            sandpack_io::parse_quantity(r, sandpack_io::Dimension::Length)
                .with_context(|| format!("--radius '{r}'"))?,
        );
    }
    if let Some(r) = opts.radius {
        // The control sphere's shell is one largest radius thick and must hold pores in
        // each of the 58 regions: a sphere of a few grains cannot.
        let least = MIN_RADIUS_IN_RMAX * pack.r_max();
        anyhow::ensure!(
            r.is_finite() && r >= least,
            "--radius {}: the control sphere must be at least {MIN_RADIUS_IN_RMAX} of the \
             pack's largest radii ({least:.4e} m) to hold pores in all 58 regions; the default \
             is 12 r_max ({:.4e} m)",
            args.radius.as_deref().unwrap_or_default(),
            12.0 * pack.r_max()
        );
    }
    // The reference first: its control spheres are the ones both states share.
    let reference = match &args.reference {
        None => None,
        Some(p) => {
            let rp = sandpack_io::read_pack(p)?;
            // Offset spheres chosen inside both packs, so neither is solved twice.
            let ra = sandpack_pnm::analyze_reference(&rp, &[&pack], &opts, unc.as_ref())
                .with_context(|| format!("permeability of the reference pack {}", p.display()))?;
            Some(ra.state)
        }
    };
    let analysis = sandpack_pnm::analyze_set(
        &pack,
        &opts,
        unc.as_ref(),
        reference.as_ref().map(|r| (r, k0)),
    )
    .with_context(|| format!("permeability of {}", args.pack.display()))?;
    sandpack_io::folder::prepare_output(&plan)?;
    write_outputs(&args.out, &pack, &analysis, &opts, args.vtk_region)?;
    print_report(&analysis.report, analysis.uncertainty.as_ref());
    println!("results written to {}", args.out.display());
    Ok(())
}

fn interval(s: &PrincipalStats, k: usize) -> String {
    format!(
        "[{:.4}, {:.4}], axis cone {:.1}°",
        s.ci95[k][0], s.ci95[k][1], s.cone95_deg[k]
    )
}

fn isotropy(s: &PrincipalStats) -> String {
    format!(
        "K1/K3 = {:.3} [{:.3}, {:.3}]; isotropy test T² = {:.1} (95 % critical {:.2}): {}",
        s.anisotropy_mean,
        s.anisotropy_ci95[0],
        s.anisotropy_ci95[1],
        s.isotropy_t2,
        s.isotropy_critical_95,
        if s.anisotropic {
            "anisotropic"
        } else {
            "NOT distinguishable from isotropic"
        }
    )
}

/// Print the principal permeabilities and directions: the tensor first (the headline), then
/// the thesis's ellipsoid, each with its 95 % intervals when the uncertainty ran.
pub fn print_report(r: &PermeabilityReport, u: Option<&Uncertainty>) {
    println!(
        "pack: {} spheres; control sphere radius {:.4} mm at ({:.4}, {:.4}, {:.4}) mm; {} pores, {} open throats, {} isolated",
        r.spheres,
        r.control_volume.radius * 1e3,
        r.control_volume.centre[0] * 1e3,
        r.control_volume.centre[1] * 1e3,
        r.control_volume.centre[2] * 1e3,
        r.pores_in_cv,
        r.open_throats,
        r.isolated_pores
    );
    if r.network.tessellation != sandpack_pnm::Tessellation::Delaunay {
        println!(
            "tessellation: {} ({} redundant spheres, in no tetrahedron)",
            r.network.tessellation.name(),
            r.network.redundant_spheres
        );
    }
    println!(
        "permeability tensor (headline; mean flux and gradient), asymmetry {:.2} %:",
        100.0 * r.tensor.asymmetry
    );
    for k in 0..3 {
        let a = r.tensor.principal_axes[k];
        let ratio = r
            .tensor_k_over_k0
            .map(|v| format!("  K/K0 = {:.4}", v[k]))
            .unwrap_or_default();
        println!(
            "  k{} = {:.4e} m²{ratio}  axis ({:+.3}, {:+.3}, {:+.3})",
            k + 1,
            r.tensor.principal_m2[k],
            a[0],
            a[1],
            a[2]
        );
        if let Some(u) = u {
            let t = &u.tensor_m2;
            println!(
                "      95 %: [{:.4e}, {:.4e}] m², axis cone {:.1}°",
                t.ci95[k][0], t.ci95[k][1], t.cone95_deg[k]
            );
            if let Some(tr) = &u.tensor_ratio {
                println!("      K/K0 95 %: {}", interval(tr, k));
            }
        }
    }
    if let Some(u) = u {
        println!("  {}", isotropy(&u.tensor_m2));
    }
    println!(
        "sphere fit (thesis): K_iso = {:.4e} m² ({:.3} D), rms error {:.2} %",
        r.sphere.k_iso,
        r.sphere.k_iso / DARCY,
        100.0 * r.sphere.rel_rms_error
    );
    println!(
        "ellipsoid of √(K/K0) (thesis view), K0 = {}:",
        match r.reference_k0_m2 {
            Some(k) => format!("{k:.4e} m² ({})", k0_label(&r.reference_kind)),
            None => k0_label(&r.reference_kind).to_string(),
        }
    );
    for k in 0..3 {
        let a = r.ellipsoid.axes[k];
        // A per-direction K0 has no single value, so the ratio has no m² counterpart.
        let k_m2 = match r.ellipsoid.k_m2 {
            Some(v) => format!("K{} = {:.4e} m²  ", k + 1, v[k]),
            None => String::new(),
        };
        println!(
            "  {k_m2}K{}/K0 = {:.4}  axis ({:+.3}, {:+.3}, {:+.3})",
            k + 1,
            r.ellipsoid.k_ratio[k],
            a[0],
            a[1],
            a[2]
        );
        if let Some(u) = u {
            println!("      K/K0 95 %: {}", interval(&u.ellipsoid_ratio, k));
        }
    }
    if let Some(u) = u {
        println!("  {}", isotropy(&u.ellipsoid_ratio));
        println!(
            "uncertainty: {} control spheres ({}: the main sphere and offset spheres of radius {:.4} mm, solved to {:.0e}), {} bootstrap resamples of the 29 region pairs each (seed {}); {} tensor and {} ellipsoid fits failed and were left out",
            u.spheres.len(),
            u.sphere_set.name(),
            u.spheres
                .last()
                .map_or(f64::NAN, |s| s.control_volume.radius * 1e3),
            u.offset_tolerance,
            u.bootstrap_per_sphere,
            u.seed,
            u.tensor_m2.failed_samples,
            u.ellipsoid_ratio.failed_samples
        );
    }
    if r.max_imbalance > 1e-6 {
        println!(
            "WARNING: worst inflow/outflow mismatch {:.1e} exceeds 1e-6: the solves are not converged; the values above are not trustworthy",
            r.max_imbalance
        );
    }
    println!(
        "mass balance: worst inflow/outflow mismatch {:.1e}; time {:.2} s (tessellation {:.2}, network {:.2}, solves {:.2}, fits {:.3})",
        r.max_imbalance,
        r.timings.total_s,
        r.timings.tessellation_s,
        r.timings.network_s,
        r.timings.solves_s,
        r.timings.fits_s
    );
}

/// What a `reference_kind` means, for the printed summaries.
pub fn k0_label(kind: &str) -> &'static str {
    match kind {
        "self" => "this pack's own sphere fit (no reference)",
        "isotropic" => "a given isotropic value",
        "directional" | "per-direction" => "per direction, the reference state region by region",
        "sphere-fit" => "the reference state's sphere fit (thesis)",
        _ => "unknown",
    }
}

/// `permeability.json`, `directions.csv`, the figures and the network VTK file.
pub fn write_outputs(
    dir: &Path,
    pack: &Pack,
    analysis: &Analysis,
    opts: &PermOptions,
    vtk_region: usize,
) -> Result<()> {
    let report = &analysis.report;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    #[derive(serde::Serialize)]
    struct Out<'a> {
        options: &'a PermOptions,
        /// Which estimate leads: always "tensor" (docs/permeability-uncertainty.md).
        headline: &'static str,
        /// Plain-words K0 of the ellipsoid and of `tensor_k_over_k0`.
        k0_used: &'static str,
        #[serde(flatten)]
        report: &'a PermeabilityReport,
        uncertainty: Option<&'a Uncertainty>,
        warnings: Vec<String>,
    }
    sandpack_io::table::write_json(
        dir.join("permeability.json"),
        &Out {
            options: opts,
            headline: "tensor",
            k0_used: k0_label(&report.reference_kind),
            report,
            uncertainty: analysis.uncertainty.as_ref(),
            warnings: warnings(report),
        },
    )?;
    if let Some(u) = &analysis.uncertainty {
        axis_views(dir, u)?;
    }
    let rows: Vec<[f64; 12]> = report
        .directions
        .iter()
        .map(|d| {
            [
                d.region.index as f64,
                d.region.direction[0],
                d.region.direction[1],
                d.region.direction[2],
                d.k_m2,
                d.k_m2 / report.sphere.k_iso,
                d.inflow_m3_per_s,
                d.outflow_m3_per_s,
                d.imbalance,
                d.mean_flux_m_per_s[0],
                d.mean_flux_m_per_s[1],
                d.mean_flux_m_per_s[2],
            ]
        })
        .collect();
    sandpack_io::table::write_csv(
        dir.join("directions.csv"),
        &[
            "region",
            "nx",
            "ny",
            "nz",
            "k_m2",
            "k_over_kiso",
            "inflow_m3_s",
            "outflow_m3_s",
            "imbalance",
            "qx_m_s",
            "qy_m_s",
            "qz_m_s",
        ],
        &rows,
    )?;
    plot::sphere_map(
        dir.join("directional_permeability"),
        &SphereMap {
            title: "Directional permeability (lower hemisphere, equal area)".into(),
            directions: report
                .directions
                .iter()
                .map(|d| d.region.direction)
                .collect(),
            values: report.directions.iter().map(|d| d.k_m2 / DARCY).collect(),
            colour_label: "K [D]".into(),
            colour_range: None,
        },
    )?;
    principal_views(dir, report)?;
    let region = vtk_region.min(sandpack_pnm::N_REGIONS - 1);
    // The network drawn is the one analysed: a state compared with a reference was solved
    // on the reference's control sphere, and a specimen too narrow for the default sphere
    // on a smaller one, neither of which `opts` alone describes.
    let main = &analysis.state.main;
    let drawn = PermOptions {
        centre: Some(main.centre),
        radius: Some(main.radius),
        shell: Some(main.shell),
        ..*opts
    };
    let geo = sandpack_pnm::network_geometry(pack, &drawn, region)?;
    let throats: Vec<[usize; 2]> = geo
        .throats
        .iter()
        .map(|&(a, b)| [a as usize, b as usize])
        .collect();
    vtk::write_network_vtp(
        dir.join("network.vtp"),
        &geo.pore_pos_m,
        &throats,
        &[
            Field::scalar("pore_volume_m3", &geo.pore_volume_m3),
            Field::scalar("pressure_pa", &geo.flow.pressure_pa),
        ],
        &[
            Field::scalar("throat_radius_m", &geo.throat_radius_m),
            Field::scalar("flow_m3_s", &geo.flow.flow_m3_per_s),
        ],
    )?;
    Ok(())
}

/// Labelled warnings that belong beside the numbers (also in `permeability.json`).
pub fn warnings(r: &PermeabilityReport) -> Vec<String> {
    let mut w = Vec::new();
    if r.max_imbalance > 1e-6 {
        w.push(format!(
            "inflow and outflow differ by up to {:.1e} of the flow: the solves did not converge",
            r.max_imbalance
        ));
    }
    let excluded = r
        .directions
        .iter()
        .map(|d| d.excluded_pores)
        .max()
        .unwrap_or(0);
    if excluded * 10 > r.pores_in_cv {
        w.push(format!(
            "up to {excluded} of {} pores are cut off from the inlet or the outlet and were left out",
            r.pores_in_cv
        ));
    }
    w
}

/// The principal axes of the tensor and of the ellipsoid with their bootstrap replicates.
fn axis_views(dir: &Path, u: &Uncertainty) -> Result<()> {
    let names = |p: &str| (1..=3).map(|k| format!("{p}{k} axis")).collect::<Vec<_>>();
    let note = format!(
        "{} control spheres ({}) × {} bootstrap resamples of the 29 region pairs; large dots: mean axes",
        u.spheres.len(),
        u.sphere_set.name(),
        u.bootstrap_per_sphere
    );
    let cloud = |s: &[[[f64; 3]; 3]], k: usize| s.iter().map(|a| a[k]).collect::<Vec<_>>();
    plot::axis_net(
        dir.join("tensor_axes"),
        &plot::AxisNet {
            title: "Permeability tensor: principal axes and their scatter".into(),
            class_names: names("k"),
            samples: (0..3).map(|k| cloud(&u.tensor_axis_samples, k)).collect(),
            means: u.tensor_m2.axes.to_vec(),
            note: note.clone(),
        },
    )?;
    plot::axis_net(
        dir.join("ellipsoid_axes"),
        &plot::AxisNet {
            title: format!(
                "√(K/K0) ellipsoid (K0 {}): principal axes and their scatter",
                u.k0
            ),
            class_names: names("K"),
            samples: (0..3)
                .map(|k| cloud(&u.ellipsoid_axis_samples, k))
                .collect(),
            means: u.ellipsoid_ratio.axes.to_vec(),
            note,
        },
    )?;
    Ok(())
}

/// The thesis's Figure 3.27: the ellipsoid of √(K/K0) and its principal axes seen from X, Y
/// and Z. Each view shows the ellipsoid's section by the viewing plane (r(θ) = 1/√(uᵀMu))
/// and the three principal axes projected onto it.
fn principal_views(dir: &Path, r: &PermeabilityReport) -> Result<()> {
    let m = r.ellipsoid.quadric;
    let views = [
        ("x", 1, 2, "y", "z"),
        ("y", 0, 2, "x", "z"),
        ("z", 0, 1, "x", "y"),
    ];
    for (name, i, j, li, lj) in views {
        let mut section = Vec::with_capacity(181);
        for k in 0..=180 {
            let t = k as f64 * std::f64::consts::TAU / 180.0;
            let mut u = [0.0; 3];
            u[i] = t.cos();
            u[j] = t.sin();
            let q: f64 = (0..3)
                .map(|a| (0..3).map(|b| u[a] * m[a][b] * u[b]).sum::<f64>())
                .sum();
            let rho = if q > 0.0 { 1.0 / q.sqrt() } else { f64::NAN };
            section.push((rho * u[i], rho * u[j]));
        }
        let mut series = vec![Series::new("ellipsoid section", section)];
        for k in 0..3 {
            let a = r.ellipsoid.axes[k];
            let s = r.ellipsoid.semi_axes[k];
            series.push(Series::new(
                format!("axis {} (K/K0 = {:.3})", k + 1, r.ellipsoid.k_ratio[k]),
                vec![(-s * a[i], -s * a[j]), (s * a[i], s * a[j])],
            ));
        }
        let lim = r.ellipsoid.semi_axes[0] * 1.15;
        // The plot area is about 1.45 times wider than tall: widen x so the section keeps its shape.
        let mut axes = Axes::new(
            format!(
                "Principal permeability directions seen from {}",
                name.to_uppercase()
            ),
            format!("{li} component of √(K/K0)"),
            format!("{lj} component of √(K/K0)"),
        );
        axes.x_range = Some((-1.45 * lim, 1.45 * lim));
        axes.y_range = Some((-lim, lim));
        plot::line_chart(
            dir.join(format!("principal_from_{name}")),
            &axes,
            &series,
            false,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_parses_with_one_unit() {
        let c = parse_centre("1, 2, -3 mm").unwrap();
        assert_eq!(c, [1e-3, 2e-3, -3e-3]);
        assert!(parse_centre("1,2 mm").is_err());
        assert!(parse_centre("1,2,3").is_err());
    }

    #[test]
    fn tessellation_names() {
        assert_eq!(
            parse_tessellation("power").unwrap(),
            sandpack_pnm::Tessellation::Power
        );
        let e = parse_tessellation("voronoi").unwrap_err().to_string();
        assert!(e.contains("delaunay") && e.contains("voronoi"));
    }

    #[test]
    fn throat_rule_names() {
        assert_eq!(parse_throat_rule("in-face").unwrap(), ThroatRule::InFace);
        let e = parse_throat_rule("apollo").unwrap_err().to_string();
        assert!(e.contains("in-face") && e.contains("apollo"));
    }
}
