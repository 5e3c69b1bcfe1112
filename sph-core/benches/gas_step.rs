//! One SPH gas step in 3D at about 60 neighbours per particle (h = 1.2 Δ with the cubic
//! spline: 56 neighbours within 2h on the lattice), neighbour maintenance included, 2 threads.
//!
//! A periodic cube of ideal gas (ρ = 1, e = 2.5) with a velocity field of amplitude 0.1 c, so
//! that particles move and lists go stale. Variants: f64 with corrected gradients (the
//! default), the Verlet skin off (a rebuild every step), the density floor off, standard
//! gradients, and f32.
//! Throughput is in particle-steps; the pair interactions per step are printed at set-up.
//!
//! `cargo bench -p sph-core --bench gas_step`; figures in docs/benchmarks.md.

mod common;

use common::{config, shear_gas};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neighbors::Real;
use sph_core::gas::{GasConfig, GasSolver, GradientForm};
use sph_core::{CubicSpline, IdealGas};
use std::time::Duration;

fn bench_variant<T: Real>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    cfg: GasConfig,
) {
    let mut s = GasSolver::new(
        CubicSpline,
        IdealGas::<T>::new(1.4).unwrap(),
        shear_gas::<T>(),
        cfg,
    )
    .unwrap();
    // Settle the step size and the lists.
    for _ in 0..5 {
        s.step().unwrap();
    }
    let n = s.particles().len();
    let before = s.diagnostics();
    let probe = 20;
    for _ in 0..probe {
        s.step().unwrap();
    }
    let after = s.diagnostics();
    let mut within = 0usize;
    {
        let st = s.particles();
        for i in 0..n {
            for &j in s.neighbors_of(i) {
                let j = j as usize;
                if j < n {
                    let r = (st.x[i] - st.x[j]).norm();
                    if r < T::c(2.0) * st.h[i].max(st.h[j]) {
                        within += 1;
                    }
                }
            }
        }
    }
    eprintln!(
        "gas_step_3d/{name}: {n} particles, {:.1} list entries and ≈ {:.1} pairs within the support per particle (ghost pairs not counted in the latter), {:.2} rebuilds per step",
        after.pairs as f64 / n as f64,
        within as f64 / n as f64,
        (after.rebuilds - before.rebuilds) as f64 / probe as f64
    );
    c.throughput(Throughput::Elements(n as u64));
    c.bench_function(BenchmarkId::new(name, n), |b| b.iter(|| s.step().unwrap()));
}

fn gas_step(c: &mut Criterion) {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build_global();
    let mut g = c.benchmark_group("gas_step_3d");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    bench_variant::<f64>(
        &mut g,
        "f64-corrected",
        config(GradientForm::Corrected, 0.15),
    );
    bench_variant::<f64>(
        &mut g,
        "f64-corrected-no-skin",
        config(GradientForm::Corrected, 0.0),
    );
    // The continuity density floor (on by default) costs a kernel value per pair; here, in a
    // gas near its lattice density, it never binds, so this is its price alone.
    bench_variant::<f64>(
        &mut g,
        "f64-corrected-no-floor",
        GasConfig {
            density_floor: 0.0,
            ..config(GradientForm::Corrected, 0.15)
        },
    );
    bench_variant::<f64>(&mut g, "f64-standard", config(GradientForm::Standard, 0.15));
    bench_variant::<f32>(
        &mut g,
        "f32-corrected",
        config(GradientForm::Corrected, 0.15),
    );
    g.finish();
}

criterion_group!(benches, gas_step);
criterion_main!(benches);
