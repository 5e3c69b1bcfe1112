//! # pdsph-apps
//!
//! The binaries of the workspace and the glue they share: building solvers from scene cases.
//!
//! - [`pd_build`]: a scene case → a peridynamic solver (`pd-core`), monomorphised per material.
#![warn(missing_docs)]

pub mod pd_build;
