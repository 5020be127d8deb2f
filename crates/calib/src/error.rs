//! The crate's error type: bad input, too little data, numerical failure.

/// Why a calibration could not be computed.
///
/// An observation that fails validation names its position in the input slice, its
/// `frame_id`, the field, and what was expected. A frame whose camera has no solution is not an
/// error (it is counted); neither is a rank-deficient pose set (the full model returns an
/// observability verdict instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// One observation's field is unusable.
    #[error("observation {index} (frame_id {frame_id}): field `{field}`: {problem}")]
    InvalidObservation {
        /// Position in the input slice.
        index: usize,
        /// The frame's own identifier.
        frame_id: u64,
        /// The field that failed, e.g. `tracker_cov` or `camera.attitude`.
        field: &'static str,
        /// What was found and what was expected.
        problem: String,
    },
    /// Fewer usable frames (with a camera solution) than the estimator needs.
    #[error("{estimator}: {usable} frames with a camera solution, at least {needed} needed")]
    TooFewFrames {
        /// Which estimator refused.
        estimator: &'static str,
        /// Frames with a camera solution.
        usable: usize,
        /// The minimum.
        needed: usize,
    },
    /// The outlier filters left too few frames.
    #[error(
        "{estimator}: {kept} of {usable} frames survived the outlier filters, at least {needed} needed"
    )]
    TooFewAfterFiltering {
        /// Which estimator refused.
        estimator: &'static str,
        /// Frames with a camera solution.
        usable: usize,
        /// Frames left after filtering.
        kept: usize,
        /// The minimum.
        needed: usize,
    },
    /// An argument (not an observation) is not finite.
    #[error("{what} is not finite (NaN or infinity)")]
    NotFinite {
        /// Which argument.
        what: &'static str,
    },
    /// A setting (not an observation) is out of its range.
    #[error("{what}: {problem}")]
    InvalidParameter {
        /// Which setting.
        what: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// The iteration did not converge.
    #[error(
        "{estimator}: no convergence after {iterations} iterations (last step {last_step:e} rad)"
    )]
    NoConvergence {
        /// Which estimator.
        estimator: &'static str,
        /// Iterations done.
        iterations: usize,
        /// Largest parameter change in the last iteration, radians.
        last_step: f64,
    },
    /// The singular value decomposition of the weighted Jacobian failed.
    #[error("{estimator}: singular value decomposition did not converge")]
    Decomposition {
        /// Which estimator.
        estimator: &'static str,
    },
    /// An estimator's temporary file (see [`crate::Storage`]) could not be written or read.
    #[error("{what}: temporary storage failed: {problem}")]
    Storage {
        /// Which store, e.g. `full-model frames`.
        what: &'static str,
        /// The operating system's message.
        problem: String,
    },
}
