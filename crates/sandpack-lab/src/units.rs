//! Quantities written with units in experiment files (`"50 psi"`, `"0.45 in"`, `"0.1 m/s"`),
//! converted once to SI.
//!
//! Every conversion in the experiment schema goes through [`parse`], so moving to a shared
//! parser (for instance one in `sandpack-io`) is a one-line change there.

/// What a quantity measures; decides which unit names are accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    Pressure,
    Length,
    Velocity,
    StrainRate,
    /// N/m (contact stiffness).
    Stiffness,
    /// Pa/m = N/m³ (parallel-bond stiffness per area).
    StiffnessPerArea,
    Density,
    Time,
    /// Strain, porosity and other ratios: a bare number or a percentage.
    Ratio,
}

impl Dim {
    /// Unit names accepted for this dimension, for error messages.
    pub fn allowed(self) -> &'static str {
        match self {
            Dim::Pressure => "Pa, kPa, MPa, GPa, psi, ksi, bar",
            Dim::Length => "m, cm, mm, um (µm), nm, in, ft",
            Dim::Velocity => "m/s, mm/s, mm/min, in/s, in/min",
            Dim::StrainRate => "1/s, /s, %/s, %/min, 1/min",
            Dim::Stiffness => "N/m, kN/m, MN/m, GN/m",
            Dim::StiffnessPerArea => "Pa/m, kPa/m, MPa/m, GPa/m, N/m3",
            Dim::Density => "kg/m3, g/cm3",
            Dim::Time => "s, ms, us, min",
            Dim::Ratio => "a bare number, or a percentage such as \"10 %\"",
        }
    }
}

const PSI: f64 = 6_894.757_293_168_361;
const INCH: f64 = 0.0254;

/// Conversion factor to SI; negative values mean "divide by the magnitude", so that
/// `210 um` becomes exactly the double nearest 210e-6.
fn factor(dim: Dim, unit: &str) -> Option<f64> {
    let u = unit.trim();
    Some(match dim {
        Dim::Pressure => match u {
            "Pa" => 1.0,
            "kPa" => 1e3,
            "MPa" => 1e6,
            "GPa" => 1e9,
            "psi" => PSI,
            "ksi" => 1e3 * PSI,
            "bar" => 1e5,
            _ => return None,
        },
        Dim::Length => match u {
            "m" => 1.0,
            "cm" => -1e2,
            "mm" => -1e3,
            "um" | "µm" | "μm" => -1e6,
            "nm" => -1e9,
            "in" => INCH,
            "ft" => 12.0 * INCH,
            _ => return None,
        },
        Dim::Velocity => match u {
            "m/s" => 1.0,
            "mm/s" => -1e3,
            "mm/min" => -60e3,
            "in/s" => INCH,
            "in/min" => INCH / 60.0,
            _ => return None,
        },
        Dim::StrainRate => match u {
            "1/s" | "/s" | "s^-1" => 1.0,
            "%/s" => -1e2,
            "%/min" => -6e3,
            "1/min" | "/min" => -60.0,
            _ => return None,
        },
        Dim::Stiffness => match u {
            "N/m" => 1.0,
            "kN/m" => 1e3,
            "MN/m" => 1e6,
            "GN/m" => 1e9,
            _ => return None,
        },
        Dim::StiffnessPerArea => match u {
            "Pa/m" | "N/m3" | "N/m^3" => 1.0,
            "kPa/m" => 1e3,
            "MPa/m" => 1e6,
            "GPa/m" => 1e9,
            _ => return None,
        },
        Dim::Density => match u {
            "kg/m3" | "kg/m^3" => 1.0,
            "g/cm3" | "g/cm^3" => 1e3,
            _ => return None,
        },
        Dim::Time => match u {
            "s" => 1.0,
            "ms" => -1e3,
            "us" | "µs" => -1e6,
            "min" => 60.0,
            _ => return None,
        },
        Dim::Ratio => match u {
            "" => 1.0,
            "%" => -1e2,
            _ => return None,
        },
    })
}

/// Parse `"<number> <unit>"` into SI. The error is a sentence without the key; the caller
/// adds the key.
pub fn parse(text: &str, dim: Dim) -> Result<f64, String> {
    let t = text.trim();
    let split = t
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || c == '+'
                || c == '-'
                || ((c == 'e' || c == 'E')
                    && i > 0
                    && t[i + 1..]
                        .starts_with(|d: char| d.is_ascii_digit() || d == '-' || d == '+')))
        })
        .map(|(i, _)| i)
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num
        .parse()
        .map_err(|_| format!("\"{text}\" does not start with a number"))?;
    if !value.is_finite() {
        return Err(format!("\"{text}\" is not finite"));
    }
    let unit = unit.trim();
    if unit.is_empty() && dim != Dim::Ratio {
        return Err(format!(
            "\"{text}\" has no unit; write one of {}",
            dim.allowed()
        ));
    }
    match factor(dim, unit) {
        Some(f) if f < 0.0 => Ok(value / -f),
        Some(f) => Ok(value * f),
        None => Err(format!(
            "unknown unit \"{unit}\" in \"{text}\"; allowed: {}",
            dim.allowed()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_quantities_convert() {
        assert!((parse("50 psi", Dim::Pressure).unwrap() - 344_737.86).abs() < 0.01);
        assert!((parse("0.45 in", Dim::Length).unwrap() - 0.01143).abs() < 1e-12);
        assert_eq!(parse("0.1 m/s", Dim::Velocity).unwrap(), 0.1);
        assert_eq!(parse("210um", Dim::Length).unwrap(), 210e-6);
        assert_eq!(parse("1e6 N/m", Dim::Stiffness).unwrap(), 1e6);
        assert_eq!(parse("10 %", Dim::Ratio).unwrap(), 0.1);
        assert_eq!(parse("0.1", Dim::Ratio).unwrap(), 0.1);
        assert_eq!(parse("2.5e-1 /s", Dim::StrainRate).unwrap(), 0.25);
    }

    #[test]
    fn bad_units_are_named() {
        let e = parse("50 psu", Dim::Pressure).unwrap_err();
        assert!(e.contains("psu") && e.contains("psi"), "{e}");
        let e = parse("50", Dim::Pressure).unwrap_err();
        assert!(e.contains("no unit"), "{e}");
        assert!(parse("psi", Dim::Pressure).is_err());
        assert!(parse("3 m", Dim::Pressure).is_err());
    }
}
