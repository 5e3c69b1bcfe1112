//! Neighbour-list construction in 3D at about 120 neighbours per particle (radius 3.015 Δ on a
//! cubic lattice), the cell list's block scan (the default) against its per-query scan and the
//! kd-tree, and the effect of spatial reordering on a
//! bond-loop sweep. Run with `cargo bench -p neighbors --bench neighbor_build`; the figures are
//! recorded in docs/benchmarks.md.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3};
use neighbors::{
    CellList, KdTreeSearch, NeighborList, NeighborSearch, Permutation, Radius, SearchMode, lattice,
    morton_order,
};
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Duration;

const RADIUS: f64 = 3.015;

fn cube(side: usize) -> Vec<Vector3<f64>> {
    lattice::cell_centred::<f64, 3>([side; 3], 1.0, [0.0; 3])
}

/// A deterministic shuffle (Fisher–Yates with SplitMix64).
fn shuffled(n: usize) -> Permutation {
    let mut s = 0x1234_5678_u64;
    let mut next = || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut src: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        src.swap(i, j);
    }
    Permutation::from_source(src).unwrap()
}

fn build(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbor_build_3d");
    g.sample_size(10).measurement_time(Duration::from_secs(12));
    for side in [46usize, 100] {
        let pts = cube(side);
        let n = pts.len();
        g.throughput(Throughput::Elements(n as u64));
        let r = Radius::Uniform(RADIUS);
        let mut list = NeighborList::new();
        let mut cells = CellList::new();
        g.bench_with_input(BenchmarkId::new("cell-list", n), &pts, |b, p| {
            b.iter(|| {
                cells
                    .find_into(p, r, SearchMode::Gather, &mut list)
                    .unwrap()
            })
        });
        // The same particles stored in the cell list's own order: rows come out sorted.
        let ordered = CellList::<f64, 3>::new()
            .cell_order(&pts, RADIUS)
            .unwrap()
            .apply(&pts);
        g.bench_with_input(
            BenchmarkId::new("cell-list-cell-order", n),
            &ordered,
            |b, p| {
                b.iter(|| {
                    cells
                        .find_into(p, r, SearchMode::Gather, &mut list)
                        .unwrap()
                })
            },
        );
        let morton = morton_order(&pts).unwrap().apply(&pts);
        g.bench_with_input(
            BenchmarkId::new("cell-list-morton-order", n),
            &morton,
            |b, p| {
                b.iter(|| {
                    cells
                        .find_into(p, r, SearchMode::Gather, &mut list)
                        .unwrap()
                })
            },
        );
        let mut tree = KdTreeSearch::new();
        g.bench_with_input(BenchmarkId::new("kd-tree", n), &pts, |b, p| {
            b.iter(|| tree.find_into(p, r, SearchMode::Gather, &mut list).unwrap())
        });
        if side == 46 {
            // The per-query scan (the default's block scan set aside), cells of r / k.
            for k in [1, 2, 3] {
                let mut cells_k = CellList::with_cells_per_radius(k);
                g.bench_with_input(
                    BenchmarkId::new(format!("cell-list-{k}-per-radius"), n),
                    &pts,
                    |b, p| {
                        b.iter(|| {
                            cells_k
                                .find_into(p, r, SearchMode::Gather, &mut list)
                                .unwrap()
                        })
                    },
                );
            }
        }
    }
    g.finish();
}

/// K_i = Σ_j ξ⊗ξ over every bond: the memory pattern of a peridynamic bond loop.
fn sweep(x: &[Vector3<f64>], list: &NeighborList, out: &mut [Matrix3<f64>]) {
    out.par_iter_mut().enumerate().for_each(|(i, k)| {
        let mut acc = Matrix3::zeros();
        for &j in list.neighbors(i) {
            let xi = x[j as usize] - x[i];
            acc += xi * xi.transpose();
        }
        *k = acc;
    });
}

fn reorder(c: &mut Criterion) {
    let mut g = c.benchmark_group("bond_sweep_3d");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let lattice_order = cube(100);
    let n = lattice_order.len();
    let random = shuffled(n).apply(&lattice_order);
    let morton = morton_order(&random).unwrap().apply(&random);
    let cells = CellList::<f64, 3>::new()
        .cell_order(&random, RADIUS)
        .unwrap()
        .apply(&random);
    let mut out = vec![Matrix3::zeros(); n];
    for (name, pts) in [
        ("lattice-order", &lattice_order),
        ("random-order", &random),
        ("morton-order", &morton),
        ("cell-order", &cells),
    ] {
        let list = CellList::new()
            .find(pts, Radius::Uniform(RADIUS), SearchMode::Gather)
            .unwrap();
        g.throughput(Throughput::Elements(list.total_pairs() as u64));
        g.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| sweep(black_box(pts), &list, &mut out))
        });
    }
    g.finish();
}

criterion_group!(benches, build, reorder);
criterion_main!(benches);
