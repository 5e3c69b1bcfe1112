//! All-pairs search: O(N²), the reference the other searches are tested against.

use crate::search::{ListBuilder, Predicate, dist2, validate};
use crate::{NeighborError, NeighborList, NeighborSearch, Radius, Real, SearchMode};
use nalgebra::SVector;

/// Checks every pair. Use it as a reference or for a few hundred particles.
#[derive(Clone, Debug, Default)]
pub struct BruteForce {
    builder: ListBuilder,
}

impl BruteForce {
    /// A new search.
    pub fn new() -> Self {
        Self::default()
    }
}

impl<T: Real, const D: usize> NeighborSearch<T, D> for BruteForce {
    fn name(&self) -> &'static str {
        "brute-force"
    }

    fn find_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        validate(points, radius)?;
        let pred = Predicate { radius, mode };
        self.builder.build(points.len(), out, |i, row| {
            let xi = &points[i];
            for (j, xj) in points.iter().enumerate() {
                if j != i && pred.accepts(i, j, dist2(xi, xj)) {
                    row.push(j as u32);
                }
            }
        });
        Ok(())
    }
}
