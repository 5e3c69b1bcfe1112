//! Checks of per-particle input arrays, shared by every crate that takes them, so that a bad
//! value is reported the same way wherever it enters.

use crate::Real;
use nalgebra::SVector;
use thiserror::Error;

/// What was wrong with a per-particle input array.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum InputError {
    /// No particle at all.
    #[error("the particle set is empty; expected at least one particle")]
    Empty,
    /// An array does not have one entry per particle.
    #[error("{what} has {got} entries for {expected} particles; expected one per particle")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Number of particles.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A value that must be positive (a volume, a horizon, a smoothing length…) is zero,
    /// negative or not finite.
    #[error("{what} of particle {index} is {value}; expected a finite value > 0")]
    NotPositive {
        /// Which quantity.
        what: &'static str,
        /// Particle index.
        index: usize,
        /// The offending value.
        value: f64,
    },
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
}

/// The positions are not empty and all finite.
pub fn check_positions<T: Real, const D: usize>(
    points: &[SVector<T, D>],
) -> Result<(), InputError> {
    if points.is_empty() {
        return Err(InputError::Empty);
    }
    for (index, p) in points.iter().enumerate() {
        if let Some(axis) = (0..D).find(|&k| !p[k].is_finite()) {
            return Err(InputError::NonFiniteCoordinate {
                index,
                axis,
                value: p[axis].to_f64(),
            });
        }
    }
    Ok(())
}

/// `got` entries where `expected` (one per particle) are needed.
pub fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), InputError> {
    if got == expected {
        Ok(())
    } else {
        Err(InputError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}

/// Every value is finite and strictly positive.
pub fn check_positive<T: Real>(what: &'static str, values: &[T]) -> Result<(), InputError> {
    match values
        .iter()
        .position(|&v| !(v.is_finite() && v > T::zero()))
    {
        None => Ok(()),
        Some(index) => Err(InputError::NotPositive {
            what,
            index,
            value: values[index].to_f64(),
        }),
    }
}
