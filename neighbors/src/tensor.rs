//! Per-dimension tensor operations that nalgebra cannot give for a generic `const D: usize`.
//!
//! nalgebra's static matrices work for any `D` for products, transposes and traces, but its
//! determinant, symmetric eigen-decomposition and polar decomposition need concrete dimensions.
//! [`DimOps`] is a small sealed trait implemented for [`Dim<1>`], [`Dim<2>`] and [`Dim<3>`] with
//! closed forms where they exist. Generic code asks for it with the bound `Dim<D>: DimOps<D>`:
//!
//! ```
//! use neighbors::{Dim, DimOps, Real};
//! use nalgebra::SMatrix;
//!
//! fn volume_ratio<T: Real, const D: usize>(f: &SMatrix<T, D, D>) -> T
//! where
//!     Dim<D>: DimOps<D>,
//! {
//!     Dim::<D>::det(f)
//! }
//! let f = nalgebra::Matrix2::new(2.0_f64, 0.0, 0.0, 3.0);
//! assert_eq!(volume_ratio(&f), 6.0);
//! ```

use crate::Real;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, SymmetricEigen};

/// A spatial dimension as a type. Only `Dim<1>`, `Dim<2>` and `Dim<3>` implement [`DimOps`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dim<const D: usize>;

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Dim<1> {}
    impl Sealed for super::Dim<2> {}
    impl Sealed for super::Dim<3> {}
}

/// Operations on `D × D` tensors that need a concrete dimension.
pub trait DimOps<const D: usize>: sealed::Sealed + Copy + Send + Sync + 'static {
    /// Measure (length, area, volume) of the unit ball: 2, π, 4π/3.
    const UNIT_BALL: f64;

    /// Determinant.
    fn det<T: Real>(a: &SMatrix<T, D, D>) -> T;

    /// Inverse by the closed-form adjugate; `None` when the determinant is zero or the result is
    /// not finite. Use [`rcond`] to judge conditioning before trusting an inverse.
    fn inverse<T: Real>(a: &SMatrix<T, D, D>) -> Option<SMatrix<T, D, D>>;

    /// Eigenvalues (ascending) and eigenvectors (as columns) of a symmetric tensor.
    fn symmetric_eigen<T: Real>(a: &SMatrix<T, D, D>) -> (SVector<T, D>, SMatrix<T, D, D>);

    /// Polar decomposition `F = R U` with `R` a rotation and `U` symmetric positive definite;
    /// `None` unless `det F > 0`.
    fn polar<T: Real>(f: &SMatrix<T, D, D>) -> Option<(SMatrix<T, D, D>, SMatrix<T, D, D>)> {
        // Written to reject NaN as well as non-positive determinants.
        if Self::det(f).partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
            return None;
        }
        let c = f.transpose() * f;
        let (lambda, q) = Self::symmetric_eigen(&c);
        let mut sqrt_l = SMatrix::<T, D, D>::zeros();
        let mut inv_sqrt_l = SMatrix::<T, D, D>::zeros();
        for i in 0..D {
            if lambda[i].partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                return None;
            }
            let s = lambda[i].sqrt();
            sqrt_l[(i, i)] = s;
            inv_sqrt_l[(i, i)] = T::one() / s;
        }
        let u = q * sqrt_l * q.transpose();
        let r = f * (q * inv_sqrt_l * q.transpose());
        Some((r, u))
    }
}

/// Reciprocal condition number in the Frobenius norm, `1 / (‖A‖ ‖A⁻¹‖)`, in `[0, 1/D]`.
///
/// Zero for a singular tensor. It is within a factor `D` of the 2-norm reciprocal condition
/// number and costs one closed-form inverse, cheap enough for every particle every step.
pub fn rcond<T: Real, const D: usize>(a: &SMatrix<T, D, D>) -> T
where
    Dim<D>: DimOps<D>,
{
    match Dim::<D>::inverse(a) {
        Some(inv) => rcond_of_inverse(a, &inv),
        None => T::zero(),
    }
}

/// [`rcond`] of `a` from its inverse `inv` (`Dim::inverse(a)`, already at hand), without
/// inverting again: `1 / (‖A‖ ‖A⁻¹‖)`, or zero if that is not finite.
pub fn rcond_of_inverse<T: Real, const D: usize>(
    a: &SMatrix<T, D, D>,
    inv: &SMatrix<T, D, D>,
) -> T {
    let r = T::one() / (a.norm() * inv.norm());
    if r.is_finite() { r } else { T::zero() }
}

#[inline(always)]
fn finite_or_none<T: Real, const D: usize>(m: SMatrix<T, D, D>) -> Option<SMatrix<T, D, D>> {
    if m.iter().all(|x| x.is_finite()) {
        Some(m)
    } else {
        None
    }
}

impl DimOps<1> for Dim<1> {
    const UNIT_BALL: f64 = 2.0;
    #[inline(always)]
    fn det<T: Real>(a: &SMatrix<T, 1, 1>) -> T {
        a[(0, 0)]
    }
    #[inline(always)]
    fn inverse<T: Real>(a: &SMatrix<T, 1, 1>) -> Option<SMatrix<T, 1, 1>> {
        let d = a[(0, 0)];
        if d == T::zero() {
            return None;
        }
        finite_or_none(SMatrix::<T, 1, 1>::new(T::one() / d))
    }
    fn symmetric_eigen<T: Real>(a: &SMatrix<T, 1, 1>) -> (SVector<T, 1>, SMatrix<T, 1, 1>) {
        (
            SVector::<T, 1>::new(a[(0, 0)]),
            SMatrix::<T, 1, 1>::identity(),
        )
    }
}

impl DimOps<2> for Dim<2> {
    const UNIT_BALL: f64 = core::f64::consts::PI;
    #[inline(always)]
    fn det<T: Real>(a: &SMatrix<T, 2, 2>) -> T {
        a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)]
    }
    #[inline(always)]
    fn inverse<T: Real>(a: &SMatrix<T, 2, 2>) -> Option<SMatrix<T, 2, 2>> {
        let d = Self::det(a);
        if d == T::zero() {
            return None;
        }
        let s = T::one() / d;
        finite_or_none(Matrix2::new(
            a[(1, 1)] * s,
            -a[(0, 1)] * s,
            -a[(1, 0)] * s,
            a[(0, 0)] * s,
        ))
    }
    fn symmetric_eigen<T: Real>(a: &SMatrix<T, 2, 2>) -> (SVector<T, 2>, SMatrix<T, 2, 2>) {
        {
            let e = SymmetricEigen::new(*a);
            sorted_eigen(e.eigenvalues, e.eigenvectors)
        }
    }
}

impl DimOps<3> for Dim<3> {
    const UNIT_BALL: f64 = 4.0 / 3.0 * core::f64::consts::PI;
    #[inline(always)]
    fn det<T: Real>(a: &SMatrix<T, 3, 3>) -> T {
        a[(0, 0)] * (a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)])
            - a[(0, 1)] * (a[(1, 0)] * a[(2, 2)] - a[(1, 2)] * a[(2, 0)])
            + a[(0, 2)] * (a[(1, 0)] * a[(2, 1)] - a[(1, 1)] * a[(2, 0)])
    }
    #[inline(always)]
    fn inverse<T: Real>(a: &SMatrix<T, 3, 3>) -> Option<SMatrix<T, 3, 3>> {
        let c00 = a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)];
        let c01 = a[(1, 2)] * a[(2, 0)] - a[(1, 0)] * a[(2, 2)];
        let c02 = a[(1, 0)] * a[(2, 1)] - a[(1, 1)] * a[(2, 0)];
        let d = a[(0, 0)] * c00 + a[(0, 1)] * c01 + a[(0, 2)] * c02;
        if d == T::zero() {
            return None;
        }
        let s = T::one() / d;
        finite_or_none(Matrix3::new(
            c00 * s,
            (a[(0, 2)] * a[(2, 1)] - a[(0, 1)] * a[(2, 2)]) * s,
            (a[(0, 1)] * a[(1, 2)] - a[(0, 2)] * a[(1, 1)]) * s,
            c01 * s,
            (a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)]) * s,
            (a[(0, 2)] * a[(1, 0)] - a[(0, 0)] * a[(1, 2)]) * s,
            c02 * s,
            (a[(0, 1)] * a[(2, 0)] - a[(0, 0)] * a[(2, 1)]) * s,
            (a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)]) * s,
        ))
    }
    fn symmetric_eigen<T: Real>(a: &SMatrix<T, 3, 3>) -> (SVector<T, 3>, SMatrix<T, 3, 3>) {
        {
            let e = SymmetricEigen::new(*a);
            sorted_eigen(e.eigenvalues, e.eigenvectors)
        }
    }
}

/// Sorts eigenpairs ascending so results do not depend on nalgebra's internal order.
fn sorted_eigen<T: Real, const D: usize>(
    values: SVector<T, D>,
    vectors: SMatrix<T, D, D>,
) -> (SVector<T, D>, SMatrix<T, D, D>) {
    let mut order: [usize; D] = core::array::from_fn(|i| i);
    order.sort_by(|&i, &j| {
        values[i]
            .partial_cmp(&values[j])
            .unwrap_or(core::cmp::Ordering::Equal)
    });
    let v = SVector::<T, D>::from_fn(|i, _| values[order[i]]);
    let q = SMatrix::<T, D, D>::from_fn(|r, c| vectors[(r, order[c])]);
    (v, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_inverse<const D: usize>(a: SMatrix<f64, D, D>)
    where
        Dim<D>: DimOps<D>,
    {
        let inv = Dim::<D>::inverse(&a).expect("invertible");
        let e = (a * inv - SMatrix::<f64, D, D>::identity()).norm();
        assert!(e < 1e-13, "A A^-1 - I = {e}");
    }

    #[test]
    fn inverses_and_determinants() {
        check_inverse(SMatrix::<f64, 1, 1>::new(4.0));
        check_inverse(Matrix2::new(2.0, 1.0, -0.5, 3.0));
        let a = Matrix3::new(2.0, 1.0, 0.3, -0.5, 3.0, 0.1, 0.2, -0.7, 1.5);
        check_inverse(a);
        assert!((Dim::<3>::det(&a) - a.determinant()).abs() < 1e-13);
        assert!(Dim::<3>::inverse(&Matrix3::<f64>::zeros()).is_none());
        assert_eq!(rcond(&Matrix3::<f64>::zeros()), 0.0);
        let rank1 = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 3.0, 6.0, 9.0_f64);
        assert!(rcond(&rank1) < 1e-12);
        // From the inverse at hand: the same bits, and 1 / (‖A‖ ‖A⁻¹‖) = 1/3 for A = 2I.
        let inv = Dim::<3>::inverse(&a).unwrap();
        assert_eq!(rcond_of_inverse(&a, &inv).to_bits(), rcond(&a).to_bits());
        let two = Matrix3::<f64>::identity() * 2.0;
        let r = rcond_of_inverse(&two, &Dim::<3>::inverse(&two).unwrap());
        assert!((r - 1.0 / 3.0).abs() < 1e-15, "{r}");
        // A non-finite ratio gives zero: the product of the norms underflows to 0 (1/0 = inf).
        let tiny = Matrix3::<f64>::identity() * 1e-200;
        assert_eq!(rcond_of_inverse(&tiny, &tiny), 0.0);
    }

    #[test]
    fn polar_recovers_rotation_and_stretch() {
        let (c, s) = (0.3_f64.cos(), 0.3_f64.sin());
        let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let u = Matrix3::new(1.2, 0.1, 0.0, 0.1, 0.9, 0.05, 0.0, 0.05, 1.1);
        let (r2, u2) = Dim::<3>::polar(&(r * u)).unwrap();
        assert!((r2 - r).norm() < 1e-12 && (u2 - u).norm() < 1e-12);
        let f2 = Matrix2::new(1.1, 0.2, -0.3, 0.95);
        let (r2, u2) = Dim::<2>::polar(&f2).unwrap();
        assert!((r2 * u2 - f2).norm() < 1e-12);
        assert!((r2.transpose() * r2 - Matrix2::identity()).norm() < 1e-12);
        assert!(Dim::<2>::polar(&Matrix2::new(-1.0, 0.0, 0.0, 1.0_f64)).is_none());
    }

    #[test]
    fn eigenvalues_ascending() {
        let a = Matrix3::new(3.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0_f32);
        let (l, v) = Dim::<3>::symmetric_eigen(&a);
        assert_eq!(l, nalgebra::Vector3::new(1.0, 2.0, 3.0));
        assert!((v * nalgebra::Matrix3::from_diagonal(&l) * v.transpose() - a).norm() < 1e-6);
    }
}
