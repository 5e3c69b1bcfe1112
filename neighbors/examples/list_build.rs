//! Times one neighbour-list build on a cubic lattice (the criterion benchmark `neighbor_build`
//! is the recorded figure; this is for quick experiments).
//!
//! `cargo run --release -p neighbors --example list_build -- [SIDE] [lattice|cell|morton]`

use neighbors::{
    CellList, KdTreeSearch, NeighborList, NeighborSearch, Radius, SearchMode, lattice, morton_order,
};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(60);
    let order = args.next().unwrap_or_else(|| "lattice".into());
    let r_max = 3.015;
    let mut pts = lattice::cell_centred::<f64, 3>([side; 3], 1.0, [0.0; 3]);
    pts = match order.as_str() {
        "cell" => CellList::new().cell_order(&pts, r_max).unwrap().apply(&pts),
        "morton" => morton_order(&pts).unwrap().apply(&pts),
        _ => pts,
    };
    let r = Radius::Uniform(r_max);
    let mut list = NeighborList::new();
    let mut cells = CellList::new();
    // The first build allocates; time the second, as a solver's rebuild would be.
    cells
        .find_into(&pts, r, SearchMode::Gather, &mut list)
        .unwrap();
    let t = Instant::now();
    cells
        .find_into(&pts, r, SearchMode::Gather, &mut list)
        .unwrap();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "cell list: {} particles ({order} order), {} pairs, {:.3} s, {:.2e} particles/s",
        pts.len(),
        list.total_pairs(),
        dt,
        pts.len() as f64 / dt
    );
    let t = Instant::now();
    KdTreeSearch::new()
        .find_into(&pts, r, SearchMode::Gather, &mut list)
        .unwrap();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "kd-tree:   {:.3} s, {:.2e} particles/s",
        dt,
        pts.len() as f64 / dt
    );
}
