//! The interphase zone: cross-species forces conserve linear momentum exactly and, with each
//! particle's own stress power, energy exactly; the mixed correction tensors make a uniform
//! pressure carried across the interface exert no force (the static patch test), which each
//! method's own tensors do not.
//!
//! Tolerances are round-off: a particle's force is a sum of n pair terms, each a handful of
//! rounded operations, so sums that cancel in exact arithmetic leave at most ~(n + 16) ε times
//! the sum of the terms' magnitudes.

use coupling::{
    InterphaseZone, KernelInfluence, Species, gas_as_solid, mixed_corrections, solid_as_gas,
};
use nalgebra::{SMatrix, SVector, Vector2};
use neighbors::{CellList, Dim, DimOps, NeighborList, Real};
use sph_core::{CubicSpline, Kernel, WendlandC2, correction_matrices, stress_divergence};

/// SplitMix64: reproducible random numbers without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn inverse<T: Real, const D: usize>(m: &SMatrix<T, D, D>) -> SMatrix<T, D, D>
where
    Dim<D>: DimOps<D>,
{
    Dim::<D>::inverse(m).unwrap_or_else(SMatrix::identity)
}

/// A random cloud in the unit box, a solid half (x₀ < 0.5) and a gas half, with random
/// smoothing lengths, velocities and symmetric stresses.
#[allow(clippy::type_complexity)]
fn cloud<T: Real, const D: usize>(
    seed: u64,
    n: usize,
) -> (
    Vec<SVector<T, D>>,
    Vec<SVector<T, D>>,
    Vec<T>,
    Vec<T>,
    Vec<Species>,
    Vec<SMatrix<T, D, D>>,
) {
    let mut rng = Rng(seed);
    let spacing = (1.0 / n as f64).powf(1.0 / D as f64);
    let mut x = Vec::new();
    let mut v = Vec::new();
    let mut vol = Vec::new();
    let mut h = Vec::new();
    let mut species = Vec::new();
    let mut sigma = Vec::new();
    for _ in 0..n {
        let p = SVector::<T, D>::from_fn(|_, _| T::c(rng.next()));
        species.push(if p[0] < T::c(0.5) {
            Species::Solid
        } else {
            Species::Gas
        });
        x.push(p);
        v.push(SVector::from_fn(|_, _| T::c(rng.range(-1.0, 1.0))));
        vol.push(T::c(spacing.powi(D as i32) * rng.range(0.5, 1.5)));
        h.push(T::c(spacing * rng.range(1.0, 2.0)));
        let a = SMatrix::<T, D, D>::from_fn(|_, _| T::c(rng.range(-1.0, 1.0)));
        sigma.push((a + a.transpose()) * T::c(0.5));
    }
    (x, v, vol, h, species, sigma)
}

fn conservation<T: Real, const D: usize, K: Kernel<T, D>>(kernel: K, seed: u64)
where
    Dim<D>: DimOps<D>,
{
    let n = 400;
    let (x, v, vol, h, species, sigma) = cloud::<T, D>(seed, n);
    let zone = InterphaseZone::build(&kernel, &mut CellList::new(), &x, &h, &species).unwrap();
    assert!(
        zone.members().len() > n / 10,
        "a zone of {}",
        zone.members().len()
    );
    for &a in zone.members() {
        let a = a as usize;
        assert!(
            zone.cross()
                .neighbors(a)
                .iter()
                .all(|&b| species[b as usize] != species[a])
        );
    }
    let m = mixed_corrections(&kernel, &zone, &x, &vol, &h).unwrap();
    let m_inv: Vec<_> = m.iter().map(inverse).collect();
    let f = zone.forces(&kernel, &x, &vol, &h, &sigma, &m_inv).unwrap();
    let w = zone
        .stress_power(&kernel, &x, &v, &vol, &h, &sigma, &m_inv)
        .unwrap();
    let eps = T::EPSILON.to_f64();
    let max_row = (0..n).map(|a| zone.cross().count(a)).max().unwrap() as f64;

    // Σ_A V_A f_A = 0: every pair force appears twice with opposite signs.
    let mut total = SVector::<f64, D>::zeros();
    let mut scale = 0.0;
    for a in 0..n {
        let fa = f[a].map(|c| c.to_f64()) * vol[a].to_f64();
        total += fa;
        scale += fa.norm();
    }
    let tol = (max_row + 16.0) * eps * scale;
    assert!(
        total.norm() <= tol,
        "{} {}D {}: |Σ V f| = {:e} > {tol:e}",
        kernel.name(),
        D,
        T::NAME,
        total.norm()
    );

    // Σ_A V_A (f_A · v_A + w_A) = 0: the kinetic power of the cross forces is the stress power
    // taken by the two ends.
    let (mut power, mut pscale) = (0.0, 0.0);
    for a in 0..n {
        let kin = vol[a].to_f64() * f[a].dot(&v[a]).to_f64();
        let int = vol[a].to_f64() * w[a].to_f64();
        power += kin + int;
        pscale += kin.abs() + int.abs();
    }
    let tol = (max_row + 16.0) * eps * pscale;
    assert!(
        power.abs() <= tol,
        "{} {}D {}: power imbalance {power:e} > {tol:e} (scale {pscale:e})",
        kernel.name(),
        D,
        T::NAME
    );
}

#[test]
fn cross_forces_conserve_momentum_and_energy() {
    for seed in [1, 2, 3] {
        conservation::<f64, 2, _>(CubicSpline, seed);
        conservation::<f64, 3, _>(CubicSpline, seed);
        conservation::<f64, 3, _>(WendlandC2, seed);
        conservation::<f32, 3, _>(CubicSpline, seed);
    }
}

/// The pairs of `list` whose ends satisfy `keep`.
fn sublist(list: &NeighborList, keep: impl Fn(usize, usize) -> bool) -> NeighborList {
    let nested: Vec<Vec<u32>> = (0..list.len())
        .map(|a| {
            list.neighbors(a)
                .iter()
                .copied()
                .filter(|&b| keep(a, b as usize))
                .collect()
        })
        .collect();
    NeighborList::from_nested(&nested)
}

/// The total force per unit volume at rest under a uniform stress −p I, solid-solid pairs by
/// pd-core's force density (P = σ at F = I), gas-gas pairs by sph-core's corrected divergence,
/// cross pairs by the zone; `own_tensors` selects each method's own shape tensors and
/// corrections (over its own species) instead of the mixed ones.
fn at_rest_forces(own_tensors: bool) -> (Vec<SVector<f64, 3>>, Vec<bool>, f64) {
    let kernel = CubicSpline;
    let dx = 0.1;
    let count = 16;
    let mut x = Vec::new();
    for i in 0..count {
        for j in 0..count {
            for k in 0..count {
                x.push(SVector::<f64, 3>::new(
                    (i as f64 + 0.5) * dx,
                    (j as f64 + 0.5) * dx,
                    (k as f64 + 0.5) * dx,
                ));
            }
        }
    }
    let n = x.len();
    let vol = vec![dx * dx * dx; n];
    // δ = 2h = 3.015 Δ, the horizon of the paper's examples.
    let h = vec![1.5075 * dx; n];
    let horizon: Vec<f64> = h
        .iter()
        .map(|&h| <CubicSpline as Kernel<f64, 3>>::support_radius(&kernel, h))
        .collect();
    let species: Vec<Species> = x
        .iter()
        .map(|p| {
            if p[0] < 0.8 {
                Species::Solid
            } else {
                Species::Gas
            }
        })
        .collect();
    let p = 25e3;
    let sigma = vec![SMatrix::<f64, 3, 3>::identity() * -p; n];
    let zone = InterphaseZone::build(&kernel, &mut CellList::new(), &x, &h, &species).unwrap();
    let solid = |a: usize| species[a] == Species::Solid;
    let ss = sublist(zone.all().unwrap(), |a, b| solid(a) && solid(b));
    let gg = sublist(zone.all().unwrap(), |a, b| !solid(a) && !solid(b));
    let tensors = if own_tensors {
        let k =
            pd_core::shape_tensors(&KernelInfluence::new(kernel), &x, &vol, &horizon, &ss).unwrap();
        let m = correction_matrices(&kernel, &x, &vol, &h, &gg).unwrap();
        (0..n).map(|a| if solid(a) { k[a] } else { m[a] }).collect()
    } else {
        mixed_corrections(&kernel, &zone, &x, &vol, &h).unwrap()
    };
    let inv: Vec<_> = tensors.iter().map(inverse).collect();
    let f_pd = pd_core::force_density(
        &KernelInfluence::new(kernel),
        &x,
        &vol,
        &horizon,
        &ss,
        &sigma,
        &inv,
    )
    .unwrap();
    let f_gas = stress_divergence(&kernel, &x, &vol, &h, &gg, &sigma, &inv).unwrap();
    let f_cross = zone.forces(&kernel, &x, &vol, &h, &sigma, &inv).unwrap();
    let f: Vec<_> = (0..n).map(|a| f_pd[a] + f_gas[a] + f_cross[a]).collect();
    // Interior: more than two supports from the lattice's outer faces, whose free surface
    // feels the stress, as it must (a particle's force involves its neighbours' tensors, and
    // theirs their neighbours').
    let reach = 2.0 * horizon[0];
    let interior = x
        .iter()
        .map(|p| {
            p.iter()
                .all(|&c| c > reach && c < count as f64 * dx - reach)
        })
        .collect();
    (f, interior, p / dx)
}

#[test]
fn uniform_pressure_across_the_interface_exerts_no_force_with_mixed_tensors() {
    let (f, interior, scale) = at_rest_forces(false);
    let (f_own, _, _) = at_rest_forces(true);
    let worst = |f: &[SVector<f64, 3>]| {
        f.iter()
            .zip(&interior)
            .filter(|(_, i)| **i)
            .map(|(f, _)| f.norm())
            .fold(0.0, f64::max)
    };
    let (mixed, own) = (worst(&f), worst(&f_own));
    println!(
        "patch test at rest, p = 25 kPa, Δ = 0.1 m: largest interior force density {:.2e} p/Δ with \
         mixed tensors, {:.2e} p/Δ with each method's own",
        mixed / scale,
        own / scale
    );
    // Round-off: ~130 neighbours, each term of size ~p/Δ.
    assert!(mixed <= 1e-12 * scale, "mixed tensors: {mixed:e}");
    // And the test can fail: each method's own (truncated) tensors leave a force of the order
    // of the pressure over a spacing at the interface.
    assert!(own >= 1e-2 * scale, "own tensors: {own:e}");
}

#[test]
fn conversions_follow_eqs_36_to_39() {
    let f = SMatrix::<f64, 3, 3>::new(1.1, 0.2, 0.0, -0.1, 0.95, 0.05, 0.0, 0.1, 1.02);
    let j = f.determinant();
    let (sigma, p) = gas_as_solid(2.0e5, &f).unwrap();
    assert_eq!(sigma, SMatrix::<f64, 3, 3>::identity() * -2.0e5);
    // Back: σ = P Fᵀ / J, p = −tr σ / 3, ρ = ρ₀ / J.
    let (rho, pressure) = solid_as_gas(1800.0, &f, &p).unwrap();
    assert!((pressure - 2.0e5).abs() <= 1e-9 * 2.0e5, "{pressure}");
    assert!((rho - 1800.0 / j).abs() <= 1e-12 * rho);
    // Singular F: no answer rather than a NaN.
    let flat = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1.0, 1.0, 0.0));
    assert!(gas_as_solid(1.0, &flat).is_none());
    assert!(solid_as_gas(1.0, &flat, &p).is_none());
}

#[test]
fn viscosity_across_species_dissipates_on_approach_only() {
    use coupling::PairState;
    let kernel = WendlandC2;
    let x = vec![Vector2::new(0.0, 0.0), Vector2::new(0.12, 0.03)];
    let h = vec![0.1, 0.1];
    let species = vec![Species::Solid, Species::Gas];
    let zone = InterphaseZone::build(&kernel, &mut CellList::new(), &x, &h, &species).unwrap();
    assert_eq!(zone.members(), &[0, 1]);
    let vol = vec![0.01, 0.01];
    let state = vec![
        PairState {
            pressure: 0.0,
            density: 1800.0,
            sound_speed: 250.0,
            mass: 18.0,
        },
        PairState {
            pressure: 1e5,
            density: 10.0,
            sound_speed: 100.0,
            mass: 0.1,
        },
    ];
    let m_inv = vec![SMatrix::<f64, 2, 2>::identity(); 2];
    let visc = Some((1.0, 1.0, 0.1));
    let run = |v: &[Vector2<f64>], visc| {
        zone.pressure_pairs(&kernel, &species, &x, v, &vol, &h, &state, &m_inv, visc)
            .unwrap()
    };
    // Approaching (the gas particle moves towards the solid one): viscosity adds a repulsion
    // and heat ≥ 0 beyond the pressure pair's.
    let closing = vec![Vector2::zeros(), Vector2::new(-5.0, 0.0)];
    let (f0, q0) = run(&closing, None);
    let (f1, q1) = run(&closing, visc);
    assert_eq!(f1[0] + f1[1], Vector2::zeros());
    assert!(q1[1] > q0[1], "viscous heat {} vs {}", q1[1], q0[1]);
    assert!(
        (f1[1] - f0[1]).dot(&(x[1] - x[0])) > 0.0,
        "viscosity pushes the gas away"
    );
    // Separating: no viscous term at all.
    let opening = vec![Vector2::zeros(), Vector2::new(5.0, 0.0)];
    assert_eq!(run(&opening, None), run(&opening, visc));
}

/// The cross-only zone is the full zone's cross part exactly (same pairs, rows, members), in
/// 2D and 3D, f32 and f64, with either species the larger, and with some particles' supports
/// grown to a third of the box (an expanded gas, which is what the cross-only search is for).
fn cross_only_matches_full<T: Real, const D: usize>(seed: u64, n: usize)
where
    Dim<D>: DimOps<D>,
{
    let kernel = CubicSpline;
    let (x, _, _, mut h, mut species, _) = cloud::<T, D>(seed, n);
    for grow in [false, true] {
        if grow {
            for (k, hk) in h.iter_mut().enumerate() {
                if k % 17 == 0 && species[k] == Species::Gas {
                    *hk = T::c(0.15);
                }
            }
        }
        for flip in [false, true] {
            if flip {
                // Make the gas the larger species.
                for (k, s) in species.iter_mut().enumerate() {
                    if k % 3 == 0 {
                        *s = Species::Gas;
                    }
                }
            }
            let full =
                InterphaseZone::build(&kernel, &mut CellList::new(), &x, &h, &species).unwrap();
            let cross = InterphaseZone::build_cross(&kernel, &x, &h, &species).unwrap();
            assert!(cross.all().is_none());
            assert_eq!(cross.members(), full.members(), "grow {grow}, flip {flip}");
            assert!(!full.members().is_empty());
            for a in 0..n {
                assert_eq!(
                    cross.cross().neighbors(a),
                    full.cross().neighbors(a),
                    "particle {a}, grow {grow}, flip {flip}"
                );
            }
        }
    }
}

#[test]
fn the_cross_only_zone_is_the_full_zones_cross_part() {
    cross_only_matches_full::<f64, 2>(11, 600);
    cross_only_matches_full::<f64, 3>(12, 800);
    cross_only_matches_full::<f32, 3>(13, 800);
}
