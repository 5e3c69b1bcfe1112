//! `gas-ball [--out DIR] [--steps N] [--spacing DX] [--radius R] [--f32] [--standard]`
//!
//! A sphere of TNT products expanding into vacuum with the JWL and the ideal-gas (γ = 1.4)
//! equations of state: energy and momentum histories (`energies_jwl.csv`,
//! `energies_ideal-gas.csv`) and the front's sphericity (`front.csv`) in DIR (default
//! `out/gas-ball`).

use pdsph_apps::cli::Args;
use pdsph_apps::common::Precision;
use pdsph_apps::gas_ball::{GasBallConfig, run};
use sph_core::gas::GradientForm;
use std::process::ExitCode;

const USAGE: &str = "gas-ball [--out DIR] [--steps N] [--spacing DX] [--radius R] [--f32] [--standard]
A sphere of TNT products expanding into vacuum (defaults: R = 0.05 m, spacing 5 mm, 10^4 steps, JWL and ideal gas).";

fn main() -> ExitCode {
    match main_inner() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("gas-ball: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn main_inner() -> Result<bool, String> {
    let args = Args::parse(
        "gas-ball",
        USAGE,
        &["--steps", "--spacing", "--radius"],
        &["--f32", "--standard"],
    )?;
    let mut cfg = GasBallConfig::default();
    if let Some(n) = args.get("--steps")? {
        cfg.steps = n;
    }
    if let Some(v) = args.get("--spacing")? {
        cfg.spacing = v;
    }
    if let Some(v) = args.get("--radius")? {
        cfg.radius = v;
    }
    if args.has("--f32") {
        cfg.precision = Precision::F32;
    }
    if args.has("--standard") {
        cfg.solver.gradient = GradientForm::Standard;
    }
    let runs = run(&cfg, &args.out).map_err(|e| e.to_string())?;
    let mut pass = true;
    for r in &runs {
        let f = r.front;
        println!(
            "{:<9} n = {} steps = {} t_end = {:.3e} s: max |dE/E| = {:.2e}, max |P|/Σm|v| = {:.1e}, \
             min rho = {:.2e}, min e = {:.2e}, front R = {:.3} m spread {:.2} Δ0 = {:.2} current spacings, \
             wall {:.1} s ({:.2e} particle-steps/s)",
            r.eos,
            r.n,
            cfg.steps,
            r.end_time,
            r.max_energy_drift,
            r.max_momentum_relative,
            r.min_rho,
            r.min_e,
            f.mean_radius,
            f.spread_initial_spacings,
            f.spread_current_spacings,
            r.wall_s,
            r.particle_steps_per_s
        );
        if let (Some(first), Some(last)) = (r.history.first(), r.history.last()) {
            println!(
                "          kinetic energy at the end: {:.1} % of the total (internal {:.1} %)",
                100.0 * last.kinetic / first.total,
                100.0 * last.internal / first.total
            );
        }
        if let Some(e) = r.front_early {
            println!(
                "          front when its radius had doubled: R = {:.3} m, spread {:.2} Δ0 = {:.2} current spacings",
                e.mean_radius, e.spread_initial_spacings, e.spread_current_spacings
            );
        }
        // Round-off of the momentum sums: ~1e-15 in f64, ~1e-8 in f32 (ε = 1.2e-7).
        let round_off = match cfg.precision {
            Precision::F64 => 1e-10,
            Precision::F32 => 1e-5,
        };
        pass &= r.max_energy_drift <= 5e-3
            && r.max_momentum_relative < round_off
            && f.spread_current_spacings <= 2.0
            && r.min_rho > 0.0
            && r.min_e >= 0.0;
    }
    println!(
        "targets (energy within 0.5 %, momentum at round-off, front spread <= 2 current spacings): {}",
        if pass { "met" } else { "NOT met" }
    );
    println!("wrote {}", args.out.display());
    Ok(pass)
}
