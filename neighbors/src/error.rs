//! Typed errors of the neighbour searches.

use thiserror::Error;

/// What was wrong with the input of a neighbour search.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum NeighborError {
    /// No particle at all.
    #[error("the particle set is empty: a neighbour search needs at least one particle")]
    EmptyPointSet,
    /// A coordinate is NaN or infinite.
    #[error("particle {index} has coordinate {axis} = {value}; expected a finite number")]
    NonFiniteCoordinate {
        /// Particle index.
        index: usize,
        /// Axis (0 = x).
        axis: usize,
        /// The offending value.
        value: f64,
    },
    /// A search radius is zero, negative, NaN or infinite.
    #[error(
        "search radius {} is {value}; expected a finite value > 0",
        index.map_or("(uniform)".to_string(), |i| format!("of particle {i}"))
    )]
    InvalidRadius {
        /// Particle index, `None` for a uniform radius.
        index: Option<usize>,
        /// The offending value.
        value: f64,
    },
    /// The per-particle radii do not match the particles.
    #[error("{got} search radii given for {expected} particles; expected one per particle")]
    RadiusCountMismatch {
        /// Number of particles.
        expected: usize,
        /// Number of radii.
        got: usize,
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
