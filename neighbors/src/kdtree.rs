//! kd-tree search on [kiddo](https://docs.rs/kiddo).

use crate::search::{ListBuilder, Predicate, dist2, validate};
use crate::{Dim, DimOps, NeighborError, NeighborList, NeighborSearch, Radius, Real, SearchMode};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::SVector;

/// A kd-tree over the points, rebuilt at every [`NeighborSearch::find_into`].
///
/// The tree (kiddo's `ImmutableKdTree`, in `f64`) proposes candidates within a radius enlarged
/// by a relative 1e-6; each candidate is then accepted or rejected by the same predicate, in `T`,
/// as the other searches use, so the lists are identical to theirs.
#[derive(Clone, Debug)]
pub struct KdTreeSearch<T: Real, const D: usize> {
    builder: ListBuilder,
    coords: Vec<[f64; D]>,
    _scalar: core::marker::PhantomData<T>,
}

impl<T: Real, const D: usize> Default for KdTreeSearch<T, D> {
    fn default() -> Self {
        Self {
            builder: ListBuilder::default(),
            coords: Vec::new(),
            _scalar: core::marker::PhantomData,
        }
    }
}

impl<T: Real, const D: usize> KdTreeSearch<T, D> {
    /// A new search.
    pub fn new() -> Self {
        Self::default()
    }
}

impl<T: Real, const D: usize> NeighborSearch<T, D> for KdTreeSearch<T, D>
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        "kd-tree"
    }

    fn find_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        let r_max = validate(points, radius)?;
        self.coords.clear();
        self.coords.extend(
            points
                .iter()
                .map(|p| core::array::from_fn(|k| p[k].to_f64())),
        );
        let tree = ImmutableKdTree::<f64, D>::new_from_slice(&self.coords).map_err(|e| {
            NeighborError::DomainTooLarge {
                detail: format!("kd-tree construction failed: {e:?}"),
            }
        })?;
        let pred = Predicate { radius, mode };
        let coords = &self.coords;
        self.builder.build(points.len(), out, |i, row| {
            let r = pred.query_radius(i, r_max).to_f64() * (1.0 + 1e-6);
            let found = tree
                .query(&coords[i])
                .within::<SquaredEuclidean<f64>>(r * r)
                .unsorted()
                .execute();
            for hit in found {
                let j = hit.item as usize;
                if j != i && pred.accepts(i, j, dist2(&points[i], &points[j])) {
                    row.push(j as u32);
                }
            }
        });
        Ok(())
    }
}
