//! Pressure and sound speed of the scene's gases, for validating initial states only.
//!
//! The solvers use sph-core's `EquationOfState`; these few lines let `pdsph check` reject an
//! initial state with negative energy or c² ≤ 0 without depending on a solver crate.

use super::model::{IdealGasMaterial, JwlMaterial};

/// Ideal gas p = (γ − 1) ρ e.
pub fn ideal_gas_pressure(m: &IdealGasMaterial, rho: f64, e: f64) -> f64 {
    (m.gamma - 1.0) * rho * e
}

/// Ideal gas e from p.
pub fn ideal_gas_energy(m: &IdealGasMaterial, rho: f64, p: f64) -> f64 {
    p / ((m.gamma - 1.0) * rho)
}

/// Ideal gas c² = γ (γ − 1) e.
pub fn ideal_gas_sound_speed2(m: &IdealGasMaterial, _rho: f64, e: f64) -> f64 {
    m.gamma * (m.gamma - 1.0) * e
}

/// The cold part f(V) of JWL and its derivative f′(V).
fn jwl_cold(m: &JwlMaterial, v: f64) -> (f64, f64) {
    let e1 = (-m.r1 * v).exp();
    let e2 = (-m.r2 * v).exp();
    let f = m.a * (1.0 - m.omega / (m.r1 * v)) * e1 + m.b * (1.0 - m.omega / (m.r2 * v)) * e2;
    // d/dV [A (1 − ω/(R V)) e^(−R V)] = A e^(−R V) (ω/(R V²) − R + ω/V).
    let df = m.a * e1 * (m.omega / (m.r1 * v * v) - m.r1 + m.omega / v)
        + m.b * e2 * (m.omega / (m.r2 * v * v) - m.r2 + m.omega / v);
    (f, df)
}

/// JWL pressure p(ρ, e) = f(V) + ω ρ e, V = ρ₀/ρ (ω E / V with E = ρ₀ e).
pub fn jwl_pressure(m: &JwlMaterial, rho: f64, e: f64) -> f64 {
    let v = m.reference_density / rho;
    jwl_cold(m, v).0 + m.omega * rho * e
}

/// JWL e from p at density ρ.
pub fn jwl_energy(m: &JwlMaterial, rho: f64, p: f64) -> f64 {
    let v = m.reference_density / rho;
    (p - jwl_cold(m, v).0) / (m.omega * rho)
}

/// JWL c² = (∂p/∂ρ)_e + (p/ρ²)(∂p/∂e)_ρ = −(V/ρ) f′(V) + ω e + ω p/ρ.
pub fn jwl_sound_speed2(m: &JwlMaterial, rho: f64, e: f64) -> f64 {
    let v = m.reference_density / rho;
    let (_, df) = jwl_cold(m, v);
    let p = jwl_pressure(m, rho, e);
    -(v / rho) * df + m.omega * e + m.omega * p / rho
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tnt() -> JwlMaterial {
        JwlMaterial {
            reference_density: 1630.0,
            a: 371.2e9,
            b: 3.231e9,
            r1: 4.15,
            r2: 0.95,
            omega: 0.30,
            detonation_energy: 7.0e9,
        }
    }

    #[test]
    fn tnt_constant_volume_state() {
        // PAPER-NOTES: p(ρ₀, e₀) = 8.38 GPa for TNT.
        let m = tnt();
        let p = jwl_pressure(&m, 1630.0, 7.0e9 / 1630.0);
        assert!((p - 8.38e9).abs() < 0.005e9, "{p}");
        let e = jwl_energy(&m, 1630.0, p);
        assert!((e - 7.0e9 / 1630.0).abs() < 1e-6 * e);
    }

    #[test]
    fn sound_speed_against_isentropic_difference() {
        // Along an isentrope de = p/ρ² dρ; c² = dp/dρ there. Central difference, step 1e-4 ρ:
        // truncation ~1e-8 relative, round-off ~1e-12/1e-4: 1e-6 is a safe bound.
        let m = tnt();
        for (rho, e) in [(1630.0, 4.29e6), (800.0, 2.0e6), (3000.0, 5.0e6)] {
            let h = 1e-4 * rho;
            let p0 = jwl_pressure(&m, rho, e);
            let de = p0 / (rho * rho) * h;
            let dp = jwl_pressure(&m, rho + h, e + de) - jwl_pressure(&m, rho - h, e - de);
            let c2_fd = dp / (2.0 * h);
            let c2 = jwl_sound_speed2(&m, rho, e);
            assert!((c2 - c2_fd).abs() < 1e-6 * c2, "{rho}: {c2} vs {c2_fd}");
        }
        let g = IdealGasMaterial { gamma: 1.4 };
        assert!((ideal_gas_sound_speed2(&g, 1.0, 2.5) - 1.4).abs() < 1e-15);
        assert!((ideal_gas_pressure(&g, 1.0, 2.5) - 1.0).abs() < 1e-15);
        assert!((ideal_gas_energy(&g, 1.0, 1.0) - 2.5).abs() < 1e-15);
    }
}
