//! A small demonstration of the foundation: neighbour search and the kernel/influence-function
//! equivalence of Sec. 3.3. It builds a 3D lattice, finds neighbours with the three searches,
//! computes the PD shape tensor K and the SPH correction matrix M for each kernel, and prints
//! what it measured. (The `pdsph` driver replaces it as the main job once it exists.)
//!
//! `pdsph-demo [--side N]` (default 40: 64,000 particles).

use coupling::KernelInfluence;
use nalgebra::{Matrix3, Vector3};
use neighbors::{
    AnySearch, NeighborList, NeighborSearch, Radius, SearchMethod, SearchMode, lattice,
    morton_order,
};
use sph_core::{CubicSpline, Gaussian, Kernel, WendlandC2, correction_matrices};
use std::process::ExitCode;
use std::time::Instant;

fn parse_side() -> Result<usize, String> {
    let mut args = std::env::args().skip(1);
    let mut side = 40;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--side" => {
                let v = args.next().ok_or("--side needs a value")?;
                side = v
                    .parse()
                    .map_err(|_| format!("--side: expected a whole number, got {v:?}"))?;
                if !(4..=200).contains(&side) {
                    return Err(format!("--side: expected 4..=200, got {side}"));
                }
            }
            "-h" | "--help" => {
                println!("pdsph-demo [--side N]   (a lattice of N³ particles, default 40)");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    Ok(side)
}

fn kernel_report<K: Kernel<f64, 3>>(
    kernel: K,
    x: &[Vector3<f64>],
    v: &[f64],
    h: f64,
    centre: usize,
) -> Result<(), String> {
    let support = kernel.support_radius(h);
    let t = Instant::now();
    let list = AnySearch::new(SearchMethod::CellList)
        .find(x, Radius::Uniform(support), SearchMode::Gather)
        .map_err(|e| e.to_string())?;
    let t_list = t.elapsed().as_secs_f64();
    let hs = vec![h; x.len()];
    let t = Instant::now();
    let m = correction_matrices(&kernel, x, v, &hs, &list).map_err(|e| e.to_string())?;
    let t_m = t.elapsed().as_secs_f64();
    let delta = vec![support; x.len()];
    let t = Instant::now();
    let k = pd_core::shape_tensors(&KernelInfluence::new(kernel), x, v, &delta, &list)
        .map_err(|e| e.to_string())?;
    let t_k = t.elapsed().as_secs_f64();
    let km = k
        .iter()
        .zip(&m)
        .map(|(k, m)| (k - m).amax() / k.trace())
        .fold(0.0, f64::max);
    let mass: f64 = kernel.w(0.0, h) * v[centre]
        + list
            .neighbors(centre)
            .iter()
            .map(|&b| kernel.w((x[centre] - x[b as usize]).norm(), h) * v[b as usize])
            .sum::<f64>();
    println!(
        "  {:<13} h = {h:.3}  support {support:.3}  {:>3} neighbours  ΣWV = {mass:.5}  |M−I| = {:.1e}  \
         max|K−M|/trK = {km:.1e}  (list {t_list:.3} s, M {t_m:.3} s, K {t_k:.3} s)",
        kernel.name(),
        list.count(centre),
        (m[centre] - Matrix3::identity()).amax(),
    );
    Ok(())
}

fn run() -> Result<(), String> {
    let side = parse_side()?;
    let dx = 0.01;
    println!("pdsph-demo: a {side}³ lattice of spacing {dx} m (interior particle in the centre)");
    let x = lattice::cell_centred::<f64, 3>([side; 3], dx, [0.0; 3]);
    let n = x.len();
    let centre = (side / 2) * side * side + (side / 2) * side + side / 2;

    println!("\nNeighbour search, radius 3.015 Δ (peridynamic horizon), gather mode:");
    let r = Radius::Uniform(3.015 * dx);
    let mut reference: Option<NeighborList> = None;
    for &method in SearchMethod::all() {
        if method == SearchMethod::BruteForce && n > 30_000 {
            println!("  brute-force   skipped for {n} particles (O(N²)); the tests compare it");
            continue;
        }
        let mut search = AnySearch::<f64, 3>::new(method);
        let t = Instant::now();
        let list = search
            .find(&x, r, SearchMode::Gather)
            .map_err(|e| e.to_string())?;
        let dt = t.elapsed().as_secs_f64();
        let same = reference.as_ref().is_none_or(|l| *l == list);
        println!(
            "  {:<13} {n} particles, {} pairs ({} at the centre), {dt:.3} s = {:.2e} particles/s{}",
            search.name(),
            list.total_pairs(),
            list.count(centre),
            n as f64 / dt,
            if same { "" } else { "  (DIFFERS)" }
        );
        if !same {
            return Err(format!("{} returned a different list", search.name()));
        }
        reference.get_or_insert(list);
    }
    let t = Instant::now();
    let perm = morton_order(&x).map_err(|e| e.to_string())?;
    println!(
        "  Morton reordering of {n} particles: {:.3} s",
        t.elapsed().as_secs_f64()
    );
    drop(perm);

    println!(
        "\nKernels at h = 1.3 Δ: PD shape tensor K (pd-core, ω = −W′/r) against SPH M (sph-core):"
    );
    let v = vec![dx * dx * dx; n];
    let h = 1.3 * dx;
    kernel_report(CubicSpline, &x, &v, h, centre)?;
    kernel_report(WendlandC2, &x, &v, h, centre)?;
    kernel_report(Gaussian::default(), &x, &v, h, centre)?;
    println!("\nK equals M to round-off (Eq. 48); in the bulk both approach I as h/Δ grows.");
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pdsph-demo: error: {e}");
            ExitCode::from(2)
        }
    }
}
