//! Typed errors of the SPH crate.

use neighbors::{InputError, NeighborError};
use thiserror::Error;

/// What was wrong with an SPH input.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SphError {
    /// A per-particle array is empty, of the wrong length, or holds a bad value.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A checkpoint does not belong to this solver or is damaged.
    #[error("checkpoint: {0}")]
    Snapshot(neighbors::snapshot::SnapshotError),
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
    /// A per-particle state is out of range (negative energy, non-finite velocity…).
    #[error("{what} of particle {index} is {value}; expected {expected}")]
    InvalidState {
        /// Which quantity.
        what: &'static str,
        /// Particle index.
        index: usize,
        /// The offending value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// An equation of state gives c² ≤ 0 (or not finite) at a particle's state.
    #[error(
        "{eos} gives c² = {c2:e} m²/s² at density {rho:e} kg/m³ and specific internal energy \
         {e:e} J/kg (particle {index}); expected c² > 0: the EOS parameters ({params}) are \
         outside their physical range at this state"
    )]
    NonPhysicalSoundSpeed {
        /// EOS name.
        eos: &'static str,
        /// The EOS parameters in words.
        params: String,
        /// Particle index.
        index: usize,
        /// Density.
        rho: f64,
        /// Specific internal energy.
        e: f64,
        /// c².
        c2: f64,
    },
    /// A field became NaN or infinite during a run.
    #[error("{field} of particle {index} is not finite at step {step} (t = {time:e} s)")]
    NonFinite {
        /// Which field.
        field: &'static str,
        /// Particle index.
        index: usize,
        /// Step number.
        step: u64,
        /// Simulated time.
        time: f64,
    },
    /// The adaptive time step fell far below the first one.
    #[error(
        "the time step collapsed to {dt:e} s (the first was {first:e} s) at step {step}, \
         t = {time:e} s{}; expected a step above time_step.collapse × the first",
        particle.map_or(String::new(), |p| format!(", set by particle {p}"))
    )]
    TimeStepCollapse {
        /// The step the controller chose.
        dt: f64,
        /// The first step of the run.
        first: f64,
        /// The particle whose vote set it, if one did.
        particle: Option<usize>,
        /// Step number.
        step: u64,
        /// Simulated time.
        time: f64,
    },
    /// A configuration is inconsistent (e.g. a periodic box narrower than two supports).
    #[error("{what}: {detail}")]
    InvalidConfig {
        /// Which setting.
        what: &'static str,
        /// What is wrong and what was expected.
        detail: String,
    },
    /// The neighbour search rejected its input.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}
