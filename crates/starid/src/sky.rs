//! The identification sky: the reference stars of a catalogue at an epoch and magnitude limit,
//! and the triangle [`Database`] for a field of view.
//!
//! The one builder of what identification runs against: the campaigns (`boresight-sim`'s
//! `Sky`), the plate solver (`PlateSky`), the command line (`identify`, `calibrate --frames`)
//! and the identification bench all call [`reference_stars`] and [`IdentificationSky::build`].
//! It takes a [`FieldOfView`] and plain numbers, not a camera model: where a camera is known,
//! [`FieldOfView::from_focal_px`] (or [`FieldOfView::pinhole`]) turns it into a field.
//!
//! A saved database is used through the same door: [`IdentificationSky::plan`] says what would
//! be built (the reference stars and the [`DatabaseKey`]), and [`SkyPlan::with_database`]
//! takes a database read from a file only if its key is that one, else [`SkyPlan::build`]
//! builds it.

use std::time::Instant;

use boresight_catalog::Catalog;

use crate::{
    Database, DatabaseFileError, DatabaseKey, DatabaseParams, FieldOfView, ReferenceStar,
    StarIdError,
};

/// The stars of `catalog` to `mag_limit` (V) at `epoch_year` (Julian year), as the database
/// takes them. The catalogue is propagated unless it is already at that epoch, so a catalogue
/// propagated once by the caller is used as it is.
pub fn reference_stars(catalog: &Catalog, epoch_year: f64, mag_limit: f64) -> Vec<ReferenceStar> {
    let bright = catalog.filter_magnitude(mag_limit);
    // Exact comparison on purpose: "already at this epoch" means propagated to these bits.
    #[allow(clippy::float_cmp)]
    let at_epoch = bright.epoch_year() == epoch_year;
    let bright = if at_epoch {
        bright
    } else {
        bright.propagate_to(epoch_year)
    };
    bright.stars().iter().map(ReferenceStar::from).collect()
}

/// The reference stars and the triangle database of one field, magnitude limit and epoch.
#[derive(Debug)]
pub struct IdentificationSky {
    stars: Vec<ReferenceStar>,
    database: Database,
    build_s: f64,
}

impl IdentificationSky {
    /// The stars of `catalog` to `mag_limit` at `epoch_year` ([`reference_stars`]) and their
    /// database for `field` ([`DatabaseParams::new`]). A `mag_limit` fainter than the
    /// catalogue's completeness ([`Catalog::complete_to_v`]) is refused
    /// ([`StarIdError::BeyondCatalog`]), before anything is built.
    pub fn build(
        catalog: &Catalog,
        epoch_year: f64,
        mag_limit: f64,
        field: FieldOfView,
    ) -> Result<Self, StarIdError> {
        Self::plan(catalog, epoch_year, mag_limit, field)?.build()
    }

    /// What [`IdentificationSky::build`] would build, short of the database: the reference
    /// stars and the database's [`DatabaseKey`] (milliseconds). Refuses what `build` refuses.
    pub fn plan(
        catalog: &Catalog,
        epoch_year: f64,
        mag_limit: f64,
        field: FieldOfView,
    ) -> Result<SkyPlan, StarIdError> {
        if let Some(catalog_limit) = catalog.complete_to_v()
            && mag_limit > catalog_limit
        {
            return Err(StarIdError::BeyondCatalog {
                mag_limit,
                catalog_limit,
            });
        }
        let stars = reference_stars(catalog, epoch_year, mag_limit);
        let key = DatabaseKey::of(&stars, DatabaseParams::new(field, mag_limit))?;
        Ok(SkyPlan { stars, key })
    }

    /// The reference stars the database was built from.
    pub fn stars(&self) -> &[ReferenceStar] {
        &self.stars
    }

    /// The triangle database.
    pub fn database(&self) -> &Database {
        &self.database
    }

    /// The database, dropping the star list.
    pub fn into_database(self) -> Database {
        self.database
    }

    /// Wall time of the database build, seconds (0 for a database read from a file).
    pub fn build_seconds(&self) -> f64 {
        self.build_s
    }
}

/// An [`IdentificationSky`] short of its database ([`IdentificationSky::plan`]): build it, or
/// give it one read from a file.
#[derive(Debug)]
pub struct SkyPlan {
    stars: Vec<ReferenceStar>,
    key: DatabaseKey,
}

impl SkyPlan {
    /// The key of the database this sky needs.
    pub fn key(&self) -> &DatabaseKey {
        &self.key
    }

    /// Builds the database.
    pub fn build(self) -> Result<IdentificationSky, StarIdError> {
        let start = Instant::now();
        let database = Database::build(&self.stars, self.key.params)?;
        Ok(IdentificationSky {
            stars: self.stars,
            database,
            build_s: start.elapsed().as_secs_f64(),
        })
    }

    /// The sky with `database` (read from `file`), if it is the one this sky needs
    /// ([`Database::check_key`]: same parameters, same stars); else the error names the file
    /// and the first field that differs.
    pub fn with_database(
        self,
        database: Database,
        file: &str,
    ) -> Result<IdentificationSky, DatabaseFileError> {
        database.check_key(&self.key, file)?;
        Ok(IdentificationSky {
            stars: self.stars,
            database,
            build_s: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_stars_are_the_catalogue_filtered_and_propagated() {
        let catalog = Catalog::bundled().unwrap();
        let epoch = 2025.0;
        let stars = reference_stars(&catalog, epoch, 5.0);
        // Oracle: filter and propagate by hand.
        let expected = catalog.filter_magnitude(5.0).propagate_to(epoch);
        assert_eq!(stars.len(), expected.len());
        assert!(stars.iter().all(|s| s.v_mag <= 5.0));
        for (s, e) in stars.iter().zip(expected.stars()) {
            assert_eq!(s.hip, e.hip);
            assert_eq!(s.direction.as_vector(), e.direction.as_vector());
        }
        // Already at the epoch: used as it is, the same directions to the bit.
        let again = reference_stars(&catalog.propagate_to(epoch), epoch, 5.0);
        for (a, b) in stars.iter().zip(&again) {
            assert_eq!(a.direction.as_vector(), b.direction.as_vector());
        }
        // Propagation moves stars with proper motion (25 years of Barnard's-like motion are
        // arcminutes; any star moved at all is enough to tell the epochs apart).
        let at_j1991 = reference_stars(&catalog, 1991.25, 5.0);
        assert!(
            stars
                .iter()
                .zip(&at_j1991)
                .any(|(a, b)| a.direction.as_vector() != b.direction.as_vector())
        );
    }

    #[test]
    fn a_limit_beyond_the_catalogue_is_refused_with_its_limit() {
        let catalog = Catalog::bundled().unwrap();
        let field = FieldOfView::pinhole(1024.0, 1024.0, 5.0).unwrap();
        // `solve-image --mag-limit 9` built 1 GB in 31 s for a catalogue that stops at 7.5.
        for (cat, limit, named) in [
            (catalog.clone(), 9.0, 7.5),
            (catalog.clone(), 7.5 + 1e-6, 7.5),
            (catalog.filter_magnitude(6.0), 6.5, 6.0),
        ] {
            let e = IdentificationSky::build(&cat, 2025.0, limit, field).unwrap_err();
            assert_eq!(
                e,
                StarIdError::BeyondCatalog {
                    mag_limit: limit,
                    catalog_limit: named
                }
            );
            assert!(
                e.to_string().contains(&format!("complete to V {named}")),
                "{e}"
            );
        }
        // At the limit, and for a catalogue of unknown completeness, it builds.
        assert!(
            IdentificationSky::build(&catalog.filter_magnitude(4.0), 2025.0, 4.0, field).is_ok()
        );
        let unknown =
            Catalog::from_stars(catalog.filter_magnitude(4.0).stars().to_vec(), 2000.0).unwrap();
        assert!(IdentificationSky::build(&unknown, 2025.0, 9.0, field).is_ok());
    }

    #[test]
    fn the_sky_database_is_the_one_built_by_hand() {
        let catalog = Catalog::bundled().unwrap();
        let field = FieldOfView::pinhole(1024.0, 1024.0, 10.0).unwrap();
        let sky = IdentificationSky::build(&catalog, 2025.0, 5.5, field).unwrap();
        let by_hand = Database::build(
            &reference_stars(&catalog, 2025.0, 5.5),
            DatabaseParams::new(field, 5.5),
        )
        .unwrap();
        assert_eq!(sky.database().stats(), by_hand.stats());
        assert_eq!(sky.stars().len(), sky.database().stats().stars);
    }
}
