//! Regular particle lattices, for tests, benchmarks and simple bodies.

use crate::Real;
use nalgebra::SVector;

/// Points of a regular lattice with `counts[k]` points along axis `k`, spacing `spacing`, the
/// first point at `origin + spacing / 2` in every axis (cell-centred: each point owns the cube
/// of side `spacing` around it, so the points exactly tile the box `origin .. origin + counts ×
/// spacing`). The last axis varies fastest.
///
/// Coordinates are computed in `f64` as `origin + (i + ½) spacing` and rounded once to `T`.
pub fn cell_centred<T: Real, const D: usize>(
    counts: [usize; D],
    spacing: f64,
    origin: [f64; D],
) -> Vec<SVector<T, D>> {
    let n: usize = counts.iter().product();
    let mut out = Vec::with_capacity(n);
    let mut idx = [0usize; D];
    for _ in 0..n {
        out.push(SVector::<T, D>::from_fn(|k, _| {
            T::c(origin[k] + (idx[k] as f64 + 0.5) * spacing)
        }));
        for k in (0..D).rev() {
            idx[k] += 1;
            if idx[k] < counts[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_and_positions() {
        let p = super::cell_centred::<f64, 2>([2, 3], 0.5, [1.0, 0.0]);
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], nalgebra::Vector2::new(1.25, 0.25));
        assert_eq!(p[1], nalgebra::Vector2::new(1.25, 0.75));
        assert_eq!(p[5], nalgebra::Vector2::new(1.75, 1.25));
    }
}
