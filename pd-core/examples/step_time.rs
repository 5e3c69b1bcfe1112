//! Times explicit steps of a 3D block and reports the peak memory per particle (the criterion
//! benchmark `pd_step` gives the recorded throughput; this gives memory and quick checks).
//!
//! `cargo run --release -p pd-core --example step_time -- [SIDE] [elastic|dp] [f64|f32] [bare|viscosity] [STEPS]`
//!
//! Peak memory is the process's high-water resident set (VmHWM, Linux) after the run, divided
//! by the particle count; it includes the neighbour search used at set-up.

use constitutive::{ConstitutiveModel, DruckerPrager, DruckerPragerParameters, LinearElastic};
use nalgebra::{Matrix3, Vector3};
use neighbors::{CellList, Real, lattice};
use pd_core::{Body, Bonds, Conical, Options, PdSolver, Viscosity};
use std::time::Instant;

fn peak_rss_bytes() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

fn run<T: Real, M: ConstitutiveModel<T, 3>>(
    side: usize,
    model: M,
    viscosity: bool,
    steps: usize,
    dp: bool,
) {
    let dx = 0.01;
    let x = lattice::cell_centred::<T, 3>([side; 3], dx, [0.0; 3]);
    let n = x.len();
    let body = Body::new(
        x,
        vec![T::c(dx * dx * dx); n],
        vec![T::c(1800.0); n],
        vec![T::c(3.015 * dx); n],
    )
    .unwrap();
    let t = Instant::now();
    let bonds = Bonds::build(&body, &Conical, &mut CellList::new()).unwrap();
    let per_particle = bonds.len() as f64 / n as f64;
    println!(
        "{n} particles, {per_particle:.1} bonds each, built in {:.2} s",
        t.elapsed().as_secs_f64()
    );
    let options = Options {
        viscosity: viscosity.then(Viscosity::default),
        ..Options::bare(3)
    };
    let mut s = PdSolver::new(body, bonds, model, options).unwrap();
    s.set_velocity(|_, x| {
        Vector3::new(
            x[1] * T::c(20.0),
            -x[0] * T::c(5.0),
            (x[2] - T::c(0.3)) * T::c(-10.0),
        )
    });
    if dp {
        s.set_prestress(&Matrix3::from_diagonal(&Vector3::new(
            T::c(-1e5),
            T::c(-1e5),
            T::c(-5e6),
        )));
    }
    let dt = s.stable_time_step();
    s.step(dt).unwrap();
    let t = Instant::now();
    for _ in 0..steps {
        s.step(dt).unwrap();
    }
    let per = t.elapsed().as_secs_f64() / steps as f64;
    println!(
        "{:.4} s per step: {:.3e} particle-steps/s, {:.3e} bond-visits/s",
        per,
        n as f64 / per,
        n as f64 * per_particle / per
    );
    if let Some(b) = peak_rss_bytes() {
        println!(
            "peak resident memory {:.1} MiB: {:.0} bytes per particle ({:.1} per bond)",
            b / 1048576.0,
            b / n as f64,
            b / (n as f64 * per_particle)
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let side: usize = arg(1, "59")
        .parse()
        .expect("SIDE: a particle count per edge");
    let model = arg(2, "elastic");
    let precision = arg(3, "f64");
    let viscosity = match arg(4, "viscosity").as_str() {
        "viscosity" => true,
        "bare" => false,
        other => panic!("expected bare or viscosity, got {other}"),
    };
    let steps: usize = arg(5, "20").parse().expect("STEPS: a step count");
    println!("{model}, {precision}, viscosity {viscosity}");
    match (model.as_str(), precision.as_str()) {
        ("elastic", "f64") => run::<f64, _>(
            side,
            LinearElastic::new(1e8, 0.25).unwrap(),
            viscosity,
            steps,
            false,
        ),
        ("elastic", "f32") => run::<f32, _>(
            side,
            LinearElastic::new(1e8, 0.25).unwrap(),
            viscosity,
            steps,
            false,
        ),
        ("dp", "f64") => run::<f64, _>(
            side,
            DruckerPrager::new(DruckerPragerParameters::table1()).unwrap(),
            viscosity,
            steps,
            true,
        ),
        ("dp", "f32") => run::<f32, _>(
            side,
            DruckerPrager::new(DruckerPragerParameters::table1()).unwrap(),
            viscosity,
            steps,
            true,
        ),
        other => panic!("expected elastic|dp and f64|f32, got {other:?}"),
    }
}
