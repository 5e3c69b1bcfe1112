//! # pd-core
//!
//! Correspondence (non-ordinary state-based) peridynamics, Sec. 2.1 of Fan, Bergel & Li.
//!
//! So far: the [`InfluenceFunction`] trait with peridynamics' own simple choices, the
//! reference shape tensor K of Eq. (6), and the force density of a stress field (Eqs. 4–5).
//! Generic over the scalar (`f32`, `f64`) and the dimension.
//!
//! For f64 in 3D on x86-64 with AVX2 (detected at run time) the force pass's and the
//! deformation gradient's bond loops run explicit AVX2 builds that give bitwise the results of
//! the portable ones (same operations, same order, no fused multiply–add), so a run does not
//! depend on the machine; `PDSPH_NO_SIMD=1` in the environment selects the portable builds.
//!
//! ```
//! use neighbors::{lattice, CellList, NeighborSearch, Radius, SearchMode};
//! use pd_core::{shape_tensors, Constant};
//!
//! // A 3D lattice of spacing 1 with a horizon of 3.015 spacings.
//! let x = lattice::cell_centred::<f64, 3>([9, 9, 9], 1.0, [0.0; 3]);
//! let (v, delta) = (vec![1.0; x.len()], vec![3.015; x.len()]);
//! let bonds = CellList::new().find(&x, Radius::Uniform(3.015), SearchMode::Gather).unwrap();
//! let k = shape_tensors(&Constant, &x, &v, &delta, &bonds).unwrap();
//! // Interior particles of a cubic lattice have an isotropic shape tensor.
//! let c = 4 * 81 + 4 * 9 + 4;
//! assert!((k[c][(0, 0)] - k[c][(1, 1)]).abs() < 1e-12 && k[c][(0, 1)].abs() < 1e-12);
//! ```
#![warn(missing_docs)]

mod body;
mod error;
mod influence;
pub mod loads;
mod shape;
mod simd;
pub mod solver;
mod stiffness;

pub use body::{Body, Bonds, Fragments, Images, ShapeRule, ShapeTensors, SymmetryPlane, gradient};
pub use error::PdError;
pub use influence::{Conical, Constant, GaussianInfluence, InfluenceFunction, Parabolic};
pub use loads::{Constraint, Load, RigidCylinder, RigidWall, TimeFunction};
pub use shape::{force_density, shape_tensors};
pub use solver::{
    Adr, AdrProgress, AdrReport, Contact, Damage, Energies, Krylov, Options, PdSolver, QuasiStatic,
    QuasiStaticReport, Stabilization, StabilizationForm, StableStep, TimeStepCheck, TrialBuffers,
    Viscosity, combined_critical_step,
};
pub use stiffness::stiffness_bound;
