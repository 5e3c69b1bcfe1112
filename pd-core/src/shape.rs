//! The reference shape tensor K (Eq. 6) and the force density of a stress field (Eqs. 4–5).
//!
//! K_A = Σ_B ω(|ξ|) ξ ⊗ ξ V_B with ξ = X_B − X_A over the family of A, and the force state
//! T_A⟨ξ⟩ = ω(|ξ|) P_A K_A⁻¹ ξ (Eq. 5). The force density of Eq. (4) is
//!
//! L_A = Σ_B [T_A⟨ξ_AB⟩ − T_B⟨ξ_BA⟩] V_B = Σ_B V_B [ω_A P_A K_A⁻¹ ξ_AB + ω_B P_B K_B⁻¹ ξ_AB],
//!
//! where ω_A uses A's horizon and ω_B B's. Each pair's contributions to A and B (times V_A and
//! V_B) are equal and opposite, so linear momentum is conserved exactly.

use crate::{InfluenceFunction, PdError};
use nalgebra::{SMatrix, SVector};
use neighbors::{NeighborList, Real};

/// Checks per-particle arrays of a body against its reference positions.
pub(crate) fn check_body<T: Real, const D: usize>(
    reference: &[SVector<T, D>],
    volumes: &[T],
    horizons: &[T],
    bonds: &NeighborList,
) -> Result<(), PdError> {
    let n = reference.len();
    for (what, got) in [
        ("volumes", volumes.len()),
        ("horizons", horizons.len()),
        ("bond list", bonds.len()),
    ] {
        if got != n {
            return Err(PdError::LengthMismatch {
                what,
                expected: n,
                got,
            });
        }
    }
    for (what, values) in [("volume", volumes), ("horizon", horizons)] {
        for (index, &v) in values.iter().enumerate() {
            if !(v.is_finite() && v > T::zero()) {
                return Err(PdError::InvalidParticleValue {
                    what,
                    index,
                    value: v.to_f64(),
                });
            }
        }
    }
    Ok(())
}

/// K_A of Eq. (6) for every particle, from the reference positions.
pub fn shape_tensors<T: Real, const D: usize, W: InfluenceFunction<T, D>>(
    influence: &W,
    reference: &[SVector<T, D>],
    volumes: &[T],
    horizons: &[T],
    bonds: &NeighborList,
) -> Result<Vec<SMatrix<T, D, D>>, PdError> {
    check_body(reference, volumes, horizons, bonds)?;
    Ok((0..reference.len())
        .map(|a| {
            let mut k = SMatrix::<T, D, D>::zeros();
            for &b in bonds.neighbors(a) {
                let b = b as usize;
                let xi = reference[b] - reference[a];
                let w = influence.omega(xi.norm(), horizons[a]) * volumes[b];
                k += (xi * w) * xi.transpose();
            }
            k
        })
        .collect())
}

/// The force density L_A (force per unit reference volume) of Eq. (4) for first
/// Piola–Kirchhoff stresses `p` and inverse shape tensors `k_inv`.
pub fn force_density<T: Real, const D: usize, W: InfluenceFunction<T, D>>(
    influence: &W,
    reference: &[SVector<T, D>],
    volumes: &[T],
    horizons: &[T],
    bonds: &NeighborList,
    p: &[SMatrix<T, D, D>],
    k_inv: &[SMatrix<T, D, D>],
) -> Result<Vec<SVector<T, D>>, PdError> {
    check_body(reference, volumes, horizons, bonds)?;
    for (what, got) in [
        ("stresses", p.len()),
        ("inverse shape tensors", k_inv.len()),
    ] {
        if got != reference.len() {
            return Err(PdError::LengthMismatch {
                what,
                expected: reference.len(),
                got,
            });
        }
    }
    Ok((0..reference.len())
        .map(|a| {
            let pk_a = p[a] * k_inv[a];
            let mut l = SVector::<T, D>::zeros();
            for &b in bonds.neighbors(a) {
                let b = b as usize;
                let xi = reference[b] - reference[a];
                let r = xi.norm();
                let t_ab = pk_a * xi * influence.omega(r, horizons[a]);
                let t_ba = p[b] * (k_inv[b] * (-xi)) * influence.omega(r, horizons[b]);
                l += (t_ab - t_ba) * volumes[b];
            }
            l
        })
        .collect())
}
