//! Typed errors of the peridynamics crate.

use neighbors::NeighborError;
use thiserror::Error;

/// What was wrong with a peridynamic input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum PdError {
    /// A per-particle value (volume, horizon, density…) is zero, negative or not finite.
    #[error("{what} of particle {index} is {value}; expected a finite value > 0")]
    InvalidParticleValue {
        /// Which quantity.
        what: &'static str,
        /// Particle index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Arrays that must have one entry per particle do not.
    #[error("{what} has {got} entries for {expected} particles")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Number of particles.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// No particle at all.
    #[error("the particle set is empty; expected at least one particle")]
    EmptyParticleSet,
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
