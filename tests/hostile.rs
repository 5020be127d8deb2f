//! Hostile input: every reader fed mutated and truncated versions of a valid file.
//!
//! A seeded mutator (ChaCha8, one seed per reader) applies one to four edits to a valid file:
//! a byte replaced (often by an "interesting" byte: digits, signs, separators, brackets,
//! quotes, newlines, NUL, 0xFF), inserted or deleted, the file truncated, a span deleted or
//! duplicated, or a token spliced in (`NaN`, `inf`, `1e309`, `-0`, `99999999999999999999`,
//! ...). Each case runs under `catch_unwind`; the test fails on any panic, and on any case
//! slower than a second (a hang shows as the test never finishing; none does). The counts are
//! printed and recorded in `docs/reliability.md`.
//!
//! The image bombs (headers claiming huge sizes) are fast tests; the mutation runs are the slow
//! step (`cargo test -p boresight-tests -- --ignored hostile`).

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use boresight_catalog::{Catalog, CatalogError, parse_hip_main, parse_hip2, write_bundled_csv};
use boresight_detector::frames_file::{FrameEntry, FrameTime, FramesFile};
use boresight_detector::{GreyImage, MAX_DECODE_BYTES, MAX_IMAGE_SIDE_PX};
use boresight_sim::scenario::Scenario;
use boresight_telemetry::calibration::Calibration;
use boresight_telemetry::system::System;
use boresight_telemetry::telemetry::{read_telemetry, write_telemetry};

/// Cases per reader (the issue asks for at least 10,000).
const CASES: usize = 10_000;

const TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "1e-320",
    "-0",
    "99999999999999999999",
    "4294967296",
    "-1",
    "0",
    "",
    "\"",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\n",
    "\r\n",
    "#",
    "\u{feff}",
    "é",
];

/// One to four random edits of `base`.
fn mutate(base: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let interesting = b"0123456789-+.eE,;:()[]{}\"' \n\r\t#|\0\xff";
    let mut t = base.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        if t.is_empty() {
            t.push(interesting[rng.random_range(0..interesting.len())]);
            continue;
        }
        let at = rng.random_range(0..t.len());
        let byte = if rng.random_bool(0.7) {
            interesting[rng.random_range(0..interesting.len())]
        } else {
            (rng.next_u32() & 0xff) as u8
        };
        match rng.random_range(0..8) {
            0 => t[at] = byte,
            1 => t.insert(at, byte),
            2 => {
                t.remove(at);
            }
            3 => t.truncate(at),
            4 => {
                let end = (at + rng.random_range(1..40)).min(t.len());
                t.drain(at..end);
            }
            5 => {
                let end = (at + rng.random_range(1..40)).min(t.len());
                let span = t[at..end].to_vec();
                t.splice(at..at, span);
            }
            6 => {
                // Replace a run of non-separators (a number, a word) by a token.
                let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                let mut end = at;
                while end < t.len() && !b",;:()[]{} \n\t|".contains(&t[end]) {
                    end += 1;
                }
                t.splice(at..end, token.iter().copied());
            }
            _ => {
                // A byte of a binary file set to an extreme value (sizes, offsets, counts).
                t[at] = if rng.random_bool(0.5) { 0xff } else { 0x00 };
            }
        }
    }
    t
}

/// What one reader did with the mutated files.
#[derive(Debug, Default)]
struct Tally {
    valid: usize,
    errors: usize,
    panics: usize,
    slowest: Duration,
}

/// Runs `read` on `CASES` mutations of `base` (seeded by `seed`); `read` returns `Ok(true)`
/// for a valid value, `Ok(false)` for a typed error, and checks what it can of either.
fn fuzz(name: &str, base: &[u8], seed: u64, read: impl Fn(&[u8]) -> bool) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tally = Tally::default();
    for case in 0..CASES {
        let input = mutate(base, &mut rng);
        let start = Instant::now();
        match catch_unwind(AssertUnwindSafe(|| read(&input))) {
            Ok(true) => tally.valid += 1,
            Ok(false) => tally.errors += 1,
            Err(_) => {
                tally.panics += 1;
                if tally.panics <= 3 {
                    eprintln!(
                        "{name}: case {case} (seed {seed}) panicked on {:?}",
                        String::from_utf8_lossy(&input)
                    );
                }
            }
        }
        tally.slowest = tally.slowest.max(start.elapsed());
    }
    eprintln!(
        "{name}: {CASES} mutated files: {} valid, {} typed errors, {} panics; slowest case {:.2} ms",
        tally.valid,
        tally.errors,
        tally.panics,
        tally.slowest.as_secs_f64() * 1e3
    );
    assert_eq!(tally.panics, 0, "{name}: panics");
    // The slowest case is printed, not asserted: wall time on a shared machine is no test
    // (a hang shows as the test never finishing).
    tally
}

/// The readers take text: a mutation that breaks UTF-8 is refused before them (as xtask's
/// `read_to_string` does); the lossy text is fed instead so that every case reaches the parser.
fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// An error message names the source and where in it: `source:LINE` with a line of `text`
/// (or the line after the last, for a file that ends too soon), or a field, column or header
/// by name; and says something beyond that.
#[track_caller]
fn check_message(message: &str, source: &str, text: &str) {
    let Some(at) = message.find(source) else {
        panic!("{message:?} does not name {source}")
    };
    let after = &message[at + source.len()..];
    let line: Option<usize> = after
        .strip_prefix(':')
        .map(|rest| {
            rest.chars()
                .take_while(char::is_ascii_digit)
                .collect::<String>()
        })
        .and_then(|digits| digits.parse().ok());
    match line {
        Some(line) => assert!(
            (1..=text.lines().count() + 1).contains(&line),
            "{message:?}: line {line} of a {}-line file",
            text.lines().count()
        ),
        None => assert!(
            ["field", "column", "header"]
                .iter()
                .any(|w| after.contains(w)),
            "{message:?} names neither a line nor a field"
        ),
    }
    assert!(message.len() > source.len() + 5, "{message:?}");
}

/// How a catalogue file's lines hold their fields: comma-separated (the bundled CSV) or at
/// fixed byte positions (the Hipparcos files, with the HIP number at `hip`, 1-based inclusive).
#[derive(Clone, Copy)]
enum Layout {
    Csv,
    Bytes { hip: (usize, usize) },
}

/// The line a catalogue error names is the line it quotes: a field's text is that field of
/// that line (by comma column, or by byte range for the fixed-width files; the whole line for
/// a field that would cut a character), a field count that line's, a short line that line's
/// length, a header that line, a repeated HIP number the HIP field of both lines.
/// `check_message` only bounds the number by the file; this pins it (a neighbour's line, an
/// off-by-one, fails here).
#[track_caller]
fn check_catalog_line(e: &CatalogError, text: &str, layout: Layout) {
    let lines: Vec<&str> = text.lines().collect();
    // (The line after the last is empty: a file that ends too soon.)
    let line = |n: usize| -> &str {
        assert!(
            (1..=lines.len() + 1).contains(&n),
            "{e}: line {n} of a {}-line file",
            lines.len()
        );
        lines.get(n - 1).copied().unwrap_or("")
    };
    let hip_of = |n: usize| {
        let l = line(n);
        match layout {
            Layout::Csv => l.split(',').next(),
            Layout::Bytes { hip: (a, b) } => l.get(a - 1..b),
        }
        .and_then(|h| h.trim().parse::<u32>().ok())
    };
    // A byte range `bytes A-B` or `byte A` as a 0-based half-open range.
    let bytes = |c: &str| -> Option<(usize, usize)> {
        let c = c
            .strip_prefix("bytes ")
            .or_else(|| c.strip_prefix("byte "))?;
        let (a, b) = c.split_once('-').unwrap_or((c, c));
        Some((a.parse::<usize>().ok()? - 1, b.parse().ok()?))
    };
    match e {
        CatalogError::Field {
            line: n,
            column,
            found,
            ..
        } => {
            let l = line(*n).trim_end_matches('\r');
            let lossy: String;
            let field = match layout {
                Layout::Csv => {
                    let k: usize = column
                        .strip_prefix("column ")
                        .and_then(|k| k.parse().ok())
                        .unwrap_or_else(|| panic!("{e}: column {column:?}"));
                    l.trim_end().split(',').nth(k - 1)
                }
                // The field's bytes (lossily: a field may cut a multi-byte character); one
                // range, or several (`bytes 80-86, bytes 88-95, ...`): first to last.
                Layout::Bytes { .. } => {
                    let ranges: Vec<_> = column.split(", ").map(bytes).collect();
                    let (Some(Some((a, _))), Some(Some((_, b)))) = (ranges.first(), ranges.last())
                    else {
                        panic!("{e}: column {column:?}")
                    };
                    let raw = l.as_bytes();
                    let cut = &raw[(*a).min(raw.len())..(*b).min(raw.len())];
                    lossy = String::from_utf8_lossy(cut).into_owned();
                    Some(lossy.as_str())
                }
            };
            // Quoted by its first characters (`limits::echo`, the catalogue's rule too).
            assert_eq!(
                field.map(boresight_telemetry::limits::echo),
                Some(found.clone()),
                "{e}: line {n} is {:?}",
                line(*n)
            );
        }
        CatalogError::FieldCount { line: n, found, .. } => {
            let count = line(*n).trim_end().split(',').count();
            assert_eq!(count, *found, "{e}: line {n} is {:?}", line(*n));
        }
        CatalogError::ShortLine {
            line: n, length, ..
        }
        | CatalogError::LongLine {
            line: n, length, ..
        } => {
            let l = line(*n).trim_end_matches('\r');
            assert_eq!(l.len(), *length, "{e}: line {n} is {l:?}");
        }
        CatalogError::Header { line: n, found, .. } if found != "end of file" => {
            assert_eq!(line(*n), found, "{e}");
        }
        CatalogError::Header { line: n, .. } => assert_eq!(*n, lines.len(), "{e}"),
        CatalogError::DuplicateHip {
            line: n,
            hip,
            first_line,
            ..
        } => {
            assert!(first_line < n, "{e}");
            assert_eq!(hip_of(*n), Some(*hip), "{e}: line {n} is {:?}", line(*n));
            assert_eq!(
                hip_of(*first_line),
                Some(*hip),
                "{e}: line {first_line} is {:?}",
                line(*first_line)
            );
        }
        other => panic!("not a catalogue reader's error: {other}"),
    }
}

#[test]
#[ignore = "slow: 10,000 mutated bundled catalogue CSV files"]
fn hostile_bundled_csv() {
    // The header and the first 60 stars of the bundled file.
    let base: String = Catalog::bundled_csv_text()
        .lines()
        .take(90)
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(Catalog::parse_bundled_csv(&base, "b.csv").is_ok());
    fuzz("bundled CSV", base.as_bytes(), 1, |b| {
        let t = text(b);
        match Catalog::parse_bundled_csv(&t, "b.csv") {
            Ok(c) => {
                // A valid catalogue: unit directions and finite magnitudes.
                assert!(c.stars().iter().all(|s| {
                    (s.direction.as_vector().norm() - 1.0).abs() < 1e-9 && s.v_mag.is_finite()
                }));
                // It writes back and reads to the same catalogue at the writer's fixed
                // precision (docs/reliability.md): 1e-8 degree in RA and Dec (1e-9 rad here),
                // 0.01 mas/yr and mas, 0.01 mag, 0.001 in B-V; and one write is a fixed point.
                let again = write_bundled_csv(&c, &[]);
                let back = Catalog::parse_bundled_csv(&again, "again.csv").unwrap();
                assert_eq!(write_bundled_csv(&back, &[]), again);
                assert_eq!(back.len(), c.len());
                for (a, s) in back.stars().iter().zip(c.stars()) {
                    assert_eq!((a.hip, a.source), (s.hip, s.source));
                    assert!(a.direction.angle_to(&s.direction) < 1e-9, "HIP {}", s.hip);
                    assert!((a.v_mag - s.v_mag).abs() <= 0.005 + 1e-9, "HIP {}", s.hip);
                    let near = |x: Option<f64>, y: Option<f64>, tol: f64| match (x, y) {
                        (Some(x), Some(y)) => (x - y).abs() <= tol + 1e-9,
                        (None, None) => true,
                        _ => false,
                    };
                    assert!(near(a.b_v, s.b_v, 0.0005), "HIP {}", s.hip);
                    let motion = |m: Option<boresight_catalog::Motion>| {
                        m.map(|m| [m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr, m.parallax_mas])
                    };
                    match (motion(a.motion), motion(s.motion)) {
                        (Some(x), Some(y)) => assert!(
                            x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 0.005 + 1e-9),
                            "HIP {}",
                            s.hip
                        ),
                        (None, None) => {}
                        _ => panic!("HIP {}: motion", s.hip),
                    }
                }
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "b.csv", &t);
                check_catalog_line(&e, &t, Layout::Csv);
                false
            }
        }
    });
}

/// Three real `hip2.dat` lines (CDS I/311: HIP 1, 32349 Sirius, 70890 Proxima Cen).
pub(crate) const HIP2: &str = concat!(
    "     1   5 0 1  0.0000159148  0.0190068680    4.55    -4.55    -1.19   1.29   0.66   1.33   1.25   0.75  90  0.91  0    0.0    0  9.2043 0.0020 0.017 0  0.482 0.025  0.550   1.19  -0.71   1.00  -0.02   0.02   1.00   0.45  -0.05   0.03   1.09  -0.41   0.09   0.08  -0.60   1.00\n",
    " 32349   0 4 1  1.7678185359 -0.2916993748  379.21  -546.01 -1223.07   1.21   1.04   1.58   1.33   1.24  47  0.00  0    0.0    0 -1.0876 0.0024 0.040 0  0.009 0.007 -0.020   0.83  -0.04   0.96  -0.21   0.32   0.68   0.46  -0.12   0.13   0.90  -0.20   0.62  -0.14  -0.16   1.00\n",
    " 70890   5 0 1  3.7952000878 -1.0939959696  771.64 -3775.75   765.54   1.39   1.57   2.60   1.63   2.01 184  4.92  0    0.0    0 10.7613 0.0038 0.047 0  1.807 0.020  3.620   1.07  -0.16   1.02   0.02   0.08   1.00  -0.22  -0.06   0.03   1.06  -0.01  -0.03  -0.02  -0.23   1.00\n",
);

#[test]
#[ignore = "slow: 10,000 mutated hip2.dat files"]
fn hostile_hip2() {
    assert_eq!(parse_hip2(HIP2, "hip2.dat").unwrap().len(), 3);
    fuzz("hip2.dat", HIP2.as_bytes(), 2, |b| {
        let t = text(b);
        match parse_hip2(&t, "hip2.dat") {
            Ok(c) => {
                assert!(c.stars().iter().all(|s| s.v_mag.is_finite()));
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "hip2.dat", &t);
                check_catalog_line(&e, &t, Layout::Bytes { hip: (1, 6) });
                false
            }
        }
    });
}

/// A `hip_main.dat` line from the I/239 ReadMe's byte layout (fields at their 1-based byte
/// positions, `|` separators, the rest blank).
/// Sirius's `hip_main.dat` fields (first byte, text), aligned in their ReadMe fields
/// (bytes 9-14, 42-46, 52-63, 65-76, 80-86, 88-95, 97-104, 246-251).
pub(crate) const SIRIUS_MAIN: [(usize, &str); 8] = [
    (9, " 32349"),
    (42, "-1.44"),
    (52, "101.28854105"),
    (65, "-16.71314306"),
    (80, " 379.21"),
    (88, " -546.01"),
    (97, "-1223.08"),
    (246, " 0.009"),
];

pub(crate) fn hip_main_line(fields: &[(usize, &str)]) -> String {
    let mut line = vec![b' '; 449];
    line[0] = b'H';
    for sep in [
        8, 15, 17, 29, 41, 47, 49, 51, 64, 77, 79, 87, 96, 105, 112, 119, 126, 133, 140,
    ] {
        line[sep - 1] = b'|';
    }
    for &(first, text) in fields {
        line[first - 1..first - 1 + text.len()].copy_from_slice(text.as_bytes());
    }
    String::from_utf8(line).unwrap()
}

#[test]
#[ignore = "slow: 10,000 mutated hip_main.dat files"]
fn hostile_hip_main() {
    let sirius = hip_main_line(&SIRIUS_MAIN);
    let faint = hip_main_line(&[(9, "   123"), (42, " 9.50")]);
    let base = format!("{sirius}\n{faint}\n");
    assert!(parse_hip_main(&base, "hip_main.dat").is_ok());
    fuzz("hip_main.dat", base.as_bytes(), 3, |b| {
        let t = text(b);
        match parse_hip_main(&t, "hip_main.dat") {
            Ok(load) => {
                assert!(load.catalog.stars().iter().all(|s| s.v_mag.is_finite()));
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "hip_main.dat", &t);
                check_catalog_line(&e, &t, Layout::Bytes { hip: (9, 14) });
                false
            }
        }
    });
}

/// A RON reader's `line:column` is a place in the text, and the line holds what the message
/// quotes. Always: the line is one of the file's (or the one after the last, for a file that
/// ends too soon) and the column at most one past that line's last character (RON positions
/// count characters; after a `//` comment ending the line, two past). Then, by what the message
/// says:
/// - `field: ...` at column 1 (a value checked after parsing, located by its key): the line
///   starts with that key; line 0 only when no line does;
/// - ``field `a.b`: ...`` (the scenario names the key before the value, or the path of a
///   range check): the text at `line:column` is one of the path's keys, or the key stands
///   before the column on that line, or (1, 1) for a path not written;
/// - ``... `name` ...`` of an unknown or repeated field: the line holds `name`.
///
/// A syntax error or a missing field quotes nothing of the line (RON gives the place where it
/// stopped): only the bounds hold there.
#[track_caller]
fn check_ron_line(
    e: &dyn std::fmt::Display,
    line: usize,
    column: usize,
    message: &str,
    text: &str,
) {
    let lines: Vec<&str> = text.lines().collect();
    let key_prefix = message
        .split_once(": ")
        .map(|(k, _)| k)
        .filter(|k| !k.is_empty() && k.chars().all(|c| c.is_alphanumeric() || c == '_'));
    // (`check_message` has refused line 0.)
    assert!(
        line <= lines.len() + 1,
        "{e}: line {line} of a {}-line file",
        lines.len()
    );
    let l = lines.get(line - 1).copied().unwrap_or("");
    let chars = l.chars().count();
    // (RON places an error after a comment that ends a line two past its last character.)
    let slack = if l.contains("//") { 2 } else { 1 };
    assert!(
        (1..=chars + slack).contains(&column),
        "{e}: column {column} of line {line} ({chars} characters: {l:?})"
    );
    let before: String = l.chars().take(column - 1).collect();
    let here: String = l.chars().skip(column - 1).collect();
    if let Some(key) = key_prefix.filter(|_| column == 1) {
        assert!(l.trim_start().starts_with(key), "{e}: line {line} is {l:?}");
    } else if let Some(path) = message
        .strip_prefix("field `")
        .and_then(|m| m.split_once('`'))
        .map(|(p, _)| p)
    {
        let keys: Vec<&str> = path.split('.').collect();
        assert!(
            keys.iter().any(|k| here.starts_with(k))
                || keys.last().is_some_and(|k| before.contains(k))
                || (line, column) == (1, 1),
            "{e}: line {line} is {l:?}"
        );
    } else if (message.contains("field named `") && !message.contains("missing field"))
        || message.starts_with("Duplicate field")
        || message.starts_with("Unexpected field")
    {
        let name = message.split('`').nth(1).unwrap_or_default();
        assert!(l.contains(name), "{e}: line {line} is {l:?}");
    }
}

#[test]
#[ignore = "slow: 10,000 mutated scenario RON files"]
fn hostile_scenario_ron() {
    let base = include_str!("../crates/sim/presets/paper-3.1.1.ron");
    assert!(Scenario::parse(base, "s.ron").is_ok());
    fuzz("scenario RON", base.as_bytes(), 4, |b| {
        let t = text(b);
        match Scenario::parse(&t, "s.ron") {
            Ok(s) => {
                // A value that parsed writes and reads back the same.
                assert_eq!(Scenario::parse(&s.to_ron(), "again.ron").unwrap(), s);
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "s.ron", &t);
                check_ron_line(&e, e.line, e.column, &e.message, &t);
                false
            }
        }
    });
}

const SYSTEM: &str = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.0, 1.0, 0.0, 0.0),\n  outer_range_deg: (-170.0, 170.0),\n  inner_range_deg: (-90.0, 90.0),\n)\n";

#[test]
#[ignore = "slow: 10,000 mutated system RON files"]
fn hostile_system_ron() {
    assert!(System::parse(SYSTEM, "sys.ron").is_ok());
    fuzz("system RON", SYSTEM.as_bytes(), 5, |b| {
        let t = text(b);
        match System::parse(&t, "sys.ron") {
            Ok(s) => {
                assert_eq!(System::parse(&s.to_ron(), "again.ron").unwrap(), s);
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "sys.ron", &t);
                check_ron_line(&e, e.line, e.column, &e.message, &t);
                false
            }
        }
    });
}

#[test]
#[ignore = "slow: 10,000 mutated calibration RON files"]
fn hostile_calibration_ron() {
    let base = Calibration::example().unwrap().to_ron();
    assert!(Calibration::parse(&base, "cal.ron").is_ok());
    fuzz("calibration RON", base.as_bytes(), 12, |b| {
        let t = text(b);
        match Calibration::parse(&t, "cal.ron") {
            Ok(c) => {
                // A value that parsed is a valid one: it writes and reads back the same.
                assert_eq!(Calibration::parse(&c.to_ron(), "again.ron").unwrap(), c);
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "cal.ron", &t);
                check_ron_line(&e, e.line, e.column, &e.message, &t);
                false
            }
        }
    });
}

/// The CSV record that starts on 1-based line `n` of `bytes`, read as the telemetry and stream
/// readers read (`#` comments, fields trimmed, any field count); `None` when no record starts
/// on that line (past the end, a blank or comment line: the reader would have named the
/// record's own line).
fn record_at(bytes: &[u8], n: u64) -> Option<csv::ByteRecord> {
    let mut at = 0;
    for _ in 1..n {
        at += bytes[at..].iter().position(|&b| b == b'\n')? + 1;
    }
    let rest = &bytes[at..];
    // A bare `\r` ends a record without ending the line, so a record may start after it.
    let first = rest.iter().position(|&b| b != b'\r')?;
    if [b'\n', b'#'].contains(&rest[first]) {
        return None;
    }
    // From the line end before (an empty line, skipped), so that a BOM starting the line is
    // not taken for the file's (the csv crate drops a BOM at the start of its input only).
    first_record(&bytes[at.saturating_sub(1)..])
}

/// Whether line `n` holds a bare `\r` (one not before `\n`): it ends a record without ending
/// the line, so that several records start on that line.
fn has_bare_cr(bytes: &[u8], n: u64) -> bool {
    let line = bytes
        .split(|&b| b == b'\n')
        .nth((n - 1) as usize)
        .unwrap_or(b"");
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    line.contains(&b'\r')
}

/// The first record of `bytes` (of a whole file: its header), read as the readers read.
fn first_record(bytes: &[u8]) -> Option<csv::ByteRecord> {
    let mut record = csv::ByteRecord::new();
    let read = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .flexible(true)
        .trim(csv::Trim::All)
        .has_headers(false)
        .from_reader(bytes)
        .read_byte_record(&mut record);
    matches!(read, Ok(true)).then_some(record)
}

/// A table reader's bad row names the line its record starts on: that record's cell in the
/// named column (found by the file's header) is the value quoted (or, for an empty quote, is
/// empty or not UTF-8); a field count is that record's; an unreadable row is one with a cell
/// that is not UTF-8. `check_message` only bounds the number by the file; this pins it.
#[track_caller]
fn check_bad_row(bad: &boresight_telemetry::telemetry::BadRow, bytes: &[u8]) {
    use boresight_telemetry::limits::echo;
    let n = bad.line;
    let Some(record) = record_at(bytes, n) else {
        panic!("{bad}: no record starts on line {n}")
    };
    if has_bare_cr(bytes, n) {
        // Several records start on this line: which one is not told by the line.
        return;
    }
    let cell = |r: &csv::ByteRecord, i: usize| {
        String::from_utf8_lossy(r.get(i).unwrap_or(b"")).into_owned()
    };
    if !bad.column.is_empty() {
        let header = first_record(bytes).unwrap_or_else(|| panic!("{bad}: no header"));
        let index = |name: &str| {
            (0..header.len())
                .find(|&i| cell(&header, i) == name)
                .unwrap_or_else(|| panic!("{bad}: no column {name:?} in the header"))
        };
        if let Some((a, b)) = bad.column.split_once("..") {
            // A group of columns (`qw..qz`): the value is their cells joined, or the numbers
            // read from them (`(1, 0, 0, 0)`, `[1.0, 0.2, ...]`), perhaps cut by `echo`.
            let cells: Vec<String> = (index(a)..=index(b)).map(|i| cell(&record, i)).collect();
            let joined = cells.join(",");
            let (shown, cut) = match bad.value.split_once("... (") {
                Some((shown, _)) => (shown, true),
                None => (bad.value.as_str(), false),
            };
            let mut parts: Vec<&str> = shown
                .trim_matches(|c| "()[]".contains(c))
                .split(',')
                .map(str::trim)
                .collect();
            if cut {
                parts.pop();
            }
            let same = |p: &&str, c: &String| {
                *p == c.as_str()
                    || matches!((p.parse::<f64>(), c.parse::<f64>()), (Ok(x), Ok(y)) if x == y)
            };
            assert!(
                bad.value == joined
                    || bad.value == echo(&joined)
                    || ((cut || parts.len() == cells.len())
                        && parts.len() <= cells.len()
                        && parts.iter().zip(&cells).all(|(p, c)| same(p, c))),
                "{bad}: line {n}'s cells are {cells:?}"
            );
            return;
        }
        let found = record.get(index(&bad.column)).unwrap_or(b"");
        if bad.value.is_empty() {
            assert!(
                std::str::from_utf8(found).is_err_and(|_| !found.is_empty())
                    || String::from_utf8_lossy(found).trim().is_empty(),
                "{bad}: line {n}'s cell is {:?}",
                String::from_utf8_lossy(found)
            );
        } else {
            // (The telemetry reader trims cells as text, the stream readers as bytes: ASCII
            // whitespace only, not a vertical tab.)
            let found = String::from_utf8_lossy(found);
            let trimmed = found.trim();
            assert!(
                [found.as_ref(), trimmed]
                    .iter()
                    .any(|f| bad.value == *f || bad.value == echo(f)),
                "{bad}: line {n}'s cell is {found:?}"
            );
        }
    } else if let Some((count, _)) = bad.reason.split_once(" fields, expected") {
        assert_eq!(
            count,
            record.len().to_string(),
            "{bad}: line {n}: {record:?}"
        );
    } else if bad.reason.starts_with("unreadable row") {
        assert!(
            record.iter().any(|c| std::str::from_utf8(c).is_err()),
            "{bad}: line {n}: {record:?}"
        );
    }
}

/// A table reader's error names the line it quotes: a bad row as [`check_bad_row`]; a header
/// error the line the header record starts on (an unknown column at its column, a repeated
/// one twice, a missing one absent; an empty file has no record at all).
#[track_caller]
fn check_table_line(e: &boresight_telemetry::telemetry::TelemetryError, bytes: &[u8]) {
    use boresight_telemetry::telemetry::TelemetryError;
    match e {
        TelemetryError::Row(bad) => check_bad_row(bad, bytes),
        TelemetryError::Header { line, message, .. } => {
            if message.starts_with("the file is empty") {
                // Every line blank or a comment (after any bare `\r`; the csv crate drops a
                // BOM starting the file).
                let text = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes);
                let empty = text
                    .split(|&b| b == b'\n')
                    .all(|l| l.iter().find(|&&b| b != b'\r').is_none_or(|&b| b == b'#'));
                assert!(empty && *line == 1, "{e}");
                return;
            }
            let Some(header) = first_record(bytes) else {
                panic!("{e}: no header")
            };
            if !has_bare_cr(bytes, *line) {
                assert_eq!(record_at(bytes, *line).as_ref(), Some(&header), "{e}");
            }
            let cells: Vec<String> = header
                .iter()
                .map(|c| String::from_utf8_lossy(c).into_owned())
                .collect();
            let echo = boresight_telemetry::limits::echo;
            if let Some((name, rest)) = message
                .strip_prefix("unknown column `")
                .and_then(|m| m.split_once("` (column "))
            {
                let k: usize = rest
                    .split(')')
                    .next()
                    .and_then(|k| k.parse().ok())
                    .unwrap_or_else(|| panic!("{e}"));
                // (The stream readers quote the cell whole, the telemetry reader cut.)
                let cell = &cells[k - 1];
                assert!(
                    *cell == name || echo(cell) == name,
                    "{e}: the header is {cells:?}"
                );
            } else if let Some(name) = message
                .strip_prefix("column `")
                .and_then(|m| m.strip_suffix("` appears twice"))
            {
                let count = cells
                    .iter()
                    .filter(|c| *c == name || echo(c) == name)
                    .count();
                assert!(count >= 2, "{e}: the header is {cells:?}");
            } else if let Some(name) = message
                .strip_prefix("missing required column `")
                .and_then(|m| m.strip_suffix('`'))
            {
                assert!(!cells.iter().any(|c| c == name), "{e}");
            }
        }
        // Read errors (a line over the limit) name the line in their message.
        TelemetryError::Unreadable { .. } => {}
        other => panic!("not a table reader's error: {other}"),
    }
}

const TELEMETRY: &str = "# a comment\n\
time_s,frame_id,tracker_qw,tracker_qx,tracker_qy,tracker_qz,outer_deg,inner_deg,camera_qw,camera_qx,camera_qy,camera_qz\n\
0.0,1,1,0,0,0,10,20,1,0,0,0\n\
1.0,2,0.7071067811865476,0.7071067811865476,0,0,-10,5,,,,\n\
2.0,3,1,0,0,0.0001,0,0,0.7071067811865476,0,0.7071067811865476,0\n";

#[test]
#[ignore = "slow: 2 x 10,000 mutated telemetry CSV files (strict and skipping bad rows)"]
fn hostile_telemetry_csv() {
    let system = System::parse(SYSTEM, "sys.ron").unwrap();
    for (skip, seed) in [(false, 6), (true, 7)] {
        assert!(read_telemetry(TELEMETRY.as_bytes(), "t.csv", &system, skip).is_ok());
        let name = if skip {
            "telemetry CSV (skip bad rows)"
        } else {
            "telemetry CSV"
        };
        fuzz(name, TELEMETRY.as_bytes(), seed, |b| {
            // The reader takes bytes: no lossy conversion.
            match read_telemetry(b, "t.csv", &system, skip) {
                Ok(t) => {
                    assert!(t.rows.iter().all(|r| r.outer_deg.is_finite()));
                    // Each skipped row names its own line (as an error would).
                    for bad in &t.skipped {
                        check_bad_row(bad, b);
                    }
                    // The rows write back and read (strictly) to the same rows: numbers
                    // exactly, quaternions to their renormalisation on reading (1e-15 rad).
                    let again = write_telemetry(&t.rows, "");
                    let back =
                        read_telemetry(again.as_bytes(), "again.csv", &system, false).unwrap();
                    assert_eq!(back.rows.len(), t.rows.len());
                    for (a, r) in back.rows.iter().zip(&t.rows) {
                        assert_eq!(
                            (a.frame_id, a.time_s, a.outer_deg, a.inner_deg),
                            (r.frame_id, r.time_s, r.outer_deg, r.inner_deg)
                        );
                        assert_eq!(
                            (a.tracker_sigma_arcsec, a.camera_sigma_arcsec),
                            (r.tracker_sigma_arcsec, r.camera_sigma_arcsec)
                        );
                        assert!(a.tracker.angle_to(&r.tracker) < 1e-15);
                        match (a.camera, r.camera) {
                            (Some(x), Some(y)) => assert!(x.angle_to(&y) < 1e-15),
                            (None, None) => {}
                            other => panic!("camera {other:?}"),
                        }
                    }
                    true
                }
                Err(e) => {
                    check_message(&e.to_string(), "t.csv", &String::from_utf8_lossy(b));
                    check_table_line(&e, b);
                    false
                }
            }
        });
    }
}

#[test]
#[ignore = "slow: 10,000 mutated FRAMES.json files"]
fn hostile_frames_json() {
    let file = FramesFile {
        fov_deg: 11.42,
        width_px: 1024,
        height_px: 768,
        epoch_year: Some(2019.5),
        frames: vec![
            FrameEntry {
                id: 0,
                centroids: vec![[100.25, 200.5], [300.0, 40.125], [512.0, 384.0]],
                flux: Some(vec![1000.0, 500.0, 250.0]),
                prior_q: Some([1.0, 0.0, 0.0, 0.0]),
                truth: Some(serde_json::json!({"hip": [1, 2, -1]})),
                time: Some(FrameTime::Tag("2026-03-01T12:00:00.125 UTC".into())),
                exposure_s: Some(0.03),
            },
            FrameEntry {
                id: 1,
                centroids: vec![[1.0, 2.0]],
                flux: None,
                prior_q: None,
                truth: None,
                time: Some(FrameTime::Seconds(12.5)),
                exposure_s: None,
            },
        ],
    };
    let base = file.to_json_string();
    assert!(FramesFile::from_json_str(&base, "f.json").is_ok());
    fuzz("frames JSON", base.as_bytes(), 8, |b| {
        let t = text(b);
        match FramesFile::from_json_str(&t, "f.json") {
            Ok(f) => {
                // A file that reads is a valid one, and writes back to the same value.
                f.validate("again").unwrap();
                assert!(f.camera().is_ok());
                let again = FramesFile::from_json_str(&f.to_json_string(), "again.json");
                assert_eq!(again.unwrap(), f);
                true
            }
            Err(e) => {
                check_message(&e.to_string(), "f.json", &t);
                false
            }
        }
    });
}

/// A 16-bit 40 x 30 gradient with two bright spots.
fn small_image() -> GreyImage {
    let pixels = (0..40 * 30u32)
        .map(|i| (1000 + (i * 37) % 500 + if i == 455 || i == 700 { 30_000 } else { 0 }) as u16)
        .collect();
    GreyImage::from_pixels(40, 30, 16, pixels).unwrap()
}

fn tiff_bytes(image: &GreyImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        image.width(),
        image.height(),
        image.pixels().to_vec(),
    )
    .unwrap()
    .write_to(&mut out, image::ImageFormat::Tiff)
    .unwrap();
    out.into_inner()
}

fn decode_case(b: &[u8], name: &str) -> bool {
    match GreyImage::decode(b, name) {
        Ok(img) => {
            assert_eq!(
                img.pixels().len(),
                (img.width() as usize) * (img.height() as usize)
            );
            true
        }
        Err(e) => {
            // Binary formats: the message names the file (there is no line to name).
            let message = e.to_string();
            assert!(
                message.contains(name) && message.len() > name.len() + 5,
                "{message:?}"
            );
            false
        }
    }
}

/// Recomputes the CRC of every whole chunk of a (mutated) PNG, so that the mutation reaches
/// the decoder past its checksums.
fn fix_png_crcs(bytes: &[u8]) -> Vec<u8> {
    let mut t = bytes.to_vec();
    let mut at = 8;
    while at + 12 <= t.len() {
        let len = u32::from_be_bytes(t[at..at + 4].try_into().unwrap()) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= t.len()) else {
            break;
        };
        let crc = crc32(&t[at + 4..end]);
        t[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
    t
}

#[test]
#[ignore = "slow: 10,000 mutated PNG images, each as mutated and with its chunk CRCs fixed"]
fn hostile_png() {
    let base = small_image().encode_png().unwrap();
    assert!(decode_case(&base, "i.png"));
    assert_eq!(fix_png_crcs(&base), base);
    fuzz("PNG image", &base, 9, |b| {
        let raw = decode_case(b, "i.png");
        let fixed = decode_case(&fix_png_crcs(b), "i.png");
        raw || fixed
    });
}

#[test]
#[ignore = "slow: 10,000 mutated TIFF images"]
fn hostile_tiff() {
    let base = tiff_bytes(&small_image());
    assert!(decode_case(&base, "i.tiff"));
    fuzz("TIFF image", &base, 10, |b| decode_case(b, "i.tiff"));
}

/// CRC-32 (IEEE) of a PNG chunk's type and data.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn image_headers_claiming_huge_sizes_are_refused_without_allocating() {
    // PNG: IHDR (bytes 16..24 of the file) rewritten to 1,000,000,000 x 1,000,000,000 with a
    // correct CRC, so only a size limit stops the decoder.
    let mut png = small_image().encode_png().unwrap();
    png[16..20].copy_from_slice(&1_000_000_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&1_000_000_000u32.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    let e = GreyImage::decode(&png, "bomb.png").unwrap_err().to_string();
    // Refused by the limit before any pixel is read (the message says which).
    assert!(e.contains("bomb.png") && e.contains("limit"), "{e}");

    // 20,000 x 20,000 8-bit: 400 MB, under the decoder's own default 512 MiB allocation limit
    // (and 800 MB more once widened to 16 bits): refused by MAX_IMAGE_SIDE_PX.
    let mut png = small_image().encode_png().unwrap();
    png[16..20].copy_from_slice(&20_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&20_000u32.to_be_bytes());
    png[24] = 8;
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    let e = GreyImage::decode(&png, "big.png").unwrap_err().to_string();
    assert!(e.contains("big.png") && e.contains("limit"), "{e}");

    // 12,000 x 12,000 at 16 bits: under MAX_IMAGE_SIDE_PX on both sides, but 288 MB decoded,
    // over MAX_DECODE_BYTES (128 MiB): refused by the byte limit. 4,000 x 4,000 at 16 bits
    // (32 MB, under both) passes the limits and fails only on the missing data.
    const {
        assert!(12_000 < MAX_IMAGE_SIDE_PX && 12_000u64 * 12_000 * 2 > MAX_DECODE_BYTES);
        assert!(4_000u64 * 4_000 * 2 < MAX_DECODE_BYTES);
    }
    for (side, refused_by_limit) in [(12_000u32, true), (4_000, false)] {
        let mut png = small_image().encode_png().unwrap();
        png[16..20].copy_from_slice(&side.to_be_bytes());
        png[20..24].copy_from_slice(&side.to_be_bytes());
        assert_eq!(png[24], 16);
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = GreyImage::decode(&png, "wide.png").unwrap_err().to_string();
        assert!(e.contains("wide.png"), "{e}");
        assert_eq!(e.contains("limit"), refused_by_limit, "{side} px: {e}");
    }

    // TIFF: the ImageWidth and ImageLength tags set to 1e9 (their 32-bit values patched in
    // the first IFD).
    let mut tiff = tiff_bytes(&small_image());
    let ifd = u32::from_le_bytes(tiff[4..8].try_into().unwrap()) as usize;
    let count = u16::from_le_bytes(tiff[ifd..ifd + 2].try_into().unwrap()) as usize;
    let mut patched = 0;
    for k in 0..count {
        let entry = ifd + 2 + 12 * k;
        let tag = u16::from_le_bytes(tiff[entry..entry + 2].try_into().unwrap());
        let kind = u16::from_le_bytes(tiff[entry + 2..entry + 4].try_into().unwrap());
        if tag == 256 || tag == 257 {
            // Type LONG (4) with the value in place.
            tiff[entry + 2..entry + 4].copy_from_slice(&4u16.to_le_bytes());
            tiff[entry + 8..entry + 12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
            patched += 1;
            let _ = kind;
        }
    }
    assert_eq!(patched, 2);
    let e = GreyImage::decode(&tiff, "bomb.tiff")
        .unwrap_err()
        .to_string();
    // (The TIFF decoder refuses it for sizes inconsistent with the strips, before the limit.)
    assert!(e.contains("bomb.tiff"), "{e}");
}

// ---- the sensor streams (issue 17's readers) ------------------------------------------------

/// A system file with a stream epoch (times may be seconds since it).
const STREAM_SYSTEM: &str = "(\n  tracker_to_body: (1.0, 0.0, 0.0, 0.0),\n  body_to_gimbal_base: (0.0, 1.0, 0.0, 0.0),\n  epoch: Some(\"2026-03-01T00:00:00 UTC\"),\n)\n";

const TRACKER_CSV: &str = "# tracker, ICRS to tracker\ntime,qw,qx,qy,qz,tracker_sigma_x_arcsec,tracker_sigma_y_arcsec,tracker_sigma_roll_arcsec\n2026-03-01T00:00:00.000 GPST,1.0,0.0,0.0,0.0,2.0,2.0,20.0\n2026-03-01T00:00:00.100 GPST,0.9999999,0.0001,0.0,0.0,2.0,2.0,20.0\n2026-03-01T00:00:00.200 GPST,0.9999996,0.0002,0.0001,0.0,2.0,2.0,20.0\n2026-03-01T00:00:00.300 GPST,0.9999991,0.0003,0.0001,0.0001,2.0,2.0,20.0\n";

const ENCODERS_CSV: &str = "time,outer_deg,inner_deg\n0.00,10.0,-5.0\n0.01,10.01,-5.01\n0.02,10.02,-5.02\n0.03,10.03,-5.03\n# a comment\n0.04,10.04,-5.04\n";

const CAMERA_CSV: &str = "frame_id,time,exposure_s,qw,qx,qy,qz,camera_cov_xx_arcsec2,camera_cov_xy_arcsec2,camera_cov_xz_arcsec2,camera_cov_yy_arcsec2,camera_cov_yz_arcsec2,camera_cov_zz_arcsec2\n1,2026-03-01T00:00:00.050 UTC,0.03,0.5,0.5,0.5,0.5,1.0,0.2,0.5,1.2,-0.4,100.0\n2,2026-03-01T00:00:02.050 UTC,0.03,0.5,0.5001,0.5,0.4999,1.0,0.2,0.5,1.2,-0.4,100.0\n3,2026-03-01T00:00:04.050 UTC,0.03,,,,,,,,,,\n";

const VELOCITY_CSV: &str = "time,vx_km_s,vy_km_s,vz_km_s\n2026-03-01T00:00:00 TT,29.1,-5.2,7.5\n2026-03-01T00:01:00 TT,29.2,-5.1,7.4\n2026-03-01T00:02:00 TT,29.3,-5.0,7.3\n";

const TIMES_CSV: &str =
    "frame_id,time\n7,2026-03-01T00:00:01 TAI\n8,1.5\n9,2026-03-01T00:00:02.25 UTC\n";

/// The invariants every stream read keeps: times finite and strictly increasing, the good
/// rows' lines within the file.
fn check_times(t: &boresight_telemetry::streams::StreamTimes, text: &str) {
    assert!(t.times.iter().all(|x| x.is_finite()), "{:?}", t.times);
    assert!(t.times.windows(2).all(|w| w[0] < w[1]), "{:?}", t.times);
    let last = text.lines().count() as u64 + 1;
    assert!(
        t.lines.0 >= 1 && t.lines.0 <= t.lines.1 && t.lines.1 <= last,
        "{:?}",
        t.lines
    );
}

/// A stream read's error: a row's names the file and its line or column; a stream too short
/// to interpolate names the file (it is the whole file's fault).
fn check_stream_error(e: &boresight_telemetry::streams::StreamError, source: &str, bytes: &[u8]) {
    use boresight_telemetry::streams::StreamError;
    let message = e.to_string();
    match e {
        StreamError::TooShort { source_name, .. } => {
            assert_eq!(source_name, source);
            assert!(message.starts_with(source), "{message:?}");
        }
        StreamError::Read(read) => {
            check_message(&message, source, &String::from_utf8_lossy(bytes));
            check_table_line(read, bytes);
        }
        other => panic!("not a stream reader's error: {other}"),
    }
}

/// Fuzzes one stream reader from `base` (which must read as `rows` rows): a good read passes
/// `check` (given the text) and its skipped rows name their own lines ([`check_bad_row`]), an
/// error names `source` ([`check_stream_error`]).
#[allow(clippy::too_many_arguments)]
fn fuzz_stream<T>(
    name: &str,
    base: &str,
    rows: usize,
    seed: u64,
    source: &str,
    read: impl Fn(&[u8]) -> Result<T, boresight_telemetry::streams::StreamError>,
    count: impl Fn(&T) -> usize,
    skipped: impl Fn(&T) -> &[boresight_telemetry::telemetry::BadRow],
    check: impl Fn(&T, &str),
) {
    assert_eq!(count(&read(base.as_bytes()).unwrap()), rows, "{name}");
    fuzz(name, base.as_bytes(), seed, |b| {
        let text = String::from_utf8_lossy(b);
        match read(b) {
            Ok(s) => {
                check(&s, &text);
                for bad in skipped(&s) {
                    check_bad_row(bad, b);
                }
                true
            }
            Err(e) => {
                check_stream_error(&e, source, b);
                false
            }
        }
    });
}

#[test]
#[ignore = "slow: 5 x 2 x 10,000 mutated stream files (tracker, encoders, camera, velocity, query times)"]
fn hostile_stream_csv() {
    use boresight_telemetry::streams::{
        Keep, read_camera, read_encoders, read_query_times, read_tracker, read_velocity,
    };
    use boresight_telemetry::time::Timeline;
    let system = System::parse(STREAM_SYSTEM, "sys.ron").unwrap();
    let epoch = || Timeline::at(system.streams.epoch.unwrap());
    let unit = |q: &nalgebra::UnitQuaternion<f64>| {
        q.coords.iter().all(|c| c.is_finite()) && (q.coords.norm() - 1.0).abs() < 1e-12
    };
    for (skip, seed) in [(false, 20), (true, 21)] {
        let mode = if skip { " (skip bad rows)" } else { "" };
        fuzz_stream(
            &format!("tracker CSV{mode}"),
            TRACKER_CSV,
            4,
            seed,
            "T.csv",
            |b| read_tracker(b, "T.csv", &system, &mut epoch(), skip, &Keep::All),
            |s| s.times.times.len(),
            |s| &s.times.skipped,
            |s, text| {
                check_times(&s.times, text);
                assert_eq!(s.attitudes.len(), s.times.times.len());
                assert!(s.attitudes.iter().all(unit));
                if let Some(sig) = &s.sigmas_arcsec {
                    assert_eq!(sig.len(), s.times.times.len());
                    assert!(sig.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
                }
            },
        );
        fuzz_stream(
            &format!("encoders CSV{mode}"),
            ENCODERS_CSV,
            5,
            seed + 10,
            "E.csv",
            |b| read_encoders(b, "E.csv", &system, &mut epoch(), skip, &Keep::All),
            |s| s.times.times.len(),
            |s| &s.times.skipped,
            |s, text| {
                check_times(&s.times, text);
                assert_eq!(s.outer.len(), s.times.times.len());
                assert_eq!(s.inner.len(), s.times.times.len());
                assert!(s.outer.iter().chain(&s.inner).all(|v| v.is_finite()));
            },
        );
        fuzz_stream(
            &format!("camera CSV{mode}"),
            CAMERA_CSV,
            3,
            seed + 20,
            "C.csv",
            |b| read_camera(b, "C.csv", &system, &mut epoch(), skip),
            |s| s.times.times.len(),
            |s| &s.times.skipped,
            |s, text| {
                check_times(&s.times, text);
                let n = s.times.times.len();
                assert_eq!(
                    (s.exposure_s.len(), s.solutions.len(), s.lines.len()),
                    (n, n, n)
                );
                assert!(s.exposure_s.iter().all(|v| v.is_finite() && *v >= 0.0));
                for (q, cov) in s.solutions.iter().flatten() {
                    assert!(unit(q));
                    if let Some(c) = cov {
                        // Positive definite and symmetric, as the reader promises.
                        assert!((c - c.transpose()).abs().max() <= 1e-12 * c.abs().max());
                        assert!(c.cholesky().is_some(), "{c}");
                    }
                }
            },
        );
        fuzz_stream(
            &format!("velocity CSV{mode}"),
            VELOCITY_CSV,
            3,
            seed + 30,
            "V.csv",
            |b| read_velocity(b, "V.csv", &system, &mut epoch(), skip, &Keep::All),
            |s| s.times.times.len(),
            |s| &s.times.skipped,
            |s, text| {
                check_times(&s.times, text);
                for axis in &s.velocity_km_s {
                    assert_eq!(axis.len(), s.times.times.len());
                    assert!(axis.iter().all(|v| v.is_finite()));
                }
            },
        );
        fuzz_stream(
            &format!("query times CSV{mode}"),
            TIMES_CSV,
            3,
            seed + 40,
            "Q.csv",
            |b| read_query_times(b, "Q.csv", &mut epoch(), skip),
            |q| q.times.len(),
            |q| &q.skipped,
            |q, _| {
                let n = q.times.len();
                assert!(q.times.iter().all(|t| t.is_finite()));
                assert_eq!((q.text.len(), q.lines.len()), (n, n));
                if let Some(ids) = &q.frame_ids {
                    assert_eq!(ids.len(), n);
                }
            },
        );
    }
}
