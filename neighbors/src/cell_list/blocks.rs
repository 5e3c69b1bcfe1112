//! The cell list's block scan: cells of side at least the largest radius, and one candidate set
//! per cell shared by every particle in it.
//!
//! A particle's neighbours lie in its own cell or the 3^D − 1 around it when the cells are at
//! least as wide as every query radius. The block scan gathers those cells' particles once per
//! cell, sorts them by index once, and copies their coordinates beside them (one array per
//! axis); every particle of the cell then tests the whole set, in that order, so its row comes
//! out ascending without a sort of its own. Against the per-query scan it tests more
//! candidates (27 cells' worth in 3D against the sphere's ≈ 4.2 r³ of 27 r³) but does no work
//! per run of cells and no sort per row, and the tests are a straight loop over contiguous
//! arrays: eight (f64) or sixteen (f32) at a time by the AVX-512 build where the CPU has it
//! (`neighbors::simd::avx512_available`), bitwise the same decisions as the portable loop.
//!
//! It serves the searches whose query radius is the same for every particle (one radius, or
//! the symmetric search, which queries with the largest radius); gather rows with a radius per
//! particle keep the per-query scan, which prunes by each particle's own radius.

use super::Grid;
use crate::Real;
use nalgebra::SVector;

/// How a candidate `j` is accepted into the row of `i`: the shared predicate's two forms
/// (`crate::search::Predicate::accepts`), with the same arithmetic.
#[derive(Clone, Copy)]
pub(super) enum Accept<'a, T> {
    /// `d² ≤ r²`, one `r` for the row.
    Within(T),
    /// `d² ≤ max(r_i, r_j)²`, the candidates' radii in `Candidates::radii` order.
    Pairwise(T, &'a [T]),
}

/// One cell's candidates: indices ascending, coordinates axis by axis (`coords[k · stride + c]`),
/// each array padded to a multiple of `PAD` (index `u32::MAX`, coordinates NaN, which every
/// test rejects) so that the vector builds read whole registers only.
#[derive(Clone, Debug, Default)]
pub(super) struct Candidates<T> {
    ids: Vec<u32>,
    n: usize,
    stride: usize,
    coords: Vec<T>,
    radii: Vec<T>,
}

/// The padding of the candidate arrays: one register of sixteen f32 (two of eight f64).
const PAD: usize = 16;

/// The scratch and output of one work unit (a range of cells): the rows of its particles in
/// cell order, and each one's length.
#[derive(Clone, Debug, Default)]
pub(super) struct Unit<T> {
    cand: Candidates<T>,
    pub counts: Vec<u32>,
    pub indices: Vec<u32>,
}

/// What the scan of a unit reads, shared by all units.
pub(super) struct Shared<'a, T: Real, const D: usize> {
    pub grid: &'a Grid<D>,
    pub points: &'a [SVector<T, D>],
    pub order: &'a [u32],
    pub sorted: &'a [SVector<T, D>],
    pub start: &'a [u32],
    /// Rows are built for particles `0..rows` only.
    pub rows: usize,
    /// One radius for every row, or `None` for `max(r_i, r_j)` with these radii.
    pub uniform: Option<T>,
    pub radii: &'a [T],
}

impl<T: Real, const D: usize> Shared<'_, T, D> {
    /// Fills `unit` with the rows of the particles in cells `cells`.
    pub fn fill(&self, unit: &mut Unit<T>, cells: core::ops::Range<usize>) {
        unit.counts.clear();
        unit.indices.clear();
        for cell in cells {
            let (a, b) = (self.start[cell] as usize, self.start[cell + 1] as usize);
            if !self.order[a..b].iter().any(|&i| (i as usize) < self.rows) {
                unit.counts.extend(core::iter::repeat_n(0, b - a));
                continue;
            }
            self.gather(cell, &mut unit.cand);
            for p in a..b {
                let i = self.order[p];
                if i as usize >= self.rows {
                    unit.counts.push(0);
                    continue;
                }
                let accept = match self.uniform {
                    Some(r) => Accept::Within(r),
                    None => Accept::Pairwise(self.radii[i as usize], &unit.cand.radii),
                };
                let m = scan(&unit.cand, i, &self.sorted[p], accept, &mut unit.indices);
                unit.counts.push(m as u32);
            }
        }
    }

    /// The candidates of `cell`: the particles of the cells within one step on every axis,
    /// sorted by index, with their coordinates (and radii, for the pairwise test).
    fn gather(&self, cell: usize, cand: &mut Candidates<T>) {
        let g = self.grid;
        let key = cell as u64;
        let coord: [u64; D] = core::array::from_fn(|k| key / g.strides[k] % g.dims[k]);
        cand.ids.clear();
        // Runs along the last axis: the 3^(D−1) combinations of the other axes' steps.
        let last = D - 1;
        let lo_last = coord[last].saturating_sub(1);
        let hi_last = (coord[last] + 1).min(g.dims[last] - 1);
        'runs: for t in 0..3usize.pow(last as u32) {
            let mut base = 0u64;
            let mut digits = t;
            for k in (0..last).rev() {
                let c = coord[k] as i64 + (digits % 3) as i64 - 1;
                digits /= 3;
                if c < 0 || c as u64 >= g.dims[k] {
                    continue 'runs;
                }
                base += c as u64 * g.strides[k];
            }
            let a = self.start[(base + lo_last) as usize] as usize;
            let b = self.start[(base + hi_last) as usize + 1] as usize;
            cand.ids.extend_from_slice(&self.order[a..b]);
        }
        // Stable: it merges the cells' ascending runs (faster here than the unstable sort).
        cand.ids.sort();
        let n = cand.ids.len();
        let stride = n.div_ceil(PAD) * PAD;
        (cand.n, cand.stride) = (n, stride);
        cand.ids.resize(stride, u32::MAX);
        let ids = &cand.ids[..n];
        cand.coords.clear();
        for k in 0..D {
            cand.coords
                .extend(ids.iter().map(|&j| self.points[j as usize][k]));
            cand.coords.resize((k + 1) * stride, T::c(f64::NAN));
        }
        cand.radii.clear();
        if self.uniform.is_none() {
            cand.radii
                .extend(ids.iter().map(|&j| self.radii[j as usize]));
            cand.radii.resize(stride, T::c(f64::NAN));
        }
    }
}

/// Slack past a row's candidates that the vector builds may write into (whole-register stores
/// of packed indices, padding included).
const SLACK: usize = PAD;

/// Appends to `out` the candidates the row of `i` (at `xi`) accepts, in the candidates' order;
/// returns how many.
fn scan<T: Real, const D: usize>(
    cand: &Candidates<T>,
    i: u32,
    xi: &SVector<T, D>,
    accept: Accept<'_, T>,
    out: &mut Vec<u32>,
) -> usize {
    let n = cand.n;
    out.reserve(n + SLACK);
    let base = out.len();
    #[cfg(target_arch = "x86_64")]
    if let Some(m) = avx512::scan(
        cand,
        i,
        xi,
        accept,
        &mut out.spare_capacity_mut()[..n + SLACK],
    ) {
        debug_assert!({
            let mut portable = Vec::with_capacity(n + SLACK);
            let k = scan_portable(cand, i, xi, accept, &mut portable.spare_capacity_mut()[..n]);
            // SAFETY: `scan_portable` initialised the first k ≤ n slots.
            unsafe { portable.set_len(k) };
            // SAFETY: the vector build initialised the first m ≤ n slots past `base`.
            let got = unsafe { core::slice::from_raw_parts(out.as_ptr().add(base), m) };
            portable == got
        });
        // SAFETY: the first `m ≤ n` slots past `base` were written by the vector build, within
        // the capacity reserved above.
        unsafe { out.set_len(base + m) };
        return m;
    }
    let m = scan_portable(cand, i, xi, accept, &mut out.spare_capacity_mut()[..n]);
    // SAFETY: `scan_portable` initialised the first `m ≤ n` spare slots.
    unsafe { out.set_len(base + m) };
    m
}

/// The portable scan: every candidate written, the write position advanced past accepted ones
/// only (a branch on the test would mispredict often). `d²` is `crate::search::dist2`'s sum.
fn scan_portable<T: Real, const D: usize>(
    cand: &Candidates<T>,
    i: u32,
    xi: &SVector<T, D>,
    accept: Accept<'_, T>,
    slots: &mut [core::mem::MaybeUninit<u32>],
) -> usize {
    let (n, stride) = (cand.n, cand.stride);
    let d2 = |c: usize| {
        let mut s = T::zero();
        for k in 0..D {
            let d = cand.coords[k * stride + c] - xi[k];
            s += d * d;
        }
        s
    };
    let mut m = 0;
    match accept {
        Accept::Within(r) => {
            let r2 = r * r;
            for (c, &j) in cand.ids[..n].iter().enumerate() {
                slots[m].write(j);
                m += ((j != i) & (d2(c) <= r2)) as usize;
            }
        }
        Accept::Pairwise(r_i, r_j) => {
            for ((c, &j), &r_j) in cand.ids[..n].iter().enumerate().zip(r_j) {
                slots[m].write(j);
                let r = r_i.max(r_j);
                m += ((j != i) & (d2(c) <= r * r)) as usize;
            }
        }
    }
    m
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    //! The AVX-512 builds of the scan in 3D: the same IEEE operations per candidate as the
    //! portable loop (a difference per axis, products, then the sum in axis order: no fused
    //! multiply–add), eight f64 or sixteen f32 candidates per group over the padded arrays (the
    //! padding's NaN fails the ordered comparison), the accepted indices packed by a compress
    //! and stored whole into the slack past the row.

    use super::{Accept, Candidates, SLACK};
    use crate::Real;
    use crate::simd::{avx512_available, same, same_slice};
    use core::mem::MaybeUninit;
    use nalgebra::SVector;
    use std::arch::x86_64::*;

    /// The scan by the AVX-512 build for f64 or f32 in 3D on a CPU that has it (else `None`).
    /// `slots` holds the candidates' count plus `SLACK`.
    #[inline(always)]
    pub(super) fn scan<T: Real, const D: usize>(
        cand: &Candidates<T>,
        i: u32,
        xi: &SVector<T, D>,
        accept: Accept<'_, T>,
        slots: &mut [MaybeUninit<u32>],
    ) -> Option<usize> {
        if D != 3 || !avx512_available() {
            return None;
        }
        let stride = cand.stride;
        assert!(
            slots.len() >= cand.n + SLACK
                && stride.is_multiple_of(16)
                && cand.ids.len() == stride
                && cand.coords.len() == 3 * stride
        );
        let (r_i, r_j) = match accept {
            Accept::Within(r) => (r, None),
            Accept::Pairwise(r_i, r_j) => {
                assert_eq!(r_j.len(), stride);
                (r_i, Some(r_j))
            }
        };
        let out = slots.as_mut_ptr() as *mut u32;
        if let (Some(c), Some(x), Some(r)) = (
            same_slice::<T, f64>(&cand.coords),
            same_slice::<T, f64>(xi.as_slice()),
            same::<T, f64>(&r_i),
        ) {
            let x = [x[0], x[1], x[2]];
            // SAFETY: AVX-512 F and VL are present; the arrays hold `stride` (a multiple of 16)
            // entries per axis, the radii `stride`, and `out` n + SLACK slots (asserted above).
            return Some(unsafe {
                match r_j {
                    None => scan_f64::<false>(&cand.ids, c, x, i, *r, &[], out),
                    Some(rj) => {
                        let rj = same_slice::<T, f64>(rj).expect("the same scalar");
                        scan_f64::<true>(&cand.ids, c, x, i, *r, rj, out)
                    }
                }
            });
        }
        if let (Some(c), Some(x), Some(r)) = (
            same_slice::<T, f32>(&cand.coords),
            same_slice::<T, f32>(xi.as_slice()),
            same::<T, f32>(&r_i),
        ) {
            let x = [x[0], x[1], x[2]];
            // SAFETY: as above.
            return Some(unsafe {
                match r_j {
                    None => scan_f32::<false>(&cand.ids, c, x, i, *r, &[], out),
                    Some(rj) => {
                        let rj = same_slice::<T, f32>(rj).expect("the same scalar");
                        scan_f32::<true>(&cand.ids, c, x, i, *r, rj, out)
                    }
                }
            });
        }
        None
    }

    /// Eight candidates at a time; `PAIRWISE` reads the radii `rj`. Safety: AVX-512 F and VL
    /// present; `ids` a multiple of 16 long, `c` three times that, `rj` (when read) as long as
    /// `ids`, and `out` writable for the accepted count plus 8.
    #[target_feature(enable = "avx2,avx512f,avx512vl,popcnt")]
    unsafe fn scan_f64<const PAIRWISE: bool>(
        ids: &[u32],
        c: &[f64],
        xi: [f64; 3],
        i: u32,
        r_i: f64,
        rj: &[f64],
        out: *mut u32,
    ) -> usize {
        let stride = ids.len();
        let (px, py, pz) = (c.as_ptr(), c[stride..].as_ptr(), c[2 * stride..].as_ptr());
        let [x0, x1, x2] = xi.map(|v| _mm512_set1_pd(v));
        let me = _mm256_set1_epi32(i as i32);
        let ri = _mm512_set1_pd(r_i);
        let r2 = _mm512_mul_pd(ri, ri);
        let mut m = 0;
        for g in (0..stride).step_by(8) {
            // SAFETY: g + 8 ≤ stride: the loads stay inside the arrays; m counts accepted real
            // candidates among those seen, so the store ends within the accepted count plus 8.
            unsafe {
                let d0 = _mm512_sub_pd(_mm512_loadu_pd(px.add(g)), x0);
                let d1 = _mm512_sub_pd(_mm512_loadu_pd(py.add(g)), x1);
                let d2 = _mm512_sub_pd(_mm512_loadu_pd(pz.add(g)), x2);
                let s = _mm512_mul_pd(d0, d0);
                let s = _mm512_add_pd(s, _mm512_mul_pd(d1, d1));
                let s = _mm512_add_pd(s, _mm512_mul_pd(d2, d2));
                let reach2 = if PAIRWISE {
                    // vmaxpd returns its second operand on ties (the same value) and on NaN
                    // (the padding, rejected by the comparison either way).
                    let r = _mm512_max_pd(ri, _mm512_loadu_pd(rj.as_ptr().add(g)));
                    _mm512_mul_pd(r, r)
                } else {
                    r2
                };
                let idx = _mm256_loadu_si256(ids.as_ptr().add(g) as *const __m256i);
                let keep =
                    _mm512_cmp_pd_mask::<_CMP_LE_OQ>(s, reach2) & _mm256_cmpneq_epi32_mask(idx, me);
                let packed = _mm256_maskz_compress_epi32(keep, idx);
                _mm256_storeu_si256(out.add(m) as *mut __m256i, packed);
                m += keep.count_ones() as usize;
            }
        }
        m
    }

    /// Sixteen candidates at a time; as `scan_f64` otherwise (the store ends within the
    /// accepted count plus 16).
    #[target_feature(enable = "avx2,avx512f,avx512vl,popcnt")]
    unsafe fn scan_f32<const PAIRWISE: bool>(
        ids: &[u32],
        c: &[f32],
        xi: [f32; 3],
        i: u32,
        r_i: f32,
        rj: &[f32],
        out: *mut u32,
    ) -> usize {
        let stride = ids.len();
        let (px, py, pz) = (c.as_ptr(), c[stride..].as_ptr(), c[2 * stride..].as_ptr());
        let [x0, x1, x2] = xi.map(|v| _mm512_set1_ps(v));
        let me = _mm512_set1_epi32(i as i32);
        let ri = _mm512_set1_ps(r_i);
        let r2 = _mm512_mul_ps(ri, ri);
        let mut m = 0;
        for g in (0..stride).step_by(16) {
            // SAFETY: as in `scan_f64`, sixteen lanes.
            unsafe {
                let d0 = _mm512_sub_ps(_mm512_loadu_ps(px.add(g)), x0);
                let d1 = _mm512_sub_ps(_mm512_loadu_ps(py.add(g)), x1);
                let d2 = _mm512_sub_ps(_mm512_loadu_ps(pz.add(g)), x2);
                let s = _mm512_mul_ps(d0, d0);
                let s = _mm512_add_ps(s, _mm512_mul_ps(d1, d1));
                let s = _mm512_add_ps(s, _mm512_mul_ps(d2, d2));
                let reach2 = if PAIRWISE {
                    let r = _mm512_max_ps(ri, _mm512_loadu_ps(rj.as_ptr().add(g)));
                    _mm512_mul_ps(r, r)
                } else {
                    r2
                };
                let idx = _mm512_loadu_si512(ids.as_ptr().add(g) as *const __m512i);
                let keep =
                    _mm512_cmp_ps_mask::<_CMP_LE_OQ>(s, reach2) & _mm512_cmpneq_epi32_mask(idx, me);
                let packed = _mm512_maskz_compress_epi32(keep, idx);
                _mm512_storeu_si512(out.add(m) as *mut __m512i, packed);
                m += keep.count_ones() as usize;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Candidates at jittered lattice sites (many squared distances exactly at the radius) and
    /// a few at random, with radii 1 and 2 by turns; `n` not a multiple of the padding.
    fn candidates<T: Real>(n: usize) -> Candidates<T> {
        let mut s = 0x9E37_79B9_u64;
        let mut next = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (s >> 33) as f64 / (1u64 << 31) as f64
        };
        let ids: Vec<u32> = (0..n as u32).map(|c| 3 * c + 1).collect();
        let pos: Vec<[f64; 3]> = (0..n)
            .map(|c| {
                if c % 5 == 0 {
                    [next() * 6.0 - 3.0, next() * 6.0 - 3.0, next() * 6.0 - 3.0]
                } else {
                    [
                        (c % 5) as f64 - 2.0,
                        (c / 5 % 5) as f64 - 2.0,
                        (c / 25 % 3) as f64 - 1.0,
                    ]
                }
            })
            .collect();
        let stride = n.div_ceil(PAD) * PAD;
        let mut cand = Candidates {
            ids: ids.clone(),
            n,
            stride,
            coords: Vec::new(),
            radii: (0..n).map(|c| T::c([1.0, 2.0][c % 2])).collect(),
        };
        cand.ids.resize(stride, u32::MAX);
        for k in 0..3 {
            cand.coords.extend(pos.iter().map(|p| T::c(p[k])));
            cand.coords.resize((k + 1) * stride, T::c(f64::NAN));
        }
        cand.radii.resize(stride, T::c(f64::NAN));
        cand
    }

    fn agree<T: Real>() {
        for n in [0, 1, 7, 8, 9, 15, 16, 17, 100, 257] {
            let cand = candidates::<T>(n);
            for (i, xi) in [
                (1u32, [0.0, 0.0, 0.0]),
                (4, [0.5, -1.0, 0.25]),
                (7, [1.0, 1.0, 0.0]),
            ] {
                let xi = SVector::<T, 3>::from_fn(|k, _| T::c(xi[k]));
                for accept in [
                    Accept::Within(T::c(1.0)),
                    Accept::Within(T::c(2.0)),
                    Accept::Pairwise(T::c(1.0), &cand.radii),
                ] {
                    let mut fast = Vec::new();
                    let m = scan(&cand, i, &xi, accept, &mut fast);
                    let mut portable = Vec::with_capacity(n);
                    let k = scan_portable(&cand, i, &xi, accept, portable.spare_capacity_mut());
                    // SAFETY: the first k ≤ n slots were written.
                    unsafe { portable.set_len(k) };
                    assert_eq!(m, fast.len());
                    assert_eq!(fast, portable, "{} n = {n}, i = {i}", T::NAME);
                    assert!(!fast.contains(&i) && !fast.contains(&u32::MAX));
                }
            }
        }
    }

    /// The dispatching scan (the AVX-512 build where the CPU has it) accepts exactly what the
    /// portable loop accepts, ties at the radius, the self entry and the padding included.
    #[test]
    fn the_vector_scan_equals_the_portable_one() {
        #[cfg(target_arch = "x86_64")]
        if !crate::simd::avx512_available() {
            eprintln!("no AVX-512 F/VL (or PDSPH_NO_AVX512/PDSPH_NO_SIMD set): portable only");
        }
        agree::<f64>();
        agree::<f32>();
    }
}
