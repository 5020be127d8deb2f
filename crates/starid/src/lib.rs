//! Star identification: from measured star directions in the camera frame to catalogue stars
//! and the camera attitude.
//!
//! # Primer
//!
//! - [`Database`]: every catalogue star pair closer than the field's diagonal and every
//!   triangle that fits in one field, keyed by its sorted sides in a static k-d tree. Built
//!   once from [`ReferenceStar`]s for a [`FieldOfView`] and magnitude limit
//!   ([`DatabaseParams`]); immutable and `Sync`. Saved and read back as a versioned,
//!   checksummed file ([`Database::write_to`], [`Database::read_from`]), identified by its
//!   [`DatabaseKey`] (parameters and catalogue fingerprint).
//! - [`Solver`]: one per thread, holding reusable scratch space; [`Solver::identify`] takes a
//!   frame's [`MeasuredStar`]s (camera-frame directions, brightest first, each with its sigma
//!   and optional magnitude) and an optional [`Prior`] cone, and returns an
//!   [`Identification`]: an [`Outcome`] (`Solved`, `TooFewStars`, `NoMatch`, `Ambiguous`) and
//!   [`Diagnostics`]. A [`Solution`] carries the attitude `Rotation<Icrs, Camera>`, its
//!   covariance, the matched stars and why it was accepted ([`Basis`]).
//! - [`IdentificationSky`] and [`reference_stars`]: the one builder of the reference stars (a
//!   catalogue at an epoch and magnitude limit) and the database for a field.
//! - [`SolutionCheck`]: the one false-solution rule (boresight 36 arcsec, rotation 0.1 degree)
//!   that campaigns, reports and benches judge solutions by.
//! - [`attitude`]: QUEST (Shuster) with sequential rotations, its covariance, and the q-method.
//!
//! The algorithm, its tolerances, the false-match probability rule and the 3-star uniqueness
//! rule are in `docs/starid.md`.

#![deny(missing_docs)]

pub mod attitude;
mod check;
mod database;
mod error;
mod field;
mod identify;
mod sky;
mod solve;

pub use check::{SolutionCheck, SolutionErrors, Verdict};
pub use database::{
    DATABASE_FORMAT_VERSION, DEFAULT_MAX_TRIANGLE_SIDE_RAD, Database, DatabaseFileError,
    DatabaseFileErrorKind, DatabaseKey, DatabaseParams, DatabaseStats, MAX_DATABASE_STARS,
    PATTERN_STARS_PER_DISC, PatternStars, ReferenceStar, TriangleScratch,
};
pub use error::StarIdError;
pub use field::FieldOfView;
pub use identify::{
    Basis, BatchError, BatchFrame, BatchResult, BestCandidate, Candidate, Diagnostics,
    Identification, MAX_REPORTED_CANDIDATES, MIN_POOL_DOF, Match, MeasuredStar, NoisePool, Outcome,
    PooledNoise, Prior, Rejection, Solution, Solver, SolverParams, VerifiedTriangle,
    identify_batch, scale_sigmas,
};
pub use sky::{IdentificationSky, SkyPlan, reference_stars};
