//! `tnt-slab [--scene FILE] [--out DIR] [--threads N]`
//!
//! The 0.1 m TNT slab (JWL) against a rigid wall, run by the driver of `pdsph run` for every
//! case of the scene (default `scenes/tnt-slab.toml`: a programmed burn at 6,930 m/s and a
//! constant-volume detonation), each into `DIR/<case>/` (series with the probes' pressure and
//! density, the pressure plot). Then, per case, from the series: each probe's peak pressure and
//! its time, against the Chapman–Jouguet pressure computed from the scene's JWL constants, and
//! the energy drift. `DIR/peaks.csv` holds one row per case and probe. Exit code 0 if every
//! programmed-burn case reaches the CJ pressure within 10 % at every probe, 1 if not, 2 on bad
//! input, 3 on a blow-up.

use clap::Parser;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{CaseRun, max_relative_drift, run_cases, series_column};
use pdsph_apps::driver::eos::jwl_params;
use pdsph_io::csv::SeriesWriter;
use pdsph_io::scene::model::{Detonation, Material};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "tnt-slab",
    about = "The 1D TNT slab: probe pressure peaks against the Chapman–Jouguet pressure"
)]
struct Cli {
    /// Scene file.
    #[arg(long, default_value = "scenes/tnt-slab.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per case).
    #[arg(long, default_value = "out/tnt-slab")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

struct Probe {
    name: String,
    position: f64,
    peak: f64,
    time: f64,
}

struct Verdict {
    burn: bool,
    cj_pressure: f64,
    cj_velocity: f64,
    probes: Vec<Probe>,
    energy_drift: f64,
    steps: u64,
    wall_s: f64,
}

fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let s = &r.case.scene;
    let bad = |m: &str| RunError::Output(format!("tnt-slab: {m}"));
    let (_, body) = s.bodies.iter().next().ok_or_else(|| bad("no body"))?;
    let Some(Material::Jwl(j)) = s.materials.get(&body.material) else {
        return Err(bad("the slab's material must be JWL"));
    };
    let cj = jwl_params(j).chapman_jouguet();
    let time = series_column(&r.dir, "time")?;
    let mut probes = Vec::new();
    for (name, p) in s.output.probes.iter() {
        let pressure = series_column(&r.dir, &format!("probe.{name}.pressure"))?;
        if pressure.is_empty() {
            return Err(bad("the series has no rows"));
        }
        let (i, peak) =
            pressure
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |m, (i, v)| if v > m.1 { (i, v) } else { m },
                );
        probes.push(Probe {
            name: name.to_string(),
            position: p.position[0],
            peak,
            time: time[i],
        });
    }
    if probes.is_empty() {
        return Err(bad("the scene has no pressure probes"));
    }
    Ok(Verdict {
        burn: matches!(body.detonation, Some(Detonation::ProgrammedBurn(_))),
        cj_pressure: cj.pressure,
        cj_velocity: cj.velocity,
        probes,
        energy_drift: max_relative_drift(&r.dir, "energy_balance")?,
        steps: r.summary.steps,
        wall_s: r.summary.wall_s,
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let runs = match run_cases(&cli.scene, &cli.out, cli.threads, "tnt-slab", verify) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("tnt-slab: {e}");
            return e.exit_code();
        }
    };
    let mut pass = true;
    let prov = runs.provenance("tnt-slab");
    let columns = [
        "case",
        "probe",
        "x_m",
        "peak_pa",
        "peak_time_s",
        "cj_pa",
        "peak_over_cj",
    ];
    let mut peaks = match SeriesWriter::create(cli.out.join("peaks.csv"), &columns, &prov) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("tnt-slab: {e}");
            return ExitCode::FAILURE;
        }
    };
    for (label, v) in &runs.results {
        println!(
            "{label}: CJ state from the JWL constants {:.2} GPa at {:.0} m/s; {} steps, wall {:.2} s, \
             energy drift {:.1e}",
            v.cj_pressure / 1e9,
            v.cj_velocity,
            v.steps,
            v.wall_s,
            v.energy_drift
        );
        for p in &v.probes {
            println!(
                "  probe {} at x = {} m: peak {:.2} GPa ({:+.1} % of CJ) at {:.2} µs",
                p.name,
                p.position,
                p.peak / 1e9,
                100.0 * (p.peak / v.cj_pressure - 1.0),
                p.time * 1e6
            );
            let row = [
                p.position,
                p.peak,
                p.time,
                v.cj_pressure,
                p.peak / v.cj_pressure,
            ];
            if let Err(e) = peaks.row_labelled(&[label, &p.name], &row) {
                eprintln!("tnt-slab: {e}");
                return ExitCode::FAILURE;
            }
        }
        if v.burn {
            let ok = v
                .probes
                .iter()
                .all(|p| (p.peak / v.cj_pressure - 1.0).abs() <= 0.10);
            println!(
                "  programmed burn reaches the CJ pressure within 10 % at every probe: {}",
                if ok { "yes" } else { "NO" }
            );
            pass &= ok;
        }
    }
    println!("wrote {}", cli.out.display());
    if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
