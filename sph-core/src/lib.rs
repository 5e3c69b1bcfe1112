//! # sph-core
//!
//! Smoothed particle hydrodynamics for the explosive products of the PD–SPH method (Sec. 2.2
//! of Fan, Bergel & Li).
//!
//! - [`Kernel`]: the cubic spline, Wendland C2 and Gaussian kernels (Eq. 50), each normalised
//!   in 1D, 2D and 3D; the correction matrix M of Eq. (29) with a documented fallback where it
//!   is ill-conditioned; the corrected divergence of a stress field (Eq. 43).
//! - [`EquationOfState`]: [`IdealGas`] and [`Jwl`] (p(ρ, e) and the isentropic sound speed),
//!   with the TNT and C4 constants ([`JwlParams`]) and their Chapman–Jouguet states.
//! - [`gas`]: the SPH gas solver of the explosive products (Eqs. 31–34 in the corrected,
//!   per-particle form of PAPER-NOTES): continuity or summation density, standard or corrected
//!   gradients, Monaghan viscosity, kick–drift–kick time integration with CFL, force and
//!   density votes, Verlet-skin neighbour lists, free, wall and periodic boundaries, adaptive
//!   smoothing lengths and a programmed burn; parallel with rayon and bitwise identical for
//!   any number of threads.
//! - [`riemann`]: Toro's exact Riemann solver for the ideal gas, the reference of the
//!   shock-tube verification.
//!
//! Everything is generic over the scalar (`f32`, `f64`) and the dimension (1, 2, 3).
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
//!
//! A gas, its equation of state and a solver:
//!
//! ```
//! use neighbors::lattice;
//! use sph_core::gas::{Boundary, GasConfig, GasParticles, GasSolver};
//! use sph_core::{CubicSpline, IdealGas};
//! // A periodic square of gas at rest stays at rest.
//! let x = lattice::cell_centred::<f64, 2>([10, 10], 0.1, [0.0; 2]);
//! let gas = GasParticles::uniform(x, 0.1, 1.0, 2.5, 1.3);
//! let cfg = GasConfig {
//!     boundaries: vec![Boundary::Periodic { lo: 0.0, hi: 1.0 }; 2],
//!     ..GasConfig::default()
//! };
//! let mut s = GasSolver::new(CubicSpline, IdealGas::new(1.4).unwrap(), gas, cfg).unwrap();
//! s.advance_to(0.1).unwrap();
//! assert!(s.particles().v.iter().all(|v| v.norm() < 1e-12));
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
