//! Spatial reordering: particles sorted along a Morton (Z-order) curve, so that particles close
//! in space are close in memory and a bond loop touches fewer cache lines.
//!
//! ```
//! use neighbors::{morton_order, Permutation};
//! use nalgebra::Vector2;
//! let pts = vec![Vector2::new(1.0, 1.0), Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)];
//! let perm: Permutation = morton_order(&pts).unwrap();
//! let sorted = perm.apply(&pts);
//! assert_eq!(sorted[0], Vector2::new(0.0, 0.0));
//! assert_eq!(perm.inverse().apply(&sorted), pts);
//! ```

use crate::search::validate;
use crate::{NeighborError, Radius, Real};
use nalgebra::SVector;

/// A reordering of `n` items: position `k` of the new order holds old item `source[k]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Permutation {
    source: Vec<u32>,
}

impl Permutation {
    /// The identity on `n` items.
    pub fn identity(n: usize) -> Self {
        Self {
            source: (0..n as u32).collect(),
        }
    }

    /// Builds from the old index of each new position; `None` unless it is a permutation.
    pub fn from_source(source: Vec<u32>) -> Option<Self> {
        let mut seen = vec![false; source.len()];
        for &s in &source {
            let s = s as usize;
            if s >= seen.len() || seen[s] {
                return None;
            }
            seen[s] = true;
        }
        Some(Self { source })
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.source.len()
    }

    /// True for a permutation of nothing.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    /// Old index of each new position.
    pub fn source(&self) -> &[u32] {
        &self.source
    }

    /// The items in the new order.
    pub fn apply<X: Clone>(&self, items: &[X]) -> Vec<X> {
        assert_eq!(items.len(), self.len(), "permutation length mismatch");
        self.source
            .iter()
            .map(|&s| items[s as usize].clone())
            .collect()
    }

    /// The permutation that undoes this one.
    pub fn inverse(&self) -> Self {
        let mut inv = vec![0u32; self.len()];
        for (k, &s) in self.source.iter().enumerate() {
            inv[s as usize] = k as u32;
        }
        Self { source: inv }
    }
}

/// Spreads the low `bits` bits of `v` so that consecutive bits land `d` apart.
#[inline]
fn spread(v: u64, bits: u32, d: u32) -> u64 {
    let mut out = 0u64;
    for b in 0..bits {
        out |= ((v >> b) & 1) << (b * d);
    }
    out
}

/// Morton key of a point in a bounding box, `63 / D` bits per axis.
fn morton_key<T: Real, const D: usize>(p: &SVector<T, D>, lo: &[f64; D], scale: &[f64; D]) -> u64 {
    let bits = 63 / D as u32;
    let max = ((1u64 << bits) - 1) as f64;
    let mut key = 0u64;
    for k in 0..D {
        let q = ((p[k].to_f64() - lo[k]) * scale[k]).clamp(0.0, max) as u64;
        key |= spread(q, bits, D as u32) << k;
    }
    key
}

/// The permutation that sorts points along a Morton curve over their bounding box (ties broken
/// by the original index, so the order is deterministic).
pub fn morton_order<T: Real, const D: usize>(
    points: &[SVector<T, D>],
) -> Result<Permutation, NeighborError> {
    validate(points, Radius::Uniform(T::one()))?;
    let mut lo = [f64::INFINITY; D];
    let mut hi = [f64::NEG_INFINITY; D];
    for p in points {
        for k in 0..D {
            lo[k] = lo[k].min(p[k].to_f64());
            hi[k] = hi[k].max(p[k].to_f64());
        }
    }
    let bits = 63 / D as u32;
    let max = ((1u64 << bits) - 1) as f64;
    // One scale for all axes keeps cells cubic, so the curve follows space, not the box's shape.
    let span = (0..D).map(|k| hi[k] - lo[k]).fold(0.0_f64, f64::max);
    let s = if span > 0.0 { max / span } else { 0.0 };
    let scale = [s; D];
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (morton_key(p, &lo, &scale), i as u32))
        .collect();
    keyed.sort_unstable();
    Ok(Permutation {
        source: keyed.into_iter().map(|(_, i)| i).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn morton_is_a_permutation_and_groups_octants() {
        let mut pts = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    pts.push(Vector3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let perm = morton_order(&pts).unwrap();
        assert!(Permutation::from_source(perm.source().to_vec()).is_some());
        // The first eight points of a Z-order on a 4³ grid fill the first 2³ octant.
        let sorted = perm.apply(&pts);
        assert!(
            sorted[..8]
                .iter()
                .all(|p| p.x < 2.0 && p.y < 2.0 && p.z < 2.0)
        );
        assert_eq!(perm.inverse().apply(&sorted), pts);
    }

    #[test]
    fn rejects_bad_input() {
        let empty: Vec<Vector3<f32>> = vec![];
        assert_eq!(
            morton_order(&empty),
            Err(NeighborError::Input(crate::InputError::Empty))
        );
        let bad = vec![Vector3::new(0.0, f32::NAN, 0.0)];
        assert!(matches!(
            morton_order(&bad),
            Err(NeighborError::Input(
                crate::InputError::NonFiniteCoordinate {
                    index: 0,
                    axis: 1,
                    ..
                }
            ))
        ));
    }
}
