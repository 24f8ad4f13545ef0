//! The small unit table of the case reader.
//!
//! A dimensional key accepts either a bare number (SI) or a string
//! `"<number> <unit>"`, e.g. `"150 um"`, `"66.7 mPa s"`, `"2 min"`. The space
//! between number and unit is optional. In compound units the product may be
//! written with a space, `*`, `.` or `·` (`"mPa s"`, `"mPa*s"`, `"mPa·s"`), and
//! powers as `3`, `^3` or `³` (`"kg/m3"`, `"kg/m^3"`, `"kg/m³"`).

use std::fmt;

/// The physical dimension a key expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    Length,
    Time,
    Density,
    Pressure,
    Viscosity,
    Velocity,
    Acceleration,
    Angle,
}

impl Dimension {
    pub const ALL: [Dimension; 8] = [
        Dimension::Length,
        Dimension::Time,
        Dimension::Density,
        Dimension::Pressure,
        Dimension::Viscosity,
        Dimension::Velocity,
        Dimension::Acceleration,
        Dimension::Angle,
    ];

    /// Human name with the SI unit, e.g. "a length [m]".
    pub fn describe(self) -> &'static str {
        match self {
            Dimension::Length => "a length [m]",
            Dimension::Time => "a time [s]",
            Dimension::Density => "a density [kg/m³]",
            Dimension::Pressure => "a pressure [Pa]",
            Dimension::Viscosity => "a dynamic viscosity [Pa s]",
            Dimension::Velocity => "a velocity [m/s]",
            Dimension::Acceleration => "an acceleration [m/s²]",
            Dimension::Angle => "an angle [rad]",
        }
    }

    /// The accepted unit spellings (canonical forms) of this dimension.
    pub fn units(self) -> Vec<&'static str> {
        UNITS.iter().filter(|u| u.1 == self).map(|u| u.0).collect()
    }
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// (canonical spelling, dimension, multiplier, divisor): SI = value × mul / div
/// (a divisor keeps `200 um` exactly 2e-4, which `200 × 1e-6` is not).
const UNITS: &[(&str, Dimension, f64, f64)] = &[
    ("m", Dimension::Length, 1.0, 1.0),
    ("cm", Dimension::Length, 1.0, 1e2),
    ("mm", Dimension::Length, 1.0, 1e3),
    ("um", Dimension::Length, 1.0, 1e6),
    ("µm", Dimension::Length, 1.0, 1e6),
    ("s", Dimension::Time, 1.0, 1.0),
    ("ms", Dimension::Time, 1.0, 1e3),
    ("min", Dimension::Time, 60.0, 1.0),
    ("h", Dimension::Time, 3600.0, 1.0),
    ("kg/m3", Dimension::Density, 1.0, 1.0),
    ("g/cm3", Dimension::Density, 1e3, 1.0),
    ("Pa", Dimension::Pressure, 1.0, 1.0),
    ("kPa", Dimension::Pressure, 1e3, 1.0),
    ("Pa s", Dimension::Viscosity, 1.0, 1.0),
    ("mPa s", Dimension::Viscosity, 1.0, 1e3),
    ("cP", Dimension::Viscosity, 1.0, 1e3),
    ("m/s", Dimension::Velocity, 1.0, 1.0),
    ("cm/s", Dimension::Velocity, 1.0, 1e2),
    ("mm/s", Dimension::Velocity, 1.0, 1e3),
    ("m/s2", Dimension::Acceleration, 1.0, 1.0),
    ("rad", Dimension::Angle, 1.0, 1.0),
    ("deg", Dimension::Angle, std::f64::consts::PI, 180.0),
    ("°", Dimension::Angle, std::f64::consts::PI, 180.0),
];

/// Why a quantity string was rejected.
#[derive(Debug, Clone, PartialEq)]
pub enum UnitError {
    /// No number at the start of the string.
    NoNumber,
    /// A number but no unit (bare numbers must not be quoted).
    NoUnit,
    /// The unit is not in the table.
    UnknownUnit(String),
    /// The unit is known but of another dimension.
    WrongDimension { unit: String, found: Dimension },
}

impl UnitError {
    /// A message naming what was expected and what is allowed.
    pub fn message(&self, expected: Dimension) -> String {
        let allowed = expected.units().join(", ");
        match self {
            UnitError::NoNumber => format!(
                "expected {expected}: a number (SI) or a string \"<number> <unit>\" with unit one of {allowed}"
            ),
            UnitError::NoUnit => format!(
                "a quoted quantity needs a unit (write bare SI numbers without quotes); expected {expected}, units: {allowed}"
            ),
            UnitError::UnknownUnit(u) => {
                format!("unknown unit `{u}`; expected {expected}, units: {allowed}")
            }
            UnitError::WrongDimension { unit, found } => format!(
                "wrong unit dimension: `{unit}` is {found}, but this key is {expected}; units: {allowed}"
            ),
        }
    }
}

/// Normalise spelling variants of a unit to the canonical table form.
fn normalise(unit: &str) -> String {
    let mut s = String::with_capacity(unit.len());
    for c in unit.chars() {
        match c {
            '*' | '·' | '⋅' | '.' => s.push(' '),
            'μ' => s.push('µ'), // Greek mu → micro sign
            '³' => s.push('3'),
            '²' => s.push('2'),
            '^' => {}
            _ => s.push(c),
        }
    }
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Look a unit up: its dimension, multiplier and divisor to SI.
pub fn lookup(unit: &str) -> Option<(Dimension, f64, f64)> {
    let n = normalise(unit);
    UNITS.iter().find(|u| u.0 == n).map(|u| (u.1, u.2, u.3))
}

/// Split "150 um" / "150um" / "1e-3 m" into number and unit text.
fn split(text: &str) -> Result<(f64, &str), UnitError> {
    let t = text.trim();
    // Longest prefix (on a char boundary) that is a number; it must be finite.
    let mut best: Option<(f64, usize)> = None;
    for (i, _) in t
        .char_indices()
        .skip(1)
        .chain(std::iter::once((t.len(), ' ')))
    {
        let head = &t[..i];
        // f64::from_str accepts "inf"/"nan": only accept digit-like heads.
        if !head
            .chars()
            .all(|c| c.is_ascii_digit() || "+-.eE_".contains(c))
        {
            break;
        }
        if let Ok(v) = head.parse::<f64>() {
            best = Some((v, i));
        }
    }
    let (value, end) = best.ok_or(UnitError::NoNumber)?;
    if !value.is_finite() {
        return Err(UnitError::NoNumber);
    }
    let unit = t[end..].trim();
    if unit.is_empty() {
        return Err(UnitError::NoUnit);
    }
    Ok((value, unit))
}

/// Parse a quantity string into SI, checking the unit's dimension.
pub fn parse_quantity(text: &str, expected: Dimension) -> Result<f64, UnitError> {
    let (value, unit) = split(text)?;
    match lookup(unit) {
        None => Err(UnitError::UnknownUnit(unit.to_string())),
        Some((dim, mul, div)) if dim == expected => Ok(value * mul / div),
        Some((found, _, _)) => Err(UnitError::WrongDimension {
            unit: unit.to_string(),
            found,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn q(s: &str, d: Dimension) -> f64 {
        parse_quantity(s, d).unwrap_or_else(|e| panic!("{s}: {e:?}"))
    }

    #[test]
    fn lengths() {
        assert_relative_eq!(q("150 um", Dimension::Length), 150e-6);
        assert_eq!(q("200 um", Dimension::Length), 2e-4);
        assert_eq!(q("2 cm", Dimension::Length), 0.02);
        assert_relative_eq!(q("150um", Dimension::Length), 150e-6);
        assert_relative_eq!(q("150 µm", Dimension::Length), 150e-6);
        assert_relative_eq!(q("150 μm", Dimension::Length), 150e-6);
        assert_relative_eq!(q("2 cm", Dimension::Length), 0.02);
        assert_relative_eq!(q("  3.5 mm ", Dimension::Length), 3.5e-3);
        assert_relative_eq!(q("1e-3 m", Dimension::Length), 1e-3);
        assert_relative_eq!(q("1e3m", Dimension::Length), 1e3);
        assert_relative_eq!(q("-2 cm", Dimension::Length), -0.02);
    }

    #[test]
    fn times() {
        assert_relative_eq!(q("2 min", Dimension::Time), 120.0);
        assert_relative_eq!(q("2min", Dimension::Time), 120.0);
        assert_relative_eq!(q("0.5 h", Dimension::Time), 1800.0);
        assert_relative_eq!(q("5 ms", Dimension::Time), 5e-3);
        assert_relative_eq!(q("20 s", Dimension::Time), 20.0);
    }

    #[test]
    fn compound_units() {
        assert_relative_eq!(q("66.7 mPa s", Dimension::Viscosity), 66.7e-3);
        assert_relative_eq!(q("66.7 mPa*s", Dimension::Viscosity), 66.7e-3);
        assert_relative_eq!(q("66.7 mPa·s", Dimension::Viscosity), 66.7e-3);
        assert_relative_eq!(q("1 Pa s", Dimension::Viscosity), 1.0);
        assert_relative_eq!(q("1 cP", Dimension::Viscosity), 1e-3);
        assert_relative_eq!(q("2.5 g/cm3", Dimension::Density), 2500.0);
        assert_relative_eq!(q("998 kg/m^3", Dimension::Density), 998.0);
        assert_relative_eq!(q("998 kg/m³", Dimension::Density), 998.0);
        assert_relative_eq!(q("3 kPa", Dimension::Pressure), 3000.0);
        assert_relative_eq!(q("10 Pa", Dimension::Pressure), 10.0);
        assert_relative_eq!(q("5 cm/s", Dimension::Velocity), 0.05);
        assert_relative_eq!(q("5 mm/s", Dimension::Velocity), 0.005);
        assert_relative_eq!(q("9.81 m/s2", Dimension::Acceleration), 9.81);
        assert_relative_eq!(q("-9.81 m/s^2", Dimension::Acceleration), -9.81);
        assert_relative_eq!(q("9.81 m/s²", Dimension::Acceleration), 9.81);
    }

    #[test]
    fn angles() {
        assert_relative_eq!(q("90 deg", Dimension::Angle), std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(q("90°", Dimension::Angle), std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(q("0.5 rad", Dimension::Angle), 0.5);
    }

    #[test]
    fn wrong_dimension_is_an_error() {
        let e = parse_quantity("2 s", Dimension::Length).unwrap_err();
        assert_eq!(
            e,
            UnitError::WrongDimension {
                unit: "s".into(),
                found: Dimension::Time
            }
        );
        let m = e.message(Dimension::Length);
        assert!(m.contains("wrong unit dimension"), "{m}");
        assert!(m.contains("um"), "{m}");
        // Pa s is a viscosity, not a pressure; mPa would be unknown.
        assert!(matches!(
            parse_quantity("1 Pa s", Dimension::Pressure),
            Err(UnitError::WrongDimension { .. })
        ));
    }

    #[test]
    fn malformed_strings() {
        assert_eq!(
            parse_quantity("um", Dimension::Length),
            Err(UnitError::NoNumber)
        );
        assert_eq!(
            parse_quantity("", Dimension::Length),
            Err(UnitError::NoNumber)
        );
        assert_eq!(
            parse_quantity("inf m", Dimension::Length),
            Err(UnitError::NoNumber)
        );
        assert_eq!(
            parse_quantity("nan m", Dimension::Length),
            Err(UnitError::NoNumber)
        );
        assert_eq!(
            parse_quantity("0.5", Dimension::Length),
            Err(UnitError::NoUnit)
        );
        assert_eq!(
            parse_quantity("3 furlong", Dimension::Length),
            Err(UnitError::UnknownUnit("furlong".into()))
        );
        // Unit names are case-sensitive: MPa is not mPa.
        assert!(parse_quantity("1 MPA s", Dimension::Viscosity).is_err());
        // Huge exponents overflow to inf and are rejected.
        assert_eq!(
            parse_quantity("1e999 m", Dimension::Length),
            Err(UnitError::NoNumber)
        );
    }

    #[test]
    fn every_dimension_has_units() {
        for d in Dimension::ALL {
            assert!(!d.units().is_empty(), "{d:?}");
            for u in d.units() {
                assert_eq!(lookup(u).map(|x| x.0), Some(d));
            }
        }
    }
}
