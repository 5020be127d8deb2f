//! `CatalogError`: every way a catalogue file can be refused, with the file, line and field.

/// Why a catalogue file (or a request on a catalogue) was refused.
///
/// Every variant about a file names the file (the caller's source name), the 1-based line and
/// the field, and says what was expected. Nothing is skipped silently: a loader either returns
/// a star for each data line, lists the entries it could not use, or fails with one of these.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CatalogError {
    /// A line too short to hold the fields of its layout.
    #[error(
        "{file}:{line}: line is {length} characters long, but the {layout} layout needs {needed} (through field {field})"
    )]
    ShortLine {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number.
        line: usize,
        /// The characters (bytes) on the line.
        length: usize,
        /// The characters the layout needs.
        needed: usize,
        /// The last field the line should reach.
        field: &'static str,
        /// The layout being read (`"hip2.dat (I/311)"`, ...).
        layout: &'static str,
    },
    /// A line of a fixed-width file longer than any line of its layout by far (bounded, so
    /// that a file with no newline is refused as such).
    #[error(
        "{file}:{line}: line is {length} bytes long; the {layout} layout's lines are at most {limit}"
    )]
    LongLine {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number.
        line: usize,
        /// The bytes on the line.
        length: usize,
        /// The longest line accepted.
        limit: usize,
        /// The layout being read.
        layout: &'static str,
    },
    /// A CSV line with the wrong number of fields.
    #[error("{file}:{line}: {found} comma-separated fields, expected {expected} ({header})")]
    FieldCount {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number.
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields expected.
        expected: usize,
        /// The expected header.
        header: &'static str,
    },
    /// A field whose text is not what its column holds (not a number, out of range, unknown
    /// flag).
    #[error("{file}:{line}: {column} ({field}): expected {expected}, found {found:?}")]
    Field {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number (for JSON: the feature's index, see `column`).
        line: usize,
        /// Where on the line: `"bytes 16-28"`, `"column 2"`, `"feature 17"`.
        column: String,
        /// The field's label in the file's documentation (`"RArad"`, `"ra_deg"`).
        field: &'static str,
        /// What the field must hold.
        expected: &'static str,
        /// The text found.
        found: String,
    },
    /// The same HIP number twice in one file.
    #[error("{file}:{line}: HIP {hip} appears again (first on line {first_line})")]
    DuplicateHip {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number of the repeat.
        line: usize,
        /// The HIP number.
        hip: u32,
        /// 1-based line number of the first occurrence.
        first_line: usize,
    },
    /// The file's header is missing or not the expected one.
    #[error("{file}:{line}: header: expected {expected}, found {found:?}")]
    Header {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What the header must say.
        expected: &'static str,
        /// The text found.
        found: String,
    },
    /// A JSON file that does not parse, or is not of the expected shape.
    #[error("{file}:{line}:{column}: JSON: {message}")]
    Json {
        /// The source name given by the caller.
        file: String,
        /// 1-based line number (0 when the position is unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// What went wrong.
        message: String,
    },
    /// An argument outside its domain (a NaN epoch, a negative radius, ...).
    #[error("{what}: expected {expected}, got {value}")]
    BadArgument {
        /// The argument.
        what: &'static str,
        /// Its domain.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
}
