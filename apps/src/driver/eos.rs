//! One equation-of-state type for the driver's gas stage: the EOS is evaluated once per
//! particle per step (never per pair), so a `match` there costs nothing measurable, while a
//! type parameter would multiply the gas solver's instantiations by the number of EOS.

use neighbors::Real;
use pdsph_io::scene::model::JwlMaterial;
use sph_core::{EquationOfState, IdealGas, Jwl, JwlParams};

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

/// The JWL constants of a scene's `jwl` material.
pub fn jwl_params(j: &JwlMaterial) -> JwlParams {
    JwlParams {
        rho0: j.reference_density,
        a: j.a,
        b: j.b,
        r1: j.r1,
        r2: j.r2,
        omega: j.omega,
        e0: j.detonation_energy,
    }
}
