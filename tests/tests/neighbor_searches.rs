//! The three neighbour searches return identical lists (same sets, same order) on random
//! clouds with per-particle radii, in gather and symmetric mode, f32 and f64, 2D and 3D; and
//! every list is exactly the set the definition gives.

use nalgebra::SVector;
use neighbors::{
    BruteForce, CellList, Dim, DimOps, KdTreeSearch, NeighborList, NeighborSearch, Radius, Real,
    SearchMode,
};
use pdsph_tests::SplitMix;
use proptest::prelude::*;

/// A cloud in the unit box, optionally with a second cluster far away (to exercise the cell
/// list's sparse path), and radii spread over a factor `spread`.
fn cloud<T: Real, const D: usize>(
    seed: u64,
    n: usize,
    far_cluster: bool,
    spread: f64,
) -> (Vec<SVector<T, D>>, Vec<T>) {
    let mut rng = SplitMix(seed);
    let base = 2.0 * (1.0 / n as f64).powf(1.0 / D as f64);
    let x = (0..n)
        .map(|i| {
            let shift = if far_cluster && i % 3 == 0 {
                1.0e4
            } else {
                0.0
            };
            SVector::<T, D>::from_fn(|_, _| T::c(shift + rng.uniform()))
        })
        .collect();
    let r = (0..n)
        .map(|_| T::c(base * rng.range(1.0, spread)))
        .collect();
    (x, r)
}

/// The definition, evaluated independently of the crate's shared predicate code.
fn definition<T: Real, const D: usize>(
    x: &[SVector<T, D>],
    r: &[T],
    mode: SearchMode,
) -> NeighborList {
    let nested: Vec<Vec<u32>> = (0..x.len())
        .map(|i| {
            (0..x.len())
                .filter(|&j| {
                    let mut d2 = T::zero();
                    for k in 0..D {
                        let d = x[j][k] - x[i][k];
                        d2 += d * d;
                    }
                    let ri = match mode {
                        SearchMode::Gather => r[i],
                        SearchMode::Symmetric => r[i].max(r[j]),
                    };
                    j != i && d2 <= ri * ri
                })
                .map(|j| j as u32)
                .collect()
        })
        .collect();
    NeighborList::from_nested(&nested)
}

fn check<T: Real, const D: usize>(
    seed: u64,
    n: usize,
    far: bool,
    spread: f64,
) -> Result<(), TestCaseError>
where
    Dim<D>: DimOps<D>,
{
    let (x, r) = cloud::<T, D>(seed, n, far, spread);
    for mode in [SearchMode::Gather, SearchMode::Symmetric] {
        let radius = Radius::PerParticle(&r);
        let expected = definition(&x, &r, mode);
        let brute = BruteForce::new().find(&x, radius, mode).unwrap();
        prop_assert_eq!(&brute, &expected, "brute force, {:?}", mode);
        for k in [1, 2, 3] {
            let cells = CellList::with_cells_per_radius(k)
                .find(&x, radius, mode)
                .unwrap();
            prop_assert_eq!(
                &cells,
                &expected,
                "cell list ({} per radius), {:?}",
                k,
                mode
            );
        }
        // The default: the block scan in symmetric mode, the per-query scan for gather rows.
        let cells = CellList::new().find(&x, radius, mode).unwrap();
        prop_assert_eq!(&cells, &expected, "cell list (default), {:?}", mode);
        let tree = KdTreeSearch::new().find(&x, radius, mode).unwrap();
        prop_assert_eq!(&tree, &expected, "kd-tree, {:?}", mode);
        if mode == SearchMode::Symmetric {
            prop_assert!(brute.is_symmetric());
        }
        // One radius (the block scan in both modes): the definition's list, symmetric.
        let same = vec![r[0]; x.len()];
        let expected = definition(&x, &same, mode);
        let uniform = CellList::new()
            .find(&x, Radius::Uniform(r[0]), mode)
            .unwrap();
        prop_assert_eq!(&uniform, &expected, "cell list (one radius), {:?}", mode);
        prop_assert!(uniform.is_symmetric());
        let per_query = CellList::with_cells_per_radius(2)
            .find(&x, Radius::Uniform(r[0]), mode)
            .unwrap();
        prop_assert_eq!(
            &per_query,
            &expected,
            "cell list (one radius, per query), {:?}",
            mode
        );
    }
    Ok(())
}

macro_rules! search_tests {
    ($name:ident, $t:ty, $d:literal) => {
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]
            #[test]
            fn $name(seed in any::<u64>(), n in 1usize..300, far in any::<bool>(), spread in 1.0f64..3.0) {
                check::<$t, $d>(seed, n, far, spread)?;
            }
        }
    };
}

search_tests!(identical_lists_f32_2d, f32, 2);
search_tests!(identical_lists_f32_3d, f32, 3);
search_tests!(identical_lists_f64_2d, f64, 2);
search_tests!(identical_lists_f64_3d, f64, 3);

/// Points on an exact lattice, where many pairs sit exactly at the radius: all searches agree
/// on which of those ties are in.
#[test]
fn lattice_ties_agree() {
    let x = neighbors::lattice::cell_centred::<f32, 3>([12, 12, 12], 0.1, [0.3, -1.0, 7.0]);
    let r = Radius::Uniform(0.3_f32);
    let brute = BruteForce::new().find(&x, r, SearchMode::Gather).unwrap();
    assert_eq!(
        CellList::new().find(&x, r, SearchMode::Gather).unwrap(),
        brute
    );
    assert_eq!(
        KdTreeSearch::new().find(&x, r, SearchMode::Gather).unwrap(),
        brute
    );
}

/// The same in f64 and 3D, in both modes (the cell list's symmetric scan reads r_j from its
/// cell-ordered copy of the radii): a unit lattice, whose squared distances and radii are exact
/// integers, with one radius and with radii of 1 and 2 by turns (so that max(r_i, r_j) ties).
#[test]
fn lattice_ties_agree_f64_3d_both_modes() {
    let x = neighbors::lattice::cell_centred::<f64, 3>([9, 10, 11], 1.0, [-4.0, 2.0, 0.0]);
    let radii: Vec<f64> = (0..x.len()).map(|i| [1.0, 2.0][i % 2]).collect();
    for (radius, mode) in [
        (Radius::Uniform(2.0), SearchMode::Gather),
        (Radius::Uniform(2.0), SearchMode::Symmetric),
        (Radius::PerParticle(&radii), SearchMode::Gather),
        (Radius::PerParticle(&radii), SearchMode::Symmetric),
    ] {
        let brute = BruteForce::new().find(&x, radius, mode).unwrap();
        let ties = (0..x.len())
            .flat_map(|i| brute.neighbors(i).iter().map(move |&j| (i, j as usize)))
            .filter(|&(i, j)| {
                let r = match mode {
                    SearchMode::Gather => radius.of(i),
                    SearchMode::Symmetric => radius.of(i).max(radius.of(j)),
                };
                (x[i] - x[j]).norm_squared() == r * r
            })
            .count();
        assert!(ties > 0, "{mode:?}: no pair at the radius");
        assert_eq!(
            CellList::new().find(&x, radius, mode).unwrap(),
            brute,
            "{mode:?}"
        );
    }
}

/// 1D: the cell list degenerates to a sorted sweep.
#[test]
fn one_dimension() {
    let (x, r) = cloud::<f64, 1>(7, 500, true, 2.0);
    for mode in [SearchMode::Gather, SearchMode::Symmetric] {
        let radius = Radius::PerParticle(&r);
        let brute = BruteForce::new().find(&x, radius, mode).unwrap();
        assert_eq!(CellList::new().find(&x, radius, mode).unwrap(), brute);
        assert_eq!(KdTreeSearch::new().find(&x, radius, mode).unwrap(), brute);
    }
}

/// The cell list's block scan over many work units (of about 1,024 particles each), with rows
/// for a leading part of the points only (the rest as ghosts are), on one thread and on several:
/// the brute-force list, in 1D, 2D and 3D, f32 and f64, both modes.
fn block_scan_case<T: Real, const D: usize>(seed: u64)
where
    Dim<D>: DimOps<D>,
{
    let n = 5000;
    let (x, r) = cloud::<T, D>(seed, n, false, 1.5);
    for (radius, mode) in [
        (Radius::Uniform(r[0]), SearchMode::Gather),
        (Radius::PerParticle(&r), SearchMode::Symmetric),
    ] {
        let brute = BruteForce::new().find(&x, radius, mode).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let single = one.install(|| CellList::new().find(&x, radius, mode).unwrap());
        let many = CellList::new().find(&x, radius, mode).unwrap();
        assert_eq!(single, brute, "{} {D}D {mode:?}, one thread", T::NAME);
        assert_eq!(many, brute, "{} {D}D {mode:?}", T::NAME);
        let rows = n - 700;
        let mut cut = NeighborList::new();
        CellList::new()
            .find_rows_into(&x, radius, mode, rows, &mut cut)
            .unwrap();
        assert_eq!(cut.len(), rows);
        for i in 0..rows {
            assert_eq!(
                cut.neighbors(i),
                brute.neighbors(i),
                "{} {D}D {mode:?} row {i}",
                T::NAME
            );
        }
    }
}

#[test]
fn the_block_scan_over_many_units_agrees_with_brute_force() {
    block_scan_case::<f64, 3>(11);
    block_scan_case::<f32, 3>(12);
    block_scan_case::<f64, 2>(13);
    block_scan_case::<f32, 2>(14);
    block_scan_case::<f64, 1>(15);
}

/// A radius whose square overflows the scalar type would make `d² ≤ r²` accept every pair,
/// farther than any cell reaches: every search refuses it, naming the radius.
#[test]
fn a_radius_whose_square_overflows_is_refused() {
    let x: Vec<SVector<f64, 2>> = (0..6)
        .map(|i| SVector::<f64, 2>::new(i as f64 * 1.0e155, 0.0))
        .collect();
    let y: Vec<SVector<f32, 2>> = (0..6)
        .map(|i| SVector::<f32, 2>::new(i as f32 * 1.0e20, 0.0))
        .collect();
    let searches_f64: [&mut dyn NeighborSearch<f64, 2>; 3] = [
        &mut BruteForce::new(),
        &mut CellList::new(),
        &mut KdTreeSearch::new(),
    ];
    for s in searches_f64 {
        let e = s
            .find(&x, Radius::Uniform(2.0e154), SearchMode::Gather)
            .unwrap_err();
        assert!(e.to_string().contains("square is finite"), "{e}");
        // The largest radius whose square is finite is accepted.
        assert!(
            s.find(&x, Radius::Uniform(1.0e154), SearchMode::Gather)
                .is_ok()
        );
    }
    let e = CellList::new()
        .find(&y, Radius::Uniform(2.0e19_f32), SearchMode::Symmetric)
        .unwrap_err();
    assert!(e.to_string().contains("square is finite"), "{e}");
}
