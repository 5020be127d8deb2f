//! Star identification: from measured star directions in the camera frame to catalogue stars
//! and the camera attitude.
//!
//! - [`attitude`]: QUEST (Shuster) with sequential rotations, its covariance, and the q-method.

#![deny(missing_docs)]

pub mod attitude;
mod database;
mod error;
mod field;
mod identify;
mod solve;

pub use database::{
    DEFAULT_MAX_TRIANGLE_SIDE_RAD, Database, DatabaseParams, DatabaseStats, MAX_DATABASE_STARS, ReferenceStar, TriangleScratch,
};
pub use error::StarIdError;
pub use field::FieldOfView;
pub use identify::{
    Basis, Candidate, Diagnostics, Identification, MAX_REPORTED_CANDIDATES, Match, MeasuredStar,
    Outcome, Prior, Solution, Solver, SolverParams,
};
