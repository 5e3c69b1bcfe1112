//! The AVX2 builds of the pair loops for f64 in 3D with the cubic spline, selected at run time
//! (`neighbors::simd`; `PDSPH_NO_SIMD=1` selects the portable build).
//!
//! Four row entries at a time, one per lane: the neighbours' positions gathered and transposed
//! into component registers, the support test a mask (`!(r² ≥ κ²h²)`, NaN included, as the
//! portable build's `continue`), the kernel in four lanes, and each sum's parts 0–3 (see
//! `slot`) the lanes of one register. A skipped entry's term is masked to +0 after the product
//! and subtracted (x − (+0) = x for every x, −0 included): the portable build's skip, bit for
//! bit. The last (up to three) entries go through the portable code into part 4. Tests compare
//! every particle of both builds bit for bit.

use super::{Nb, moment_entries};
use crate::CubicSpline;
use crate::kernel::avx2::cubic_spline_dw_dr_over_r;
use nalgebra::{Matrix3, SMatrix};
use neighbors::Real;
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
    row: &[u32],
    a: usize,
) -> Option<SMatrix<T, D, D>> {
    if !applies::<T, D, K>() {
        return None;
    }
    let nb = same_slice::<_, Nb<f64, 3>>(nb)?;
    // SAFETY: AVX2 is present (`avx2_available` checked it at run time).
    let m = unsafe { moment_avx2(nb, row, a) };
    same::<Matrix3<f64>, SMatrix<T, D, D>>(&m).copied()
}

/// x of four neighbours as component registers: lane k of register i is x_i of entry k.
#[inline]
#[target_feature(enable = "avx2")]
fn positions(nb: &[Nb<f64, 3>], j: &[u32; 4]) -> [__m256d; 3] {
    // x₀ x₁ x₂ v₀ of each (repr(C): x then v).
    let c = j.map(|j| {
        let p = &nb[j as usize];
        // SAFETY: four f64 from the start of a repr(C) record that holds at least six.
        unsafe { _mm256_loadu_pd(p.x.as_ptr()) }
    });
    let t0 = _mm256_unpacklo_pd(c[0], c[1]);
    let t1 = _mm256_unpackhi_pd(c[0], c[1]);
    let t2 = _mm256_unpacklo_pd(c[2], c[3]);
    let t3 = _mm256_unpackhi_pd(c[2], c[3]);
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
    ]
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

/// ((l₀ + l₁) + l₂) + l₃ of a register's lanes (parts 0–3 of a sum).
#[inline]
#[target_feature(enable = "avx2")]
fn lane_sum(v: __m256d) -> f64 {
    let l = lanes(v);
    ((l[0] + l[1]) + l[2]) + l[3]
}

/// See `moment` (the portable build).
#[target_feature(enable = "avx2")]
fn moment_avx2(nb: &[Nb<f64, 3>], row: &[u32], a: usize) -> Matrix3<f64> {
    let na = &nb[a];
    let xa = [0, 1, 2].map(|i| _mm256_set1_pd(na.x[i]));
    let (s2a, inv_h) = (_mm256_set1_pd(na.s2), _mm256_set1_pd(na.inv_h));
    let one = _mm256_set1_pd(1.0);
    // Entry (i, k) of parts 0–3 in lane order.
    let mut acc = [[_mm256_setzero_pd(); 3]; 3];
    let grouped = row.len() / 4 * 4;
    for g in row[..grouped].chunks_exact(4) {
        let j: &[u32; 4] = g.try_into().expect("four entries");
        let xb = positions(nb, j);
        let d = [0, 1, 2].map(|i| _mm256_sub_pd(xa[i], xb[i]));
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
            _mm256_mul_pd(d[2], d[2]),
        );
        let inside = _mm256_cmp_pd::<_CMP_NGE_UQ>(r2, s2a);
        if _mm256_movemask_pd(inside) == 0 {
            continue;
        }
        let r = _mm256_sqrt_pd(r2);
        let w = cubic_spline_dw_dr_over_r(r, _mm256_div_pd(one, r), inv_h);
        let f = _mm256_mul_pd(w, gather(nb, j, |b| b.vol));
        let y = [0, 1, 2].map(|i| _mm256_mul_pd(d[i], f));
        for i in 0..3 {
            for k in 0..3 {
                let term = _mm256_and_pd(_mm256_mul_pd(y[i], d[k]), inside);
                acc[i][k] = _mm256_sub_pd(acc[i][k], term);
            }
        }
    }
    // Part 4: the last entries, as the portable build takes them.
    let tail = moment_entries(&CubicSpline, nb, &row[grouped..], a);
    Matrix3::from_fn(|i, k| lane_sum(acc[i][k]) + tail[(i, k)])
}

#[cfg(test)]
mod tests {
    use super::super::{Boundary, GasConfig, GasParticles, GasSolver, moment};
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
            cfg.boundaries = vec![Boundary::Periodic { lo: -0.05, hi: 0.75 }];
        }
        GasSolver::new(CubicSpline, IdealGas::new(1.4).unwrap(), g, cfg).unwrap()
    }

    #[test]
    fn the_avx2_moment_equals_the_portable_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        for periodic in [false, true] {
            let s = gas(periodic);
            let mut skipped = 0;
            for a in 0..s.state.len() {
                let row = s.pairs.neighbors(a);
                let portable = moment(&CubicSpline, &s.nb, row, a);
                // SAFETY: AVX2 is present (checked above).
                let fast = unsafe { moment_avx2(&s.nb, row, a) };
                let bits = |m: &Matrix3<f64>| m.map(f64::to_bits);
                assert_eq!(bits(&portable), bits(&fast), "particle {a}, periodic {periodic}");
                skipped += row
                    .iter()
                    .filter(|&&j| (s.nb[a].x - s.nb[j as usize].x).norm_squared() >= s.nb[a].s2)
                    .count();
            }
            // Both sides of the support test were compared.
            assert!(skipped > 0 && skipped < s.pairs.total(), "{skipped}");
        }
    }
}
