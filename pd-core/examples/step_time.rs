//! Times explicit steps of a 3D block (development aid; the criterion benchmark `pd_step` is the
//! recorded figure). `step_time [SIDE] [elastic|dp] [steps]`
use constitutive::{DruckerPrager, DruckerPragerParameters, LinearElastic};
use neighbors::{CellList, lattice};
use pd_core::{Body, Bonds, Conical, Options, PdSolver, Viscosity};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let side: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(59);
    let which = args.get(2).cloned().unwrap_or("elastic".into());
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let dx = 0.01;
    let mut x = lattice::cell_centred::<f64, 3>([side; 3], dx, [0.0; 3]);
    if std::env::var_os("MORTON").is_some() {
        x = neighbors::morton_order(&x).unwrap().apply(&x);
    }
    if std::env::var_os("CELLORD").is_some() {
        x = CellList::new()
            .cell_order(&x, 3.015 * dx)
            .unwrap()
            .apply(&x);
    }
    let n = x.len();
    let body = Body::new(
        x,
        vec![dx * dx * dx; n],
        vec![1800.0; n],
        vec![3.015 * dx; n],
    )
    .unwrap();
    let t = Instant::now();
    let bonds = Bonds::build(&body, &Conical, &mut CellList::new()).unwrap();
    println!(
        "{n} particles, {} bonds, bonds built in {:.2} s",
        bonds.len(),
        t.elapsed().as_secs_f64()
    );
    let opts = if std::env::var_os("BARE").is_some() {
        Options::bare(3)
    } else {
        Options {
            viscosity: Some(Viscosity::default()),
            ..Options::bare(3)
        }
    };
    macro_rules! run {
        ($model:expr) => {{
            let mut s = PdSolver::new(body, bonds, $model, opts).unwrap();
            s.set_velocity(|a, _| nalgebra::Vector3::new(((a % 7) as f64 - 3.0) * 0.1, 0.0, 0.0));
            let dt = s.stable_time_step();
            s.step(dt).unwrap();
            let t = Instant::now();
            for _ in 0..steps {
                s.step(dt).unwrap();
            }
            let per = t.elapsed().as_secs_f64() / steps as f64;
            println!(
                "{which}: {:.4} s per step, {:.3e} particle-steps/s",
                per,
                n as f64 / per
            );
        }};
    }
    if which == "dp" {
        run!(DruckerPrager::<f64>::new(DruckerPragerParameters::table1()).unwrap());
    } else {
        run!(LinearElastic::<f64>::new(1e8, 0.25).unwrap());
    }
}
