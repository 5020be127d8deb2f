//! The bundled CSV format (`catalogs/hipparcos-v7.5.csv`): reading it and writing it.
//!
//! ```text
//! # boresight-catalog csv 1; epoch J2000.0
//! # ... free comment lines (sources, licences, columns, the command that made the file)
//! hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,parallax_mas,v_mag,b_v,source
//! 87937,269.45207511,4.69339088,-802.80,10362.54,548.31,9.54,1.570,hip2
//! 55203,169.54551900,31.52917000,,,,3.79,0.590,d3
//! ```
//!
//! The first line carries the epoch (a Julian year, TT). The three motion fields are all
//! present or all empty (empty: no known motion, the star keeps its direction); `b_v` may be
//! empty. RA is in `[0, 360)` and Dec in `[-90, 90]` degrees, ICRS.

use boresight_frames::UnitVector;

use crate::fields::{self, At, SeenHip};
use crate::{Catalog, CatalogError, Motion, Source, Star};

/// The bundled catalogue's text.
pub(crate) const BUNDLED_CSV: &str = include_str!("../../../catalogs/hipparcos-v7.5.csv");
/// Its name in error messages.
pub(crate) const BUNDLED_NAME: &str = "catalogs/hipparcos-v7.5.csv";

/// The first line's fixed start; the epoch follows it.
pub(crate) const MAGIC: &str = "# boresight-catalog csv 1; epoch J";
/// The column header line.
pub const HEADER: &str =
    "hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,parallax_mas,v_mag,b_v,source";
const NAMES: [&str; 9] = [
    "hip",
    "ra_deg",
    "dec_deg",
    "pm_ra_cosdec_mas_yr",
    "pm_dec_mas_yr",
    "parallax_mas",
    "v_mag",
    "b_v",
    "source",
];

pub(crate) fn parse(text: &str, file: &str) -> Result<Catalog, CatalogError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let (_, first) = lines.next().unwrap_or((1, ""));
    let epoch_year = first
        .strip_prefix(MAGIC)
        .and_then(|rest| rest.trim().parse::<f64>().ok())
        .filter(|e| e.is_finite())
        .ok_or_else(|| CatalogError::Header {
            file: file.to_owned(),
            line: 1,
            expected: "\"# boresight-catalog csv 1; epoch J<year>\"",
            found: first.to_owned(),
        })?;
    // Comment lines, then the column header.
    let mut header_seen = false;
    for (n, line) in lines.by_ref() {
        if line.starts_with('#') {
            continue;
        }
        if line.trim_end() != HEADER {
            return Err(CatalogError::Header {
                file: file.to_owned(),
                line: n,
                expected: "the column header line (see catalogs/README.md)",
                found: line.to_owned(),
            });
        }
        header_seen = true;
        break;
    }
    if !header_seen {
        return Err(CatalogError::Header {
            file: file.to_owned(),
            line: text.lines().count(),
            expected: "the column header line (see catalogs/README.md)",
            found: "end of file".to_owned(),
        });
    }
    let mut seen = SeenHip::default();
    let mut stars = Vec::with_capacity(text.len() / 64);
    for (n, line) in lines {
        let at = At { file, line: n };
        let line = line.trim_end();
        if line.is_empty() {
            return Err(at.field_error(
                "column 1".to_owned(),
                "hip",
                "a data line (blank lines are not allowed)",
                line,
            ));
        }
        let star = parse_row(at, line)?;
        seen.check(at, star.hip)?;
        stars.push(star);
    }
    Catalog::from_stars(stars, epoch_year)
}

fn parse_row(at: At<'_>, line: &str) -> Result<Star, CatalogError> {
    let mut f = [""; 9];
    let mut count = 0;
    for (i, part) in line.split(',').enumerate() {
        if i < 9 {
            f[i] = part;
        }
        count = i + 1;
    }
    if count != 9 {
        return Err(CatalogError::FieldCount {
            file: at.file.to_owned(),
            line: at.line,
            found: count,
            expected: 9,
            header: HEADER,
        });
    }
    let col = |i: usize| move || format!("column {}", i + 1);
    let hip = fields::hip(at, &col(0), NAMES[0], f[0])?;
    let ra = fields::number(at, &col(1), NAMES[1], "a number (degrees)", f[1])?;
    let ra = fields::check_ra_deg(at, &col(1), NAMES[1], f[1], ra)?;
    let dec = fields::number(at, &col(2), NAMES[2], "a number (degrees)", f[2])?;
    let dec = fields::check_dec_deg(at, &col(2), NAMES[2], f[2], dec)?;
    let motion = match (f[3].is_empty(), f[4].is_empty(), f[5].is_empty()) {
        (true, true, true) => None,
        (false, false, false) => Some(Motion::new(
            fields::number(at, &col(3), NAMES[3], "a number (mas/yr)", f[3])?,
            fields::number(at, &col(4), NAMES[4], "a number (mas/yr)", f[4])?,
            fields::number(at, &col(5), NAMES[5], "a number (mas)", f[5])?,
        )),
        _ => {
            let i = (3..6).find(|&i| f[i].is_empty()).unwrap_or(3);
            return Err(at.field_error(
                format!("column {}", i + 1),
                NAMES[i],
                "a number: the three motion fields are all given or all empty",
                f[i],
            ));
        }
    };
    let v_mag = fields::number(at, &col(6), NAMES[6], "a number (magnitude)", f[6])?;
    let b_v = if f[7].is_empty() {
        None
    } else {
        Some(fields::number(
            at,
            &col(7),
            NAMES[7],
            "a number or nothing",
            f[7],
        )?)
    };
    let source = Source::from_flag(f[8]).ok_or_else(|| {
        at.field_error(
            "column 9".to_owned(),
            NAMES[8],
            "one of hip2, d3, hip2hp, hipmain",
            f[8],
        )
    })?;
    Ok(Star {
        hip,
        direction: UnitVector::from_lon_lat(ra.to_radians(), dec.to_radians()),
        v_mag,
        b_v,
        motion,
        source,
    })
}

/// Degrees rounded to 1e-8 (36 microarcseconds, well under Hipparcos' errors), RA wrapped
/// into `[0, 360)` after rounding.
fn ra_dec_fields(star: &Star) -> (String, String) {
    let (ra, dec) = star.ra_dec_deg();
    let mut ra = (ra * 1e8).round() / 1e8;
    if ra >= 360.0 {
        ra -= 360.0;
    }
    (format!("{ra:.8}"), format!("{dec:.8}"))
}

/// Writes `catalog` in the bundled format: the first line with the epoch, `comments` (each
/// line prefixed with `# `), the header, one row per star in HIP order. Deterministic: the
/// same catalogue and comments give the same bytes.
pub fn write_bundled_csv(catalog: &Catalog, comments: &[String]) -> String {
    let mut out = String::with_capacity(catalog.len() * 72 + 4096);
    out.push_str(&format!("{MAGIC}{:.2}\n", catalog.epoch_year()));
    for c in comments {
        for line in c.lines() {
            if line.is_empty() {
                out.push_str("#\n");
            } else {
                out.push_str("# ");
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out.push_str(HEADER);
    out.push('\n');
    for s in catalog.stars() {
        let (ra, dec) = ra_dec_fields(s);
        let motion = match &s.motion {
            Some(m) => format!(
                "{:.2},{:.2},{:.2}",
                m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr, m.parallax_mas
            ),
            None => ",,".to_owned(),
        };
        let b_v = s.b_v.map(|b| format!("{b:.3}")).unwrap_or_default();
        out.push_str(&format!(
            "{},{ra},{dec},{motion},{:.2},{b_v},{}\n",
            s.hip,
            s.v_mag,
            s.source.flag()
        ));
    }
    out
}
