//! The compressed neighbour list every search returns.

/// Neighbours of every particle in compressed-row form: the neighbours of particle `i` are
/// `indices[offsets[i]..offsets[i + 1]]`, sorted ascending, never containing `i` itself.
///
/// The order is the same whichever search built the list, so a solver's floating-point sums do
/// not change when the search method does.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighborList {
    pub(crate) offsets: Vec<usize>,
    pub(crate) indices: Vec<u32>,
}

impl NeighborList {
    /// An empty list for zero particles (a placeholder to rebuild into).
    pub fn new() -> Self {
        Self {
            offsets: vec![0],
            indices: Vec::new(),
        }
    }

    /// Builds a list from per-particle neighbour vectors (sorted and deduplicated here).
    ///
    /// Meant for tests and for callers that assemble lists themselves; searches build lists
    /// directly. Self-references are removed.
    pub fn from_nested(nested: &[Vec<u32>]) -> Self {
        let mut offsets = Vec::with_capacity(nested.len() + 1);
        let mut indices = Vec::new();
        offsets.push(0);
        for (i, row) in nested.iter().enumerate() {
            let start = indices.len();
            indices.extend(row.iter().copied().filter(|&j| j as usize != i));
            indices[start..].sort_unstable();
            let mut w = start;
            for r in start..indices.len() {
                if w == start || indices[r] != indices[w - 1] {
                    indices[w] = indices[r];
                    w += 1;
                }
            }
            indices.truncate(w);
            offsets.push(indices.len());
        }
        Self { offsets, indices }
    }

    /// Number of particles the list covers.
    #[inline]
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True when the list covers no particle.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of particle `i`, ascending.
    #[inline]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Number of neighbours of particle `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        self.offsets[i + 1] - self.offsets[i]
    }

    /// Row offsets (length `len() + 1`).
    #[inline]
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// All neighbour indices, row after row.
    #[inline]
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Total number of (directed) pairs.
    #[inline]
    pub fn total_pairs(&self) -> usize {
        self.indices.len()
    }

    /// Iterator over `(i, neighbours of i)`.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (usize, &[u32])> + '_ {
        (0..self.len()).map(move |i| (i, self.neighbors(i)))
    }

    /// True when `j ∈ N(i)` ⇔ `i ∈ N(j)` for all pairs.
    pub fn is_symmetric(&self) -> bool {
        self.iter().all(|(i, row)| {
            row.iter().all(|&j| {
                self.neighbors(j as usize)
                    .binary_search(&(i as u32))
                    .is_ok()
            })
        })
    }

    /// Keeps the rows of the first `rows` particles only (their rows may still name particles
    /// beyond: e.g. mirror images that take part in bonds but have no bonds of their own).
    pub fn truncate_rows(&mut self, rows: usize) {
        if rows < self.len() {
            let end = self.offsets[rows];
            self.offsets.truncate(rows + 1);
            self.indices.truncate(end);
        }
    }

    /// Heap memory held by the list, in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.offsets.capacity() * core::mem::size_of::<usize>()
            + self.indices.capacity() * core::mem::size_of::<u32>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_nested_sorts_dedups_and_drops_self() {
        let l = NeighborList::from_nested(&[vec![2, 1, 1, 0], vec![], vec![0, 2]]);
        assert_eq!(l.len(), 3);
        assert_eq!(l.neighbors(0), &[1, 2]);
        assert!(l.neighbors(1).is_empty());
        assert_eq!(l.neighbors(2), &[0]);
        assert_eq!(l.total_pairs(), 3);
        // 0 lists 1 but 1 does not list 0.
        assert!(!l.is_symmetric());
        let mut sym = NeighborList::from_nested(&[vec![1, 2], vec![0], vec![0]]);
        assert!(sym.is_symmetric());
        sym.truncate_rows(1);
        assert_eq!(sym.len(), 1);
        assert_eq!(sym.neighbors(0), &[1, 2]);
    }
}
