//! Ranges of declared parameters and the check of a value against one.

/// An interval of accepted values; every bound finite or infinite, each open or closed.
/// A value must also be finite, whatever the interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// `lo` itself accepted.
    pub lo_closed: bool,
    /// `hi` itself accepted.
    pub hi_closed: bool,
}

impl Range {
    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (v > self.lo || (self.lo_closed && v == self.lo))
            && (v < self.hi || (self.hi_closed && v == self.hi))
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let b = |v: f64| {
            if v == f64::INFINITY {
                "∞".to_string()
            } else if v == f64::NEG_INFINITY {
                "−∞".to_string()
            } else {
                format!("{v}")
            }
        };
        write!(
            f,
            "{}{}, {}{}",
            if self.lo_closed { '[' } else { '(' },
            b(self.lo),
            b(self.hi),
            if self.hi_closed { ']' } else { ')' }
        )
    }
}

/// A value of a declared parameter was outside its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{key} = {value} is outside its range {range}")]
pub struct ParamError {
    /// The dotted key.
    pub key: String,
    /// The offending number (of an array, the first outside).
    pub value: f64,
    /// The declared range.
    pub range: Range,
}

/// The numbers a parameter's value holds (one for a scalar, each element of an array, none for
/// an unset option), so that one range applies to all of them.
pub trait Numbers {
    /// The first number outside `range`, if any.
    fn first_outside(&self, range: &Range) -> Option<f64>;
}

macro_rules! scalar {
    ($($t:ty),*) => {$(
        impl Numbers for $t {
            fn first_outside(&self, range: &Range) -> Option<f64> {
                let v = *self as f64;
                (!range.contains(v)).then_some(v)
            }
        }
    )*};
}
scalar!(f64, f32, u8, u16, u32, u64, usize, i32, i64);

impl<T: Numbers, const N: usize> Numbers for [T; N] {
    fn first_outside(&self, range: &Range) -> Option<f64> {
        self.iter().find_map(|v| v.first_outside(range))
    }
}

impl<T: Numbers> Numbers for Vec<T> {
    fn first_outside(&self, range: &Range) -> Option<f64> {
        self.iter().find_map(|v| v.first_outside(range))
    }
}

impl<T: Numbers> Numbers for Option<T> {
    fn first_outside(&self, range: &Range) -> Option<f64> {
        self.as_ref().and_then(|v| v.first_outside(range))
    }
}

/// Checks `value` (the key `key` of section `path`) against its declared range.
pub fn check<T: Numbers + ?Sized>(
    value: &T,
    range: &Range,
    path: &str,
    key: &str,
) -> Result<(), ParamError> {
    match value.first_outside(range) {
        None => Ok(()),
        Some(v) => Err(ParamError {
            key: crate::join(path, key),
            value: v,
            range: *range,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: Range = Range {
        lo: 0.0,
        hi: 1.0,
        lo_closed: true,
        hi_closed: false,
    };

    #[test]
    fn bounds_are_open_or_closed_as_declared_and_non_finite_is_never_inside() {
        assert!(UNIT.contains(0.0));
        assert!(!UNIT.contains(1.0));
        assert!(UNIT.contains(0.999));
        assert!(!UNIT.contains(f64::NAN));
        let all = Range {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            lo_closed: false,
            hi_closed: false,
        };
        assert!(!all.contains(f64::INFINITY));
        assert_eq!(UNIT.to_string(), "[0, 1)");
        assert_eq!(all.to_string(), "(−∞, ∞)");
    }

    #[test]
    fn an_array_is_checked_element_by_element_and_an_unset_option_passes() {
        assert_eq!([0.5, 2.0, 3.0].first_outside(&UNIT), Some(2.0));
        assert_eq!(None::<f64>.first_outside(&UNIT), None);
        assert_eq!(Some(-1.0).first_outside(&UNIT), Some(-1.0));
        let e = check(&5u32, &UNIT, "a.b", "c").unwrap_err();
        assert_eq!(e.to_string(), "a.b.c = 5 is outside its range [0, 1)");
    }
}
