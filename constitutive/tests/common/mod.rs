//! Helpers shared by the constitutive tests.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use neighbors::Real;

/// SplitMix64: deterministic random numbers without another dependency.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    /// A random symmetric matrix with entries in [−1, 1].
    pub fn symmetric(&mut self) -> Matrix3<f64> {
        let a = Matrix3::from_fn(|_, _| self.range(-1.0, 1.0));
        (a + a.transpose()) * 0.5
    }
}

/// Converts an f64 matrix to T.
pub fn to<T: Real>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::c)
}

/// Converts a T matrix to f64.
pub fn to64<T: Real>(m: &Matrix3<T>) -> Matrix3<f64> {
    m.map(|x| x.to_f64())
}

/// A rotation by `angle` about a general (not a coordinate) axis.
pub fn rotation(angle: f64) -> Matrix3<f64> {
    let axis = Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    *Rotation3::from_axis_angle(&axis, angle).matrix()
}
