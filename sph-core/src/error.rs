//! Typed errors of the SPH crate.

use neighbors::{InputError, NeighborError};
use thiserror::Error;

/// What was wrong with an SPH input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SphError {
    /// A per-particle array is empty, of the wrong length, or holds a bad value.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A model parameter is out of range.
    #[error("{name} = {value}; expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
