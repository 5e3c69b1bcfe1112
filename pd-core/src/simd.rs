//! Run-time selection of the explicit AVX2 builds of the hot loops (the bond loops of the
//! force pass and of the deformation gradient) for f64 in 3D on x86-64.
//!
//! Each AVX2 build performs the same IEEE operations in the same order as the portable build
//! beside it (no fused multiply–add, no reassociation), so the two give bitwise the same
//! result and a run does not depend on the machine it ran on; tests compare them. The portable
//! build is the reference and serves f32, 2D and other targets.

#[cfg(target_arch = "x86_64")]
use std::any::TypeId;

/// Whether the AVX2 builds may be used: AVX2 detected at run time, and not switched off by
/// `PDSPH_NO_SIMD=1` in the environment (for comparisons of speed).
#[cfg(target_arch = "x86_64")]
pub(crate) fn available() -> bool {
    static OFF: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let off = *OFF.get_or_init(|| std::env::var_os("PDSPH_NO_SIMD").is_some_and(|v| v == "1"));
    !off && std::arch::is_x86_feature_detected!("avx2")
}

#[cfg(target_arch = "x86_64")]
/// Whether the scalar `T` is f64 and the dimension 3: the case the AVX2 builds cover.
pub(crate) fn is_f64x3<T: 'static, const D: usize>() -> bool {
    D == 3 && TypeId::of::<T>() == TypeId::of::<f64>()
}

#[cfg(target_arch = "x86_64")]
/// `a` as a `B`, when `A` and `B` are the same type.
pub(crate) fn same<A: 'static, B: 'static>(a: &A) -> Option<&B> {
    // SAFETY: the types are identical, so the pointer cast changes nothing.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &*(a as *const A as *const B) })
}

#[cfg(target_arch = "x86_64")]
/// `a` as a slice of `B`, when `A` and `B` are the same type.
pub(crate) fn same_slice<A: 'static, B: 'static>(a: &[A]) -> Option<&[B]> {
    // SAFETY: as in `same`; a slice pointer cast keeps the length.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &*(a as *const [A] as *const [B]) })
}

#[cfg(target_arch = "x86_64")]
/// `a` as a mutable `B`, when `A` and `B` are the same type.
pub(crate) fn same_mut<A: 'static, B: 'static>(a: &mut A) -> Option<&mut B> {
    // SAFETY: as in `same`.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &mut *(a as *mut A as *mut B) })
}

#[cfg(target_arch = "x86_64")]
/// `a` as a mutable slice of `B`, when `A` and `B` are the same type.
pub(crate) fn same_slice_mut<A: 'static, B: 'static>(a: &mut [A]) -> Option<&mut [B]> {
    // SAFETY: as in `same_slice`.
    (TypeId::of::<A>() == TypeId::of::<B>()).then(|| unsafe { &mut *(a as *mut [A] as *mut [B]) })
}

/// Four-lane helpers shared by the AVX2 builds.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    /// The three components of `v` in lanes 0–2, zero in lane 3.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn load3(v: &nalgebra::Vector3<f64>) -> __m256d {
        let mask = _mm256_setr_epi64x(-1, -1, -1, 0);
        // SAFETY: the mask reads the vector's three f64 and nothing past them.
        unsafe { _mm256_maskload_pd(v.as_ptr(), mask) }
    }

    /// Four contiguous f64.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn load4(v: &[f64; 4]) -> __m256d {
        // SAFETY: the array is four contiguous f64.
        unsafe { _mm256_loadu_pd(v.as_ptr()) }
    }

    /// Lane `K` (0x00, 0x55, 0xAA for lanes 0, 1, 2) of `v` in every lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn splat<const K: i32>(v: __m256d) -> __m256d {
        _mm256_permute4x64_pd::<K>(v)
    }

    /// The first three lanes of `v`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn lanes3(v: __m256d) -> [f64; 3] {
        let lo = _mm256_castpd256_pd128(v);
        let hi = _mm256_extractf128_pd::<1>(v);
        [
            _mm_cvtsd_f64(lo),
            _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo)),
            _mm_cvtsd_f64(hi),
        ]
    }
}
