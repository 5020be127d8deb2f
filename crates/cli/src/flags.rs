//! The valid range of every numeric flag, checked by the argument parser: a value outside its
//! range (NaN, infinite, negative where a size is meant, 1e300) is a usage error, exit code 2,
//! naming the flag, the range and the value, before any file is read. `docs/cli.md` lists the
//! ranges.

/// A range of floating-point values; each end included or not.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Range {
    min: f64,
    max: f64,
    min_included: bool,
    max_included: bool,
}

impl Range {
    /// `[min, max]`.
    pub(crate) const fn closed(min: f64, max: f64) -> Self {
        Self {
            min,
            max,
            min_included: true,
            max_included: true,
        }
    }

    /// `(min, max]`.
    pub(crate) const fn above(min: f64, max: f64) -> Self {
        Self {
            min_included: false,
            ..Self::closed(min, max)
        }
    }

    /// `(min, max)`.
    pub(crate) const fn open(min: f64, max: f64) -> Self {
        Self {
            min_included: false,
            max_included: false,
            ..Self::closed(min, max)
        }
    }

    fn contains(self, v: f64) -> bool {
        let low = if self.min_included {
            v >= self.min
        } else {
            v > self.min
        };
        let high = if self.max_included {
            v <= self.max
        } else {
            v < self.max
        };
        v.is_finite() && low && high
    }

    /// The parser of a flag with this range.
    pub(crate) fn parser(self) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
        move |s: &str| {
            let v: f64 = s
                .trim()
                .parse()
                .map_err(|_| format!("expected a number in {self}"))?;
            if self.contains(v) {
                Ok(v)
            } else {
                Err(format!("expected a finite number in {self}"))
            }
        }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.min_included { "[" } else { "(" },
            self.min,
            self.max,
            if self.max_included { "]" } else { ")" }
        )
    }
}

/// The parser of a count flag in `[min, max]`.
pub(crate) fn count(
    min: u64,
    max: u64,
) -> impl Fn(&str) -> Result<u64, String> + Clone + Send + Sync {
    move |s: &str| match s.trim().parse::<u64>() {
        Ok(v) if (min..=max).contains(&v) => Ok(v),
        _ => Err(format!("expected a whole number from {min} to {max}")),
    }
}

/// The parser of a count flag in `[min, max]`, as `usize`.
pub(crate) fn count_usize(
    min: usize,
    max: usize,
) -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync {
    move |s: &str| match s.trim().parse::<usize>() {
        Ok(v) if (min..=max).contains(&v) => Ok(v),
        _ => Err(format!("expected a whole number from {min} to {max}")),
    }
}

/// A horizontal field of view, degrees: the identification's fields are narrower than 120.
pub(crate) const FOV_DEG: Range = Range::open(0.0, 120.0);
/// A catalogue V magnitude limit.
pub(crate) const MAG_LIMIT: Range = Range::closed(-2.0, 20.0);
/// An epoch, decimal Julian year (the catalogue's propagation is rigorous over this span).
pub(crate) const EPOCH_YEAR: Range = Range::closed(1000.0, 3000.0);
/// A prior cone radius, degrees.
pub(crate) const PRIOR_DEG: Range = Range::above(0.0, 180.0);
/// A one-axis centroid noise, pixels.
pub(crate) const SIGMA_PX: Range = Range::above(0.0, 10.0);
/// The relative focal-length uncertainty of identification.
pub(crate) const SCALE_SIGMA: Range = Range::closed(0.0, 0.1);
/// A detection threshold, noise sigmas.
pub(crate) const THRESHOLD_SIGMA: Range = Range::closed(0.5, 1000.0);
/// A centroid window sigma, pixels (the window spans 4 sigmas, at most 60 px).
pub(crate) const WINDOW_SIGMA_PX: Range = Range::closed(0.1, 15.0);
/// A relative tolerance of a field of view.
pub(crate) const FOV_TOLERANCE: Range = Range::closed(0.0, 1.0);
/// Worker threads.
pub(crate) const MAX_THREADS: usize = 1024;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_a_range_are_refused_naming_it() {
        let p = THRESHOLD_SIGMA.parser();
        assert_eq!(p("5"), Ok(5.0));
        for bad in ["NaN", "-5", "inf", "1e300", "x", ""] {
            let e = p(bad).unwrap_err();
            assert!(e.contains("[0.5, 1000]"), "{bad}: {e}");
        }
        let fov = FOV_DEG.parser();
        assert!(fov("119.9").is_ok() && fov("120").is_err() && fov("0").is_err());
        let n = count(1, 10);
        assert!(n("1").is_ok() && n("0").is_err() && n("11").is_err() && n("-1").is_err());
    }
}
