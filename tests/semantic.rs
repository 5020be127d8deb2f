//! Semantic fuzzing (issue 15, deliverable 7): well-formed files whose values are wrong in
//! meaning, for every reader beside the telemetry CSV (`crates/telemetry/tests/semantic.rs`) and
//! FRAMES.json frame times (`streams.rs`). Where the byte mutations of `hostile.rs` break the
//! syntax, these cases keep it: one value of a valid file, a *slot* (a number, or a tuple such as
//! a quaternion or a `(min, max)` range), is replaced by a value of the right type and the wrong
//! meaning:
//!
//! - NaN, +-inf, +-1e300, -0, 0, -1, 1e-320 (subnormal), 2^32, 1e20 in one component;
//! - the slot's documented limits and the nearest values beyond them (`Slot::edges`);
//! - the base value in degrees where radians are meant (x 57.3), the reverse, or negated;
//! - the components reversed: a `(min, max)` swapped, a scalar-first quaternion written
//!   scalar-last;
//! - the whole tuple scaled (a quaternion of norm 1 + 2e-6 or 1 + 5e-7, halved, doubled, negated);
//! - a random number in the slot's scale; or the base value unchanged (the control).
//!
//! The oracle is the format's documented rules, written here independently of the reader
//! (`Spec::rule`: the first slot, in file order, that breaks a rule). A case passes when the
//! reader refuses exactly the files the rules refuse, with a message that names the file and
//! the field at fault (or, for a syntax error the format detects, its line), in at most
//! [`MAX_MESSAGE`] bytes; and when every file it accepts reads back to the values written
//! (quaternions and axes, which the readers normalise, as directions to 1e-12).
//!
//! Each reader runs a fixed number of cases from a fixed seed (`ProptestConfig::rng_seed`), so a
//! run is repeatable; a failure prints the case's file text.

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod catalog;
mod cli_files;
mod config;
mod frames;
mod raw_catalog;
mod streams;
mod truth;

use std::ops::Range;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

/// The longest error message accepted (a message that echoes a whole file or a 10 kB cell
/// fails).
const MAX_MESSAGE: usize = 600;

/// How numbers are written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Syntax {
    /// RON: `NaN`, `inf`, `-inf` are floats.
    Ron,
    /// JSON: no literal for NaN or infinity (such a case is a syntax error).
    Json,
    /// CSV cells read with Rust's `f64` parser (`NaN`, `inf` read).
    Csv,
}

/// One value of a file that a case may replace: one or more numbers.
#[derive(Debug, Clone)]
struct Slot {
    /// What an error about this slot may name (a field, a column); the first is its label.
    names: Vec<&'static str>,
    /// Where the components stand in the base text.
    spans: Vec<Range<usize>>,
    /// The components as the base text writes them.
    base: Vec<f64>,
    /// 1-based line of the first component.
    line: usize,
    /// 1-based line of the last component (a JSON array may span lines).
    last_line: usize,
    /// Whether the slot holds integers (written without a fraction when integral).
    int: bool,
    /// The documented limits and the values just beyond them.
    edges: Vec<f64>,
    /// Whether the reader normalises the tuple (compared back as a direction, up to sign).
    unit: bool,
    /// The relative difference allowed between a value written and read (0: exact; a unit
    /// conversion on reading, degrees to radians and back, rounds).
    rel: f64,
    /// An angle read modulo this turn (degrees): compared so, to 1e-12 (a longitude of
    /// -43.2752 read as the right ascension 316.7248).
    modulo: Option<f64>,
}

impl Slot {
    /// Sets the documented edges.
    fn edges(mut self, edges: &[f64]) -> Self {
        self.edges = edges.to_vec();
        self
    }
    /// Marks the slot as integer.
    fn int(mut self) -> Self {
        self.int = true;
        self
    }
    /// Marks the slot as read normalised.
    fn unit(mut self) -> Self {
        self.unit = true;
        self
    }
    /// Allows a relative difference between written and read values.
    fn rel(mut self, rel: f64) -> Self {
        self.rel = rel;
        self
    }
    /// Marks the slot as an angle read modulo `turn`.
    fn modulo(mut self, turn: f64) -> Self {
        self.modulo = Some(turn);
        self
    }
    /// Adds a name an error may use for this slot.
    fn or_named(mut self, name: &'static str) -> Self {
        self.names.push(name);
        self
    }
}

fn line_at(text: &str, at: usize) -> usize {
    text[..at].matches('\n').count() + 1
}

/// The numbers (as spans) in `text` from `at` on, at most `n` of them.
fn numbers_from(text: &str, mut at: usize, n: usize) -> Vec<Range<usize>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    while out.len() < n && at < b.len() {
        let c = b[at];
        let starts = c.is_ascii_digit()
            || (c == b'-' && at + 1 < b.len() && (b[at + 1].is_ascii_digit() || b[at + 1] == b'.'));
        let inside_word = at > 0 && (b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_');
        if starts && !inside_word {
            let start = at;
            at += 1;
            while at < b.len()
                && (b[at].is_ascii_digit()
                    || b[at] == b'.'
                    || b[at] == b'e'
                    || b[at] == b'E'
                    || ((b[at] == b'-' || b[at] == b'+') && matches!(b[at - 1], b'e' | b'E')))
            {
                at += 1;
            }
            out.push(start..at);
        } else {
            at += 1;
        }
    }
    out
}

/// The slot of the `arity` numbers after the `occurrence`-th (from 0) `key:` (RON) or
/// `"key":` (JSON) of `text`.
fn key_slot(text: &str, key: &'static str, arity: usize, occurrence: usize) -> Slot {
    let mut from = 0;
    let mut found = None;
    let mut seen = 0;
    while let Some(i) = text[from..].find(key) {
        let start = from + i;
        let end = start + key.len();
        let before = text[..start].chars().next_back();
        let rest = text[end..].trim_start_matches('"').trim_start();
        let whole = before.is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        if whole && rest.starts_with(':') {
            if seen == occurrence {
                found = Some(end);
                break;
            }
            seen += 1;
        }
        from = end;
    }
    let end = found.unwrap_or_else(|| panic!("no `{key}` #{occurrence} in the base text"));
    let spans = numbers_from(text, end, arity);
    assert_eq!(spans.len(), arity, "{key}: {arity} numbers");
    slot(text, key, spans)
}

/// The slot of CSV cells `columns` of the record on 1-based `line`.
fn csv_slot(text: &str, line: usize, columns: Range<usize>, names: &[&'static str]) -> Slot {
    let start: usize = text
        .split_inclusive('\n')
        .take(line - 1)
        .map(str::len)
        .sum();
    let row = text[start..].lines().next().unwrap();
    let mut cells = Vec::new();
    let mut at = start;
    for cell in row.split(',') {
        cells.push(at..at + cell.len());
        at += cell.len() + 1;
    }
    let spans: Vec<Range<usize>> = cells[columns].to_vec();
    let mut s = slot(text, names[0], spans);
    s.names = names.to_vec();
    s
}

fn slot(text: &str, name: &'static str, spans: Vec<Range<usize>>) -> Slot {
    let base = spans
        .iter()
        .map(|r| text[r.clone()].parse::<f64>().unwrap())
        .collect();
    Slot {
        names: vec![name],
        line: line_at(text, spans[0].start),
        last_line: line_at(text, spans[spans.len() - 1].start),
        spans,
        base,
        int: false,
        edges: Vec::new(),
        unit: false,
        rel: 0.0,
        modulo: None,
    }
}

/// How one number is written.
fn format_number(v: f64, int: bool, syntax: Syntax) -> String {
    if syntax == Syntax::Json && !v.is_finite() {
        return if v.is_nan() {
            "NaN".into()
        } else if v > 0.0 {
            "Infinity".into()
        } else {
            "-Infinity".into()
        };
    }
    if int
        && v.is_finite()
        && v.fract() == 0.0
        && v.abs() < 1e21
        && !(v == 0.0 && v.is_sign_negative())
    {
        format!("{v:.0}")
    } else {
        format!("{v:?}")
    }
}

/// `base` with the slots' values replaced.
fn render(base: &str, slots: &[Slot], values: &[Vec<f64>], syntax: Syntax) -> String {
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    for (s, v) in slots.iter().zip(values) {
        for (span, x) in s.spans.iter().zip(v) {
            edits.push((span.clone(), format_number(*x, s.int, syntax)));
        }
    }
    edits.sort_by_key(|(r, _)| std::cmp::Reverse(r.start));
    let mut text = base.to_owned();
    for (r, t) in edits {
        text.replace_range(r, &t);
    }
    text
}

/// Values wrong in meaning for any number.
const POOL: &[f64] = &[
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    -0.0,
    0.0,
    -1.0,
    1e-320,
    4_294_967_296.0,
    1e20,
];

const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// One case: which slot, what kind of wrong value, which component, which pick, a random
/// number in [-1, 1].
type Draw = (usize, u8, usize, usize, f64);

/// The values of slot `s` after draw `d`.
fn wrong(s: &Slot, d: Draw) -> Vec<f64> {
    let (_, kind, comp, pick, r) = d;
    let mut v = s.base.clone();
    let n = v.len();
    let c = comp % n;
    let scale = s
        .edges
        .iter()
        .chain(&s.base)
        .map(|x| x.abs())
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max);
    match kind {
        0 => v[c] = POOL[pick % POOL.len()],
        1 if !s.edges.is_empty() => v[c] = s.edges[pick % s.edges.len()],
        1 => v[c] = POOL[pick % POOL.len()],
        2 => {
            v[c] = match pick % 3 {
                0 => v[c] * DEG_PER_RAD,
                1 => v[c] / DEG_PER_RAD,
                _ => -v[c],
            }
        }
        3 if n == 4 => v.rotate_left(1),
        3 => v.reverse(),
        4 => {
            let f = [1.0 + 2e-6, 1.0 + 5e-7, 0.5, 2.0, -1.0][pick % 5];
            for x in &mut v {
                *x *= f;
            }
        }
        5 => v[c] = (2.0 * r * scale * 1e3).round() / 1e3,
        _ => {}
    }
    v
}

/// A reader and its documented rules.
struct Spec<'a, T> {
    /// The file name given to the reader (an error must name it).
    source: &'static str,
    /// How numbers are written.
    syntax: Syntax,
    /// A valid file.
    base: String,
    /// The values a case may replace.
    slots: Vec<Slot>,
    /// The reader.
    read: &'a dyn Fn(&str) -> Result<T, String>,
    /// The first slot (index into `slots`) whose values break a documented rule, if any.
    rule: &'a dyn Fn(&[Vec<f64>]) -> Option<usize>,
    /// The values of slot `i` as read (in the file's units), to compare with those written;
    /// `None`: not compared.
    back: &'a dyn Fn(&T, usize) -> Option<Vec<f64>>,
}

/// What a run saw.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    /// Files read.
    valid: u32,
    /// Files refused.
    refused: u32,
}

fn same(written: &[f64], read: &[f64], unit: bool, rel: f64, modulo: Option<f64>) -> bool {
    if written.len() != read.len() {
        return false;
    }
    if let Some(turn) = modulo {
        return written.iter().zip(read).all(|(w, r)| {
            let d = (w - r).rem_euclid(turn);
            d.min(turn - d) <= 1e-12
        });
    }
    if unit {
        let n = written.iter().map(|x| x * x).sum::<f64>().sqrt();
        let m = read.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d = |sign: f64| {
            written
                .iter()
                .zip(read)
                .map(|(w, r)| (w / n - sign * r / m).abs())
                .fold(0.0, f64::max)
        };
        return d(1.0).min(d(-1.0)) <= 1e-12;
    }
    written
        .iter()
        .zip(read)
        // A subnormal loses digits in a unit conversion: 1e-300 absolute beside `rel`.
        .all(|(w, r)| w == r || (rel > 0.0 && (w - r).abs() <= rel * w.abs() + 1e-300))
}

/// Checks one case: `values` written over the base; `changed` the slot replaced.
fn check_case<T>(spec: &Spec<'_, T>, values: &[Vec<f64>]) -> Result<bool, TestCaseError> {
    let text = render(&spec.base, &spec.slots, values, spec.syntax);
    let expected = (spec.rule)(values);
    let json_nonfinite =
        spec.syntax == Syntax::Json && values.iter().flatten().any(|v| !v.is_finite());
    match ((spec.read)(&text), expected) {
        (Ok(t), None) => {
            prop_assert!(!json_nonfinite, "JSON with NaN read:\n{text}");
            for (i, (s, v)) in spec.slots.iter().zip(values).enumerate() {
                if let Some(back) = (spec.back)(&t, i) {
                    prop_assert!(
                        same(v, &back, s.unit, s.rel, s.modulo),
                        "{}: wrote {v:?}, read {back:?}\n{text}",
                        s.names[0]
                    );
                }
            }
            Ok(true)
        }
        (Ok(_), Some(bad)) => Err(TestCaseError::fail(format!(
            "{}: accepted {:?}, which the rules refuse:\n{text}",
            spec.slots[bad].names[0], values[bad]
        ))),
        (Err(message), expected) => {
            prop_assert!(
                expected.is_some() || json_nonfinite,
                "refused a file the rules accept: {message}\n{text}"
            );
            prop_assert!(message.contains(spec.source), "no file name: {message}");
            prop_assert!(
                message.len() <= MAX_MESSAGE,
                "{} bytes: {message}",
                message.len()
            );
            // The field at fault: the rules' (a JSON non-finite number is a syntax error at
            // its own slot).
            let at = match expected {
                Some(bad) => bad,
                None => values
                    .iter()
                    .position(|v| v.iter().any(|x| !x.is_finite()))
                    .unwrap_or(0),
            };
            let s = &spec.slots[at];
            let names_field = s.names.iter().any(|n| message.contains(n));
            let names_line = (s.line..=s.last_line).any(|l| {
                message.contains(&format!(":{l}:")) || message.contains(&format!("line {l}"))
            });
            // The field must be named; the line alone is enough only for what the format's
            // parser refuses before the reader sees a value (a JSON NaN, a negative or
            // fractional or too large integer).
            let syntax = values[at].iter().any(|x| {
                (spec.syntax == Syntax::Json && !x.is_finite())
                    || (s.int && !(u64_ok(*x) && *x <= 4_294_967_295.0))
            });
            prop_assert!(
                names_field || (syntax && names_line),
                "does not name {:?} (line {}): {message}\n{text}",
                s.names,
                s.line
            );
            Ok(false)
        }
    }
}

/// Runs `cases` seeded cases of `spec`; also checks the base file reads.
fn run<T>(name: &str, spec: &Spec<'_, T>, cases: u32, seed: u64) -> Tally {
    let base: Vec<Vec<f64>> = spec.slots.iter().map(|s| s.base.clone()).collect();
    assert_eq!((spec.rule)(&base), None, "{name}: the base breaks a rule");
    let mut runner = TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    });
    let tally = std::cell::Cell::new(Tally::default());
    let n = spec.slots.len();
    let strategy = (0..n, 0..7u8, 0..4usize, 0..64usize, -1.0..1.0f64);
    let result = runner.run(&strategy, |d: Draw| {
        let mut values = base.clone();
        values[d.0] = wrong(&spec.slots[d.0], d);
        let ok = check_case(spec, &values)?;
        let mut t = tally.get();
        if ok {
            t.valid += 1;
        } else {
            t.refused += 1;
        }
        tally.set(t);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    let t = tally.get();
    eprintln!(
        "{name}: {cases} cases, {} valid, {} refused",
        t.valid, t.refused
    );
    // Both outcomes must occur: a run that refuses everything (or nothing) checks little.
    assert!(t.valid > 0 && t.refused > 0, "{name}: {t:?}");
    t
}

/// Whether every component is finite.
fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Whether the quaternion has norm within `tol` of 1.
fn unit_within(v: &[f64], tol: f64) -> bool {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    finite(v) && (n - 1.0).abs() <= tol
}

/// The first index whose values fail `ok`.
fn first_bad(values: &[Vec<f64>], ok: impl Fn(usize, &[f64]) -> bool) -> Option<usize> {
    values.iter().enumerate().position(|(i, v)| !ok(i, v))
}

/// Whether `x` is written as an integer a `u64` field reads: integral, not negative (nor -0),
/// below 2^64.
fn u64_ok(x: f64) -> bool {
    x.is_finite() && x.fract() == 0.0 && !x.is_sign_negative() && x < 18_446_744_073_709_551_616.0
}
