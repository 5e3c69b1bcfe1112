//! `shock-tube [--scene FILE] [--out DIR] [--n 400,800,1600] [--threads N]`
//!
//! A 1D Riemann problem (default `scenes/shock-tube-sod.toml`, Sod) run by the driver of
//! `pdsph run` at several resolutions: for each total particle count N every lattice spacing of
//! the scene is scaled by N₀/N (N₀ the scene's own count), so the equal-mass layout is kept.
//! Each run goes to `DIR/n{N}/` (series, final profile, plot, as `pdsph run` writes them); the
//! final state is compared with the exact solution ([`pdsph_apps::shock_tube::compare`]: L1
//! errors, star state, shock and contact positions) for an ideal gas, and `DIR/errors.csv`
//! holds one row per resolution. Targets (issue 6): p*, u* within 2 %, shock and contact within
//! 2 spacings, observed L1 order of ρ ≥ 0.6. Exit code 0 if met, 1 if not, 2 on bad input, 3 on
//! a blow-up.

use clap::Parser;
use pdsph_apps::driver::cases::run_listed;
use pdsph_apps::shock_tube::{
    ExactComparison, ShockTubeRun, observed_orders, problem, scaled, verify,
};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::{Case, Pipeline, Scene};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "shock-tube",
    about = "A 1D Riemann problem at several resolutions against the exact solution"
)]
struct Cli {
    /// Scene file (1D, two gas bodies: left and right states).
    #[arg(long, default_value = "scenes/shock-tube-sod.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per resolution).
    #[arg(long, default_value = "out/shock-tube")]
    out: PathBuf,
    /// Total particle counts (default: the scene's own, ×2 and ×4).
    #[arg(long, value_delimiter = ',')]
    n: Option<Vec<usize>>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let scene = match Scene::load(&cli.scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("shock-tube: {e}");
            return ExitCode::from(2);
        }
    };
    let base = scene.cases[0].clone();
    let (cfg, n0) = match problem(&base) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("shock-tube: {}: {e}", cli.scene.display());
            return ExitCode::from(2);
        }
    };
    let resolutions = cli.n.clone().unwrap_or(vec![n0, 2 * n0, 4 * n0]);
    if n0 == 0 || resolutions.iter().any(|&n| n < 4) {
        eprintln!("shock-tube: --n {resolutions:?}: expected at least 4 particles per run");
        return ExitCode::from(2);
    }
    let cases: Vec<(String, Case)> = resolutions
        .iter()
        .map(|&n| (format!("n{n}"), scaled(&base, n0 as f64 / n as f64)))
        .collect();
    let runs = match run_listed(scene, &cases, &cli.out, cli.threads, "shock-tube", |r| {
        verify(r, &cfg)
    }) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("shock-tube: {e}");
            return e.exit_code();
        }
    };
    println!(
        "shock-tube: {}, left (ρ, u, p) = ({}, {}, {}), right ({}, {}, {}), t = {}",
        cli.scene.display(),
        cfg.left.rho,
        cfg.left.u,
        cfg.left.p,
        cfg.right.rho,
        cfg.right.u,
        cfg.right.p,
        cfg.t_end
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
    let all: Vec<ShockTubeRun> = runs.results.iter().map(|(_, r)| r.clone()).collect();
    let mut pass = true;
    for r in &all {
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
        pass &= (e.p_star / e.p_star_exact - 1.0).abs() <= 0.02
            && (e.u_star / e.u_star_exact - 1.0).abs() <= 0.02
            && e.shock_error_spacings <= 2.0
            && e.contact_error_spacings <= 2.0;
    }
    if let Some(e) = all.first().and_then(|r| r.exact) {
        println!(
            "exact: p* = {:.5}, u* = {:.5}, shock at {:.5}, contact at {:.5}",
            e.p_star_exact, e.u_star_exact, e.shock_x_exact, e.contact_x_exact
        );
    }
    let orders = observed_orders(&all, |e: &ExactComparison| e.l1_rho);
    println!("observed L1 order of rho: {orders:.3?}");
    pass &= orders.iter().all(|&o| o >= 0.6);
    if let Err(e) = write_errors(&runs.scene, runs.threads, &all, &cli.out) {
        eprintln!("shock-tube: {e}");
        return ExitCode::FAILURE;
    }
    println!(
        "targets (p*, u* within 2 %, shock and contact within 2 spacings, order >= 0.6): {}",
        if pass { "met" } else { "NOT met" }
    );
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn write_errors(
    scene: &Scene,
    threads: usize,
    runs: &[ShockTubeRun],
    out: &std::path::Path,
) -> Result<(), String> {
    let s = &scene.cases[0].scene;
    let prov = Provenance::new(
        "shock-tube",
        &scene.source,
        None,
        s.precision.name(),
        s.dimension,
        threads,
        Pipeline::of(s).labels(),
    );
    let mut w = SeriesWriter::create(
        out.join("errors.csv"),
        &[
            "n",
            "steps",
            "l1_rho",
            "l1_u",
            "l1_p",
            "p_star",
            "p_star_exact",
            "u_star",
            "u_star_exact",
            "shock_err_spacings",
            "contact_err_spacings",
            "wall_s",
            "energy_drift",
        ],
        &prov,
    )
    .map_err(|e| e.to_string())?;
    for r in runs {
        let Some(e) = r.exact else { continue };
        w.row(&[
            r.n as f64,
            r.steps as f64,
            e.l1_rho,
            e.l1_u,
            e.l1_p,
            e.p_star,
            e.p_star_exact,
            e.u_star,
            e.u_star_exact,
            e.shock_error_spacings,
            e.contact_error_spacings,
            r.wall_s,
            r.energy_drift,
        ])
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}
