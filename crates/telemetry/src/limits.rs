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
