//! # neighbors
//!
//! Neighbour search for particle methods, and the scalar and tensor foundation every crate of
//! the workspace builds on.
//!
//! - [`NeighborSearch`]: find, for every particle, the particles within its radius, as a
//!   compressed list ([`NeighborList`]: offsets + indices, each row sorted ascending, the
//!   particle itself excluded). Three implementations return identical lists:
//!   [`CellList`] (the default), [`KdTreeSearch`] (on kiddo; feature `kdtree`) and
//!   [`BruteForce`] (the reference). [`SearchMode::Symmetric`] includes a pair when it is within
//!   either particle's radius, as variable smoothing lengths need. Lists are rebuilt in place
//!   as particles move ([`NeighborSearch::find_into`]).
//! - [`morton_order`]: a spatial reordering (Z-order curve) for memory locality.
//! - [`Real`]: the closed scalar trait (`f32`, `f64`), and [`DimOps`]: determinant, inverse,
//!   symmetric eigen- and polar decomposition for `D = 1, 2, 3`, the operations nalgebra cannot
//!   give for a generic `const D: usize`. These live here, in the lowest crate, so that every
//!   other crate can share them; with `default-features = false` this crate depends on nalgebra
//!   and thiserror only.
//!
//! Bad input (an empty set, a NaN coordinate, a radius that is zero, negative, not finite, or
//! whose square overflows the scalar type)
//! is a typed [`NeighborError`], never a panic.
//!
//! ```
//! use neighbors::{lattice, CellList, BruteForce, NeighborSearch, Radius, SearchMode};
//! // A 10 × 10 × 10 lattice of spacing 0.1 and a horizon of 3.015 spacings.
//! let pts = lattice::cell_centred::<f64, 3>([10, 10, 10], 0.1, [0.0; 3]);
//! let r = Radius::Uniform(0.3015);
//! let cells = CellList::new().find(&pts, r, SearchMode::Gather).unwrap();
//! let brute = BruteForce::new().find(&pts, r, SearchMode::Gather).unwrap();
//! assert_eq!(cells, brute);
//! // An interior particle of a cubic lattice has 122 neighbours within 3 spacings.
//! let centre = 5 * 100 + 5 * 10 + 5;
//! assert_eq!(cells.count(centre), 122);
//! ```
#![warn(missing_docs)]

mod brute;
mod cell_list;
mod error;
mod input;
#[cfg(feature = "kdtree")]
mod kdtree;
pub mod lattice;
mod list;
mod reorder;
mod scalar;
mod search;
pub mod simd;
pub mod snapshot;
pub mod tensor;

pub use brute::BruteForce;
pub use cell_list::CellList;
pub use error::NeighborError;
pub use input::{InputError, check_len, check_positions, check_positive};
#[cfg(feature = "kdtree")]
pub use kdtree::KdTreeSearch;
pub use list::NeighborList;
pub use reorder::{Permutation, morton_order};
pub use scalar::Real;
pub use search::{AnySearch, NeighborSearch, Radius, SearchMethod, SearchMode};
pub use tensor::{Dim, DimOps, rcond, rcond_of_inverse};
