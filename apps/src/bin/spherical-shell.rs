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
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{CaseRun, SceneRuns, load_cases, run_listed, series_column};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::scene::Case;
use pdsph_io::scene::model::{self as sm, Field};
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

struct Verdict {
    spacing: f64,
    pressure: f64,
    mean_stress: f64,
    lame_mean: f64,
    hoop_mid: f64,
    lame_hoop_mid: f64,
    mid_particles: usize,
    wall_s: f64,
}

impl Verdict {
    fn mean_error(&self) -> f64 {
        self.mean_stress / self.lame_mean - 1.0
    }
    fn hoop_error(&self) -> f64 {
        self.hoop_mid / self.lame_hoop_mid - 1.0
    }
}

/// Centre, inner and outer radius of the scene's spherical shell, and its lattice spacing.
fn shell_of(case: &Case) -> Result<([f64; 3], f64, f64, f64), RunError> {
    let s = &case.scene;
    for (_, b) in s.bodies.iter() {
        if let sm::Geometry::SphericalShell {
            centre,
            inner_radius,
            outer_radius,
        } = &b.geometry
        {
            let c = std::array::from_fn(|k| centre.get(k).copied().unwrap_or(0.0));
            let spacing = b
                .spacing
                .or(s.lattice.spacing)
                .ok_or_else(|| RunError::Output("the shell has no lattice spacing".into()))?;
            return Ok((c, *inner_radius, *outer_radius, spacing));
        }
    }
    Err(RunError::Output(
        "the scene has no spherical_shell body".into(),
    ))
}

/// Lamé's hoop stress of a thick sphere under inner pressure p.
fn lame_hoop(p: f64, a: f64, b: f64, r: f64) -> f64 {
    p * a.powi(3) / (b.powi(3) - a.powi(3)) * (1.0 + b.powi(3) / (2.0 * r.powi(3)))
}

fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let (centre, a, b, spacing) = shell_of(r.case)?;
    let prov = r.provenance("spherical-shell");
    let out = |e: pdsph_io::csv::CsvError| RunError::Output(e.to_string());

    // Fig. 5: the histories.
    let t = series_column(&r.dir, "time")?;
    let sigma = series_column(&r.dir, "solid_mean_stress")?;
    let p_gas = series_column(&r.dir, "gas_mean_pressure")?;
    let mut hist = SeriesWriter::create(
        r.dir.join("stress_history.csv"),
        &["time_s", "pd_mean_stress_pa", "sph_mean_pressure_pa"],
        &prov,
    )
    .map_err(out)?;
    for i in 0..t.len() {
        hist.row(&[t[i], sigma[i], p_gas[i]]).map_err(out)?;
    }
    let (Some(&mean_stress), Some(&pressure)) = (sigma.last(), p_gas.last()) else {
        return Err(RunError::Output("series.csv has no rows".into()));
    };

    // Fig. 6: hoop stress of every shell particle at the end.
    let sim = r.sim;
    let d = sim.dimension();
    if d != 3 {
        return Err(RunError::Output("the spherical shell is a 3D scene".into()));
    }
    let kind = sim.field(Field::Kind)?;
    let reference = sim.reference();
    let u = sim.field(Field::Displacement)?;
    let stress = sim.field(Field::Stress)?;
    let mut rows = Vec::new();
    let (mut hoop_sum, mut lame_sum, mut mid) = (0.0, 0.0, 0usize);
    for i in (0..kind.len()).filter(|&i| kind[i] == 0.0) {
        let x: [f64; 3] = std::array::from_fn(|k| reference[i][k] + u[i * 3 + k] - centre[k]);
        let rad = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        let n = x.map(|c| c / rad);
        let s = |j: usize, k: usize| stress[i * 9 + j + 3 * k];
        let trace = s(0, 0) + s(1, 1) + s(2, 2);
        let srr: f64 = (0..3)
            .flat_map(|j| (0..3).map(move |k| (j, k)))
            .map(|(j, k)| n[j] * s(j, k) * n[k])
            .sum();
        let hoop = 0.5 * (trace - srr);
        let lame = lame_hoop(pressure, a, b, rad);
        rows.push((rad, hoop, lame));
        let r0 = (0..3)
            .map(|k| (reference[i][k] - centre[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        if (r0 - 0.5 * (a + b)).abs() <= 0.5 * spacing {
            hoop_sum += hoop;
            lame_sum += lame;
            mid += 1;
        }
    }
    rows.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut hoop = SeriesWriter::create(
        r.dir.join("hoop.csv"),
        &["r_m", "hoop_pa", "lame_pa"],
        &prov,
    )
    .map_err(out)?;
    for (rad, h, l) in &rows {
        hoop.row(&[*rad, *h, *l]).map_err(out)?;
    }
    write_png(
        r.dir.join("hoop_lame.png"),
        &LinePlot {
            title: format!("Hoop stress across the wall, spacing {spacing} m (Fig. 6)"),
            x_label: "r (m)".into(),
            y_label: "σ_θθ (Pa)".into(),
            series: vec![
                Series {
                    label: "peridynamics (particles)".into(),
                    points: rows.iter().map(|x| (x.0, x.1)).collect(),
                    style: Style::Markers,
                },
                Series {
                    label: "Lamé".into(),
                    points: (0..=50)
                        .map(|k| {
                            let rad = a + (b - a) * k as f64 / 50.0;
                            (rad, lame_hoop(pressure, a, b, rad))
                        })
                        .collect(),
                    style: Style::Line,
                },
            ],
        },
        &prov,
        (900, 600),
    )
    .map_err(|e| RunError::Output(e.to_string()))?;
    if mid == 0 {
        return Err(RunError::Output(
            "no shell particle within Δ/2 of mid-wall".into(),
        ));
    }
    Ok(Verdict {
        spacing,
        pressure,
        mean_stress,
        lame_mean: pressure * a.powi(3) / (b.powi(3) - a.powi(3)),
        hoop_mid: hoop_sum / mid as f64,
        lame_hoop_mid: lame_sum / mid as f64,
        mid_particles: mid,
        wall_s: r.summary.wall_s,
    })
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
