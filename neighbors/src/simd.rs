//! Run-time selection of explicit SIMD builds, shared by the crates that have them (the bond
//! loops of `pd-core`, the pair loops of `sph-core`).
//!
//! A crate's AVX2 build of a loop performs the same IEEE operations in the same order as the
//! portable build beside it (no fused multiply–add, no reassociation), so the two give bitwise
//! the same result and a run does not depend on the machine it ran on. These helpers say
//! whether such a build may run, and hand a generic `T` over as the concrete type it is.
//!
//! ```
//! // A slice of a generic scalar seen as the f64 it is, and not as anything else.
//! fn as_f64<T: 'static>(a: &[T]) -> Option<&[f64]> {
//!     neighbors::simd::same_slice::<T, f64>(a)
//! }
//! assert_eq!(as_f64(&[1.0f64, 2.0]), Some(&[1.0, 2.0][..]));
//! assert_eq!(as_f64(&[1.0f32]), None);
//! ```

use std::any::TypeId;

/// Whether AVX2 builds may be used: on x86-64, AVX2 detected at run time and not switched off
/// by `PDSPH_NO_SIMD=1` in the environment (for comparisons of speed); never elsewhere.
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static OFF: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        let off = *OFF.get_or_init(|| std::env::var_os("PDSPH_NO_SIMD").is_some_and(|v| v == "1"));
        !off && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Whether AVX-512 builds may be used: [`avx2_available`], AVX-512 F and VL and POPCNT (which
/// the builds' mask counts use) detected at run time, and not switched off by `PDSPH_NO_AVX512=1` (which leaves the AVX2 builds on, so that
/// one binary compares the two). An AVX-512 build gives bitwise the results of the AVX2 and the
/// portable builds beside it (a NaN's sign bit aside, which the AVX2 builds' masking may flip).
pub fn avx512_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static OFF: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        let off =
            *OFF.get_or_init(|| std::env::var_os("PDSPH_NO_AVX512").is_some_and(|v| v == "1"));
        !off && avx2_available()
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Whether the scalar `T` is f64 and the dimension 3: the case the SIMD builds cover.
pub fn is_f64x3<T: 'static, const D: usize>() -> bool {
    D == 3 && TypeId::of::<T>() == TypeId::of::<f64>()
}

/// `a` as a `B`, when `A` and `B` are the same type.
pub fn same<A: 'static, B: 'static>(a: &A) -> Option<&B> {
    // SAFETY: the types are identical, so the pointer cast changes nothing.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &*(a as *const A as *const B) })
}

/// `a` as a slice of `B`, when `A` and `B` are the same type.
pub fn same_slice<A: 'static, B: 'static>(a: &[A]) -> Option<&[B]> {
    // SAFETY: as in `same`; a slice pointer cast keeps the length.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &*(a as *const [A] as *const [B]) })
}

/// `a` as a mutable `B`, when `A` and `B` are the same type.
pub fn same_mut<A: 'static, B: 'static>(a: &mut A) -> Option<&mut B> {
    // SAFETY: as in `same`.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &mut *(a as *mut A as *mut B) })
}

/// `a` as a mutable slice of `B`, when `A` and `B` are the same type.
pub fn same_slice_mut<A: 'static, B: 'static>(a: &mut [A]) -> Option<&mut [B]> {
    // SAFETY: as in `same_slice`.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &mut *(a as *mut [A] as *mut [B]) })
}

/// Four-lane shuffles shared by the AVX2 builds.
#[cfg(target_arch = "x86_64")]
pub mod avx2 {
    use std::arch::x86_64::*;

    /// Rows of the 4 × 4 matrix whose columns are `c`: lane k of row i is lane i of `c[k]`
    /// (four vectors into component registers, or back).
    ///
    /// # Safety
    /// Outside a function with AVX2 enabled, the CPU must have AVX2 ([`super::avx2_available`]).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn transpose(c: [__m256d; 4]) -> [__m256d; 4] {
        let t0 = _mm256_unpacklo_pd(c[0], c[1]);
        let t1 = _mm256_unpackhi_pd(c[0], c[1]);
        let t2 = _mm256_unpacklo_pd(c[2], c[3]);
        let t3 = _mm256_unpackhi_pd(c[2], c[3]);
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }

    /// Rows 0–2 of [`transpose`]: components 0–2 of four vectors.
    ///
    /// # Safety
    /// As for [`transpose`].
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn rows3(c: [__m256d; 4]) -> [__m256d; 3] {
        // Inlined, the fourth row's shuffle is dead code and goes.
        let [r0, r1, r2, _] = transpose(c);
        [r0, r1, r2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_identical_types_are_handed_over() {
        assert!(is_f64x3::<f64, 3>());
        assert!(!is_f64x3::<f32, 3>() && !is_f64x3::<f64, 2>());
        assert_eq!(same::<f64, f64>(&1.5), Some(&1.5));
        assert!(same::<f32, f64>(&1.5).is_none());
        let mut v = [1.0f64, 2.0];
        same_slice_mut::<f64, f64>(&mut v).unwrap()[1] = 3.0;
        *same_mut::<f64, f64>(&mut v[0]).unwrap() = 4.0;
        assert_eq!(v, [4.0, 3.0]);
        assert!(same_slice_mut::<f64, u64>(&mut v).is_none());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn transposes_swap_vectors_and_components() {
        use std::arch::x86_64::*;
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let m: [[f64; 4]; 4] =
            std::array::from_fn(|k| std::array::from_fn(|i| (10 * k + i) as f64));
        let mut out = [[0.0; 4]; 4];
        let mut out3 = [[0.0; 4]; 3];
        // SAFETY: AVX2 is present (checked above); four f64 per load and store.
        unsafe {
            let c = m.map(|v| _mm256_loadu_pd(v.as_ptr()));
            for (o, r) in out.iter_mut().zip(avx2::transpose(c)) {
                _mm256_storeu_pd(o.as_mut_ptr(), r);
            }
            for (o, r) in out3.iter_mut().zip(avx2::rows3(c)) {
                _mm256_storeu_pd(o.as_mut_ptr(), r);
            }
        }
        for i in 0..4 {
            for k in 0..4 {
                assert_eq!(out[i][k], m[k][i]);
                if i < 3 {
                    assert_eq!(out3[i][k], m[k][i]);
                }
            }
        }
    }
}
