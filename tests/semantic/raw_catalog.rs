//! The raw sources of `cargo xtask catalog build` (`xtask/src/catalog.rs`,
//! `catalog/src/hipparcos.rs`, `catalog/src/build.rs`): `hip2.dat` (CDS I/311) and
//! `hip_main.dat` (CDS I/239), fixed-width text read by byte ranges, and d3-celestial's
//! `stars.14.json`.
//!
//! A fixed-width file has no syntax beyond its byte layout, so a case writes one field's bytes
//! as the layout writes a value (`Fw.d`: right-aligned, `d` decimals, the point at byte
//! `last - d`; `I6`: digits) or, when the value does not fit, as Rust prints it (`NaN`,
//! `1e300`) or as `*` (Fortran's overflow); or blanks the field; or shifts one field, or the
//! whole line, by one byte. The oracle (`Layout::parse`, `hip2_line`, `hip_main_line`) reads the
//! text by the ReadMe layout and the documented rules, apart from the reader: a field is a
//! number only in its layout (a shifted column moves the point), within its documented range;
//! HIP is followed by its separator (a blank in `hip2.dat`, `|` in `hip_main.dat`), so that a
//! line shifted right is not read as another star. The reader must refuse exactly the files the
//! oracle refuses, at the first bad line, naming the file, that line and a field at fault, in
//! at most [`MAX_MESSAGE`](super::MAX_MESSAGE) bytes; and read every other file to the values
//! written: HIP, Plx, pmRA, pmDE, the magnitude and B-V exactly, the direction to 1e-15 per
//! component (the unit vector of the RA and Dec written), the skipped entries of `hip_main.dat`
//! by HIP and line.

// The edges are 2 pi and pi/2 rounded to the layouts' decimals, on purpose.
#![allow(clippy::approx_constant)]

use boresight_catalog::{
    Catalog, D3Star, Star, build_bundle, parse_d3_stars, parse_hip_main, parse_hip2,
    write_bundled_csv,
};
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

use super::{DEG_PER_RAD, MAX_MESSAGE, POOL, Spec, Syntax, finite, key_slot, run, u64_ok};
use crate::hostile::{HIP2, SIRIUS_MAIN, hip_main_line as main_line};

/// One field of a fixed-width layout, from its CDS ReadMe.
#[derive(Debug, Clone, Copy)]
struct Field {
    label: &'static str,
    /// 1-based bytes, inclusive.
    first: usize,
    last: usize,
    /// `Some(d)`: an `Fw.d` number; `None`: an `I6` HIP number.
    decimals: Option<usize>,
    /// The documented range; `open_max`: the maximum excluded (right ascension).
    range: (f64, f64),
    open_max: bool,
    /// Values at the range's limits and just beyond, as the layout writes them.
    edges: &'static [f64],
}

const fn f(
    label: &'static str,
    first: usize,
    last: usize,
    decimals: usize,
    range: (f64, f64),
    edges: &'static [f64],
) -> Field {
    Field {
        label,
        first,
        last,
        decimals: Some(decimals),
        range,
        open_max: false,
        edges,
    }
}

impl Field {
    fn width(&self) -> usize {
        self.last - self.first + 1
    }

    /// `v` written into the field: in the layout if it fits, else as Rust prints it, else
    /// `*` repeated.
    fn write(&self, v: f64) -> String {
        let w = self.width();
        let laid = match self.decimals {
            Some(d) if v.is_finite() => format!("{v:>w$.d$}"),
            None if v.is_finite() && v.fract() == 0.0 => format!("{v:>w$.0}"),
            _ => String::new(),
        };
        if !laid.is_empty() && laid.len() == w {
            return laid;
        }
        let plain = format!("{v:?}");
        if plain.len() <= w {
            format!("{plain:>w$}")
        } else {
            "*".repeat(w)
        }
    }

    /// The field's text on `line` (as bytes: a shifted field may cut nothing, the lines are
    /// ASCII).
    fn text<'a>(&self, line: &'a str) -> &'a str {
        &line[self.first - 1..self.last]
    }

    /// The oracle's reading: `Ok(None)` blank, `Ok(Some(v))` a number in the layout,
    /// `Err(())` anything else. The range is not checked here.
    fn parse(&self, line: &str) -> Result<Option<f64>, ()> {
        let t = self.text(line);
        if t.trim().is_empty() {
            return Ok(None);
        }
        let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
        match self.decimals {
            None => {
                let s = t.trim();
                if !s.is_empty() && digits(s) && s.len() <= 6 {
                    Ok(Some(s.parse::<f64>().map_err(|_| ())?))
                } else {
                    Err(())
                }
            }
            Some(d) => {
                let point = t.len() - d - 1;
                let (int, frac) = (&t[..point], &t[point + 1..]);
                let int = int.trim_start();
                let int = int
                    .strip_prefix('-')
                    .or_else(|| int.strip_prefix('+'))
                    .unwrap_or(int);
                let ok = t.as_bytes()[point] == b'.'
                    && digits(frac)
                    && digits(int)
                    && !(int.is_empty() && frac.is_empty());
                if !ok {
                    return Err(());
                }
                let v = t.trim().parse::<f64>().map_err(|_| ())?;
                if v.is_finite() { Ok(Some(v)) } else { Err(()) }
            }
        }
    }

    fn in_range(&self, v: f64) -> bool {
        let (lo, hi) = self.range;
        v >= lo && (v < hi || (!self.open_max && v == hi))
    }
}

const TAU: f64 = std::f64::consts::TAU;
const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

/// `hip2.dat`, the fields the reader reads (I/311 ReadMe).
const HIP2_FIELDS: [Field; 8] = [
    Field {
        label: "HIP",
        first: 1,
        last: 6,
        decimals: None,
        range: (1.0, 999_999.0),
        open_max: false,
        edges: &[0.0, 1.0, 999_999.0, 70_890.0, 32_349.0],
    },
    Field {
        open_max: true,
        ..f(
            "RArad",
            16,
            28,
            10,
            (0.0, TAU),
            &[0.0, 6.283_185_307_1, 6.283_185_307_2, -0.000_000_000_1],
        )
    },
    f(
        "DErad",
        30,
        42,
        10,
        (-HALF_PI, HALF_PI),
        &[
            1.570_796_326_7,
            1.570_796_326_8,
            -1.570_796_326_7,
            -1.570_796_326_8,
        ],
    ),
    f(
        "Plx",
        44,
        50,
        2,
        (-10_000.0, 10_000.0),
        &[9_999.99, -999.99, 768.07],
    ),
    f(
        "pmRA",
        52,
        59,
        2,
        (-100_000.0, 100_000.0),
        &[99_999.99, -9_999.99, 10_358.0],
    ),
    f(
        "pmDE",
        61,
        68,
        2,
        (-100_000.0, 100_000.0),
        &[99_999.99, -9_999.99],
    ),
    f(
        "Hpmag",
        130,
        136,
        4,
        (-30.0, 30.0),
        &[30.0, 30.000_1, 99.999_9, -9.999_9],
    ),
    f(
        "B-V",
        153,
        158,
        3,
        (-5.0, 10.0),
        &[10.0, 10.001, 99.999, -5.0, -5.001, -9.999],
    ),
];

/// `hip_main.dat`, the fields the reader reads (I/239 ReadMe), in file order.
const HIP_MAIN_FIELDS: [Field; 8] = [
    Field {
        label: "HIP",
        first: 9,
        last: 14,
        decimals: None,
        range: (1.0, 999_999.0),
        open_max: false,
        edges: &[0.0, 1.0, 999_999.0, 123.0, 55_203.0],
    },
    f(
        "Vmag",
        42,
        46,
        2,
        (-30.0, 30.0),
        &[30.0, 30.01, 99.99, -9.99, 7.5],
    ),
    Field {
        open_max: true,
        ..f(
            "RAdeg",
            52,
            63,
            8,
            (0.0, 360.0),
            &[0.0, 359.999_999_99, 360.0, -0.000_000_01, 6.283_185_31],
        )
    },
    f(
        "DEdeg",
        65,
        76,
        8,
        (-90.0, 90.0),
        &[90.0, 90.000_000_01, -90.0, -90.000_000_01],
    ),
    f(
        "Plx",
        80,
        86,
        2,
        (-10_000.0, 10_000.0),
        &[9_999.99, -999.99],
    ),
    f(
        "pmRA",
        88,
        95,
        2,
        (-100_000.0, 100_000.0),
        &[99_999.99, -9_999.99],
    ),
    f(
        "pmDE",
        97,
        104,
        2,
        (-100_000.0, 100_000.0),
        &[99_999.99, -9_999.99],
    ),
    f(
        "B-V",
        246,
        251,
        3,
        (-5.0, 10.0),
        &[10.0, 10.001, -5.0, -5.001],
    ),
];

/// What the oracle reads from one line.
#[derive(Debug, Clone, PartialEq)]
enum Entry {
    /// A star: HIP, RA and Dec in radians, (pmRA, pmDE, Plx), magnitude, B-V.
    Star {
        hip: u32,
        ra: f64,
        dec: f64,
        motion: Option<(f64, f64, f64)>,
        mag: f64,
        b_v: Option<f64>,
    },
    /// A `hip_main.dat` entry without astrometry or V: listed, not a star.
    Skipped { hip: u32 },
    /// Refused; an error may name any of these fields.
    Bad(Vec<&'static str>),
}

fn bad(fields: &[&Field]) -> Entry {
    Entry::Bad(fields.iter().map(|f| f.label).collect())
}

/// The HIP number and its separator (the byte after the field: `sep`).
fn hip_of(line: &str, f: &Field, sep: u8) -> Option<u32> {
    let v = f.parse(line).ok()??;
    let sep_ok = line.as_bytes().get(f.last) == Some(&sep);
    (sep_ok && f.in_range(v)).then_some(v as u32)
}

/// A `hip2.dat` line by the I/311 layout: every field required, within its range.
fn hip2_line(line: &str) -> Entry {
    let fs = &HIP2_FIELDS;
    if line.len() < 158 {
        return bad(&[&fs[7]]);
    }
    let Some(hip) = hip_of(line, &fs[0], b' ') else {
        return bad(&[&fs[0]]);
    };
    let mut v = [None; 8];
    let mut wrong = Vec::new();
    for (k, f) in fs.iter().enumerate().skip(1) {
        match f.parse(line) {
            Ok(Some(x)) if f.in_range(x) => v[k] = Some(x),
            // B-V may be blank (no colour).
            Ok(None) if f.label == "B-V" => {}
            _ => wrong.push(f),
        }
    }
    let v = v.map(|x| x.unwrap_or(f64::NAN));
    if !wrong.is_empty() {
        return bad(&wrong);
    }
    Entry::Star {
        hip,
        ra: v[1],
        dec: v[2],
        motion: Some((v[4], v[5], v[3])),
        mag: v[6],
        b_v: (!v[7].is_nan()).then_some(v[7]),
    }
}

/// A `hip_main.dat` line by the I/239 layout and the reader's documented rules: RAdeg or
/// DEdeg blank, or Vmag blank, lists the entry as skipped (the fields after that are not
/// read); Plx, pmRA and pmDE all given or all blank; B-V may be blank.
fn hip_main_line(line: &str) -> Entry {
    let [hip_f, v_f, ra_f, de_f, plx_f, pmra_f, pmde_f, bv_f] = &HIP_MAIN_FIELDS;
    if line.len() < 251 {
        return bad(&[bv_f]);
    }
    let Some(hip) = hip_of(line, hip_f, b'|') else {
        return bad(&[hip_f]);
    };
    let (ra, de) = (ra_f.parse(line), de_f.parse(line));
    let wrong: Vec<&Field> = [(ra_f, ra), (de_f, de)]
        .iter()
        .filter(|(_, r)| r.is_err())
        .map(|(f, _)| *f)
        .collect();
    if !wrong.is_empty() {
        return bad(&wrong);
    }
    let (Ok(Some(ra)), Ok(Some(de))) = (ra, de) else {
        return Entry::Skipped { hip };
    };
    let wrong: Vec<&Field> = [(ra_f, ra), (de_f, de)]
        .iter()
        .filter(|(f, v)| !f.in_range(*v))
        .map(|(f, _)| *f)
        .collect();
    if !wrong.is_empty() {
        return bad(&wrong);
    }
    let mag = match v_f.parse(line) {
        Err(()) => return bad(&[v_f]),
        Ok(None) => return Entry::Skipped { hip },
        Ok(Some(m)) if !v_f.in_range(m) => return bad(&[v_f]),
        Ok(Some(m)) => m,
    };
    let m: Vec<(&Field, Result<Option<f64>, ()>)> = [plx_f, pmra_f, pmde_f]
        .iter()
        .map(|f| (*f, f.parse(line)))
        .collect();
    let wrong: Vec<&Field> = m
        .iter()
        .filter(|(f, r)| match r {
            Err(()) => true,
            Ok(Some(v)) => !f.in_range(*v),
            Ok(None) => false,
        })
        .map(|(f, _)| *f)
        .collect();
    let values: Vec<Option<f64>> = m.iter().map(|(_, r)| r.ok().flatten()).collect();
    let given = values.iter().filter(|v| v.is_some()).count();
    if !wrong.is_empty() || given == 1 || given == 2 {
        let named = if wrong.is_empty() {
            vec![plx_f, pmra_f, pmde_f]
        } else {
            wrong
        };
        return bad(&named);
    }
    let motion = (given == 3).then(|| (values[1].unwrap(), values[2].unwrap(), values[0].unwrap()));
    let b_v = match bv_f.parse(line) {
        Err(()) => return bad(&[bv_f]),
        Ok(Some(b)) if !bv_f.in_range(b) => return bad(&[bv_f]),
        Ok(b) => b,
    };
    Entry::Star {
        hip,
        ra: ra.to_radians(),
        dec: de.to_radians(),
        motion,
        mag,
        b_v,
    }
}

/// What the oracle expects of a file: the stars and skipped entries with their lines, or an
/// error at a line naming one of some fields (`"appears again"` for a repeated HIP).
#[derive(Debug)]
enum Expected {
    Read(Vec<(usize, Entry)>),
    Refused(usize, Vec<&'static str>),
}

/// The whole file: the first bad line, else the entries. A repeated HIP is refused at its
/// second line (`hip2.dat` checks it after the line's fields, `hip_main.dat` before: either
/// message is accepted when the line also has a bad field).
fn expect(text: &str, read_line: fn(&str) -> Entry, hip_field: &Field, sep: u8) -> Expected {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let entry = read_line(line);
        let dup = hip_of(line, hip_field, sep).is_some_and(|h| !seen.insert(h));
        match entry {
            Entry::Bad(mut names) => {
                if dup {
                    names.push("appears again");
                }
                return Expected::Refused(i + 1, names);
            }
            _ if dup => return Expected::Refused(i + 1, vec!["appears again"]),
            e => out.push((i + 1, e)),
        }
    }
    Expected::Read(out)
}

/// A case: which line, which field, what kind of change, a pick, a random number in [-1, 1].
type RawDraw = (usize, usize, u8, usize, f64);

/// `base` after the draw.
fn mutate(base: &str, fields: &[Field], d: RawDraw) -> String {
    let (line_no, k, kind, pick, r) = d;
    let mut lines: Vec<String> = base.lines().map(str::to_owned).collect();
    let n = line_no % lines.len();
    let f = &fields[k % fields.len()];
    let line = &mut lines[n];
    let set = |line: &mut String, text: &str| line.replace_range(f.first - 1..f.last, text);
    let value = f.parse(line).ok().flatten().unwrap_or(1.0);
    match kind {
        0 => set(line, &f.write(POOL[pick % POOL.len()])),
        1 => set(line, &f.write(f.edges[pick % f.edges.len()])),
        2 => {
            let v = match pick % 6 {
                0 => value * DEG_PER_RAD,
                1 => value / DEG_PER_RAD,
                2 => value * 15.0,
                3 => value / 15.0,
                4 => value * 1000.0,
                _ => -value,
            };
            set(line, &f.write(v));
        }
        3 => set(line, &" ".repeat(f.width())),
        4 => {
            // The field's text one byte left (over the byte before it) or right (over the
            // byte after it); a field at byte 1 only right.
            let t = f.text(line).to_owned();
            if pick % 2 == 0 && f.first > 1 {
                line.replace_range(f.first - 2..f.last, &format!("{t} "));
            } else {
                line.replace_range(f.first - 1..f.last + 1, &format!(" {t}"));
            }
        }
        5 => {
            let scale = f
                .edges
                .iter()
                .map(|x| x.abs())
                .fold(value.abs().max(1.0), f64::max);
            set(line, &f.write(2.0 * r * scale));
        }
        6 => {
            // The whole line shifted by one byte.
            if pick % 2 == 0 {
                line.insert(0, ' ');
            } else {
                line.remove(0);
            }
        }
        _ => {}
    }
    lines.join("\n") + "\n"
}

/// What a reader returned: the catalogue and the `(hip, line)` of the skipped entries.
type Read = Result<(Catalog, Vec<(u32, usize)>), String>;

/// The stars and skipped entries a reader returned, by line where it knows them.
struct Got<'a> {
    catalog: &'a Catalog,
    /// `(hip, line)` of the skipped entries.
    skipped: Vec<(u32, usize)>,
}

fn check_star(s: &Star, e: &Entry, text: &str) -> Result<(), TestCaseError> {
    let Entry::Star {
        ra,
        dec,
        motion,
        mag,
        b_v,
        ..
    } = e
    else {
        unreachable!()
    };
    let want = [dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin()];
    let got = s.direction.to_array();
    let off = want
        .iter()
        .zip(got)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    proptest::prop_assert!(
        off <= 1e-15,
        "HIP {}: direction off by {off}\n{text}",
        s.hip
    );
    let m = s
        .motion
        .map(|m| (m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr, m.parallax_mas));
    proptest::prop_assert_eq!(m, *motion, "HIP {}\n{}", s.hip, text);
    proptest::prop_assert_eq!((s.v_mag, s.b_v), (*mag, *b_v), "HIP {}\n{}", s.hip, text);
    Ok(())
}

/// One case of a fixed-width reader against the oracle.
fn check_fixed(
    name: &str,
    text: &str,
    expected: &Expected,
    got: Result<Got<'_>, String>,
) -> Result<bool, TestCaseError> {
    match (expected, got) {
        (Expected::Read(entries), Ok(g)) => {
            let stars: Vec<&(usize, Entry)> = entries
                .iter()
                .filter(|(_, e)| matches!(e, Entry::Star { .. }))
                .collect();
            proptest::prop_assert_eq!(g.catalog.len(), stars.len(), "{}", text);
            for (_, e) in &stars {
                let Entry::Star { hip, .. } = e else {
                    unreachable!()
                };
                let s = g.catalog.star(*hip);
                proptest::prop_assert!(s.is_some(), "HIP {hip} not read\n{text}");
                check_star(s.unwrap(), e, text)?;
            }
            let skipped: Vec<(u32, usize)> = entries
                .iter()
                .filter_map(|(l, e)| match e {
                    Entry::Skipped { hip } => Some((*hip, *l)),
                    _ => None,
                })
                .collect();
            proptest::prop_assert_eq!(g.skipped, skipped, "{}", text);
            Ok(true)
        }
        (Expected::Read(_), Err(m)) => Err(TestCaseError::fail(format!(
            "{name}: refused a file the layout accepts: {m}\n{text}"
        ))),
        (Expected::Refused(line, names), Ok(_)) => Err(TestCaseError::fail(format!(
            "{name}: read a file whose line {line} is bad ({names:?}):\n{text}"
        ))),
        (Expected::Refused(line, names), Err(m)) => {
            proptest::prop_assert!(
                m.contains(&format!("{name}:{line}:")),
                "not at {name}:{line}: {m}\n{text}"
            );
            proptest::prop_assert!(m.len() <= MAX_MESSAGE, "{} bytes: {m}", m.len());
            proptest::prop_assert!(
                names.iter().any(|n| m.contains(n)),
                "names none of {names:?}: {m}\n{text}"
            );
            Ok(false)
        }
    }
}

/// Runs `cases` seeded cases of a fixed-width reader.
fn run_fixed(
    name: &'static str,
    base: &str,
    fields: &[Field],
    oracle: &dyn Fn(&str) -> Expected,
    read: &dyn Fn(&str) -> Read,
    cases: u32,
    seed: u64,
) {
    assert!(
        matches!(oracle(base), Expected::Read(_)),
        "{name}: the base is bad"
    );
    let mut runner = TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    });
    let tally = std::cell::Cell::new((0u32, 0u32));
    let strategy = (0..8usize, 0..fields.len(), 0..8u8, 0..64usize, -1.0..1.0f64);
    let result = runner.run(&strategy, |d: RawDraw| {
        let text = mutate(base, fields, d);
        let expected = oracle(&text);
        let got = read(&text);
        let got = match &got {
            Ok((catalog, skipped)) => Ok(Got {
                catalog,
                skipped: skipped.clone(),
            }),
            Err(m) => Err(m.clone()),
        };
        let ok = check_fixed(name, &text, &expected, got)?;
        let (v, r) = tally.get();
        tally.set(if ok { (v + 1, r) } else { (v, r + 1) });
        Ok(())
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    let (valid, refused) = tally.get();
    eprintln!("{name}: {cases} cases, {valid} valid, {refused} refused");
    assert!(
        valid > 0 && refused > 0,
        "{name}: {valid} valid, {refused} refused"
    );
}

/// `hip2.dat`: HIP 1 to 999,999 followed by a blank, RArad in [0, 2 pi), DErad in
/// [-pi/2, pi/2] (radians: degrees or hours beyond that are refused, within it they are read
/// as radians, as the layout says), Plx within +-10,000 mas, pmRA and pmDE within +-100,000
/// mas/yr, Hpmag in [-30, 30], B-V in [-5, 10] or blank, each in its `Fw.d` layout; HIP
/// numbers distinct.
#[test]
fn hip2_lines_of_wrong_meaning_are_refused_by_line_and_field_or_read_exactly() {
    let oracle = |t: &str| expect(t, hip2_line, &HIP2_FIELDS[0], b' ');
    let read = |t: &str| {
        parse_hip2(t, "hip2.dat")
            .map(|c| (c, Vec::new()))
            .map_err(|e| e.to_string())
    };
    run_fixed("hip2.dat", HIP2, &HIP2_FIELDS, &oracle, &read, 1500, 7501);
}

/// The `hip_main.dat` base: Sirius, an entry without astrometry (skipped), a star without
/// motion or B-V.
fn hip_main_base() -> String {
    let sirius = main_line(&SIRIUS_MAIN);
    let faint = main_line(&[(9, "   123"), (42, " 9.50")]);
    let still = main_line(&[
        (9, " 55203"),
        (42, " 3.79"),
        (52, "169.54680000"),
        (65, "+31.53080000"),
    ]);
    format!("{sirius}\n{faint}\n{still}\n")
}

/// `hip_main.dat`: HIP as in `hip2.dat` but followed by `|`, Vmag in [-30, 30] or blank
/// (skipped), RAdeg in [0, 360) and DEdeg in [-90, 90] or either blank (skipped), Plx, pmRA,
/// pmDE all given (within +-10,000 mas and +-100,000 mas/yr) or all blank, B-V in [-5, 10] or
/// blank.
#[test]
fn hip_main_lines_of_wrong_meaning_are_refused_by_line_and_field_or_read_exactly() {
    let oracle = |t: &str| expect(t, hip_main_line, &HIP_MAIN_FIELDS[0], b'|');
    let read = |t: &str| {
        parse_hip_main(t, "hip_main.dat")
            .map(|l| {
                let skipped = l.skipped.iter().map(|s| (s.hip, s.line)).collect();
                (l.catalog, skipped)
            })
            .map_err(|e| e.to_string())
    };
    let base = hip_main_base();
    run_fixed(
        "hip_main.dat",
        &base,
        &HIP_MAIN_FIELDS,
        &oracle,
        &read,
        1500,
        7502,
    );
}

const D3: &str = r#"{"type":"FeatureCollection","features":[
{"type":"Feature","id":1,"properties":{"mag":9.1,"bv":"0.482"},"geometry":{"type":"Point","coordinates":[0.0009,1.089]}},
{"type":"Feature","id":32349,"properties":{"mag":-1.44,"bv":"0.009"},"geometry":{"type":"Point","coordinates":[101.2872,-16.7161]}},
{"type":"Feature","id":104214,"properties":{"mag":5.2,"bv":"1.069"},"geometry":{"type":"Point","coordinates":[-43.2752,38.7494]}}
]}
"#;

/// d3-celestial's `stars.14.json` (`parse_d3_stars`): `id` an integer HIP number from 1 to
/// 999,999, distinct; `properties.mag` (V) in [-30, 30]; `properties.bv` a number in a string,
/// in [-5, 10]; `geometry.coordinates` `[lon, lat]` in degrees, lon in [-180, 360] (RA, read
/// modulo 360: compared so, to 1e-12 degree), lat in [-90, 90]. Every file read is also built
/// into a bundle with the three `hip2.dat` lines of `hostile.rs` (`build_bundle`, V <= 7.5):
/// the star count must be the stars of both to V 7.5, and the bundle must read back
/// (`parse_bundled_csv`) to the same count, each d3-only star at its d3 position to 1e-8
/// degree (the file's rounding).
#[test]
fn d3_features_of_wrong_meaning_are_refused_by_feature_and_field_or_built_exactly() {
    let t = D3;
    let mut slots = Vec::new();
    for k in 0..3 {
        let coords = key_slot(t, "coordinates", 2, k);
        let mut lon = coords.clone();
        lon.spans.truncate(1);
        lon.base.truncate(1);
        let mut lat = coords;
        lat.spans.remove(0);
        lat.base.remove(0);
        slots.push(key_slot(t, "id", 1, k).int().or_named("HIP").edges(&[
            0.0,
            1.0,
            999_999.0,
            1_000_000.0,
            32_349.0,
            104_214.0,
        ]));
        slots.push(key_slot(t, "mag", 1, k).edges(&[30.0, 30.000_1, -30.0, -30.000_1, 7.5, 7.51]));
        slots.push(key_slot(t, "bv", 1, k).edges(&[10.0, 10.000_1, -5.0, -5.000_1]));
        slots.push(lon.modulo(360.0).edges(&[
            -180.0,
            -180.000_001,
            360.0,
            360.000_001,
            359.999_9,
            6.283_185_307_179_586,
        ]));
        slots.push(lat.edges(&[
            90.0,
            90.000_001,
            -90.0,
            -90.000_001,
            1.570_796_326_794_896_6,
        ]));
    }
    let rule = |v: &[Vec<f64>]| {
        super::first_bad(v, |i, x| {
            let x = x[0];
            match i % 5 {
                0 => {
                    u64_ok(x)
                        && (1.0..=999_999.0).contains(&x)
                        && (0..i / 5).all(|r| v[r * 5][0] != x)
                }
                1 => (-30.0..=30.0).contains(&x),
                2 => finite(&[x]) && (-5.0..=10.0).contains(&x),
                3 => (-180.0..=360.0).contains(&x),
                _ => (-90.0..=90.0).contains(&x),
            }
        })
    };
    let hip2 = parse_hip2(HIP2, "hip2.dat").unwrap();
    let read = |text: &str| {
        let d3 = parse_d3_stars(text, "stars.json").map_err(|e| e.to_string())?;
        check_build(&hip2, &d3, text);
        Ok(d3)
    };
    let back = |d3: &Vec<D3Star>, i: usize| {
        let s = &d3[i / 5];
        Some(match i % 5 {
            0 => vec![f64::from(s.hip)],
            1 => vec![s.v_mag],
            2 => vec![s.b_v?],
            3 => vec![s.ra_deg],
            _ => vec![s.dec_deg],
        })
    };
    let spec = Spec {
        source: "stars.json",
        syntax: Syntax::Json,
        base: t.to_owned(),
        slots,
        read: &read,
        rule: &rule,
        back: &back,
    };
    run("d3 stars JSON", &spec, 1500, 7503);
}

/// The bundle of `hip2` and `d3` to V 7.5 against the inputs (a failure panics: the case
/// fails with the text).
fn check_build(hip2: &Catalog, d3: &[D3Star], text: &str) {
    let b = build_bundle(hip2, d3, 7.5).unwrap_or_else(|e| panic!("build: {e}\n{text}"));
    let from_hip2 = d3
        .iter()
        .filter(|d| hip2.star(d.hip).is_some() && d.v_mag <= 7.5)
        .count();
    let d3_only: Vec<&D3Star> = d3
        .iter()
        .filter(|d| hip2.star(d.hip).is_none() && d.v_mag <= 7.5)
        .collect();
    assert_eq!(b.from_hip2, from_hip2, "{text}");
    assert_eq!(b.catalog.len(), from_hip2 + d3_only.len(), "{text}");
    let csv = write_bundled_csv(&b.catalog, &b.header_comments("hip2.dat", "stars.json"));
    let back = Catalog::parse_bundled_csv(&csv, "built.csv")
        .unwrap_or_else(|e| panic!("the bundle does not read back: {e}\n{text}"));
    assert_eq!(back.len(), b.catalog.len(), "{text}");
    for d in d3_only {
        let s = back
            .star(d.hip)
            .unwrap_or_else(|| panic!("HIP {} lost\n{text}", d.hip));
        let (ra, dec) = s.ra_dec_deg();
        let dra = (ra - d.ra_deg).rem_euclid(360.0);
        let dra = dra.min(360.0 - dra) * d.dec_deg.to_radians().cos();
        assert!(
            dra.abs() <= 1e-8 && (dec - d.dec_deg).abs() <= 1e-8,
            "HIP {}: ({ra}, {dec}) for ({}, {})\n{text}",
            d.hip,
            d.ra_deg,
            d.dec_deg
        );
        // V is written to 0.01.
        assert!((s.v_mag - d.v_mag).abs() <= 0.005 + 1e-12, "{text}");
    }
}
