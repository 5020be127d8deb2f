//! The bounds every reader of this crate keeps, whatever its input: the longest line, and the
//! longest value echoed back in a message, a report or a calibration file.
//!
//! A reader given a line longer than [`MAX_LINE_BYTES`] (a 300 MB line without a newline,
//! `/dev/zero`) stops with an error naming the line instead of growing a buffer until the
//! allocator aborts; a bad cell is quoted by its first [`ECHO_CHARS`] characters only, so that a
//! 100 MB cell does not become a 100 MB error message.

use std::io::{self, Read};

/// The longest line a CSV reader of this crate accepts, bytes (a telemetry row is about 250).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// The most characters of an input value quoted in a message.
pub const ECHO_CHARS: usize = 40;

/// `value` as quoted in messages: its first [`ECHO_CHARS`] characters, and the length of the
/// rest when it was cut (`"1.0xxxxxxxxx... (99,999,960 more bytes)"`).
pub fn echo(value: &str) -> String {
    match value.char_indices().nth(ECHO_CHARS) {
        None => value.to_owned(),
        Some((cut, _)) => format!("{}... ({} more bytes)", &value[..cut], value.len() - cut),
    }
}

/// A reader that fails, with [`io::ErrorKind::InvalidData`] naming the 1-based line, once a
/// line grows past `limit` bytes; every read after that fails the same way.
#[derive(Debug)]
pub struct LineLimited<R> {
    inner: R,
    limit: usize,
    /// Bytes since the last newline.
    run: usize,
    /// 1-based line of the current run.
    line: u64,
    failed: bool,
}

impl<R: Read> LineLimited<R> {
    /// `inner` with lines of at most [`MAX_LINE_BYTES`].
    pub fn new(inner: R) -> Self {
        Self::with_limit(inner, MAX_LINE_BYTES)
    }

    /// `inner` with lines of at most `limit` bytes.
    pub fn with_limit(inner: R, limit: usize) -> Self {
        Self {
            inner,
            limit,
            run: 0,
            line: 1,
            failed: false,
        }
    }

    fn error(&self) -> io::Error {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "line {} is longer than {} bytes (the longest line accepted)",
                self.line, self.limit
            ),
        )
    }
}

impl<R: Read> Read for LineLimited<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.failed {
            return Err(self.error());
        }
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'\n' {
                self.run = 0;
                self.line += 1;
            } else {
                self.run += 1;
                if self.run > self.limit {
                    self.failed = true;
                    return Err(self.error());
                }
            }
        }
        Ok(n)
    }
}

/// A reader that keeps the bytes a CSV reader has not yet placed, so that a record's own line
/// can be told: the csv crate positions a record where the previous one ended, which for a
/// record after comment or blank lines is the first of those lines, not the record's.
/// [`RecordLines::line`] skips what the CSV reader skips at a record's start (line ends, and
/// `#` comment lines) and gives the line the record's first byte is on, or `None` for the
/// empty record the csv crate returns for a last comment line without a line end (nothing but
/// comments and line ends follow the position). It holds the bytes
/// from the last position asked for to those read ahead: a record and one buffer.
#[derive(Debug)]
pub struct RecordLines<R> {
    inner: R,
    /// Bytes from `start` on, as read.
    window: std::collections::VecDeque<u8>,
    /// The offset of the window's first byte.
    start: u64,
}

impl<R: Read> RecordLines<R> {
    /// `inner`, remembering what it read.
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            window: std::collections::VecDeque::new(),
            start: 0,
        }
    }

    /// The 1-based line a record starts on, given the position the csv crate gave it (for a
    /// CSV reader with `#` comments and line-end terminators), `None` when no record byte
    /// follows it; forgets the bytes before it.
    pub fn line(&mut self, position: &csv::Position) -> Option<u64> {
        let drop = usize::try_from(position.byte().saturating_sub(self.start))
            .unwrap_or(usize::MAX)
            .min(self.window.len());
        self.window.drain(..drop);
        self.start += drop as u64;
        let mut line = position.line();
        let mut in_comment = false;
        for &b in &self.window {
            match b {
                b'\n' => {
                    line += 1;
                    in_comment = false;
                }
                _ if in_comment => {}
                b'\r' => {}
                b'#' => in_comment = true,
                _ => return Some(line),
            }
        }
        None
    }
}

/// The line a record (or a record's error) at `position` starts on, as [`RecordLines::line`];
/// 0 for a record without a position.
pub fn record_line<R: Read>(
    csv: &mut csv::Reader<RecordLines<R>>,
    position: Option<&csv::Position>,
) -> Option<u64> {
    position.map_or(Some(0), |p| csv.get_mut().line(p))
}

impl<R: Read> Read for RecordLines<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.window.extend(&buf[..n]);
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_line_fails_naming_it_and_short_lines_pass() {
        let text = format!("a,b\n1,2\n{}\n", "x".repeat(100));
        let mut out = String::new();
        let e = LineLimited::with_limit(text.as_bytes(), 99)
            .read_to_string(&mut out)
            .unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        out.clear();
        LineLimited::with_limit(text.as_bytes(), 100)
            .read_to_string(&mut out)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(out, text);
        // An endless input without newlines (`/dev/zero`) stops at the limit.
        let e = LineLimited::with_limit(io::repeat(0), 1000)
            .read_to_end(&mut Vec::new())
            .unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
    }

    #[test]
    fn echo_cuts_long_values_on_a_character_boundary() {
        assert_eq!(echo("short"), "short");
        let long = "é".repeat(100);
        let e = echo(&long);
        assert!(e.starts_with(&"é".repeat(ECHO_CHARS)), "{e}");
        assert!(e.ends_with("(120 more bytes)"), "{e}");
    }
}
