//! The [`NeighborSearch`] trait, its inputs, and the machinery the three searches share.

use crate::{Dim, DimOps, NeighborError, NeighborList, Real};
use nalgebra::SVector;

/// The search radius of every particle.
#[derive(Clone, Copy, Debug)]
pub enum Radius<'a, T> {
    /// One radius for all particles.
    Uniform(T),
    /// One radius per particle (variable horizons or smoothing lengths).
    PerParticle(&'a [T]),
}

impl<T: Real> Radius<'_, T> {
    /// Radius of particle `i`.
    #[inline(always)]
    pub fn of(&self, i: usize) -> T {
        match self {
            Radius::Uniform(r) => *r,
            Radius::PerParticle(r) => r[i],
        }
    }
}

/// Which pairs a list contains.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SearchMode {
    /// `j ∈ N(i)` when `|x_i − x_j| ≤ r_i` (each particle gathers within its own radius; the
    /// list is symmetric only for a uniform radius).
    #[default]
    Gather,
    /// `j ∈ N(i)` when `|x_i − x_j| ≤ max(r_i, r_j)`: a symmetric list, as variable smoothing
    /// lengths and pairwise-antisymmetric forces need.
    Symmetric,
}

/// A neighbour search over points in `D` dimensions with scalar `T`.
///
/// Every implementation returns the same [`NeighborList`] for the same input: neighbours within
/// the radius (inclusive, `|x_i − x_j|² ≤ r²` evaluated in `T` as `Σ_k (x_j,k − x_i,k)²`),
/// excluding the particle itself, sorted ascending. Inputs are validated first: an empty set, a
/// non-finite coordinate or a radius that is not finite and positive (or whose square overflows
/// `T`) is a [`NeighborError`].
///
/// ```
/// use neighbors::{CellList, NeighborSearch, Radius, SearchMode};
/// use nalgebra::Vector2;
/// let pts: Vec<Vector2<f64>> = (0..4).map(|i| Vector2::new(i as f64, 0.0)).collect();
/// let list = CellList::new().find(&pts, Radius::Uniform(1.0), SearchMode::Gather).unwrap();
/// assert_eq!(list.neighbors(1), &[0, 2]);
/// ```
pub trait NeighborSearch<T: Real, const D: usize>: Send {
    /// A short name for reports (`"cell-list"`, `"kd-tree"`, `"brute-force"`).
    fn name(&self) -> &'static str;

    /// Builds the list into `out`, reusing its storage (and the search's own scratch space):
    /// call it again whenever the particles have moved.
    fn find_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError>;

    /// The rows of the first `rows` points only (clamped to the number of points), every point
    /// still a candidate: the list of [`find_into`](Self::find_into) cut after row
    /// `rows − 1`. For point sets whose tail needs no rows of its own, such as the periodic or
    /// mirror ghosts of a particle method. The default builds every row and drops the rest;
    /// [`CellList`](crate::CellList) builds only those asked for.
    fn find_rows_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        rows: usize,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        self.find_into(points, radius, mode, out)?;
        out.truncate_rows(rows);
        Ok(())
    }

    /// Builds a new list.
    fn find(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
    ) -> Result<NeighborList, NeighborError> {
        let mut out = NeighborList::new();
        self.find_into(points, radius, mode, &mut out)?;
        Ok(out)
    }
}

/// Checks the input of a search; returns the largest radius.
pub(crate) fn validate<T: Real, const D: usize>(
    points: &[SVector<T, D>],
    radius: Radius<'_, T>,
) -> Result<T, NeighborError> {
    crate::input::check_positions(points)?;
    if points.len() > u32::MAX as usize {
        return Err(NeighborError::TooManyParticles {
            count: points.len(),
            max: u32::MAX as usize,
        });
    }
    let ok = |r: T| r.is_finite() && r > T::zero() && (r * r).is_finite();
    match radius {
        Radius::Uniform(r) => {
            if !ok(r) {
                return Err(NeighborError::InvalidRadius {
                    index: None,
                    value: r.to_f64(),
                });
            }
            Ok(r)
        }
        Radius::PerParticle(rs) => {
            crate::input::check_len("search radii", points.len(), rs.len())?;
            let mut max = T::zero();
            for (index, &r) in rs.iter().enumerate() {
                if !ok(r) {
                    return Err(NeighborError::InvalidRadius {
                        index: Some(index),
                        value: r.to_f64(),
                    });
                }
                max = max.max(r);
            }
            Ok(max)
        }
    }
}

/// Squared distance, evaluated identically by every search so that all agree to the last bit.
#[inline(always)]
pub(crate) fn dist2<T: Real, const D: usize>(xi: &SVector<T, D>, xj: &SVector<T, D>) -> T {
    let mut s = T::zero();
    for k in 0..D {
        let d = xj[k] - xi[k];
        s += d * d;
    }
    s
}

/// The inclusion rule shared by every search.
#[derive(Clone, Copy)]
pub(crate) struct Predicate<'a, T> {
    pub radius: Radius<'a, T>,
    pub mode: SearchMode,
}

impl<T: Real> Predicate<'_, T> {
    /// Radius a query around particle `i` must cover.
    #[inline(always)]
    pub fn query_radius(&self, i: usize, r_max: T) -> T {
        match self.mode {
            SearchMode::Gather => self.radius.of(i),
            SearchMode::Symmetric => r_max,
        }
    }

    /// Whether `j` belongs to `N(i)` given their squared distance.
    #[inline(always)]
    pub fn accepts(&self, i: usize, j: usize, d2: T) -> bool {
        let r = match self.mode {
            SearchMode::Gather => self.radius.of(i),
            SearchMode::Symmetric => self.radius.of(i).max(self.radius.of(j)),
        };
        d2 <= r * r
    }
}

/// Particles per work unit: large enough to amortise scheduling, small enough to balance.
const CHUNK: usize = 1024;

#[derive(Clone, Debug, Default)]
struct Chunk {
    counts: Vec<u32>,
    indices: Vec<u32>,
}

/// Assembles a [`NeighborList`] from a per-particle visitor, in parallel over fixed chunks of
/// particles. The result does not depend on the number of threads: chunk boundaries are fixed
/// and each particle's row is sorted.
#[derive(Clone, Debug, Default)]
pub(crate) struct ListBuilder {
    chunks: Vec<Chunk>,
}

impl ListBuilder {
    pub fn build<F>(&mut self, n: usize, out: &mut NeighborList, visit: F)
    where
        F: Fn(usize, &mut Vec<u32>) + Sync,
    {
        let n_chunks = n.div_ceil(CHUNK);
        self.chunks.resize_with(n_chunks, Chunk::default);
        let fill = |(c, chunk): (usize, &mut Chunk)| {
            chunk.counts.clear();
            chunk.indices.clear();
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let start = chunk.indices.len();
                visit(i, &mut chunk.indices);
                chunk.indices[start..].sort_unstable();
                chunk.counts.push((chunk.indices.len() - start) as u32);
            }
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            self.chunks[..n_chunks]
                .par_iter_mut()
                .enumerate()
                .for_each(fill);
        }
        #[cfg(not(feature = "parallel"))]
        self.chunks[..n_chunks]
            .iter_mut()
            .enumerate()
            .for_each(fill);

        out.offsets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.push(0);
        let mut total = 0usize;
        for chunk in &self.chunks[..n_chunks] {
            for &c in &chunk.counts {
                total += c as usize;
                out.offsets.push(total);
            }
        }
        out.indices.clear();
        out.indices.reserve(total);
        for chunk in &self.chunks[..n_chunks] {
            out.indices.extend_from_slice(&chunk.indices);
        }
    }
}

/// The three searches behind one type, chosen at run time (e.g. from a scene file).
///
/// Dispatch happens once per list build, never per pair.
// One search object exists per solver, so the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum AnySearch<T: Real, const D: usize>
where
    Dim<D>: DimOps<D>,
{
    /// Uniform cell list (the default).
    CellList(crate::CellList<T, D>),
    /// kd-tree built on kiddo.
    #[cfg(feature = "kdtree")]
    KdTree(crate::KdTreeSearch<T, D>),
    /// All pairs: the reference in tests.
    BruteForce(crate::BruteForce),
}

/// The name of a search method, as scene files and sweeps spell it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SearchMethod {
    /// Uniform cell list.
    #[default]
    CellList,
    /// kd-tree.
    KdTree,
    /// All pairs.
    BruteForce,
}

impl SearchMethod {
    /// All methods this build supports.
    pub fn all() -> &'static [SearchMethod] {
        #[cfg(feature = "kdtree")]
        {
            &[
                SearchMethod::CellList,
                SearchMethod::KdTree,
                SearchMethod::BruteForce,
            ]
        }
        #[cfg(not(feature = "kdtree"))]
        {
            &[SearchMethod::CellList, SearchMethod::BruteForce]
        }
    }
}

impl<T: Real, const D: usize> AnySearch<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// A search of the given method. Without the `kdtree` feature, `KdTree` falls back to the
    /// cell list (the results are identical; only the time differs).
    pub fn new(method: SearchMethod) -> Self {
        match method {
            SearchMethod::CellList => AnySearch::CellList(crate::CellList::new()),
            #[cfg(feature = "kdtree")]
            SearchMethod::KdTree => AnySearch::KdTree(crate::KdTreeSearch::new()),
            #[cfg(not(feature = "kdtree"))]
            SearchMethod::KdTree => AnySearch::CellList(crate::CellList::new()),
            SearchMethod::BruteForce => AnySearch::BruteForce(crate::BruteForce::new()),
        }
    }
}

impl<T: Real, const D: usize> NeighborSearch<T, D> for AnySearch<T, D>
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        match self {
            AnySearch::CellList(s) => NeighborSearch::<T, D>::name(s),
            #[cfg(feature = "kdtree")]
            AnySearch::KdTree(s) => NeighborSearch::<T, D>::name(s),
            AnySearch::BruteForce(s) => NeighborSearch::<T, D>::name(s),
        }
    }

    fn find_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        match self {
            AnySearch::CellList(s) => s.find_into(points, radius, mode, out),
            #[cfg(feature = "kdtree")]
            AnySearch::KdTree(s) => s.find_into(points, radius, mode, out),
            AnySearch::BruteForce(s) => s.find_into(points, radius, mode, out),
        }
    }

    fn find_rows_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        rows: usize,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        match self {
            AnySearch::CellList(s) => s.find_rows_into(points, radius, mode, rows, out),
            #[cfg(feature = "kdtree")]
            AnySearch::KdTree(s) => s.find_rows_into(points, radius, mode, rows, out),
            AnySearch::BruteForce(s) => s.find_rows_into(points, radius, mode, rows, out),
        }
    }
}
