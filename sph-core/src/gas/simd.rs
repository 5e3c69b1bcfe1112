//! The AVX2 builds of the pair loops for f64 in 3D with the cubic spline, selected at run time
//! (`neighbors::simd`; `PDSPH_NO_SIMD=1` selects the portable build).
//!
//! Both loops run over the entries of a row within reach (compacted once per evaluation by
//! `within_reach_avx2`), four of them at a time, one per lane: the neighbours' records gathered
//! and transposed into component registers, the kernel in four lanes, and each sum's four
//! parts (see `moment`) the lanes of one register. A last, short group's missing lanes, and the skipped lanes of the
//! viscosity's approach test (`!(v·x < 0)`, as the portable build's skip), are masked: the term
//! masked to +0 after the product and subtracted (x − (+0) = x for every x, −0 included), or,
//! for a sum the portable build adds to, its negation masked and subtracted, which is bitwise
//! x + t where it counts (up to the sign bit of a NaN t) and x where masked. Tests compare every
//! particle of both builds bit for bit (NaN as NaN).

use super::{Nb, Rate, RateContext, RateSums, within_reach};
use crate::CubicSpline;
use crate::kernel::avx2::{cubic_spline_dw_dr_over_r, cubic_spline_w_unit};
use nalgebra::{Matrix3, SMatrix, Vector3};
use neighbors::Real;
use neighbors::simd::avx2::transpose;
use neighbors::simd::{avx2_available, is_f64x3, same, same_slice};
use std::any::TypeId;
use std::arch::x86_64::*;

/// Whether the AVX2 builds serve this scalar, dimension and kernel.
#[inline(always)]
fn applies<T: Real, const D: usize, K: 'static>() -> bool {
    is_f64x3::<T, D>() && TypeId::of::<K>() == TypeId::of::<CubicSpline>() && avx2_available()
}

/// `moment` by the AVX2 build, when it applies (else `None`).
#[inline(always)]
pub(super) fn moment_f64x3<T: Real, const D: usize, K: 'static>(
    _kernel: &K,
    nb: &[Nb<T, D>],
    within: &[u32],
    a: usize,
) -> Option<SMatrix<T, D, D>> {
    if !applies::<T, D, K>() {
        return None;
    }
    let nb = same_slice::<_, Nb<f64, 3>>(nb)?;
    // SAFETY: AVX2 is present (`avx2_available` checked it at run time).
    let m = unsafe { moment_avx2(nb, within, a) };
    same::<Matrix3<f64>, SMatrix<T, D, D>>(&m).copied()
}

/// `within_reach` by the AVX2 build, when it applies (f64 in 3D, any kernel; else `None`).
#[inline(always)]
pub(super) fn within_reach_f64x3<T: Real, const D: usize, const VARH: bool>(
    nb: &[Nb<T, D>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> Option<usize> {
    if !(is_f64x3::<T, D>() && avx2_available()) {
        return None;
    }
    let nb = same_slice::<_, Nb<f64, 3>>(nb)?;
    // SAFETY: AVX2 is present (`avx2_available` checked it at run time).
    Some(unsafe { within_reach_avx2::<VARH>(nb, row, a, out) })
}

/// One scalar field of four neighbours as a register (lane k: entry k).
#[inline]
#[target_feature(enable = "avx2")]
fn gather(nb: &[Nb<f64, 3>], j: &[u32; 4], f: impl Fn(&Nb<f64, 3>) -> f64) -> __m256d {
    _mm256_setr_pd(
        f(&nb[j[0] as usize]),
        f(&nb[j[1] as usize]),
        f(&nb[j[2] as usize]),
        f(&nb[j[3] as usize]),
    )
}

/// The four lanes of `v`.
#[inline]
#[target_feature(enable = "avx2")]
fn lanes(v: __m256d) -> [f64; 4] {
    let mut out = [0.0; 4];
    // SAFETY: four f64 into a four-f64 array.
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
    out
}

/// ((l₀ + l₁) + l₂) + l₃ of a register's lanes (parts 0–3 of a sum; the AVX-512 builds' too).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn lane_sum(v: __m256d) -> f64 {
    let l = lanes(v);
    ((l[0] + l[1]) + l[2]) + l[3]
}

/// Group `g` of the entries within reach, as four neighbour indices (the missing ones of a
/// last, short group replaced by `a`) and the mask of the lanes that hold an entry.
#[inline]
#[target_feature(enable = "avx2")]
fn group(g: &[u32], a: usize) -> ([u32; 4], __m256d) {
    let j = std::array::from_fn(|k| g.get(k).copied().unwrap_or(a as u32));
    let lane = _mm256_setr_epi64x(0, 1, 2, 3);
    let valid = _mm256_cmpgt_epi64(_mm256_set1_epi64x(g.len() as i64), lane);
    (j, _mm256_castsi256_pd(valid))
}

/// The entries of A's row within reach (A's support, or with `VARH` the larger of both), in
/// row order, to the front of `out`: `within_reach` four entries at a time, the same test
/// lane by lane (`!(r² ≥ reach²)`, with reach² as f64::max gives it), the indices written
/// branch-free; returns how many.
#[target_feature(enable = "avx2")]
fn within_reach_avx2<const VARH: bool>(
    nb: &[Nb<f64, 3>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> usize {
    let na = &nb[a];
    let xa = [0, 1, 2].map(|i| _mm256_set1_pd(na.x[i]));
    let s2a = _mm256_set1_pd(na.s2);
    let within = &mut out[..row.len()];
    let mut m = 0;
    let grouped = row.len() / 4 * 4;
    for g in row[..grouped].chunks_exact(4) {
        let j: &[u32; 4] = g.try_into().expect("four entries");
        let [x0, x1, x2, s2b] = record4::<0>(nb, j);
        let xb = [x0, x1, x2];
        let d = [0, 1, 2].map(|i| _mm256_sub_pd(xa[i], xb[i]));
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
            _mm256_mul_pd(d[2], d[2]),
        );
        let reach2 = if !VARH {
            s2a
        } else if na.s2.is_nan() {
            s2b
        } else {
            _mm256_max_pd(s2b, s2a)
        };
        let bits = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NGE_UQ>(r2, reach2));
        // m ≤ the entries seen so far, so m + 3 < row.len() here.
        for (k, &jk) in j.iter().enumerate() {
            within[m] = jk;
            m += ((bits >> k) & 1) as usize;
        }
    }
    // The last, short group by the portable build (the same test, the same order).
    m += within_reach::<f64, 3, VARH>(nb, &row[grouped..], a, &mut within[m..]);
    debug_assert!({
        let mut portable = vec![0; row.len()];
        let k = within_reach::<f64, 3, VARH>(nb, row, a, &mut portable);
        portable[..k] == within[..m]
    });
    m
}

/// See `moment` (the portable build).
#[target_feature(enable = "avx2")]
fn moment_avx2(nb: &[Nb<f64, 3>], within: &[u32], a: usize) -> Matrix3<f64> {
    let na = &nb[a];
    let xa = [0, 1, 2].map(|i| _mm256_set1_pd(na.x[i]));
    let (s2a, inv_h) = (_mm256_set1_pd(na.s2), _mm256_set1_pd(na.inv_h));
    let one = _mm256_set1_pd(1.0);
    // Entry (i, k), i ≤ k, of the four parts in lane order (M is symmetric, see `moment_term`).
    let mut acc = [[_mm256_setzero_pd(); 3]; 3];
    for g in within.chunks(4) {
        let (j, valid) = group(g, a);
        let [x0, x1, x2, _] = record4::<0>(nb, &j);
        let xb = [x0, x1, x2];
        let d = [0, 1, 2].map(|i| _mm256_sub_pd(xa[i], xb[i]));
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
            _mm256_mul_pd(d[2], d[2]),
        );
        let inside = _mm256_and_pd(valid, _mm256_cmp_pd::<_CMP_NGE_UQ>(r2, s2a));
        let r = _mm256_sqrt_pd(r2);
        let w = cubic_spline_dw_dr_over_r(r, _mm256_div_pd(one, r), inv_h);
        let f = _mm256_mul_pd(w, gather(nb, &j, |b| b.vol));
        let y = [0, 1, 2].map(|i| _mm256_mul_pd(d[i], f));
        for i in 0..3 {
            for k in i..3 {
                let term = _mm256_and_pd(_mm256_mul_pd(y[i], d[k]), inside);
                acc[i][k] = _mm256_sub_pd(acc[i][k], term);
            }
        }
    }
    Matrix3::from_fn(|i, k| lane_sum(acc[i.min(k)][i.max(k)]))
}

impl<'a, T: Real, const D: usize, K: 'static> RateContext<'a, T, D, K> {
    /// This context as the f64, 3D, cubic-spline one it is, if it is (else `None`): the one
    /// cast the AVX2 and AVX-512 builds of the rates share.
    #[inline(always)]
    pub(super) fn as_f64x3(&self) -> Option<&RateContext<'a, f64, 3, CubicSpline>> {
        if !(is_f64x3::<T, D>() && TypeId::of::<K>() == TypeId::of::<CubicSpline>()) {
            return None;
        }
        // SAFETY: T is f64, D is 3 and K is CubicSpline (checked above), so the two types are
        // one and the same.
        Some(unsafe { &*(self as *const Self as *const RateContext<'a, f64, 3, CubicSpline>) })
    }
}

/// `RateContext::rates` by the AVX2 build, when it applies (else `None`).
#[inline(always)]
pub(super) fn rates_f64x3<
    T: Real,
    const D: usize,
    K: 'static,
    const CORR: bool,
    const VARH: bool,
    const VISC: bool,
    const VOL: bool,
>(
    ctx: &RateContext<'_, T, D, K>,
    within: &[u32],
    a: usize,
) -> Option<Rate<T, D>> {
    if !applies::<T, D, K>() {
        return None;
    }
    let ctx = ctx.as_f64x3()?;
    // SAFETY: AVX2 is present (`avx2_available` checked it at run time).
    let r = unsafe { rates_avx2::<CORR, VARH, VISC, VOL>(ctx, within, a) };
    same::<Rate<f64, 3>, Rate<T, D>>(&r).copied()
}

/// Scalars `OFF..OFF + 4` of four neighbours' records as registers: lane k of register i is
/// scalar OFF + i of entry k (`Nb` is repr(C), 16 f64: x, κ²h² | v, vol | m, rho, h, 1/h |
/// wpr, c, pr, padding).
#[inline]
#[target_feature(enable = "avx2")]
fn record4<const OFF: usize>(nb: &[Nb<f64, 3>], j: &[u32; 4]) -> [__m256d; 4] {
    const { assert!(OFF.is_multiple_of(4) && OFF + 4 <= 16) };
    const { assert!(size_of::<Nb<f64, 3>>() == 16 * size_of::<f64>()) };
    let c = j.map(|j| {
        let p = &nb[j as usize] as *const Nb<f64, 3> as *const f64;
        // SAFETY: the record is 16 contiguous f64 (repr(C), size checked above).
        unsafe { _mm256_loadu_pd(p.add(OFF)) }
    });
    transpose(c)
}

/// −x, exactly (the sign bit flipped).
#[inline]
#[target_feature(enable = "avx2")]
fn neg(x: __m256d) -> __m256d {
    _mm256_xor_pd(x, _mm256_set1_pd(-0.0))
}

/// `acc + t` in the lanes of `m`, `acc` unchanged elsewhere: acc − (−t masked to +0), which is
/// bitwise acc + t (IEEE subtraction adds the negation; a NaN t comes out with its sign bit
/// flipped, which no result depends on) and bitwise acc where masked.
#[inline]
#[target_feature(enable = "avx2")]
fn add_where(acc: __m256d, t: __m256d, m: __m256d) -> __m256d {
    _mm256_sub_pd(acc, _mm256_and_pd(neg(t), m))
}

/// `acc − t` in the lanes of `m`, `acc` unchanged elsewhere.
#[inline]
#[target_feature(enable = "avx2")]
fn sub_where(acc: __m256d, t: __m256d, m: __m256d) -> __m256d {
    _mm256_sub_pd(acc, _mm256_and_pd(t, m))
}

/// ((a₀ b₀ + a₁ b₁) + a₂ b₂) lane by lane (the portable `dot`).
#[inline]
#[target_feature(enable = "avx2")]
fn dot3(a: &[__m256d; 3], b: &[__m256d; 3]) -> __m256d {
    _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])),
        _mm256_mul_pd(a[2], b[2]),
    )
}

/// The entries (i, k) of the four neighbours' q = P M⁻¹ (column-major, nine f64 each).
#[inline]
#[target_feature(enable = "avx2")]
fn q4(q: &[Matrix3<f64>], j: &[u32; 4]) -> [[__m256d; 3]; 3] {
    let ptr = |j: u32| q[j as usize].as_ptr();
    // SAFETY: a Matrix3 is nine contiguous f64; the loads read 0..4 and 4..8.
    let lo = transpose(j.map(|j| unsafe { _mm256_loadu_pd(ptr(j)) }));
    let hi = transpose(j.map(|j| unsafe { _mm256_loadu_pd(ptr(j).add(4)) }));
    let q22 = _mm256_setr_pd(
        q[j[0] as usize][8],
        q[j[1] as usize][8],
        q[j[2] as usize][8],
        q[j[3] as usize][8],
    );
    // Storage index i + 3k: 0–3 in `lo`, 4–7 in `hi`, 8 alone.
    [
        [lo[0], lo[3], hi[2]],
        [lo[1], hi[0], hi[3]],
        [lo[2], hi[1], q22],
    ]
}

/// Prefetches into L1 the records (both cache lines) and q of the `n` entries of `within` from
/// `at` on, if there are any: the rate pass's loads are gathers from records spread through
/// memory, and a gas that has mixed numbers neighbours less contiguously than a lattice
/// (`examples/gas_order.rs`); the AVX builds ask for their records two groups of eight (AVX-512)
/// or four groups of four (AVX2) ahead. A hint only: the results do not change.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn prefetch_records(
    nb: &[Nb<f64, 3>],
    q: &[Matrix3<f64>],
    within: &[u32],
    at: usize,
    n: usize,
) {
    let Some(ahead) = within.get(at..) else {
        return;
    };
    for &j in ahead.iter().take(n) {
        let j = j as usize;
        if let (Some(r), Some(m)) = (nb.get(j), q.get(j)) {
            let r = (r as *const Nb<f64, 3>).cast::<i8>();
            let m = m.as_ptr().cast::<i8>();
            // A record is two aligned cache lines; q's nine f64 (72 bytes, 8-aligned) lie in
            // the lines of its first byte and of its byte 64. `wrapping_add`: the pointers are
            // never read through.
            _mm_prefetch::<_MM_HINT_T0>(r);
            _mm_prefetch::<_MM_HINT_T0>(r.wrapping_add(64));
            _mm_prefetch::<_MM_HINT_T0>(m);
            _mm_prefetch::<_MM_HINT_T0>(m.wrapping_add(64));
        }
    }
}

/// See `RateContext::rates` (the portable build), operation for operation.
#[target_feature(enable = "avx2")]
fn rates_avx2<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
    ctx: &RateContext<'_, f64, 3, CubicSpline>,
    within: &[u32],
    a: usize,
) -> Rate<f64, 3> {
    let nb = ctx.nb;
    let na = &nb[a];
    let c = _mm256_set1_pd;
    let zero = _mm256_setzero_pd();
    let (half, one) = (c(0.5), c(1.0));
    let xa = [0, 1, 2].map(|i| c(na.x[i]));
    let va = [0, 1, 2].map(|i| c(na.v[i]));
    let (s2a, inv_ha, ha, ca, rhoa) = (c(na.s2), c(na.inv_h), c(na.h), c(na.c), c(na.rho));
    let (neg_alpha, beta, eps2) = (c(-ctx.alpha), c(ctx.beta), c(ctx.eps2));
    let floored = ctx.floor > 0.0;
    // Parts 0–3 of each sum in lane order (part 0's kernel sum starts with A's own term).
    let mut ksum = _mm256_setr_pd(ctx.kernel_sum_init(a), 0.0, 0.0, 0.0);
    let mut g_mat = [[zero; 3]; 3];
    let mut drho = zero;
    let (mut s, mut fb, mut fv) = ([zero; 3], [zero; 3], [zero; 3]);
    let mut heat = zero;
    let mut mu_max = zero;
    for (gi, g) in within.chunks(4).enumerate() {
        prefetch_records(nb, ctx.q, within, (gi + 4) * 4, 4);
        let (j, valid) = group(g, a);
        let j = &j;
        let [x0, x1, x2, s2_b] = record4::<0>(nb, j);
        let d = [
            _mm256_sub_pd(xa[0], x0),
            _mm256_sub_pd(xa[1], x1),
            _mm256_sub_pd(xa[2], x2),
        ];
        let r2 = dot3(&d, &d);
        let [m_b, rho_b, h_b, inv_h_b] = record4::<8>(nb, j);
        // na.s2.max(b.s2): f64::max returns the other operand of a NaN.
        let reach2 = if !VARH {
            s2a
        } else if na.s2.is_nan() {
            s2_b
        } else {
            _mm256_max_pd(s2_b, s2a)
        };
        let inside = _mm256_and_pd(valid, _mm256_cmp_pd::<_CMP_NGE_UQ>(r2, reach2));
        let [v0, v1, v2, vol_b] = record4::<4>(nb, j);
        let [wpr_b, c_b, _, _] = record4::<12>(nb, j);
        let r = _mm256_sqrt_pd(r2);
        let inv_r = _mm256_div_pd(one, r);
        if floored {
            let w = cubic_spline_w_unit(_mm256_mul_pd(r, inv_ha));
            ksum = add_where(ksum, _mm256_mul_pd(m_b, w), inside);
        }
        let dwa = cubic_spline_dw_dr_over_r(r, inv_r, inv_ha);
        let ga = d.map(|d| _mm256_mul_pd(d, dwa));
        let gb = if VARH {
            let ndwb = neg(cubic_spline_dw_dr_over_r(r, inv_r, inv_h_b));
            d.map(|d| _mm256_mul_pd(d, ndwb))
        } else {
            ga.map(|g| neg(g))
        };
        let vab = [
            _mm256_sub_pd(va[0], v0),
            _mm256_sub_pd(va[1], v1),
            _mm256_sub_pd(va[2], v2),
        ];
        let wt = if VOL { vol_b } else { m_b };
        let w = ga.map(|g| _mm256_mul_pd(g, wt));
        if CORR {
            for i in 0..3 {
                for k in 0..3 {
                    g_mat[i][k] = add_where(g_mat[i][k], _mm256_mul_pd(vab[i], w[k]), inside);
                }
            }
            let q = q4(ctx.q, j);
            for i in 0..3 {
                fb[i] = add_where(fb[i], dot3(&q[i], &gb), inside);
            }
        } else {
            drho = add_where(drho, dot3(&vab, &w), inside);
            for i in 0..3 {
                fb[i] = add_where(fb[i], _mm256_mul_pd(gb[i], wpr_b), inside);
            }
        }
        for i in 0..3 {
            s[i] = add_where(s[i], w[i], inside);
        }
        if VISC {
            let vx = dot3(&vab, &d);
            let approach = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_LT_OQ>(vx, zero));
            if _mm256_movemask_pd(approach) != 0 {
                let hbar = _mm256_mul_pd(half, _mm256_add_pd(ha, h_b));
                let mu = _mm256_div_pd(
                    _mm256_mul_pd(hbar, vx),
                    _mm256_add_pd(r2, _mm256_mul_pd(_mm256_mul_pd(eps2, hbar), hbar)),
                );
                let cbar = _mm256_mul_pd(half, _mm256_add_pd(ca, c_b));
                let rhobar = _mm256_mul_pd(half, _mm256_add_pd(rhoa, rho_b));
                let pi = _mm256_div_pd(
                    _mm256_add_pd(
                        _mm256_mul_pd(_mm256_mul_pd(neg_alpha, cbar), mu),
                        _mm256_mul_pd(_mm256_mul_pd(beta, mu), mu),
                    ),
                    rhobar,
                );
                let gbar = [0, 1, 2].map(|i| _mm256_mul_pd(_mm256_sub_pd(ga[i], gb[i]), half));
                let m_pi = _mm256_mul_pd(m_b, pi);
                for i in 0..3 {
                    fv[i] = sub_where(fv[i], _mm256_mul_pd(gbar[i], m_pi), approach);
                }
                let h_m_pi = _mm256_mul_pd(_mm256_mul_pd(half, m_b), pi);
                heat = add_where(heat, _mm256_mul_pd(h_m_pi, dot3(&vab, &gbar)), approach);
                // max(μ_max, −μ) where approaching: a NaN candidate leaves μ_max (as
                // f64::max), a masked one is +0 ≤ μ_max.
                mu_max = _mm256_max_pd(_mm256_and_pd(neg(mu), approach), mu_max);
            }
        }
    }
    let mu = lanes(mu_max).into_iter().fold(0.0, f64::max);
    let v3 = |v: &[__m256d; 3]| Vector3::from_fn(|i, _| lane_sum(v[i]));
    let sums = RateSums {
        kernel_sum: lane_sum(ksum),
        g_mat: Matrix3::from_fn(|i, k| lane_sum(g_mat[i][k])),
        drho: lane_sum(drho),
        s: v3(&s),
        fb: v3(&fb),
        fv: v3(&fv),
        heat: lane_sum(heat),
    };
    ctx.finish::<CORR, VOL>(a, sums, mu)
}

#[cfg(test)]
mod tests {
    use super::super::{Boundary, GasConfig, GasParticles, GasSolver, moment, within_reach};
    use super::super::{Rate, RateContext, simd512};
    use super::*;
    use crate::IdealGas;
    use nalgebra::Vector3;
    use neighbors::lattice;

    /// A deterministic value in [−1, 1) from a counter (SplitMix64).
    fn noise(i: u64) -> f64 {
        let mut z = i.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64 * 2.0 - 1.0
    }

    /// A 3D gas block, 8³ particles displaced by up to 0.3 Δ with rough velocities, densities
    /// and energies (so that smoothing lengths, pressures and the skip tests vary): free on
    /// every side (surface particles with short rows), or periodic in x (ghost entries).
    fn gas(periodic: bool) -> GasSolver<f64, 3, CubicSpline, IdealGas<f64>> {
        let dx = 0.1;
        let x = lattice::cell_centred::<f64, 3>([8, 8, 8], dx, [0.0; 3]);
        let x: Vec<_> = (0..x.len())
            .map(|i| x[i] + Vector3::from_fn(|k, _| 0.3 * dx * noise((3 * i + k) as u64)))
            .collect();
        let mut g = GasParticles::uniform(x, dx, 1.0, 2.5, 1.3);
        for i in 0..g.len() {
            g.v[i] = Vector3::from_fn(|k, _| 0.5 * noise(1000 + (3 * i + k) as u64));
            g.rho[i] *= 1.0 + 0.2 * noise(5000 + i as u64);
            g.e[i] *= 1.0 + 0.2 * noise(7000 + i as u64);
        }
        let mut cfg = GasConfig::default();
        if periodic {
            cfg.boundaries = vec![Boundary::Periodic {
                lo: -0.05,
                hi: 0.75,
            }];
        }
        GasSolver::new(CubicSpline, IdealGas::new(1.4).unwrap(), g, cfg).unwrap()
    }

    /// Whether the AVX-512 builds are compared too (said once per test where they are not).
    fn avx512() -> bool {
        let on = neighbors::simd::avx512_available();
        if !on {
            eprintln!(
                "no AVX-512 on this machine (or PDSPH_NO_AVX512=1 or PDSPH_NO_SIMD=1): the \
                 AVX-512 builds not compared"
            );
        }
        on
    }

    /// M of every particle from the three builds (portable, AVX2, AVX-512 where present), bit
    /// for bit, free and periodic.
    #[test]
    fn the_avx2_moment_equals_the_portable_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        let avx512 = avx512();
        for periodic in [false, true] {
            let s = gas(periodic);
            let (mut skipped, mut entries) = (0, 0);
            for a in 0..s.state.len() {
                // The solver's lists: the gas's smoothing lengths vary, so within the larger
                // of both supports, and some entries outside A's own.
                let within = s.pairs.within(a);
                let portable = moment(&CubicSpline, &s.nb, within, a);
                // SAFETY: AVX2 is present (checked above).
                let fast = unsafe { moment_avx2(&s.nb, within, a) };
                let bits = |m: &Matrix3<f64>| m.map(f64::to_bits);
                assert_eq!(
                    bits(&portable),
                    bits(&fast),
                    "particle {a}, periodic {periodic}"
                );
                if avx512 {
                    // SAFETY: AVX-512 F and VL are present (`avx512_available`).
                    let wide = unsafe { simd512::moment_avx512(&s.nb, within, a) };
                    assert_eq!(bits(&portable), bits(&wide), "AVX-512: particle {a}");
                }
                skipped += within
                    .iter()
                    .filter(|&&j| (s.nb[a].x - s.nb[j as usize].x).norm_squared() >= s.nb[a].s2)
                    .count();
                entries += within.len();
            }
            // Both sides of the support test were compared.
            assert!(skipped > 0 && skipped < entries, "{skipped} of {entries}");
        }
    }

    /// The entries within reach from the three builds (AVX-512 where present), for both reach rules, free and periodic: the
    /// same entries in the same order, and both sides of the test met.
    #[test]
    fn the_avx2_compaction_equals_the_portable_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        fn compare<const VARH: bool>(
            s: &GasSolver<f64, 3, CubicSpline, IdealGas<f64>>,
            avx512: bool,
        ) {
            let (mut kept, mut total) = (0, 0);
            for a in 0..s.state.len() {
                let row = s.pairs.neighbors(a);
                let (mut p, mut f) = (vec![0; row.len()], vec![0; row.len()]);
                let m = within_reach::<f64, 3, VARH>(&s.nb, row, a, &mut p);
                // SAFETY: AVX2 is present (checked by the caller).
                let k = unsafe { within_reach_avx2::<VARH>(&s.nb, row, a, &mut f) };
                assert_eq!(p[..m], f[..k], "particle {a}, varying h {VARH}");
                if avx512 {
                    let mut w = vec![0; row.len()];
                    // SAFETY: AVX-512 F and VL are present (checked by the caller).
                    let k = unsafe { simd512::within_reach_avx512::<VARH>(&s.nb, row, a, &mut w) };
                    assert_eq!(p[..m], w[..k], "AVX-512: particle {a}, varying h {VARH}");
                }
                kept += m;
                total += row.len();
            }
            assert!(kept > 0 && kept < total, "{kept} of {total}");
        }
        let avx512 = avx512();
        for periodic in [false, true] {
            let s = gas(periodic);
            compare::<false>(&s, avx512);
            compare::<true>(&s, avx512);
        }
    }

    /// Every particle's rates from the three builds (AVX-512 where present), bit for bit, for every combination of the
    /// pass's switches (corrected gradients, varying smoothing lengths, viscosity, volume
    /// form) with the density floor on and off, free and periodic (ghost entries).
    #[test]
    fn the_avx2_rates_equal_the_portable_ones() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        fn compare<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
            ctx: &RateContext<'_, f64, 3, CubicSpline>,
            rows: &super::super::pairs::Pairs,
            n: usize,
            avx512: bool,
        ) -> usize {
            let bits = |r: &Rate<f64, 3>| {
                [
                    r.drho,
                    r.acc[0],
                    r.acc[1],
                    r.acc[2],
                    r.de,
                    r.rho_floor,
                    r.mu,
                ]
                .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
            };
            let mut viscous = 0;
            let mut out = Vec::new();
            for a in 0..n {
                let row = rows.neighbors(a);
                out.resize(row.len(), 0);
                let m = within_reach::<f64, 3, VARH>(ctx.nb, row, a, &mut out);
                let within = &out[..m];
                let portable = ctx.rates::<CORR, VARH, VISC, VOL>(within, a);
                // SAFETY: AVX2 is present (checked by the caller).
                let fast = unsafe { rates_avx2::<CORR, VARH, VISC, VOL>(ctx, within, a) };
                assert_eq!(
                    bits(&portable),
                    bits(&fast),
                    "particle {a}, corrected {CORR}, varying h {VARH}, viscosity {VISC}, \
                     volume form {VOL}, floor {}",
                    ctx.floor
                );
                if avx512 {
                    // SAFETY: AVX-512 F and VL are present (checked by the caller).
                    let wide =
                        unsafe { simd512::rates_avx512::<CORR, VARH, VISC, VOL>(ctx, within, a) };
                    assert_eq!(
                        bits(&portable),
                        bits(&wide),
                        "AVX-512: particle {a}, corrected {CORR}, varying h {VARH}, \
                         viscosity {VISC}, volume form {VOL}, floor {}",
                        ctx.floor
                    );
                }
                let na = &ctx.nb[a];
                viscous += within
                    .iter()
                    .filter(|&&j| {
                        let b = &ctx.nb[j as usize];
                        (na.v - b.v).dot(&(na.x - b.x)) < 0.0
                    })
                    .count();
            }
            viscous
        }
        let avx512 = avx512();
        for periodic in [false, true] {
            let s = gas(periodic);
            let n = s.state.len();
            assert!(
                s.state.h.iter().any(|&h| h != s.state.h[0]),
                "h should vary"
            );
            for floor in [0.0, 0.5] {
                let ctx = RateContext {
                    kernel: &CubicSpline,
                    nb: &s.nb,
                    q: &s.q,
                    m_inv: &s.m_inv,
                    alpha: 1.0,
                    beta: 2.0,
                    eps2: 0.01,
                    floor,
                };
                macro_rules! all {
                    ($($c:literal $h:literal $v:literal $w:literal),*) => {
                        $(
                            let viscous = compare::<$c, $h, $v, $w>(&ctx, &s.pairs, n, avx512);
                            // Both sides of the viscosity's skip were compared.
                            let all = s.pairs.total();
                            assert!(viscous > all / 4 && viscous < all * 3 / 4, "{viscous}");
                        )*
                    };
                }
                all!(
                    true true true true, true true true false, true true false true,
                    true true false false, true false true true, true false true false,
                    true false false true, true false false false, false true true true,
                    false true true false, false true false true, false true false false,
                    false false true true, false false true false, false false false true,
                    false false false false
                );
            }
        }
    }
}
