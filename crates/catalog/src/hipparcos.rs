//! Loaders for the Hipparcos files themselves: the new reduction `hip2.dat` (CDS I/311) and
//! the original main catalogue `hip_main.dat` (CDS I/239), both fixed-width text read by the
//! byte ranges of their CDS ReadMe files.

use boresight_frames::UnitVector;

use crate::fields::{
    At, BV_EXPECTED, BV_RANGE, Bytes, PARALLAX_EXPECTED, PARALLAX_RANGE_MAS, PM_EXPECTED,
    PM_RANGE_MAS_YR, SeenHip, V_EXPECTED, V_RANGE, check_length,
};
use crate::{Catalog, CatalogError, Motion, Source, Star};

/// The epoch of both Hipparcos reductions, J1991.25 (TT).
pub const HIPPARCOS_EPOCH_YEAR: f64 = 1991.25;

// hip2.dat (I/311 ReadMe, "Byte-by-byte Description of file: hip2.dat").
const H2_HIP: Bytes = Bytes::new(1, 6, "HIP");
const H2_RA: Bytes = Bytes::fixed(16, 28, 10, "RArad", F13_10_AT_18);
const H2_DE: Bytes = Bytes::fixed(30, 42, 10, "DErad", F13_10_AT_32);
const H2_PLX: Bytes = Bytes::fixed(44, 50, 2, "Plx", "F7.2, the decimal point at byte 48");
const H2_PMRA: Bytes = Bytes::fixed(52, 59, 2, "pmRA", "F8.2, the decimal point at byte 57");
const H2_PMDE: Bytes = Bytes::fixed(61, 68, 2, "pmDE", "F8.2, the decimal point at byte 66");
const H2_HP: Bytes = Bytes::fixed(130, 136, 4, "Hpmag", "F7.4, the decimal point at byte 132");
const H2_BV: Bytes = Bytes::fixed(153, 158, 3, "B-V", "F6.3, the decimal point at byte 155");
const H2_LAYOUT: &str = "hip2.dat (CDS I/311)";
const F13_10_AT_18: &str = "F13.10, the decimal point at byte 18";
const F13_10_AT_32: &str = "F13.10, the decimal point at byte 32";
/// What a HIP field not followed by its separator was expected to be.
const H2_HIP_THEN: &str =
    "a HIP number from 1 to 999999 followed by a blank at byte 7 (is the line shifted?)";

/// Reads `hip2.dat` (the Hipparcos new reduction, van Leeuwen 2007; 117,955 lines of 276
/// bytes). Every line becomes a [`Source::Hip2Hp`] star at J1991.25: `v_mag` holds **Hp**,
/// the Hipparcos magnitude, not V; B-V is the I/311 colour index. Blank lines are refused.
///
/// Each field is read in its ReadMe layout: HIP (1 to 999,999) followed by a blank; the
/// numbers `Fw.d` with the point at their byte (a column shifted by a byte, or an exponent or
/// `NaN` written in the field, is refused by field); RArad in [0, 2 pi) and DErad in
/// [-pi/2, pi/2] radians, Plx within +-10,000 mas, pmRA and pmDE within +-100,000 mas/yr, Hpmag
/// in [-30, 30], B-V in [-5, 10] (the bundled catalogue's ranges); lines of 158 to 1,024
/// bytes; HIP numbers distinct.
pub fn parse_hip2(text: &str, source_name: &str) -> Result<Catalog, CatalogError> {
    let mut seen = SeenHip::default();
    let mut stars = Vec::with_capacity(text.len() / 277 + 1);
    for (i, line) in text.lines().enumerate() {
        let at = At {
            file: source_name,
            line: i + 1,
        };
        let line = line.trim_end_matches('\r');
        check_length(at, line, H2_BV.last, H2_BV.label, H2_LAYOUT)?;
        let hip = H2_HIP.hip_then(at, line, b' ', H2_HIP_THEN)?;
        let ra = H2_RA.number(at, line, "a number (radians)")?;
        if !(0.0..std::f64::consts::TAU).contains(&ra) {
            return Err(at.field_error(
                H2_RA.column(),
                H2_RA.label,
                "a right ascension in [0, 2 pi) radians",
                H2_RA.text(at, line)?,
            ));
        }
        let dec = H2_DE.number(at, line, "a number (radians)")?;
        if !(-std::f64::consts::FRAC_PI_2..=std::f64::consts::FRAC_PI_2).contains(&dec) {
            return Err(at.field_error(
                H2_DE.column(),
                H2_DE.label,
                "a declination in [-pi/2, pi/2] radians",
                H2_DE.text(at, line)?,
            ));
        }
        let motion = Motion::new(
            H2_PMRA.number_within(at, line, PM_RANGE_MAS_YR, PM_EXPECTED)?,
            H2_PMDE.number_within(at, line, PM_RANGE_MAS_YR, PM_EXPECTED)?,
            H2_PLX.number_within(at, line, PARALLAX_RANGE_MAS, PARALLAX_EXPECTED)?,
        );
        let hp = H2_HP.number_within(at, line, V_RANGE, "an Hp magnitude in [-30, 30]")?;
        let b_v = H2_BV.optional_within(at, line, BV_RANGE, BV_EXPECTED)?;
        seen.check(at, hip)?;
        stars.push(Star {
            hip,
            direction: UnitVector::from_lon_lat(ra, dec),
            v_mag: hp,
            b_v,
            motion: Some(motion),
            source: Source::Hip2Hp,
        });
    }
    Catalog::from_stars(stars, HIPPARCOS_EPOCH_YEAR)
}

// hip_main.dat (I/239 ReadMe, "Byte-by-byte Description of file: hip_main.dat"). Fields are
// separated by '|', but the byte positions are fixed, so they are read by position.
const HM_HIP: Bytes = Bytes::new(9, 14, "HIP");
const HM_V: Bytes = Bytes::fixed(42, 46, 2, "Vmag", "F5.2, the decimal point at byte 44");
const HM_RA: Bytes = Bytes::fixed(52, 63, 8, "RAdeg", "F12.8, the decimal point at byte 55");
const HM_DE: Bytes = Bytes::fixed(65, 76, 8, "DEdeg", "F12.8, the decimal point at byte 68");
const HM_PLX: Bytes = Bytes::fixed(80, 86, 2, "Plx", "F7.2, the decimal point at byte 84");
const HM_PMRA: Bytes = Bytes::fixed(88, 95, 2, "pmRA", "F8.2, the decimal point at byte 93");
const HM_PMDE: Bytes = Bytes::fixed(97, 104, 2, "pmDE", "F8.2, the decimal point at byte 102");
const HM_BV: Bytes = Bytes::fixed(246, 251, 3, "B-V", "F6.3, the decimal point at byte 248");
const HM_LAYOUT: &str = "hip_main.dat (CDS I/239)";
/// What a HIP field not followed by its separator was expected to be.
const HM_HIP_THEN: &str =
    "a HIP number from 1 to 999999 followed by '|' at byte 15 (is the line shifted?)";

/// An entry a loader read but could not turn into a star, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedEntry {
    /// Its HIP number.
    pub hip: u32,
    /// Its 1-based line.
    pub line: usize,
    /// Why it is not in the catalogue.
    pub reason: &'static str,
}

/// What [`parse_hip_main`] read: the stars, and the entries it could not use.
#[derive(Debug, Clone, PartialEq)]
pub struct HipMainLoad {
    /// The [`Source::HipMain`] stars at J1991.25, with Johnson V.
    pub catalog: Catalog,
    /// Entries with no astrometric solution (263 in the real file: blank RAdeg/DEdeg) or no
    /// V magnitude: listed, never dropped silently.
    pub skipped: Vec<SkippedEntry>,
}

/// Reads `hip_main.dat`, the original Hipparcos main catalogue (ESA 1997, CDS I/239; 118,218
/// entries), by the byte layout of its ReadMe. Johnson V (H5), positions at J1991.25 (H8, H9),
/// parallax and proper motions (H11-H13) and B-V (H37).
///
/// Each field is read in its ReadMe layout, as in [`parse_hip2`]: HIP followed by `|`, the
/// numbers `Fw.d` with the point at their byte; RAdeg in [0, 360) and DEdeg in [-90, 90]
/// degrees, Vmag in [-30, 30], Plx, pmRA, pmDE and B-V in the ranges of [`parse_hip2`]; an
/// entry with RAdeg, DEdeg or Vmag blank is listed in [`HipMainLoad::skipped`], its later
/// fields not read.
pub fn parse_hip_main(text: &str, source_name: &str) -> Result<HipMainLoad, CatalogError> {
    let mut seen = SeenHip::default();
    let mut stars = Vec::new();
    let mut skipped = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = At {
            file: source_name,
            line: i + 1,
        };
        let line = line.trim_end_matches('\r');
        check_length(at, line, HM_BV.last, HM_BV.label, HM_LAYOUT)?;
        let hip = HM_HIP.hip_then(at, line, b'|', HM_HIP_THEN)?;
        seen.check(at, hip)?;
        let ra = HM_RA.optional_number(at, line, "a number (degrees) or blanks")?;
        let dec = HM_DE.optional_number(at, line, "a number (degrees) or blanks")?;
        let (ra, dec) = match (ra, dec) {
            (Some(ra), Some(dec)) => (ra, dec),
            _ => {
                skipped.push(SkippedEntry {
                    hip,
                    line: at.line,
                    reason: "no astrometric solution (RAdeg or DEdeg blank)",
                });
                continue;
            }
        };
        crate::fields::check_ra_deg(
            at,
            &|| HM_RA.column(),
            HM_RA.label,
            HM_RA.text(at, line)?,
            ra,
        )?;
        crate::fields::check_dec_deg(
            at,
            &|| HM_DE.column(),
            HM_DE.label,
            HM_DE.text(at, line)?,
            dec,
        )?;
        let Some(v_mag) = HM_V.optional_within(at, line, V_RANGE, V_EXPECTED)? else {
            skipped.push(SkippedEntry {
                hip,
                line: at.line,
                reason: "no V magnitude (Vmag blank)",
            });
            continue;
        };
        let plx = HM_PLX.optional_within(at, line, PARALLAX_RANGE_MAS, PARALLAX_EXPECTED)?;
        let pmra = HM_PMRA.optional_within(at, line, PM_RANGE_MAS_YR, PM_EXPECTED)?;
        let pmde = HM_PMDE.optional_within(at, line, PM_RANGE_MAS_YR, PM_EXPECTED)?;
        let motion = match (pmra, pmde, plx) {
            (Some(a), Some(d), Some(p)) => Some(Motion::new(a, d, p)),
            (None, None, None) => None,
            _ => {
                return Err(at.field_error(
                    format!(
                        "{}, {}, {}",
                        HM_PLX.column(),
                        HM_PMRA.column(),
                        HM_PMDE.column()
                    ),
                    "Plx/pmRA/pmDE",
                    "parallax and both proper motions, or all three blank",
                    line.get(HM_PLX.first - 1..HM_PMDE.last).unwrap_or(line),
                ));
            }
        };
        let b_v = HM_BV.optional_within(at, line, BV_RANGE, BV_EXPECTED)?;
        stars.push(Star {
            hip,
            direction: UnitVector::from_lon_lat(ra.to_radians(), dec.to_radians()),
            v_mag,
            b_v,
            motion,
            source: Source::HipMain,
        });
    }
    Ok(HipMainLoad {
        catalog: Catalog::from_stars(stars, HIPPARCOS_EPOCH_YEAR)?,
        skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testdata::HIP2_LINES;
    use boresight_frames::ARCSEC_PER_RAD;

    #[test]
    fn hip2_lines_parse_to_their_fields() {
        let cat = parse_hip2(HIP2_LINES, "hip2.dat").expect("parses");
        assert_eq!(cat.len(), HIP2_LINES.lines().count());
        assert_eq!(cat.epoch_year(), HIPPARCOS_EPOCH_YEAR);
        // Sirius' line: RArad 1.7678185359, DErad -0.2916993748, Plx 379.21, pmRA -546.01,
        // pmDE -1223.07, Hp -1.0876, B-V 0.009 (read back to the last digit given).
        let s = cat.star(32349).expect("Sirius");
        let (ra, dec) = s.direction.to_lon_lat();
        assert!((ra - 1.7678185359).abs() < 1e-12 && (dec + 0.2916993748).abs() < 1e-12);
        let m = s.motion.expect("motion");
        assert_eq!(
            (m.parallax_mas, m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr),
            (379.21, -546.01, -1223.07)
        );
        assert_eq!(
            (s.v_mag, s.b_v, s.source),
            (-1.0876, Some(0.009), Source::Hip2Hp)
        );
    }

    fn sirius_line() -> String {
        HIP2_LINES
            .lines()
            .find(|l| l.starts_with(" 32349"))
            .expect("Sirius in test data")
            .to_owned()
    }

    fn replace(line: &str, first: usize, last: usize, text: &str) -> String {
        assert_eq!(text.len(), last - first + 1);
        format!("{}{}{}", &line[..first - 1], text, &line[last..])
    }

    #[test]
    fn hip2_errors_name_line_and_bytes() {
        let good = sirius_line();
        let short = &good[..100];
        let err = parse_hip2(&format!("{good}\n{short}\n"), "hip2.dat").expect_err("short");
        assert!(
            matches!(
                err,
                CatalogError::ShortLine {
                    line: 2,
                    length: 100,
                    needed: 158,
                    ..
                }
            ),
            "{err:?}"
        );

        let bad = replace(&good, 16, 28, " 1.76781x5359");
        let err = parse_hip2(&bad, "hip2.dat").expect_err("not a number");
        assert_eq!(
            err.to_string(),
            "hip2.dat:1: bytes 16-28 (RArad): expected F13.10, the decimal point at byte 18, found \" 1.76781x5359\""
        );

        let bad = replace(&good, 16, 28, " 6.2900000000");
        let err = parse_hip2(&bad, "hip2.dat").expect_err("RA past 2 pi");
        assert!(
            matches!(&err, CatalogError::Field { field: "RArad", .. }),
            "{err:?}"
        );

        let bad = replace(&good, 30, 42, " 1.5800000000");
        let err = parse_hip2(&bad, "hip2.dat").expect_err("Dec past pi/2");
        assert!(
            matches!(&err, CatalogError::Field { field: "DErad", .. }),
            "{err:?}"
        );

        let err = parse_hip2(&format!("{good}\n{good}\n"), "hip2.dat").expect_err("duplicate");
        assert_eq!(
            err,
            CatalogError::DuplicateHip {
                file: "hip2.dat".into(),
                line: 2,
                hip: 32349,
                first_line: 1
            }
        );
    }

    /// Values of the right syntax and the wrong meaning (issue 15): a column or the whole line
    /// shifted by a byte, an exponent, a magnitude or colour beyond the documented ranges, a
    /// 2,000-byte line. Each was read before: the shifted line as HIP 3234 at another
    /// position, the shifted Plx as 379.2, `1e300` as a parallax, Hp 99.9999.
    #[test]
    fn hip2_values_of_wrong_meaning_are_refused_by_field() {
        let good = sirius_line();
        let field = |text: &str| match parse_hip2(text, "hip2.dat") {
            Err(CatalogError::Field { field, line: 1, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(&format!(" {good}")), "HIP");
        let plx_right = format!("{}  379.2{}", &good[..43], &good[50..]);
        assert_eq!(field(&replace(&plx_right, 51, 51, "1")), "Plx");
        assert_eq!(field(&replace(&good, 44, 50, "  1e300")), "Plx");
        assert_eq!(field(&replace(&good, 52, 59, "     NaN")), "pmRA");
        assert_eq!(field(&replace(&good, 130, 136, "99.9999")), "Hpmag");
        assert_eq!(field(&replace(&good, 153, 158, "10.001")), "B-V");
        // At the limits: read.
        let edge = replace(&replace(&good, 130, 136, "30.0000"), 153, 158, "-5.000");
        let s = parse_hip2(&edge, "hip2.dat").expect("limits");
        assert_eq!((s.stars()[0].v_mag, s.stars()[0].b_v), (30.0, Some(-5.0)));
        let long = format!("{good}{}", " ".repeat(2000));
        let err = parse_hip2(&long, "hip2.dat").expect_err("long");
        assert!(
            matches!(
                err,
                CatalogError::LongLine {
                    line: 1,
                    length: 2276,
                    ..
                }
            ),
            "{err:?}"
        );
        // A field cutting a multi-byte character quotes the field, not the line.
        let wide = format!("{}\u{e9}{}", &good[..20], &good[21..]);
        let long_wide = format!("{wide}{}", "x".repeat(700));
        let err = parse_hip2(&long_wide, "hip2.dat").expect_err("not ASCII");
        assert!(err.to_string().len() < 200, "{err}");
    }

    /// Sizes at the limits: no line (no star: the build refuses it, `xtask/src/catalog.rs`),
    /// 20,000 lines (every star read, at its position), a HIP of 999,999.
    #[test]
    fn hip2_sizes_at_the_limits() {
        assert!(parse_hip2("", "hip2.dat").expect("empty").is_empty());
        let good = sirius_line();
        let text: String = (1..=20_000u32)
            .map(|h| {
                let hip = if h == 20_000 { 999_999 } else { h };
                let ra = f64::from(h) * 3e-4;
                let line = replace(&good, 1, 6, &format!("{hip:>6}"));
                format!("{}\n", replace(&line, 16, 28, &format!("{ra:>13.10}")))
            })
            .collect();
        let cat = parse_hip2(&text, "hip2.dat").expect("parses");
        assert_eq!(cat.len(), 20_000);
        for (hip, h) in [(1, 1.0), (12_345, 12_345.0), (999_999, 20_000.0)] {
            let (ra, _) = cat.star(hip).expect("read").direction.to_lon_lat();
            assert!((ra - h * 3e-4).abs() < 1e-12, "HIP {hip}: {ra}");
        }
    }

    /// A `hip_main.dat` line written from the I/239 ReadMe's byte layout: fields at their
    /// byte positions, `|` separators where the real file has them, the rest blank. The
    /// real file is not downloadable here, so these lines are the test of that layout.
    fn hip_main_line(fields: &[(usize, &str)]) -> String {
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
        String::from_utf8(line).expect("ASCII")
    }

    fn sirius_main() -> String {
        // Sirius in the 1997 catalogue (ESA 1997): HIP 32349, V -1.44, RAdeg 101.28854105,
        // DEdeg -16.71314306, Plx 379.21, pmRA -546.01, pmDE -1223.08, B-V 0.009, each right-
        // aligned in its ReadMe field (bytes 9-14, 42-46, 52-63, 65-76, 80-86, 88-95, 97-104,
        // 246-251).
        hip_main_line(&[
            (9, " 32349"),
            (42, "-1.44"),
            (52, "101.28854105"),
            (65, "-16.71314306"),
            (80, " 379.21"),
            (88, " -546.01"),
            (97, "-1223.08"),
            (246, " 0.009"),
        ])
    }

    #[test]
    fn hip_main_lines_from_the_readme_layout_parse() {
        let no_astrometry = hip_main_line(&[(9, "   123"), (42, " 9.50")]);
        let text = format!("{}\n{no_astrometry}\n", sirius_main());
        let load = parse_hip_main(&text, "hip_main.dat").expect("parses");
        assert_eq!(load.catalog.len(), 1);
        assert_eq!(
            load.skipped,
            vec![SkippedEntry {
                hip: 123,
                line: 2,
                reason: "no astrometric solution (RAdeg or DEdeg blank)"
            }]
        );
        let s = load.catalog.star(32349).expect("Sirius");
        let (ra, dec) = s.ra_dec_deg();
        // Degrees to radians and back: ~1e-14 deg.
        assert!((ra - 101.28854105).abs() < 1e-10 && (dec + 16.71314306).abs() < 1e-10);
        assert_eq!(
            (s.v_mag, s.b_v, s.source),
            (-1.44, Some(0.009), Source::HipMain)
        );
        let m = s.motion.expect("motion");
        assert_eq!(
            (m.parallax_mas, m.pm_ra_cosdec_mas_yr, m.pm_dec_mas_yr),
            (379.21, -546.01, -1223.08)
        );
        // The 1997 and 2007 reductions agree on Sirius' J1991.25 position to a few mas.
        let new = parse_hip2(HIP2_LINES, "hip2.dat").expect("parses");
        let sep = new
            .star(32349)
            .expect("Sirius")
            .direction
            .angle_to(&s.direction)
            * ARCSEC_PER_RAD;
        assert!(sep < 0.01, "{sep} arcsec");
    }

    #[test]
    fn hip_main_values_of_wrong_meaning_are_refused_by_field() {
        let field = |text: &str| match parse_hip_main(text, "hip_main.dat") {
            Err(CatalogError::Field { field, line: 1, .. }) => field,
            other => panic!("{other:?}"),
        };
        let line = sirius_main();
        let set = |first: usize, text: &str| {
            format!(
                "{}{text}{}",
                &line[..first - 1],
                &line[first - 1 + text.len()..]
            )
        };
        // HIP shifted right by a byte: "  3234", and its '9' over the separator.
        assert_eq!(field(&set(9, "  32349")), "HIP");
        assert_eq!(field(&set(42, "99.99")), "Vmag");
        assert_eq!(field(&set(246, "99.999")), "B-V");
        assert_eq!(field(&set(88, " 1.0e300")), "pmRA");
        assert_eq!(field(&set(52, "101.2885410 ")), "RAdeg");
    }

    #[test]
    fn hip_main_errors_name_line_and_bytes() {
        let err = parse_hip_main(&sirius_main()[..200], "hip_main.dat").expect_err("short");
        assert!(
            matches!(
                err,
                CatalogError::ShortLine {
                    line: 1,
                    length: 200,
                    needed: 251,
                    ..
                }
            ),
            "{err:?}"
        );
        let bad = sirius_main().replacen("101.28854105", "361.00000000", 1);
        let err = parse_hip_main(&bad, "hip_main.dat").expect_err("RA out of range");
        assert_eq!(
            err.to_string(),
            "hip_main.dat:1: bytes 52-63 (RAdeg): expected a right ascension in [0, 360) degrees, found \"361.00000000\""
        );
        let bad = sirius_main().replacen("-16.71314306", "-96.71314306", 1);
        let err = parse_hip_main(&bad, "hip_main.dat").expect_err("Dec out of range");
        assert!(
            matches!(&err, CatalogError::Field { field: "DEdeg", .. }),
            "{err:?}"
        );
        let bad = sirius_main().replacen(" 379.21", " 379.2a", 1);
        let err = parse_hip_main(&bad, "hip_main.dat").expect_err("not a number");
        assert!(
            matches!(&err, CatalogError::Field { field: "Plx", .. }),
            "{err:?}"
        );
        let twice = format!("{}\n{}\n", sirius_main(), sirius_main());
        let err = parse_hip_main(&twice, "hip_main.dat").expect_err("duplicate");
        assert!(
            matches!(
                err,
                CatalogError::DuplicateHip {
                    line: 2,
                    first_line: 1,
                    hip: 32349,
                    ..
                }
            ),
            "{err:?}"
        );
    }
}
