//! Field parsing shared by the loaders: numbers, ranges and fixed-width byte slices, each
//! failure a [`CatalogError`] naming file, line and field.

use crate::CatalogError;

/// Where a field sits on its line, for messages.
#[derive(Debug, Clone, Copy)]
pub(crate) struct At<'a> {
    pub(crate) file: &'a str,
    pub(crate) line: usize,
}

impl At<'_> {
    /// A [`CatalogError::Field`], quoting the first [`ECHO_CHARS`] characters of `found`.
    pub(crate) fn field_error(
        &self,
        column: String,
        field: &'static str,
        expected: &'static str,
        found: &str,
    ) -> CatalogError {
        CatalogError::Field {
            file: self.file.to_owned(),
            line: self.line,
            column,
            field,
            expected,
            found: echo(found),
        }
    }
}

/// The most characters of an input value quoted in a message (as
/// `boresight_telemetry::limits::ECHO_CHARS`): a 100 MB cell is not a 100 MB message.
pub(crate) const ECHO_CHARS: usize = 40;

/// `value` as quoted in messages: its first [`ECHO_CHARS`] characters, and the length of the
/// rest when it was cut (the rule of `boresight_telemetry::limits::echo`).
pub(crate) fn echo(value: &str) -> String {
    match value.char_indices().nth(ECHO_CHARS) {
        None => value.to_owned(),
        Some((cut, _)) => format!("{}... ({} more bytes)", &value[..cut], value.len() - cut),
    }
}

/// The longest line a fixed-width reader accepts, bytes (`hip2.dat` lines are 276,
/// `hip_main.dat` lines 449).
pub(crate) const MAX_FIXED_LINE: usize = 1024;

/// Proper motions accepted, mas/yr: ten times the fastest star's (Barnard's, 10,358); a
/// motion in arcsec/yr or degrees read as mas/yr, or 1e300, is refused.
pub(crate) const PM_RANGE_MAS_YR: (f64, f64) = (-100_000.0, 100_000.0);
pub(crate) const PM_EXPECTED: &str = "a proper motion within +-100000 mas/yr";
/// Parallaxes accepted, mas: ten times the nearest star's (Proxima, 768); negative
/// parallaxes are Hipparcos measurements.
pub(crate) const PARALLAX_RANGE_MAS: (f64, f64) = (-10_000.0, 10_000.0);
pub(crate) const PARALLAX_EXPECTED: &str = "a parallax within +-10000 mas";
/// Magnitudes accepted, V or Hp (the Sun is -26.7).
pub(crate) const V_RANGE: (f64, f64) = (-30.0, 30.0);
pub(crate) const V_EXPECTED: &str = "a V magnitude in [-30, 30]";
/// B-V colours accepted, mag (stars span -0.4 to about 6).
pub(crate) const BV_RANGE: (f64, f64) = (-5.0, 10.0);
pub(crate) const BV_EXPECTED: &str = "a B-V colour in [-5, 10] mag, or nothing";

/// A finite f64 from `text` (surrounding blanks allowed).
pub(crate) fn number(
    at: At<'_>,
    column: &dyn Fn() -> String,
    field: &'static str,
    expected: &'static str,
    text: &str,
) -> Result<f64, CatalogError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(at.field_error(column(), field, expected, text)),
    }
}

/// A HIP number (1 to 999,999).
pub(crate) fn hip(
    at: At<'_>,
    column: &dyn Fn() -> String,
    field: &'static str,
    text: &str,
) -> Result<u32, CatalogError> {
    match text.trim().parse::<u32>() {
        Ok(v) if (1..=MAX_HIP).contains(&v) => Ok(v),
        _ => Err(at.field_error(column(), field, "a HIP number from 1 to 999999", text)),
    }
}

/// The largest HIP number accepted (six digits; the catalogue's largest is 120,416).
pub(crate) const MAX_HIP: u32 = 999_999;

/// Checks `value` (read from `text`) lies in `[min, max]`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn check_within(
    at: At<'_>,
    column: &dyn Fn() -> String,
    field: &'static str,
    text: &str,
    value: f64,
    (min, max): (f64, f64),
    expected: &'static str,
) -> Result<f64, CatalogError> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(at.field_error(column(), field, expected, text))
    }
}

/// Checks a right ascension in degrees lies in `[0, 360)`.
pub(crate) fn check_ra_deg(
    at: At<'_>,
    column: &dyn Fn() -> String,
    field: &'static str,
    text: &str,
    ra_deg: f64,
) -> Result<f64, CatalogError> {
    if (0.0..360.0).contains(&ra_deg) {
        Ok(ra_deg)
    } else {
        Err(at.field_error(
            column(),
            field,
            "a right ascension in [0, 360) degrees",
            text,
        ))
    }
}

/// Checks a declination in degrees lies in `[-90, 90]`.
pub(crate) fn check_dec_deg(
    at: At<'_>,
    column: &dyn Fn() -> String,
    field: &'static str,
    text: &str,
    dec_deg: f64,
) -> Result<f64, CatalogError> {
    if (-90.0..=90.0).contains(&dec_deg) {
        Ok(dec_deg)
    } else {
        Err(at.field_error(column(), field, "a declination in [-90, 90] degrees", text))
    }
}

/// A fixed-width field: 1-based inclusive byte range, as CDS ReadMe files give them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bytes {
    pub(crate) first: usize,
    pub(crate) last: usize,
    pub(crate) label: &'static str,
    /// For an `Fw.d` number: `d`, and what the error says (the layout and the point's byte).
    fixed: Option<(usize, &'static str)>,
}

impl Bytes {
    /// A field read as text (or an integer).
    pub(crate) const fn new(first: usize, last: usize, label: &'static str) -> Self {
        Self {
            first,
            last,
            label,
            fixed: None,
        }
    }

    /// An `Fw.d` number: `d` decimals, so the decimal point at byte `last - d`; a value
    /// written elsewhere in the field (a column shifted by a byte, an exponent, `NaN`) is
    /// refused with `layout` as what was expected.
    pub(crate) const fn fixed(
        first: usize,
        last: usize,
        decimals: usize,
        label: &'static str,
        layout: &'static str,
    ) -> Self {
        Self {
            first,
            last,
            label,
            fixed: Some((decimals, layout)),
        }
    }

    /// Refuses the text of an `Fw.d` field that is not written in that layout: blanks, an
    /// optional sign and digits, the point at its byte, then `d` digits.
    fn check_layout(&self, at: At<'_>, text: &str) -> Result<(), CatalogError> {
        let Some((d, layout)) = self.fixed else {
            return Ok(());
        };
        let b = text.as_bytes();
        let ok = b.len() > d && {
            let point = b.len() - d - 1;
            let int = &b[..point];
            let lead = int.iter().take_while(|&&c| c == b' ').count();
            let int = &int[lead..];
            let int = match int.first() {
                Some(b'-' | b'+') => &int[1..],
                _ => int,
            };
            b[point] == b'.'
                && b[point + 1..].iter().all(u8::is_ascii_digit)
                && int.iter().all(u8::is_ascii_digit)
        };
        if ok {
            Ok(())
        } else {
            Err(at.field_error(self.column(), self.label, layout, text))
        }
    }

    pub(crate) fn column(&self) -> String {
        if self.first == self.last {
            format!("byte {}", self.first)
        } else {
            format!("bytes {}-{}", self.first, self.last)
        }
    }

    /// The field's text. The caller has checked the line is long enough; a field that would
    /// cut a multi-byte character is returned as an error.
    pub(crate) fn text<'l>(&self, at: At<'_>, line: &'l str) -> Result<&'l str, CatalogError> {
        let range = self.first - 1..self.last;
        line.get(range.clone()).ok_or_else(|| {
            // The field's own bytes (never the whole line), as far as the line has them.
            let bytes = line.as_bytes();
            let found = &bytes[range.start.min(bytes.len())..range.end.min(bytes.len())];
            at.field_error(
                self.column(),
                self.label,
                "ASCII text",
                &String::from_utf8_lossy(found),
            )
        })
    }

    pub(crate) fn number(
        &self,
        at: At<'_>,
        line: &str,
        expected: &'static str,
    ) -> Result<f64, CatalogError> {
        let text = self.text(at, line)?;
        self.check_layout(at, text)?;
        number(at, &|| self.column(), self.label, expected, text)
    }

    /// [`Bytes::number`] within `range` (`expected` says which).
    pub(crate) fn number_within(
        &self,
        at: At<'_>,
        line: &str,
        range: (f64, f64),
        expected: &'static str,
    ) -> Result<f64, CatalogError> {
        let v = self.number(at, line, expected)?;
        self.within(at, line, v, range, expected)
    }

    /// `v`, read from this field of `line`, if it lies within `range`.
    fn within(
        &self,
        at: At<'_>,
        line: &str,
        v: f64,
        range: (f64, f64),
        expected: &'static str,
    ) -> Result<f64, CatalogError> {
        check_within(
            at,
            &|| self.column(),
            self.label,
            self.text(at, line)?,
            v,
            range,
            expected,
        )
    }

    /// A number, or `None` for an all-blank field (the ReadMe's `?` fields).
    pub(crate) fn optional_number(
        &self,
        at: At<'_>,
        line: &str,
        expected: &'static str,
    ) -> Result<Option<f64>, CatalogError> {
        let text = self.text(at, line)?;
        if text.trim().is_empty() {
            Ok(None)
        } else {
            self.check_layout(at, text)?;
            number(at, &|| self.column(), self.label, expected, text).map(Some)
        }
    }

    /// [`Bytes::optional_number`] within `range`.
    pub(crate) fn optional_within(
        &self,
        at: At<'_>,
        line: &str,
        range: (f64, f64),
        expected: &'static str,
    ) -> Result<Option<f64>, CatalogError> {
        self.optional_number(at, line, expected)?
            .map(|v| self.within(at, line, v, range, expected))
            .transpose()
    }

    /// A HIP number followed by the layout's separator `sep` (the byte after the field), so
    /// that a line shifted right by a byte, whose HIP field then holds the number without its
    /// last digit, is refused (`expected` says so).
    pub(crate) fn hip_then(
        &self,
        at: At<'_>,
        line: &str,
        sep: u8,
        expected: &'static str,
    ) -> Result<u32, CatalogError> {
        let text = self.text(at, line)?;
        let hip = hip(at, &|| self.column(), self.label, text)?;
        if line.as_bytes().get(self.last) == Some(&sep) {
            Ok(hip)
        } else {
            // The field and the byte after it, as `bytes A-B` of both.
            let bytes = line.as_bytes();
            let next =
                String::from_utf8_lossy(&bytes[self.first - 1..=self.last.min(bytes.len() - 1)]);
            let column = format!("bytes {}-{}", self.first, self.last + 1);
            Err(at.field_error(column, self.label, expected, &next))
        }
    }
}

/// Refuses a line shorter than `needed` bytes or longer than [`MAX_FIXED_LINE`].
pub(crate) fn check_length(
    at: At<'_>,
    line: &str,
    needed: usize,
    field: &'static str,
    layout: &'static str,
) -> Result<(), CatalogError> {
    if line.len() > MAX_FIXED_LINE {
        Err(CatalogError::LongLine {
            file: at.file.to_owned(),
            line: at.line,
            length: line.len(),
            limit: MAX_FIXED_LINE,
            layout,
        })
    } else if line.len() < needed {
        Err(CatalogError::ShortLine {
            file: at.file.to_owned(),
            line: at.line,
            length: line.len(),
            needed,
            field,
            layout,
        })
    } else {
        Ok(())
    }
}

/// Tracks HIP numbers seen so far in one file.
#[derive(Debug, Default)]
pub(crate) struct SeenHip {
    first_line: std::collections::HashMap<u32, usize>,
}

impl SeenHip {
    pub(crate) fn check(&mut self, at: At<'_>, hip: u32) -> Result<(), CatalogError> {
        match self.first_line.insert(hip, at.line) {
            None => Ok(()),
            Some(first_line) => Err(CatalogError::DuplicateHip {
                file: at.file.to_owned(),
                line: at.line,
                hip,
                first_line,
            }),
        }
    }
}
