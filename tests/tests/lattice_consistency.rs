//! Kernel consistency on a regular lattice, as a function of h/Δ.
//!
//! At an interior particle of a cubic (square) lattice of spacing Δ, with V = Δ^D:
//! - Σ_B ∇_A W_AB V_B = 0 exactly by the lattice's point symmetry, so only round-off remains;
//! - Σ_B W_AB V_B (the self term included) is a lattice quadrature of ∫W dV = 1 (minus the
//!   Gaussian's truncated mass);
//! - M_A (= K_A, checked on random clouds in `kernel_equivalence`) is a lattice quadrature of
//!   ∫ ω ξ⊗ξ dV = I.
//!
//! The quadrature errors are what the table printed by this test reports (run with
//! `--nocapture`; recorded in docs/kernels.md). For the Gaussian the integrals are those of the
//! truncated kernel: 1 − deficit(D) for the mass and (1 − deficit(D + 2)) I for K (see
//! `Gaussian::truncation_deficit`).
//!
//! The values of h/Δ are chosen so that no lattice distance falls on a support radius (2h for
//! the splines, 3h for the Gaussian): a discontinuous kernel (the truncated Gaussian) whose
//! cut-off passes through lattice points includes those points or not by round-off, which
//! breaks the lattice symmetry (measured at h/Δ = 2: |Σ∇W V| / Σ|∇W V| = 4.8e-5 in f64).
//!
//! Asserted: the symmetric cancellation to round-off; that every error falls from the
//! coarsest to the finest h/Δ; and that at h/Δ = 2.1 every kernel integrates to 1 and gives
//! K = I within 0.2 % (a requirement on a usable kernel at that resolution, not a fit to the
//! output).

use nalgebra::SVector;
use neighbors::{BruteForce, Dim, DimOps, NeighborSearch, Radius, Real, SearchMode, lattice};
use pdsph_tests::max_abs;
use sph_core::{CubicSpline, Gaussian, Kernel, WendlandC2, correction_matrices};

const H_OVER_DX: [f64; 4] = [1.1, 1.3, 1.6, 2.1];

struct Row {
    kernel: &'static str,
    dim: usize,
    precision: &'static str,
    h_over_dx: f64,
    neighbours: usize,
    mass_error: f64,
    k_error: f64,
    grad_sum: f64,
    grad_scale: f64,
}

fn measure<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: K,
    h_over_dx: f64,
    deficit: f64,
    second_moment_deficit: f64,
) -> Row
where
    Dim<D>: DimOps<D>,
{
    let dx = 0.1;
    let h = h_over_dx * dx;
    let reach = (kernel.support_factor().to_f64() * h_over_dx).ceil() as usize + 1;
    let side = 2 * reach + 1;
    let x = lattice::cell_centred::<T, D>([side; D], dx, [0.0; D]);
    let n = x.len();
    let centre = (0..D).fold(0, |acc, _| acc * side + reach);
    let v = vec![T::c(dx.powi(D as i32)); n];
    let hs = vec![T::c(h); n];
    let support = kernel.support_radius(T::c(h));
    let list = BruteForce::new()
        .find(&x, Radius::Uniform(support), SearchMode::Gather)
        .unwrap();
    let m = correction_matrices(&kernel, &x, &v, &hs, &list).unwrap();

    let xa = x[centre];
    let mut mass = kernel.w(T::zero(), T::c(h)).to_f64() * v[centre].to_f64();
    let mut grad = SVector::<T, D>::zeros();
    let mut grad_scale = 0.0;
    for &b in list.neighbors(centre) {
        let b = b as usize;
        let r = (xa - x[b]).norm();
        mass += kernel.w(r, T::c(h)).to_f64() * v[b].to_f64();
        let g = kernel.grad_w(&(xa - x[b]), T::c(h)) * v[b];
        grad += g;
        grad_scale += g.norm().to_f64();
    }
    Row {
        kernel: kernel.name(),
        dim: D,
        precision: T::NAME,
        h_over_dx,
        neighbours: list.count(centre),
        mass_error: (mass - (1.0 - deficit)).abs(),
        k_error: max_abs(
            &(m[centre]
                - nalgebra::SMatrix::<T, D, D>::identity() * T::c(1.0 - second_moment_deficit)),
        ),
        grad_sum: grad.norm().to_f64(),
        grad_scale,
    }
}

fn rows<T: Real, const D: usize>() -> Vec<Row>
where
    Dim<D>: DimOps<D>,
{
    let g = Gaussian::default();
    let mut out = Vec::new();
    for q in H_OVER_DX {
        out.push(measure::<T, D, _>(CubicSpline, q, 0.0, 0.0));
        out.push(measure::<T, D, _>(WendlandC2, q, 0.0, 0.0));
        out.push(measure::<T, D, _>(
            g,
            q,
            g.truncation_deficit(D),
            g.truncation_deficit(D + 2),
        ));
    }
    out
}

#[test]
fn lattice_sums_approach_their_integrals() {
    let mut all = Vec::new();
    all.extend(rows::<f32, 2>());
    all.extend(rows::<f64, 2>());
    all.extend(rows::<f32, 3>());
    all.extend(rows::<f64, 3>());
    println!("| kernel | D | T | h/Δ | neighbours | |ΣWV − 1| | max|K − I| | |Σ∇W V| / Σ|∇W V| |");
    println!("|---|---|---|---|---|---|---|---|");
    for r in &all {
        println!(
            "| {} | {} | {} | {:.1} | {} | {:.1e} | {:.1e} | {:.1e} |",
            r.kernel,
            r.dim,
            r.precision,
            r.h_over_dx,
            r.neighbours,
            r.mass_error,
            r.k_error,
            r.grad_sum / r.grad_scale
        );
    }
    for r in &all {
        let eps = if r.precision == "f32" {
            f32::EPSILON as f64
        } else {
            f64::EPSILON
        };
        // Symmetric cancellation: only round-off of a sum of `neighbours` terms remains.
        assert!(
            r.grad_sum <= 4.0 * r.neighbours as f64 * eps * r.grad_scale,
            "{} {}D {}: Σ∇W V = {:e}",
            r.kernel,
            r.dim,
            r.precision,
            r.grad_sum
        );
    }
    let round = |p: &str| if p == "f32" { 1e-5 } else { 1e-12 };
    for coarse in all.iter().filter(|r| r.h_over_dx == H_OVER_DX[0]) {
        let fine = all
            .iter()
            .find(|r| {
                r.h_over_dx == H_OVER_DX[3]
                    && r.kernel == coarse.kernel
                    && r.dim == coarse.dim
                    && r.precision == coarse.precision
            })
            .unwrap();
        let what = format!("{} {}D {}", fine.kernel, fine.dim, fine.precision);
        assert!(
            fine.mass_error < coarse.mass_error,
            "{what}: mass error does not fall"
        );
        assert!(
            fine.k_error < coarse.k_error,
            "{what}: K error does not fall"
        );
        assert!(
            fine.mass_error <= 2e-3 + round(fine.precision),
            "{what}: mass {:e}",
            fine.mass_error
        );
        assert!(
            fine.k_error <= 2e-3 + round(fine.precision),
            "{what}: K {:e}",
            fine.k_error
        );
    }
}
