//! Small 3 × 3 tensor helpers the models share. Models work in 3D internally; 2D is plane
//! strain and 1D uniaxial strain, embedded by [`embed`] (zero out-of-plane components) and
//! projected back by [`project`].

use nalgebra::{Matrix3, SMatrix, Vector3};
use neighbors::Real;

/// Embeds a D × D tensor into 3 × 3, with zeros in the missing rows and columns.
#[inline(always)]
pub fn embed<T: Real, const D: usize>(m: &SMatrix<T, D, D>) -> Matrix3<T> {
    let mut out = Matrix3::zeros();
    for i in 0..D {
        for j in 0..D {
            out[(i, j)] = m[(i, j)];
        }
    }
    out
}

/// Embeds a D × D deformation gradient into 3 × 3, with F_zz = 1 (and F_yy = 1 in 1D).
#[inline(always)]
pub fn embed_gradient<T: Real, const D: usize>(f: &SMatrix<T, D, D>) -> Matrix3<T> {
    let mut out = embed(f);
    for i in D..3 {
        out[(i, i)] = T::one();
    }
    out
}

/// The leading D × D block of a 3 × 3 tensor.
#[inline(always)]
pub fn project<T: Real, const D: usize>(m: &Matrix3<T>) -> SMatrix<T, D, D> {
    SMatrix::<T, D, D>::from_fn(|i, j| m[(i, j)])
}

/// tr(σ)/3 (tension positive: the paper's p′; the pressure is its negative).
#[inline(always)]
pub fn mean<T: Real>(m: &Matrix3<T>) -> T {
    (m[(0, 0)] + m[(1, 1)] + m[(2, 2)]) * T::c(1.0 / 3.0)
}

/// The deviator m − tr(m)/3 I.
#[inline(always)]
pub fn deviator<T: Real>(m: &Matrix3<T>) -> Matrix3<T> {
    let p = mean(m);
    let mut s = *m;
    s[(0, 0)] -= p;
    s[(1, 1)] -= p;
    s[(2, 2)] -= p;
    s
}

/// Frobenius norm ‖m‖ = √(m : m).
#[inline(always)]
pub fn norm<T: Real>(m: &Matrix3<T>) -> T {
    m.dot(m).sqrt()
}

/// a : b.
#[inline(always)]
pub fn ddot<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>) -> T {
    a.iter()
        .zip(b.iter())
        .fold(T::zero(), |s, (&x, &y)| s + x * y)
}

/// The Cayley transform (I − W/2)⁻¹ (I + W/2) of the skew part W of `g`, in closed form:
/// with w the axial vector of W, Q = I + (W + W²/2) / (1 + |w|²/4). This is the
/// Hughes–Winget incremental rotation of Eq. (76) with α = ½; it is exactly orthogonal.
#[inline(always)]
pub fn cayley_rotation<T: Real>(g: &Matrix3<T>) -> Matrix3<T> {
    let half = T::c(0.5);
    // W = (G − Gᵀ)/2, axial vector w with W v = w × v.
    let w = Vector3::new(
        half * (g[(2, 1)] - g[(1, 2)]),
        half * (g[(0, 2)] - g[(2, 0)]),
        half * (g[(1, 0)] - g[(0, 1)]),
    );
    let wm = Matrix3::new(
        T::zero(),
        -w.z,
        w.y,
        w.z,
        T::zero(),
        -w.x,
        -w.y,
        w.x,
        T::zero(),
    );
    let scale = T::one() / (T::one() + T::c(0.25) * (w.x * w.x + w.y * w.y + w.z * w.z));
    Matrix3::identity() + (wm + mul(&wm, &wm) * half) * scale
}

/// The product a b, written out (nalgebra's generic product does not unroll for a generic
/// scalar, and this is on every particle's path every step).
#[inline(always)]
pub fn mul<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>) -> Matrix3<T> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// The inverse and determinant of a 3 × 3 tensor from one set of cofactors; the inverse is
/// meaningful only when the determinant is finite and non-zero (the caller checks).
#[inline(always)]
pub fn inverse_and_det<T: Real>(a: &Matrix3<T>) -> (Matrix3<T>, T) {
    let c00 = a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)];
    let c01 = a[(1, 2)] * a[(2, 0)] - a[(1, 0)] * a[(2, 2)];
    let c02 = a[(1, 0)] * a[(2, 1)] - a[(1, 1)] * a[(2, 0)];
    let det = a[(0, 0)] * c00 + a[(0, 1)] * c01 + a[(0, 2)] * c02;
    let s = T::one() / det;
    let inv = Matrix3::new(
        c00 * s,
        (a[(0, 2)] * a[(2, 1)] - a[(0, 1)] * a[(2, 2)]) * s,
        (a[(0, 1)] * a[(1, 2)] - a[(0, 2)] * a[(1, 1)]) * s,
        c01 * s,
        (a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)]) * s,
        (a[(0, 2)] * a[(1, 0)] - a[(0, 0)] * a[(1, 2)]) * s,
        c02 * s,
        (a[(0, 1)] * a[(2, 0)] - a[(0, 0)] * a[(2, 1)]) * s,
        (a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)]) * s,
    );
    (inv, det)
}

/// Q S Qᵀ for a symmetric S, computing the six independent entries.
#[inline(always)]
pub fn rotate_symmetric<T: Real>(q: &Matrix3<T>, s: &Matrix3<T>) -> Matrix3<T> {
    let qs = mul(q, s);
    let e = |i: usize, j: usize| {
        qs[(i, 0)] * q[(j, 0)] + qs[(i, 1)] * q[(j, 1)] + qs[(i, 2)] * q[(j, 2)]
    };
    let (xx, yy, zz, xy, xz, yz) = (e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2));
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

/// The symmetric part (G + Gᵀ)/2.
#[inline(always)]
pub fn sym<T: Real>(g: &Matrix3<T>) -> Matrix3<T> {
    (g + g.transpose()) * T::c(0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cayley_is_orthogonal_and_matches_the_definition() {
        let g = Matrix3::new(0.01, -0.3, 0.2, 0.25, 0.02, -0.1, -0.15, 0.12, -0.03_f64);
        let q = cayley_rotation(&g);
        assert!((q.transpose() * q - Matrix3::identity()).norm() < 1e-15);
        assert!((q.determinant() - 1.0).abs() < 1e-15);
        let w = (g - g.transpose()) * 0.5;
        let i = Matrix3::identity();
        let reference = (i - w * 0.5).try_inverse().unwrap() * (i + w * 0.5);
        assert!((q - reference).norm() < 1e-15);
    }

    #[test]
    fn written_out_products_match_nalgebra() {
        let a = Matrix3::new(0.3, -1.2, 2.0, 0.7, 0.1, -0.4, 1.5, 2.2, -0.9_f64);
        let b = Matrix3::new(1.1, 0.2, -0.3, 0.5, -0.7, 0.9, -1.3, 0.4, 0.6_f64);
        assert!((mul(&a, &b) - a * b).norm() < 1e-15);
        let s = (b + b.transpose()) * 0.5;
        assert!((rotate_symmetric(&a, &s) - a * s * a.transpose()).norm() < 1e-14);
    }

    #[test]
    fn deviator_is_traceless() {
        let m = Matrix3::new(1.0, 2.0, 3.0, 2.0, 5.0, 6.0, 3.0, 6.0, -4.0_f32);
        assert!(deviator(&m).trace().abs() < 1e-6);
        assert_eq!(mean(&m), 2.0 / 3.0);
    }
}
