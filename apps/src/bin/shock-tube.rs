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
use pdsph_apps::common::EosChoice;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{CaseRun, run_listed};
use pdsph_apps::shock_tube::{
    ExactComparison, ProfilePoint, ShockTubeConfig, ShockTubeRun, compare, observed_orders,
};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::model::{Field, Geometry, KernelKind, Material};
use pdsph_io::scene::{Case, Pipeline, Scene};
use sph_core::riemann::Primitive;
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

/// The Riemann problem of a two-body 1D scene, as the exact solver needs it.
fn problem(case: &Case) -> Result<(ShockTubeConfig, usize), String> {
    let s = &case.scene;
    if s.dimension != 1 || s.bodies.len() != 2 {
        return Err("shock-tube expects a 1D scene with two gas bodies".into());
    }
    let mut sides = Vec::new();
    let mut n0 = 0;
    for (name, b) in s.bodies.iter() {
        let Geometry::Box { min, max } = &b.geometry else {
            return Err(format!("bodies.{name}: shock-tube expects box geometries"));
        };
        let spacing = b
            .spacing
            .or(s.lattice.spacing)
            .ok_or("no lattice spacing")?;
        n0 += ((max[0] - min[0]) / spacing).round() as usize;
        let Some(Material::IdealGas(g)) = s.materials.get(&b.material) else {
            return Err(format!(
                "bodies.{name}: the exact comparison needs an ideal gas"
            ));
        };
        let rho = b
            .initial
            .density
            .ok_or(format!("bodies.{name}.initial.density"))?;
        let p = match (b.initial.pressure, b.initial.specific_internal_energy) {
            (Some(p), _) => p,
            (None, Some(e)) => (g.gamma - 1.0) * rho * e,
            (None, None) => return Err(format!("bodies.{name}.initial.pressure")),
        };
        let u = b.initial.velocity.as_ref().map_or(0.0, |v| v[0]);
        sides.push((min[0], max[0], Primitive::new(rho, u, p), g.gamma));
    }
    sides.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (l, r) = (sides[0], sides[1]);
    let cfg = ShockTubeConfig {
        left: l.2,
        right: r.2,
        eos: EosChoice::IdealGas { gamma: l.3 },
        x_min: l.0,
        x_max: r.1,
        x_interface: l.1,
        t_end: s.time.end_time.ok_or("time.end_time")?,
        ..ShockTubeConfig::default()
    };
    Ok((cfg, n0))
}

/// The case with every spacing scaled by `factor`.
fn scaled(case: &Case, factor: f64) -> Case {
    let mut c = case.clone();
    let s = &mut c.scene;
    if let Some(d) = &mut s.lattice.spacing {
        *d *= factor;
    }
    for (_, b) in s.bodies.0.iter_mut() {
        if let Some(d) = &mut b.spacing {
            *d *= factor;
        }
    }
    c
}

fn verify(r: &CaseRun<'_>, cfg: &ShockTubeConfig) -> Result<ShockTubeRun, RunError> {
    let sim = r.sim;
    let reference = sim.reference();
    let [u_disp, rho, v, p, e, m, radius] = [
        Field::Displacement,
        Field::Density,
        Field::Velocity,
        Field::Pressure,
        Field::InternalEnergy,
        Field::Mass,
        Field::Radius,
    ]
    .map(|f| sim.field(f));
    let (u_disp, rho, v, p, e, m, radius) = (u_disp?, rho?, v?, p?, e?, m?, radius?);
    let kernel = r
        .case
        .scene
        .bodies
        .iter()
        .next()
        .and_then(|(_, b)| b.kernel)
        .unwrap_or(KernelKind::CubicSpline);
    let mut profile: Vec<ProfilePoint> = (0..m.len())
        .map(|a| ProfilePoint {
            x: reference[a][0] + u_disp[a],
            rho: rho[a],
            u: v[a],
            p: p[a],
            e: e[a],
            m: m[a],
            h: radius[a] / kernel.support_factor(),
        })
        .collect();
    profile.sort_by(|a, b| a.x.total_cmp(&b.x));
    let gamma = match cfg.eos {
        EosChoice::IdealGas { gamma } => gamma,
        EosChoice::Jwl(_) => unreachable!("problem() accepts ideal gases only"),
    };
    let exact = compare(cfg, gamma, &profile).map_err(|e| RunError::Output(e.to_string()))?;
    let energy = pdsph_apps::driver::cases::series_column(&r.dir, "energy_balance")?;
    Ok(ShockTubeRun {
        n: m.len(),
        steps: r.summary.steps,
        wall_s: r.summary.wall_s,
        profile,
        energy_drift: (energy[energy.len() - 1] - energy[0]) / energy[0],
        exact: Some(exact),
    })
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
