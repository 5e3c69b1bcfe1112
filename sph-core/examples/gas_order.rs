//! What the particles' positions and their numbering cost the gas step (issue 6).
//!
//! The gas of the `gas_step` benchmark (27,000 particles on a periodic lattice with a shear
//! flow, f64, corrected gradients, 2 threads) is advanced `EVOLVE` steps; then solvers built
//! from that state and from the lattice are stepped in turn, `STEPS` steps each per round, so
//! that they meet the same host speed (the host's speed changes within minutes, see
//! docs/benchmarks.md). Printed: each solver's median ms per step and the median over rounds of
//! its ratio to the evolved solver.
//!
//! ```text
//! cargo run --release -p sph-core --example gas_order -- [EVOLVE=600] [ROUNDS=15] [STEPS=7]
//! ```
#[path = "../benches/common/mod.rs"]
mod common;

use common::{config, shear_gas};
use neighbors::morton_order;
use sph_core::gas::{GasParticles, GasSolver, GradientForm};
use sph_core::{CubicSpline, IdealGas};
use std::time::Instant;

/// Particle k of the result is particle `src[k]` of `p`.
fn renumbered(p: &GasParticles<f64, 3>, src: &[u32]) -> GasParticles<f64, 3> {
    let mut q = p.clone();
    for (k, &i) in src.iter().enumerate() {
        let i = i as usize;
        (q.x[k], q.v[k], q.m[k]) = (p.x[i], p.v[i], p.m[i]);
        (q.rho[k], q.e[k], q.h[k]) = (p.rho[i], p.e[i], p.h[i]);
    }
    q
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

type Solver = GasSolver<f64, 3, CubicSpline, IdealGas<f64>>;

fn main() {
    let arg = |k: usize, default: usize| {
        std::env::args()
            .nth(k)
            .map_or(default, |a| a.parse().expect("a whole number"))
    };
    let (evolve, rounds, steps) = (arg(1, 600), arg(2, 15), arg(3, 7));
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build_global()
        .expect("the first thread pool");
    let cfg = config(GradientForm::Corrected, 0.15);
    let new = |g: GasParticles<f64, 3>| -> Solver {
        GasSolver::new(CubicSpline, IdealGas::new(1.4).unwrap(), g, cfg.clone()).unwrap()
    };
    let mut evolved = new(shear_gas());
    for _ in 0..evolve {
        evolved.step().unwrap();
    }
    let p = evolved.particles().clone();
    let fresh = shear_gas::<f64>();
    let identity: Vec<u32> = (0..p.len() as u32).collect();
    let morton = morton_order(&p.x).unwrap();
    let mut x_evolved = fresh.clone();
    x_evolved.x = p.x.clone();
    let mut x_fresh = p.clone();
    x_fresh.x = fresh.x.clone();
    let mut solvers: Vec<(&str, Solver)> = vec![
        ("evolved", evolved),
        ("rebuilt from it", new(renumbered(&p, &identity))),
        (
            "rebuilt, Morton order",
            new(renumbered(&p, morton.source())),
        ),
        ("evolved x, fresh v rho e h", new(x_evolved)),
        ("fresh x, evolved v rho e h", new(x_fresh)),
        ("fresh (the lattice)", new(fresh)),
    ];
    let mut ms = vec![Vec::new(); solvers.len()];
    for _ in 0..rounds {
        for ((_, s), t) in solvers.iter_mut().zip(&mut ms) {
            let t0 = Instant::now();
            for _ in 0..steps {
                s.step().unwrap();
            }
            t.push(t0.elapsed().as_secs_f64() / steps as f64 * 1e3);
        }
    }
    println!("after {evolve} steps; {rounds} rounds of {steps} steps each");
    for ((name, _), t) in solvers.iter().zip(&ms) {
        let ratio: Vec<f64> = t.iter().zip(&ms[0]).map(|(a, b)| a / b).collect();
        println!(
            "{name:>28}: median {:6.2} ms per step, ratio to the evolved gas {:.3}",
            median(t),
            median(&ratio)
        );
    }
}
