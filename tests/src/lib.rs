//! Shared helpers of the workspace's cross-crate tests: random particle clouds and the
//! instantiation of generic checks over f32/f64 × 2D/3D × kernel.
//!
//! The tests themselves are in `tests/tests/`.

use nalgebra::SVector;
use neighbors::Real;

/// A deterministic pseudo-random generator (SplitMix64), so helpers need no extra crate.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
}

/// A random particle cloud in the unit box: positions, volumes (box volume / n) and
/// per-particle smoothing lengths `h_i ∈ [h_lo, h_hi] × n^(−1/D)`.
pub fn random_cloud<T: Real, const D: usize>(
    seed: u64,
    n: usize,
    h_lo: f64,
    h_hi: f64,
) -> (Vec<SVector<T, D>>, Vec<T>, Vec<T>) {
    let mut rng = SplitMix(seed);
    let spacing = (1.0 / n as f64).powf(1.0 / D as f64);
    let x = (0..n)
        .map(|_| SVector::<T, D>::from_fn(|_, _| T::c(rng.uniform())))
        .collect();
    let v = vec![T::c(1.0 / n as f64); n];
    let h = (0..n)
        .map(|_| T::c(rng.range(h_lo, h_hi) * spacing))
        .collect();
    (x, v, h)
}

/// Largest absolute entry of a matrix or vector, as f64.
pub fn max_abs<T: Real, const R: usize, const C: usize>(m: &nalgebra::SMatrix<T, R, C>) -> f64 {
    m.iter().fold(0.0, |a, x| a.max(x.to_f64().abs()))
}
