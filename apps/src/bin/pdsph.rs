//! `pdsph`: the scene-driven driver.
//!
//! - `pdsph check SCENE…` reads, validates and generates the particles of every case of each
//!   scene (nothing is simulated) and prints what it found. Exit code 0 if all are valid, 2 if
//!   any is not (unreadable, not UTF-8, bad TOML, unknown key, impossible value, empty body or
//!   set, overlapping bodies, bad particle file, …).
//! - `pdsph generate SCENE [--case LABEL] [--out DIR]` writes the generated particles as a VTK
//!   frame (`DIR/particles.pvd`) and the per-body volume report (`DIR/bodies.csv`), to inspect a
//!   scene's geometry in ParaView before running it.
//! - `pdsph run [SCENE] [--case LABEL] [--out DIR] [--threads N] [--checkpoint STEPS]
//!   [--restart]` validates the scene, builds only the stages it declares and runs it (see
//!   [`pdsph_apps::driver`]). Without a scene it runs the embedded default, the soil blast of
//!   Sec. 5.3 as `scenes/soil-blast.toml` writes it (Δ = 1 mm, 56,560 particles, 50 µs, about
//!   a minute on 2 cores), into `out/soil-blast`. Exit
//!   codes: 0 done, 1 solver or output failure, 2 invalid scene, 3 blow-up (NaN or energy jump;
//!   the last frame is in `DIR/blowup.pvd`).
//! - `pdsph sweep SWEEP-FILE… [--out DIR] [--report FILE] [--threads N] [--check]` runs each
//!   sweep's verification over its grid of choices and writes, per sweep, `DIR/<sweep>.csv`
//!   (`case,<choices>,error,wall_s,peak_mib`) and `DIR/<sweep>.png` (error against wall time,
//!   log–log, Pareto front), and with `--report` the accuracy–cost report (see
//!   [`pdsph_apps::sweep`]). Exit codes: 0 done (failed runs are results, reported), 1 output
//!   failure or every run of a sweep failed, 2 invalid sweep file or point scene.
//! - `pdsph effects` lists the effects a scene can switch on and their parameters.

use clap::{Parser, Subcommand};
use pdsph_io::generate::{Particles, generate};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::{Case, Pipeline, Scene, SceneError};
use pdsph_io::vtk::{Frame, FrameSeries};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "pdsph",
    version,
    about = "Hybrid peridynamics–SPH solver for soil blasts: scene-driven driver"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate scenes: parse, check every value, generate every case's particles.
    Check {
        /// Scene files.
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Only this sweep case (default: the scene as written and every case).
        #[arg(long)]
        case: Option<String>,
        /// Skip particle generation (phase 2).
        #[arg(long)]
        no_particles: bool,
    },
    /// Write a scene's particles as VTK (particles.pvd) and its volume report (bodies.csv).
    Generate {
        /// Scene file.
        scene: PathBuf,
        /// Sweep case (default: the scene as written).
        #[arg(long)]
        case: Option<String>,
        /// Output folder (default: the scene's output.directory, else out/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Threads recorded in the provenance.
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Run a scene (default: the embedded soil-blast case).
    Run {
        /// Scene file (default: the embedded `scenes/soil-blast.toml`, as written).
        scene: Option<PathBuf>,
        /// Sweep case (default: the scene as written).
        #[arg(long)]
        case: Option<String>,
        #[command(flatten)]
        args: RunArgs,
    },
    /// List the effects a scene can switch on, with their parameters.
    Effects,
    /// Run verification cases over grids of choices: error, wall time and peak memory per run
    /// (`sweeps/*.toml`; see `pdsph_apps::sweep`).
    Sweep {
        /// Sweep files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output folder: a sub-folder of runs per sweep, `<sweep>.csv`, `<sweep>.png`.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Also write the accuracy–cost report (Markdown) here, with its plots and tables.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Worker threads where the sweep does not set them (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Validate every point's scene and list the points; run nothing.
        #[arg(long)]
        check: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check {
            scenes,
            case,
            no_particles,
        } => {
            let mut ok = true;
            for s in &scenes {
                ok &= check(s, case.as_deref(), !no_particles);
            }
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }
        Command::Generate {
            scene,
            case,
            out,
            threads,
        } => generate_cmd(&scene, case.as_deref(), out, threads),
        Command::Run { scene, case, args } => run(scene.as_deref(), case.as_deref(), args),
        Command::Sweep {
            files,
            out,
            report,
            threads,
            check,
        } => sweep_cmd(&files, &out, report.as_deref(), threads, check),
        Command::Effects => {
            print!("{}", EFFECTS);
            ExitCode::SUCCESS
        }
    }
}

fn sweep_cmd(
    files: &[PathBuf],
    out: &Path,
    report: Option<&Path>,
    threads: Option<usize>,
    check: bool,
) -> ExitCode {
    use pdsph_apps::sweep::{Sweep, SweepError, run, write_outputs, write_report};
    let fail = |e: SweepError| {
        eprintln!("pdsph sweep: {e}");
        ExitCode::from(e.exit_code())
    };
    if threads == Some(0) {
        eprintln!("pdsph sweep: --threads 0: expected at least 1");
        return ExitCode::from(2);
    }
    let mut sweeps = Vec::new();
    for f in files {
        match Sweep::load(f).and_then(|s| s.check().map(|_| s)) {
            Ok(s) => sweeps.push(s),
            Err(e) => return fail(e),
        }
    }
    if check {
        for s in &sweeps {
            println!("{}: {} points", s.file.display(), s.points.len());
            for p in &s.points {
                println!("  {}", p.label);
            }
        }
        return ExitCode::SUCCESS;
    }
    let mut done = Vec::new();
    for s in sweeps {
        let r = match run(s, out, threads) {
            Ok(r) => r,
            Err(e) => return fail(e),
        };
        match write_outputs(&r, out) {
            Ok((csv, png)) => println!("wrote {} and {}", csv.display(), png.display()),
            Err(e) => return fail(e),
        }
        done.push(r);
    }
    if let Some(path) = report {
        let mut command = String::from("cargo run --release -p pdsph-apps --bin pdsph -- sweep");
        for f in files {
            command.push_str(&format!(" {}", f.display()));
        }
        command.push_str(&format!(
            " --out {} --report {}",
            out.display(),
            path.display()
        ));
        if let Some(t) = threads {
            command.push_str(&format!(" --threads {t}"));
        }
        if let Err(e) = write_report(path, &done, out, &command) {
            return fail(e);
        }
        println!("wrote {}", path.display());
    }
    ExitCode::SUCCESS
}

fn report_error(e: &SceneError) {
    match e {
        SceneError::Invalid { diagnostics } => {
            for d in diagnostics {
                eprintln!("{d}");
            }
            let n = diagnostics.iter().filter(|d| d.is_error()).count();
            eprintln!("{n} error(s)");
        }
        other => eprintln!("error: {other}"),
    }
}

/// Dispatches once on precision and dimension.
macro_rules! with_particles {
    ($scene:expr, $case:expr, |$p:ident| $body:expr) => {{
        let s = &$case.scene;
        match (s.precision, s.dimension) {
            (pdsph_io::scene::Precision::F32, 1) => {
                generate::<f32, 1>($scene, $case).map(|$p| $body)
            }
            (pdsph_io::scene::Precision::F32, 2) => {
                generate::<f32, 2>($scene, $case).map(|$p| $body)
            }
            (pdsph_io::scene::Precision::F32, _) => {
                generate::<f32, 3>($scene, $case).map(|$p| $body)
            }
            (pdsph_io::scene::Precision::F64, 1) => {
                generate::<f64, 1>($scene, $case).map(|$p| $body)
            }
            (pdsph_io::scene::Precision::F64, 2) => {
                generate::<f64, 2>($scene, $case).map(|$p| $body)
            }
            (pdsph_io::scene::Precision::F64, _) => {
                generate::<f64, 3>($scene, $case).map(|$p| $body)
            }
        }
    }};
}

struct Summary {
    lines: Vec<String>,
    warnings: Vec<String>,
}

fn summarise<T: neighbors::Real, const D: usize>(p: &Particles<T, D>) -> Summary {
    let mut lines = Vec::new();
    for b in &p.bodies {
        let err = match b.volume_error() {
            Some(e) => format!("N Δ^D / V_exact − 1 = {e:+.3e}"),
            None => "exact volume unknown".into(),
        };
        lines.push(format!(
            "    body {:<12} {:>4} {:>9} particles  Δ = {:.4e} m  {} = {:.4e} m  {err}  volume scale {:.6}",
            b.name,
            if b.gas { "SPH" } else { "PD" },
            b.range.len(),
            b.spacing,
            if b.gas { "h" } else { "δ" },
            b.length,
            b.volume_scale
        ));
    }
    for s in &p.selections {
        lines.push(format!(
            "    set  {:<24} {:>9} particles",
            s.key,
            s.indices.len()
        ));
    }
    Summary {
        lines,
        warnings: p.warnings.iter().map(|w| w.to_string()).collect(),
    }
}

fn check(path: &Path, only: Option<&str>, particles: bool) -> bool {
    let scene = match Scene::load(path) {
        Ok(s) => s,
        Err(e) => {
            report_error(&e);
            return false;
        }
    };
    for w in &scene.warnings {
        eprintln!("{w}");
    }
    let cases: Vec<&Case> = match only {
        Some(label) => match scene.case(Some(label)) {
            Some(c) => vec![c],
            None => {
                eprintln!(
                    "error: {}: no case {label:?}; cases: {}",
                    path.display(),
                    case_list(&scene)
                );
                return false;
            }
        },
        None => scene.cases.iter().collect(),
    };
    println!(
        "{}: scene {:?}, sha256 {}",
        path.display(),
        scene.cases[0].scene.name,
        scene.source.sha256
    );
    let mut ok = true;
    for c in cases {
        let s = &c.scene;
        println!(
            "  case {}: {}D {}, solver {}, pipeline: {}",
            c.label.as_deref().unwrap_or("(as written)"),
            s.dimension,
            s.precision.name(),
            s.solver.kind_name(),
            Pipeline::of(s).labels().join(" ")
        );
        if !particles {
            continue;
        }
        match with_particles!(&scene, c, |p| summarise(&p)) {
            Ok(sum) => {
                for l in sum.lines {
                    println!("{l}");
                }
                for w in sum.warnings {
                    eprintln!("{w}");
                }
            }
            Err(e) => {
                report_error(&e);
                ok = false;
            }
        }
    }
    if ok {
        println!("{}: ok", path.display());
    }
    ok
}

fn case_list(scene: &Scene) -> String {
    let v: Vec<&str> = scene
        .cases
        .iter()
        .filter_map(|c| c.label.as_deref())
        .collect();
    if v.is_empty() {
        "(none: the scene has no sweep)".into()
    } else {
        v.join(", ")
    }
}

fn write_particles<T: neighbors::Real, const D: usize>(
    p: &Particles<T, D>,
    dir: &Path,
    prov: &Provenance,
) -> Result<(), String> {
    let mut series = FrameSeries::new(dir, "particles", prov.clone());
    series
        .write(&Frame::of_particles(p))
        .map_err(|e| e.to_string())?;
    let mut w = pdsph_io::csv::SeriesWriter::create(
        dir.join("bodies.csv"),
        &[
            "body",
            "kind",
            "particles",
            "spacing_m",
            "length_m",
            "lattice_volume",
            "exact_volume",
            "volume_scale",
        ],
        prov,
    )
    .map_err(|e| e.to_string())?;
    for b in &p.bodies {
        w.row_labelled(
            &[&b.name, if b.gas { "sph" } else { "pd" }],
            &[
                b.range.len() as f64,
                b.spacing,
                b.length,
                b.lattice_volume,
                b.exact_volume.unwrap_or(f64::NAN),
                b.volume_scale,
            ],
        )
        .map_err(|e| e.to_string())?;
    }
    println!(
        "wrote {} particles to {}",
        p.len(),
        series.pvd_path().display()
    );
    Ok(())
}

fn generate_cmd(
    path: &Path,
    case: Option<&str>,
    out: Option<PathBuf>,
    threads: Option<usize>,
) -> ExitCode {
    let scene = match Scene::load(path) {
        Ok(s) => s,
        Err(e) => {
            report_error(&e);
            return ExitCode::from(2);
        }
    };
    let Some(c) = scene.case(case) else {
        eprintln!(
            "error: {}: no case {:?}; cases: {}",
            path.display(),
            case.unwrap_or(""),
            case_list(&scene)
        );
        return ExitCode::from(2);
    };
    let s = &c.scene;
    let dir = output_dir(c, out);
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let prov = Provenance::new(
        "pdsph generate",
        &scene.source,
        c.label.as_deref(),
        s.precision.name(),
        s.dimension,
        threads,
        Pipeline::of(s).labels(),
    );
    match with_particles!(&scene, c, |p| write_particles(&p, &dir, &prov)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            report_error(&e);
            ExitCode::from(2)
        }
    }
}

/// The embedded default scene of `pdsph run`: the soil blast of Sec. 5.3 at its default
/// resolution (issue 8: a small soil-blast case, a few minutes on 2 cores at most).
const DEFAULT_SCENE: &str = include_str!("../../../scenes/soil-blast.toml");

#[derive(clap::Args)]
struct RunArgs {
    /// Output folder (default: the scene's output.directory, else out/<name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Steps between checkpoints (DIR/checkpoint.bin); overrides [output.checkpoint].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    checkpoint: Option<u64>,
    /// Continue from DIR/checkpoint.bin.
    #[arg(long)]
    restart: bool,
    /// Stop after this many steps (writing a checkpoint), e.g. to split a long run.
    #[arg(long)]
    max_steps: Option<u64>,
    /// Relative energy jump that stops the run as a blow-up.
    #[arg(long, default_value_t = 0.25)]
    energy_jump: f64,
}

fn run(path: Option<&Path>, case: Option<&str>, args: RunArgs) -> ExitCode {
    use pdsph_apps::driver::{self, RunError, RunOptions};
    use std::io::IsTerminal;
    let loaded = match path {
        Some(p) => Scene::load(p),
        None => Scene::from_source(pdsph_io::scene::SceneSource::from_text(
            "scenes/soil-blast.toml",
            DEFAULT_SCENE,
        )),
    };
    let scene = match loaded {
        Ok(s) => s,
        Err(e) => {
            report_error(&e);
            return ExitCode::from(2);
        }
    };
    for w in &scene.warnings {
        eprintln!("{w}");
    }
    let Some(c) = scene.case(case) else {
        eprintln!(
            "error: no case {:?}; cases: {}",
            case.unwrap_or(""),
            case_list(&scene)
        );
        return ExitCode::from(2);
    };
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: --threads {threads}: {e}");
            return ExitCode::from(2);
        }
    };
    let mut opts = RunOptions::new(output_dir(c, args.out));
    opts.threads = threads;
    opts.progress = std::io::stderr().is_terminal();
    opts.checkpoint_every = args.checkpoint;
    opts.restart = args.restart;
    opts.max_steps = args.max_steps;
    opts.energy_jump = args.energy_jump;
    opts.verbose = true;
    let result = pool.install(|| {
        let mut sim = driver::build(&scene, c)?;
        driver::run(&scene, c, sim.as_mut(), &opts)
    });
    match result {
        Ok(sum) => {
            println!(
                "{}: {} steps to t = {:e} s in {:.2} s wall ({} frames, {} series rows) in {}",
                if sum.finished {
                    "done"
                } else {
                    "stopped (checkpoint written)"
                },
                sum.steps,
                sum.time,
                sum.wall_s,
                sum.frames,
                sum.series_rows,
                opts.out.display()
            );
            ExitCode::SUCCESS
        }
        Err(RunError::Build(pdsph_apps::pd_build::BuildError::Scene(e))) => {
            report_error(&e);
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// The output folder of a case: `--out`, else the scene's `output.directory`, else
/// `out/<name>`; sweep cases add `/<case>` to the last two.
fn output_dir(c: &Case, out: Option<PathBuf>) -> PathBuf {
    out.unwrap_or_else(|| {
        let base = c
            .scene
            .output
            .directory
            .clone()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("out").join(&c.scene.name));
        match &c.label {
            Some(l) => base.join(l),
            None => base,
        }
    })
}

const EFFECTS: &str = "\
Effects are tables under [effects]; a table present switches its stage on.
Units are SI. `bodies` (optional) restricts an effect to the named bodies.

[effects.plasticity]            Drucker–Prager return mapping (Eqs. 62–66) of drucker_prager bodies
    bodies = [..]               default: every Drucker–Prager body
[effects.artificial_viscosity]  Monaghan viscosity, PD (Eqs. 11–19) and SPH
    alpha (-), beta (-), epsilon (-, regulariser / mean δ or h, default 0.1), bodies
[effects.zero_energy_control]   hourglass / zero-energy-mode control of correspondence PD
    method = \"silling\" | \"littlewood\", coefficient (-), bodies
[effects.bond_damage]           bond breaking, damage = broken-bond fraction
    critical_stretch (-), critical_plastic_strain (-, needs plasticity),
    critical_jacobian (-, erosion: det F below it breaks all bonds), bodies
[effects.contact]               short-range repulsion between unbonded particles
    distance_ratio (-, contact distance / Δ, in (0, 1]), stiffness_ratio (-), friction (-)
[effects.gravity]               uniform gravity
    acceleration (m/s², D components)
[effects.coupling]              PD–SPH interphase zone (Sec. 3, K = M)
    kernel = \"cubic_spline\" | \"wendland_c2\" | \"gaussian\", viscosity_across_species (bool)
[effects.damping]               mass-proportional damping −c m v
    coefficient (1/s), bodies

Solvers ([solver.*], exactly one):
[solver.explicit]               velocity Verlet; unstable_dt = \"error\" | \"warn\",
    stable_step = \"eigenvalue\" | \"conservative\" (what time.cfl scales for a solid)
[solver.dynamic_relaxation]     adaptive dynamic relaxation (Sec. 4.2)
    tolerance (-), max_iterations, load_steps, fictitious_density = \"stiffness_bound\" (the only one)
[solver.quasi_static]           Newton–Krylov, matrix-free (faer)
    load_steps, newton_tolerance (-), max_newton_iterations, linear_solver = \"auto\" | \"cg\" | \"bicgstab\",
    krylov_tolerance (-), max_krylov_iterations, jvp_step (-, default automatic), max_cutbacks (8),
    relaxation_fallback = { tolerance (-), max_iterations }: ADR for the steps Newton fails past a limit load

Per body: detonation = \"constant_volume\" | { programmed_burn = { velocity, initiation, front_width_ratio } },
pressure_control = { mean_pressure (Pa), time_function }. See docs/scene-format.md.
";
