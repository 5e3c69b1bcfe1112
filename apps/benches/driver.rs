//! What a scene pays for the effects it declares, through the driver (issue 7): one explicit
//! step of a 3D block of 30³ = 27,000 particles (Δ = 2 cm, δ = 3.015 Δ), 2 threads unless
//! RAYON_NUM_THREADS says otherwise.
//!
//! - `elastic/driver`: an elastic scene stepped by the driver (step + the guard's NaN scan);
//! - `elastic/solver`: the same solver stepped directly, without the driver: the difference is
//!   all a scene without a gas pays for the driver and the SPH machinery it does not build;
//! - `dp_viscosity/driver`: the same scene with Drucker–Prager plasticity and artificial
//!   viscosity, hitting its fixed base at 1 m/s with a low cohesion so that it yields;
//! - `coupled/soil_blast`: one coupled PD–SPH step of `scenes/soil-blast.toml` as written
//!   (Sec. 5.3 at Δ = 1 mm: 56,352 PD + 208 SPH particles, Drucker–Prager, viscosity, erosion),
//!   the time step from the solids' and the gas's votes as the driver takes it, from the
//!   detonation on (the interphase zone loaded, the gas at GPa).
//!
//! `cargo bench -p pdsph-apps --bench driver`

use constitutive::ConstitutiveModel;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pd_core::PdSolver;
use pdsph_apps::driver;
use pdsph_apps::pd_build::{BuildError, PdCase, PdJob, run_pd};
use pdsph_io::scene::{Scene, SceneSource};
use std::hint::black_box;

fn scene(material: &str, effects: &str) -> Scene {
    let text = format!(
        r#"
schema = 1
name = "bench"
precision = "f64"
dimension = 3
[lattice]
spacing = 0.02
[materials.soil]
{material}
[bodies.block]
material = "soil"
geometry = {{ box = {{ min = [0.0, 0.0, 0.0], max = [0.6, 0.6, 0.6] }} }}
horizon_ratio = 3.015
initial = {{ velocity = [0.0, 0.0, -1.0] }}
{effects}
[boundaries.bottom]
region = {{ box = {{ min = [-inf, -inf, -inf], max = [inf, inf, 0.02] }} }}
condition = "fixed"
[solver.explicit]
[time]
dt = 1e-6
steps = 1000
"#
    );
    Scene::from_source(SceneSource::from_text("bench.toml", &text)).expect("valid scene")
}

const ELASTIC: &str =
    "elastic = { density = 1800.0, youngs_modulus = 98454200.0, poisson_ratio = 0.25 }";
const DP: &str = "drucker_prager = { density = 1800.0, youngs_modulus = 98454200.0, \
     poisson_ratio = 0.25, friction_angle = 0.5, dilation_angle = 0.2, cohesion = 1.0e3, beta = -1.0 }";
const DP_EFFECTS: &str =
    "[effects.plasticity]\n[effects.artificial_viscosity]\nalpha = 1.0\nbeta = 2.0";

fn bench_driver(c: &mut Criterion, group: &str, s: &Scene) {
    let mut sim = driver::build(s, &s.cases[0]).expect("builds");
    let n = sim.len() as u64;
    for _ in 0..20 {
        sim.step(1e-6).unwrap();
    }
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(n));
    g.bench_function("driver", |b| {
        b.iter(|| {
            sim.step(1e-6).unwrap();
            black_box(sim.non_finite());
        })
    });
    g.finish();
}

struct Bare<'a>(&'a mut Criterion);

impl PdJob<f64, 3> for Bare<'_> {
    type Output = ();
    fn run<M: ConstitutiveModel<f64, 3> + 'static>(
        self,
        mut s: PdSolver<f64, 3, M>,
        _case: &PdCase<f64, 3>,
    ) -> Result<(), BuildError> {
        let n = s.body().len() as u64;
        for _ in 0..20 {
            s.step(1e-6).unwrap();
        }
        let mut g = self.0.benchmark_group("elastic");
        g.throughput(Throughput::Elements(n));
        g.bench_function("solver", |b| b.iter(|| s.step(black_box(1e-6)).unwrap()));
        g.finish();
        Ok(())
    }
}

/// The coupled step of the soil blast, the time step chosen as `driver::run` chooses it.
fn bench_coupled(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/soil-blast.toml");
    let s = Scene::load(std::path::Path::new(path)).expect("the soil-blast scene loads");
    let mut sim = driver::build(&s, &s.cases[0]).expect("builds");
    let n = sim.len() as u64;
    let mut step = move || {
        let dt = sim
            .stable_dt()
            .unwrap()
            .iter()
            .map(|v| v.1)
            .fold(f64::INFINITY, f64::min);
        sim.step(dt).unwrap();
        black_box(sim.non_finite());
    };
    // Past the first step, which finds the solid's stable step (an eigenvalue estimate).
    step();
    let mut g = c.benchmark_group("coupled");
    g.throughput(Throughput::Elements(n));
    g.sample_size(10);
    g.bench_function("soil_blast", |b| b.iter(&mut step));
    g.finish();
}

fn driver_cost(c: &mut Criterion) {
    let elastic = scene(ELASTIC, "");
    bench_driver(c, "elastic", &elastic);
    run_pd::<f64, 3, _>(&elastic, &elastic.cases[0], Bare(c)).unwrap();
    bench_driver(c, "dp_viscosity", &scene(DP, DP_EFFECTS));
    bench_coupled(c);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .measurement_time(std::time::Duration::from_secs(8));
    targets = driver_cost
}
criterion_main!(benches);
