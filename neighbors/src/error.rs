//! Typed errors of the neighbour searches.

use crate::InputError;
use thiserror::Error;

/// What was wrong with the input of a neighbour search.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum NeighborError {
    /// The particle set is empty or has a non-finite coordinate.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A search radius is zero, negative, NaN, infinite, or so large that its square overflows
    /// the scalar type (the predicate `d² ≤ r²` would then accept every pair).
    #[error(
        "search radius {} is {value}; expected a finite value > 0 whose square is finite",
        index.map_or("(uniform)".to_string(), |i| format!("of particle {i}"))
    )]
    InvalidRadius {
        /// Particle index, `None` for a uniform radius.
        index: Option<usize>,
        /// The offending value.
        value: f64,
    },
    /// Neighbour indices are stored as `u32`.
    #[error("{count} particles exceed the neighbour index range (at most {max})")]
    TooManyParticles {
        /// Number of particles.
        count: usize,
        /// Largest supported count.
        max: usize,
    },
    /// The cell grid would not fit in memory even after coarsening.
    #[error("the particles span too large a region for the cell list: {detail}")]
    DomainTooLarge {
        /// What overflowed.
        detail: String,
    },
}
