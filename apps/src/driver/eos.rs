//! One equation-of-state type for the driver's gas stage: the EOS is evaluated once per
//! particle per step (never per pair), so a `match` there costs nothing measurable, while a
//! type parameter would multiply the gas solver's instantiations by the number of EOS.

use neighbors::Real;
use sph_core::{EquationOfState, IdealGas, Jwl};

/// The ideal gas or JWL.
#[derive(Clone, Copy, Debug)]
pub enum AnyEos<T: Real> {
    /// p = (γ − 1) ρ e.
    Ideal(IdealGas<T>),
    /// Jones–Wilkins–Lee.
    Jwl(Jwl<T>),
}

impl<T: Real> EquationOfState<T> for AnyEos<T> {
    fn name(&self) -> &'static str {
        match self {
            AnyEos::Ideal(e) => e.name(),
            AnyEos::Jwl(e) => e.name(),
        }
    }
    fn describe(&self) -> String {
        match self {
            AnyEos::Ideal(e) => e.describe(),
            AnyEos::Jwl(e) => e.describe(),
        }
    }
    #[inline]
    fn pressure(&self, rho: T, e: T) -> T {
        match self {
            AnyEos::Ideal(m) => m.pressure(rho, e),
            AnyEos::Jwl(m) => m.pressure(rho, e),
        }
    }
    #[inline]
    fn sound_speed2(&self, rho: T, e: T) -> T {
        match self {
            AnyEos::Ideal(m) => m.sound_speed2(rho, e),
            AnyEos::Jwl(m) => m.sound_speed2(rho, e),
        }
    }
    #[inline]
    fn pressure_and_sound_speed2(&self, rho: T, e: T) -> (T, T) {
        match self {
            AnyEos::Ideal(m) => m.pressure_and_sound_speed2(rho, e),
            AnyEos::Jwl(m) => m.pressure_and_sound_speed2(rho, e),
        }
    }
}
