//! The AVX-512 builds of the pair loops for f64 in 3D with the cubic spline, selected at run
//! time before the AVX2 ones (`neighbors::simd::avx512_available`; `PDSPH_NO_AVX512=1` falls
//! back to AVX2, `PDSPH_NO_SIMD=1` to the portable build).
//!
//! Eight entries within reach at a time, one per lane: the same operations as the AVX2 builds
//! (`super::simd`) in registers twice as wide, so half the instructions per entry. The sums keep
//! the portable build's four parts by position (entry c into part c mod 4, see `moment`): a
//! group's lanes 0–3 are entries c … c + 3 and lanes 4–7 entries c + 4 … c + 7, so each sum's
//! four-lane accumulator takes the low half of the group's terms and then the high half, in
//! entry order, and the three builds stay bitwise equal (tests below). Skipped lanes (outside
//! the support, a short last group, the viscosity's approach test) are kept out by the masked
//! add or subtract of AVX-512 VL, which leaves the accumulator's lane as it was — as the AVX2
//! build's subtraction of a term masked to +0 does.

use super::simd::{lane_sum, prefetch_records};
use super::{Nb, Rate, RateContext, RateSums, within_reach};
use crate::CubicSpline;
use crate::kernel::avx512::{cubic_spline_dw_dr_over_r, cubic_spline_w_unit};
use nalgebra::{Matrix3, SMatrix, Vector3};
use neighbors::Real;
use neighbors::simd::{avx512_available, is_f64x3, same, same_slice};
use std::any::TypeId;
use std::arch::x86_64::*;

/// Whether the AVX-512 builds serve this scalar, dimension and kernel.
#[inline(always)]
fn applies<T: Real, const D: usize, K: 'static>() -> bool {
    is_f64x3::<T, D>() && TypeId::of::<K>() == TypeId::of::<CubicSpline>() && avx512_available()
}

/// `moment` by the AVX-512 build, when it applies (else `None`).
#[inline(always)]
pub(super) fn moment_f64x3<T: Real, const D: usize, K: 'static>(
    nb: &[Nb<T, D>],
    within: &[u32],
    a: usize,
) -> Option<SMatrix<T, D, D>> {
    if !applies::<T, D, K>() {
        return None;
    }
    let nb = same_slice::<_, Nb<f64, 3>>(nb)?;
    // SAFETY: AVX-512 F and VL are present (`avx512_available` checked them at run time).
    let m = unsafe { moment_avx512(nb, within, a) };
    same::<Matrix3<f64>, SMatrix<T, D, D>>(&m).copied()
}

/// `within_reach` by the AVX-512 build, when it applies (f64 in 3D, any kernel; else `None`).
#[inline(always)]
pub(super) fn within_reach_f64x3<T: Real, const D: usize, const VARH: bool>(
    nb: &[Nb<T, D>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> Option<usize> {
    if !(is_f64x3::<T, D>() && avx512_available()) {
        return None;
    }
    let nb = same_slice::<_, Nb<f64, 3>>(nb)?;
    // SAFETY: AVX-512 F and VL are present (`avx512_available` checked them at run time).
    Some(unsafe { within_reach_avx512::<VARH>(nb, row, a, out) })
}

/// `RateContext::rates` by the AVX-512 build, when it applies (else `None`).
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
    // SAFETY: AVX-512 F and VL are present (`avx512_available` checked them at run time).
    let r = unsafe { rates_avx512::<CORR, VARH, VISC, VOL>(ctx, within, a) };
    same::<Rate<f64, 3>, Rate<T, D>>(&r).copied()
}

/// Group `g` (at most eight entries) as eight neighbour indices (the missing ones of a last,
/// short group replaced by `a`) and the mask of the lanes that hold an entry.
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn group(g: &[u32], a: usize) -> ([u32; 8], __mmask8) {
    debug_assert!(g.len() <= 8);
    let j = std::array::from_fn(|k| g.get(k).copied().unwrap_or(a as u32));
    (j, ((1u32 << g.len()) - 1) as __mmask8)
}

/// Lane k of register i is scalar i of the four at `p[k]` (eight rows of four into four
/// component registers).
///
/// # Safety
/// Each `p[k]` points to four readable f64.
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
unsafe fn transpose8(p: [*const f64; 8]) -> [__m512d; 4] {
    // z[i] = (row i | row i + 4).
    let z: [__m512d; 4] = std::array::from_fn(|i| {
        // SAFETY: the caller's promise.
        let (lo, hi) = unsafe { (_mm256_loadu_pd(p[i]), _mm256_loadu_pd(p[i + 4])) };
        _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo), hi)
    });
    // In each 128-bit block: (scalar 0 or 2 of rows 0 and 1), (… of rows 2 and 3), and the
    // same with scalars 1 and 3; lanes 4–7 hold rows 4–7 the same way.
    let even01 = _mm512_unpacklo_pd(z[0], z[1]);
    let odd01 = _mm512_unpackhi_pd(z[0], z[1]);
    let even23 = _mm512_unpacklo_pd(z[2], z[3]);
    let odd23 = _mm512_unpackhi_pd(z[2], z[3]);
    // Scalar 0 (or 1): blocks 0 and 2 of both; scalar 2 (or 3): blocks 1 and 3.
    let first = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
    let second = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    [
        _mm512_permutex2var_pd(even01, first, even23),
        _mm512_permutex2var_pd(odd01, first, odd23),
        _mm512_permutex2var_pd(even01, second, even23),
        _mm512_permutex2var_pd(odd01, second, odd23),
    ]
}

/// Scalars `OFF..OFF + 4` of eight neighbours' records as registers (see `simd::record4`).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn record8<const OFF: usize>(nb: &[Nb<f64, 3>], j: &[u32; 8]) -> [__m512d; 4] {
    const { assert!(OFF.is_multiple_of(4) && OFF + 4 <= 16) };
    const { assert!(size_of::<Nb<f64, 3>>() == 16 * size_of::<f64>()) };
    let p = j.map(|j| {
        let r = &nb[j as usize] as *const Nb<f64, 3> as *const f64;
        // SAFETY: the record is 16 contiguous f64 (repr(C), size checked above).
        unsafe { r.add(OFF) }
    });
    // SAFETY: each pointer is four f64 of a record (OFF + 4 ≤ 16).
    unsafe { transpose8(p) }
}

/// One scalar field of eight neighbours as a register (lane k: entry k).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn gather(nb: &[Nb<f64, 3>], j: &[u32; 8], f: impl Fn(&Nb<f64, 3>) -> f64) -> __m512d {
    let v = j.map(|j| f(&nb[j as usize]));
    // SAFETY: eight f64.
    unsafe { _mm512_loadu_pd(v.as_ptr()) }
}

/// The entries (i, k) of the eight neighbours' q = P M⁻¹ (column-major, nine f64 each). A
/// macro, not a function: the compiler did not inline the function (7 % of the step in a call
/// returning nine registers through memory).
macro_rules! q8 {
    ($q:expr, $j:expr) => {{
        let (q, j): (&[Matrix3<f64>], &[u32; 8]) = ($q, $j);
        let ptr = |j: u32| q[j as usize].as_ptr();
        // SAFETY: a Matrix3 is nine contiguous f64; the loads read 0..4 and 4..8.
        let lo = unsafe { transpose8(j.map(ptr)) };
        let hi = unsafe { transpose8(j.map(|j| ptr(j).add(4))) };
        let q22 = j.map(|j| q[j as usize][8]);
        // SAFETY: eight f64.
        let q22 = unsafe { _mm512_loadu_pd(q22.as_ptr()) };
        // Storage index i + 3k: 0–3 in `lo`, 4–7 in `hi`, 8 alone.
        [
            [lo[0], lo[3], hi[2]],
            [lo[1], hi[0], hi[3]],
            [lo[2], hi[1], q22],
        ]
    }};
}

/// `acc + t` of entries c … c + 3 (lanes 0–3 of `t`) and then of c + 4 … c + 7 (lanes 4–7),
/// each where `m` has its bit: two four-lane sums in entry order (see the module's docs).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn add_where(acc: __m256d, t: __m512d, m: __mmask8) -> __m256d {
    let acc = _mm256_mask_add_pd(acc, m & 0xF, acc, _mm512_castpd512_pd256(t));
    _mm256_mask_add_pd(acc, m >> 4, acc, _mm512_extractf64x4_pd::<1>(t))
}

/// `acc − t`, as [`add_where`].
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn sub_where(acc: __m256d, t: __m512d, m: __mmask8) -> __m256d {
    let acc = _mm256_mask_sub_pd(acc, m & 0xF, acc, _mm512_castpd512_pd256(t));
    _mm256_mask_sub_pd(acc, m >> 4, acc, _mm512_extractf64x4_pd::<1>(t))
}

/// −x, exactly (the sign bit flipped).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn neg(x: __m512d) -> __m512d {
    _mm512_castsi512_pd(_mm512_xor_si512(
        _mm512_castpd_si512(x),
        _mm512_set1_epi64(i64::MIN),
    ))
}

/// ((a₀ b₀ + a₁ b₁) + a₂ b₂) lane by lane (the portable `dot`).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn dot3(a: &[__m512d; 3], b: &[__m512d; 3]) -> __m512d {
    _mm512_add_pd(
        _mm512_add_pd(_mm512_mul_pd(a[0], b[0]), _mm512_mul_pd(a[1], b[1])),
        _mm512_mul_pd(a[2], b[2]),
    )
}

/// x_A − x_B of eight neighbours and its squared norm.
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn separation(xa: &[__m512d; 3], xb: [__m512d; 3]) -> ([__m512d; 3], __m512d) {
    let d = [0, 1, 2].map(|i| _mm512_sub_pd(xa[i], xb[i]));
    let r2 = dot3(&d, &d);
    (d, r2)
}

/// A's reach² against eight neighbours' κ²h²: A's own, or the larger of both (`VARH`, with
/// f64::max's rule for a NaN, as `Nb::reach2`).
#[inline]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn reach2<const VARH: bool>(s2a: f64, s2b: __m512d) -> __m512d {
    if !VARH {
        _mm512_set1_pd(s2a)
    } else if s2a.is_nan() {
        s2b
    } else {
        // vmaxpd returns its second operand when either is NaN: A's, as f64::max does.
        _mm512_max_pd(s2b, _mm512_set1_pd(s2a))
    }
}

/// See `within_reach` (the portable build): eight entries at a time, the kept indices packed
/// by a compress and stored whole (the slots past the kept ones are overwritten later or lie
/// beyond the returned count).
#[target_feature(enable = "avx2,avx512f,avx512vl")]
pub(super) fn within_reach_avx512<const VARH: bool>(
    nb: &[Nb<f64, 3>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> usize {
    let na = &nb[a];
    let xa = [0, 1, 2].map(|i| _mm512_set1_pd(na.x[i]));
    let within = &mut out[..row.len()];
    let mut m = 0;
    let grouped = row.len() / 8 * 8;
    for g in row[..grouped].chunks_exact(8) {
        let j: &[u32; 8] = g.try_into().expect("eight entries");
        let [x0, x1, x2, s2b] = record8::<0>(nb, j);
        let (_, r2) = separation(&xa, [x0, x1, x2]);
        let keep = _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(r2, reach2::<VARH>(na.s2, s2b));
        // SAFETY: eight u32 in; m ≤ the entries seen so far, so m + 8 ≤ the end of this group
        // ≤ row.len() = within.len(): the store stays inside `within`.
        unsafe {
            let idx = _mm256_loadu_si256(g.as_ptr() as *const __m256i);
            let packed = _mm256_maskz_compress_epi32(keep, idx);
            _mm256_storeu_si256(within.as_mut_ptr().add(m) as *mut __m256i, packed);
        }
        m += keep.count_ones() as usize;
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
#[target_feature(enable = "avx2,avx512f,avx512vl")]
pub(super) fn moment_avx512(nb: &[Nb<f64, 3>], within: &[u32], a: usize) -> Matrix3<f64> {
    let na = &nb[a];
    let xa = [0, 1, 2].map(|i| _mm512_set1_pd(na.x[i]));
    let (s2a, inv_h) = (_mm512_set1_pd(na.s2), _mm512_set1_pd(na.inv_h));
    let one = _mm512_set1_pd(1.0);
    // Entry (i, k), i ≤ k, of the four parts in lane order (M is symmetric, see `moment_term`).
    let mut acc = [[_mm256_setzero_pd(); 3]; 3];
    for g in within.chunks(8) {
        let (j, valid) = group(g, a);
        let [x0, x1, x2, _] = record8::<0>(nb, &j);
        let (d, r2) = separation(&xa, [x0, x1, x2]);
        let inside = valid & _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(r2, s2a);
        let r = _mm512_sqrt_pd(r2);
        let w = cubic_spline_dw_dr_over_r(r, _mm512_div_pd(one, r), inv_h);
        let f = _mm512_mul_pd(w, gather(nb, &j, |b| b.vol));
        let y = [0, 1, 2].map(|i| _mm512_mul_pd(d[i], f));
        for i in 0..3 {
            for k in i..3 {
                acc[i][k] = sub_where(acc[i][k], _mm512_mul_pd(y[i], d[k]), inside);
            }
        }
    }
    Matrix3::from_fn(|i, k| lane_sum(acc[i.min(k)][i.max(k)]))
}

/// See `RateContext::rates` (the portable build) and `simd::rates_avx2`, operation for
/// operation.
#[target_feature(enable = "avx2,avx512f,avx512vl")]
pub(super) fn rates_avx512<
    const CORR: bool,
    const VARH: bool,
    const VISC: bool,
    const VOL: bool,
>(
    ctx: &RateContext<'_, f64, 3, CubicSpline>,
    within: &[u32],
    a: usize,
) -> Rate<f64, 3> {
    let nb = ctx.nb;
    let na = &nb[a];
    let c = _mm512_set1_pd;
    let zero = _mm256_setzero_pd();
    let (half, one) = (c(0.5), c(1.0));
    let xa = [0, 1, 2].map(|i| c(na.x[i]));
    let va = [0, 1, 2].map(|i| c(na.v[i]));
    let (inv_ha, ha, ca, rhoa) = (c(na.inv_h), c(na.h), c(na.c), c(na.rho));
    let (neg_alpha, beta, eps2) = (c(-ctx.alpha), c(ctx.beta), c(ctx.eps2));
    let floored = ctx.floor > 0.0;
    // Parts 0–3 of each sum in lane order (part 0's kernel sum starts with A's own term).
    let mut ksum = _mm256_setr_pd(ctx.kernel_sum_init(a), 0.0, 0.0, 0.0);
    let mut g_mat = [[zero; 3]; 3];
    let mut drho = zero;
    let (mut s, mut fb, mut fv) = ([zero; 3], [zero; 3], [zero; 3]);
    let mut heat = zero;
    let mut mu_max = _mm512_setzero_pd();
    for (gi, g) in within.chunks(8).enumerate() {
        prefetch_records(nb, ctx.q, within, (gi + 2) * 8, 8);
        let (j, valid) = group(g, a);
        let j = &j;
        let [x0, x1, x2, s2_b] = record8::<0>(nb, j);
        let (d, r2) = separation(&xa, [x0, x1, x2]);
        let [m_b, rho_b, h_b, inv_h_b] = record8::<8>(nb, j);
        let inside = valid & _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(r2, reach2::<VARH>(na.s2, s2_b));
        let [v0, v1, v2, vol_b] = record8::<4>(nb, j);
        let [wpr_b, c_b, _, _] = record8::<12>(nb, j);
        let r = _mm512_sqrt_pd(r2);
        let inv_r = _mm512_div_pd(one, r);
        if floored {
            let w = cubic_spline_w_unit(_mm512_mul_pd(r, inv_ha));
            ksum = add_where(ksum, _mm512_mul_pd(m_b, w), inside);
        }
        let dwa = cubic_spline_dw_dr_over_r(r, inv_r, inv_ha);
        let ga = d.map(|d| _mm512_mul_pd(d, dwa));
        let gb = if VARH {
            let ndwb = neg(cubic_spline_dw_dr_over_r(r, inv_r, inv_h_b));
            d.map(|d| _mm512_mul_pd(d, ndwb))
        } else {
            ga.map(|g| neg(g))
        };
        let vab = [
            _mm512_sub_pd(va[0], v0),
            _mm512_sub_pd(va[1], v1),
            _mm512_sub_pd(va[2], v2),
        ];
        let wt = if VOL { vol_b } else { m_b };
        let w = ga.map(|g| _mm512_mul_pd(g, wt));
        if CORR {
            for i in 0..3 {
                for k in 0..3 {
                    g_mat[i][k] = add_where(g_mat[i][k], _mm512_mul_pd(vab[i], w[k]), inside);
                }
            }
            let q = q8!(ctx.q, j);
            for i in 0..3 {
                fb[i] = add_where(fb[i], dot3(&q[i], &gb), inside);
            }
        } else {
            drho = add_where(drho, dot3(&vab, &w), inside);
            for i in 0..3 {
                fb[i] = add_where(fb[i], _mm512_mul_pd(gb[i], wpr_b), inside);
            }
        }
        for i in 0..3 {
            s[i] = add_where(s[i], w[i], inside);
        }
        if VISC {
            let vx = dot3(&vab, &d);
            let approach = inside & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(vx, _mm512_setzero_pd());
            if approach != 0 {
                let hbar = _mm512_mul_pd(half, _mm512_add_pd(ha, h_b));
                let mu = _mm512_div_pd(
                    _mm512_mul_pd(hbar, vx),
                    _mm512_add_pd(r2, _mm512_mul_pd(_mm512_mul_pd(eps2, hbar), hbar)),
                );
                let cbar = _mm512_mul_pd(half, _mm512_add_pd(ca, c_b));
                let rhobar = _mm512_mul_pd(half, _mm512_add_pd(rhoa, rho_b));
                let pi = _mm512_div_pd(
                    _mm512_add_pd(
                        _mm512_mul_pd(_mm512_mul_pd(neg_alpha, cbar), mu),
                        _mm512_mul_pd(_mm512_mul_pd(beta, mu), mu),
                    ),
                    rhobar,
                );
                let gbar = [0, 1, 2].map(|i| _mm512_mul_pd(_mm512_sub_pd(ga[i], gb[i]), half));
                let m_pi = _mm512_mul_pd(m_b, pi);
                for i in 0..3 {
                    fv[i] = sub_where(fv[i], _mm512_mul_pd(gbar[i], m_pi), approach);
                }
                let h_m_pi = _mm512_mul_pd(_mm512_mul_pd(half, m_b), pi);
                heat = add_where(heat, _mm512_mul_pd(h_m_pi, dot3(&vab, &gbar)), approach);
                // max(μ_max, −μ) where approaching: a NaN candidate leaves μ_max (as f64::max),
                // a masked one is +0 ≤ μ_max; the maximum does not depend on the lanes' order.
                mu_max = _mm512_max_pd(_mm512_maskz_mov_pd(approach, neg(mu)), mu_max);
            }
        }
    }
    let mut l = [0.0; 8];
    // SAFETY: eight f64 into an eight-f64 array.
    unsafe { _mm512_storeu_pd(l.as_mut_ptr(), mu_max) };
    let mu = l.into_iter().fold(0.0, f64::max);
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
