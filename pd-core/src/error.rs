//! Typed errors of the peridynamics crate.

use neighbors::{InputError, NeighborError};
use thiserror::Error;

/// What was wrong with a peridynamic input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum PdError {
    /// A per-particle array is empty, of the wrong length, or holds a bad value.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A checkpoint does not belong to this solver or is damaged.
    #[error("checkpoint: {0}")]
    Snapshot(neighbors::snapshot::SnapshotError),
    /// A solver parameter is out of range.
    #[error("{name} = {value}; expected {expected}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// A particle's material update failed (e.g. the particle turned inside out).
    #[error("material update of particle {particle} failed at step {step}: {source}")]
    Material {
        /// The particle.
        particle: usize,
        /// The step.
        step: u64,
        /// What the material reported.
        source: constitutive::MaterialError,
    },
    /// The time step exceeds the stable one.
    #[error("time step {dt:e} s exceeds the stable time step {stable:e} s ({how})")]
    UnstableTimeStep {
        /// The requested time step.
        dt: f64,
        /// The stable time step.
        stable: f64,
        /// How the stable step was estimated.
        how: &'static str,
    },
    /// A boundary condition or load names a particle that does not exist, or conflicts with
    /// another.
    #[error("{what}")]
    BadBoundary {
        /// What is wrong.
        what: String,
    },
    /// An iterative solver did not converge.
    #[error(
        "{what} did not converge (relative residual {residual:e} after {iterations} iterations)"
    )]
    NoConvergence {
        /// Which iteration.
        what: &'static str,
        /// The last relative residual.
        residual: f64,
        /// Iterations taken.
        iterations: usize,
    },
    /// A Krylov solver failed.
    #[error("linear solver failed: {what}")]
    LinearSolver {
        /// What it reported.
        what: String,
    },
    /// A quasi-static load step failed even after it was halved `cutbacks` times.
    #[error(
        "the load step to t = {time:e} s (length {step:e} s) failed after {cutbacks} cutbacks: {cause}"
    )]
    LoadStep {
        /// The time the step was to reach (s).
        time: f64,
        /// Its length after the cutbacks (s).
        step: f64,
        /// How many times it was halved.
        cutbacks: usize,
        /// Why its last attempt failed (printed in the message, so not an error `source`).
        cause: Box<PdError>,
    },
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
