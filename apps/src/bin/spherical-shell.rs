//! `spherical-shell [--scene FILE] [--out DIR] [--threads N] [--cases d0.1,d0.025,...]`
//!
//! Sec. 5.2 of the paper: a rubber shell (inner radius a = 0.4 m, outer b = 0.5 m, E = 50 MPa,
//! ν = 0.499) holding SPH gas whose mean pressure is ramped to p = 25 kPa and held, the shell
//! damped to a steady state. Every case of the scene (default `scenes/spherical-shell.toml`:
//! Δ = 0.1, 0.025, 0.0125 m) runs by the driver of `pdsph run` into `DIR/<case>/` (series,
//! frames, the driver's plots); `--cases` picks some. Then, per case, from those outputs and the
//! final state:
//!
//! - `DIR/<case>/stress_history.csv` (`time_s,pd_mean_stress_pa,sph_mean_pressure_pa`, Fig. 5):
//!   the volume-averaged mean stress tr σ / 3 of the shell and the gas's mean pressure;
//! - `DIR/<case>/hoop.csv` (`r_m,hoop_pa,lame_pa`, Fig. 6): every shell particle's hoop stress
//!   (tr σ − σ_rr)/2 at its current radius beside Lamé's
//!   σ_θθ(r) = p a³/(b³ − a³) (1 + b³/(2 r³)), p the gas's final mean pressure;
//!   `DIR/<case>/hoop_lame.png` plots both;
//! - `DIR/shell.csv`, one row per case: the final mean stress against Lamé's constant mean
//!   stress p a³/(b³ − a³) (tensile, PAPER-NOTES), the mean hoop stress of the mid-wall
//!   particles (reference radius within Δ/2 of (a + b)/2) against Lamé's at the same radii, and
//!   the wall time.
//!
//! Targets at the finest resolution run: mean stress within 2 %, mid-wall hoop stress within
//! 5 %. Exit code 0 if the finest case meets them, 1 if not, 2 on bad input, 3 on a blow-up.

use clap::Parser;
use pdsph_apps::driver::cases::{SceneRuns, load_cases, run_listed};
use pdsph_apps::shell::{Verdict, verify};
use pdsph_io::csv::SeriesWriter;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "spherical-shell",
    about = "Sec. 5.2: a pressurised rubber shell against Lamé's solution"
)]
struct Cli {
    /// Scene file.
    #[arg(long, default_value = "scenes/spherical-shell.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per case).
    #[arg(long, default_value = "out/spherical-shell")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Comma-separated case labels to run (default: all).
    #[arg(long, value_delimiter = ',')]
    cases: Vec<String>,
}

fn write_summary(runs: &SceneRuns<Verdict>, cli: &Cli) -> Result<(), String> {
    let prov = runs.provenance("spherical-shell");
    let mut w = SeriesWriter::create(
        cli.out.join("shell.csv"),
        &[
            "spacing_m",
            "gas_pressure_pa",
            "mean_stress_pa",
            "lame_mean_stress_pa",
            "mean_stress_rel_error",
            "hoop_mid_pa",
            "lame_hoop_mid_pa",
            "hoop_mid_rel_error",
            "mid_particles",
            "wall_s",
        ],
        &prov,
    )
    .map_err(|e| e.to_string())?;
    for (_, v) in &runs.results {
        w.row(&[
            v.spacing,
            v.pressure,
            v.mean_stress,
            v.lame_mean,
            v.mean_error(),
            v.hoop_mid,
            v.lame_hoop_mid,
            v.hoop_error(),
            v.mid_particles as f64,
            v.wall_s,
        ])
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (scene, cases) = match load_cases(&cli.scene, &cli.cases, "spherical-shell") {
        Ok(x) => x,
        Err(code) => return code,
    };
    let runs = match run_listed(
        scene,
        &cases,
        &cli.out,
        cli.threads,
        "spherical-shell",
        verify,
    ) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("spherical-shell: {e}");
            return e.exit_code();
        }
    };
    for (label, v) in &runs.results {
        println!(
            "{label:<8} Δ = {:<7} p = {:.4e} Pa: mean stress {:.4e} Pa vs Lamé {:.4e} ({:+.2} %), \
             mid-wall hoop {:.4e} vs {:.4e} ({:+.2} %, {} particles), wall {:.1} s",
            v.spacing,
            v.pressure,
            v.mean_stress,
            v.lame_mean,
            100.0 * v.mean_error(),
            v.hoop_mid,
            v.lame_hoop_mid,
            100.0 * v.hoop_error(),
            v.mid_particles,
            v.wall_s
        );
    }
    if let Err(e) = write_summary(&runs, &cli) {
        eprintln!("spherical-shell: {e}");
        return ExitCode::from(1);
    }
    let finest = runs
        .results
        .iter()
        .map(|(_, v)| v)
        .min_by(|x, y| x.spacing.total_cmp(&y.spacing))
        .expect("at least one case");
    let pass = finest.mean_error().abs() <= 0.02 && finest.hoop_error().abs() <= 0.05;
    println!(
        "targets at the finest case run (Δ = {}: mean stress within 2 %, mid-wall hoop within 5 %): {}",
        finest.spacing,
        if pass { "met" } else { "NOT met" }
    );
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
