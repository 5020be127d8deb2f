//! `Catalog`: a set of stars at one epoch.

use boresight_frames::UnitVector;

use crate::{CatalogError, Star, bundled, propagation};

/// Julian date (TT) of J2000.0.
const J2000_JD_TT: f64 = 2_451_545.0;
/// Days in a Julian year.
const JULIAN_YEAR_DAYS: f64 = 365.25;

/// A set of stars with their directions at one epoch (a Julian year in TT: 2000.0 is
/// J2000.0, 1991.25 the Hipparcos epoch). Stars are kept in ascending HIP order, and a HIP
/// number appears at most once.
#[derive(Debug, Clone, PartialEq)]
pub struct Catalog {
    stars: Vec<Star>,
    epoch_year: f64,
    /// The V magnitude to which the catalogue is complete, when known (the bundled one: 7.5).
    complete_to_v: Option<f64>,
}

impl Catalog {
    /// The bundled catalogue, `catalogs/hipparcos-v7.5.csv` (all Hipparcos stars to V 7.5 at
    /// J2000.0), embedded in the library: no file IO, no path to find. Parsed once per
    /// process (about 40 ms); later calls return a copy (about 1 ms).
    pub fn bundled() -> Result<Catalog, CatalogError> {
        static PARSED: std::sync::OnceLock<Result<Catalog, CatalogError>> =
            std::sync::OnceLock::new();
        PARSED
            .get_or_init(|| {
                Self::parse_bundled_csv(bundled::BUNDLED_CSV, bundled::BUNDLED_NAME).map(|c| {
                    Catalog {
                        complete_to_v: Some(bundled::BUNDLED_COMPLETE_TO_V),
                        ..c
                    }
                })
            })
            .clone()
    }

    /// The text of the bundled catalogue (for benchmarks, or to write it out).
    pub fn bundled_csv_text() -> &'static str {
        bundled::BUNDLED_CSV
    }

    /// Parses text in the bundled CSV format (see `catalogs/README.md`); `source_name` names
    /// the text in errors.
    pub fn parse_bundled_csv(text: &str, source_name: &str) -> Result<Catalog, CatalogError> {
        bundled::parse(text, source_name)
    }

    /// A catalogue of the given stars at `epoch_year`. Sorts them by HIP number; refuses a HIP
    /// number given twice (reported with 1-based positions in `stars` as "lines") and a
    /// non-finite epoch.
    pub fn from_stars(mut stars: Vec<Star>, epoch_year: f64) -> Result<Catalog, CatalogError> {
        if !epoch_year.is_finite() {
            return Err(CatalogError::BadArgument {
                what: "epoch_year",
                expected: "a finite Julian year",
                value: epoch_year,
            });
        }
        let mut order: Vec<usize> = (0..stars.len()).collect();
        order.sort_by_key(|&i| (stars[i].hip, i));
        for pair in order.windows(2) {
            if stars[pair[0]].hip == stars[pair[1]].hip {
                return Err(CatalogError::DuplicateHip {
                    file: "Catalog::from_stars".to_owned(),
                    line: pair[1] + 1,
                    hip: stars[pair[1]].hip,
                    first_line: pair[0] + 1,
                });
            }
        }
        stars.sort_by_key(|s| s.hip);
        Ok(Catalog {
            stars,
            epoch_year,
            complete_to_v: None,
        })
    }

    /// Builds from stars already sorted by HIP with no repeats (the loaders check this).
    pub(crate) fn from_sorted_unique(stars: Vec<Star>, epoch_year: f64) -> Catalog {
        debug_assert!(stars.windows(2).all(|w| w[0].hip < w[1].hip));
        Catalog {
            stars,
            epoch_year,
            complete_to_v: None,
        }
    }

    /// The stars, in ascending HIP order.
    pub fn stars(&self) -> &[Star] {
        &self.stars
    }

    /// The number of stars.
    pub fn len(&self) -> usize {
        self.stars.len()
    }

    /// Whether there are no stars.
    pub fn is_empty(&self) -> bool {
        self.stars.is_empty()
    }

    /// The epoch of the directions, a Julian year (TT).
    pub fn epoch_year(&self) -> f64 {
        self.epoch_year
    }

    /// The V magnitude to which the catalogue is complete, when known: the bundled catalogue's
    /// 7.5 ([`Catalog::bundled`]), lowered by [`Catalog::filter_magnitude`]; `None` for a
    /// catalogue made with [`Catalog::from_stars`]. A magnitude limit beyond it asks for stars
    /// that are not there (`boresight_starid::IdentificationSky::build` refuses it).
    pub fn complete_to_v(&self) -> Option<f64> {
        self.complete_to_v
    }

    /// The star with this HIP number.
    pub fn star(&self, hip: u32) -> Option<&Star> {
        self.stars
            .binary_search_by_key(&hip, |s| s.hip)
            .ok()
            .map(|i| &self.stars[i])
    }

    /// The stars with `v_mag <= max_v`, same epoch.
    pub fn filter_magnitude(&self, max_v: f64) -> Catalog {
        Catalog {
            stars: self
                .stars
                .iter()
                .filter(|s| s.v_mag <= max_v)
                .copied()
                .collect(),
            epoch_year: self.epoch_year,
            complete_to_v: self.complete_to_v.map(|c| c.min(max_v)),
        }
    }

    /// The catalogue at `epoch_year` (Julian year, TT): every star with a motion is moved
    /// rigorously along its straight-line space motion (see the `propagation` notes in the
    /// crate docs), its proper motion and parallax updated to the new epoch; stars without a
    /// motion keep their direction. A non-finite epoch returns the catalogue unchanged.
    pub fn propagate_to(&self, epoch_year: f64) -> Catalog {
        if !epoch_year.is_finite() {
            return self.clone();
        }
        let dt = epoch_year - self.epoch_year;
        let stars = self
            .stars
            .iter()
            .map(|s| match &s.motion {
                Some(motion) => {
                    let (u, m) = propagation::propagate(s.direction.as_vector(), motion, dt);
                    Star {
                        direction: UnitVector::from_unit_unchecked(u),
                        motion: Some(m),
                        ..*s
                    }
                }
                None => *s,
            })
            .collect();
        Catalog {
            stars,
            epoch_year,
            complete_to_v: self.complete_to_v,
        }
    }

    /// The catalogue at a `hifitime` epoch (converted to a Julian year in TT).
    pub fn propagate_to_epoch(&self, epoch: hifitime::Epoch) -> Catalog {
        self.propagate_to(julian_year_tt(epoch))
    }
}

/// The Julian year (TT) of a `hifitime` epoch: `2000 + (JD_TT - 2451545) / 365.25`.
pub fn julian_year_tt(epoch: hifitime::Epoch) -> f64 {
    2000.0 + (epoch.to_jde_tt_days() - J2000_JD_TT) / JULIAN_YEAR_DAYS
}
