//! `soil-column`: the verification of Sec. 5.1 (Table 2, Fig. 3) and its two checks.
//!
//! 1. **Static** (`scenes/soil-column.toml`, 24 cases: 1, 2, 4 kPa × step or smooth ramp ×
//!    ADR or Krylov × f64 or f32): the top layer's vertical displacement against the confined
//!    compression u = p z / M at that layer's height. Writes `DIR/table2.csv` (f64) and
//!    `DIR/table2_f32.csv`, both with the header
//!    `load_pa,loading,method,z_m,u_top_m,u_exact_m,rel_error,u_finite_strain_m,
//!    rel_error_finite_strain,wall_s` (the linear answer p z / M, and our finite-strain
//!    formulation's exact (1 − e^(−p/M)) z, a relative p/2M lower); `DIR/history.csv`
//!    (`time_s,load_pa,loading,u_top_m`: the quasi-static load path of the f64 Krylov runs,
//!    one row per load increment); `DIR/adr.csv` (the ADR relaxation every 100 pseudo-steps);
//!    `DIR/fig3.png`. Then the same load cases with the boundary treatment of a local code
//!    (`scenes/soil-column-layer-bc.toml`: rollers on the outer layer only, the pressure on the
//!    top layer only) into `DIR/table2_layer_bc.csv`, to show what the surface effect costs.
//! 2. **Dynamic** (`scenes/soil-column-dynamic.toml`): without damping the step-loaded top
//!    oscillates between 0 and 2 p H / M with period 4 H / c_p. Writes `DIR/dynamic.csv`
//!    (`load_pa,u_max_m,u_max_exact_m,amplitude_error,period_s,period_exact_s,period_error,
//!    wall_s`), `DIR/dynamic_history.csv` and `DIR/dynamic.png`.
//! 3. **Yield** (`scenes/soil-column-unconfined.toml`): free lateral faces, the top pushed down
//!    under displacement control past the limit load (Newton–Krylov, then dynamic relaxation
//!    where Newton fails on the plateau); the peak and the final load carried against
//!    q_u × area with q_u = 2 c cos φ / (1 − sin φ). Writes `DIR/yield.csv`, `DIR/yield_history.csv`,
//!    `DIR/yield.png` and VTK frames with the plastic strain (`DIR/yield/frames.pvd`).
//!
//! Every case runs through the driver of `pdsph run` (the same pipeline, series, frames and
//! plots, in `DIR/static/<case>/`, `DIR/dynamic/<case>/` and `DIR/yield/`); the verification
//! reads the cases' `series.csv` (the `mean_displacement` of the top set, the reaction of the
//! pushed face) and the generated particles (the top layer's height, the column's).
//!
//! `soil-column [--out DIR] [--scenes DIR] [--threads N] [--only static|dynamic|yield]`

use clap::Parser;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{CaseRun, CasesError, SceneRuns, run_listed, series_column};
use pdsph_apps::soil_column::{
    StepResponse, heights, p_wave_modulus, sinking, step_response, top_pressure,
};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::model as sm;
use pdsph_io::scene::{Case, Pipeline, Scene};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "soil-column",
    about = "Sec. 5.1: the soil column (Table 2, Fig. 3) with its dynamic and yield checks"
)]
struct Cli {
    /// Output folder.
    #[arg(long, default_value = "out/soil-column")]
    out: PathBuf,
    /// Folder holding the scene files.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Run only one part: static, dynamic or yield.
    #[arg(long)]
    only: Option<String>,
}

type Error = Box<dyn std::error::Error>;

fn load(path: &Path) -> Result<Scene, Error> {
    Scene::load(path).map_err(|e| CasesError::Input(e.to_string()).into())
}

/// The scene's labelled cases (the unlabelled base when it has no sweep).
fn labelled(scene: &Scene) -> Vec<(String, Case)> {
    scene
        .runs()
        .into_iter()
        .map(|c| (c.label.clone().unwrap_or_else(|| "run".into()), c.clone()))
        .collect()
}

fn provenance<V>(runs: &SceneRuns<V>) -> Provenance {
    runs.provenance("soil-column")
}

// --- static ---------------------------------------------------------------------------------

struct StaticResult {
    z: f64,
    u_top: f64,
    wall_s: f64,
    /// (time, u_top) after each quasi-static increment.
    path: Vec<(f64, f64)>,
    /// (pseudo-step, u_top) during ADR.
    relaxation: Vec<(u64, f64)>,
}

fn static_verify(r: &CaseRun<'_>) -> Result<StaticResult, RunError> {
    let rows = sinking(r, "loads.top")?;
    let (z, _) = heights(r, "loads.top")?;
    let u_top = rows.last().map_or(f64::NAN, |x| x.2);
    let adr = matches!(r.case.scene.solver, sm::Solver::DynamicRelaxation(_));
    let (mut path, mut relaxation) = (Vec::new(), Vec::new());
    for &(k, t, u) in rows.iter().filter(|x| x.0 > 0) {
        if adr {
            relaxation.push((k, u));
        } else {
            path.push((t, u));
        }
    }
    Ok(StaticResult {
        z,
        u_top,
        wall_s: r.summary.wall_s,
        path,
        relaxation,
    })
}

/// The static cases of a scene, each run by the driver into `out/<case>/`; a relaxation
/// writes its series every 100 pseudo-steps (its pseudo-time stands still).
fn static_runs(
    scene: Scene,
    out: &Path,
    threads: Option<usize>,
) -> Result<SceneRuns<StaticResult>, Error> {
    let mut cases = labelled(&scene);
    for (_, c) in &mut cases {
        if matches!(c.scene.solver, sm::Solver::DynamicRelaxation(_))
            && let Some(se) = c.scene.output.series.as_mut()
        {
            se.interval = None;
            se.every = Some(100);
        }
    }
    Ok(run_listed(
        scene,
        &cases,
        out,
        threads,
        "soil-column",
        static_verify,
    )?)
}

struct StaticRow {
    load: f64,
    loading: &'static str,
    method: &'static str,
    precision: sm::Precision,
    u_top: f64,
    rel: f64,
}

/// Writes the table rows of a static column scene's finished cases.
fn static_cases(
    runs: &SceneRuns<StaticResult>,
    tables: &mut [(sm::Precision, &mut SeriesWriter)],
    history: Option<&mut SeriesWriter>,
    adr: Option<&mut SeriesWriter>,
    plot: &mut Vec<Series>,
) -> Result<Vec<StaticRow>, Error> {
    let mut rows = Vec::new();
    let (mut history, mut adr) = (history, adr);
    for ((_, r), case) in runs.results.iter().zip(runs.scene.runs()) {
        let s = &case.scene;
        let load = top_pressure(s)?;
        let loading = match s.loads.get("top").unwrap().time_function {
            sm::TimeFunction::Step => "step",
            _ => "ramp",
        };
        let method = match s.solver {
            sm::Solver::DynamicRelaxation(_) => "adr",
            sm::Solver::QuasiStatic(_) => "krylov",
            sm::Solver::Explicit(_) => "explicit",
        };
        let m = p_wave_modulus(s)?;
        let exact = load * r.z / m;
        let rel = r.u_top / exact - 1.0;
        // Our finite-strain formulation's own exact answer (rate form integrated in uniaxial
        // strain: σ = M ln F, dead load): u = (1 − e^(−p/M)) z, a relative p/2M below p z / M.
        let finite = -(-load / m).exp_m1() * r.z;
        let rel_finite = r.u_top / finite - 1.0;
        if let Some((_, w)) = tables.iter_mut().find(|(p, _)| *p == s.precision) {
            w.row_labelled(
                &[&format!("{load}"), loading, method],
                &[r.z, r.u_top, exact, rel, finite, rel_finite, r.wall_s],
            )?;
        }
        println!(
            "  {:>6.0} Pa {:>5} {:>7} {}: u_top {:.6e} m, p z/M {:.6e} m (error {:+.2e}), finite-strain {:+.2e}, {:.2} s",
            load,
            loading,
            method,
            s.precision.name(),
            r.u_top,
            exact,
            rel,
            rel_finite,
            r.wall_s
        );
        if s.precision == sm::Precision::F64 && method == "krylov" {
            if let Some(h) = history.as_deref_mut() {
                for (t, u) in &r.path {
                    h.row_labelled(&[&format!("{t}"), &format!("{load}"), loading], &[*u])?;
                }
            }
            let mut pts = vec![(0.0, 0.0)];
            pts.extend(r.path.iter().copied());
            plot.push(Series {
                label: format!("{:.0} kPa {loading}", load / 1e3),
                points: pts,
                style: Style::Line,
            });
            if loading == "step" {
                let end = s.time.end_time.unwrap_or(1.0);
                plot.push(Series {
                    label: format!("{:.0} kPa: p z / M", load / 1e3),
                    points: vec![(0.0, exact), (end, exact)],
                    style: Style::Dashed,
                });
            }
        }
        if let Some(a) = adr.as_deref_mut() {
            for (it, u) in &r.relaxation {
                a.row_labelled(
                    &[&format!("{load}"), loading, s.precision.name()],
                    &[*it as f64, *u],
                )?;
            }
        }
        rows.push(StaticRow {
            load,
            loading,
            method,
            precision: s.precision,
            u_top: r.u_top,
            rel,
        });
    }
    Ok(rows)
}

fn static_part(cli: &Cli) -> Result<(), Error> {
    println!("Static column (Sec. 5.1): the top layer against u = p z / M");
    let runs = static_runs(
        load(&cli.scenes.join("soil-column.toml"))?,
        &cli.out.join("static"),
        cli.threads,
    )?;
    let prov = provenance(&runs);
    let header = [
        "load_pa",
        "loading",
        "method",
        "z_m",
        "u_top_m",
        "u_exact_m",
        "rel_error",
        "u_finite_strain_m",
        "rel_error_finite_strain",
        "wall_s",
    ];
    let mut t64 = SeriesWriter::create(cli.out.join("table2.csv"), &header, &prov)?;
    let mut t32 = SeriesWriter::create(cli.out.join("table2_f32.csv"), &header, &prov)?;
    let mut hist = SeriesWriter::create(
        cli.out.join("history.csv"),
        &["time_s", "load_pa", "loading", "u_top_m"],
        &prov,
    )?;
    let mut adr = SeriesWriter::create(
        cli.out.join("adr.csv"),
        &["load_pa", "loading", "precision", "pseudo_step", "u_top_m"],
        &prov,
    )?;
    let mut plot = Vec::new();
    let rows = static_cases(
        &runs,
        &mut [
            (sm::Precision::F64, &mut t64),
            (sm::Precision::F32, &mut t32),
        ],
        Some(&mut hist),
        Some(&mut adr),
        &mut plot,
    )?;
    write_png(
        cli.out.join("fig3.png"),
        &LinePlot {
            title: "Soil column: top displacement along the load path (Fig. 3)".into(),
            x_label: "time (s)".into(),
            y_label: "u_top (m)".into(),
            series: plot,
        },
        &prov,
        (900, 600),
    )?;

    println!("The same column with rollers on the outer layer and the pressure on the top layer:");
    let layer_runs = static_runs(
        load(&cli.scenes.join("soil-column-layer-bc.toml"))?,
        &cli.out.join("static-layer-bc"),
        cli.threads,
    )?;
    let mut tl = SeriesWriter::create(
        cli.out.join("table2_layer_bc.csv"),
        &header,
        &provenance(&layer_runs),
    )?;
    let layer_rows = static_cases(
        &layer_runs,
        &mut [(sm::Precision::F64, &mut tl)],
        None,
        None,
        &mut Vec::new(),
    )?;

    println!("\nTable 2 beside the paper (f64, step loading, top-layer displacement):");
    println!(
        "{:>6} {:>11} {:>11} {:>8} {:>11} {:>9} {:>11} {:>9} {:>11} {:>9}",
        "load",
        "ANSYS",
        "paper PD",
        "error",
        "ours ADR",
        "error",
        "ours Krylov",
        "error",
        "layer BCs",
        "error"
    );
    let paper = [
        (1000.0, 0.846e-4, 0.856e-4),
        (2000.0, 0.169e-3, 0.171e-3),
        (4000.0, 0.339e-3, 0.342e-3),
    ];
    let pick = |rows: &[StaticRow], p: f64, m: &str| {
        rows.iter()
            .find(|r| {
                r.load == p
                    && r.loading == "step"
                    && r.method == m
                    && r.precision == sm::Precision::F64
            })
            .map(|r| (r.u_top, r.rel))
            .unwrap_or((f64::NAN, f64::NAN))
    };
    for (p, ansys, pd) in paper {
        let (a, ae) = pick(&rows, p, "adr");
        let (k, ke) = pick(&rows, p, "krylov");
        let (l, le) = pick(&layer_rows, p, "krylov");
        println!(
            "{:>6.0} {:>11.4e} {:>11.4e} {:>+7.2}% {:>11.4e} {:>+8.3}% {:>11.4e} {:>+8.3}% {:>11.4e} {:>+8.3}%",
            p,
            ansys,
            pd,
            100.0 * (pd / ansys - 1.0),
            a,
            100.0 * ae,
            k,
            100.0 * ke,
            l,
            100.0 * le
        );
    }
    println!("(paper errors are against ANSYS; ours against p z / M at the top layer's height)");
    let worst = rows.iter().map(|r| r.rel.abs()).fold(0.0, f64::max);
    println!(
        "largest |rel_error| over the {} cases: {:.2e} (target 5e-3)",
        rows.len(),
        worst
    );
    Ok(())
}

// --- dynamic --------------------------------------------------------------------------------

struct DynamicResult {
    /// (time, u_top).
    history: Vec<(f64, f64)>,
    wall_s: f64,
    /// The column's height H.
    height: f64,
}

fn dynamic_part(cli: &Cli) -> Result<(), Error> {
    println!("\nDynamic column: undamped step load, top between 0 and 2 p H / M, period 4 H / c_p");
    let scene = load(&cli.scenes.join("soil-column-dynamic.toml"))?;
    let cases = labelled(&scene);
    let runs = run_listed(
        scene,
        &cases,
        &cli.out.join("dynamic"),
        cli.threads,
        "soil-column",
        |r| {
            let history = sinking(r, "loads.top")?
                .into_iter()
                .map(|(_, t, u)| (t, u))
                .collect();
            Ok(DynamicResult {
                history,
                wall_s: r.summary.wall_s,
                height: heights(r, "loads.top")?.1,
            })
        },
    )?;
    let prov = provenance(&runs);
    let mut table = SeriesWriter::create(
        cli.out.join("dynamic.csv"),
        &[
            "load_pa",
            "u_max_m",
            "u_max_exact_m",
            "amplitude_error",
            "period_s",
            "period_exact_s",
            "period_error",
            "wall_s",
        ],
        &prov,
    )?;
    let mut hist = SeriesWriter::create(
        cli.out.join("dynamic_history.csv"),
        &["load_pa", "time_s", "u_top_m"],
        &prov,
    )?;
    let mut plot = Vec::new();
    for ((_, r), case) in runs.results.iter().zip(runs.scene.runs()) {
        let s = &case.scene;
        let load = top_pressure(s)?;
        let StepResponse {
            u_max,
            u_max_exact,
            period,
            period_exact,
        } = step_response(s, &r.history, r.height)?;
        table.row(&[
            load,
            u_max,
            u_max_exact,
            u_max / u_max_exact - 1.0,
            period,
            period_exact,
            period / period_exact - 1.0,
            r.wall_s,
        ])?;
        for (t, u) in &r.history {
            hist.row(&[load, *t, *u])?;
        }
        println!(
            "  {:>6.0} Pa: u_max {:.5e} m (exact {:.5e}, {:+.2}%), period {:.5} s (exact {:.5}, {:+.2}%), {:.1} s",
            load,
            u_max,
            u_max_exact,
            100.0 * (u_max / u_max_exact - 1.0),
            period,
            period_exact,
            100.0 * (period / period_exact - 1.0),
            r.wall_s
        );
        plot.push(Series {
            label: format!("{:.0} kPa", load / 1e3),
            points: r.history.clone(),
            style: Style::Line,
        });
        plot.push(Series {
            label: format!("{:.0} kPa: 2 p H / M", load / 1e3),
            points: vec![
                (0.0, u_max_exact),
                (s.time.end_time.unwrap_or(1.0), u_max_exact),
            ],
            style: Style::Dashed,
        });
    }
    write_png(
        cli.out.join("dynamic.png"),
        &LinePlot {
            title: "Soil column, undamped step load: top displacement".into(),
            x_label: "time (s)".into(),
            y_label: "u_top (m)".into(),
            series: plot,
        },
        &prov,
        (900, 600),
    )?;
    Ok(())
}

// --- yield ----------------------------------------------------------------------------------

struct YieldResult {
    /// (time, top displacement, load carried).
    history: Vec<(f64, f64, f64)>,
    wall_s: f64,
}

fn yield_part(cli: &Cli) -> Result<(), Error> {
    let scene = load(&cli.scenes.join("soil-column-unconfined.toml"))?;
    let s = &scene.cases[0].scene;
    let (_, m) = s.materials.iter().next().unwrap();
    let sm::Material::DruckerPrager(dp) = m else {
        return Err("the unconfined column is Drucker–Prager soil".into());
    };
    let (c, phi) = (dp.cohesion, dp.friction_angle);
    let q_u = 2.0 * c * phi.cos() / (1.0 - phi.sin());
    let area = 1.0; // the column's 1 m × 1 m cross-section
    println!(
        "\nUnconfined column: the peak load against q_u × area = {:.4e} N",
        q_u * area
    );
    let threads = cli
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let prov = Provenance::new(
        "soil-column",
        &scene.source,
        Some("yield"),
        s.precision.name(),
        s.dimension,
        threads,
        Pipeline::of(s).labels(),
    );
    let cases = vec![("yield".to_string(), scene.cases[0].clone())];
    // A solve that fails past the limit load still leaves its series: the peak reached is
    // reported from it, with the failure, and the part fails. (A series of an earlier run is
    // removed first, so that a run that fails to start reports nothing.)
    let _ = std::fs::remove_file(cli.out.join("yield").join("series.csv"));
    let outcome = run_listed(scene, &cases, &cli.out, cli.threads, "soil-column", |r| {
        Ok(r.summary.wall_s)
    });
    let (wall_s, failure) = match outcome {
        Ok(runs) => (runs.results[0].1, None),
        Err(e) => (f64::NAN, Some(e)),
    };
    let dir = cli.out.join("yield");
    let column = |name: &str| series_column(&dir, name);
    let (t, u, f) = match (
        column("time"),
        column("mean_displacement.boundaries.top_z"),
        column("reaction_force.top_z"),
    ) {
        (Ok(t), Ok(u), Ok(f)) => (t, u, f),
        _ => return Err(failure.map_or("yield: no series".into(), |e| Box::new(e) as Error)),
    };
    let r = YieldResult {
        history: (0..t.len()).map(|i| (t[i], -u[i], -f[i])).collect(),
        wall_s,
    };
    let mut hist = SeriesWriter::create(
        cli.out.join("yield_history.csv"),
        &["time_s", "top_displacement_m", "load_n"],
        &prov,
    )?;
    for (t, u, f) in &r.history {
        hist.row(&[*t, *u, *f])?;
    }
    let peak = r.history.iter().map(|h| h.2).fold(0.0, f64::max);
    let mut table = SeriesWriter::create(
        cli.out.join("yield.csv"),
        &[
            "peak_load_n",
            "q_u_area_n",
            "rel_error",
            "end_time_s",
            "end_load_n",
            "end_rel_error",
            "completed",
            "wall_s",
        ],
        &prov,
    )?;
    let (reached, end_load) = r.history.last().map_or((0.0, 0.0), |h| (h.0, h.2));
    table.row(&[
        peak,
        q_u * area,
        peak / (q_u * area) - 1.0,
        reached,
        end_load,
        end_load / (q_u * area) - 1.0,
        if failure.is_none() { 1.0 } else { 0.0 },
        r.wall_s,
    ])?;
    println!(
        "  peak load {:.4e} N, q_u × area {:.4e} N, error {:+.2}% (target 5 %); \
         at the end (t = {reached} s) {:.4e} N ({:+.2}%); {:.1} s",
        peak,
        q_u * area,
        100.0 * (peak / (q_u * area) - 1.0),
        end_load,
        100.0 * (end_load / (q_u * area) - 1.0),
        r.wall_s
    );
    write_png(
        cli.out.join("yield.png"),
        &LinePlot {
            title: "Unconfined column: load carried against the top displacement".into(),
            x_label: "top displacement (m)".into(),
            y_label: "load (N)".into(),
            series: vec![
                Series {
                    label: "peridynamics".into(),
                    points: r.history.iter().map(|h| (h.1, h.2)).collect(),
                    style: Style::Line,
                },
                Series {
                    label: "q_u × area".into(),
                    points: vec![
                        (0.0, q_u * area),
                        (r.history.last().map(|h| h.1).unwrap_or(0.2), q_u * area),
                    ],
                    style: Style::Dashed,
                },
            ],
        },
        &prov,
        (900, 600),
    )?;
    match failure {
        None => Ok(()),
        Some(e) => {
            println!("  the solve stopped at t = {reached} s (the load above is the peak reached)");
            Err(Box::new(e))
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let parts: Vec<&str> = match cli.only.as_deref() {
        None => vec!["static", "dynamic", "yield"],
        Some(p @ ("static" | "dynamic" | "yield")) => vec![p],
        Some(other) => {
            eprintln!(
                "soil-column: error: --only: expected static, dynamic or yield, got {other:?}"
            );
            return ExitCode::from(2);
        }
    };
    for part in parts {
        let r = match part {
            "static" => static_part(&cli),
            "dynamic" => dynamic_part(&cli),
            _ => yield_part(&cli),
        };
        if let Err(e) = r {
            eprintln!("soil-column: error: {e}");
            return match e.downcast_ref::<CasesError>() {
                Some(c) => c.exit_code(),
                None => ExitCode::from(1),
            };
        }
    }
    ExitCode::SUCCESS
}
