//! One rule for every size a run allocates or loops over, checked before anything
//! is allocated or run, and one checked conversion from a real number to a count.
//!
//! A float cast with `as usize` saturates (1e300 → usize::MAX, then `+ 1` wraps to
//! 0 in a release build) and truncates NaN to 0: every duration or period that
//! becomes a number of samples or steps goes through [`to_count`] instead, which
//! refuses non-finite, negative and over-limit values with an error that names
//! the field and the limit.

/// Most values one logged signal may hold: samples × columns (joints). The log of
/// a run has 13 such signals of 8 bytes: at this limit about 2 GB.
pub const MAX_LOG_VALUES: usize = 20_000_000;
/// Most integration sub-steps per control period (both plants).
pub const MAX_SUBSTEPS: usize = 1000;
/// Longest command delay (samples). The scenario's stability check builds a
/// (delay + 3)² matrix per joint: bounded, it costs milliseconds.
pub const MAX_DELAY_SAMPLES: usize = 250;
/// Resolution of the figures (dots per inch), and their size in pixels.
pub const MIN_DPI: usize = 30;
pub const MAX_DPI: usize = 600;
pub const MAX_FIGURE_PIXELS: usize = 64_000_000;

/// A size over its limit, or a value that cannot be a count. `field` names the
/// setting (e.g. "timing.ts"), `message` what was asked and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for LimitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for LimitError {}

/// A number for a message: plain when of ordinary size, else in exponent form.
fn short(x: f64) -> String {
    if x == 0.0 || (1e-3..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn err(field: &str, message: String) -> LimitError {
    LimitError { field: field.to_string(), message }
}

/// How a real number becomes a count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rounding {
    /// Whole periods that fit (a 1e-9 tolerance absorbs rounding of t / ts).
    Floor,
    /// Enough steps to cover it.
    Ceil,
}

/// The count `x` rounds to, if `x` is finite, >= 0 and the count is at most
/// `maximum`; otherwise an error naming `field`.
pub fn to_count(field: &str, x: f64, rounding: Rounding, maximum: usize) -> Result<usize, LimitError> {
    if !x.is_finite() || x < 0.0 {
        return Err(err(field, format!("cannot be a count: {}", short(x))));
    }
    let r = match rounding {
        Rounding::Floor => (x + 1e-9).floor(),
        Rounding::Ceil => (x - 1e-9).ceil().max(0.0),
    };
    // Compare as f64 first: the cast below is only taken for values that fit.
    if r > maximum as f64 {
        return Err(err(field, format!("{} is more than the limit of {maximum}", short(x))));
    }
    Ok(r as usize)
}

/// Samples at 0, ts, ..., floor(duration / ts) ts, with `columns` values each
/// (joints): refused before allocation when samples × columns exceeds
/// [`MAX_LOG_VALUES`], or when ts or duration is not a usable time.
pub fn sample_count(duration: f64, ts: f64, columns: usize) -> Result<usize, LimitError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(err("timing.ts", format!("must be finite and > 0 s, got {}", short(ts))));
    }
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(err("timing.duration", format!("must be finite and >= 0 s, got {}", short(duration))));
    }
    let max_rows = MAX_LOG_VALUES / columns.max(1);
    match to_count("timing.duration", duration / ts, Rounding::Floor, max_rows - 1) {
        Ok(k) => Ok(k + 1),
        Err(_) => Err(err(
            "timing.duration",
            format!(
                "{} s at timing.ts = {} s is {:.4e} samples of {columns} values: too many (the \
                 limit is {MAX_LOG_VALUES} values, {max_rows} samples); shorten the run or raise timing.ts",
                short(duration),
                short(ts),
                duration / ts + 1.0
            ),
        )),
    }
}

/// An integer setting within [minimum, maximum], or an error naming it.
pub fn check_integer(field: &str, value: i128, minimum: i128, maximum: i128) -> Result<(), LimitError> {
    if value < minimum || value > maximum {
        return Err(err(field, format!("must be between {minimum} and {maximum}, got {value}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_and_odd_values_are_refused_not_wrapped() {
        // 1e300 / 1e-3 as usize saturates and + 1 wraps to 0: the checked count refuses it.
        assert!(sample_count(1e300, 1e-3, 7).unwrap_err().message.contains("limit"));
        assert!(sample_count(10.0, 1e-12, 7).is_err());
        assert!(sample_count(f64::NAN, 1e-3, 7).is_err());
        assert!(sample_count(1.0, 0.0, 7).is_err());
        assert!(to_count("x", -1.0, Rounding::Floor, 10).is_err());
        assert!(to_count("x", f64::INFINITY, Rounding::Ceil, 10).is_err());
        assert_eq!(to_count("x", 1e20, Rounding::Floor, usize::MAX).unwrap_err().field, "x");
    }

    #[test]
    fn ordinary_counts() {
        assert_eq!(sample_count(10.0, 1e-3, 7).unwrap(), 10_001);
        assert_eq!(sample_count(0.0, 1e-3, 7).unwrap(), 1);
        assert_eq!(to_count("x", 2.0000000001, Rounding::Ceil, 10).unwrap(), 2);
        assert_eq!(to_count("x", 2.1, Rounding::Ceil, 10).unwrap(), 3);
        let max_rows = MAX_LOG_VALUES / 7;
        assert_eq!(sample_count((max_rows - 1) as f64, 1.0, 7).unwrap(), max_rows);
        assert!(sample_count(max_rows as f64, 1.0, 7).is_err());
        assert!(check_integer("plant.substeps", 1001, 1, MAX_SUBSTEPS as i128).is_err());
    }
}
