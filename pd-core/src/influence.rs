//! Influence functions ω(|ξ|) of the bond families (Eqs. 5–7 and 40).
//!
//! An influence function weights a bond by its reference length. The only requirement of the
//! theory (Eq. 40) is ω > 0 inside the horizon and ω = 0 outside; our contract adds that
//! `omega(r, δ)` returns exactly zero for r > δ, so a bond list built with a larger radius
//! (e.g. a symmetric list for variable horizons) may be used unchanged.
//!
//! The choices here are peridynamics' own. The influence function equivalent to an SPH kernel
//! (ω = −W′/r, Eq. 47) is an adapter in the `coupling` crate, where the two methods meet.
//!
//! ```
//! use pd_core::{Conical, InfluenceFunction};
//! assert_eq!(<Conical as InfluenceFunction<f64, 3>>::omega(&Conical, 0.25, 1.0), 0.75);
//! assert_eq!(<Conical as InfluenceFunction<f64, 3>>::omega(&Conical, 1.5, 1.0), 0.0);
//! ```

use neighbors::Real;

/// A scalar influence function ω(r) of the reference bond length r, for a family of horizon δ.
pub trait InfluenceFunction<T: Real, const D: usize>:
    Copy + Send + Sync + core::fmt::Debug
{
    /// Name for reports and scene files.
    fn name(&self) -> &'static str;
    /// ω(r) for a bond of reference length `r` in a family of horizon `horizon`; zero for
    /// r > horizon.
    fn omega(&self, r: T, horizon: T) -> T;
}

/// ω = 1 inside the horizon.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Constant;

/// ω = 1 − r/δ (a cone), continuous at the horizon.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Conical;

/// ω = 1 − (r/δ)², continuous at the horizon.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Parabolic;

/// ω = exp(−(r/ℓ)²) with ℓ = δ/3, truncated at the horizon (where it is e⁻⁹ ≈ 1.2e-4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GaussianInfluence;

impl<T: Real, const D: usize> InfluenceFunction<T, D> for Constant {
    fn name(&self) -> &'static str {
        "constant"
    }
    #[inline(always)]
    fn omega(&self, r: T, horizon: T) -> T {
        if r <= horizon { T::one() } else { T::zero() }
    }
}

impl<T: Real, const D: usize> InfluenceFunction<T, D> for Conical {
    fn name(&self) -> &'static str {
        "conical"
    }
    #[inline(always)]
    fn omega(&self, r: T, horizon: T) -> T {
        if r <= horizon {
            T::one() - r / horizon
        } else {
            T::zero()
        }
    }
}

impl<T: Real, const D: usize> InfluenceFunction<T, D> for Parabolic {
    fn name(&self) -> &'static str {
        "parabolic"
    }
    #[inline(always)]
    fn omega(&self, r: T, horizon: T) -> T {
        if r <= horizon {
            let q = r / horizon;
            T::one() - q * q
        } else {
            T::zero()
        }
    }
}

impl<T: Real, const D: usize> InfluenceFunction<T, D> for GaussianInfluence {
    fn name(&self) -> &'static str {
        "gaussian"
    }
    #[inline(always)]
    fn omega(&self, r: T, horizon: T) -> T {
        if r <= horizon {
            let q = T::c(3.0) * r / horizon;
            (-q * q).exp()
        } else {
            T::zero()
        }
    }
}
