//! Instruction counts per update, for profiling under `valgrind --tool=callgrind` (repeatable
//! on a busy machine, unlike timings):
//! `valgrind --tool=callgrind target/release/examples/update_cost [plastic|elastic|dp-elastic] [N]`

use constitutive::driver::drive;
use constitutive::{
    Branch, ConstitutiveModel, DruckerPrager, DruckerPragerParameters, LinearElastic,
    StepKinematics,
};
use nalgebra::Matrix3;
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let which = args.next().unwrap_or_else(|| "plastic".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let dp = DruckerPrager::<f64>::new(DruckerPragerParameters::table1()).unwrap();
    let el = LinearElastic::<f64>::new(98_454_200.0, 0.25).unwrap();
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
    };
    let h = drive(
        &dp,
        ConstitutiveModel::<f64, 3>::initial_state(&dp),
        2000,
        path,
    )
    .unwrap();
    let k = (0..2000)
        .find(|&k| h.branches[k + 1] == Branch::Plastic)
        .unwrap()
        + 10;
    let state = h.states[k];
    let step = StepKinematics::new(h.grad_u[k], h.grad_u[k + 1] - h.grad_u[k]);
    let mut acc = 0.0;
    match which.as_str() {
        "plastic" => {
            for _ in 0..n {
                let up =
                    ConstitutiveModel::<f64, 3>::update(&dp, black_box(&state), black_box(&step))
                        .unwrap();
                acc += up.state.stress[(0, 0)];
            }
        }
        "dp-elastic" => {
            let s = dp.state_with_stress(&(Matrix3::identity() * -1e5));
            let small = StepKinematics::new(Matrix3::zeros(), step.grad_du * 0.01);
            for _ in 0..n {
                let up = ConstitutiveModel::<f64, 3>::update(&dp, black_box(&s), black_box(&small))
                    .unwrap();
                acc += up.state.stress[(0, 0)];
            }
        }
        _ => {
            let s = ConstitutiveModel::<f64, 3>::prestressed(&el, &(Matrix3::identity() * -1e5));
            let small = StepKinematics::new(Matrix3::zeros(), step.grad_du * 0.01);
            for _ in 0..n {
                let up = ConstitutiveModel::<f64, 3>::update(&el, black_box(&s), black_box(&small))
                    .unwrap();
                acc += up.state.stress[(0, 0)];
            }
        }
    }
    println!("{which}: {n} updates, checksum {acc:e}");
}
