//! The range table of an experiment file: every checked key with its dimension and allowed
//! range ([`Key`], one constant a key in file order, [`ALL`] for the documentation and the
//! tests), and [`quantity`], the one place where a written value becomes SI (through
//! `sandpack_units`, exact NIST SP 811 factors).

use crate::schema::Value;
use crate::{ExperimentError, invalid};
use sandpack_units::{Dimension as Dim, parse_quantity};

/// One checked key: its name, dimension and allowed range. The ranges of the file are the
/// constants below, so adding a key is one line here and one call where it is resolved.
#[derive(Debug, Clone, Copy)]
pub struct Key {
    pub name: &'static str,
    pub dim: Dim,
    pub lo: f64,
    pub lo_inclusive: bool,
    pub hi: f64,
    pub hi_inclusive: bool,
    /// Unit or meaning shown after the range.
    pub hint: &'static str,
}

impl Key {
    const fn new(name: &'static str, dim: Dim, lo: f64, lo_inclusive: bool, hi: f64) -> Key {
        Key {
            name,
            dim,
            lo,
            lo_inclusive,
            hi,
            hi_inclusive: true,
            hint: "",
        }
    }
    const fn open_hi(mut self) -> Key {
        self.hi_inclusive = false;
        self
    }
    const fn hint(mut self, hint: &'static str) -> Key {
        self.hint = hint;
        self
    }
    /// Parse a written value and check its range.
    pub fn get(&self, v: &Value) -> Result<f64, ExperimentError> {
        self.get_as(self.name, v)
    }
    /// As [`Key::get`], under another name (an indexed key such as `specimen.bins[2].diameter`).
    pub fn get_as(&self, name: &str, v: &Value) -> Result<f64, ExperimentError> {
        let x = quantity(name, v, self.dim)?;
        self.check_as(name, x, v)
    }
    /// As [`Key::get`], with the default for a missing value (checked too).
    pub fn get_or(&self, v: Option<&Value>, default: f64) -> Result<f64, ExperimentError> {
        match v {
            Some(v) => self.get(v),
            None => self.check_as(self.name, default, default),
        }
    }
    fn check_as(
        &self,
        name: &str,
        x: f64,
        shown: impl std::fmt::Display,
    ) -> Result<f64, ExperimentError> {
        let ok_lo = if self.lo_inclusive {
            x >= self.lo
        } else {
            x > self.lo
        };
        let ok_hi = if self.hi_inclusive {
            x <= self.hi
        } else {
            x < self.hi
        };
        if ok_lo && ok_hi && x.is_finite() {
            Ok(x)
        } else {
            Err(invalid(name, shown, "out of range", self.range()))
        }
    }
    /// The allowed range as text, e.g. `(0.2, 0.7)`.
    pub fn range(&self) -> String {
        let (o, c) = (
            if self.lo_inclusive { "[" } else { "(" },
            if self.hi_inclusive { "]" } else { ")" },
        );
        let hint = if self.hint.is_empty() {
            match self.dim {
                Dim::Dimensionless => String::new(),
                d => format!(" {}", d.si_unit()),
            }
        } else {
            format!(" {}", self.hint)
        };
        format!("{o}{}, {}{c}{hint}", self.lo, self.hi)
    }
}

pub const POROSITY: Key = Key::new("specimen.porosity", Dim::Dimensionless, 0.2, false, 0.7)
    .open_hi()
    .hint("(a ratio; \"40 %\" works too)");
pub const SIZE_SCALE: Key = Key::new("specimen.size_scale", Dim::Dimensionless, 0.0, false, 1e3);
pub const LENGTH: Key = Key::new("specimen.geometry", Dim::Length, 0.0, false, 10.0);
pub const BIN_DIAMETER: Key = Key::new("specimen.bins.diameter", Dim::Length, 0.0, false, 1.0);
pub const MASS_FRACTION: Key = Key::new(
    "specimen.bins.mass_fraction",
    Dim::Dimensionless,
    0.0,
    false,
    1.0,
);
pub const PACK_UNIT: Key = Key::new("specimen.pack_unit", Dim::Length, 0.0, false, 1e3)
    .hint("(the length of one unit of the pack file, e.g. \"1 mm\")");
pub const FLOATER_GAP: Key = Key::new("specimen.floaters.gap", Dim::Dimensionless, 0.0, true, 1.0)
    .hint("(fraction of the smaller radius, e.g. \"20 %\")");
pub const KN: Key = Key::new("material.kn", Dim::Stiffness, 0.0, false, 1e15);
pub const KS: Key = Key::new("material.ks", Dim::Stiffness, 0.0, true, 1e15);
pub const WALL_STIFFNESS: Key =
    Key::new("material.wall_stiffness", Dim::Stiffness, 0.0, false, 1e15);
pub const SHEAR_MODULUS: Key = Key::new("material.shear_modulus", Dim::Pressure, 0.0, false, 1e13);
pub const POISSON: Key =
    Key::new("material.poisson", Dim::Dimensionless, -1.0, false, 0.5).open_hi();
pub const WALL_OVERLAP_FACTOR: Key = Key::new(
    "material.wall_overlap_factor",
    Dim::Dimensionless,
    1.0,
    true,
    2.0,
)
.hint("(1 or 2)");
pub const DENSITY: Key = Key::new("material.density", Dim::Density, 0.0, false, 1e5);
pub const FRICTION: Key = Key::new("material.friction", Dim::Dimensionless, 0.0, true, 10.0);
pub const WALL_FRICTION: Key = Key::new(
    "material.wall_friction",
    Dim::Dimensionless,
    0.0,
    true,
    10.0,
);
pub const LOCAL_DAMPING: Key =
    Key::new("material.local_damping", Dim::Dimensionless, 0.0, true, 1.0).open_hi();
pub const DENSITY_SCALING: Key = Key::new(
    "material.density_scaling",
    Dim::Dimensionless,
    1.0,
    true,
    1e12,
);
pub const TIME_STEP_SAFETY: Key = Key::new(
    "material.time_step_safety",
    Dim::Dimensionless,
    0.0,
    false,
    1.0,
);
pub const PB_KN: Key = Key::new("bonds.pb_kn", Dim::AreaStiffness, 0.0, false, 1e20);
pub const PB_KS: Key = Key::new("bonds.pb_ks", Dim::AreaStiffness, 0.0, true, 1e20);
pub const RADIUS_MULTIPLIER: Key = Key::new(
    "bonds.radius_multiplier",
    Dim::Dimensionless,
    0.0,
    false,
    2.0,
);
pub const TENSILE_STRENGTH: Key =
    Key::new("bonds.tensile_strength", Dim::Pressure, 0.0, true, 1e12);
pub const SHEAR_STRENGTH: Key = Key::new("bonds.shear_strength", Dim::Pressure, 0.0, true, 1e12);
pub const MU_R: Key = Key::new("rolling.mu_r", Dim::Dimensionless, 0.0, true, 10.0);
pub const STIFFNESS_FACTOR: Key = Key::new(
    "rolling.stiffness_factor",
    Dim::Dimensionless,
    0.0,
    true,
    1e3,
);
pub const DAMPING_RATIO: Key =
    Key::new("rolling.damping_ratio", Dim::Dimensionless, 0.0, true, 10.0);
pub const THICKNESS_FACTOR: Key = Key::new(
    "membrane.thickness_factor",
    Dim::Dimensionless,
    0.5,
    true,
    10.0,
)
.hint("maximum radii");
pub const SLAB_FACTOR: Key = Key::new(
    "membrane.slab_factor",
    Dim::Dimensionless,
    1.0,
    true,
    1000.0,
)
.hint("maximum radii");
pub const TOLERANCE: Key = Key::new(
    "consolidation.tolerance",
    Dim::Dimensionless,
    0.0,
    false,
    0.5,
);
pub const UNBALANCED_FORCE: Key = Key::new(
    "consolidation.unbalanced_force",
    Dim::Dimensionless,
    0.0,
    false,
    1.0,
);
pub const MAX_STRAIN_AFTER_RAMP: Key = Key::new(
    "consolidation.max_strain_after_ramp",
    Dim::Dimensionless,
    0.0,
    false,
    1.0,
);
pub const SERVO_ALPHA: Key = Key::new(
    "consolidation.servo_alpha",
    Dim::Dimensionless,
    0.0,
    false,
    1.0,
);
pub const SERVO_MAX_SPEED: Key = Key::new(
    "consolidation.servo_max_speed",
    Dim::Velocity,
    0.0,
    false,
    100.0,
);
pub const AXIAL_STRAIN: Key =
    Key::new("shear.axial_strain", Dim::Dimensionless, 0.0, false, 0.5).hint("(at most 50 %)");
pub const CONTROL_RADIUS: Key = Key::new(
    "permeability.control_radius",
    Dim::Dimensionless,
    1.0,
    true,
    1000.0,
)
.hint("maximum radii");
pub const VISCOSITY: Key = Key::new("permeability.viscosity", Dim::Viscosity, 0.0, false, 1e6);
pub const BOOTSTRAP: Key = Key::new(
    "permeability.bootstrap",
    Dim::Dimensionless,
    0.0,
    true,
    100_000.0,
)
.hint("resamples per control sphere (an integer)");
pub const OFFSET_TOLERANCE: Key = Key::new(
    "permeability.offset_tolerance",
    Dim::Dimensionless,
    0.0,
    false,
    1e-2,
)
.hint("relative residual of the offset spheres' solves");

/// Every key above, for the documentation and the tests of the table itself.
pub const ALL: &[Key] = &[
    POROSITY,
    SIZE_SCALE,
    LENGTH,
    BIN_DIAMETER,
    MASS_FRACTION,
    PACK_UNIT,
    FLOATER_GAP,
    KN,
    KS,
    WALL_STIFFNESS,
    SHEAR_MODULUS,
    POISSON,
    WALL_OVERLAP_FACTOR,
    DENSITY,
    FRICTION,
    WALL_FRICTION,
    LOCAL_DAMPING,
    DENSITY_SCALING,
    TIME_STEP_SAFETY,
    PB_KN,
    PB_KS,
    RADIUS_MULTIPLIER,
    TENSILE_STRENGTH,
    SHEAR_STRENGTH,
    MU_R,
    STIFFNESS_FACTOR,
    DAMPING_RATIO,
    THICKNESS_FACTOR,
    SLAB_FACTOR,
    TOLERANCE,
    UNBALANCED_FORCE,
    MAX_STRAIN_AFTER_RAMP,
    SERVO_ALPHA,
    SERVO_MAX_SPEED,
    AXIAL_STRAIN,
    CONTROL_RADIUS,
    VISCOSITY,
    BOOTSTRAP,
    OFFSET_TOLERANCE,
];

/// Most grains a specimen may hold: a world of this size takes several GB; beyond it the
/// machine runs out of memory long before the run ends.
pub const MAX_PARTICLES: f64 = 2e7;

/// Largest contact overlap, in grain radii, that the stiffness must keep at the largest
/// target stress: softer contacts interpenetrate instead of carrying the load.
pub const MAX_OVERLAP_AT_TARGET: f64 = 0.1;

/// Unit symbols a dimension accepts, for error messages.
pub(crate) fn allowed_units(dim: Dim) -> String {
    let units: Vec<&str> = dim.units().iter().map(|u| u.0).collect();
    match dim {
        Dim::Dimensionless => format!("a bare number, or {}", units.join(", ")),
        _ => units.join(", "),
    }
}

/// The one place where a written value becomes SI (through the project's unit parser,
/// `sandpack_units`, exact NIST SP 811 factors).
pub fn quantity(key: &str, v: &Value, dim: Dim) -> Result<f64, ExperimentError> {
    match v {
        Value::Number(x) if dim == Dim::Dimensionless => Ok(*x),
        Value::Number(x) => Err(invalid(
            key,
            x,
            "needs a unit",
            format!(
                "a string such as \"{x} {}\" with unit {}",
                dim.si_unit(),
                allowed_units(dim)
            ),
        )),
        Value::Text(s) => {
            parse_quantity(s, dim).map_err(|e| invalid(key, v, &e.to_string(), allowed_units(dim)))
        }
    }
}

/// Parse and check `lo < x ≤ hi` (or `lo ≤ x` with `lo_inclusive`).
pub(crate) fn ranged(
    key: &str,
    v: &Value,
    dim: Dim,
    lo: f64,
    lo_inclusive: bool,
    hi: f64,
    unit_hint: &str,
) -> Result<f64, ExperimentError> {
    let x = quantity(key, v, dim)?;
    check(key, x, v, lo, lo_inclusive, hi, unit_hint)
}

pub(crate) fn check(
    key: &str,
    x: f64,
    shown: impl std::fmt::Display,
    lo: f64,
    lo_inclusive: bool,
    hi: f64,
    unit_hint: &str,
) -> Result<f64, ExperimentError> {
    let ok_lo = if lo_inclusive { x >= lo } else { x > lo };
    if ok_lo && x <= hi && x.is_finite() {
        Ok(x)
    } else {
        let open = if lo_inclusive { "[" } else { "(" };
        Err(invalid(
            key,
            shown,
            "out of range",
            format!("{open}{lo}, {hi}] {unit_hint}"),
        ))
    }
}
