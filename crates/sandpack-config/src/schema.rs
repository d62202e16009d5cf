//! The experiment file as written: one serde struct per TOML table (unknown keys refused),
//! [`Value`] for a number or a quantity with a unit, and the TOML reader's errors in the
//! file's words. Nothing here checks a range or converts a unit; that is [`crate::resolve`].

use crate::ExperimentError;
use sandpack_lab::experiment::{
    BondInstall, ConductanceChoice, K0Key, SolverKey, SpheresKey, TessellationKey,
};
use sandpack_lab::membrane::{CorrectionUse, MembraneScheme};
use sandpack_lab::procedure::{Lateral, ProcedureKind};
use serde::{Deserialize, Serialize};

/// A value as written: a number or a string with a unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Value {
    Number(f64),
    Text(String),
}

/// Written by hand so that a wrong type is reported in the user's words ("a number or a
/// quoted value with a unit") rather than serde's ("untagged enum Value").
impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Value;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or a quoted value with a unit, e.g. \"2.5 mm\" or \"40 %\"")
            }
            fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
                Ok(Value::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
                Ok(Value::Number(v as f64))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
                Ok(Value::Number(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<Value, E> {
                Ok(Value::Text(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Number(x) => write!(f, "{x}"),
            Value::Text(s) => write!(f, "\"{s}\""),
        }
    }
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    #[serde(default)]
    pub name: Option<String>,
    pub procedure: ProcedureKind,
    /// Lateral boundary; default: membrane for triaxial tests, rigid wall for the oedometer.
    #[serde(default)]
    pub lateral: Option<Lateral>,
    pub specimen: SpecimenSection,
    pub material: MaterialSection,
    #[serde(default)]
    pub bonds: Option<BondsSection>,
    #[serde(default)]
    pub rolling: Option<RollingSection>,
    #[serde(default)]
    pub membrane: Option<MembraneSection>,
    pub consolidation: ConsolidationSection,
    pub shear: ShearSection,
    #[serde(default)]
    pub output: Option<OutputSection>,
    #[serde(default)]
    pub permeability: Option<PermeabilitySection>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    Cylinder,
    Cuboid,
}

/// `geometry = { shape = "cylinder", diameter = "…", height = "…" }` or `shape = "cuboid"`
/// with `width_x`, `width_y`, `height`. A plain table (not a tagged enum), so a missing or
/// wrong key is reported by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometrySection {
    pub shape: Shape,
    #[serde(default)]
    pub diameter: Option<Value>,
    #[serde(default)]
    pub width_x: Option<Value>,
    #[serde(default)]
    pub width_y: Option<Value>,
    #[serde(default)]
    pub height: Option<Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BinSection {
    pub diameter: Value,
    pub mass_fraction: Value,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NamedDistribution {
    /// Medium Ottawa sand, thesis Table 2.1 (fines below 210 µm rejected).
    MediumOttawa,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenSection {
    pub geometry: GeometrySection,
    /// Required unless `pack` is given.
    #[serde(default)]
    pub porosity: Option<Value>,
    #[serde(default)]
    pub seed: u64,
    /// A named distribution, or `bins`; exactly one.
    #[serde(default)]
    pub distribution: Option<NamedDistribution>,
    #[serde(default)]
    pub bins: Option<Vec<BinSection>>,
    /// Multiply every grain diameter (coarse-graining), default 1.
    #[serde(default)]
    pub size_scale: Option<Value>,
    /// Counts per bin: `floor` (the thesis's, default) or `nearest`.
    #[serde(default)]
    pub rounding: Option<sandpack_lab::gsd::Rounding>,
    /// Floater removal after packing (Cprops.dat); absent = keep every grain.
    #[serde(default)]
    pub floaters: Option<FloaterSection>,
    // Imported packs (sandpack_io::formats): start from this pack file instead of generating
    // one; `geometry` is its container (centred on the pack's bounds unless `walls` places
    // it), and `distribution`/`bins`/`porosity` are not used.
    /// Pack file, relative to the experiment file.
    #[serde(default)]
    pub pack: Option<String>,
    /// xyzr, csv, yade, lammps-data, lammps-dump; default from the name or the content.
    #[serde(default)]
    pub pack_format: Option<String>,
    /// The length one unit of the pack file stands for, e.g. "1 mm"; default "1 m".
    #[serde(default)]
    pub pack_unit: Option<Value>,
    /// Walls file (`box xlo ylo zlo xhi yhi zhi`, `cylinder cx cy r zlo zhi`, or a LAMMPS
    /// file's box), relative to the experiment file.
    #[serde(default)]
    pub walls: Option<String>,
}

/// `floaters = { min_contacts = 4, gap = "20 %", count_walls = true }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloaterSection {
    /// Grains with fewer contacts are removed; default 4 (the thesis).
    #[serde(default)]
    pub min_contacts: Option<u32>,
    /// Largest surface gap counted as a contact, fraction of the smaller radius; default 20 %.
    #[serde(default)]
    pub gap: Option<Value>,
    /// Count wall contacts; default true (the thesis).
    #[serde(default)]
    pub count_walls: Option<bool>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactChoice {
    Linear,
    /// PFC 3.x/4.0 simplified Hertz–Mindlin (docs/physics.md §2.1), the thesis's model.
    HertzMindlin,
    /// Full Hertz–Mindlin as in LAMMPS/YADE (§2.2).
    FullHertzMindlin,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    pub contact: ContactChoice,
    #[serde(default)]
    pub shear_modulus: Option<Value>,
    #[serde(default)]
    pub poisson: Option<Value>,
    #[serde(default)]
    pub kn: Option<Value>,
    #[serde(default)]
    pub ks: Option<Value>,
    pub density: Value,
    pub friction: Value,
    pub wall_friction: Value,
    /// Linear walls only; default: the particles' kn.
    #[serde(default)]
    pub wall_stiffness: Option<Value>,
    #[serde(default)]
    pub local_damping: Option<Value>,
    #[serde(default)]
    pub density_scaling: Option<Value>,
    #[serde(default)]
    /// Fraction of the critical time step; default 0.4 (linear) or 0.3 (Hertz).
    pub time_step_safety: Option<Value>,
    /// Simplified Hertz–Mindlin ball–wall overlap factor, 1 or 2 (docs/physics.md §2.1, §15.1).
    #[serde(default)]
    pub wall_overlap_factor: Option<Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondsSection {
    pub pb_kn: Value,
    pub pb_ks: Value,
    #[serde(default)]
    pub radius_multiplier: Option<Value>,
    pub tensile_strength: Value,
    pub shear_strength: Value,
    #[serde(default)]
    pub install: BondInstall,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollingLaw {
    /// Elastic–plastic spring–dashpot, Ai et al. 2011 type C (docs/physics.md §6.2).
    ElasticPlastic,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollingSection {
    /// Thesis Curb_Rolling_Factor (docs/physics.md §6.1): spins fixed, freed every `crf` steps.
    #[serde(default)]
    pub crf: Option<u32>,
    #[serde(default)]
    pub law: Option<RollingLaw>,
    #[serde(default)]
    pub mu_r: Option<Value>,
    #[serde(default)]
    pub stiffness_factor: Option<Value>,
    #[serde(default)]
    pub damping_ratio: Option<Value>,
    #[serde(default)]
    pub twisting: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MembraneSection {
    #[serde(default)]
    pub scheme: Option<MembraneScheme>,
    /// `"thesis"`, `"none"` or `{ polynomial_kpa = [c0, c1, …] }`; read in
    /// [`ExperimentFile::resolve`] so that each form gets its own message.
    #[serde(default)]
    pub correction: Option<toml::Value>,
    #[serde(default, rename = "use")]
    pub correction_use: Option<CorrectionUse>,
    #[serde(default)]
    pub refresh_interval: Option<u32>,
    #[serde(default)]
    pub thickness_factor: Option<Value>,
    /// Find the outer surface per horizontal slab of this many maximum radii (default: one
    /// surface for the whole height, as the thesis).
    #[serde(default)]
    pub slab_factor: Option<Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsolidationSection {
    /// Isotropic target; `sigma_xx`/`sigma_yy`/`sigma_zz` override single components.
    #[serde(default)]
    pub confining: Option<Value>,
    #[serde(default)]
    pub sigma_xx: Option<Value>,
    #[serde(default)]
    pub sigma_yy: Option<Value>,
    #[serde(default)]
    pub sigma_zz: Option<Value>,
    #[serde(default)]
    pub increment: Option<Value>,
    #[serde(default)]
    pub increment_steps: Option<u64>,
    #[serde(default)]
    pub tolerance: Option<Value>,
    #[serde(default)]
    pub unbalanced_force: Option<Value>,
    #[serde(default)]
    pub max_strain_after_ramp: Option<Value>,
    #[serde(default)]
    pub check_interval: Option<u64>,
    #[serde(default)]
    pub max_steps: Option<u64>,
    #[serde(default)]
    pub servo_alpha: Option<Value>,
    #[serde(default)]
    pub servo_max_speed: Option<Value>,
    // --- the consolidation ramp and calm (procedure::Ramp) ---
    /// "fixed" (default: an increment every `increment_steps`) or "adaptive" (the thesis's
    /// Djacket.dat: the next increment once the platens carry `stress_fraction` of the target).
    #[serde(default)]
    pub ramp: Option<RampChoice>,
    /// Adaptive ramp: steps between its tests (default 100).
    #[serde(default)]
    pub block_steps: Option<u64>,
    /// Adaptive ramp: fraction of the current platen target that lets the next increment in
    /// (default 0.9).
    #[serde(default)]
    pub stress_fraction: Option<Value>,
    /// Adaptive ramp: steps cycled after the last increment before the convergence checks
    /// (default 1000).
    #[serde(default)]
    pub settle_steps: Option<u64>,
    /// Zero every velocity and spin every this many steps while consolidating; 0 = never
    /// (default: 10 with the adaptive ramp, 0 with the fixed one).
    #[serde(default)]
    pub calm_every: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RampChoice {
    Fixed,
    Adaptive,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearSection {
    /// Platen speed (each platen, e.g. "0.1 m/s") or axial strain rate (e.g. "0.5 /s").
    pub rate: Value,
    pub axial_strain: Value,
    /// Stop the servo-free shear after this many steps at most (safety).
    #[serde(default)]
    pub max_steps: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    #[serde(default)]
    pub history_interval: Option<u64>,
    #[serde(default)]
    pub snapshot_strains: Option<Vec<Value>>,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PermeabilitySection {
    /// On unless switched off: a missing `[permeability]` table means the defaults.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Control-sphere radius in maximum radii (thesis 12).
    #[serde(default)]
    pub control_radius: Option<Value>,
    #[serde(default)]
    pub conductance: Option<ConductanceChoice>,
    /// Fluid viscosity for the Poiseuille conductance.
    #[serde(default)]
    pub viscosity: Option<Value>,
    #[serde(default)]
    pub k0: Option<K0Key>,
    #[serde(default)]
    pub spheres: Option<SpheresKey>,
    #[serde(default)]
    pub bootstrap: Option<u64>,
    /// Relative residual of the uncertainty's offset-sphere solves.
    #[serde(default)]
    pub offset_tolerance: Option<Value>,
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub solver: Option<SolverKey>,
    #[serde(default)]
    pub tessellation: Option<TessellationKey>,
}

impl ExperimentFile {
    /// Read a TOML text. Syntax errors, unknown keys and missing fields are reported with the
    /// line, the column, a cut of the line and the key as the TOML reader names it, in the
    /// file's words (no type names of this program).
    pub fn from_toml(text: &str) -> Result<Self, ExperimentError> {
        toml::from_str(text).map_err(|e| ExperimentError::Syntax(syntax_message(text, &e)))
    }
}

/// At most `n` characters of `s`, with an ellipsis when cut.
pub(crate) fn cut(s: &str, n: usize) -> String {
    match s.char_indices().nth(n) {
        Some((k, _)) => format!("{}…", &s[..k]),
        None => s.to_string(),
    }
}

/// The TOML reader's error in the file's words: line and column, the line cut to a window
/// around the error (a one-line file of megabytes is not echoed), and serde's type names
/// ("struct SpecimenSection", "u64") replaced by what the user writes.
fn syntax_message(text: &str, e: &toml::de::Error) -> String {
    let msg = plain_words(e.message());
    let Some(span) = e.span() else {
        return msg;
    };
    let start = span.start.min(text.len());
    let start = (0..=start)
        .rev()
        .find(|&k| text.is_char_boundary(k))
        .unwrap_or(0);
    let line_start = text[..start].rfind('\n').map_or(0, |k| k + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |k| start + k);
    let line_no = text[..line_start].matches('\n').count() + 1;
    let line = &text[line_start..line_end];
    let col = text[line_start..start].chars().count();
    // A window of at most 100 characters around the column.
    let first = col.saturating_sub(60);
    let shown: String = line.chars().skip(first).take(100).collect();
    let more_before = if first > 0 { "…" } else { "" };
    let more_after = if line.chars().count() > first + 100 {
        "…"
    } else {
        ""
    };
    let caret = " ".repeat(col - first + more_before.chars().count());
    format!(
        "line {line_no}, column {}: {msg}\n  | {more_before}{shown}{more_after}\n  | {caret}^",
        col + 1
    )
}

/// serde's vocabulary → the experiment file's.
fn plain_words(msg: &str) -> String {
    let mut s = msg.trim().to_string();
    for (from, to) in [
        ("expected u64", "expected a non-negative integer"),
        ("expected u32", "expected a non-negative integer"),
        ("expected usize", "expected a non-negative integer"),
        ("expected i64", "expected an integer"),
        ("expected f64", "expected a number"),
        ("expected a sequence", "expected a list [ … ]"),
        ("expected a map", "expected a table { … }"),
    ] {
        s = s.replace(from, to);
    }
    // "struct SpecimenSection", "enum ProcedureKind", "internally tagged enum X": the
    // program's type names mean nothing to the user.
    for pat in [
        "internally tagged enum ",
        "untagged enum ",
        "struct variant ",
        "tuple variant ",
        "struct ",
        "enum ",
    ] {
        while let Some(k) = s.find(pat) {
            let rest = &s[k + pat.len()..];
            let n = rest
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(rest.len());
            let word = if pat.starts_with("enum") || pat.contains("variant") {
                "one of the allowed names"
            } else {
                "a table"
            };
            s.replace_range(k..k + pat.len() + n, word);
        }
    }
    s
}
