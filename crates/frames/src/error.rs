//! The one error type of the crate: raw numbers that are not a rotation or a direction.

/// Why raw numbers were refused as a rotation or a unit vector.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// A component was NaN or infinite.
    #[error("{what} is not finite (NaN or infinity)")]
    NotFinite {
        /// Which input was not finite.
        what: &'static str,
    },
    /// A quaternion whose norm is further than the tolerance from 1.
    #[error("quaternion norm {norm} differs from 1 by more than {tolerance:e}")]
    NonUnitQuaternion {
        /// The norm that was found.
        norm: f64,
        /// The tolerance that was applied.
        tolerance: f64,
    },
    /// A matrix that is not orthonormal.
    #[error("matrix is not orthonormal: max |M^T M - I| = {deviation:e} (tolerance {tolerance:e})")]
    NotOrthonormal {
        /// Largest absolute element of `M^T M - I`.
        deviation: f64,
        /// The tolerance that was applied.
        tolerance: f64,
    },
    /// An orthonormal matrix with determinant -1: a reflection, not a rotation.
    #[error("matrix has determinant {determinant}: a reflection, not a rotation")]
    Reflection {
        /// The determinant that was found.
        determinant: f64,
    },
    /// A zero (or too short) vector where a direction was needed.
    #[error("{what} has zero length (norm {norm:e})")]
    ZeroLength {
        /// Which input was too short.
        what: &'static str,
        /// Its norm.
        norm: f64,
    },
}
