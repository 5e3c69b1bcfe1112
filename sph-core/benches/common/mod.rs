//! The gas of the `gas_step` benchmark, shared with `examples/gas_order.rs` (which includes this
//! file by path) so that the example measures the benchmark's own state.

use nalgebra::SVector;
use neighbors::{Real, lattice};
use sph_core::gas::{Boundary, GasConfig, GasParticles, GradientForm};

/// Particles per side of the cube.
pub const SIDE: usize = 30;

/// A periodic cube of ideal gas (ρ = 1, e = 2.5, h = 1.2 Δ) with a velocity field of amplitude
/// 0.1 c along the three axes.
pub fn shear_gas<T: Real>() -> GasParticles<T, 3> {
    let dx = 1.0 / SIDE as f64;
    let x = lattice::cell_centred::<T, 3>([SIDE; 3], dx, [0.0; 3]);
    let mut g = GasParticles::uniform(x, dx, 1.0, 2.5, 1.2);
    let c = (1.4f64 * 0.4 * 2.5).sqrt();
    let tau = 2.0 * std::f64::consts::PI;
    for (x, v) in g.x.iter().zip(g.v.iter_mut()) {
        let p = x.map(|c| c.to_f64());
        *v = SVector::<T, 3>::new(
            T::c(0.1 * c * (tau * p[1]).sin()),
            T::c(0.1 * c * (tau * p[2]).sin()),
            T::c(0.1 * c * (tau * p[0]).sin()),
        );
    }
    g
}

/// The benchmark's configuration: periodic on every axis, the given gradients and skin.
pub fn config(gradient: GradientForm, skin: f64) -> GasConfig {
    GasConfig {
        gradient,
        skin,
        boundaries: vec![Boundary::Periodic { lo: 0.0, hi: 1.0 }; 3],
        ..Default::default()
    }
}
