//! `shock-tube [--out DIR] [--n 400,800,1600] [--f32] [--kernel K] [--standard] [--t-end T]`
//!
//! Sod's problem (or any ideal-gas Riemann problem once scene files exist) at several
//! resolutions against the exact solution: writes `profile.csv`, `profile_n{N}.csv`,
//! `exact.csv`, `errors.csv` and `targets.csv` into DIR (default `out/shock-tube`) and prints
//! the verification targets.

use pdsph_apps::cli::Args;
use pdsph_apps::common::Precision;
use pdsph_apps::shock_tube::{ShockTubeConfig, observed_orders, run};
use sph_core::gas::{DensityForm, GradientForm, PressureForm};
use std::process::ExitCode;

const USAGE: &str = "shock-tube [--out DIR] [--n N1,N2,..] [--f32] [--kernel cubic-spline|wendland-c2|gaussian] [--standard] [--mass] [--continuity] [--t-end T]
Sod's shock tube against the exact Riemann solution (defaults: 400,800,1600 particles, f64, cubic spline, corrected gradients).";

fn main() -> ExitCode {
    match main_inner() {
        Ok(pass) => {
            if pass {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("shock-tube: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn main_inner() -> Result<bool, String> {
    let args = Args::parse(
        "shock-tube",
        USAGE,
        &["--n", "--kernel", "--t-end"],
        &["--f32", "--standard", "--mass", "--continuity"],
    )?;
    let mut cfg = ShockTubeConfig::default();
    if let Some(n) = args.list("--n")? {
        cfg.resolutions = n;
    }
    if let Some(k) = args.get("--kernel")? {
        cfg.kernel = k;
    }
    if let Some(t) = args.get("--t-end")? {
        cfg.t_end = t;
    }
    if args.has("--f32") {
        cfg.precision = Precision::F32;
    }
    if args.has("--mass") {
        cfg.solver.form = PressureForm::Mass;
    }
    if args.has("--continuity") {
        cfg.solver.density = DensityForm::Continuity;
    }
    if args.has("--standard") {
        cfg.solver.gradient = GradientForm::Standard;
    }
    let runs = run(&cfg, &args.out).map_err(|e| e.to_string())?;
    println!(
        "shock-tube: {:?}, {:?} kernel, {:?} gradients, {:?}, t = {}",
        cfg.eos, cfg.kernel, cfg.solver.gradient, cfg.precision, cfg.t_end
    );
    println!(
        "{:>6} {:>6} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>9}",
        "n",
        "steps",
        "l1_rho",
        "l1_u",
        "l1_p",
        "p*",
        "u*",
        "shock/Δ",
        "contact/Δ",
        "wall_s",
        "dE/E"
    );
    let mut pass = true;
    for r in &runs {
        let Some(e) = r.exact else { continue };
        println!(
            "{:>6} {:>6} {:>9.3e} {:>9.3e} {:>9.3e} {:>10.5} {:>10.5} {:>9.2} {:>9.2} {:>8.3} {:>9.1e}",
            r.n,
            r.steps,
            e.l1_rho,
            e.l1_u,
            e.l1_p,
            e.p_star,
            e.u_star,
            e.shock_error_spacings,
            e.contact_error_spacings,
            r.wall_s,
            r.energy_drift
        );
        let ok = (e.p_star / e.p_star_exact - 1.0).abs() <= 0.02
            && (e.u_star / e.u_star_exact - 1.0).abs() <= 0.02
            && e.shock_error_spacings <= 2.0
            && e.contact_error_spacings <= 2.0;
        pass &= ok;
    }
    if let Some(e) = runs.first().and_then(|r| r.exact) {
        println!(
            "exact: p* = {:.5}, u* = {:.5}, shock at {:.5}, contact at {:.5}",
            e.p_star_exact, e.u_star_exact, e.shock_x_exact, e.contact_x_exact
        );
    }
    let orders = observed_orders(&runs, |e| e.l1_rho);
    println!("observed L1 order of rho: {orders:.3?}");
    pass &= orders.iter().all(|&o| o >= 0.6);
    println!(
        "targets (p*, u* within 2 %, shock and contact within 2 spacings, order >= 0.6): {}",
        if pass { "met" } else { "NOT met" }
    );
    println!("wrote {}", args.out.display());
    Ok(pass)
}
