//! Absolute time tags and the one internal time of a calibration.
//!
//! # In files
//!
//! A time is written either as an ISO 8601 date and time followed by a space and a time scale,
//! `2026-03-01T12:00:00.125 UTC` (scales `UTC`, `TAI`, `TT`, `GPST`; up to nine decimals of a
//! second; `23:59:60` on a day that ends with a leap second), or as a plain number: seconds
//! since the system file's `epoch` (itself written in the first form). Different files may use
//! different scales.
//!
//! # Inside
//!
//! Every time is converted once, on reading, into a [`Seconds`]: elapsed SI seconds since the
//! [`Timeline`]'s epoch, uniform (TAI and TT tick alike; UTC's leap seconds are counted, never
//! skipped). At the edges the time is a hifitime [`Epoch`], which carries its scale; the only
//! way from an `Epoch` to a `Seconds` is [`Timeline::seconds`], so a UTC stamp cannot be
//! mixed with a TAI one without its conversion. An `f64` of seconds keeps a resolution of
//! 2^-52 of its value: 15 ns a year after the epoch, 0.2 us after 30 years, far below 0.1 ms.
//!
//! Without an `epoch` in the system file, the timeline's epoch is the first time tag read (the
//! camera stream's first row, in practice); plain-number times then are an error.

use std::fmt;

use hifitime::{Duration, Epoch, TimeScale};

/// Elapsed SI seconds since a [`Timeline`]'s epoch (TAI-uniform).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default)]
pub struct Seconds(pub f64);

/// The scales a file may use.
pub const SCALES: [&str; 4] = ["UTC", "TAI", "TT", "GPST"];

/// Parses `YYYY-MM-DDTHH:MM:SS[.fffffffff] SCALE`. The error says what was expected.
pub fn parse_time_tag(text: &str) -> Result<Epoch, String> {
    let expected = "expected an ISO 8601 time and a scale, as `2026-03-01T12:00:00.125 UTC` \
                    (scales UTC, TAI, TT, GPST), or seconds since the system file's epoch";
    let mut parts = text.split(' ').filter(|p| !p.is_empty());
    let (Some(stamp), scale, None) = (parts.next(), parts.next(), parts.next()) else {
        return Err(expected.to_owned());
    };
    let Some(scale) = scale else {
        return Err(format!("missing time scale: {expected}"));
    };
    let scale = match scale {
        "UTC" => TimeScale::UTC,
        "TAI" => TimeScale::TAI,
        "TT" => TimeScale::TT,
        "GPST" => TimeScale::GPST,
        other => {
            return Err(format!(
                "unknown time scale `{other}`: expected one of {}",
                SCALES.join(", ")
            ));
        }
    };
    let b = stamp.as_bytes();
    let digits = |r: std::ops::Range<usize>| -> Option<u32> {
        let s = b.get(r)?;
        if s.iter().all(u8::is_ascii_digit) {
            Some(s.iter().fold(0, |acc, d| acc * 10 + u32::from(d - b'0')))
        } else {
            None
        }
    };
    let shape = b.len() >= 19
        && b[4] == b'-'
        && b[7] == b'-'
        && b[10] == b'T'
        && b[13] == b':'
        && b[16] == b':';
    let fields = (
        digits(0..4),
        digits(5..7),
        digits(8..10),
        digits(11..13),
        digits(14..16),
        digits(17..19),
    );
    let (true, (Some(y), Some(mo), Some(d), Some(h), Some(mi), Some(s))) = (shape, fields) else {
        return Err(expected.to_owned());
    };
    let nanos = match &b[19..] {
        [] => 0,
        [b'.', frac @ ..] if !frac.is_empty() && frac.len() <= 9 => {
            let n = digits(20..b.len()).ok_or_else(|| expected.to_owned())?;
            n * 10u32.pow(9 - frac.len() as u32)
        }
        _ => {
            return Err(format!(
                "{expected}; at most nine decimals of a second, no time zone"
            ));
        }
    };
    let invalid = || format!("`{stamp}` is not a valid date and time in {scale}");
    let narrow = |v: u32| u8::try_from(v).map_err(|_| invalid());
    // hifitime checks that second 60 ends a day with a leap second (in a scale with leap
    // seconds), but reads `23:59:60` as the same instant as `23:59:59`: add the SI second.
    let epoch = Epoch::maybe_from_gregorian(
        y as i32,
        narrow(mo)?,
        narrow(d)?,
        narrow(h)?,
        narrow(mi)?,
        narrow(s)?,
        nanos,
        scale,
    )
    .map_err(|_| invalid())?;
    if s != 60 {
        return Ok(epoch);
    }
    Ok(epoch.to_time_scale(TimeScale::TAI) + Duration::from_seconds(1.0))
}

/// Elapsed SI seconds from `from` to `to`, whatever their scales. (hifitime subtracts two UTC
/// epochs in UTC's own count, which skips leap seconds: both are taken to TAI first.)
pub fn elapsed_s(from: Epoch, to: Epoch) -> f64 {
    (to.to_time_scale(TimeScale::TAI) - from.to_time_scale(TimeScale::TAI)).to_seconds()
}

/// The epoch of a calibration's internal times, and the conversion into them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    epoch: Option<Epoch>,
}

impl Timeline {
    /// A timeline with a fixed epoch (the system file's).
    pub fn at(epoch: Epoch) -> Self {
        Self { epoch: Some(epoch) }
    }

    /// A timeline whose epoch will be the first time tag converted.
    pub fn from_first_tag() -> Self {
        Self { epoch: None }
    }

    /// The epoch, once known.
    pub fn epoch(&self) -> Option<Epoch> {
        self.epoch
    }

    /// Elapsed seconds from the epoch to `t` (fixing the epoch at `t` when none is set yet).
    pub fn seconds(&mut self, t: Epoch) -> Seconds {
        let epoch = *self.epoch.get_or_insert(t);
        Seconds(elapsed_s(epoch, t))
    }

    /// The instant `s` seconds after the epoch, in TAI; `None` before an epoch is set.
    pub fn epoch_at(&self, s: Seconds) -> Option<Epoch> {
        self.epoch
            .map(|e| e.to_time_scale(TimeScale::TAI) + Duration::from_seconds(s.0))
    }

    /// Reads a time cell: a time tag, or seconds since the epoch (which must be set).
    pub fn parse_cell(&mut self, text: &str) -> Result<Seconds, String> {
        let starts_like_a_number = text
            .bytes()
            .next()
            .is_some_and(|c| c.is_ascii_digit() || c == b'-' || c == b'+' || c == b'.')
            && !text.contains('T');
        if starts_like_a_number {
            let x: f64 = text
                .parse()
                .map_err(|_| "expected seconds since the epoch, or a time tag".to_owned())?;
            if !x.is_finite() {
                return Err("expected a finite number of seconds".to_owned());
            }
            if self.epoch.is_none() {
                return Err(
                    "seconds since the epoch need an `epoch` in the system file; or write \
                     the time as `2026-03-01T12:00:00.125 UTC`"
                        .to_owned(),
                );
            }
            return Ok(Seconds(x));
        }
        Ok(self.seconds(parse_time_tag(text)?))
    }
}

impl fmt::Display for Seconds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} s", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tai_seconds(text: &str, base: &str) -> f64 {
        elapsed_s(parse_time_tag(base).unwrap(), parse_time_tag(text).unwrap())
    }

    #[test]
    fn scales_convert_by_their_fixed_offsets_and_the_leap_seconds() {
        // Independent arithmetic: TAI - UTC = 37 s from 2017-01-01 on (IERS Bulletin C), TT =
        // TAI + 32.184 s, GPST = TAI - 19 s. The same instant written four ways.
        let base = "2026-03-01T12:00:00 TAI";
        assert_eq!(tai_seconds("2026-03-01T11:59:23 UTC", base), 0.0);
        assert!((tai_seconds("2026-03-01T12:00:32.184 TT", base)).abs() < 1e-9);
        assert_eq!(tai_seconds("2026-03-01T11:59:41 GPST", base), 0.0);
        // Fractions to the nanosecond.
        let d = tai_seconds("2026-03-01T11:59:23.000000125 UTC", base);
        assert!((d - 125e-9).abs() < 1e-12, "{d}");
        assert_eq!(tai_seconds("2026-03-01T11:59:23.5 UTC", base), 0.5);
    }

    #[test]
    fn hifitime_alone_would_skip_the_leap_second() {
        // Why `elapsed_s` exists: two UTC epochs subtracted directly differ by UTC's count.
        let a = parse_time_tag("2016-12-31T23:59:59 UTC").unwrap();
        let b = parse_time_tag("2017-01-01T00:00:00 UTC").unwrap();
        assert_eq!((b - a).to_seconds(), 1.0);
        assert_eq!(elapsed_s(a, b), 2.0);
    }

    #[test]
    fn a_leap_second_is_one_si_second_long() {
        // 2016-12-31 ended with 23:59:60 UTC: from 23:59:59 to the next midnight is 2 s, and
        // 23:59:60 lies between, 1 s after 23:59:59. TAI - UTC is 36 s before, 37 s after.
        let b = "2016-12-31T23:59:59 UTC";
        assert_eq!(tai_seconds("2017-01-01T00:00:00 UTC", b), 2.0);
        assert_eq!(tai_seconds("2016-12-31T23:59:60 UTC", b), 1.0);
        assert_eq!(tai_seconds("2016-12-31T23:59:60.25 UTC", b), 1.25);
        assert_eq!(
            tai_seconds("2016-12-31T23:59:59 UTC", "2016-12-31T23:59:59 UTC"),
            0.0
        );
        assert_eq!(
            tai_seconds("2016-12-31T23:59:59 UTC", "2017-01-01T00:00:35 TAI"),
            0.0
        );
        assert_eq!(
            tai_seconds("2017-01-01T00:00:00 UTC", "2017-01-01T00:00:37 TAI"),
            0.0
        );
        // A day without one: refused, as is second 60 in a scale without leap seconds.
        let e = parse_time_tag("2017-12-31T23:59:60 UTC").unwrap_err();
        assert!(e.contains("not a valid") || e.contains("no leap"), "{e}");
        assert!(parse_time_tag("2016-12-31T23:59:60 TAI").is_err());
        // A year of UTC across the leap second is one second longer than a year of TAI.
        assert_eq!(
            tai_seconds("2017-06-01T00:00:00 UTC", "2016-06-01T00:00:00 UTC"),
            365.0 * 86_400.0 + 1.0
        );
    }

    #[test]
    fn malformed_tags_say_what_is_expected() {
        for (text, needle) in [
            ("2026-03-01T12:00:00", "missing time scale"),
            ("2026-03-01T12:00:00 UT1", "unknown time scale `UT1`"),
            ("2026-03-01 12:00:00 UTC", "expected an ISO 8601"),
            ("2026-03-01T12:00:00.1234567891 UTC", "nine decimals"),
            ("2026-02-30T12:00:00 UTC", "not a valid"),
            ("2026-03-01T25:00:00 UTC", "not a valid"),
            ("2026-03-01T12:00:00Z UTC", "expected"),
        ] {
            let e = parse_time_tag(text).unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn timeline_converts_tags_and_plain_seconds() {
        let mut free = Timeline::from_first_tag();
        assert!(free.parse_cell("12.5").unwrap_err().contains("epoch"));
        assert_eq!(free.parse_cell("2026-03-01T12:00:00 UTC").unwrap().0, 0.0);
        assert_eq!(free.parse_cell("2026-03-01T12:00:38 TAI").unwrap().0, 1.0);
        let mut fixed = Timeline::at(parse_time_tag("2026-03-01T12:00:00 GPST").unwrap());
        assert_eq!(fixed.parse_cell("12.5").unwrap().0, 12.5);
        assert_eq!(fixed.parse_cell("-1e-3").unwrap().0, -1e-3);
        assert!(fixed.parse_cell("inf").is_err());
        // Precision: an instant 10 years after the epoch, 125 us past a second, survives the
        // f64 to better than 1 us.
        let t = fixed
            .parse_cell("2036-03-01T12:00:00.000125 GPST")
            .unwrap()
            .0;
        let whole = fixed.parse_cell("2036-03-01T12:00:00 GPST").unwrap().0;
        assert!(((t - whole) - 125e-6).abs() < 1e-6, "{}", t - whole);
        let back = fixed.epoch_at(Seconds(t)).unwrap();
        let err = elapsed_s(
            back,
            parse_time_tag("2036-03-01T12:00:00.000125 GPST").unwrap(),
        );
        assert!(err.abs() < 1e-6, "{err}");
    }
}
