//! The streamed CSV table under every stream reader: the conventions of the telemetry CSV
//! (comment lines, free column order, errors naming file, line, column and value, skipped rows
//! listed) read one record at a time into a reused buffer, with no allocation per row.

use std::io::{self, Read};

use crate::limits::{RecordLines, record_line};
use crate::telemetry::{BadRow, TelemetryError, header_line};
use crate::time::{Seconds, Timeline};

/// Longest accepted line, bytes: a stream's rows are a few hundred bytes, so a longer line is
/// not a row (and is refused before the CSV reader buffers it whole).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// The columns of a stream file.
pub(crate) struct Schema {
    /// Columns every file has.
    pub(crate) required: &'static [&'static str],
    /// Columns a file may have.
    pub(crate) optional: &'static [&'static str],
    /// Groups of optional columns that come all together or not at all.
    pub(crate) groups: &'static [&'static [&'static str]],
    /// Pairs of groups (by index into `groups`) of which a file may have one only.
    pub(crate) exclusive: &'static [(usize, usize)],
}

impl Schema {
    /// The schema index of a column name.
    pub(crate) fn index(&self, name: &str) -> usize {
        self.required
            .iter()
            .chain(self.optional)
            .position(|n| *n == name)
            .unwrap_or(usize::MAX)
    }
}

/// One row: its cells by schema column (required first, then optional), as text.
pub(crate) struct Row<'a> {
    pub(crate) line: u64,
    record: &'a csv::ByteRecord,
    columns: &'a [Option<usize>],
    names: &'a [&'static str],
    source_name: &'a str,
}

impl<'a> Row<'a> {
    /// A bad-row error at this row.
    pub(crate) fn bad(&self, column: &str, value: &str, reason: impl Into<String>) -> BadRow {
        BadRow {
            source_name: self.source_name.to_owned(),
            line: self.line,
            column: column.to_owned(),
            value: value.to_owned(),
            reason: reason.into(),
        }
    }

    /// The name of schema column `k`.
    pub(crate) fn name(&self, k: usize) -> &'static str {
        self.names[k]
    }

    /// The text of schema column `k`, `None` when the file lacks the column.
    pub(crate) fn text(&self, k: usize) -> Result<Option<&'a str>, BadRow> {
        let Some(i) = self.columns[k] else {
            return Ok(None);
        };
        let bytes = self.record.get(i).unwrap_or(b"");
        std::str::from_utf8(bytes)
            .map(Some)
            .map_err(|_| self.bad(self.names[k], "", "not UTF-8 text"))
    }

    /// Whether the file has schema column `k`.
    pub(crate) fn has(&self, k: usize) -> bool {
        self.columns[k].is_some()
    }

    /// A finite number in schema column `k` (which must be present).
    pub(crate) fn number(&self, k: usize) -> Result<f64, BadRow> {
        let v = self.text(k)?.unwrap_or("");
        let x: f64 = v
            .parse()
            .map_err(|_| self.bad(self.names[k], v, "expected a number"))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.bad(self.names[k], v, "expected a finite number"))
        }
    }

    /// A time in schema column `k`: a time tag or seconds since the epoch.
    pub(crate) fn time(&self, k: usize, timeline: &mut Timeline) -> Result<Seconds, BadRow> {
        let v = self.text(k)?.unwrap_or("");
        timeline
            .parse_cell(v)
            .map_err(|e| self.bad(self.names[k], v, e))
    }
}

/// Reads `reader` as a table of `schema`, calling `row` on each data row; a row's error
/// stops the read, or with `skip_bad_rows` is listed and the read goes on. Returns the
/// skipped rows.
pub(crate) fn read_table(
    reader: impl Read,
    source_name: &str,
    schema: &Schema,
    skip_bad_rows: bool,
    mut row: impl FnMut(&Row<'_>) -> Result<(), BadRow>,
) -> Result<Vec<BadRow>, TelemetryError> {
    let mut csv = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .trim(csv::Trim::All)
        .has_headers(false)
        .from_reader(RecordLines::new(LineBound::new(reader)));
    let unreadable = |e: csv::Error| TelemetryError::Unreadable {
        source_name: source_name.to_owned(),
        message: e.to_string(),
    };
    let mut record = csv::ByteRecord::new();
    let read = csv.read_byte_record(&mut record).map_err(unreadable)?;
    let header_line = header_line(&mut csv, read.then(|| record.position()), source_name)?;
    let names: Vec<&'static str> = schema
        .required
        .iter()
        .chain(schema.optional)
        .copied()
        .collect();
    let header_error = |message: String| TelemetryError::Header {
        source_name: source_name.to_owned(),
        line: header_line,
        message,
    };
    let mut columns: Vec<Option<usize>> = vec![None; names.len()];
    for (i, cell) in record.iter().enumerate() {
        let cell = String::from_utf8_lossy(cell);
        let Some(k) = names.iter().position(|n| *n == cell) else {
            return Err(header_error(format!(
                "unknown column `{cell}` (column {}); expected the columns {}{}",
                i + 1,
                schema.required.join(", "),
                if schema.optional.is_empty() {
                    String::new()
                } else {
                    format!(" and optionally {}", schema.optional.join(", "))
                }
            )));
        };
        if columns[k].is_some() {
            return Err(header_error(format!("column `{cell}` appears twice")));
        }
        columns[k] = Some(i);
    }
    for (k, name) in schema.required.iter().enumerate() {
        if columns[k].is_none() {
            return Err(header_error(format!("missing required column `{name}`")));
        }
    }
    let present = |name: &str| columns.get(schema.index(name)).is_some_and(Option::is_some);
    for group in schema.groups {
        let have: Vec<&str> = group.iter().copied().filter(|n| present(n)).collect();
        if !have.is_empty() && have.len() < group.len() {
            let missing: Vec<&str> = group.iter().copied().filter(|n| !present(n)).collect();
            return Err(header_error(format!(
                "the columns {} come together: missing {}",
                group.join(", "),
                missing.join(", ")
            )));
        }
    }
    for &(a, b) in schema.exclusive {
        let has = |g: usize| schema.groups[g].iter().all(|n| present(n));
        if has(a) && has(b) {
            return Err(header_error(format!(
                "give either {} or {}, not both",
                schema.groups[a].join(", "),
                schema.groups[b].join(", ")
            )));
        }
    }
    let count = record.len();
    let mut skipped = Vec::new();
    loop {
        match csv.read_byte_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {
                let Some(line) = record_line(&mut csv, record.position()) else {
                    continue;
                };
                let r = Row {
                    line,
                    record: &record,
                    columns: &columns,
                    names: &names,
                    source_name,
                };
                let result = if record.len() == count {
                    row(&r)
                } else {
                    Err(r.bad(
                        "",
                        "",
                        format!(
                            "{} fields, expected {count} (one per header column)",
                            record.len()
                        ),
                    ))
                };
                match result {
                    Ok(()) => {}
                    Err(bad) if skip_bad_rows => skipped.push(bad),
                    Err(bad) => return Err(TelemetryError::Row(bad)),
                }
            }
            Err(e) => {
                if e.is_io_error() {
                    return Err(unreadable(e));
                }
                let line = record_line(&mut csv, e.position())
                    .unwrap_or_else(|| e.position().map_or(0, csv::Position::line));
                let bad = BadRow {
                    source_name: source_name.to_owned(),
                    line,
                    column: String::new(),
                    value: String::new(),
                    reason: format!("unreadable row: {e}"),
                };
                if skip_bad_rows {
                    skipped.push(bad);
                } else {
                    return Err(TelemetryError::Row(bad));
                }
            }
        }
    }
    Ok(skipped)
}

/// A reader that fails on a line longer than [`MAX_LINE_BYTES`], so that the CSV reader never
/// buffers an unbounded record.
struct LineBound<R> {
    inner: R,
    run: usize,
}

impl<R: Read> LineBound<R> {
    fn new(inner: R) -> Self {
        Self { inner, run: 0 }
    }
}

impl<R: Read> Read for LineBound<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'\n' {
                self.run = 0;
            } else {
                self.run += 1;
                if self.run > MAX_LINE_BYTES {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("a line longer than {MAX_LINE_BYTES} bytes"),
                    ));
                }
            }
        }
        Ok(n)
    }
}
