//! The range checks of scenario configs: every error names the full key path and the
//! allowed range, e.g. `highway.blockage.length_min: must be in (0, 1000] (road length),
//! got -5`.

use crate::error::EnvError;

/// One end of an allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Bound {
    /// The end is allowed.
    Closed(f64),
    /// The end is excluded.
    Open(f64),
}

/// An allowed range of a real value, with an optional note shown after it in errors
/// (`(road length)`, `(s)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Range<'n> {
    lo: Bound,
    hi: Bound,
    note: &'n str,
}

impl<'n> Range<'n> {
    /// `[lo, hi]`.
    pub(crate) fn closed(lo: f64, hi: f64) -> Self {
        Range {
            lo: Bound::Closed(lo),
            hi: Bound::Closed(hi),
            note: "",
        }
    }

    /// `(lo, hi]`.
    pub(crate) fn above(lo: f64, hi: f64) -> Self {
        Range {
            lo: Bound::Open(lo),
            ..Range::closed(lo, hi)
        }
    }

    /// `[lo, hi)`.
    pub(crate) fn below(lo: f64, hi: f64) -> Self {
        Range {
            hi: Bound::Open(hi),
            ..Range::closed(lo, hi)
        }
    }

    /// The same range, with `note` shown after it in errors.
    pub(crate) fn note(self, note: &'n str) -> Self {
        Range { note, ..self }
    }

    /// Whether `v` is finite and inside.
    pub(crate) fn contains(&self, v: f64) -> bool {
        let ok_lo = match self.lo {
            Bound::Closed(lo) => v >= lo,
            Bound::Open(lo) => v > lo,
        };
        let ok_hi = match self.hi {
            Bound::Closed(hi) => v <= hi,
            Bound::Open(hi) => v < hi,
        };
        v.is_finite() && ok_lo && ok_hi
    }
}

impl std::fmt::Display for Range<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (open, lo) = match self.lo {
            Bound::Closed(x) => ("[", x),
            Bound::Open(x) => ("(", x),
        };
        let (close, hi) = match self.hi {
            Bound::Closed(x) => ("]", x),
            Bound::Open(x) => (")", x),
        };
        write!(f, "in {open}{}, {}{close}", fmt_num(lo), fmt_num(hi))?;
        if !self.note.is_empty() {
            write!(f, " ({})", self.note)?;
        }
        Ok(())
    }
}

/// Range checks of the keys under one section (`prefix`, e.g. `highway.demand`).
pub(crate) struct Check<'a> {
    prefix: &'a str,
}

impl<'a> Check<'a> {
    pub(crate) fn new(prefix: &'a str) -> Self {
        Check { prefix }
    }

    fn key(&self, key: &str) -> String {
        format!("{}.{key}", self.prefix)
    }

    /// `v` is finite and in `range`.
    pub(crate) fn f64(&self, key: &str, v: f64, range: Range) -> Result<(), EnvError> {
        if range.contains(v) {
            return Ok(());
        }
        Err(EnvError::invalid(self.key(key), range, fmt_num(v)))
    }

    /// `v` is finite and in `range`; an error shows `v` as written (`-0.1`, not the
    /// `-0.10000000149011612` it widens to).
    pub(crate) fn f32(&self, key: &str, v: f32, range: Range) -> Result<(), EnvError> {
        if range.contains(f64::from(v)) {
            return Ok(());
        }
        Err(EnvError::invalid(self.key(key), range, v))
    }

    /// `lo <= v <= hi`; `note` (if not empty) is shown after the range in errors.
    pub(crate) fn u32(
        &self,
        key: &str,
        v: u32,
        lo: u32,
        hi: u32,
        note: &str,
    ) -> Result<(), EnvError> {
        if (lo..=hi).contains(&v) {
            return Ok(());
        }
        let note = if note.is_empty() {
            String::new()
        } else {
            format!(" ({note})")
        };
        Err(EnvError::invalid(
            self.key(key),
            format!("in [{lo}, {hi}]{note}"),
            v,
        ))
    }

    pub(crate) fn fail(
        &self,
        key: &str,
        allowed: impl std::fmt::Display,
        got: impl std::fmt::Display,
    ) -> EnvError {
        EnvError::invalid(self.key(key), allowed, got)
    }

    /// An error at `key` whose message is `why` (an error of the crate that checked it).
    pub(crate) fn fail_because(&self, key: &str, why: impl std::fmt::Display) -> EnvError {
        EnvError::Invalid {
            key: self.key(key),
            message: why.to_string(),
        }
    }

    pub(crate) fn sub(&self, section: &str) -> String {
        format!("{}.{section}", self.prefix)
    }
}

/// `x` without a fractional part when it is an integer (`1000`, not `1000.0`).
pub(crate) fn fmt_num(x: f64) -> String {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_print_their_ends_and_note() {
        assert_eq!(Range::closed(0.0, 1.0).to_string(), "in [0, 1]");
        assert_eq!(
            Range::above(0.0, 1000.0).note("road length").to_string(),
            "in (0, 1000] (road length)"
        );
        assert_eq!(Range::below(10.0, 60.5).to_string(), "in [10, 60.5)");
        let r = Range::below(0.0, 1.0);
        assert!(r.contains(0.0) && !r.contains(1.0) && !r.contains(f64::NAN));
        assert!(!Range::above(0.0, 1.0).contains(0.0));
    }
}
