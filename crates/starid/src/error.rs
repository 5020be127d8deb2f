//! Errors of the star identification: bad input and bad parameters. A frame that cannot be
//! identified is not an error; it is an [`crate::Outcome`].

/// What went wrong building a database or reading a frame's input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StarIdError {
    /// A parameter is outside its domain.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// What was expected.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// A catalogue star cannot be used.
    #[error("catalogue star {index} (HIP {hip}): {reason}")]
    BadStar {
        /// Position in the input slice.
        index: usize,
        /// Its HIP number.
        hip: u32,
        /// What is wrong.
        reason: &'static str,
    },
    /// A measured star cannot be used.
    #[error("measured star {index}: {reason}")]
    BadMeasurement {
        /// Position in the frame's star list.
        index: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// More catalogue stars than the database's vertex indices can hold.
    #[error("{stars} catalogue stars pass the magnitude limit; the database holds at most {max}")]
    TooManyStars {
        /// Stars given.
        stars: usize,
        /// The limit.
        max: usize,
    },
    /// A magnitude limit fainter than the catalogue is complete to: the database would be
    /// sized for stars that are not there.
    #[error(
        "magnitude limit V {mag_limit} is fainter than the catalogue, which is complete to V \
         {catalog_limit}: no star beyond it exists to identify (give at most {catalog_limit})"
    )]
    BeyondCatalog {
        /// The limit asked for.
        mag_limit: f64,
        /// The catalogue's ([`boresight_catalog::Catalog::complete_to_v`]).
        catalog_limit: f64,
    },
}
