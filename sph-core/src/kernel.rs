//! Smoothing kernels W(r, h) (Sec. 2.2, Eqs. 21–26 and 50).
//!
//! Every kernel here is radial, normalised (∫ W dV = 1) in 1D, 2D and 3D, and vanishes beyond
//! its support radius `κ h`. Besides W and dW/dr, a kernel gives `W'(r)/r` in closed form,
//! which is finite at r = 0 and is what gradients and the peridynamic influence function of
//! Eq. (47), ω = −W'/r, are made of:
//!
//! ∇_A W_AB = W'(r) (x_A − x_B) / r,   r = |x_A − x_B|.
//!
//! ```
//! use sph_core::{CubicSpline, Kernel};
//! let k = CubicSpline;
//! // Normalisation in 3D: W(0, h) = 1 / (π h³).
//! let w0 = <CubicSpline as Kernel<f64, 3>>::w(&k, 0.0, 1.0);
//! assert!((w0 - 1.0 / std::f64::consts::PI).abs() < 1e-15);
//! assert_eq!(<CubicSpline as Kernel<f64, 3>>::support_radius(&k, 0.5), 1.0);
//! ```

use crate::SphError;
use nalgebra::SVector;
use neighbors::{Dim, DimOps, Real};

/// A radial smoothing kernel in `D` dimensions. (`'static`, so that the gas solver can tell the
/// kernels it has explicit SIMD forms of, [`CubicSpline`], from the others, which run the
/// portable loops.)
pub trait Kernel<T: Real, const D: usize>: Copy + Send + Sync + core::fmt::Debug + 'static {
    /// Name for reports and scene files.
    fn name(&self) -> &'static str;

    /// Support radius in units of h: W(r, h) = 0 for r > κ h.
    fn support_factor(&self) -> T;

    /// Support radius κ h.
    #[inline(always)]
    fn support_radius(&self, h: T) -> T {
        self.support_factor() * h
    }

    /// W(r, h).
    fn w(&self, r: T, h: T) -> T;

    /// Σ_j W(|j|, η) over the infinite cubic lattice of unit spacing, self included: the
    /// summation density of a lattice of spacing Δ, masses ρ Δ^D and h = η Δ is ρ times this
    /// (1.0042 for the cubic spline in 1D at η = 1.5, not exactly 1). Scenes divide the masses
    /// by it so that summation density starts at the prescribed ρ. Summed in f64.
    fn lattice_sum(&self, eta: f64) -> f64 {
        let h = T::c(eta);
        let reach = self.support_radius(h).to_f64().ceil() as i64 + 1;
        let side = (2 * reach + 1) as usize;
        let mut sum = 0.0;
        for mut k in 0..side.pow(D as u32) {
            let mut r2 = 0.0;
            for _ in 0..D {
                let j = (k % side) as i64 - reach;
                k /= side;
                r2 += (j * j) as f64;
            }
            sum += self.w(T::c(r2.sqrt()), h).to_f64();
        }
        sum
    }

    /// dW/dr at (r, h).
    fn dw_dr(&self, r: T, h: T) -> T;

    /// W'(r)/r in closed form (finite as r → 0): ∇_A W_AB = (W'/r)(x_A − x_B).
    fn dw_dr_over_r(&self, r: T, h: T) -> T;

    /// ∇_A W_AB for `x_ab = x_A − x_B`.
    #[inline(always)]
    fn grad_w(&self, x_ab: &SVector<T, D>, h: T) -> SVector<T, D> {
        x_ab * self.dw_dr_over_r(x_ab.norm(), h)
    }

    /// W′(r)/r from r, 1/r and 1/h, for pair loops that have both reciprocals at hand (the
    /// gas solver keeps 1/h per particle and 1/r per pair). Equal to
    /// [`Kernel::dw_dr_over_r`] up to rounding; kernels override it to avoid divisions. `inv_r`
    /// may be infinite at r = 0.
    #[inline(always)]
    fn dw_dr_over_r_fast(&self, r: T, inv_r: T, inv_h: T) -> T {
        let _ = inv_r;
        self.dw_dr_over_r(r, T::one() / inv_h)
    }
}

/// (1/h)^D.
#[inline(always)]
fn inv_pow<T: Real, const D: usize>(inv_h: T) -> T {
    match D {
        1 => inv_h,
        2 => inv_h * inv_h,
        _ => inv_h * inv_h * inv_h,
    }
}

/// h^D.
#[inline(always)]
fn h_pow<T: Real, const D: usize>(h: T) -> T {
    h.powi(D as i32)
}

/// The cubic B-spline of Monaghan & Lattanzio (1985), support 2h.
///
/// W = σ_D / h^D · { 1 − 3q²/2 + 3q³/4 (q < 1); (2 − q)³/4 (1 ≤ q < 2); 0 }, q = r/h, with
/// σ_1 = 2/3, σ_2 = 10/(7π), σ_3 = 1/π.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CubicSpline;

impl CubicSpline {
    fn sigma<T: Real, const D: usize>() -> T {
        T::c(match D {
            1 => 2.0 / 3.0,
            2 => 10.0 / (7.0 * core::f64::consts::PI),
            _ => 1.0 / core::f64::consts::PI,
        })
    }
}

impl<T: Real, const D: usize> Kernel<T, D> for CubicSpline
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        "cubic-spline"
    }
    #[inline(always)]
    fn support_factor(&self) -> T {
        T::c(2.0)
    }
    #[inline(always)]
    fn w(&self, r: T, h: T) -> T {
        let q = r / h;
        let s = Self::sigma::<T, D>() / h_pow::<T, D>(h);
        if q < T::one() {
            s * (T::one() - T::c(1.5) * q * q + T::c(0.75) * q * q * q)
        } else if q < T::c(2.0) {
            let t = T::c(2.0) - q;
            s * T::c(0.25) * t * t * t
        } else {
            T::zero()
        }
    }
    #[inline(always)]
    fn dw_dr(&self, r: T, h: T) -> T {
        let q = r / h;
        let s = Self::sigma::<T, D>() / (h_pow::<T, D>(h) * h);
        if q < T::one() {
            s * (T::c(-3.0) * q + T::c(2.25) * q * q)
        } else if q < T::c(2.0) {
            let t = T::c(2.0) - q;
            s * T::c(-0.75) * t * t
        } else {
            T::zero()
        }
    }
    #[inline(always)]
    fn dw_dr_over_r(&self, r: T, h: T) -> T {
        let q = r / h;
        let s = Self::sigma::<T, D>() / (h_pow::<T, D>(h) * h * h);
        if q < T::one() {
            s * (T::c(-3.0) + T::c(2.25) * q)
        } else if q < T::c(2.0) {
            let t = T::c(2.0) - q;
            s * T::c(-0.75) * t * t / q
        } else {
            T::zero()
        }
    }
    #[inline(always)]
    fn dw_dr_over_r_fast(&self, r: T, inv_r: T, inv_h: T) -> T {
        let q = r * inv_h;
        let s = Self::sigma::<T, D>() * inv_pow::<T, D>(inv_h) * inv_h;
        if q < T::one() {
            s * inv_h * (T::c(-3.0) + T::c(2.25) * q)
        } else if q < T::c(2.0) {
            let t = T::c(2.0) - q;
            // −(3/4) t² / (q h^(D+2)) = −(3/4) t² / (r h^(D+1))
            s * T::c(-0.75) * t * t * inv_r
        } else {
            T::zero()
        }
    }
}

/// The four-lane form of the kernels' closed forms, for the AVX2 builds of the gas solver's
/// pair loops (f64, 3D): the same IEEE operations as the scalar forms above, lane by lane, with
/// the branches as selections, so the results are bitwise the same (test
/// `the_four_lane_cubic_spline_equals_the_scalar_one`): W′/r, and W at h = 1 for the density
/// floor's kernel sum.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    /// [`CubicSpline`](super::CubicSpline)'s `dw_dr_over_r_fast` in 3D for four pairs.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn cubic_spline_dw_dr_over_r(r: __m256d, inv_r: __m256d, inv_h: __m256d) -> __m256d {
        let c = _mm256_set1_pd;
        let q = _mm256_mul_pd(r, inv_h);
        // σ₃ (1/h)³ (1/h), as `Self::sigma() * inv_pow(inv_h) * inv_h`.
        let inv_h3 = _mm256_mul_pd(_mm256_mul_pd(inv_h, inv_h), inv_h);
        let s = _mm256_mul_pd(_mm256_mul_pd(c(1.0 / core::f64::consts::PI), inv_h3), inv_h);
        let inner = _mm256_mul_pd(
            _mm256_mul_pd(s, inv_h),
            _mm256_add_pd(c(-3.0), _mm256_mul_pd(c(2.25), q)),
        );
        let t = _mm256_sub_pd(c(2.0), q);
        let outer = _mm256_mul_pd(
            _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(s, c(-0.75)), t), t),
            inv_r,
        );
        pieces(q, inner, outer)
    }

    /// [`CubicSpline`](super::CubicSpline)'s `w(q, 1)` in 3D for four values of q.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn cubic_spline_w_unit(q: __m256d) -> __m256d {
        let c = _mm256_set1_pd;
        // σ₃ / 1³ = σ₃ exactly.
        let s = c(1.0 / core::f64::consts::PI);
        let q2 = _mm256_mul_pd(_mm256_mul_pd(c(1.5), q), q);
        let q3 = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(c(0.75), q), q), q);
        let inner = _mm256_mul_pd(s, _mm256_add_pd(_mm256_sub_pd(c(1.0), q2), q3));
        let t = _mm256_sub_pd(c(2.0), q);
        let outer = _mm256_mul_pd(
            _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(s, c(0.25)), t), t),
            t,
        );
        pieces(q, inner, outer)
    }

    /// q < 1: `inner`; 1 ≤ q < 2: `outer`; else (NaN included) +0.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pieces(q: __m256d, inner: __m256d, outer: __m256d) -> __m256d {
        let near = _mm256_cmp_pd::<_CMP_LT_OQ>(q, _mm256_set1_pd(1.0));
        let within = _mm256_cmp_pd::<_CMP_LT_OQ>(q, _mm256_set1_pd(2.0));
        _mm256_blendv_pd(_mm256_and_pd(outer, within), inner, near)
    }
}

/// The eight-lane forms of the cubic spline for the AVX-512 pair loops, operation for operation
/// the four-lane ones above (and so the scalar `dw_dr_over_r_fast` and `w(q, 1)`), with masks
/// for the pieces.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use std::arch::x86_64::*;

    /// [`CubicSpline`](super::CubicSpline)'s `dw_dr_over_r_fast` in 3D for eight pairs.
    #[inline]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    pub fn cubic_spline_dw_dr_over_r(r: __m512d, inv_r: __m512d, inv_h: __m512d) -> __m512d {
        let c = _mm512_set1_pd;
        let q = _mm512_mul_pd(r, inv_h);
        let inv_h3 = _mm512_mul_pd(_mm512_mul_pd(inv_h, inv_h), inv_h);
        let s = _mm512_mul_pd(_mm512_mul_pd(c(1.0 / core::f64::consts::PI), inv_h3), inv_h);
        let inner = _mm512_mul_pd(
            _mm512_mul_pd(s, inv_h),
            _mm512_add_pd(c(-3.0), _mm512_mul_pd(c(2.25), q)),
        );
        let t = _mm512_sub_pd(c(2.0), q);
        let outer = _mm512_mul_pd(
            _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(s, c(-0.75)), t), t),
            inv_r,
        );
        pieces(q, inner, outer)
    }

    /// [`CubicSpline`](super::CubicSpline)'s `w(q, 1)` in 3D for eight values of q.
    #[inline]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    pub fn cubic_spline_w_unit(q: __m512d) -> __m512d {
        let c = _mm512_set1_pd;
        let s = c(1.0 / core::f64::consts::PI);
        let q2 = _mm512_mul_pd(_mm512_mul_pd(c(1.5), q), q);
        let q3 = _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(c(0.75), q), q), q);
        let inner = _mm512_mul_pd(s, _mm512_add_pd(_mm512_sub_pd(c(1.0), q2), q3));
        let t = _mm512_sub_pd(c(2.0), q);
        let outer = _mm512_mul_pd(
            _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(s, c(0.25)), t), t),
            t,
        );
        pieces(q, inner, outer)
    }

    /// q < 1: `inner`; 1 ≤ q < 2: `outer`; else (NaN included) +0.
    #[inline]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    fn pieces(q: __m512d, inner: __m512d, outer: __m512d) -> __m512d {
        let near = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(q, _mm512_set1_pd(1.0));
        let within = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(q, _mm512_set1_pd(2.0));
        _mm512_mask_blend_pd(near, _mm512_maskz_mov_pd(within, outer), inner)
    }
}

/// The Wendland C2 kernel (Wendland 1995; Dehnen & Aly 2012), support 2h.
///
/// With s = q/2: in 2D and 3D W = σ_D/h^D (1 − s)⁴ (1 + 4s), σ_2 = 7/(4π), σ_3 = 21/(16π); in
/// 1D (where that function is not positive definite) the C2 function of one dimension,
/// W = 5/(8h) (1 − s)³ (1 + 3s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WendlandC2;

impl<T: Real, const D: usize> Kernel<T, D> for WendlandC2
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        "wendland-c2"
    }
    #[inline(always)]
    fn support_factor(&self) -> T {
        T::c(2.0)
    }
    #[inline(always)]
    fn w(&self, r: T, h: T) -> T {
        let s = r / (T::c(2.0) * h);
        if s >= T::one() {
            return T::zero();
        }
        let t = T::one() - s;
        match D {
            1 => T::c(5.0 / 8.0) / h * t * t * t * (T::one() + T::c(3.0) * s),
            2 => {
                T::c(7.0 / (4.0 * core::f64::consts::PI)) / (h * h)
                    * t
                    * t
                    * t
                    * t
                    * (T::one() + T::c(4.0) * s)
            }
            _ => {
                T::c(21.0 / (16.0 * core::f64::consts::PI)) / (h * h * h)
                    * t
                    * t
                    * t
                    * t
                    * (T::one() + T::c(4.0) * s)
            }
        }
    }
    #[inline(always)]
    fn dw_dr(&self, r: T, h: T) -> T {
        // d/dr = (1/(2h)) d/ds.
        let s = r / (T::c(2.0) * h);
        if s >= T::one() {
            return T::zero();
        }
        let t = T::one() - s;
        match D {
            // d/ds (1−s)³(1+3s) = −12 s (1−s)²
            1 => T::c(5.0 / 8.0) / h * T::c(-12.0) * s * t * t / (T::c(2.0) * h),
            // d/ds (1−s)⁴(1+4s) = −20 s (1−s)³
            2 => {
                T::c(7.0 / (4.0 * core::f64::consts::PI)) / (h * h) * T::c(-20.0) * s * t * t * t
                    / (T::c(2.0) * h)
            }
            _ => {
                T::c(21.0 / (16.0 * core::f64::consts::PI)) / (h * h * h)
                    * T::c(-20.0)
                    * s
                    * t
                    * t
                    * t
                    / (T::c(2.0) * h)
            }
        }
    }
    #[inline(always)]
    fn dw_dr_over_r(&self, r: T, h: T) -> T {
        // W'/r with s/r = 1/(2h): the factor s cancels, so this is finite at r = 0.
        let s = r / (T::c(2.0) * h);
        if s >= T::one() {
            return T::zero();
        }
        let t = T::one() - s;
        let four_h2 = T::c(4.0) * h * h;
        match D {
            1 => T::c(5.0 / 8.0) / h * T::c(-12.0) * t * t / four_h2,
            2 => {
                T::c(7.0 / (4.0 * core::f64::consts::PI)) / (h * h) * T::c(-20.0) * t * t * t
                    / four_h2
            }
            _ => {
                T::c(21.0 / (16.0 * core::f64::consts::PI)) / (h * h * h) * T::c(-20.0) * t * t * t
                    / four_h2
            }
        }
    }
    #[inline(always)]
    fn dw_dr_over_r_fast(&self, r: T, inv_r: T, inv_h: T) -> T {
        let _ = inv_r;
        let s = r * inv_h * T::c(0.5);
        if s >= T::one() {
            return T::zero();
        }
        let t = T::one() - s;
        // (−12 t² or −20 t³) σ_D / h^D / (4 h²)
        let f = inv_pow::<T, D>(inv_h) * inv_h * inv_h * T::c(0.25);
        match D {
            1 => T::c(5.0 / 8.0 * -12.0) * f * t * t,
            2 => T::c(7.0 / (4.0 * core::f64::consts::PI) * -20.0) * f * t * t * t,
            _ => T::c(21.0 / (16.0 * core::f64::consts::PI) * -20.0) * f * t * t * t,
        }
    }
}

/// The Gaussian of Eq. (50), W = (π h²)^(−D/2) exp(−r²/h²), cut off at `cutoff · h`.
///
/// A Gaussian has no compact support. We truncate it at `cutoff` smoothing lengths (default 3,
/// as is common in SPH codes) without renormalising, so that W, dW/dr and the influence
/// function of Eq. (51), ω = (2/h²) W, are exactly the paper's inside the cut-off. The mass
/// lost beyond the cut-off is [`Gaussian::truncation_deficit`]: at 3h it is 2.2e-5 in 1D,
/// 1.2e-4 in 2D and 4.4e-4 in 3D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    cutoff: f64,
}

impl Default for Gaussian {
    fn default() -> Self {
        Self { cutoff: 3.0 }
    }
}

impl Gaussian {
    /// A Gaussian cut off at `cutoff · h`; the cut-off must be finite and at least 1.
    pub fn new(cutoff: f64) -> Result<Self, SphError> {
        if !(cutoff.is_finite() && cutoff >= 1.0) {
            return Err(SphError::InvalidParameter {
                name: "gaussian cutoff",
                value: cutoff,
                expected: "a finite number of smoothing lengths >= 1 (3 is usual)",
            });
        }
        Ok(Self { cutoff })
    }

    /// The cut-off in smoothing lengths.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// 1 − ∫_{r < cutoff·h} W dV, the kernel mass lost by the truncation, in dimension `d`.
    ///
    /// In `d + 2` dimensions it is also the relative deficit of the second moment in `d`
    /// dimensions, (1/d) ∫_{r < cutoff·h} ω r² dV with ω = −W′/r, i.e. of K = M ≈ I: the
    /// integrand r^(d+1) e^(−r²/h²) is the radial Gaussian density of dimension d + 2.
    pub fn truncation_deficit(&self, d: usize) -> f64 {
        // The regularised upper incomplete gamma function Q(d/2, c²).
        let x = self.cutoff * self.cutoff;
        let e = (-x).exp();
        if d.is_multiple_of(2) {
            // Q(m, x) = e^(−x) Σ_{k<m} x^k / k!
            let mut term = 1.0;
            let mut sum = 0.0;
            for k in 0..d / 2 {
                if k > 0 {
                    term *= x / k as f64;
                }
                sum += term;
            }
            e * sum
        } else {
            // Q(m + ½, x) = erfc(√x) + e^(−x) Σ_{k<m} x^(k+½) / Γ(k + 3/2)
            let mut sum = 0.0;
            let mut term = x.sqrt() / (0.5 * core::f64::consts::PI.sqrt()); // k = 0: Γ(3/2) = √π/2
            for k in 0..d / 2 {
                if k > 0 {
                    term *= x / (k as f64 + 0.5);
                }
                sum += term;
            }
            erfc(self.cutoff) + e * sum
        }
    }
}

/// Complementary error function (Numerical Recipes' Chebyshev fit, relative error < 1.2e-7,
/// ample for reporting a truncation deficit).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

impl<T: Real, const D: usize> Kernel<T, D> for Gaussian
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        "gaussian"
    }
    #[inline(always)]
    fn support_factor(&self) -> T {
        T::c(self.cutoff)
    }
    #[inline(always)]
    fn w(&self, r: T, h: T) -> T {
        let q = r / h;
        if q > T::c(self.cutoff) {
            return T::zero();
        }
        let norm = (T::pi() * h * h).powf(T::c(-(D as f64) / 2.0));
        norm * (-q * q).exp()
    }
    #[inline(always)]
    fn dw_dr(&self, r: T, h: T) -> T {
        -T::c(2.0) * r / (h * h) * <Self as Kernel<T, D>>::w(self, r, h)
    }
    #[inline(always)]
    fn dw_dr_over_r(&self, r: T, h: T) -> T {
        // Eq. (51): −W'/r = (2/h²) W.
        -T::c(2.0) / (h * h) * <Self as Kernel<T, D>>::w(self, r, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four-lane cubic spline against the scalar one, bit for bit: q across both pieces,
    /// exactly 1 and 2, beyond the support, r = 0 (1/r infinite) and NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_four_lane_cubic_spline_equals_the_scalar_one() {
        use std::arch::x86_64::*;
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        let k = CubicSpline;
        let mut r: Vec<f64> = (0..=250).map(|i| i as f64 * 0.01 * 0.37).collect();
        r.extend([0.37, 0.74, 0.7400000000000001, f64::NAN, 1e300]);
        for h in [0.37, 1e-3, 2.5] {
            let inv_h = 1.0 / h;
            let r: Vec<f64> = r.iter().map(|r| r * h / 0.37).collect();
            for c in r.chunks(4) {
                let r4: [f64; 4] = std::array::from_fn(|i| c.get(i).copied().unwrap_or(0.0));
                let inv_r4 = r4.map(|r| 1.0 / r);
                let (mut dw, mut w) = ([0.0; 4], [0.0; 4]);
                // SAFETY: AVX2 is present (checked above); four f64 in and out.
                unsafe {
                    let r = _mm256_loadu_pd(r4.as_ptr());
                    let inv_h4 = _mm256_set1_pd(inv_h);
                    let v = avx2::cubic_spline_dw_dr_over_r(
                        r,
                        _mm256_loadu_pd(inv_r4.as_ptr()),
                        inv_h4,
                    );
                    _mm256_storeu_pd(dw.as_mut_ptr(), v);
                    let v = avx2::cubic_spline_w_unit(_mm256_mul_pd(r, inv_h4));
                    _mm256_storeu_pd(w.as_mut_ptr(), v);
                }
                for i in 0..4 {
                    let scalar = <CubicSpline as Kernel<f64, 3>>::dw_dr_over_r_fast(
                        &k, r4[i], inv_r4[i], inv_h,
                    );
                    assert_eq!(dw[i].to_bits(), scalar.to_bits(), "r = {}, h = {h}", r4[i]);
                    let scalar = <CubicSpline as Kernel<f64, 3>>::w(&k, r4[i] * inv_h, 1.0);
                    assert_eq!(
                        w[i].to_bits(),
                        scalar.to_bits(),
                        "w, r = {}, h = {h}",
                        r4[i]
                    );
                }
            }
        }
    }

    /// The eight-lane forms against the scalar ones, bit for bit, on the values of the four-lane
    /// test.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_eight_lane_cubic_spline_equals_the_scalar_one() {
        use std::arch::x86_64::*;
        if !neighbors::simd::avx512_available() {
            eprintln!("no AVX-512 on this machine (or PDSPH_NO_AVX512/NO_SIMD=1): not compared");
            return;
        }
        let k = CubicSpline;
        let mut r: Vec<f64> = (0..=250).map(|i| i as f64 * 0.01 * 0.37).collect();
        r.extend([0.37, 0.74, 0.7400000000000001, f64::NAN, 1e300]);
        for h in [0.37, 1e-3, 2.5] {
            let inv_h = 1.0 / h;
            let r: Vec<f64> = r.iter().map(|r| r * h / 0.37).collect();
            for c in r.chunks(8) {
                let r8: [f64; 8] = std::array::from_fn(|i| c.get(i).copied().unwrap_or(0.0));
                let inv_r8 = r8.map(|r| 1.0 / r);
                let (mut dw, mut w) = ([0.0; 8], [0.0; 8]);
                // SAFETY: AVX-512 F and VL are present (checked above); eight f64 in and out.
                unsafe {
                    let r = _mm512_loadu_pd(r8.as_ptr());
                    let inv_h8 = _mm512_set1_pd(inv_h);
                    let v = avx512::cubic_spline_dw_dr_over_r(
                        r,
                        _mm512_loadu_pd(inv_r8.as_ptr()),
                        inv_h8,
                    );
                    _mm512_storeu_pd(dw.as_mut_ptr(), v);
                    let v = avx512::cubic_spline_w_unit(_mm512_mul_pd(r, inv_h8));
                    _mm512_storeu_pd(w.as_mut_ptr(), v);
                }
                for i in 0..8 {
                    let scalar = <CubicSpline as Kernel<f64, 3>>::dw_dr_over_r_fast(
                        &k, r8[i], inv_r8[i], inv_h,
                    );
                    assert_eq!(dw[i].to_bits(), scalar.to_bits(), "r = {}, h = {h}", r8[i]);
                    let scalar = <CubicSpline as Kernel<f64, 3>>::w(&k, r8[i] * inv_h, 1.0);
                    assert_eq!(
                        w[i].to_bits(),
                        scalar.to_bits(),
                        "w, r = {}, h = {h}",
                        r8[i]
                    );
                }
            }
        }
    }

    /// ∫ W dV by the composite Simpson rule in the radial coordinate.
    fn radial_integral<K: Kernel<f64, D>, const D: usize>(k: &K, h: f64) -> f64
    where
        Dim<D>: DimOps<D>,
    {
        let rmax = k.support_radius(h);
        let n = 20_000;
        let dr = rmax / n as f64;
        // Surface measure of the unit sphere: 2, 2π, 4π.
        let surf = D as f64 * <Dim<D> as DimOps<D>>::UNIT_BALL;
        let f = |r: f64| surf * r.powi(D as i32 - 1) * k.w(r, h);
        let mut s = f(0.0) + f(rmax);
        for i in 1..n {
            s += f(i as f64 * dr) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * dr / 3.0
    }

    fn check_kernel<K: Kernel<f64, D>, const D: usize>(k: K, deficit: f64)
    where
        Dim<D>: DimOps<D>,
    {
        for h in [0.3, 1.0, 2.5] {
            let m = radial_integral(&k, h);
            assert!(
                (m - (1.0 - deficit)).abs() < 1e-9,
                "{} in {D}D, h = {h}: ∫W = {m}",
                k.name()
            );
            // dW/dr against a central difference, and W'/r against dW/dr / r.
            for q in [0.1, 0.5, 0.99, 1.01, 1.5, 1.9, 2.5] {
                let r = q * h;
                if r >= k.support_radius(h) {
                    continue;
                }
                let e = 1e-6 * h;
                let fd = (k.w(r + e, h) - k.w(r - e, h)) / (2.0 * e);
                let scale = k.w(0.0, h) / h;
                assert!(
                    (k.dw_dr(r, h) - fd).abs() < 1e-7 * scale,
                    "{} dW/dr at q={q}",
                    k.name()
                );
                let ratio = k.dw_dr(r, h) / r;
                assert!((k.dw_dr_over_r(r, h) - ratio).abs() < 1e-12 * scale / h);
            }
            assert!(k.dw_dr_over_r(0.0, h).is_finite());
            for q in [0.0, 0.3, 0.99, 1.01, 1.7, 1.999, 2.5] {
                let r = q * h;
                let fast = k.dw_dr_over_r_fast(r, 1.0 / r, 1.0 / h);
                let slow = k.dw_dr_over_r(r, h);
                assert!(
                    (fast - slow).abs() <= 1e-13 * slow.abs().max(k.w(0.0, h) / (h * h)),
                    "{} q = {q}: {fast} {slow}",
                    k.name()
                );
            }
            assert!(k.dw_dr_over_r(0.0, h) < 0.0);
        }
    }

    #[test]
    fn kernels_are_normalised_with_consistent_derivatives() {
        let g = Gaussian::default();
        check_kernel::<_, 1>(CubicSpline, 0.0);
        check_kernel::<_, 2>(CubicSpline, 0.0);
        check_kernel::<_, 3>(CubicSpline, 0.0);
        check_kernel::<_, 1>(WendlandC2, 0.0);
        check_kernel::<_, 2>(WendlandC2, 0.0);
        check_kernel::<_, 3>(WendlandC2, 0.0);
        check_kernel::<_, 1>(g, g.truncation_deficit(1));
        check_kernel::<_, 2>(g, g.truncation_deficit(2));
        check_kernel::<_, 3>(g, g.truncation_deficit(3));
    }

    #[test]
    fn gaussian_influence_is_eq_51() {
        let g = Gaussian::default();
        for r in [0.0, 0.3, 1.2, 2.9] {
            let w = <Gaussian as Kernel<f64, 3>>::w(&g, r, 1.1);
            let omega = -<Gaussian as Kernel<f64, 3>>::dw_dr_over_r(&g, r, 1.1);
            assert!((omega - 2.0 / (1.1 * 1.1) * w).abs() <= 1e-15 * w.abs().max(1e-300));
        }
        assert!(Gaussian::new(0.5).is_err());
        assert!(Gaussian::new(f64::NAN).is_err());
        let g = Gaussian::default();
        assert!((g.truncation_deficit(3) - 4.4e-4).abs() < 0.1e-4);
        // Closed forms at c = 3: 1D erfc(3), 2D e^−9, 5D erfc(3) + e^−9 (2c/√π)(1 + 2c²/3).
        let e9 = (-9.0_f64).exp();
        assert!((g.truncation_deficit(1) - 2.209e-5).abs() < 1e-8);
        assert!((g.truncation_deficit(2) - e9).abs() < 1e-15);
        let d5 = 2.209e-5 + e9 * 6.0 / core::f64::consts::PI.sqrt() * 7.0;
        assert!((g.truncation_deficit(5) - d5).abs() < 1e-7);
    }
}
