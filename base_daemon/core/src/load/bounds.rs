//! Valid ranges of the numbers operators write in files and on the command
//! line, and the one error that names a value outside its range.
//!
//! A loader that takes a count or a size from a file allocates what the file
//! asks for: `rollouts = 4294967295` once made `eval` try to allocate 103 GB.
//! Every such number is therefore checked against a documented range (a
//! named constant next to the struct it belongs to) before it is used, and a
//! float must also be finite. The error names the field, the value as written
//! and the range, so the operator can fix the file from the message alone.

use std::fmt;

/// An inclusive range of integers (checked in `i128`, so every integer type
/// of a file or a flag, signed or not, compares exactly).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntRange {
    pub min: i128,
    pub max: i128,
}

impl IntRange {
    pub const fn new(min: i128, max: i128) -> Self {
        IntRange { min, max }
    }

    pub fn contains(&self, v: i128) -> bool {
        (self.min..=self.max).contains(&v)
    }

    /// `v` if it is in the range, else an [`OutOfRange`] naming `field`.
    pub fn check<T>(&self, field: &str, v: T) -> Result<T, OutOfRange>
    where
        T: Copy + Into<i128> + fmt::Display,
    {
        if self.contains(v.into()) {
            Ok(v)
        } else {
            Err(OutOfRange::new(field, v.to_string(), self.to_string()))
        }
    }

    /// [`IntRange::check`] of a TOML integer (`i64`) converted to the field's
    /// type `T`, whose whole range must include this one.
    pub fn check_into<T>(&self, field: &str, v: i64) -> Result<T, OutOfRange>
    where
        T: TryFrom<i64>,
    {
        self.check(field, v)?;
        T::try_from(v).map_err(|_| OutOfRange::new(field, v.to_string(), self.to_string()))
    }
}

impl fmt::Display for IntRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", self.min, self.max)
    }
}

/// A range of finite floats; each end is closed (`[`, `]`) or open (`(`, `)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatRange {
    pub min: f64,
    pub max: f64,
    pub min_open: bool,
    pub max_open: bool,
}

impl FloatRange {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        FloatRange {
            min,
            max,
            min_open: false,
            max_open: false,
        }
    }
    /// `(min, max]`.
    pub const fn above(min: f64, max: f64) -> Self {
        FloatRange {
            min,
            max,
            min_open: true,
            max_open: false,
        }
    }
    /// `[min, max)`.
    pub const fn below(min: f64, max: f64) -> Self {
        FloatRange {
            min,
            max,
            min_open: false,
            max_open: true,
        }
    }

    /// True for a finite `v` inside the range.
    pub fn contains(&self, v: f64) -> bool {
        let lo = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        let hi = if self.max_open {
            v < self.max
        } else {
            v <= self.max
        };
        v.is_finite() && lo && hi
    }

    /// `v` if it is finite and in the range, else an [`OutOfRange`] naming `field`.
    pub fn check(&self, field: &str, v: f64) -> Result<f64, OutOfRange> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(OutOfRange::new(field, format!("{v:?}"), self.to_string()))
        }
    }
}

impl fmt::Display for FloatRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{:?}, {:?}{}",
            if self.min_open { '(' } else { '[' },
            self.min,
            self.max,
            if self.max_open { ')' } else { ']' }
        )
    }
}

/// A clap value parser for an integer flag that must lie in `range`: the
/// flag is refused at parse time with clap's usage error, which names the
/// flag, the value and (from here) the range.
pub fn int_flag<T>(range: IntRange) -> impl Fn(&str) -> Result<T, String> + Clone + Send + Sync
where
    T: std::str::FromStr + Copy + Into<i128>,
{
    move |s: &str| {
        let v: T = s
            .trim()
            .parse()
            .map_err(|_| format!("not an integer (valid: {range})"))?;
        if range.contains(v.into()) {
            Ok(v)
        } else {
            Err(format!("out of range (valid: {range})"))
        }
    }
}

/// [`int_flag`] for a float flag in `range` (NaN and infinities refused).
pub fn float_flag(range: FloatRange) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
    move |s: &str| {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("not a number (valid: {range})"))?;
        if range.contains(v) {
            Ok(v)
        } else {
            Err(format!("out of range (valid: {range}, finite)"))
        }
    }
}

/// A value outside its documented range (or a non-finite float).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field} = {value} is out of range (valid: {range})")]
pub struct OutOfRange {
    /// The field or flag, as the operator writes it (`rollouts`, `--trials`).
    pub field: String,
    /// The value as given.
    pub value: String,
    /// The valid range, e.g. `[1, 4096]` or `(0.0, 100.0]`.
    pub range: String,
}

impl OutOfRange {
    pub fn new(field: &str, value: String, range: String) -> Self {
        OutOfRange {
            field: field.to_string(),
            value,
            range,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_bounds_are_inclusive_and_exact_for_every_width() {
        let r = IntRange::new(1, 4096);
        assert_eq!(r.check("rollouts", 1u32), Ok(1));
        assert_eq!(r.check("rollouts", 4096u32), Ok(4096));
        let e = r.check("rollouts", u32::MAX).unwrap_err();
        assert_eq!(
            e.to_string(),
            "rollouts = 4294967295 is out of range (valid: [1, 4096])"
        );
        assert!(r.check("seed", u64::MAX).is_err());
        assert!(r.check("x", -1i64).is_err());
        assert_eq!(r.check_into::<u32>("rollouts", 7), Ok(7));
        assert!(r.check_into::<u32>("rollouts", 0).is_err());
    }

    #[test]
    fn float_bounds_refuse_nan_infinity_and_open_ends() {
        let r = FloatRange::above(0.0, 100.0);
        assert_eq!(r.check("speed_mps", 100.0), Ok(100.0));
        for v in [0.0, -1.0, 100.5, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(r.check("speed_mps", v).is_err(), "{v}");
        }
        let e = r.check("speed_mps", f64::NAN).unwrap_err();
        assert_eq!(
            e.to_string(),
            "speed_mps = NaN is out of range (valid: (0.0, 100.0])"
        );
        assert!(FloatRange::below(0.0, 1.0).check("p", 1.0).is_err());
        assert_eq!(FloatRange::below(0.0, 1.0).check("p", 0.0), Ok(0.0));
        assert_eq!(
            format!("{}", FloatRange::closed(1e-3, 1e7)),
            "[0.001, 10000000.0]"
        );
    }

    #[test]
    fn flag_parsers_check_the_range() {
        let p = int_flag::<u64>(IntRange::new(1, 10));
        assert_eq!(p("10"), Ok(10));
        assert_eq!(p("11"), Err("out of range (valid: [1, 10])".into()));
        assert!(
            p("18446744073709551616")
                .unwrap_err()
                .contains("not an integer")
        );
        let f = float_flag(FloatRange::closed(0.0, 5.0));
        assert_eq!(f("5"), Ok(5.0));
        assert!(f("NaN").is_err() && f("inf").is_err() && f("-0.5").is_err());
    }
}
