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

use crate::fields::{
    self, At, BV_EXPECTED, BV_RANGE, PARALLAX_EXPECTED, PARALLAX_RANGE_MAS, PM_EXPECTED,
    PM_RANGE_MAS_YR, SeenHip, V_EXPECTED, V_RANGE,
};
use crate::{Catalog, CatalogError, Motion, Source, Star};

/// The bundled catalogue's text.
pub(crate) const BUNDLED_CSV: &str = include_str!("../../../catalogs/hipparcos-v7.5.csv");
/// Its name in error messages.
pub(crate) const BUNDLED_NAME: &str = "catalogs/hipparcos-v7.5.csv";
/// The V magnitude to which the bundled catalogue is complete (its header: "Hipparcos stars to
/// Johnson V 7.5"; `cargo xtask catalog build` cuts there).
pub(crate) const BUNDLED_COMPLETE_TO_V: f64 = 7.5;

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
    let mut seen: Option<SeenHip> = None;
    let mut data_lines: Vec<usize> = Vec::with_capacity(text.len() / 64);
    let mut stars: Vec<Star> = Vec::with_capacity(text.len() / 64);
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
        // The bundled file is in ascending HIP order: then no HIP can repeat, and the hash
        // of seen numbers is needed only from the first line out of order.
        match (&mut seen, stars.last()) {
            (None, Some(prev)) if star.hip <= prev.hip => {
                let mut all = SeenHip::default();
                for (i, s) in stars.iter().enumerate() {
                    all.check(
                        At {
                            file,
                            line: data_lines[i],
                        },
                        s.hip,
                    )?;
                }
                all.check(at, star.hip)?;
                seen = Some(all);
            }
            (Some(all), _) => all.check(at, star.hip)?,
            _ => {}
        }
        data_lines.push(n);
        stars.push(star);
    }
    if seen.is_none() {
        return Ok(Catalog::from_sorted_unique(stars, epoch_year));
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
        (false, false, false) => {
            let within = |i: usize, range, expected| {
                let v = fields::number(at, &col(i), NAMES[i], expected, f[i])?;
                fields::check_within(at, &col(i), NAMES[i], f[i], v, range, expected)
            };
            Some(Motion::new(
                within(3, PM_RANGE_MAS_YR, PM_EXPECTED)?,
                within(4, PM_RANGE_MAS_YR, PM_EXPECTED)?,
                within(5, PARALLAX_RANGE_MAS, PARALLAX_EXPECTED)?,
            ))
        }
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
    let v_mag = fields::number(at, &col(6), NAMES[6], V_EXPECTED, f[6])?;
    let v_mag = fields::check_within(at, &col(6), NAMES[6], f[6], v_mag, V_RANGE, V_EXPECTED)?;
    let b_v = if f[7].is_empty() {
        None
    } else {
        let b_v = fields::number(at, &col(7), NAMES[7], BV_EXPECTED, f[7])?;
        Some(fields::check_within(
            at,
            &col(7),
            NAMES[7],
            f[7],
            b_v,
            BV_RANGE,
            BV_EXPECTED,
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

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "# boresight-catalog csv 1; epoch J2000.00\n# a comment\nhip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,parallax_mas,v_mag,b_v,source\n32349,101.28715539,-16.71611582,-546.01,-1223.07,379.21,-1.44,0.009,hip2\n55203,169.54680000,31.53080000,,,,3.79,0.606,d3\n";

    fn with_row(row: &str) -> String {
        format!("{GOOD}{row}\n")
    }

    #[test]
    fn bundled_catalogue_is_what_its_header_says() {
        let cat = Catalog::bundled().expect("bundled catalogue parses");
        // The header's own count line (written by the build from the same data).
        let claimed: usize = BUNDLED_CSV
            .lines()
            .nth(1)
            .and_then(|l| l.split(": ").nth(1))
            .and_then(|l| l.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("count in header line 2");
        assert_eq!(cat.len(), claimed);
        assert_eq!(cat.epoch_year(), 2000.0);
        assert!(cat.stars().windows(2).all(|w| w[0].hip < w[1].hip));
        // The completeness the catalogue claims is the header's limit ("... to Johnson V
        // 7.5: ..."), no star is fainter, and it follows a magnitude filter down.
        let header_limit: f64 = BUNDLED_CSV
            .lines()
            .nth(1)
            .and_then(|l| l.split("Johnson V ").nth(1))
            .and_then(|l| l.split(':').next())
            .and_then(|v| v.parse().ok())
            .expect("limit in header line 2");
        assert_eq!(cat.complete_to_v(), Some(header_limit));
        assert!(cat.stars().iter().all(|s| s.v_mag <= header_limit));
        assert_eq!(cat.filter_magnitude(6.5).complete_to_v(), Some(6.5));
        assert_eq!(
            cat.filter_magnitude(9.0).complete_to_v(),
            Some(header_limit)
        );
        assert_eq!(cat.propagate_to(2025.0).complete_to_v(), Some(header_limit));
        for s in cat.stars() {
            match s.source {
                Source::Hip2 => assert!(s.motion.is_some(), "HIP {}", s.hip),
                Source::D3Only => assert!(s.motion.is_none(), "HIP {}", s.hip),
                other => panic!("HIP {}: unexpected source {other:?}", s.hip),
            }
        }
        // xi UMa (HIP 55203, V 3.79) is missing from hip2.dat and must come from d3.
        let xi_uma = cat.star(55203).expect("xi UMa present");
        assert_eq!(xi_uma.source, Source::D3Only);
        assert!((xi_uma.v_mag - 3.79).abs() < 1e-9);
        // Sirius: V -1.44 (Hipparcos), at J2000 (101.2872, -16.7161) to 1" (SIMBAD gives
        // 06 45 08.917 -16 42 58.02, i.e. 101.287155 -16.716117).
        let sirius = cat.star(32349).expect("Sirius");
        let (ra, dec) = sirius.ra_dec_deg();
        assert!((ra - 101.287155).abs() * 3600.0 * dec.to_radians().cos() < 1.0);
        assert!((dec + 16.716117).abs() * 3600.0 < 1.0);
    }

    #[test]
    fn bundled_high_proper_motion_stars_match_d3_celestial_j2000() {
        // The bundle's J2000 positions were propagated from hip2.dat's J1991.25 ones at build
        // time; d3-celestial's J2000 positions (testdata, rounded to 1e-4 deg) are an
        // independent derivation from the 1997 catalogue. 0.5" covers the rounding (0.25")
        // and the 1997-vs-2007 astrometry; these stars move 42" to 62" in the 8.75 years, so
        // unpropagated positions would fail.
        let cat = Catalog::bundled().expect("bundled");
        let mut checked = 0;
        for &(hip, ra, dec) in crate::testdata::D3_J2000 {
            let Some(star) = cat.star(hip) else { continue };
            let d3 = UnitVector::from_lon_lat(ra.to_radians(), dec.to_radians());
            let err = star.direction.angle_to(&d3) * boresight_frames::ARCSEC_PER_RAD;
            assert!(err < 0.5, "HIP {hip}: {err:.3} arcsec");
            checked += 1;
        }
        // 61 Cyg A, Groombridge 1830, Lacaille 9352 and Lalande 21185 are brighter than 7.5.
        assert_eq!(checked, 4);
    }

    #[test]
    fn writing_what_was_read_gives_the_same_bytes() {
        let cat = Catalog::bundled().expect("bundled catalogue parses");
        let comments: Vec<String> = BUNDLED_CSV
            .lines()
            .skip(1)
            .take_while(|l| l.starts_with('#'))
            .map(|l| {
                l.strip_prefix("# ")
                    .unwrap_or(l.trim_start_matches('#'))
                    .to_owned()
            })
            .collect();
        // Parsing rounds nothing that the writer wrote (8 decimals of degrees survive the
        // round trip through sin/cos/atan2, ~1e-14 deg), so the text is reproduced exactly.
        assert!(write_bundled_csv(&cat, &comments) == BUNDLED_CSV);
    }

    #[test]
    fn good_text_parses() {
        let cat = Catalog::parse_bundled_csv(GOOD, "good.csv").expect("parses");
        assert_eq!(cat.len(), 2);
        let sirius = cat.star(32349).expect("Sirius");
        assert_eq!(sirius.b_v, Some(0.009));
        let m = sirius.motion.expect("motion");
        assert_eq!(
            (m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr, m.parallax_mas),
            (-546.01, -1223.07, 379.21)
        );
        assert!(cat.star(55203).expect("xi UMa").motion.is_none());
    }

    #[test]
    fn short_line_is_refused_with_its_line() {
        let err =
            Catalog::parse_bundled_csv(&with_row("1,2.0,3.0"), "short.csv").expect_err("short");
        assert_eq!(
            err,
            CatalogError::FieldCount {
                file: "short.csv".into(),
                line: 6,
                found: 3,
                expected: 9,
                header: HEADER
            }
        );
    }

    #[track_caller]
    fn check_field_error(row: &str, column: &str, field: &str) {
        let err = Catalog::parse_bundled_csv(&with_row(row), "bad.csv").expect_err("refused");
        match &err {
            CatalogError::Field {
                file,
                line,
                column: c,
                field: f,
                ..
            } => {
                assert_eq!(
                    (file.as_str(), *line, c.as_str(), *f),
                    ("bad.csv", 6, column, field),
                    "{err}"
                );
            }
            other => panic!("expected a field error, got {other:?}"),
        }
        // The message names the file, line and field.
        let msg = err.to_string();
        assert!(
            msg.starts_with("bad.csv:6: ") && msg.contains(field),
            "{msg}"
        );
    }

    #[test]
    fn bad_fields_are_refused_with_file_line_and_column() {
        check_field_error("7,abc,3.0,1,1,1,5.0,0.1,hip2", "column 2", "ra_deg");
        check_field_error("7,360.0,3.0,1,1,1,5.0,0.1,hip2", "column 2", "ra_deg");
        check_field_error("7,-0.5,3.0,1,1,1,5.0,0.1,hip2", "column 2", "ra_deg");
        check_field_error("7,10.0,90.5,1,1,1,5.0,0.1,hip2", "column 3", "dec_deg");
        check_field_error("7,10.0,-91,1,1,1,5.0,0.1,hip2", "column 3", "dec_deg");
        check_field_error("7,10.0,3.0,1,,1,5.0,0.1,hip2", "column 5", "pm_dec_mas_yr");
        check_field_error("7,10.0,3.0,1,1,1,NaN,0.1,hip2", "column 7", "v_mag");
        check_field_error("7,10.0,3.0,1,1,1,5.0,0.1,tycho", "column 9", "source");
        check_field_error("x7,10.0,3.0,1,1,1,5.0,0.1,hip2", "column 1", "hip");
    }

    #[test]
    fn duplicate_hip_is_refused_naming_both_lines() {
        let err = Catalog::parse_bundled_csv(&with_row("32349,1.0,2.0,,,,5.0,,d3"), "dup.csv")
            .expect_err("duplicate");
        assert_eq!(
            err,
            CatalogError::DuplicateHip {
                file: "dup.csv".into(),
                line: 6,
                hip: 32349,
                first_line: 4
            }
        );
    }

    #[test]
    fn rows_out_of_order_are_accepted_and_duplicates_still_found() {
        let text = with_row("7,1.0,2.0,,,,5.0,,d3");
        let cat = Catalog::parse_bundled_csv(&text, "order.csv").expect("parses");
        assert_eq!(
            cat.stars().iter().map(|s| s.hip).collect::<Vec<_>>(),
            vec![7, 32349, 55203]
        );
        let text = format!("{text}55203,1.0,2.0,,,,5.0,,d3\n");
        let err = Catalog::parse_bundled_csv(&text, "order.csv").expect_err("duplicate");
        assert_eq!(
            err,
            CatalogError::DuplicateHip {
                file: "order.csv".into(),
                line: 7,
                hip: 55203,
                first_line: 5
            }
        );
    }

    #[test]
    fn missing_or_wrong_header_is_refused() {
        let err = Catalog::parse_bundled_csv("hip,ra\n", "h.csv").expect_err("no magic line");
        assert!(
            matches!(err, CatalogError::Header { line: 1, .. }),
            "{err:?}"
        );
        let err = Catalog::parse_bundled_csv(
            "# boresight-catalog csv 1; epoch J2000.0\nhip,ra\n1,2\n",
            "h.csv",
        )
        .expect_err("wrong header");
        assert!(
            matches!(err, CatalogError::Header { line: 2, .. }),
            "{err:?}"
        );
        let err = Catalog::parse_bundled_csv(&with_row(""), "blank.csv").expect_err("blank line");
        assert!(
            matches!(err, CatalogError::Field { line: 6, .. }),
            "{err:?}"
        );
    }
}
