//! `tnt-slab [--out DIR] [--n PARTICLES] [--t-end T] [--f32] [--standard] [--mass]`
//!
//! The 0.1 m TNT slab (JWL): constant-volume detonation and a programmed burn at 6,930 m/s,
//! probe pressure histories (`probes_constant_volume.csv`, `probes_programmed_burn.csv`) and
//! peaks against the CJ pressure (`peaks.csv`) in DIR (default `out/tnt-slab`).

use pdsph_apps::cli::Args;
use pdsph_apps::common::Precision;
use pdsph_apps::tnt_slab::{Detonation, TntSlabConfig, run};
use sph_core::gas::{GradientForm, PressureForm};
use std::process::ExitCode;

const USAGE: &str = "tnt-slab [--out DIR] [--n PARTICLES] [--t-end T] [--f32] [--standard] [--mass]
The 0.1 m TNT slab: constant-volume detonation and programmed burn (default 2,000 particles, 20 us).";

fn main() -> ExitCode {
    match main_inner() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("tnt-slab: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn main_inner() -> Result<bool, String> {
    let args = Args::parse(
        "tnt-slab",
        USAGE,
        &["--n", "--t-end"],
        &["--f32", "--standard", "--mass"],
    )?;
    let mut cfg = TntSlabConfig::default();
    if let Some(n) = args.get("--n")? {
        cfg.particles = n;
    }
    if let Some(t) = args.get("--t-end")? {
        cfg.t_end = t;
    }
    if args.has("--f32") {
        cfg.precision = Precision::F32;
    }
    if args.has("--standard") {
        cfg.solver.gradient = GradientForm::Standard;
    }
    if args.has("--mass") {
        cfg.solver.form = PressureForm::Mass;
    }
    let runs = run(&cfg, &args.out).map_err(|e| e.to_string())?;
    let cj = cfg.jwl.chapman_jouguet();
    println!(
        "tnt-slab: {} particles, CJ state from the JWL constants: {:.2} GPa at {:.0} m/s",
        cfg.particles,
        cj.pressure / 1e9,
        cj.velocity
    );
    let mut pass = true;
    for r in &runs {
        let peaks: Vec<String> = cfg
            .probes
            .iter()
            .zip(&r.peaks)
            .zip(&r.peak_times)
            .map(|((x, p), t)| format!("x = {x} m: {:.2} GPa at {:.2} us", p / 1e9, t * 1e6))
            .collect();
        println!(
            "{:?}: {} steps, wall {:.2} s, energy drift {:.1e}, max particle pressure {:.2} GPa\n  probe peaks: {}",
            r.mode,
            r.steps,
            r.wall_s,
            r.energy_drift,
            r.max_particle_pressure / 1e9,
            peaks.join("; ")
        );
        if r.mode == Detonation::ProgrammedBurn {
            let ok = r
                .peaks
                .iter()
                .all(|p| (p / cj.pressure - 1.0).abs() <= 0.10);
            println!(
                "  programmed burn reaches the CJ pressure within 10 % at every probe: {}",
                if ok { "yes" } else { "NO" }
            );
            pass &= ok;
        }
    }
    println!("wrote {}", args.out.display());
    Ok(pass)
}
