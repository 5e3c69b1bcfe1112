//! Uniform cell list: the default search.

use crate::search::{ListBuilder, Predicate, dist2, validate};
use crate::{Dim, DimOps, NeighborError, NeighborList, NeighborSearch, Radius, Real, SearchMode};
use nalgebra::SVector;

mod blocks;

/// Particles per work unit of the block scan (whole cells: a unit ends at the first cell
/// boundary past this many).
const UNIT: usize = 1024;

/// The destination of the block scan's rows, written by the work units in parallel.
#[derive(Clone, Copy)]
struct SharedSlots(*mut u32);

// SAFETY: the units write disjoint ranges (see `CellList::block_scan`).
unsafe impl Send for SharedSlots {}
unsafe impl Sync for SharedSlots {}

impl SharedSlots {
    /// Copies `row` to slots `at .. at + row.len()`.
    ///
    /// # Safety
    /// The slots lie in the allocation, and no other thread touches them meanwhile.
    #[inline]
    unsafe fn write(self, at: usize, row: &[u32]) {
        // SAFETY: the caller's contract.
        unsafe { core::ptr::copy_nonoverlapping(row.as_ptr(), self.0.add(at), row.len()) };
    }
}

/// Uniform grid of cells of side `r_max / k` across the last axis and `r_max / 2k` along it.
///
/// Particles are bucketed by cell (a counting sort when the grid is dense, a sort of cell keys
/// when the particles are spread thinly over a large region, e.g. ejecta after a blast) and
/// their positions copied into cell order. Cells along the last axis are contiguous, so a query
/// visits rows of cells: for each row the sphere of radius `r` reaches (pruned by the distance
/// to each slab across), it scans the run of cells the sphere covers along the row, and tests
/// each candidate with the exact predicate shared by all searches. Thin cells along the row
/// cut the run close to the sphere at little cost (one row is one contiguous range).
///
/// That per-query scan serves gather rows with a radius per particle, grids too sparse to index
/// densely, and every search of [`with_cells_per_radius`](Self::with_cells_per_radius). The
/// default ([`new`](Self::new)) answers the searches whose query radius is the same for all
/// particles — one radius, or the symmetric search — by the *block scan* instead: cells at
/// least as wide as the radius on every axis, so that a particle's neighbours lie in the 3^D
/// cells around its own; the particles of those cells are gathered once per cell, sorted by
/// index once, and every particle of the cell tests them all in that order (eight or sixteen at
/// a time by an AVX-512 build where the CPU has it), so its row comes out ascending without a
/// sort of its own. Both scans give the list every search gives.
///
/// `k = 2` is the per-query default; the benchmark `neighbor_build` compares the block scan
/// and the per-query scan with 1, 2 and 3.
#[derive(Clone, Debug)]
pub struct CellList<T: Real, const D: usize> {
    blocks: bool,
    units: Vec<blocks::Unit<T>>,
    unit_cells: Vec<usize>,
    cells_per_radius: usize,
    last_axis_cells_per_radius: usize,
    builder: ListBuilder,
    order: Vec<u32>,
    sorted: Vec<SVector<T, D>>,
    /// The search radii in cell order (symmetric search with one radius per particle only).
    sorted_r: Vec<T>,
    cell_of: Vec<u64>,
    dense_start: Vec<u32>,
    cursor: Vec<u32>,
    sparse: Vec<(u64, u32)>,
    sparse_ids: Vec<u64>,
    sparse_start: Vec<u32>,
}

impl<T: Real, const D: usize> Default for CellList<T, D> {
    fn default() -> Self {
        Self {
            blocks: true,
            ..Self::with_cells_per_radius(2)
        }
    }
}

/// Largest number of cells a grid may address (keys are `u64`).
const MAX_CELLS: f64 = (1u64 << 62) as f64;

#[derive(Clone, Copy, Debug)]
struct Grid<const D: usize> {
    origin: [f64; D],
    cell: [f64; D],
    inv_cell: [f64; D],
    dims: [u64; D],
    strides: [u64; D],
    total: u64,
}

/// The points' bounding box, in f64.
fn bounds<T: Real, const D: usize>(points: &[SVector<T, D>]) -> ([f64; D], [f64; D]) {
    let mut lo = [f64::INFINITY; D];
    let mut hi = [f64::NEG_INFINITY; D];
    for p in points {
        for k in 0..D {
            let v = p[k].to_f64();
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
        }
    }
    (lo, hi)
}

impl<const D: usize> Grid<D> {
    fn new<T: Real>(points: &[SVector<T, D>], cell: [f64; D]) -> Result<Self, NeighborError> {
        let (lo, hi) = bounds(points);
        Self::from_bounds(lo, hi, cell)
    }

    fn from_bounds(lo: [f64; D], hi: [f64; D], cell: [f64; D]) -> Result<Self, NeighborError> {
        let mut cell = cell;
        loop {
            let cells: Vec<f64> = (0..D)
                .map(|k| ((hi[k] - lo[k]) / cell[k]).trunc() + 1.0)
                .collect();
            let total: f64 = cells.iter().product();
            if total.is_finite() && total <= MAX_CELLS {
                let mut dims = [0u64; D];
                for k in 0..D {
                    dims[k] = cells[k] as u64;
                }
                let mut strides = [1u64; D];
                for k in (0..D.saturating_sub(1)).rev() {
                    strides[k] = strides[k + 1] * dims[k + 1];
                }
                return Ok(Self {
                    origin: lo,
                    cell,
                    inv_cell: cell.map(|c| 1.0 / c),
                    dims,
                    strides,
                    total: total as u64,
                });
            }
            // Coarser cells keep the keys in range; the list is unchanged, only slower.
            cell = cell.map(|c| 2.0 * c);
            if !cell.iter().all(|c| c.is_finite()) {
                return Err(NeighborError::DomainTooLarge {
                    detail: format!("bounding box {lo:?} .. {hi:?}"),
                });
            }
        }
    }

    /// Whether `n` particles are bucketed with an index of every cell (else of the occupied
    /// cells only, sorted).
    fn indexes_densely(&self, n: usize) -> bool {
        self.total <= (2 * n as u64 + 1024).min(u32::MAX as u64 - 1)
    }

    #[inline(always)]
    fn coord(&self, v: f64, k: usize) -> u64 {
        // Truncation is the floor for the non-negative values that survive the clamp (and
        // avoids a libm call where `floor` is not an instruction).
        let c = (v - self.origin[k]) * self.inv_cell[k];
        if c <= 0.0 {
            0
        } else {
            (c as u64).min(self.dims[k] - 1)
        }
    }

    #[inline(always)]
    fn key<T: Real>(&self, p: &SVector<T, D>) -> u64 {
        let mut key = 0;
        for k in 0..D {
            key += self.coord(p[k].to_f64(), k) * self.strides[k];
        }
        key
    }

    /// Calls `row(lo_key, hi_key)` for every run of cells along the last axis that a sphere of
    /// squared radius `rem2` around `x` can reach, pruning by the distance to each slab.
    #[inline(always)]
    fn rows(
        &self,
        axis: usize,
        x: &[f64; D],
        rem2: f64,
        base: u64,
        row: &mut impl FnMut(u64, u64),
    ) {
        let s = rem2.sqrt();
        let lo = self.coord(x[axis] - s, axis);
        let hi = self.coord(x[axis] + s, axis);
        if axis + 1 == D {
            row(base + lo, base + hi);
            return;
        }
        for c in lo..=hi {
            let a = self.origin[axis] + c as f64 * self.cell[axis];
            let b = a + self.cell[axis];
            let d = if x[axis] < a {
                a - x[axis]
            } else if x[axis] > b {
                x[axis] - b
            } else {
                0.0
            };
            let r2 = rem2 - d * d;
            if r2 >= 0.0 {
                self.rows(axis + 1, x, r2, base + c * self.strides[axis], row);
            }
        }
    }
}

impl<T: Real, const D: usize> CellList<T, D> {
    /// The default cell list: the block scan where it applies, else the per-query scan with
    /// cells of half the largest radius (see the type's documentation).
    pub fn new() -> Self {
        Self::default()
    }

    /// A cell list that always scans per query, with cells of side `r_max / cells_per_radius`
    /// (at least 1) across the rows and half that along them.
    pub fn with_cells_per_radius(cells_per_radius: usize) -> Self {
        Self {
            blocks: false,
            units: Vec::new(),
            unit_cells: Vec::new(),
            cells_per_radius: cells_per_radius.max(1),
            last_axis_cells_per_radius: 2 * cells_per_radius.max(1),
            builder: ListBuilder::default(),
            order: Vec::new(),
            sorted: Vec::new(),
            sorted_r: Vec::new(),
            cell_of: Vec::new(),
            dense_start: Vec::new(),
            cursor: Vec::new(),
            sparse: Vec::new(),
            sparse_ids: Vec::new(),
            sparse_start: Vec::new(),
        }
    }

    /// The order in which this cell list stores particles for a search of largest radius
    /// `r_max`: cells in row-major order (the last axis fastest), within a cell by index.
    ///
    /// This is the per-query scan's grid (cells of r/k across the rows): when the particles are
    /// already in this order, every row of that scan comes out ascending and the final sort of
    /// each row reduces to a linear check. The block scan of the default sorts each cell's
    /// candidates whatever the order.
    pub fn cell_order(
        &mut self,
        points: &[SVector<T, D>],
        r_max: T,
    ) -> Result<crate::Permutation, NeighborError> {
        let r_max = validate(points, Radius::Uniform(r_max))?;
        let grid = Grid::new(points, self.cell_sizes(r_max.to_f64()))?;
        self.bucket(points, &grid);
        Ok(crate::Permutation::from_source(self.order.clone())
            .expect("the bucket order is a permutation"))
    }

    /// The rows of the first `rows` points by the block scan, after `bucket` on a dense grid of
    /// cells at least as wide as every query radius.
    fn block_scan(
        &mut self,
        points: &[SVector<T, D>],
        grid: &Grid<D>,
        uniform: Option<T>,
        radii: &[T],
        rows: usize,
        out: &mut NeighborList,
    ) {
        let cells = grid.total as usize;
        let start = &self.dense_start;
        // Work units of whole cells, fixed by the data alone (not by the number of threads).
        self.unit_cells.clear();
        self.unit_cells.push(0);
        let mut next = UNIT;
        for c in 0..cells {
            if start[c + 1] as usize >= next {
                self.unit_cells.push(c + 1);
                next = start[c + 1] as usize + UNIT;
            }
        }
        if *self.unit_cells.last().expect("one boundary") != cells {
            self.unit_cells.push(cells);
        }
        let n_units = self.unit_cells.len() - 1;
        self.units.resize_with(n_units, Default::default);
        let shared = blocks::Shared {
            grid,
            points,
            order: &self.order,
            sorted: &self.sorted,
            start,
            rows,
            uniform,
            radii,
        };
        let bounds = &self.unit_cells;
        let fill = |(u, unit): (usize, &mut blocks::Unit<T>)| {
            shared.fill(unit, bounds[u]..bounds[u + 1]);
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            self.units[..n_units]
                .par_iter_mut()
                .enumerate()
                .for_each(fill);
        }
        #[cfg(not(feature = "parallel"))]
        self.units[..n_units].iter_mut().enumerate().for_each(fill);

        // The rows were made in cell order; the list holds them in index order.
        let rows = rows.min(points.len());
        let order = &self.order;
        let units = &self.units[..n_units];
        out.offsets.clear();
        out.offsets.resize(rows + 1, 0);
        let counts = units.iter().flat_map(|u| u.counts.iter());
        for (&count, &i) in counts.zip(order) {
            if (i as usize) < rows {
                out.offsets[i as usize + 1] = count as usize;
            }
        }
        for i in 0..rows {
            out.offsets[i + 1] += out.offsets[i];
        }
        let total = out.offsets[rows];
        out.indices.clear();
        out.indices.reserve(total);
        let dest = SharedSlots(out.indices.as_mut_ptr());
        let offsets = &out.offsets;
        let unit_cells = &self.unit_cells;
        let copy = |(u, unit): (usize, &blocks::Unit<T>)| {
            let first = start[unit_cells[u]] as usize;
            let mut at = 0;
            for (&count, &i) in unit.counts.iter().zip(&order[first..]) {
                let count = count as usize;
                if count > 0 {
                    let row = &unit.indices[at..at + count];
                    debug_assert_eq!(offsets[i as usize] + count, offsets[i as usize + 1]);
                    // SAFETY: each particle's row goes to its own range offsets[i] ..
                    // offsets[i + 1] (a particle lies in one unit, and its count is the one the
                    // offsets were summed from), inside the `total` slots reserved above.
                    unsafe { dest.write(offsets[i as usize], row) };
                    at += count;
                }
            }
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            units.par_iter().enumerate().for_each(copy);
        }
        #[cfg(not(feature = "parallel"))]
        units.iter().enumerate().for_each(copy);
        // SAFETY: every slot 0 .. total was written above: the rows' ranges tile it.
        unsafe { out.indices.set_len(total) };
        debug_assert_eq!(
            units.iter().map(|u| u.counts.len()).sum::<usize>(),
            points.len()
        );
    }

    /// Cell sizes for a largest radius `r_max`.
    fn cell_sizes(&self, r_max: f64) -> [f64; D] {
        let mut c = [r_max / self.cells_per_radius as f64; D];
        c[D - 1] = r_max / self.last_axis_cells_per_radius as f64;
        c
    }

    /// Buckets the particles by cell; returns whether the dense index is used.
    fn bucket(&mut self, points: &[SVector<T, D>], grid: &Grid<D>) -> bool {
        let n = points.len();
        self.cell_of.clear();
        self.cell_of.extend(points.iter().map(|p| grid.key(p)));
        let dense = grid.indexes_densely(n);
        self.order.clear();
        self.order.resize(n, 0);
        if dense {
            // Counting sort: stable, so particles within a cell stay in index order.
            self.dense_start.clear();
            self.dense_start.resize(grid.total as usize + 1, 0);
            for &c in &self.cell_of {
                self.dense_start[c as usize + 1] += 1;
            }
            for c in 0..grid.total as usize {
                self.dense_start[c + 1] += self.dense_start[c];
            }
            self.cursor.clear();
            self.cursor.extend_from_slice(&self.dense_start);
            for (i, &c) in self.cell_of.iter().enumerate() {
                let slot = &mut self.cursor[c as usize];
                self.order[*slot as usize] = i as u32;
                *slot += 1;
            }
        } else {
            self.sparse.clear();
            self.sparse
                .extend(self.cell_of.iter().enumerate().map(|(i, &c)| (c, i as u32)));
            self.sparse.sort_unstable();
            self.sparse_ids.clear();
            self.sparse_start.clear();
            for (pos, &(c, i)) in self.sparse.iter().enumerate() {
                self.order[pos] = i;
                if self.sparse_ids.last() != Some(&c) {
                    self.sparse_ids.push(c);
                    self.sparse_start.push(pos as u32);
                }
            }
            self.sparse_start.push(n as u32);
        }
        self.sorted.clear();
        self.sorted
            .extend(self.order.iter().map(|&i| points[i as usize]));
        dense
    }
}

impl<T: Real, const D: usize> NeighborSearch<T, D> for CellList<T, D>
where
    Dim<D>: DimOps<D>,
{
    fn name(&self) -> &'static str {
        "cell-list"
    }

    fn find_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        self.find_rows_into(points, radius, mode, points.len(), out)
    }

    fn find_rows_into(
        &mut self,
        points: &[SVector<T, D>],
        radius: Radius<'_, T>,
        mode: SearchMode,
        rows: usize,
        out: &mut NeighborList,
    ) -> Result<(), NeighborError> {
        let r_max = validate(points, radius)?;
        let (lo, hi) = bounds(points);
        // Margins for the rounding of the predicate in T (a few ulps of r) and of the cell
        // arithmetic in f64, on exact copies of the coordinates.
        let rel = 64.0 * T::EPSILON.to_f64();
        // The block scan, for one query radius for all (`Predicate::query_radius`): a pair
        // within r_max lies within one cell on every axis when the cells are a margin wider
        // (the cell coordinates (x − lo) / side are computed to a few ulps of the coordinates).
        let block_radius = match (mode, radius) {
            (_, Radius::Uniform(r)) => Some((Some(r), &[][..])),
            (SearchMode::Symmetric, Radius::PerParticle(r)) => Some((None, r)),
            (SearchMode::Gather, Radius::PerParticle(_)) => None,
        };
        if let (true, Some((uniform, radii))) = (self.blocks, block_radius) {
            let extent = (0..D).fold(0.0_f64, |e, k| e.max(lo[k].abs()).max(hi[k].abs()));
            let side = r_max.to_f64() * (1.0 + rel) + 1e-12 * extent;
            let grid = Grid::from_bounds(lo, hi, [side; D])?;
            if grid.indexes_densely(points.len()) {
                let dense = self.bucket(points, &grid);
                debug_assert!(dense);
                self.block_scan(points, &grid, uniform, radii, rows, out);
                return Ok(());
            }
        }
        let grid = Grid::from_bounds(lo, hi, self.cell_sizes(r_max.to_f64()))?;
        let dense = self.bucket(points, &grid);
        // Pruning runs in f64 against cell boundaries up to the grid's far corner.
        let mut extent = 0.0_f64;
        for k in 0..D {
            extent = extent
                .max(grid.origin[k].abs())
                .max((grid.origin[k] + grid.dims[k] as f64 * grid.cell[k]).abs());
        }
        let abs = 1e-12 * extent;

        let pred = Predicate { radius, mode };
        // How a candidate j is accepted, decided once per build: against a fixed r_i² (gather,
        // or one radius for all), or against max(r_i, r_j)² with r_j read in cell order beside
        // the positions (the symmetric search with one radius per particle).
        let per_pair = match (mode, radius) {
            (SearchMode::Symmetric, Radius::PerParticle(r)) => {
                self.sorted_r.clear();
                self.sorted_r
                    .extend(self.order.iter().map(|&i| r[i as usize]));
                true
            }
            _ => false,
        };
        let order = &self.order;
        let sorted = &self.sorted;
        let sorted_r = &self.sorted_r;
        let (dense_start, sparse_ids, sparse_start) =
            (&self.dense_start, &self.sparse_ids, &self.sparse_start);
        self.builder.build(rows.min(points.len()), out, |i, row| {
            let xi = &points[i];
            let x: [f64; D] = core::array::from_fn(|k| xi[k].to_f64());
            let r = pred.query_radius(i, r_max).to_f64();
            let rp = r * (1.0 + rel) + abs;
            let r_i = radius.of(i);
            let mut scan = |lo: u64, hi: u64| {
                let (a, b) = if dense {
                    (dense_start[lo as usize], dense_start[hi as usize + 1])
                } else {
                    let a = sparse_ids.partition_point(|&c| c < lo);
                    let b = sparse_ids.partition_point(|&c| c <= hi);
                    (sparse_start[a], sparse_start[b])
                };
                let (a, b) = (a as usize, b as usize);
                // Branch-free compaction: write every candidate into spare capacity and advance
                // only past accepted ones (a data-dependent branch here mispredicts often).
                row.reserve(b - a);
                let base = row.len();
                let slots = &mut row.spare_capacity_mut()[..b - a];
                let mut m = 0;
                let candidates = order[a..b].iter().zip(&sorted[a..b]);
                // Both loops are `Predicate::accepts`: d² ≤ r², r = r_i or max(r_i, r_j).
                if per_pair {
                    for ((&j, xj), &r_j) in candidates.zip(&sorted_r[a..b]) {
                        slots[m].write(j);
                        let r = r_i.max(r_j);
                        m += ((j as usize != i) & (dist2(xi, xj) <= r * r)) as usize;
                    }
                } else {
                    let r2 = r_i * r_i;
                    for (&j, xj) in candidates {
                        slots[m].write(j);
                        m += ((j as usize != i) & (dist2(xi, xj) <= r2)) as usize;
                    }
                }
                debug_assert!(
                    (0..m).all(|k| {
                        // SAFETY: slots 0..m were written above.
                        let j = unsafe { slots[k].assume_init() } as usize;
                        pred.accepts(i, j, dist2(xi, &points[j]))
                    }),
                    "the scan accepts what the predicate accepts"
                );
                // SAFETY: the first `m` spare slots were initialised by `write` above, and
                // `m <= b - a <= capacity - base` by the `reserve`.
                unsafe { row.set_len(base + m) };
            };
            grid.rows(0, &x, rp * rp, 0, &mut scan);
        });
        Ok(())
    }
}
