//! Loaders for the Hipparcos files themselves: the new reduction `hip2.dat` (CDS I/311) and
//! the original main catalogue `hip_main.dat` (CDS I/239), both fixed-width text read by the
//! byte ranges of their CDS ReadMe files.

use boresight_frames::UnitVector;

use crate::fields::{At, Bytes, SeenHip, check_length};
use crate::{Catalog, CatalogError, Motion, Source, Star};

/// The epoch of both Hipparcos reductions, J1991.25 (TT).
pub const HIPPARCOS_EPOCH_YEAR: f64 = 1991.25;

// hip2.dat (I/311 ReadMe, "Byte-by-byte Description of file: hip2.dat").
const H2_HIP: Bytes = Bytes::new(1, 6, "HIP");
const H2_RA: Bytes = Bytes::new(16, 28, "RArad");
const H2_DE: Bytes = Bytes::new(30, 42, "DErad");
const H2_PLX: Bytes = Bytes::new(44, 50, "Plx");
const H2_PMRA: Bytes = Bytes::new(52, 59, "pmRA");
const H2_PMDE: Bytes = Bytes::new(61, 68, "pmDE");
const H2_HP: Bytes = Bytes::new(130, 136, "Hpmag");
const H2_BV: Bytes = Bytes::new(153, 158, "B-V");
const H2_LAYOUT: &str = "hip2.dat (CDS I/311)";

/// Reads `hip2.dat` (the Hipparcos new reduction, van Leeuwen 2007; 117,955 lines of 276
/// bytes). Every line becomes a [`Source::Hip2Hp`] star at J1991.25: `v_mag` holds **Hp**,
/// the Hipparcos magnitude, not V; B-V is the I/311 colour index. Blank lines are refused.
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
        let hip = H2_HIP.hip(at, line)?;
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
            H2_PMRA.number(at, line, "a number (mas/yr)")?,
            H2_PMDE.number(at, line, "a number (mas/yr)")?,
            H2_PLX.number(at, line, "a number (mas)")?,
        );
        let hp = H2_HP.number(at, line, "a number (magnitude)")?;
        let b_v = H2_BV.optional_number(at, line, "a number (magnitude) or blanks")?;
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
const HM_V: Bytes = Bytes::new(42, 46, "Vmag");
const HM_RA: Bytes = Bytes::new(52, 63, "RAdeg");
const HM_DE: Bytes = Bytes::new(65, 76, "DEdeg");
const HM_PLX: Bytes = Bytes::new(80, 86, "Plx");
const HM_PMRA: Bytes = Bytes::new(88, 95, "pmRA");
const HM_PMDE: Bytes = Bytes::new(97, 104, "pmDE");
const HM_BV: Bytes = Bytes::new(246, 251, "B-V");
const HM_LAYOUT: &str = "hip_main.dat (CDS I/239)";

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
        let hip = HM_HIP.hip(at, line)?;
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
        let Some(v_mag) = HM_V.optional_number(at, line, "a number (magnitude) or blanks")? else {
            skipped.push(SkippedEntry {
                hip,
                line: at.line,
                reason: "no V magnitude (Vmag blank)",
            });
            continue;
        };
        let plx = HM_PLX.optional_number(at, line, "a number (mas) or blanks")?;
        let pmra = HM_PMRA.optional_number(at, line, "a number (mas/yr) or blanks")?;
        let pmde = HM_PMDE.optional_number(at, line, "a number (mas/yr) or blanks")?;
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
        let b_v = HM_BV.optional_number(at, line, "a number (magnitude) or blanks")?;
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
