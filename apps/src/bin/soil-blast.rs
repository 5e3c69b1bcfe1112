//! `soil-blast [--scene FILE] [--out DIR] [--threads N] [--cases default,fine,paper]`
//!
//! Sec. 5.3 of the paper: a soil cylinder (R 0.03 m × h 0.02 m, Table 1 soil) with a TNT sphere
//! (r 3.75 mm, an ideal gas at e₀ = 4.29 MJ/kg) at its centre, hybrid PD–SPH. Every case of the
//! scene (default `scenes/soil-blast.toml`: Δ = 1 mm, 0.75 mm and 0.557 mm, about the paper's
//! 327,709 particles) runs by the driver of `pdsph run` into `DIR/<case>/` (series, VTK frames
//! with velocity, damage and the rest, the driver's plots); `--cases` picks some (the paper's
//! resolution is `--cases paper`). Then, per case, from the series:
//!
//! - `DIR/<case>/dome.csv` (`time_s,dome_height_m,max_speed_mps`): the rise of the soil bubble
//!   on the axis (the scene's `ejecta_height`: eroded particles are not part of it) and the
//!   largest particle speed, solid or gas;
//! - `DIR/<case>/fragments.csv` (`time_s,n1,n2_3,n4_7,…,largest`), when the scene's series has
//!   `fragment_sizes`: how many fragments (sets of particles joined by intact bonds) hold 1,
//!   2–3, 4–7, … particles over time, and the largest fragment's particle count;
//! - `DIR/blast.csv`, one row per case: the spacing, the particle counts, the end time, the
//!   final dome height, the energy budget's largest relative departure from the chemical energy
//!   released (kinetic + internal + strain + dissipated against the gas's initial internal
//!   energy), the fragments at the end (with erosion on, mostly single eroded particles), the
//!   largest fragment's particle count, the wall time and the particle-steps per second.
//!
//! Acceptance (issue 8): the energy budget closes within 2 % in every case run; the final dome
//! height changes by less than 10 % between the two finest cases run (one case run: the
//! energy alone decides). Exit code 0 if they hold, 1 if not (or a case fails otherwise), 2 on
//! bad input, 3 on a blow-up (a non-finite field, an inverted particle).

use clap::Parser;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{
    CaseRun, SceneRuns, chemical_energy_error, load_cases, run_listed, series_column,
};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::scene::Case;
use pdsph_io::scene::model::Quantity;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "soil-blast",
    about = "Sec. 5.3: a TNT sphere buried in a soil cylinder (hybrid PD–SPH)"
)]
struct Cli {
    /// Scene file.
    #[arg(long, default_value = "scenes/soil-blast.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per case).
    #[arg(long, default_value = "out/soil-blast")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Comma-separated case labels to run (default: `default`; `paper` is the paper's
    /// resolution).
    #[arg(long, value_delimiter = ',', default_value = "default")]
    cases: Vec<String>,
}

/// What one case measured.
struct Verdict {
    spacing: f64,
    pd_particles: usize,
    gas_particles: usize,
    end_time: f64,
    dome: f64,
    energy_error: f64,
    fragments: f64,
    largest_fragment: f64,
    steps: u64,
    wall_s: f64,
}

/// The lattice spacing of the case (the scene's `lattice.spacing`).
fn spacing_of(case: &Case) -> Result<f64, RunError> {
    case.scene
        .lattice
        .spacing
        .ok_or_else(|| RunError::Output("the scene has no lattice.spacing".into()))
}

fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let out = |e: pdsph_io::csv::CsvError| RunError::Output(e.to_string());
    let time = series_column(&r.dir, "time")?;
    let dome = series_column(&r.dir, "ejecta_height")?;
    let speed = series_column(&r.dir, "max_speed")?;
    let fragments = series_column(&r.dir, "fragment_count").unwrap_or_default();
    let prov = r.provenance("soil-blast");
    let mut w = SeriesWriter::create(
        r.dir.join("dome.csv"),
        &["time_s", "dome_height_m", "max_speed_mps"],
        &prov,
    )
    .map_err(out)?;
    for ((t, h), v) in time.iter().zip(&dome).zip(&speed) {
        w.row(&[*t, *h, *v]).map_err(out)?;
    }
    let largest_fragment = fragment_history(r)?;
    let energy_error = chemical_energy_error(&r.dir)?;
    let info = &r.summary.info;
    Ok(Verdict {
        spacing: spacing_of(r.case)?,
        pd_particles: info.pd_particles,
        gas_particles: info.gas_particles,
        end_time: *time.last().unwrap_or(&0.0),
        dome: *dome.last().unwrap_or(&f64::NAN),
        energy_error,
        fragments: fragments.last().copied().unwrap_or(f64::NAN),
        largest_fragment,
        steps: r.summary.steps,
        wall_s: r.summary.wall_s,
    })
}

/// Writes `fragments.csv` from the series' `fragment_sizes` columns, if it has them, and
/// returns the largest fragment at the end (NaN without them).
fn fragment_history(r: &CaseRun<'_>) -> Result<f64, RunError> {
    let out = |e: pdsph_io::csv::CsvError| RunError::Output(e.to_string());
    let table = pdsph_io::csv::read_table(r.dir.join("series.csv")).map_err(out)?;
    let names = Quantity::FragmentSizes.columns(3);
    let Some(columns) = std::iter::once("time")
        .chain(names.iter().map(String::as_str))
        .map(|name| table.column(name))
        .collect::<Option<Vec<_>>>()
    else {
        return Ok(f64::NAN);
    };
    let mut header = vec!["time_s"];
    header.extend(
        names
            .iter()
            .map(|c| c.trim_start_matches("fragment_sizes.")),
    );
    let mut w = SeriesWriter::create(
        r.dir.join("fragments.csv"),
        &header,
        &r.provenance("soil-blast"),
    )
    .map_err(out)?;
    for i in 0..columns[0].len() {
        let row: Vec<f64> = columns.iter().map(|c| c[i]).collect();
        w.row(&row).map_err(out)?;
    }
    Ok(columns
        .last()
        .and_then(|c| c.last())
        .copied()
        .unwrap_or(f64::NAN))
}

fn write_summary(runs: &SceneRuns<Verdict>, cli: &Cli) -> Result<(), String> {
    let prov = runs.provenance("soil-blast");
    let mut w = SeriesWriter::create(
        cli.out.join("blast.csv"),
        &[
            "spacing_m",
            "pd_particles",
            "sph_particles",
            "end_time_s",
            "dome_height_m",
            "energy_rel_error",
            "fragments",
            "largest_fragment",
            "steps",
            "wall_s",
            "particle_steps_per_s",
        ],
        &prov,
    )
    .map_err(|e| e.to_string())?;
    for (_, v) in &runs.results {
        let n = (v.pd_particles + v.gas_particles) as f64;
        w.row(&[
            v.spacing,
            v.pd_particles as f64,
            v.gas_particles as f64,
            v.end_time,
            v.dome,
            v.energy_error,
            v.fragments,
            v.largest_fragment,
            v.steps as f64,
            v.wall_s,
            n * v.steps as f64 / v.wall_s,
        ])
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (scene, cases) = match load_cases(&cli.scene, &cli.cases, "soil-blast") {
        Ok(x) => x,
        Err(code) => return code,
    };
    let runs = match run_listed(scene, &cases, &cli.out, cli.threads, "soil-blast", verify) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("soil-blast: {e}");
            return e.exit_code();
        }
    };
    for (label, v) in &runs.results {
        println!(
            "{label:<8} Δ = {:<8} {} PD + {} SPH particles: dome {:.4e} m at {:.3e} s, energy \
             budget within {:.3} %, {} fragments (largest {} particles), {} steps in {:.1} s",
            v.spacing,
            v.pd_particles,
            v.gas_particles,
            v.dome,
            v.end_time,
            100.0 * v.energy_error,
            v.fragments,
            v.largest_fragment,
            v.steps,
            v.wall_s
        );
    }
    if let Err(e) = write_summary(&runs, &cli) {
        eprintln!("soil-blast: {e}");
        return ExitCode::from(1);
    }
    let energy_ok = runs.results.iter().all(|(_, v)| v.energy_error <= 0.02);
    let mut by_spacing: Vec<&Verdict> = runs.results.iter().map(|(_, v)| v).collect();
    by_spacing.sort_by(|a, b| a.spacing.total_cmp(&b.spacing));
    let converged = match by_spacing.as_slice() {
        [finest, next, ..] => {
            let change = (finest.dome - next.dome).abs() / finest.dome.abs();
            println!(
                "dome height: {:.4e} m (Δ = {}) against {:.4e} m (Δ = {}): {:.1} % apart (target < 10 %)",
                finest.dome,
                finest.spacing,
                next.dome,
                next.spacing,
                100.0 * change
            );
            change < 0.1
        }
        _ => {
            println!("one case run: no resolution comparison (run two or more with --cases)");
            true
        }
    };
    println!(
        "energy budget within 2 % in every case: {}",
        if energy_ok { "met" } else { "NOT met" }
    );
    if energy_ok && converged {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
