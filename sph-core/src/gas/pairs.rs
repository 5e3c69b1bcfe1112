//! The solver's pair list: a gather list, made symmetric by adding its transpose.
//!
//! With one smoothing length per particle, the per-particle equations need B ∈ N(A) whenever
//! B is within A's support *or* A within B's. The neighbour crate's symmetric mode queries
//! every particle with the largest radius of all, so one particle of large h (at the edge of
//! an expanding gas) makes every query scan a large ball; gathering each particle within its
//! own radius and adding the transposed pairs costs O(pairs) instead.

use neighbors::NeighborList;

/// Compressed rows (sorted ascending) of the first `rows` particles.
#[derive(Clone, Debug, Default)]
pub(crate) struct Pairs {
    offsets: Vec<usize>,
    indices: Vec<u32>,
    t_offsets: Vec<usize>,
    t_indices: Vec<u32>,
    /// Per evaluation: each row's entries within reach, in row order, at the start of the
    /// row's own slot of `indices`' layout (`reach_len` of them).
    reach: Vec<u32>,
    reach_len: Vec<u32>,
}

impl Pairs {
    /// Neighbours of particle `i`.
    #[inline(always)]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The entries of row `i` within reach at the last [`Pairs::compact`], in row order.
    #[inline(always)]
    pub fn within(&self, i: usize) -> &[u32] {
        let start = self.offsets[i];
        &self.reach[start..start + self.reach_len[i] as usize]
    }

    /// Each row's entries within reach, once per evaluation for every pair loop that follows:
    /// `keep(i, row, out)` writes row `i`'s kept entries, in order, to the front of `out` (as
    /// long as the row) and returns how many. Rows run in parallel over fixed halvings of the
    /// particle range, so the result does not depend on the threads.
    pub fn compact<F>(&mut self, keep: &F)
    where
        F: Fn(usize, &[u32], &mut [u32]) -> usize + Sync,
    {
        let rows = self.offsets.len().saturating_sub(1);
        self.reach.resize(self.indices.len(), 0);
        self.reach_len.resize(rows, 0);
        if rows == 0 {
            return;
        }
        split_rows(
            0..rows,
            &self.offsets,
            &self.indices,
            &mut self.reach,
            &mut self.reach_len,
            keep,
        );
    }

    /// Number of rows.
    #[cfg(test)]
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Total entries of the rows.
    pub fn total(&self) -> usize {
        self.indices.len()
    }

    /// The first `rows` rows of a list that is already symmetric.
    pub fn copy_rows(&mut self, list: &NeighborList, rows: usize) {
        // A new layout: the compacted rows of the old one mean nothing until `compact` runs.
        self.reach_len.clear();
        self.offsets.clear();
        self.offsets.extend_from_slice(&list.offsets()[..=rows]);
        self.indices.clear();
        self.indices
            .extend_from_slice(&list.indices()[..list.offsets()[rows]]);
    }

    /// The first `rows` rows of G ∪ Gᵀ for a gather list G (over `rows` or more particles).
    pub fn symmetrise(&mut self, g: &NeighborList, rows: usize) {
        self.reach_len.clear();
        // Transpose restricted to targets < rows; filled by ascending source, so sorted.
        self.t_offsets.clear();
        self.t_offsets.resize(rows + 1, 0);
        for &j in g.indices() {
            if (j as usize) < rows {
                self.t_offsets[j as usize + 1] += 1;
            }
        }
        for r in 0..rows {
            self.t_offsets[r + 1] += self.t_offsets[r];
        }
        self.t_indices.clear();
        self.t_indices.resize(self.t_offsets[rows], 0);
        {
            // Reuse `offsets` as the fill cursor.
            self.offsets.clear();
            self.offsets.extend_from_slice(&self.t_offsets[..rows]);
            for i in 0..g.len() {
                for &j in g.neighbors(i) {
                    let j = j as usize;
                    if j < rows {
                        self.t_indices[self.offsets[j]] = i as u32;
                        self.offsets[j] += 1;
                    }
                }
            }
        }
        self.offsets.clear();
        self.offsets.push(0);
        self.indices.clear();
        for r in 0..rows {
            let a = g.neighbors(r);
            let b = &self.t_indices[self.t_offsets[r]..self.t_offsets[r + 1]];
            let (mut i, mut k) = (0, 0);
            while i < a.len() || k < b.len() {
                let next = match (a.get(i), b.get(k)) {
                    (Some(&x), Some(&y)) if x == y => {
                        i += 1;
                        k += 1;
                        x
                    }
                    (Some(&x), Some(&y)) if x < y => {
                        i += 1;
                        x
                    }
                    (Some(_), Some(&y)) => {
                        k += 1;
                        y
                    }
                    (Some(&x), None) => {
                        i += 1;
                        x
                    }
                    (None, Some(&y)) => {
                        k += 1;
                        y
                    }
                    (None, None) => unreachable!(),
                };
                self.indices.push(next);
            }
            self.offsets.push(self.indices.len());
        }
    }
}

/// Rows at or below which [`split_rows`] stops halving.
const LEAF_ROWS: usize = 256;

/// `Pairs::compact` over `range`, whose rows' slots are `reach` (starting at the first row's
/// offset) and whose counts are `len`.
fn split_rows<F>(
    range: core::ops::Range<usize>,
    offsets: &[usize],
    indices: &[u32],
    reach: &mut [u32],
    len: &mut [u32],
    keep: &F,
) where
    F: Fn(usize, &[u32], &mut [u32]) -> usize + Sync,
{
    let base = offsets[range.start];
    if range.len() <= LEAF_ROWS {
        for (i, n) in range.zip(len.iter_mut()) {
            let (a, b) = (offsets[i], offsets[i + 1]);
            *n = keep(i, &indices[a..b], &mut reach[a - base..b - base]) as u32;
        }
        return;
    }
    let mid = range.start + range.len() / 2;
    let (reach_lo, reach_hi) = reach.split_at_mut(offsets[mid] - base);
    let (len_lo, len_hi) = len.split_at_mut(mid - range.start);
    rayon::join(
        || split_rows(range.start..mid, offsets, indices, reach_lo, len_lo, keep),
        || split_rows(mid..range.end, offsets, indices, reach_hi, len_hi, keep),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use neighbors::{BruteForce, NeighborSearch, Radius, SearchMode};

    #[test]
    fn symmetrised_gather_equals_the_symmetric_search() {
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let x: Vec<Vector2<f64>> = (0..300).map(|_| Vector2::new(rnd(), rnd())).collect();
        let r: Vec<f64> = (0..300).map(|_| 0.02 + 0.1 * rnd()).collect();
        let mut b = BruteForce::new();
        let sym = b
            .find(&x, Radius::PerParticle(&r), SearchMode::Symmetric)
            .unwrap();
        let gather = b
            .find(&x, Radius::PerParticle(&r), SearchMode::Gather)
            .unwrap();
        let mut p = Pairs::default();
        p.symmetrise(&gather, 300);
        for i in 0..300 {
            assert_eq!(p.neighbors(i), sym.neighbors(i), "row {i}");
        }
        // Only the first rows.
        p.symmetrise(&gather, 100);
        assert_eq!(p.rows(), 100);
        for i in 0..100 {
            assert_eq!(p.neighbors(i), sym.neighbors(i), "row {i}");
        }
    }

    /// `compact` keeps, row by row and in order, what the rule keeps, over more rows than one
    /// leaf of the halving (so the split slots are exercised), and a second pass overwrites
    /// the first.
    #[test]
    fn compacted_rows_are_the_kept_entries_in_order() {
        let n = 3 * LEAF_ROWS + 17;
        let x: Vec<Vector2<f64>> = (0..n)
            .map(|i| Vector2::new((i % 37) as f64, (i / 37) as f64))
            .collect();
        let list = BruteForce::new()
            .find(&x, Radius::Uniform(2.5), SearchMode::Gather)
            .unwrap();
        let mut p = Pairs::default();
        p.copy_rows(&list, n);
        for modulus in [2u32, 3] {
            let keep = |i: usize, row: &[u32], out: &mut [u32]| {
                let mut m = 0;
                for &j in row {
                    if (j + i as u32).is_multiple_of(modulus) {
                        out[m] = j;
                        m += 1;
                    }
                }
                m
            };
            p.compact(&keep);
            let mut kept = 0;
            for i in 0..n {
                let expected: Vec<u32> = p
                    .neighbors(i)
                    .iter()
                    .copied()
                    .filter(|&j| (j + i as u32).is_multiple_of(modulus))
                    .collect();
                assert_eq!(
                    p.within(i),
                    expected.as_slice(),
                    "row {i}, modulus {modulus}"
                );
                kept += expected.len();
            }
            assert!(kept > 0 && kept < p.total());
        }
    }
}
