//! The kernel-gradient correction matrix (Eq. 29) and the corrected stress divergence (Eq. 43).
//!
//! M_A = Σ_B (x_B − x_A) ⊗ ∇_A W_AB V_B, which is ≈ I in the bulk (PAPER-NOTES; Eq. 26 as
//! printed has a sign slip). The corrected gradient is ∇̃_A W_AB = M_A⁻¹ ∇_A W_AB, and the
//! divergence of a stress field, with each particle's own matrix applied to its own stress
//! (Eqs. 30 and 43), is
//!
//! f_A = Σ_B V_B [σ_A M_A⁻¹ ∇_A W(x_A − x_B, h_A) − σ_B M_B⁻¹ ∇_B W(x_B − x_A, h_B)],
//!
//! a force per unit volume whose pair contributions V_A V_B (…) are equal and opposite, so
//! linear momentum is conserved exactly.
//!
//! Each particle uses its own smoothing length (`h_A` for the sums of A), so the neighbour list
//! must contain every B within A's support: a gather list for a uniform h, a symmetric one
//! otherwise. Pairs outside a particle's support contribute zero.

use crate::{Kernel, SphError};
use nalgebra::{SMatrix, SVector};
use neighbors::{
    Dim, DimOps, NeighborList, Real, check_len, check_positions, check_positive, rcond_of_inverse,
};

/// Checks per-particle arrays against the number of positions.
pub(crate) fn check_particles<T: Real, const D: usize>(
    positions: &[SVector<T, D>],
    volumes: &[T],
    h: &[T],
    neighbors: &NeighborList,
) -> Result<(), SphError> {
    let n = positions.len();
    check_positions(positions)?;
    check_len("volumes", n, volumes.len())?;
    check_len("smoothing lengths", n, h.len())?;
    check_len("neighbour list", n, neighbors.len())?;
    check_positive("smoothing length", h)?;
    check_positive("volume", volumes)?;
    Ok(())
}

/// M_A of Eq. (29) for every particle, in the current configuration `positions`.
pub fn correction_matrices<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    positions: &[SVector<T, D>],
    volumes: &[T],
    h: &[T],
    neighbors: &NeighborList,
) -> Result<Vec<SMatrix<T, D, D>>, SphError> {
    check_particles(positions, volumes, h, neighbors)?;
    Ok((0..positions.len())
        .map(|a| {
            let xa = positions[a];
            let mut m = SMatrix::<T, D, D>::zeros();
            for &b in neighbors.neighbors(a) {
                let b = b as usize;
                let x_ab = xa - positions[b];
                let grad = kernel.grad_w(&x_ab, h[a]);
                // (x_B − x_A) ⊗ ∇_A W_AB V_B
                m += (-x_ab) * (grad * volumes[b]).transpose();
            }
            m
        })
        .collect())
}

/// The inverses of correction matrices, with a fallback for ill-conditioned ones.
#[derive(Clone, Debug)]
pub struct CorrectionInverses<T: Real, const D: usize> {
    /// M_A⁻¹, or the identity where the fallback applies.
    pub inverse: Vec<SMatrix<T, D, D>>,
    /// Particles whose M was too ill-conditioned to invert.
    pub fallback: Vec<u32>,
}

/// Inverts each M_A; where its reciprocal condition number ([`rcond`](neighbors::rcond),
/// Frobenius norm) is below `rcond_min`, the particle falls back to the uncorrected gradient
/// (M⁻¹ = I) and is listed.
///
/// A particle with too few or coplanar neighbours (a free-surface corner, an isolated
/// particle) has a singular M; correcting with a near-singular inverse would amplify noise
/// without bound, while the uncorrected gradient is merely first-order inaccurate there.
pub fn invert_corrections<T: Real, const D: usize>(
    m: &[SMatrix<T, D, D>],
    rcond_min: T,
) -> CorrectionInverses<T, D>
where
    Dim<D>: DimOps<D>,
{
    let mut fallback = Vec::new();
    let inverse = m
        .iter()
        .enumerate()
        .map(|(a, ma)| match Dim::<D>::inverse(ma) {
            Some(inv) if rcond_of_inverse(ma, &inv) >= rcond_min => inv,
            _ => {
                fallback.push(a as u32);
                SMatrix::<T, D, D>::identity()
            }
        })
        .collect();
    CorrectionInverses { inverse, fallback }
}

/// The corrected divergence of a stress field σ (tension positive), Eq. (43): a force per unit
/// volume at every particle. `m_inv` are the particles' M⁻¹ (or identities for the
/// uncorrected form).
pub fn stress_divergence<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    positions: &[SVector<T, D>],
    volumes: &[T],
    h: &[T],
    neighbors: &NeighborList,
    stress: &[SMatrix<T, D, D>],
    m_inv: &[SMatrix<T, D, D>],
) -> Result<Vec<SVector<T, D>>, SphError> {
    check_particles(positions, volumes, h, neighbors)?;
    check_len("stresses", positions.len(), stress.len())?;
    check_len("inverse corrections", positions.len(), m_inv.len())?;
    Ok((0..positions.len())
        .map(|a| {
            let sa = stress[a] * m_inv[a];
            let mut f = SVector::<T, D>::zeros();
            for &b in neighbors.neighbors(a) {
                let b = b as usize;
                let x_ab = positions[a] - positions[b];
                let grad_a = kernel.grad_w(&x_ab, h[a]);
                let grad_b = kernel.grad_w(&(-x_ab), h[b]);
                f += (sa * grad_a - stress[b] * (m_inv[b] * grad_b)) * volumes[b];
            }
            f
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CubicSpline;
    use nalgebra::{Matrix2, Vector2};
    use neighbors::{BruteForce, InputError, NeighborSearch, Radius, SearchMode};

    fn pair() -> (Vec<Vector2<f64>>, NeighborList) {
        let x = vec![Vector2::new(0.0, 0.0), Vector2::new(0.5, 0.0)];
        let l = BruteForce::new()
            .find(&x, Radius::Uniform(1.0), SearchMode::Gather)
            .unwrap();
        (x, l)
    }

    #[test]
    fn bad_smoothing_lengths_volumes_and_sizes_are_errors() {
        let (x, l) = pair();
        let k = CubicSpline;
        for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let e = correction_matrices(&k, &x, &[1.0, 1.0], &[0.5, bad], &l).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("smoothing length of particle 1 is {bad}; expected a finite value > 0")
            );
            let e = correction_matrices(&k, &x, &[bad, 1.0], &[0.5, 0.5], &l).unwrap_err();
            assert!(matches!(
                e,
                SphError::Input(InputError::NotPositive {
                    what: "volume",
                    index: 0,
                    ..
                })
            ));
        }
        let e = correction_matrices(&k, &x, &[1.0], &[0.5, 0.5], &l).unwrap_err();
        assert_eq!(
            e,
            SphError::Input(InputError::LengthMismatch {
                what: "volumes",
                expected: 2,
                got: 1
            })
        );
        let empty: Vec<Vector2<f64>> = vec![];
        let e = correction_matrices(&k, &empty, &[], &[], &NeighborList::new()).unwrap_err();
        assert_eq!(e, SphError::Input(InputError::Empty));
        let nan = vec![Vector2::new(0.0, f64::NAN), Vector2::new(0.5, 0.0)];
        let e = correction_matrices(&k, &nan, &[1.0, 1.0], &[0.5, 0.5], &l).unwrap_err();
        assert!(
            e.to_string().contains("particle 0 has coordinate 1 = NaN"),
            "{e}"
        );
    }

    #[test]
    fn singular_corrections_fall_back_to_identity() {
        // Two particles: each M is rank one (all bonds collinear), so it cannot be inverted.
        let (x, l) = pair();
        let m = correction_matrices(&CubicSpline, &x, &[1.0, 1.0], &[0.5, 0.5], &l).unwrap();
        let inv = invert_corrections(&m, 1e-6);
        assert_eq!(inv.fallback, vec![0, 1]);
        assert!(inv.inverse.iter().all(|m| *m == Matrix2::identity()));
        assert!(inv.inverse.iter().all(|m| m.iter().all(|v| v.is_finite())));
    }
}
