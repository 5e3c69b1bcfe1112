//! The harness of `tools/dual-bench`: the gas step of issue 6's benchmark
//! (`gas_step_3d/f64-corrected/27000`, see sph-core/benches/gas_step.rs) by two builds of
//! sph-core in one process — a reference revision's (`sph_core_ref`) and the working tree's —
//! alternated every few steps on two solvers started from the same state, so that both meet the
//! same minutes of a host whose speed changes by 2× within seconds.
//!
//! `harness ROUNDS STEPS VARIANT`: each round times STEPS steps of each solver (the order
//! swapped every round) and the report gives the medians and the median of the per-round
//! ratios candidate / reference with its quartiles.

use std::time::Instant;

/// The benchmark's gas (a periodic cube of 30³ particles, h = 1.2 Δ, a velocity field of
/// amplitude 0.1 c) with one crate's solver, settled by five steps.
macro_rules! solver {
    ($sph:ident, $nb:ident, $variant:expr) => {{
        use $nb::lattice;
        use $sph::gas::{Boundary, GasConfig, GasParticles, GasSolver, GradientForm};
        use $sph::{CubicSpline, IdealGas};
        const SIDE: usize = 30;
        let dx = 1.0 / SIDE as f64;
        let x = lattice::cell_centred::<f64, 3>([SIDE; 3], dx, [0.0; 3]);
        let mut g = GasParticles::uniform(x, dx, 1.0, 2.5, 1.2);
        let c = (1.4f64 * 0.4 * 2.5).sqrt();
        let tau = 2.0 * std::f64::consts::PI;
        for (x, v) in g.x.iter().zip(g.v.iter_mut()) {
            *v = nalgebra::Vector3::new(
                0.1 * c * (tau * x[1]).sin(),
                0.1 * c * (tau * x[2]).sin(),
                0.1 * c * (tau * x[0]).sin(),
            );
        }
        let (gradient, skin) = match $variant {
            "f64-corrected" => (GradientForm::Corrected, 0.15),
            "f64-corrected-no-skin" => (GradientForm::Corrected, 0.0),
            "f64-standard" => (GradientForm::Standard, 0.15),
            other => panic!(
                "unknown variant {other}: f64-corrected, f64-corrected-no-skin or f64-standard"
            ),
        };
        let cfg = GasConfig {
            gradient,
            skin,
            boundaries: vec![Boundary::Periodic { lo: 0.0, hi: 1.0 }; 3],
            ..Default::default()
        };
        let mut s =
            GasSolver::new(CubicSpline, IdealGas::<f64>::new(1.4).unwrap(), g, cfg).unwrap();
        for _ in 0..5 {
            s.step().unwrap();
        }
        s
    }};
}

/// Milliseconds per step of `steps` steps.
fn time(steps: usize, mut step: impl FnMut()) -> f64 {
    let t = Instant::now();
    for _ in 0..steps {
        step();
    }
    t.elapsed().as_secs_f64() / steps as f64 * 1e3
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build_global();
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args.get(1).map_or(300, |a| a.parse().expect("ROUNDS"));
    let steps: usize = args.get(2).map_or(5, |a| a.parse().expect("STEPS"));
    let variant = args.get(3).map_or("f64-corrected", String::as_str);
    let mut r = solver!(sph_core_ref, neighbors_ref, variant);
    let mut c = solver!(sph_core, neighbors, variant);
    let (mut tr, mut tc) = (Vec::new(), Vec::new());
    for k in 0..rounds {
        if k % 2 == 0 {
            tr.push(time(steps, || {
                r.step().unwrap();
            }));
            tc.push(time(steps, || {
                c.step().unwrap();
            }));
        } else {
            tc.push(time(steps, || {
                c.step().unwrap();
            }));
            tr.push(time(steps, || {
                r.step().unwrap();
            }));
        }
    }
    let mut q: Vec<f64> = tr.iter().zip(&tc).map(|(a, b)| b / a).collect();
    q.sort_by(f64::total_cmp);
    let n = q.len();
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "{variant}: {rounds} rounds of {steps} steps: reference median {:.3} ms (min {:.3}), \
         candidate median {:.3} ms (min {:.3}); ratio candidate / reference: median {:.4} \
         (quartiles {:.4} … {:.4})",
        median(tr.clone()),
        min(&tr),
        median(tc.clone()),
        min(&tc),
        q[n / 2],
        q[n / 4],
        q[3 * n / 4],
    );
}
