//! Scene files: the TOML model, reading with located diagnostics, validation, and the pipeline
//! of stages a scene asks for.

pub mod diagnostic;
pub mod eos;
pub mod load;
pub mod model;
pub mod pipeline;
pub mod validate;

pub use diagnostic::{Diagnostic, Finding, Findings, Location, SceneError, Severity};
pub use load::{Case, Override, Scene, SceneSource};
pub use model::*;
pub use pipeline::{Pipeline, Stage};
