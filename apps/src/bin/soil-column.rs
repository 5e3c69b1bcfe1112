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
//!    under displacement control; the peak load carried against q_u × area with
//!    q_u = 2 c cos φ / (1 − sin φ). Writes `DIR/yield.csv`, `DIR/yield_history.csv`,
//!    `DIR/yield.png` and VTK frames with the plastic strain (`DIR/yield/frames.pvd`).
//!
//! `soil-column [--out DIR] [--scenes DIR] [--threads N] [--only static|dynamic|yield]`

use clap::Parser;
use constitutive::ConstitutiveModel;
use neighbors::{Dim, DimOps, Real};
use pd_core::PdSolver;
use pdsph_apps::pd_build::{BuildError, PdCase, PdJob, adr_options, quasi_static_options, run_pd};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::model as sm;
use pdsph_io::scene::{Case, Scene};
use pdsph_io::vtk::{Frame, FrameSeries};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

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

/// The mean reference height of a set and its mean downward displacement.
fn layer<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    s: &PdSolver<T, D, M>,
    set: &[u32],
) -> (f64, f64)
where
    Dim<D>: DimOps<D>,
{
    let n = set.len() as f64;
    let z = set
        .iter()
        .map(|&i| s.body().reference[i as usize][D - 1].to_f64())
        .sum::<f64>()
        / n;
    (z, sinking(s.displacement(), set))
}

/// The mean downward displacement of a set.
fn sinking<T: Real, const D: usize>(u: &[nalgebra::SVector<T, D>], set: &[u32]) -> f64 {
    set.iter()
        .map(|&i| -u[i as usize][D - 1].to_f64())
        .sum::<f64>()
        / set.len() as f64
}

fn provenance(scene: &Scene, case: &Case) -> Provenance {
    Provenance::new(
        "soil-column",
        &scene.source,
        case.label.as_deref(),
        case.scene.precision.name(),
        case.scene.dimension,
        rayon::current_num_threads(),
        vec!["peridynamics".into()],
    )
}

/// M = E(1 − ν)/((1 + ν)(1 − 2ν)) of the scene's (only) material.
fn p_wave_modulus(s: &sm::SceneFile) -> f64 {
    let (_, m) = s.materials.iter().next().expect("a material");
    let (e, nu) = match m {
        sm::Material::Elastic(m) => (m.youngs_modulus, m.poisson_ratio),
        sm::Material::DruckerPrager(m) => (m.youngs_modulus, m.poisson_ratio),
        _ => unreachable!("the column is a solid"),
    };
    e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))
}

fn top_pressure(s: &sm::SceneFile) -> f64 {
    match &s.loads.get("top").expect("the column has a top load").kind {
        sm::LoadKind::Pressure { magnitude, .. } => *magnitude,
        _ => panic!("the column's top load is a pressure"),
    }
}

/// Runs a job in the case's precision.
fn run_case<O, J: PdJob<f64, 3, Output = O> + PdJob<f32, 3, Output = O>>(
    scene: &Scene,
    case: &Case,
    job: J,
) -> Result<O, BuildError> {
    match case.scene.precision {
        sm::Precision::F64 => run_pd::<f64, 3, _>(scene, case, job),
        sm::Precision::F32 => run_pd::<f32, 3, _>(scene, case, job),
    }
}

// --- static ---------------------------------------------------------------------------------

struct StaticResult {
    z: f64,
    u_top: f64,
    wall_s: f64,
    /// (time, u_top) after each quasi-static increment.
    path: Vec<(f64, f64)>,
    /// (pseudo-step, u_top) during ADR.
    relaxation: Vec<(usize, f64)>,
}

struct StaticJob;

impl<T: Real> PdJob<T, 3> for StaticJob {
    type Output = StaticResult;
    fn run<M: ConstitutiveModel<T, 3> + 'static>(
        self,
        mut s: PdSolver<T, 3, M>,
        case: &PdCase<T, 3>,
    ) -> Result<StaticResult, BuildError> {
        let top = case.sets["loads.top"].clone();
        let end = case.scene.time.end_time.unwrap_or(0.0);
        let start = Instant::now();
        let (mut path, mut relaxation) = (Vec::new(), Vec::new());
        match &case.scene.solver {
            sm::Solver::DynamicRelaxation(o) => {
                let opts = adr_options(o);
                s.solve_adr(&opts, end, |p| {
                    relaxation.push((p.iteration, sinking(p.displacement, &top)))
                })?;
            }
            sm::Solver::QuasiStatic(o) => {
                let opts = quasi_static_options(o);
                s.solve_quasi_static(&opts, end, |s| path.push((s.time(), layer(s, &top).1)))?;
            }
            sm::Solver::Explicit(_) => {
                return Err(BuildError::Unsupported(
                    "an explicit solver for a static case".into(),
                ));
            }
        }
        let wall_s = start.elapsed().as_secs_f64();
        let (z, u_top) = layer(&s, &top);
        Ok(StaticResult {
            z,
            u_top,
            wall_s,
            path,
            relaxation,
        })
    }
}

struct StaticRow {
    load: f64,
    loading: &'static str,
    method: &'static str,
    precision: sm::Precision,
    u_top: f64,
    rel: f64,
}

/// Runs every sweep case of a static column scene, writing table rows.
fn static_cases(
    scene: &Scene,
    tables: &mut [(sm::Precision, &mut SeriesWriter)],
    history: Option<&mut SeriesWriter>,
    adr: Option<&mut SeriesWriter>,
    plot: &mut Vec<Series>,
) -> Result<Vec<StaticRow>, Error> {
    let mut rows = Vec::new();
    let (mut history, mut adr) = (history, adr);
    for case in scene.cases.iter().filter(|c| c.label.is_some()) {
        let s = &case.scene;
        let load = top_pressure(s);
        let loading = match s.loads.get("top").unwrap().time_function {
            sm::TimeFunction::Step => "step",
            _ => "ramp",
        };
        let method = match s.solver {
            sm::Solver::DynamicRelaxation(_) => "adr",
            sm::Solver::QuasiStatic(_) => "krylov",
            sm::Solver::Explicit(_) => "explicit",
        };
        let r = run_case(scene, case, StaticJob)?;
        let exact = load * r.z / p_wave_modulus(s);
        let rel = r.u_top / exact - 1.0;
        // Our finite-strain formulation's own exact answer (rate form integrated in uniaxial
        // strain: σ = M ln F, dead load): u = (1 − e^(−p/M)) z, a relative p/2M below p z / M.
        let finite = -(-load / p_wave_modulus(s)).exp_m1() * r.z;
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
    let scene = Scene::load(cli.scenes.join("soil-column.toml"))?;
    let prov = provenance(&scene, &scene.cases[0]);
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
    println!("Static column (Sec. 5.1): the top layer against u = p z / M");
    let rows = static_cases(
        &scene,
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

    let layer_scene = Scene::load(cli.scenes.join("soil-column-layer-bc.toml"))?;
    let mut tl = SeriesWriter::create(
        cli.out.join("table2_layer_bc.csv"),
        &header,
        &provenance(&layer_scene, &layer_scene.cases[0]),
    )?;
    println!("The same column with rollers on the outer layer and the pressure on the top layer:");
    let layer_rows = static_cases(
        &layer_scene,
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
    history: Vec<(f64, f64)>,
    wall_s: f64,
    height: f64,
}

struct DynamicJob;

impl<T: Real> PdJob<T, 3> for DynamicJob {
    type Output = DynamicResult;
    fn run<M: ConstitutiveModel<T, 3> + 'static>(
        self,
        mut s: PdSolver<T, 3, M>,
        case: &PdCase<T, 3>,
    ) -> Result<DynamicResult, BuildError> {
        let top = case.sets["loads.top"].clone();
        let dt = T::c(case.scene.time.dt.expect("the dynamic scene gives dt"));
        if let sm::Solver::Explicit(e) = &case.scene.solver {
            match (s.check_time_step(dt), e.unstable_dt) {
                (Ok(c), _) => println!(
                    "  Δt = {:.3e} s within the stable {:.3e} s ({})",
                    dt.to_f64(),
                    c.stable,
                    c.how
                ),
                (Err(err), sm::UnstableDt::Error) => return Err(err.into()),
                (Err(err), sm::UnstableDt::Warn) => eprintln!("soil-column: warning: {err}"),
            }
        }
        let end = case
            .scene
            .time
            .end_time
            .expect("the dynamic scene gives an end time");
        let every = case
            .scene
            .output
            .series
            .as_ref()
            .and_then(|o| o.every)
            .unwrap_or(10);
        let start = Instant::now();
        let mut history = vec![(0.0, 0.0)];
        let steps = (end / dt.to_f64()).round() as u64;
        for k in 1..=steps {
            s.step(dt)?;
            if k % every == 0 {
                history.push((s.time(), layer(&s, &top).1));
            }
        }
        let height = case
            .particles
            .position
            .iter()
            .map(|x| x[2].to_f64())
            .fold(f64::NEG_INFINITY, f64::max)
            + 0.5 * case.spacing;
        Ok(DynamicResult {
            history,
            wall_s: start.elapsed().as_secs_f64(),
            height,
        })
    }
}

fn dynamic_part(cli: &Cli) -> Result<(), Error> {
    let scene = Scene::load(cli.scenes.join("soil-column-dynamic.toml"))?;
    let prov = provenance(&scene, &scene.cases[0]);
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
    println!("\nDynamic column: undamped step load, top between 0 and 2 p H / M, period 4 H / c_p");
    for case in scene.cases.iter().filter(|c| c.label.is_some()) {
        let s = &case.scene;
        let load = top_pressure(s);
        let r = run_case(&scene, case, DynamicJob)?;
        let m = p_wave_modulus(s);
        let rho = s
            .materials
            .iter()
            .next()
            .unwrap()
            .1
            .reference_density()
            .unwrap();
        let c = (m / rho).sqrt();
        let h = r.height;
        let u_max_exact = 2.0 * load * h / m;
        let period_exact = 4.0 * h / c;
        let u_max = r
            .history
            .iter()
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max);
        // The period from the times the top passes its static value going up, the first
        // and the last such crossings of the record (linear interpolation).
        let mid = load * h / m;
        let ups: Vec<f64> = r
            .history
            .windows(2)
            .filter(|w| w[0].1 < mid && w[1].1 >= mid)
            .map(|w| w[0].0 + (mid - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
            .collect();
        let period = if ups.len() >= 2 {
            (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
        } else {
            f64::NAN
        };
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

struct YieldJob {
    out: PathBuf,
    provenance: Provenance,
}

impl<T: Real> PdJob<T, 3> for YieldJob {
    type Output = YieldResult;
    fn run<M: ConstitutiveModel<T, 3> + 'static>(
        self,
        mut s: PdSolver<T, 3, M>,
        case: &PdCase<T, 3>,
    ) -> Result<YieldResult, BuildError> {
        let top = case.sets["boundaries.top"].clone();
        let sm::Solver::QuasiStatic(o) = &case.scene.solver else {
            return Err(BuildError::Unsupported(
                "the yield check is quasi-static".into(),
            ));
        };
        let opts = quasi_static_options(o);
        let end = case.scene.time.end_time.expect("an end time");
        let vtk_every = case
            .scene
            .output
            .vtk
            .as_ref()
            .and_then(|v| v.interval)
            .unwrap_or(end);
        let mut frames =
            FrameSeries::new(self.out.join("yield"), "frames", self.provenance.clone());
        let mut next_frame = 0.0;
        let mut history = vec![(0.0, 0.0, 0.0)];
        let mut failure: Option<String> = None;
        let start = Instant::now();
        s.solve_quasi_static(&opts, end, |s| {
            let load = -s.reaction_force(&top)[2];
            history.push((s.time(), layer(s, &top).1, load));
            if s.time() + 1e-9 >= next_frame && failure.is_none() {
                next_frame += vtk_every;
                let mut frame = Frame::new(s.time(), s.steps(), &s.positions());
                let eps: Vec<T> = s
                    .states()
                    .iter()
                    .map(|st| s.model().plastic_strain(st))
                    .collect();
                let r = frame
                    .vector("displacement", s.displacement())
                    .and_then(|f| f.scalar("plastic_strain", &eps));
                if let Err(e) = r.map(|_| ()).and_then(|_| frames.write(&frame).map(|_| ())) {
                    failure = Some(e.to_string());
                }
            }
        })?;
        if let Some(e) = failure {
            return Err(BuildError::Unsupported(format!("writing VTK: {e}")));
        }
        Ok(YieldResult {
            history,
            wall_s: start.elapsed().as_secs_f64(),
        })
    }
}

fn yield_part(cli: &Cli) -> Result<(), Error> {
    let scene = Scene::load(cli.scenes.join("soil-column-unconfined.toml"))?;
    let case = &scene.cases[0];
    let s = &case.scene;
    let prov = provenance(&scene, case);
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
    let r = run_case(
        &scene,
        case,
        YieldJob {
            out: cli.out.clone(),
            provenance: prov.clone(),
        },
    )?;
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
        &["peak_load_n", "q_u_area_n", "rel_error", "wall_s"],
        &prov,
    )?;
    table.row(&[peak, q_u * area, peak / (q_u * area) - 1.0, r.wall_s])?;
    println!(
        "  peak load {:.4e} N, q_u × area {:.4e} N, error {:+.2}% (target 5 %), {:.1} s",
        peak,
        q_u * area,
        100.0 * (peak / (q_u * area) - 1.0),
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
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(t) = cli.threads
        && let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
    {
        eprintln!("soil-column: error: --threads: {e}");
        return ExitCode::from(2);
    }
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
            return ExitCode::from(1);
        }
    }
    ExitCode::SUCCESS
}
