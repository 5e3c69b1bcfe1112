//! Equations of state of the explosive products: p(ρ, e) and the sound speed.
//!
//! `e` is always the *specific* internal energy (J/kg), the variable the SPH energy equation
//! (Eq. 33) advances. The sound speed is the isentropic derivative
//!
//! c² = (∂p/∂ρ)_s = (∂p/∂ρ)_e + (p/ρ²) (∂p/∂e)_ρ,
//!
//! which follows from de = (p/ρ²) dρ along an isentrope.
//!
//! - [`IdealGas`]: p = (γ − 1) ρ e (the paper's model of the TNT charge, Sec. 2.2 and 5.3).
//! - [`Jwl`]: Jones–Wilkins–Lee, in the form of PAPER-NOTES (Eq. 83 of the paper garbles it):
//!   p = A (1 − ω/(R₁V)) e^(−R₁V) + B (1 − ω/(R₂V)) e^(−R₂V) + ω E/V, with V = ρ₀/ρ the
//!   relative volume and E = ρ₀ e the internal energy per unit *initial* volume, so that
//!   ω E/V = ω ρ e. Parameter sets [`JwlParams::TNT`] and [`JwlParams::C4`] (Table 3 with the
//!   corrected B = 1.375e10 Pa).
//!
//! ```
//! use sph_core::{EquationOfState, Jwl, JwlParams};
//! let tnt = Jwl::<f64>::new(JwlParams::TNT).unwrap();
//! // Constant-volume detonation state: V = 1, E = E₀.
//! let p = tnt.pressure(1630.0, JwlParams::TNT.e0 / 1630.0);
//! assert!((p / 8.38e9 - 1.0).abs() < 1e-3);
//! let cj = JwlParams::TNT.chapman_jouguet();
//! assert!((cj.pressure / 21.0e9 - 1.0).abs() < 0.02);
//! ```

use crate::SphError;
use neighbors::Real;

/// An equation of state p(ρ, e) with its isentropic sound speed.
///
/// Implementations are small `Copy` values so that the solver's hot loops are monomorphised
/// over them (no dynamic dispatch per particle).
pub trait EquationOfState<T: Real>: Copy + Send + Sync + core::fmt::Debug {
    /// Name for reports and scene files.
    fn name(&self) -> &'static str;

    /// The parameters, in words, for error messages and provenance.
    fn describe(&self) -> String;

    /// Pressure at density `rho` (kg/m³) and specific internal energy `e` (J/kg).
    fn pressure(&self, rho: T, e: T) -> T;

    /// c² = (∂p/∂ρ)_s. Can be negative outside the range where the model is physical; callers
    /// decide what that means (the gas solver stops with [`SphError::NonPhysicalSoundSpeed`]).
    fn sound_speed2(&self, rho: T, e: T) -> T;

    /// Pressure and c² together (implementations share the exponentials).
    #[inline(always)]
    fn pressure_and_sound_speed2(&self, rho: T, e: T) -> (T, T) {
        (self.pressure(rho, e), self.sound_speed2(rho, e))
    }

    /// Checks a state of particle `index`: ρ finite and > 0, e finite and ≥ 0, c² finite and > 0.
    fn check_state(&self, index: usize, rho: T, e: T) -> Result<(), SphError> {
        if !(rho.is_finite() && rho > T::zero()) {
            return Err(SphError::InvalidState {
                what: "density",
                index,
                value: rho.to_f64(),
                expected: "a finite density > 0",
            });
        }
        if !(e.is_finite() && e >= T::zero()) {
            return Err(SphError::InvalidState {
                what: "specific internal energy",
                index,
                value: e.to_f64(),
                expected: "a finite energy >= 0",
            });
        }
        let c2 = self.sound_speed2(rho, e);
        if !(c2.is_finite() && c2 > T::zero()) {
            return Err(SphError::NonPhysicalSoundSpeed {
                eos: self.name(),
                params: self.describe(),
                index,
                rho: rho.to_f64(),
                e: e.to_f64(),
                c2: c2.to_f64(),
            });
        }
        Ok(())
    }
}

/// The ideal gas p = (γ − 1) ρ e, c² = γ (γ − 1) e.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdealGas<T> {
    gamma: T,
}

impl<T: Real> IdealGas<T> {
    /// An ideal gas with ratio of specific heats γ (finite, > 1).
    pub fn new(gamma: f64) -> Result<Self, SphError> {
        if !(gamma.is_finite() && gamma > 1.0) {
            return Err(SphError::InvalidParameter {
                name: "gamma",
                value: gamma,
                expected: "a finite ratio of specific heats > 1",
            });
        }
        Ok(Self { gamma: T::c(gamma) })
    }

    /// γ.
    pub fn gamma(&self) -> T {
        self.gamma
    }
}

impl<T: Real> EquationOfState<T> for IdealGas<T> {
    fn name(&self) -> &'static str {
        "ideal-gas"
    }
    fn describe(&self) -> String {
        format!("ideal gas, gamma = {}", self.gamma)
    }
    #[inline(always)]
    fn pressure(&self, rho: T, e: T) -> T {
        (self.gamma - T::one()) * rho * e
    }
    #[inline(always)]
    fn sound_speed2(&self, _rho: T, e: T) -> T {
        self.gamma * (self.gamma - T::one()) * e
    }
}

/// The constants of a JWL equation of state, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct JwlParams {
    /// Reference (initial) density ρ₀, kg/m³.
    pub rho0: f64,
    /// A, Pa.
    pub a: f64,
    /// B, Pa.
    pub b: f64,
    /// R₁ (dimensionless).
    pub r1: f64,
    /// R₂ (dimensionless).
    pub r2: f64,
    /// ω (Grüneisen coefficient at large expansion).
    pub omega: f64,
    /// E₀, detonation energy per unit initial volume, J/m³.
    pub e0: f64,
}

/// The Chapman–Jouguet state of a JWL parameter set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CjState {
    /// Detonation velocity D, m/s.
    pub velocity: f64,
    /// CJ pressure, Pa.
    pub pressure: f64,
    /// CJ relative volume V = ρ₀/ρ.
    pub relative_volume: f64,
    /// CJ density, kg/m³.
    pub density: f64,
    /// Internal energy per unit initial volume at CJ, J/m³.
    pub energy: f64,
}

impl JwlParams {
    /// TNT (Dobratz & Crawford, as in the issue): ρ₀ 1630 kg/m³, A 371.2 GPa, B 3.231 GPa,
    /// R₁ 4.15, R₂ 0.95, ω 0.30, E₀ 7.0 GJ/m³ (e₀ = E₀/ρ₀ = 4.29 MJ/kg).
    pub const TNT: JwlParams = JwlParams {
        rho0: 1630.0,
        a: 371.2e9,
        b: 3.231e9,
        r1: 4.15,
        r2: 0.95,
        omega: 0.30,
        e0: 7.0e9,
    };

    /// C4 (Table 3 of the paper with B = 1.375e10 Pa; the printed 1.38e9 is a typo, see
    /// PAPER-NOTES: it gives a CJ state of 23.2 GPa at 7,714 m/s instead of C4's ≈ 28 GPa at
    /// ≈ 8,190 m/s).
    pub const C4: JwlParams = JwlParams {
        rho0: 1601.0,
        a: 5.98e11,
        b: 1.375e10,
        r1: 4.5,
        r2: 1.5,
        omega: 0.32,
        e0: 8.70e9,
    };

    /// Specific detonation energy e₀ = E₀/ρ₀, J/kg.
    pub fn specific_energy(&self) -> f64 {
        self.e0 / self.rho0
    }

    /// The cold part f(V) = A (1 − ω/(R₁V)) e^(−R₁V) + B (1 − ω/(R₂V)) e^(−R₂V), Pa.
    pub fn cold(&self, v: f64) -> f64 {
        self.a * (1.0 - self.omega / (self.r1 * v)) * (-self.r1 * v).exp()
            + self.b * (1.0 - self.omega / (self.r2 * v)) * (-self.r2 * v).exp()
    }

    /// Pressure on the products' Hugoniot through the unreacted state (V = 1, p = 0,
    /// E = E₀): E = E₀ + p (1 − V)/2 together with p = f(V) + ω E/V.
    pub fn hugoniot_pressure(&self, v: f64) -> f64 {
        let w = self.omega;
        (self.cold(v) + w * self.e0 / v) / (1.0 - w * (1.0 - v) / (2.0 * v))
    }

    /// The Chapman–Jouguet state: the Rayleigh line p = ρ₀ D² (1 − V) tangent to the
    /// Hugoniot, i.e. the minimum of D²(V) = p_H(V) / (ρ₀ (1 − V)) over V < 1 (found by a scan
    /// and a golden-section refinement to 1e-12 in V).
    pub fn chapman_jouguet(&self) -> CjState {
        // The Hugoniot's denominator vanishes at V = ω/(2 + ω); search above it.
        let lo = self.omega / (2.0 + self.omega) + 1e-6;
        let d2 = |v: f64| self.hugoniot_pressure(v) / (self.rho0 * (1.0 - v));
        let n = 2000;
        let (mut best, mut best_v) = (f64::INFINITY, lo);
        for i in 0..n {
            let v = lo + (1.0 - 1e-6 - lo) * i as f64 / (n - 1) as f64;
            let d = d2(v);
            if d > 0.0 && d < best {
                best = d;
                best_v = v;
            }
        }
        let step = (1.0 - lo) / (n - 1) as f64;
        let (mut a, mut b) = ((best_v - step).max(lo), (best_v + step).min(1.0 - 1e-9));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        while b - a > 1e-12 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if d2(c) < d2(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let v = 0.5 * (a + b);
        let p = self.hugoniot_pressure(v);
        CjState {
            velocity: d2(v).sqrt(),
            pressure: p,
            relative_volume: v,
            density: self.rho0 / v,
            energy: self.e0 + 0.5 * p * (1.0 - v),
        }
    }
}

/// The JWL equation of state in the variables (ρ, e):
/// p = A (1 − ω/(R₁V)) e^(−R₁V) + B (1 − ω/(R₂V)) e^(−R₂V) + ω ρ e, V = ρ₀/ρ.
///
/// Sound speed: with f the cold part, (∂p/∂ρ)_e = −f′(V) V/ρ + ω e and (∂p/∂e)_ρ = ω ρ, so
/// c² = −f′(V) V/ρ + ω e + ω p/ρ, where
/// f′(V) = Σ_i A_i e^(−R_i V) (ω/(R_i V²) + ω/V − R_i).
///
/// c² > 0 wherever e ≥ 0 and V is above a small threshold (0.16 for TNT, 0.15 for C4; see
/// [`Jwl::min_relative_volume_for_real_sound_speed`]), far below any compression the products
/// meet (the CJ state is at V ≈ 0.73–0.75). At large expansion the exponentials vanish and the
/// model becomes the ideal gas with γ = 1 + ω.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jwl<T> {
    rho0: T,
    a: T,
    b: T,
    r1: T,
    r2: T,
    omega: T,
    params: JwlParams,
}

impl<T: Real> Jwl<T> {
    /// A JWL model; every constant must be finite, ρ₀, R₁, R₂ and ω positive, E₀ ≥ 0.
    pub fn new(p: JwlParams) -> Result<Self, SphError> {
        let positive = |name, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SphError::InvalidParameter {
                    name,
                    value,
                    expected: "a finite value > 0",
                })
            }
        };
        positive("jwl.rho0", p.rho0)?;
        positive("jwl.r1", p.r1)?;
        positive("jwl.r2", p.r2)?;
        positive("jwl.omega", p.omega)?;
        for (name, value) in [("jwl.a", p.a), ("jwl.b", p.b)] {
            if !value.is_finite() {
                return Err(SphError::InvalidParameter {
                    name,
                    value,
                    expected: "a finite pressure in Pa",
                });
            }
        }
        if !(p.e0.is_finite() && p.e0 >= 0.0) {
            return Err(SphError::InvalidParameter {
                name: "jwl.e0",
                value: p.e0,
                expected: "a finite energy per unit initial volume >= 0 (J/m³)",
            });
        }
        Ok(Self {
            rho0: T::c(p.rho0),
            a: T::c(p.a),
            b: T::c(p.b),
            r1: T::c(p.r1),
            r2: T::c(p.r2),
            omega: T::c(p.omega),
            params: p,
        })
    }

    /// The constants.
    pub fn params(&self) -> &JwlParams {
        &self.params
    }

    /// The smallest relative volume V above which c² > 0 for every e ≥ 0 (bisection on c² at
    /// e = 0, which is the smallest c² at given V since c² grows with e). Below it, at low
    /// energy, the JWL fit is outside its range: c² < 0.
    pub fn min_relative_volume_for_real_sound_speed(&self) -> f64 {
        let f = Jwl::<f64>::new(self.params).expect("validated");
        let c2 = |v: f64| f.sound_speed2(f.params.rho0 / v, 0.0);
        // c² at e = 0 is (V/ρ₀) Σ A_i e^(−R_i V) (R_i V − ω(1+ω)/(R_i V)): positive at large V.
        let (mut lo, mut hi) = (1e-3, 1.0);
        if c2(lo) > 0.0 {
            return lo;
        }
        while c2(hi) <= 0.0 {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if c2(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }

    #[inline(always)]
    fn parts(&self, rho: T) -> (T, T) {
        // f(V) and V f'(V).
        let v = self.rho0 / rho;
        let w = self.omega;
        let e1 = (-self.r1 * v).exp();
        let e2 = (-self.r2 * v).exp();
        let f = self.a * (T::one() - w / (self.r1 * v)) * e1
            + self.b * (T::one() - w / (self.r2 * v)) * e2;
        // V f'(V) = Σ A_i e^(−R_i V) (ω/(R_i V) + ω − R_i V)
        let vfp = self.a * e1 * (w / (self.r1 * v) + w - self.r1 * v)
            + self.b * e2 * (w / (self.r2 * v) + w - self.r2 * v);
        (f, vfp)
    }
}

impl<T: Real> EquationOfState<T> for Jwl<T> {
    fn name(&self) -> &'static str {
        "jwl"
    }
    fn describe(&self) -> String {
        let p = &self.params;
        format!(
            "JWL rho0 = {}, A = {:e}, B = {:e}, R1 = {}, R2 = {}, omega = {}, E0 = {:e}",
            p.rho0, p.a, p.b, p.r1, p.r2, p.omega, p.e0
        )
    }
    #[inline(always)]
    fn pressure(&self, rho: T, e: T) -> T {
        self.parts(rho).0 + self.omega * rho * e
    }
    #[inline(always)]
    fn sound_speed2(&self, rho: T, e: T) -> T {
        self.pressure_and_sound_speed2(rho, e).1
    }
    #[inline(always)]
    fn pressure_and_sound_speed2(&self, rho: T, e: T) -> (T, T) {
        let (f, vfp) = self.parts(rho);
        let p = f + self.omega * rho * e;
        let c2 = (-vfp + self.omega * p) / rho + self.omega * e;
        (p, c2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// c² by a central difference of p along the isentrope de/dρ = p/ρ² (integrated by RK4 in
    /// 64 sub-steps from ρ to ρ(1 ± δ)).
    fn isentropic_fd<E: EquationOfState<f64>>(eos: &E, rho: f64, e: f64) -> f64 {
        let delta = 1e-4;
        let follow = |rho_to: f64| {
            let n = 64;
            let h = (rho_to - rho) / n as f64;
            let (mut r, mut en) = (rho, e);
            let f = |r: f64, en: f64| eos.pressure(r, en) / (r * r);
            for _ in 0..n {
                let k1 = f(r, en);
                let k2 = f(r + 0.5 * h, en + 0.5 * h * k1);
                let k3 = f(r + 0.5 * h, en + 0.5 * h * k2);
                let k4 = f(r + h, en + h * k3);
                en += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
                r += h;
            }
            eos.pressure(r, en)
        };
        let (rp, rm) = (rho * (1.0 + delta), rho * (1.0 - delta));
        (follow(rp) - follow(rm)) / (rp - rm)
    }

    #[test]
    fn sound_speed_is_the_isentropic_derivative() {
        let ideal = IdealGas::<f64>::new(1.4).unwrap();
        let tnt = Jwl::<f64>::new(JwlParams::TNT).unwrap();
        let c4 = Jwl::<f64>::new(JwlParams::C4).unwrap();
        // States from the CJ compression (V ≈ 0.7) to strong expansion (V = 1000), energies from
        // nearly cold to twice e₀. Tolerance: the O(δ²) = 1e-8 truncation of the central
        // difference, amplified by cancellation in p(ρ±) − p(ρ−) (≈ 1e-16/1e-4).
        for (jwl, rho0, e0) in [(tnt, 1630.0, 4.29e6), (c4, 1601.0, 5.43e6)] {
            for v in [0.7, 1.0, 2.0, 10.0, 1000.0] {
                for ef in [0.01, 0.5, 1.0, 2.0] {
                    let (rho, e) = (rho0 / v, ef * e0);
                    let exact = jwl.sound_speed2(rho, e);
                    let fd = isentropic_fd(&jwl, rho, e);
                    assert!(
                        (exact - fd).abs() < 1e-6 * exact,
                        "{} V = {v} e = {e}: c² = {exact}, finite difference {fd}",
                        jwl.name()
                    );
                }
            }
        }
        for (rho, e) in [(1.0, 2.5), (0.125, 2.0), (1e-6, 1e-3)] {
            let exact = ideal.sound_speed2(rho, e);
            let fd = isentropic_fd(&ideal, rho, e);
            assert!((exact - fd).abs() < 1e-6 * exact);
            // And the closed form γ p/ρ.
            assert!((exact - 1.4 * ideal.pressure(rho, e) / rho).abs() < 1e-14 * exact);
        }
    }

    #[test]
    fn jwl_at_large_expansion_is_an_ideal_gas_with_gamma_one_plus_omega() {
        for p in [JwlParams::TNT, JwlParams::C4] {
            let jwl = Jwl::<f64>::new(p).unwrap();
            let ideal = IdealGas::<f64>::new(1.0 + p.omega).unwrap();
            let e = p.specific_energy();
            // The exponential terms fall as e^(−R₂V); at V = 50 they are below 1e-17 of ωρe.
            // Between: the relative difference decreases monotonically.
            let mut last = f64::INFINITY;
            for v in [2.0, 5.0, 10.0, 20.0, 50.0, 1e3, 1e6] {
                let rho = p.rho0 / v;
                let dp = (jwl.pressure(rho, e) / ideal.pressure(rho, e) - 1.0).abs();
                let dc = (jwl.sound_speed2(rho, e) / ideal.sound_speed2(rho, e) - 1.0).abs();
                // Monotone until round-off (a few ulps) is reached.
                assert!(dp <= last || dp < 1e-15, "V = {v}");
                last = dp;
                if v >= 50.0 {
                    assert!(dp < 1e-14 && dc < 1e-14, "V = {v}: {dp} {dc}");
                }
            }
        }
    }

    #[test]
    fn tnt_constant_volume_state_is_8_38_gpa() {
        let tnt = Jwl::<f64>::new(JwlParams::TNT).unwrap();
        let p = tnt.pressure(1630.0, JwlParams::TNT.specific_energy());
        // The value quoted to three digits in PAPER-NOTES and the issue.
        assert!((p - 8.38e9).abs() < 0.005e9, "p(ρ₀, e₀) = {p}");
        let tnt32 = Jwl::<f32>::new(JwlParams::TNT).unwrap();
        let p32 = tnt32.pressure(1630.0, 4.294_478e6);
        assert!((p32 as f64 / p - 1.0).abs() < 1e-5);
    }

    #[test]
    fn chapman_jouguet_states_of_tnt_and_c4() {
        // Reference values: TNT ≈ 21.0 GPa at ≈ 6,930 m/s (Dobratz & Crawford), C4 ≈ 28 GPa at
        // ≈ 8,190 m/s; the issue asks for 2 %.
        let tnt = JwlParams::TNT.chapman_jouguet();
        assert!((tnt.pressure / 21.0e9 - 1.0).abs() < 0.02, "{tnt:?}");
        assert!((tnt.velocity / 6930.0 - 1.0).abs() < 0.02, "{tnt:?}");
        let c4 = JwlParams::C4.chapman_jouguet();
        assert!((c4.pressure / 28.0e9 - 1.0).abs() < 0.02, "{c4:?}");
        assert!((c4.velocity / 8190.0 - 1.0).abs() < 0.02, "{c4:?}");
        // The tangency: Rayleigh slope equals the Hugoniot slope (CJ condition), checked by a
        // central difference of p_H.
        for (p, cj) in [(JwlParams::TNT, tnt), (JwlParams::C4, c4)] {
            let v = cj.relative_volume;
            let dv = 1e-5;
            let slope = (p.hugoniot_pressure(v + dv) - p.hugoniot_pressure(v - dv)) / (2.0 * dv);
            let rayleigh = -p.rho0 * cj.velocity * cj.velocity;
            assert!(
                (slope / rayleigh - 1.0).abs() < 1e-4,
                "{slope} vs {rayleigh}"
            );
            // At CJ the flow behind the front is sonic: D = u + c.
            let jwl = Jwl::<f64>::new(p).unwrap();
            let c = jwl.sound_speed2(cj.density, cj.energy / p.rho0).sqrt();
            let u = cj.velocity * (1.0 - v);
            assert!(
                (u + c) / cj.velocity - 1.0 < 1e-4,
                "u + c = {} D = {}",
                u + c,
                cj.velocity
            );
        }
        // The misprinted B = 1.38e9 of Table 3 gives 23.2 GPa and 7,714 m/s (PAPER-NOTES).
        let typo = JwlParams {
            b: 1.38e9,
            ..JwlParams::C4
        }
        .chapman_jouguet();
        assert!((typo.pressure / 23.2e9 - 1.0).abs() < 0.01, "{typo:?}");
        assert!((typo.velocity / 7714.0 - 1.0).abs() < 0.01, "{typo:?}");
    }

    #[test]
    fn jwl_sound_speed_is_real_over_the_range_the_solver_meets() {
        for p in [JwlParams::TNT, JwlParams::C4] {
            let jwl = Jwl::<f64>::new(p).unwrap();
            let vmin = jwl.min_relative_volume_for_real_sound_speed();
            // Far below the strongest compression products see (CJ at V ≈ 0.73–0.75, a
            // reflected detonation at a rigid wall ≈ 0.6).
            assert!(vmin < 0.2, "{vmin}");
            // Positive from V = 0.3 (well beyond the CJ compression) to 10⁸ and e from 0 to
            // 10 e₀.
            let e0 = p.specific_energy();
            let mut v = 0.3;
            while v < 1e8 {
                for ef in [0.0, 1e-6, 0.01, 0.1, 1.0, 10.0] {
                    let c2 = jwl.sound_speed2(p.rho0 / v, ef * e0);
                    // Cold products (e = 0) at extreme expansion: the exponentials underflow
                    // and c² → 0⁺, which is the physical limit (no sound in a cold vacuum).
                    let ok = if ef == 0.0 { c2 >= 0.0 } else { c2 > 0.0 };
                    assert!(ok && c2.is_finite(), "V = {v} e = {} c² = {c2}", ef * e0);
                }
                v *= 1.1;
            }
            // Outside: just below the threshold and cold, c² < 0, and the state check says so.
            let rho = p.rho0 / (0.9 * vmin);
            assert!(jwl.sound_speed2(rho, 0.0) < 0.0);
            let err = jwl.check_state(7, rho, 0.0).unwrap_err();
            assert!(matches!(
                err,
                SphError::NonPhysicalSoundSpeed { index: 7, .. }
            ));
            assert!(err.to_string().contains("R1"), "{err}");
            // f32 agrees with f64 where the solver works.
            let j32 = Jwl::<f32>::new(p).unwrap();
            for v in [0.7f64, 1.0, 10.0, 1e4] {
                let (r, e) = (p.rho0 / v, e0);
                let a = jwl.sound_speed2(r, e);
                let b = j32.sound_speed2(r as f32, e as f32) as f64;
                assert!((a / b - 1.0).abs() < 1e-4, "V = {v}: {a} {b}");
            }
        }
    }

    #[test]
    fn bad_parameters_and_states_are_named_errors() {
        for g in [1.0, 0.5, -1.4, f64::NAN, f64::INFINITY] {
            let e = IdealGas::<f64>::new(g).unwrap_err();
            assert!(matches!(
                e,
                SphError::InvalidParameter { name: "gamma", .. }
            ));
            assert!(e.to_string().starts_with("gamma = "), "{e}");
        }
        let bad = JwlParams {
            r2: -0.95,
            ..JwlParams::TNT
        };
        assert!(matches!(
            Jwl::<f64>::new(bad),
            Err(SphError::InvalidParameter { name: "jwl.r2", .. })
        ));
        let bad = JwlParams {
            e0: -1.0,
            ..JwlParams::TNT
        };
        assert!(matches!(
            Jwl::<f64>::new(bad),
            Err(SphError::InvalidParameter { name: "jwl.e0", .. })
        ));
        let ideal = IdealGas::<f64>::new(1.4).unwrap();
        let e = ideal.check_state(3, -1.0, 1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "density of particle 3 is -1; expected a finite density > 0"
        );
        let e = ideal.check_state(4, 1.0, -0.5).unwrap_err();
        assert!(matches!(
            e,
            SphError::InvalidState {
                what: "specific internal energy",
                index: 4,
                ..
            }
        ));
        // A cold ideal gas has no sound speed: e = 0 is allowed by the energy check but not as
        // an initial state of a solver (c = 0 gives no time step).
        assert!(matches!(
            ideal.check_state(0, 1.0, 0.0),
            Err(SphError::NonPhysicalSoundSpeed { .. })
        ));
        // JWL constants that make c² < 0 at the initial state: a large negative B.
        let odd = Jwl::<f64>::new(JwlParams {
            b: -5e11,
            ..JwlParams::TNT
        })
        .unwrap();
        let e = odd.check_state(0, 1630.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("B = -5e11"), "{e}");
    }
}
