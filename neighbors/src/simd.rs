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

/// Whether the scalar `T` is f64 and the dimension 3: the case the AVX2 builds cover.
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
}
