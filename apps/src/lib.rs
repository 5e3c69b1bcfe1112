//! # pdsph-apps
//!
//! The binaries of the workspace and what they share: building solvers from scene cases, and
//! the example drivers of the paper's physics as library functions that take a configuration
//! struct holding every physical and numerical parameter (so that a scene file can fill them);
//! the binaries in `src/bin/` are thin wrappers.
//!
//! - [`pd_build`]: a scene case → a peridynamic solver (`pd-core`), monomorphised per material.
//! - [`shock_tube`]: a 1D Riemann problem with any left/right states and either EOS, compared
//!   with the exact solution for the ideal gas (Sod by default), at several resolutions.
//! - [`tnt_slab`]: the 1D TNT slab after Liu & Liu: constant-volume detonation and a programmed
//!   burn, with probe pressure histories against the CJ pressure.
//! - [`material_point`]: a Drucker–Prager material point along a strain path against fine
//!   f64 steps (the return mapping's integration error).
//! - [`shell`]: what the pressurised shell of Sec. 5.2 reads from a finished driver case,
//!   against Lamé.
//! - [`soil_column`]: what the soil column of Sec. 5.1 reads from a finished driver case.
//! - [`sweep`]: `pdsph sweep`, a verification case over a grid of choices: error, wall time and
//!   peak memory per run, the Pareto front, the accuracy–cost report.
//! - [`gas_ball`]: a 3D sphere of TNT products expanding into vacuum (JWL and ideal gas):
//!   energy and momentum conservation and the sphericity of the front.
#![warn(missing_docs)]

pub mod cli;
pub mod common;
pub mod driver;
pub mod gas_ball;
pub mod material_point;
pub mod pd_build;
pub mod shell;
pub mod shock_tube;
pub mod soil_column;
pub mod sweep;
pub mod tnt_slab;
