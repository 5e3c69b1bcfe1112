//! The scalar type of every numerical trait in the workspace.
//!
//! [`Real`] is a closed trait, implemented for exactly `f32` and `f64`. Its methods come from one
//! source only, [`nalgebra::RealField`] (`sqrt`, `abs`, `exp`, `powi`, `max`, …). We deliberately
//! do not also bound by `num_traits::Float`: the two traits define the same method names and
//! every call site would become ambiguous (E0034).
//!
//! ```
//! use neighbors::Real;
//! fn hypot<T: Real>(a: T, b: T) -> T {
//!     (a * a + b * b).sqrt()
//! }
//! assert_eq!(hypot(3.0_f32, 4.0), 5.0);
//! assert_eq!(hypot(3.0_f64, 4.0), 5.0);
//! assert_eq!(<f32 as Real>::c(0.5), 0.5_f32);
//! ```

use core::fmt::{Debug, Display, LowerExp};
use nalgebra::RealField;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point scalar: `f32` or `f64`, nothing else.
///
/// Numerical code in the workspace is written once, generic over `T: Real`, and instantiated for
/// both precisions. Constants are written as `f64` literals and converted with [`Real::c`].
pub trait Real:
    RealField
    + Copy
    + Default
    + Send
    + Sync
    + Display
    + LowerExp
    + Debug
    + crate::snapshot::Snapshot
    + 'static
    + sealed::Sealed
{
    /// Machine epsilon of the type (the gap between 1 and the next representable value).
    const EPSILON: Self;
    /// Largest finite value.
    const MAX: Self;
    /// `"f32"` or `"f64"`, for reports and provenance.
    const NAME: &'static str;

    /// Converts an `f64` constant to this type (rounding to nearest for `f32`).
    fn c(x: f64) -> Self;
    /// Converts to `f64` (exact for both types).
    fn to_f64(self) -> f64;
    /// Converts a count to this type. (Named so as not to collide with
    /// `num_traits::FromPrimitive::from_usize`, which `RealField` brings into scope.)
    fn count(n: usize) -> Self {
        Self::c(n as f64)
    }
}

impl Real for f32 {
    const EPSILON: Self = f32::EPSILON;
    const MAX: Self = f32::MAX;
    const NAME: &'static str = "f32";
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    const EPSILON: Self = f64::EPSILON;
    const MAX: Self = f64::MAX;
    const NAME: &'static str = "f64";
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}
