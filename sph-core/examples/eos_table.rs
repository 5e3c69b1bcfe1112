//! Prints the JWL reference states of docs/sph.md: the constant-volume detonation state, the
//! Chapman–Jouguet state and the smallest relative volume with a real sound speed, for TNT, C4
//! and C4 with Table 3's misprinted B.
//!
//! `cargo run --release -p sph-core --example eos_table`

use sph_core::{EquationOfState, Jwl, JwlParams};

fn main() {
    for (name, p) in [
        ("TNT", JwlParams::TNT),
        ("C4", JwlParams::C4),
        (
            "C4, B = 1.38e9 (misprint)",
            JwlParams {
                b: 1.38e9,
                ..JwlParams::C4
            },
        ),
    ] {
        let cj = p.chapman_jouguet();
        let j = Jwl::<f64>::new(p).expect("valid constants");
        let e0 = p.specific_energy();
        println!(
            "{name}: p(rho0, e0) = {:.4} GPa, c(rho0, e0) = {:.1} m/s; CJ p = {:.4} GPa, D = {:.1} m/s, \
             V = {:.4}, rho = {:.1} kg/m3, c = {:.1} m/s; c^2 > 0 for e >= 0 above V = {:.4}",
            j.pressure(p.rho0, e0) / 1e9,
            j.sound_speed2(p.rho0, e0).sqrt(),
            cj.pressure / 1e9,
            cj.velocity,
            cj.relative_volume,
            cj.density,
            j.sound_speed2(cj.density, cj.energy / p.rho0).sqrt(),
            j.min_relative_volume_for_real_sound_speed()
        );
    }
}
