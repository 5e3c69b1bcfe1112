//! Nanoseconds per material-point update in 3D, elastic and plastic Drucker–Prager branches,
//! f64 and f32, including the Hughes–Winget kinematics (G, γ, Q from ∇u and ∇Δu), as a solver
//! calls it. Run with `cargo bench -p constitutive --bench material_update`.

use constitutive::driver::drive;
use constitutive::{
    Branch, ConstitutiveModel, DruckerPrager, DruckerPragerParameters, LinearElastic,
    StepKinematics,
};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Matrix3;
use neighbors::Real;
use std::hint::black_box;

const N: usize = 1024;

/// N steps of a plastic shear-compression path: (committed state, step) pairs that all yield.
fn plastic_cases<T: Real>(
    dp: &DruckerPrager<T>,
) -> Vec<(constitutive::DruckerPragerState<T>, StepKinematics<T, 3>)> {
    let path = |k: usize| {
        let t = k as f64 * 1e-5;
        Matrix3::new(
            -0.3 * t,
            t,
            0.0,
            0.2 * t,
            0.1 * t,
            0.05 * t,
            0.0,
            0.0,
            0.1 * t,
        )
        .map(T::c)
    };
    let h = drive(
        dp,
        ConstitutiveModel::<T, 3>::initial_state(dp),
        3 * N,
        path,
    )
    .unwrap();
    let cases: Vec<_> = (0..3 * N)
        .filter(|&k| h.branches[k + 1] == Branch::Plastic)
        .map(|k| {
            (
                h.states[k],
                StepKinematics::new(h.grad_u[k], h.grad_u[k + 1] - h.grad_u[k]),
            )
        })
        .take(N)
        .collect();
    assert_eq!(cases.len(), N, "the path must yield for N steps");
    cases
}

fn bench_precision<T: Real>(c: &mut Criterion) {
    let mut g = c.benchmark_group(format!("material_update_3d_{}", T::NAME));
    g.throughput(Throughput::Elements(N as u64));
    let dp = DruckerPrager::<T>::new(DruckerPragerParameters::table1()).unwrap();
    let el = LinearElastic::<T>::new(98_454_200.0, 0.25).unwrap();

    let plastic = plastic_cases(&dp);
    g.bench_function(BenchmarkId::new("drucker-prager-plastic", N), |b| {
        b.iter(|| {
            for (s, k) in &plastic {
                black_box(
                    ConstitutiveModel::<T, 3>::update(&dp, black_box(s), black_box(k)).unwrap(),
                );
            }
        })
    });

    // Small increments from a confined state: the elastic branch of the same model.
    let elastic: Vec<_> = plastic
        .iter()
        .map(|(_, k)| {
            (
                dp.state_with_stress(&(Matrix3::identity() * T::c(-1e5))),
                StepKinematics::new(Matrix3::zeros(), k.grad_du * T::c(0.01)),
            )
        })
        .collect();
    assert!(elastic.iter().all(
        |(s, k)| ConstitutiveModel::<T, 3>::update(&dp, s, k).unwrap().branch == Branch::Elastic
    ));
    g.bench_function(BenchmarkId::new("drucker-prager-elastic-branch", N), |b| {
        b.iter(|| {
            for (s, k) in &elastic {
                black_box(
                    ConstitutiveModel::<T, 3>::update(&dp, black_box(s), black_box(k)).unwrap(),
                );
            }
        })
    });

    let el_cases: Vec<_> = elastic
        .iter()
        .map(|(s, k)| (ConstitutiveModel::<T, 3>::prestressed(&el, &s.stress), *k))
        .collect();
    g.bench_function(BenchmarkId::new("linear-elastic", N), |b| {
        b.iter(|| {
            for (s, k) in &el_cases {
                black_box(
                    ConstitutiveModel::<T, 3>::update(&el, black_box(s), black_box(k)).unwrap(),
                );
            }
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_precision::<f64>(c);
    bench_precision::<f32>(c);
}

criterion_group!(material, benches);
criterion_main!(material);
