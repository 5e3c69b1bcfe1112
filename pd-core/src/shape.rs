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
use neighbors::{NeighborList, Real, check_len, check_positions, check_positive};

/// Checks per-particle arrays of a body against its reference positions.
pub(crate) fn check_body<T: Real, const D: usize>(
    reference: &[SVector<T, D>],
    volumes: &[T],
    horizons: &[T],
    bonds: &NeighborList,
) -> Result<(), PdError> {
    let n = reference.len();
    check_positions(reference)?;
    check_len("volumes", n, volumes.len())?;
    check_len("horizons", n, horizons.len())?;
    check_len("bond list", n, bonds.len())?;
    check_positive("volume", volumes)?;
    check_positive("horizon", horizons)?;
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
    check_len("stresses", reference.len(), p.len())?;
    check_len("inverse shape tensors", reference.len(), k_inv.len())?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Conical, Constant};
    use nalgebra::{Matrix3, Vector3};
    use neighbors::{CellList, NeighborSearch, Radius, SearchMode, lattice};

    #[test]
    fn lattice_shape_tensor_is_the_closed_form_sum() {
        // Constant influence: K = Σ ξ⊗ξ V, isotropic on a cubic lattice with
        // K_xx = (1/3) Σ |ξ|² V over the 122 bonds within 3.015 Δ.
        let x = lattice::cell_centred::<f64, 3>([9, 9, 9], 1.0, [0.0; 3]);
        let (v, delta) = (vec![1.0; x.len()], vec![3.015; x.len()]);
        let bonds = CellList::new()
            .find(&x, Radius::Uniform(3.015), SearchMode::Gather)
            .unwrap();
        let k = shape_tensors(&Constant, &x, &v, &delta, &bonds).unwrap();
        let c = 4 * 81 + 4 * 9 + 4;
        let mut sum_r2 = 0.0;
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                for l in -3i32..=3 {
                    let r2 = (i * i + j * j + l * l) as f64;
                    if r2 > 0.0 && r2 <= 9.0 {
                        sum_r2 += r2;
                    }
                }
            }
        }
        assert!((k[c] - Matrix3::identity() * (sum_r2 / 3.0)).norm() < 1e-10);
        // The conical influence weighs long bonds less, so its K is smaller.
        let kc = shape_tensors(&Conical, &x, &v, &delta, &bonds).unwrap();
        assert!(kc[c][(0, 0)] < k[c][(0, 0)]);
    }

    #[test]
    fn uniform_stress_has_zero_force_density_in_the_bulk_and_conserves_momentum() {
        let x = lattice::cell_centred::<f64, 3>([7, 7, 7], 1.0, [0.0; 3]);
        let n = x.len();
        let (v, delta) = (vec![1.0; n], vec![2.015; n]);
        let bonds = CellList::new()
            .find(&x, Radius::Uniform(2.015), SearchMode::Gather)
            .unwrap();
        let k = shape_tensors(&Constant, &x, &v, &delta, &bonds).unwrap();
        let k_inv: Vec<_> = k.iter().map(|k| k.try_inverse().unwrap()).collect();
        let s = Matrix3::new(1.0, 0.3, -0.2, 0.3, -2.0, 0.1, -0.2, 0.1, 0.5);
        let l = force_density(&Constant, &x, &v, &delta, &bonds, &vec![s; n], &k_inv).unwrap();
        let c = 3 * 49 + 3 * 7 + 3;
        assert!(l[c].norm() < 1e-12, "interior force {}", l[c]);
        // Surface particles feel the traction, but the total force vanishes.
        let total: Vector3<f64> = l.iter().zip(&v).map(|(l, v)| l * *v).sum();
        let scale: f64 = l.iter().map(|l| l.norm()).sum();
        assert!(scale > 1.0 && total.norm() < 1e-13 * scale);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let x = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0)];
        let bonds = NeighborList::from_nested(&[vec![1], vec![0]]);
        for bad in [0.0, -1.0, f64::NAN] {
            let e = shape_tensors(&Constant, &x, &[1.0, 1.0], &[1.5, bad], &bonds).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("horizon of particle 1 is {bad}; expected a finite value > 0")
            );
        }
        let e = shape_tensors::<f64, 3, _>(&Constant, &[], &[], &[], &NeighborList::new());
        assert_eq!(e.unwrap_err(), PdError::Input(neighbors::InputError::Empty));
    }
}
