//! # coupling
//!
//! Where peridynamics and SPH meet (Sec. 3 of Fan, Bergel & Li). `pd-core` and `sph-core` do
//! not know each other; this crate composes them.
//!
//! [`interphase`] holds the interphase zone: the mixed neighbourhoods, the cross-species forces
//! in the current configuration with the mixed correction tensors, their stress power for the
//! energy budget, and the conversions of Eqs. (36)–(39).
//!
//! [`KernelInfluence`] is the one generic adapter that turns any SPH [`Kernel`] into a
//! peridynamic [`InfluenceFunction`] by ω(r) = −W′(r)/r (Eq. 47) with the horizon equal to the
//! kernel's support (Eq. 46). With it the PD shape tensor K equals the SPH correction matrix M
//! (Eq. 48) and the PD force equals the SPH force for any stress field (Eq. 49); the workspace's
//! `tests` crate checks both on random particle clouds.
//!
//! ```
//! use coupling::KernelInfluence;
//! use pd_core::InfluenceFunction;
//! use sph_core::{Gaussian, Kernel};
//!
//! // Eq. (51): for the Gaussian, ω = (2/h²) W.
//! let g = Gaussian::default();
//! let omega = KernelInfluence::new(g);
//! let (delta, r) = (0.9, 0.2);
//! let h = delta / 3.0; // the horizon is the kernel's support, 3h for this cut-off
//! let w = <Gaussian as Kernel<f64, 3>>::w(&g, r, h);
//! let o = <KernelInfluence<Gaussian> as InfluenceFunction<f64, 3>>::omega(&omega, r, delta);
//! assert!((o - 2.0 / (h * h) * w).abs() < 1e-12 * o);
//! ```
#![warn(missing_docs)]

pub mod interphase;
pub mod solver;
pub use interphase::{
    CouplingError, InterphaseZone, PairState, Species, gas_as_solid, mixed_corrections,
    solid_as_gas,
};
pub use solver::{CoupledEnergies, CoupledSolver};

use neighbors::{Dim, DimOps, Real};
use pd_core::InfluenceFunction;
use sph_core::Kernel;

/// The influence function equivalent to an SPH kernel: ω(r) = −W′(r)/r with h = δ/κ, where κ
/// is the kernel's support factor, so that the horizon δ is the kernel's support (Eq. 46).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KernelInfluence<K> {
    kernel: K,
}

impl<K> KernelInfluence<K> {
    /// The influence function of `kernel`.
    pub fn new(kernel: K) -> Self {
        Self { kernel }
    }

    /// The kernel it is made of.
    pub fn kernel(&self) -> &K {
        &self.kernel
    }
}

impl<T: Real, const D: usize, K: Kernel<T, D>> InfluenceFunction<T, D> for KernelInfluence<K>
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        self.kernel.name()
    }

    #[inline(always)]
    fn omega(&self, r: T, horizon: T) -> T {
        if r > horizon {
            return T::zero();
        }
        let h = horizon / self.kernel.support_factor();
        -self.kernel.dw_dr_over_r(r, h)
    }
}
