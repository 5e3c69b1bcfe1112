//! Quick timing of list construction (the criterion benchmark is the recorded figure).
use neighbors::{
    CellList, KdTreeSearch, NeighborList, NeighborSearch, Radius, SearchMode, lattice,
};
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(100);
    let mut pts = lattice::cell_centred::<f64, 3>([n, n, n], 1.0, [0.0; 3]);
    if std::env::var_os("MORTON").is_some() {
        pts = neighbors::morton_order(&pts).unwrap().apply(&pts);
    }
    if std::env::var_os("CELLORDER").is_some() {
        pts = CellList::new().cell_order(&pts, 3.015).unwrap().apply(&pts);
    }
    let r = Radius::Uniform(3.015);
    let mut list = NeighborList::new();
    for k in [2, 2, 2] {
        let mut s = CellList::with_cells_per_radius(k);
        s.find_into(&pts, r, SearchMode::Gather, &mut list).unwrap();
        let t = Instant::now();
        s.find_into(&pts, r, SearchMode::Gather, &mut list).unwrap();
        println!(
            "cell k={k}: {:.3} s, pairs {}",
            t.elapsed().as_secs_f64(),
            list.total_pairs()
        );
    }
    if std::env::args().nth(2).is_none() {
        return;
    }
    let mut s = KdTreeSearch::new();
    let t = Instant::now();
    s.find_into(&pts, r, SearchMode::Gather, &mut list).unwrap();
    println!(
        "kd: {:.3} s, pairs {}",
        t.elapsed().as_secs_f64(),
        list.total_pairs()
    );
}
