//! Typed errors of the SPH crate.

use neighbors::NeighborError;
use thiserror::Error;

/// What was wrong with an SPH input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SphError {
    /// A smoothing length is zero, negative or not finite.
    #[error("smoothing length of particle {index} is {value}; expected a finite value > 0")]
    InvalidSmoothingLength {
        /// Particle index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A particle volume (or mass) is zero, negative or not finite.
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
    /// No particle at all.
    #[error("the particle set is empty; expected at least one particle")]
    EmptyParticleSet,
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
