//! `buried-charge [--scene FILE] [--out DIR] [--threads N] [--cases LABEL,…]`
//!
//! The experiment of Bergeron et al. the paper compares with (Sec. 5.4, Figs. 11–12): a barrel
//! (radius 45.72 cm, height 71.07 cm, rigid wall and bottom) full of sand, a 100 g C4 disk (JWL)
//! with its faces parallel to the surface at a depth of burial (top face to surface) of 3 or
//! 8 cm, 0.8 ms. The scene (default `scenes/buried-charge-compacting.toml`, the sand over a
//! dry-sand crush curve; `scenes/buried-charge.toml` is the elastic–plastic sand without one) sweeps the depth of burial, the
//! lattice spacing and the sand's parameters (the base set and variants of c and φ, for the
//! sensitivity the issue asks for); every case picked runs by the driver of `pdsph run` into
//! `DIR/<case>/` (series, VTK frames, the driver's plots). Then:
//!
//! - `DIR/<case>/bubble.csv` (`time_s,height_m`): the soil bubble above the original surface
//!   on the axis, the scene's `surface_rise` (the mean rise of the surface layer's own
//!   particles near the axis) if it records one, else its `ejecta_height`;
//! - `DIR/bubble_dob3.csv`, `DIR/bubble_dob8.csv` (`time_s,height_m`): the same for the finest
//!   case run with the base sand (the scene's `[materials.sand.drucker_prager]` as written) at
//!   each depth — not written for a depth run with sand variants only — and
//!   `DIR/bubble_dobN.png`: every case run at that depth;
//! - `DIR/buried.csv`, one row per case in the order run (the order of `--cases`): depth of
//!   burial, spacing, c, φ, particle counts, end time, the height at 0.5 ms and at the end, the
//!   energy budget's largest relative departure from the charge's chemical energy, steps, wall
//!   time, particle-steps per second.
//!
//! Acceptance (issue 8): the energy budget closes within 2 % in every case; at every spacing
//! and sand run at both depths, the shallower charge's bubble is higher at every output time
//! from when it has risen by half a spacing (and never lower before; a bubble that never rises
//! fails); the height at 0.5 ms
//! changes by less than 10 % between the two finest spacings run with the base sand, at each
//! depth. Exit code 0 if they hold, 1 if not (or a case fails otherwise), 2 on bad input, 3 on
//! a blow-up.

use clap::Parser;
use pdsph_apps::driver::RunError;
use pdsph_apps::driver::cases::{
    BUBBLE_TIME, CaseRun, SceneRuns, bubble_probe, chemical_energy_error, interpolate, load_cases,
    run_listed, series_column,
};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::scene::model::{DruckerPragerMaterial, Geometry, Material};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "buried-charge",
    about = "Bergeron's buried 100 g C4 charge in a sand barrel (hybrid PD–SPH, Fig. 12)"
)]
struct Cli {
    /// Scene file.
    #[arg(long, default_value = "scenes/buried-charge-compacting.toml")]
    scene: PathBuf,
    /// Output folder (a sub-folder per case).
    #[arg(long, default_value = "out/buried-charge")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Comma-separated case labels to run (`pdsph check` lists them).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "dob3-default-sand,dob8-default-sand"
    )]
    cases: Vec<String>,
}

/// What one case measured.
struct Verdict {
    dob: f64,
    spacing: f64,
    sand: DruckerPragerMaterial,
    base_sand: bool,
    pd_particles: usize,
    gas_particles: usize,
    time: Vec<f64>,
    height: Vec<f64>,
    energy_error: f64,
    steps: u64,
    wall_s: f64,
}

impl Verdict {
    /// The bubble height at `t` by linear interpolation of the series (NaN outside it).
    fn height_at(&self, t: f64) -> f64 {
        interpolate(&self.time, &self.height, t)
    }

    fn end_height(&self) -> f64 {
        self.height.last().copied().unwrap_or(f64::NAN)
    }

    /// Depth of burial in whole centimetres, for file names.
    fn dob_cm(&self) -> i64 {
        (self.dob * 100.0).round() as i64
    }
}

/// The depths of burial run, in whole centimetres, ascending and each once.
fn depths(results: &[(String, Verdict)]) -> Vec<i64> {
    let mut dobs: Vec<i64> = results.iter().map(|(_, v)| v.dob_cm()).collect();
    dobs.sort_unstable();
    dobs.dedup();
    dobs
}

fn bad(m: String) -> RunError {
    RunError::Output(m)
}

fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let s = &r.case.scene;
    let front = bubble_probe(s).ok_or_else(|| {
        bad("output.series: the scene records no surface_rise or ejecta_height".into())
    })?;
    let top = s
        .bodies
        .iter()
        .find_map(|(_, b)| match &b.geometry {
            Geometry::Charge(c) => Some(c.top.clone()),
            _ => None,
        })
        .ok_or_else(|| bad("bodies: no charge geometry".into()))?;
    // The Drucker–Prager material of the body whose front is measured, in this case and in
    // the scene as written (the base sand; the sweep's variants differ from it).
    let sand_of = |scene: &pdsph_io::scene::model::SceneFile| {
        let body = scene.bodies.get(&front.body)?;
        match scene.materials.get(&body.material)? {
            Material::DruckerPrager(m) => Some(m.clone()),
            _ => None,
        }
    };
    let sand = sand_of(s).ok_or_else(|| {
        bad(format!(
            "bodies.{}: the {} body is not a Drucker–Prager sand",
            front.body, front.column
        ))
    })?;
    let base_sand = r.scene.case(None).and_then(|c| sand_of(&c.scene)) == Some(sand.clone());
    let spacing = s
        .bodies
        .get(&front.body)
        .and_then(|b| b.spacing)
        .or(s.lattice.spacing)
        .ok_or_else(|| {
            bad(format!(
                "bodies.{}.spacing: neither it nor lattice.spacing is set",
                front.body
            ))
        })?;
    let axis = &front.axis;
    let norm = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
    let dob = front
        .surface_point
        .iter()
        .zip(&top)
        .zip(axis)
        .map(|((p, t), a)| (p - t) * a / norm)
        .sum::<f64>();

    let time = series_column(&r.dir, "time")?;
    let height = series_column(&r.dir, front.column)?;
    let mut w = SeriesWriter::create(
        r.dir.join("bubble.csv"),
        &["time_s", "height_m"],
        &r.provenance("buried-charge"),
    )
    .map_err(|e| bad(e.to_string()))?;
    for (t, h) in time.iter().zip(&height) {
        w.row(&[*t, *h]).map_err(|e| bad(e.to_string()))?;
    }
    let info = &r.summary.info;
    Ok(Verdict {
        dob,
        spacing,
        sand,
        base_sand,
        pd_particles: info.pd_particles,
        gas_particles: info.gas_particles,
        time,
        height,
        energy_error: chemical_energy_error(&r.dir)?,
        steps: r.summary.steps,
        wall_s: r.summary.wall_s,
    })
}

fn write_outputs(runs: &SceneRuns<Verdict>, cli: &Cli) -> Result<(), String> {
    let prov = runs.provenance("buried-charge");
    let e = |e: pdsph_io::csv::CsvError| e.to_string();
    let mut w = SeriesWriter::create(
        cli.out.join("buried.csv"),
        &[
            "dob_m",
            "spacing_m",
            "cohesion_pa",
            "friction_angle_rad",
            "pd_particles",
            "sph_particles",
            "end_time_s",
            "height_0p5ms_m",
            "height_end_m",
            "energy_rel_error",
            "steps",
            "wall_s",
            "particle_steps_per_s",
        ],
        &prov,
    )
    .map_err(e)?;
    for (_, v) in &runs.results {
        let n = (v.pd_particles + v.gas_particles) as f64;
        w.row(&[
            v.dob,
            v.spacing,
            v.sand.cohesion,
            v.sand.friction_angle,
            v.pd_particles as f64,
            v.gas_particles as f64,
            v.time.last().copied().unwrap_or(0.0),
            v.height_at(BUBBLE_TIME),
            v.end_height(),
            v.energy_error,
            v.steps as f64,
            v.wall_s,
            n * v.steps as f64 / v.wall_s,
        ])
        .map_err(e)?;
    }
    for dob in depths(&runs.results) {
        let at: Vec<&(String, Verdict)> = runs
            .results
            .iter()
            .filter(|(_, v)| v.dob_cm() == dob)
            .collect();
        let file = cli.out.join(format!("bubble_dob{dob}.csv"));
        // A stale file of an earlier run would pass for this one's.
        let _ = std::fs::remove_file(&file);
        if let Some((_, finest)) = at
            .iter()
            .filter(|(_, v)| v.base_sand)
            .min_by(|a, b| a.1.spacing.total_cmp(&b.1.spacing))
        {
            let mut w = SeriesWriter::create(file, &["time_s", "height_m"], &prov).map_err(e)?;
            for (t, h) in finest.time.iter().zip(&finest.height) {
                w.row(&[*t, *h]).map_err(e)?;
            }
        }
        let plot = LinePlot {
            title: format!("Soil bubble above the surface, depth of burial {dob} cm (Fig. 12)"),
            x_label: "time (ms)".into(),
            y_label: "height (m)".into(),
            series: at
                .iter()
                .map(|(label, v)| Series {
                    label: label.clone(),
                    points: v
                        .time
                        .iter()
                        .map(|t| t * 1e3)
                        .zip(v.height.clone())
                        .collect(),
                    style: Style::Line,
                })
                .collect(),
        };
        write_png(
            cli.out.join(format!("bubble_dob{dob}.png")),
            &plot,
            &prov,
            (900, 600),
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The shallower charge's bubble is higher at every output time from when it has risen by
/// half a spacing, and never lower before (within 10⁻⁹ Δ, round-off between two runs whose
/// particle orders differ): `Ok(())` if it holds over both series, which must end at the same
/// time; else why not.
fn ordering(shallow: &Verdict, deep: &Verdict) -> Result<(), String> {
    let (end_s, end_d) = (
        shallow.time.last().copied().unwrap_or(f64::NAN),
        deep.time.last().copied().unwrap_or(f64::NAN),
    );
    if !((end_s - end_d).abs() <= 1e-9 * end_s.abs()) {
        return Err(format!(
            "the series end at different times ({end_s:e} and {end_d:e} s)"
        ));
    }
    let tol = 1e-9 * shallow.spacing;
    let mut risen = false;
    for (&t, &h) in shallow.time.iter().zip(&shallow.height) {
        let other = deep.height_at(t);
        risen |= h >= 0.5 * shallow.spacing;
        if h.is_nan() || other.is_nan() || h < other - tol || (risen && h <= other + tol) {
            return Err(format!(
                "fails at t = {t:.4e} s ({h:.4e} against {other:.4e} m)"
            ));
        }
    }
    if risen {
        Ok(())
    } else {
        Err(format!(
            "the shallower bubble never rose by half a spacing ({} m)",
            0.5 * shallow.spacing
        ))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (scene, cases) = match load_cases(&cli.scene, &cli.cases, "buried-charge") {
        Ok(x) => x,
        Err(code) => return code,
    };
    let runs = match run_listed(
        scene,
        &cases,
        &cli.out,
        cli.threads,
        "buried-charge",
        verify,
    ) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("buried-charge: {e}");
            return e.exit_code();
        }
    };
    for (label, v) in &runs.results {
        // A run that ends before 0.5 ms has no height there (NaN in buried.csv).
        let at_bubble_time = match v.height_at(BUBBLE_TIME) {
            h if h.is_nan() => "not reached".to_string(),
            h => format!("{h:.4e} m"),
        };
        println!(
            "{label:<20} DOB {:.3} m, Δ = {} m, c = {} Pa, φ = {:.4}: {} PD + {} SPH particles; \
             bubble {at_bubble_time} at 0.5 ms, {:.4e} m at {:.3e} s; energy budget within {:.3} %; \
             {} steps in {:.1} s",
            v.dob,
            v.spacing,
            v.sand.cohesion,
            v.sand.friction_angle,
            v.pd_particles,
            v.gas_particles,
            v.end_height(),
            v.time.last().copied().unwrap_or(0.0),
            100.0 * v.energy_error,
            v.steps,
            v.wall_s
        );
    }
    if let Err(e) = write_outputs(&runs, &cli) {
        eprintln!("buried-charge: {e}");
        return ExitCode::from(1);
    }
    let mut ok = true;
    let energy_ok = runs.results.iter().all(|(_, v)| v.energy_error <= 0.02);
    println!(
        "energy budget within 2 % in every case: {}",
        if energy_ok { "met" } else { "NOT met" }
    );
    ok &= energy_ok;
    // Ordering of the depths, per spacing and sand.
    let res = &runs.results;
    let mut pairs = 0;
    for (la, a) in res {
        for (lb, b) in res {
            if !(a.spacing == b.spacing && a.sand == b.sand && a.dob < b.dob) {
                continue;
            }
            pairs += 1;
            match ordering(a, b) {
                Ok(()) => println!("{la} above {lb} at every time: met"),
                Err(why) => {
                    println!("{la} above {lb} at every time: NOT met ({why})");
                    ok = false;
                }
            }
        }
    }
    if pairs == 0 {
        println!("no pair of depths at the same spacing and sand: ordering not checked");
    }
    // Convergence at 0.5 ms, per depth, base sand.
    for dob in depths(res) {
        let mut at: Vec<&Verdict> = res
            .iter()
            .map(|(_, v)| v)
            .filter(|v| v.dob_cm() == dob && v.base_sand)
            .collect();
        at.sort_by(|a, b| a.spacing.total_cmp(&b.spacing));
        if let [finest, next, ..] = at.as_slice() {
            let (h1, h2) = (finest.height_at(BUBBLE_TIME), next.height_at(BUBBLE_TIME));
            let change = (h1 - h2).abs() / h1.abs();
            let met = change < 0.1;
            println!(
                "DOB {dob} cm, bubble at 0.5 ms: {h1:.4e} m (Δ = {}) against {h2:.4e} m (Δ = {}): \
                 {:.1} % apart (target < 10 %): {}",
                finest.spacing,
                next.spacing,
                100.0 * change,
                if met { "met" } else { "NOT met" }
            );
            ok &= met;
        } else {
            println!(
                "DOB {dob} cm: {} spacing(s) run with the base sand (the scene's \
                 [materials.sand.drucker_prager] as written): no resolution comparison",
                at.len()
            );
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
