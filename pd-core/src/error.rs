//! Typed errors of the peridynamics crate.

use neighbors::{InputError, NeighborError};
use thiserror::Error;

/// What was wrong with a peridynamic input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum PdError {
    /// A per-particle array is empty, of the wrong length, or holds a bad value.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
