//! The star catalogue: real Hipparcos data, epoch propagation, and k-d tree cone searches.
//!
//! # Primer
//!
//! - [`Star`]: a HIP number, a direction ([`UnitVector<Icrs>`](boresight_frames::UnitVector)),
//!   Johnson V and B-V, an optional [`Motion`] (proper motion, parallax) and a [`Source`].
//! - [`Catalog`]: stars at one epoch. [`Catalog::bundled`] is the default everywhere: all
//!   Hipparcos stars to V 7.5 at J2000.0 (`catalogs/hipparcos-v7.5.csv`, embedded in the
//!   library). [`Catalog::filter_magnitude`] cuts it; [`Catalog::propagate_to`] (decimal
//!   Julian year) and [`Catalog::propagate_to_epoch`] (a `hifitime` epoch) move every star
//!   along its straight-line space motion, rigorously (not as a flat offset in RA and Dec).
//! - [`StarIndex`]: the stars to a magnitude limit, brightest first, in a `kiddo` k-d tree:
//!   [`StarIndex::cone`] and [`StarIndex::cone_into`] return the stars within an angle of a
//!   direction, [`StarIndex::field_into`] those inside a rectangular camera field.
//!
//! ```
//! use boresight_catalog::{Catalog, StarIndex};
//! use boresight_frames::{Icrs, UnitVector};
//! # fn main() -> Result<(), boresight_catalog::CatalogError> {
//! let catalog = Catalog::bundled()?.propagate_to(2026.5);
//! let index = StarIndex::new(&catalog, 6.5);
//! let orion = UnitVector::<Icrs>::from_lon_lat(83.8f64.to_radians(), (-5.4f64).to_radians());
//! let near = index.cone(&orion, 3.5f64.to_radians());
//! assert!(!near.is_empty());
//! // Brightest first.
//! assert!(near.windows(2).all(|w| index.stars()[w[0]].v_mag <= index.stars()[w[1]].v_mag));
//! # Ok(()) }
//! ```
//!
//! Other inputs: [`parse_hip2`] reads `hip2.dat` itself (118k stars, with Hp for V),
//! [`parse_hip_main`] the original `hip_main.dat`, [`parse_d3_stars`] `d3-celestial`'s
//! `stars.14.json`; [`build_bundle`] and [`write_bundled_csv`] make the bundled file (the
//! `cargo xtask catalog build` command). [`field_counts`] gives the sky statistics of
//! `docs/sky.md`. The library does no file IO: every parser takes text and a source name for
//! its error messages, and bad input is a [`CatalogError`] naming file, line and field.

#![deny(missing_docs)]

mod build;
mod bundled;
mod catalog;
mod error;
mod fields;
mod hipparcos;
mod index;
mod propagation;
mod sky;
mod star;
#[cfg(test)]
mod testdata;

pub use build::{BundleBuild, D3Star, build_bundle, parse_d3_stars};
pub use bundled::{HEADER as BUNDLED_CSV_HEADER, write_bundled_csv};
pub use catalog::{Catalog, julian_year_tt};
pub use error::CatalogError;
pub use hipparcos::{HIPPARCOS_EPOCH_YEAR, HipMainLoad, SkippedEntry, parse_hip_main, parse_hip2};
pub use index::StarIndex;
pub use sky::{FieldCounts, field_counts, random_direction, square_field_counts};
pub use star::{Motion, Source, Star};
