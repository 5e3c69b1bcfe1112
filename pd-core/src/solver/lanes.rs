//! A small vector of four values laid out for one SIMD register (four f64 fill an AVX2
//! register, four f32 an SSE one), used by the force pass for the 2- and 3-vectors and the
//! columns of P K⁻¹ of a bond.
//!
//! The operations are written lane by lane, so they compile to packed instructions where the
//! target has them and to scalar ones where it has not, with the same IEEE result either way:
//! no operation is fused or reordered, and the horizontal sums add the components in index
//! order. The unused lanes of a vector of dimension D < 4 hold zeros and stay zero.

use nalgebra::{SMatrix, SVector};
use neighbors::Real;
use std::ops::{Add, AddAssign, Mul, Sub, SubAssign};

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Lanes<T>(pub [T; 4]);

impl<T: Real> Default for Lanes<T> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<T: Real> Lanes<T> {
    #[inline(always)]
    pub fn zero() -> Self {
        Self([T::zero(); 4])
    }

    /// The components of `v` in the first D lanes; D ≤ 4.
    #[inline(always)]
    pub fn from_vector<const D: usize>(v: &SVector<T, D>) -> Self {
        let mut l = [T::zero(); 4];
        l[..D].copy_from_slice(v.as_slice());
        Self(l)
    }

    /// Column `j` of `m` in the first D lanes.
    #[inline(always)]
    pub fn column<const D: usize>(m: &SMatrix<T, D, D>, j: usize) -> Self {
        let mut l = [T::zero(); 4];
        l[..D].copy_from_slice(&m.as_slice()[j * D..(j + 1) * D]);
        Self(l)
    }

    /// The first D lanes as a vector.
    #[inline(always)]
    pub fn to_vector<const D: usize>(self) -> SVector<T, D> {
        SVector::from_fn(|k, _| self.0[k])
    }

    /// Every lane times `s`.
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        let a = self.0;
        Self([a[0] * s, a[1] * s, a[2] * s, a[3] * s])
    }

    /// The sum of the first D lanes of the lane-wise product, added in index order.
    #[inline(always)]
    pub fn dot<const D: usize>(self, o: Self) -> T {
        let p = self * o;
        let mut s = p.0[0];
        for k in 1..D {
            s += p.0[k];
        }
        s
    }
}

impl<T: Real> Add for Lanes<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Self([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
    }
}

impl<T: Real> Sub for Lanes<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Self([a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]])
    }
}

impl<T: Real> Mul for Lanes<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Self([a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]])
    }
}

impl<T: Real> AddAssign for Lanes<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Real> SubAssign for Lanes<T> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn lanes_round_trip_vectors_and_columns_with_zero_padding() {
        let v = Vector3::new(1.0, -2.0, 3.5);
        let l = Lanes::from_vector(&v);
        assert_eq!(l.0, [1.0, -2.0, 3.5, 0.0]);
        assert_eq!(l.to_vector::<3>(), v);
        let m = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
        assert_eq!(Lanes::column(&m, 1).0, [2.0, 5.0, 8.0, 0.0]);
        // The matrix–vector product from columns equals nalgebra's.
        let p = Lanes::column(&m, 0).scale(v[0])
            + Lanes::column(&m, 1).scale(v[1])
            + Lanes::column(&m, 2).scale(v[2]);
        assert_eq!(p.to_vector::<3>(), m * v);
        assert_eq!(l.dot::<3>(l), v.norm_squared());
    }
}
