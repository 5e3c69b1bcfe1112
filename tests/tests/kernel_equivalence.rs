//! Sec. 3.3 of the paper: with ω = −W′/r and the horizon equal to the kernel support
//! (Eqs. 46–47), the PD shape tensor equals the SPH correction matrix (Eq. 48) and the PD force
//! of a stress field equals the SPH force (Eq. 49), for any particle arrangement.
//!
//! K comes from `pd-core` (its shape tensor with the `coupling` adapter as influence function)
//! and M from `sph-core` (its correction matrix from the kernel gradient): two independent code
//! paths. Clouds are random, with a random smoothing length per particle, so the neighbour
//! list is the symmetric one and every pair term uses each particle's own h.
//!
//! Tolerances, from round-off: the two sums have the same n terms t_B = ω V ξ⊗ξ, each
//! computed with a different order of a handful of rounded operations (and h recovered from
//! δ = κh with one more rounding), so each term differs by at most ~32 ε |t_B|, and each sum
//! adds at most n ε Σ|t_B|. Since |ξ_i ξ_j| ≤ |ξ|², Σ|t_B| ≤ tr K. Hence
//! max |K − M| ≤ (32 + 2n) ε tr K, with ε the machine epsilon of the precision (1.2e-7 for
//! f32, 2.2e-16 for f64). For the forces, K⁻¹ and M⁻¹ differ by up to cond(K) times that
//! relative difference, so the bound on |f_PD − f_SPH| carries a factor (1 + cond).

use coupling::KernelInfluence;
use nalgebra::{SMatrix, SVector};
use neighbors::{BruteForce, Dim, DimOps, NeighborSearch, Radius, Real, SearchMode, rcond};
use pdsph_tests::{SplitMix, max_abs, random_cloud};
use proptest::prelude::*;
use sph_core::{CubicSpline, Gaussian, Kernel, WendlandC2, correction_matrices, stress_divergence};

/// Symmetric neighbour list for per-particle supports κ h_i.
fn bonds<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    x: &[SVector<T, D>],
    h: &[T],
) -> (neighbors::NeighborList, Vec<T>)
where
    Dim<D>: DimOps<D>,
{
    let support: Vec<T> = h.iter().map(|&h| kernel.support_radius(h)).collect();
    let list = BruteForce::new()
        .find(x, Radius::PerParticle(&support), SearchMode::Symmetric)
        .unwrap();
    (list, support)
}

/// A random cloud with its symmetric list, and K (pd-core) and M (sph-core) on it.
struct Cloud<T: Real, const D: usize> {
    x: Vec<SVector<T, D>>,
    v: Vec<T>,
    h: Vec<T>,
    horizon: Vec<T>,
    list: neighbors::NeighborList,
    k: Vec<SMatrix<T, D, D>>,
    m: Vec<SMatrix<T, D, D>>,
}

fn cloud<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: K,
    seed: u64,
    n: usize,
    h_lo: f64,
) -> Cloud<T, D>
where
    Dim<D>: DimOps<D>,
{
    let (x, v, h) = random_cloud::<T, D>(seed, n, h_lo, 2.0);
    let (list, horizon) = bonds(&kernel, &x, &h);
    let k = pd_core::shape_tensors(&KernelInfluence::new(kernel), &x, &v, &horizon, &list).unwrap();
    let m = correction_matrices(&kernel, &x, &v, &h, &list).unwrap();
    Cloud {
        x,
        v,
        h,
        horizon,
        list,
        k,
        m,
    }
}

fn check_k_equals_m<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: K,
    seed: u64,
    n: usize,
) -> Result<(), TestCaseError>
where
    Dim<D>: DimOps<D>,
{
    let Cloud { list, k, m, .. } = cloud(kernel, seed, n, 0.8);
    let eps = T::EPSILON.to_f64();
    for a in 0..n {
        let tr = k[a].trace().to_f64();
        let tol = (32.0 + 2.0 * list.count(a) as f64) * eps * tr;
        let diff = max_abs(&(k[a] - m[a]));
        prop_assert!(
            diff <= tol,
            "{} {}D {}: particle {a} with {} neighbours: |K − M| = {diff:e} > {tol:e}",
            kernel.name(),
            D,
            T::NAME,
            list.count(a)
        );
    }
    Ok(())
}

fn random_stress<T: Real, const D: usize>(rng: &mut SplitMix) -> SMatrix<T, D, D> {
    let a = SMatrix::<T, D, D>::from_fn(|_, _| T::c(rng.range(-1.0, 1.0)));
    (a + a.transpose()) * T::c(0.5)
}

fn check_forces_equal<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: K,
    seed: u64,
    n: usize,
) -> Result<(), TestCaseError>
where
    Dim<D>: DimOps<D>,
{
    let Cloud {
        x,
        v,
        h,
        horizon,
        list,
        k,
        m,
    } = cloud(kernel, seed, n, 1.2);
    let omega = KernelInfluence::new(kernel);
    let mut rng = SplitMix(seed ^ 0xABCD);
    let sigma: Vec<SMatrix<T, D, D>> = (0..n).map(|_| random_stress(&mut rng)).collect();

    // Particles whose K is singular (too few neighbours) are left out of the comparison: each
    // crate has its own rule for them, and Eq. (49) assumes invertible tensors.
    let invertible: Vec<bool> = k.iter().map(|k| rcond(k).to_f64() > 1e-6).collect();
    let inv = |t: &SMatrix<T, D, D>| Dim::<D>::inverse(t).unwrap_or_else(SMatrix::identity);
    let k_inv: Vec<_> = k.iter().map(inv).collect();
    let m_inv: Vec<_> = m.iter().map(inv).collect();
    // At the reference configuration F = I, so P = σ.
    let f_pd = pd_core::force_density(&omega, &x, &v, &horizon, &list, &sigma, &k_inv).unwrap();
    let f_sph = stress_divergence(&kernel, &x, &v, &h, &list, &sigma, &m_inv).unwrap();

    let eps = T::EPSILON.to_f64();
    let mut checked = 0;
    for a in 0..n {
        let family_ok = invertible[a] && list.neighbors(a).iter().all(|&b| invertible[b as usize]);
        if !family_ok {
            continue;
        }
        checked += 1;
        let mut scale = 0.0;
        let mut cond: f64 = 1.0 / rcond(&k[a]).to_f64();
        for &b in list.neighbors(a) {
            let b = b as usize;
            let xi = (x[b] - x[a]).norm().to_f64();
            let wa = omega_of(&omega, &x, &horizon, a, b);
            let wb = omega_of(&omega, &x, &horizon, b, a);
            scale += v[b].to_f64()
                * xi
                * (wa * (sigma[a] * k_inv[a]).norm().to_f64()
                    + wb * (sigma[b] * k_inv[b]).norm().to_f64());
            cond = cond.max(1.0 / rcond(&k[b]).to_f64());
        }
        let tol = (64.0 + 4.0 * list.count(a) as f64) * eps * (1.0 + cond) * scale;
        let diff = max_abs(&(f_pd[a] - f_sph[a]));
        prop_assert!(
            diff <= tol,
            "{} {}D {}: particle {a}: |f_PD − f_SPH| = {diff:e} > {tol:e} (cond {cond:.1})",
            kernel.name(),
            D,
            T::NAME
        );
    }
    prop_assert!(
        checked * 2 >= n,
        "only {checked} of {n} particles had invertible families"
    );
    Ok(())
}

fn omega_of<T: Real, const D: usize, W: pd_core::InfluenceFunction<T, D>>(
    w: &W,
    x: &[SVector<T, D>],
    horizon: &[T],
    a: usize,
    b: usize,
) -> f64 {
    w.omega((x[b] - x[a]).norm(), horizon[a]).to_f64()
}

macro_rules! equivalence_tests {
    ($name:ident, $t:ty, $d:literal) => {
        mod $name {
            use super::*;
            proptest! {
                #![proptest_config(ProptestConfig::with_cases(48))]
                #[test]
                fn k_equals_m(seed in any::<u64>(), n in 12usize..90) {
                    check_k_equals_m::<$t, $d, _>(CubicSpline, seed, n)?;
                    check_k_equals_m::<$t, $d, _>(WendlandC2, seed, n)?;
                    check_k_equals_m::<$t, $d, _>(Gaussian::default(), seed, n)?;
                }

                #[test]
                fn pd_force_equals_sph_force(seed in any::<u64>(), n in 30usize..90) {
                    check_forces_equal::<$t, $d, _>(CubicSpline, seed, n)?;
                    check_forces_equal::<$t, $d, _>(WendlandC2, seed, n)?;
                    check_forces_equal::<$t, $d, _>(Gaussian::default(), seed, n)?;
                }
            }
        }
    };
}

equivalence_tests!(f32_2d, f32, 2);
equivalence_tests!(f32_3d, f32, 3);
equivalence_tests!(f64_2d, f64, 2);
equivalence_tests!(f64_3d, f64, 3);
