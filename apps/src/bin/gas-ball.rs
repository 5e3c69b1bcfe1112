//! `gas-ball [--scene FILE] [--out DIR] [--threads N]`
//!
//! A sphere of TNT products expanding into vacuum, run by the driver of `pdsph run` for every
//! case of the scene (default `scenes/gas-ball.toml`: JWL and the ideal gas γ = 1.4), each into
//! `DIR/<case>/` (series, frames, plots as `pdsph run` writes them). Then, per case, the
//! verification of issue 6 from those outputs and the final state:
//!
//! - the largest |E(t) − E(0)| / E(0) over the series' `energy_balance` column;
//! - the largest |Σ m v| over the series' `linear_momentum` columns, relative to Σ m |v| at the
//!   end (the largest it gets: the ball only accelerates);
//! - the sphericity of the front at the end ([`pdsph_apps::gas_ball::front`]: 48 directions
//!   of a Fibonacci sphere, spread in initial and current spacings);
//! - the smallest density and specific internal energy at the end.
//!
//! `DIR/summary.csv` holds one row per case. Exit code 0 if the targets (energy within
//! 0.5 %, momentum at round-off, front spread ≤ 2 current spacings, ρ > 0, e ≥ 0) are met, 1 if
//! not, 2 on bad input, 3 on a blow-up.

use clap::Parser;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{CaseRun, SceneRuns, max_relative_drift, run_cases, series_column};
use pdsph_apps::gas_ball::front;
use pdsph_io::csv::SeriesWriter;
use pdsph_io::scene::Case;
use pdsph_io::scene::model::{Field, Geometry};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "gas-ball",
    about = "A ball of TNT products expanding into vacuum: energy, momentum, sphericity"
)]
struct Cli {
    /// Scene file.
    #[arg(long, default_value = "scenes/gas-ball.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per case).
    #[arg(long, default_value = "out/gas-ball")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

struct Verdict {
    n: usize,
    steps: u64,
    time: f64,
    energy_drift: f64,
    momentum_relative: f64,
    spread_initial: f64,
    spread_current: f64,
    radius: f64,
    min_rho: f64,
    min_e: f64,
    wall_s: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let runs = match run_cases(&cli.scene, &cli.out, cli.threads, "gas-ball", verify) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("gas-ball: {e}");
            return e.exit_code();
        }
    };
    let mut pass = true;
    for (label, v) in &runs.results {
        println!(
            "{label:<6} n = {} steps = {} t_end = {:.3e} s: max |dE/E| = {:.2e}, max |P|/Σm|v| = {:.1e}, \
             min rho = {:.2e}, min e = {:.2e}, front R = {:.3} m spread {:.2} Δ0 = {:.2} current \
             spacings, wall {:.1} s",
            v.n,
            v.steps,
            v.time,
            v.energy_drift,
            v.momentum_relative,
            v.min_rho,
            v.min_e,
            v.radius,
            v.spread_initial,
            v.spread_current,
            v.wall_s
        );
        // Round-off of the momentum sums: ~1e-15 in f64 (1e-5 allows f32 scenes).
        pass &= v.energy_drift <= 5e-3
            && v.momentum_relative < 1e-5
            && v.spread_current <= 2.0
            && v.min_rho > 0.0
            && v.min_e >= 0.0;
    }
    if let Err(e) = write_summary(&runs, &cli.out) {
        eprintln!("gas-ball: {e}");
        return ExitCode::from(1);
    }
    println!(
        "targets (energy within 0.5 %, momentum at round-off, front spread <= 2 current spacings): {}",
        if pass { "met" } else { "NOT met" }
    );
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let sim = r.sim;
    let d = sim.dimension();
    let energy_drift = max_relative_drift(&r.dir, "energy_balance")?;
    let axes = ["x", "y", "z"];
    let p: Vec<Vec<f64>> = (0..d)
        .map(|k| series_column(&r.dir, &format!("linear_momentum_{}", axes[k])))
        .collect::<Result<_, _>>()?;
    let p_max = (0..p[0].len())
        .map(|i| (0..d).map(|k| p[k][i].powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let m = sim.field(Field::Mass)?;
    let v = sim.field(Field::Velocity)?;
    let scale: f64 = (0..m.len())
        .map(|a| m[a] * (0..d).map(|k| v[a * d + k].powi(2)).sum::<f64>().sqrt())
        .sum();
    let reference = sim.reference();
    let u = sim.field(Field::Displacement)?;
    let x: Vec<[f64; 3]> = (0..m.len())
        .map(|a| {
            std::array::from_fn(|k| {
                if k < d {
                    reference[a][k] + u[a * d + k]
                } else {
                    0.0
                }
            })
        })
        .collect();
    let (radius, spacing) = ball_of(r.case)?;
    let f = front(&x, &m, 48, radius, spacing);
    let min = |field| -> Result<f64, RunError> {
        Ok(sim.field(field)?.into_iter().fold(f64::INFINITY, f64::min))
    };
    Ok(Verdict {
        n: m.len(),
        steps: r.summary.steps,
        time: r.summary.time,
        energy_drift,
        momentum_relative: p_max / scale,
        spread_initial: f.spread_initial_spacings,
        spread_current: f.spread_current_spacings,
        radius: f.mean_radius,
        min_rho: min(Field::Density)?,
        min_e: min(Field::InternalEnergy)?,
        wall_s: r.summary.wall_s,
    })
}

/// The radius and the lattice spacing of the scene's (first) ball.
fn ball_of(case: &Case) -> Result<(f64, f64), RunError> {
    let s = &case.scene;
    let (_, body) = s
        .bodies
        .iter()
        .next()
        .ok_or_else(|| RunError::Output("a scene without bodies".into()))?;
    let Geometry::Sphere { radius, .. } = &body.geometry else {
        return Err(RunError::Output(
            "gas-ball expects its body to be a sphere".into(),
        ));
    };
    let spacing = body
        .spacing
        .or(s.lattice.spacing)
        .ok_or_else(|| RunError::Output("no lattice spacing".into()))?;
    Ok((*radius, spacing))
}

fn write_summary(runs: &SceneRuns<Verdict>, out: &Path) -> Result<(), String> {
    let prov = runs.provenance("gas-ball");
    let mut w = SeriesWriter::create(
        out.join("summary.csv"),
        &[
            "case",
            "particles",
            "steps",
            "end_time_s",
            "max_energy_drift",
            "max_momentum_relative",
            "front_radius_m",
            "front_spread_initial_spacings",
            "front_spread_current_spacings",
            "min_density",
            "min_specific_energy",
            "wall_s",
        ],
        &prov,
    )
    .map_err(|e| e.to_string())?;
    for (label, v) in &runs.results {
        w.row_labelled(
            &[label],
            &[
                v.n as f64,
                v.steps as f64,
                v.time,
                v.energy_drift,
                v.momentum_relative,
                v.radius,
                v.spread_initial,
                v.spread_current,
                v.min_rho,
                v.min_e,
                v.wall_s,
            ],
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}
