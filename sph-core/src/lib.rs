//! # sph-core
//!
//! Smoothed particle hydrodynamics for the explosive products of the PD–SPH method (Sec. 2.2
//! of Fan, Bergel & Li).
//!
//! So far: the [`Kernel`] trait with the cubic spline, Wendland C2 and Gaussian kernels
//! (Eq. 50), each normalised in 1D, 2D and 3D; the correction matrix M of Eq. (29) with a
//! documented fallback where it is ill-conditioned; and the corrected divergence of a stress
//! field (Eq. 43). Everything is generic over the scalar (`f32`, `f64`) and the dimension.
//!
//! ```
//! use nalgebra::Vector2;
//! use neighbors::{lattice, CellList, NeighborSearch, Radius, SearchMode};
//! use sph_core::{correction_matrices, CubicSpline, Kernel};
//!
//! // A 2D lattice of spacing 0.1, h = 1.3 Δ.
//! let x = lattice::cell_centred::<f64, 2>([20, 20], 0.1, [0.0; 2]);
//! let (v, h) = (vec![0.01; x.len()], vec![0.13; x.len()]);
//! let support = <CubicSpline as Kernel<f64, 2>>::support_radius(&CubicSpline, 0.13);
//! let list = CellList::new().find(&x, Radius::Uniform(support), SearchMode::Gather).unwrap();
//! let m = correction_matrices(&CubicSpline, &x, &v, &h, &list).unwrap();
//! // In the bulk M ≈ I.
//! let centre = 10 * 20 + 10;
//! assert!((m[centre] - nalgebra::Matrix2::identity()).norm() < 0.05);
//! ```
#![warn(missing_docs)]

mod correction;
mod eos;
mod error;
pub mod gas;
mod kernel;
pub mod riemann;

pub use correction::{
    CorrectionInverses, correction_matrices, invert_corrections, stress_divergence,
};
pub use eos::{CjState, EquationOfState, IdealGas, Jwl, JwlParams};
pub use error::SphError;
pub use kernel::{CubicSpline, Gaussian, Kernel, WendlandC2};
