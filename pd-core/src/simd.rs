//! Run-time selection of the explicit AVX2 builds of the hot loops (the bond loops of the
//! force pass and of the deformation gradient) for f64 in 3D on x86-64.
//!
//! Each AVX2 build performs the same IEEE operations in the same order as the portable build
//! beside it (no fused multiply–add, no reassociation), so the two give bitwise the same
//! result and a run does not depend on the machine it ran on; tests compare them. The portable
//! build is the reference and serves f32, 2D and other targets.

#[cfg(target_arch = "x86_64")]
pub(crate) use neighbors::simd::{
    avx2_available as available, is_f64x3, same, same_mut, same_slice, same_slice_mut,
};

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
