//! Checkpoint and restart of the gas solver: a JWL ball expanding into vacuum (adaptive h,
//! Verlet-skin rebuilds, corrected gradients) stopped halfway, saved and continued in a fresh
//! solver ends bitwise identical to the run that never stopped; and a 2D periodic shear layer
//! with ghosts, which exercises the ghost rebuild.

use nalgebra::{SVector, Vector3};
use neighbors::{Real, lattice};
use sph_core::gas::{Boundary, GasConfig, GasParticles, GasSolver};
use sph_core::{CubicSpline, IdealGas, Jwl, JwlParams};

fn bits<T: Real, const D: usize>(v: &[SVector<T, D>]) -> Vec<u64> {
    v.iter()
        .flat_map(|x| x.iter().map(|c| c.to_f64().to_bits()))
        .collect()
}

#[test]
fn gas_ball_restart_is_bitwise_identical() {
    let make = || {
        let x: Vec<Vector3<f64>> = lattice::cell_centred::<f64, 3>([9; 3], 0.01, [-0.045; 3])
            .into_iter()
            .filter(|p| p.norm() <= 0.045)
            .collect();
        let gas = GasParticles::uniform(x, 0.01, 1630.0, 4.29e6, 1.2);
        GasSolver::new(
            CubicSpline,
            Jwl::new(JwlParams::TNT).unwrap(),
            gas,
            GasConfig::default(),
        )
        .unwrap()
    };
    let mut straight = make();
    for _ in 0..80 {
        straight.step().unwrap();
    }
    let mut first = make();
    for _ in 0..40 {
        first.step().unwrap();
    }
    let mut saved = Vec::new();
    first.save_state(&mut saved);
    let mut resumed = make();
    let mut input = saved.as_slice();
    resumed.restore_state(&mut input).unwrap();
    assert!(input.is_empty());
    for _ in 0..40 {
        resumed.step().unwrap();
    }
    let (a, b) = (straight.particles(), resumed.particles());
    assert_eq!(bits(&a.x), bits(&b.x));
    assert_eq!(bits(&a.v), bits(&b.v));
    assert!(
        a.e.iter()
            .zip(&b.e)
            .all(|(p, q)| p.to_bits() == q.to_bits())
    );
    assert_eq!(straight.time().to_bits(), resumed.time().to_bits());
    let d = straight.diagnostics();
    println!(
        "gas ball: {} rebuilds in 80 steps, checkpoint {} bytes",
        d.rebuilds,
        saved.len()
    );
}

#[test]
fn periodic_gas_restart_is_bitwise_identical() {
    let make = || {
        let x = lattice::cell_centred::<f64, 2>([16, 16], 0.1, [0.0; 2]);
        let mut gas = GasParticles::uniform(x, 0.1, 1.0, 2.5, 1.3);
        for (v, x) in gas.v.iter_mut().zip(&gas.x) {
            v[0] = if x[1] < 0.8 { 0.5 } else { -0.5 };
            v[1] = 0.05 * (std::f64::consts::TAU * x[0] / 1.6).sin();
        }
        let cfg = GasConfig {
            boundaries: vec![Boundary::Periodic { lo: 0.0, hi: 1.6 }; 2],
            ..Default::default()
        };
        GasSolver::new(CubicSpline, IdealGas::new(1.4).unwrap(), gas, cfg).unwrap()
    };
    let mut straight = make();
    for _ in 0..60 {
        straight.step().unwrap();
    }
    let mut first = make();
    for _ in 0..30 {
        first.step().unwrap();
    }
    let mut saved = Vec::new();
    first.save_state(&mut saved);
    let mut resumed = make();
    resumed.restore_state(&mut saved.as_slice()).unwrap();
    for _ in 0..30 {
        resumed.step().unwrap();
    }
    assert_eq!(bits(&straight.particles().x), bits(&resumed.particles().x));
    assert_eq!(bits(&straight.particles().v), bits(&resumed.particles().v));
    // A 3D checkpoint is refused by a 2D solver.
    let mut ball = Vec::new();
    let x: Vec<Vector3<f64>> = lattice::cell_centred::<f64, 3>([3; 3], 0.01, [0.0; 3]);
    let g = GasSolver::new(
        CubicSpline,
        IdealGas::new(1.4).unwrap(),
        GasParticles::uniform(x, 0.01, 1.0, 1.0, 1.3),
        GasConfig::default(),
    )
    .unwrap();
    g.save_state(&mut ball);
    let e = make().restore_state(&mut ball.as_slice()).unwrap_err();
    assert!(e.to_string().contains("checkpoint"), "{e}");
}
