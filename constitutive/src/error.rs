//! Typed errors of the constitutive models.

use thiserror::Error;

/// A material parameter out of range, or a step a material point cannot take.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum MaterialError {
    /// A parameter is outside its allowed range (checked at construction).
    #[error("{name} = {value}; expected {expected}")]
    InvalidParameter {
        /// The parameter, as the documentation and scene files name it.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// The deformation gradient of the step (at its start, middle or end) has a
    /// non-positive or non-finite determinant: the material point is inverted or degenerate.
    #[error(
        "deformation gradient with det F = {det} (at the {at} of the step); expected det F > 0"
    )]
    InvertedDeformation {
        /// The offending determinant.
        det: f64,
        /// "start", "middle" or "end".
        at: &'static str,
    },
    /// An iteration of the material-point driver did not converge.
    #[error("{what} did not converge (residual {residual:e} after {iterations} iterations)")]
    NoConvergence {
        /// What was iterated.
        what: &'static str,
        /// The last residual.
        residual: f64,
        /// Iterations taken.
        iterations: u32,
    },
    /// The kinematics handed to the update contain NaN or infinity.
    #[error("non-finite deformation gradient handed to the material update")]
    NonFiniteKinematics,
}
