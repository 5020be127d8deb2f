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
            found: found.to_owned(),
        }
    }
}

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
}

impl Bytes {
    pub(crate) const fn new(first: usize, last: usize, label: &'static str) -> Self {
        Self { first, last, label }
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
        line.get(self.first - 1..self.last)
            .ok_or_else(|| at.field_error(self.column(), self.label, "ASCII text", line))
    }

    pub(crate) fn number(
        &self,
        at: At<'_>,
        line: &str,
        expected: &'static str,
    ) -> Result<f64, CatalogError> {
        let text = self.text(at, line)?;
        number(at, &|| self.column(), self.label, expected, text)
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
            number(at, &|| self.column(), self.label, expected, text).map(Some)
        }
    }

    pub(crate) fn hip(&self, at: At<'_>, line: &str) -> Result<u32, CatalogError> {
        let text = self.text(at, line)?;
        hip(at, &|| self.column(), self.label, text)
    }
}

/// Refuses a line shorter than `needed` bytes.
pub(crate) fn check_length(
    at: At<'_>,
    line: &str,
    needed: usize,
    field: &'static str,
    layout: &'static str,
) -> Result<(), CatalogError> {
    if line.len() < needed {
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
