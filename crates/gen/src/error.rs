//! Why a generator refused its parameters.

/// A generator's parameters were out of range, or the scene would not fit 32-bit indices.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GenError {
    /// A parameter outside its documented range (the message names it and the range).
    #[error("{name} = {value}: {expected}")]
    Parameter {
        /// Parameter name as in the params struct (`dt`, `steps`, `box_size`, ...).
        name: &'static str,
        /// The value given, formatted.
        value: String,
        /// What was expected, e.g. "must be finite and > 0".
        expected: &'static str,
    },
    /// The scene would have more points than `u32` indices can address.
    #[error(
        "{points} points exceed the limit of {} points",
        gtubes_tubes::MAX_POINTS
    )]
    TooManyPoints {
        /// Number of points the parameters ask for.
        points: u64,
    },
    /// [`crate::assemble`] was given no base tube sets.
    #[error("no base tube sets to assemble from")]
    NoBases,
    /// A base tube set without points (it has no anchor to place).
    #[error("base {index} has no points")]
    EmptyBase {
        /// Position in the list of bases.
        index: usize,
    },
}

pub(crate) fn parameter(
    name: &'static str,
    value: impl ToString,
    expected: &'static str,
) -> GenError {
    GenError::Parameter {
        name,
        value: value.to_string(),
        expected,
    }
}

/// Checks that `points` fits the `u32` index space of `gtubes-tubes`.
pub(crate) fn check_points(points: u64) -> Result<usize, GenError> {
    gtubes_tubes::check_point_count(points).map_err(|_| GenError::TooManyPoints { points })?;
    Ok(points as usize)
}
