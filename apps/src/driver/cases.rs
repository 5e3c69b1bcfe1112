//! Running every case of a scene through the driver, for the verification binaries that
//! post-process the driver's outputs (`gas-ball`, `tnt-slab`, `shock-tube`, `soil-column`):
//! one place for loading the scene, the thread pool, the per-case output folders and the exit
//! codes.

use super::{RunError, RunOptions, RunSummary, Simulation, build, run};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::model::{Quantity, SceneFile};
use pdsph_io::scene::{Case, Pipeline, Scene};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Why a scene's cases could not all run.
#[derive(Debug)]
pub enum CasesError {
    /// The scene or an option is invalid (exit code 2).
    Input(String),
    /// A run blew up (exit code 3).
    BlowUp(String),
    /// A solver or an output failed (exit code 1).
    Failed(String),
}

impl CasesError {
    /// The process exit code.
    pub fn exit_code(&self) -> ExitCode {
        ExitCode::from(match self {
            CasesError::Input(_) => 2,
            CasesError::BlowUp(_) => 3,
            CasesError::Failed(_) => 1,
        })
    }
}

impl std::error::Error for CasesError {}

impl std::fmt::Display for CasesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CasesError::Input(m) | CasesError::BlowUp(m) | CasesError::Failed(m) => f.write_str(m),
        }
    }
}

/// What a verification sees of one finished case.
pub struct CaseRun<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The case.
    pub case: &'a Case,
    /// Its label (`run` without a sweep).
    pub label: String,
    /// Its output folder (series, frames, plots).
    pub dir: PathBuf,
    /// What the driver reported.
    pub summary: RunSummary,
    /// The simulation at its end.
    pub sim: &'a dyn Simulation,
}

impl CaseRun<'_> {
    /// The provenance of a verification's own files for this case (`program`, the scene, the
    /// case label, its precision, dimension and pipeline, the threads of the pool it ran in).
    pub fn provenance(&self, program: &str) -> Provenance {
        let s = &self.case.scene;
        Provenance::new(
            program,
            &self.scene.source,
            Some(&self.label),
            s.precision.name(),
            s.dimension,
            rayon::current_num_threads(),
            Pipeline::of(s).labels(),
        )
    }
}

/// The scene's cases as (label, case; `run` for a scene without a sweep) whose labels
/// `wanted` lists, all of them when it is empty; an unknown label is an error naming the
/// labels the scene has.
pub fn pick_cases(scene: &Scene, wanted: &[String]) -> Result<Vec<(String, Case)>, String> {
    let all: Vec<(String, Case)> = scene
        .runs()
        .into_iter()
        .map(|c| (c.label.clone().unwrap_or_else(|| "run".into()), c.clone()))
        .collect();
    if let Some(bad) = wanted.iter().find(|c| !all.iter().any(|(l, _)| l == *c)) {
        let labels: Vec<&str> = all.iter().map(|(l, _)| l.as_str()).collect();
        return Err(format!(
            "--cases: no case {bad:?}; the scene has {labels:?}"
        ));
    }
    Ok(all
        .into_iter()
        .filter(|(l, _)| wanted.is_empty() || wanted.contains(l))
        .collect())
}

/// Loads the scene at `path` and picks its cases ([`pick_cases`]); bad input is printed as
/// `program: message` and gives exit code 2, for a binary's `main` to return.
pub fn load_cases(
    path: &Path,
    wanted: &[String],
    program: &str,
) -> Result<(Scene, Vec<(String, Case)>), ExitCode> {
    let fail = |e: String| {
        eprintln!("{program}: {e}");
        ExitCode::from(2)
    };
    let scene = Scene::load(path).map_err(|e| fail(e.to_string()))?;
    let cases = pick_cases(&scene, wanted).map_err(fail)?;
    Ok((scene, cases))
}

/// The scene and the verification results of its cases, in case order.
pub struct SceneRuns<V> {
    /// The scene.
    pub scene: Scene,
    /// Threads used.
    pub threads: usize,
    /// (label, result) per case.
    pub results: Vec<(String, V)>,
}

impl<V> SceneRuns<V> {
    /// The provenance of a verification's own files (tables, plots) for `program`: the scene,
    /// its first case's precision, dimension and pipeline, the threads used.
    pub fn provenance(&self, program: &str) -> Provenance {
        let s = &self.scene.cases[0].scene;
        Provenance::new(
            program,
            &self.scene.source,
            None,
            s.precision.name(),
            s.dimension,
            self.threads,
            Pipeline::of(s).labels(),
        )
    }
}

/// Loads `scene`, runs each of its cases by the driver into `out/<case>/` with `threads`
/// workers (default all cores), and hands each finished case to `verify`.
pub fn run_cases<V: Send>(
    scene: &Path,
    out: &Path,
    threads: Option<usize>,
    program: &str,
    verify: impl Fn(&CaseRun<'_>) -> Result<V, RunError> + Sync,
) -> Result<SceneRuns<V>, CasesError> {
    let scene = Scene::load(scene).map_err(|e| CasesError::Input(e.to_string()))?;
    let cases: Vec<(String, Case)> = scene
        .runs()
        .into_iter()
        .map(|c| (c.label.clone().unwrap_or_else(|| "run".into()), c.clone()))
        .collect();
    run_listed(scene, &cases, out, threads, program, verify)
}

/// Runs `cases` (labelled; derived from `scene`'s cases, e.g. with spacings changed) by the
/// driver into `out/<label>/` and hands each finished case to `verify`.
pub fn run_listed<V: Send>(
    scene: Scene,
    cases: &[(String, Case)],
    out: &Path,
    threads: Option<usize>,
    program: &str,
    verify: impl Fn(&CaseRun<'_>) -> Result<V, RunError> + Sync,
) -> Result<SceneRuns<V>, CasesError> {
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CasesError::Input(format!("--threads {threads}: {e}")))?;
    let mut results = Vec::new();
    for (label, case) in cases {
        let dir = out.join(label);
        let r = pool.install(|| {
            let mut sim = build(&scene, case)?;
            let mut opts = RunOptions::new(&dir);
            opts.program = program.into();
            opts.threads = threads;
            let summary = run(&scene, case, sim.as_mut(), &opts)?;
            verify(&CaseRun {
                scene: &scene,
                case,
                label: label.clone(),
                dir: dir.clone(),
                summary,
                sim: sim.as_ref(),
            })
        });
        match r {
            Ok(v) => results.push((label.clone(), v)),
            Err(e) => {
                let m = format!("case {label}: {e}");
                return Err(match e.exit_code() {
                    3 => CasesError::BlowUp(m),
                    2 => CasesError::Input(m),
                    _ => CasesError::Failed(m),
                });
            }
        }
    }
    Ok(SceneRuns {
        scene,
        threads,
        results,
    })
}

/// A column of a case's `series.csv`.
pub fn series_column(dir: &Path, name: &str) -> Result<Vec<f64>, RunError> {
    let table = pdsph_io::csv::read_table(dir.join("series.csv"))
        .map_err(|e| RunError::Output(e.to_string()))?;
    table
        .column(name)
        .ok_or_else(|| RunError::Output(format!("the scene's series has no {name} column")))
}

/// The series quantity that measures a buried charge's soil bubble, and where.
#[derive(Clone, Debug, PartialEq)]
pub struct BubbleProbe {
    /// Its column in `series.csv`.
    pub column: &'static str,
    /// The body whose surface rises.
    pub body: String,
    /// A point on the axis (on the original surface).
    pub surface_point: Vec<f64>,
    /// The upward axis.
    pub axis: Vec<f64>,
}

/// A scene's bubble probe: its `surface_rise` if it records one (the rise of the surface's own
/// material on the axis), else its `ejecta_height` (the highest particle near the axis).
pub fn bubble_probe(scene: &SceneFile) -> Option<BubbleProbe> {
    let quantities = || scene.output.series.iter().flat_map(|o| &o.quantities);
    let rise = quantities().find_map(|q| match q {
        Quantity::SurfaceRise(h) => Some(BubbleProbe {
            column: "surface_rise",
            body: h.body.clone(),
            surface_point: h.surface_point.clone(),
            axis: h.axis.clone(),
        }),
        _ => None,
    });
    rise.or_else(|| {
        quantities().find_map(|q| match q {
            Quantity::EjectaHeight(h) => Some(BubbleProbe {
                column: "ejecta_height",
                body: h.body.clone(),
                surface_point: h.surface_point.clone(),
                axis: h.axis.clone(),
            }),
            _ => None,
        })
    })
}

/// The time a buried charge's soil bubble is compared at across resolutions (issue 8, 9): 0.5 ms.
pub const BUBBLE_TIME: f64 = 0.5e-3;

/// `values` at time `t` by linear interpolation of the series (`times` increasing); NaN
/// outside it.
pub fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let k = times.partition_point(|&s| s < t);
    if k == times.len() || (k == 0 && times[0] != t) {
        return f64::NAN;
    }
    if times[k] == t {
        return values[k];
    }
    let (t0, t1) = (times[k - 1], times[k]);
    let w = (t - t0) / (t1 - t0);
    values[k - 1] * (1.0 - w) + values[k] * w
}

/// The largest |q(t) − q(0)| / |q(0)| of a series column (e.g. `energy_balance`).
pub fn max_relative_drift(dir: &Path, name: &str) -> Result<f64, RunError> {
    let q = series_column(dir, name)?;
    let Some(&q0) = q.first() else {
        return Err(RunError::Output(format!(
            "series.csv has no rows of {name}"
        )));
    };
    Ok(q.iter().map(|v| ((v - q0) / q0).abs()).fold(0.0, f64::max))
}

/// The energy budget of a blast: the largest |E(t) − E(0)| / E(0) of the series column
/// `energy_balance`, where E(0) is the chemical energy the charge holds at t = 0 (kinetic +
/// internal + strain + dissipated must keep all of it as the gas expands). A non-finite row
/// makes the error NaN, which no target accepts; an E(0) that is not a positive energy is an
/// error.
pub fn chemical_energy_error(dir: &Path) -> Result<f64, RunError> {
    let balance = series_column(dir, "energy_balance")?;
    let e0 = *balance
        .first()
        .ok_or_else(|| RunError::Output("empty series".into()))?;
    if !(e0.is_finite() && e0 > 0.0) {
        return Err(RunError::Output(format!(
            "the energy at t = 0 is {e0} J; expected the charge's chemical energy (> 0)"
        )));
    }
    Ok(balance
        .iter()
        .map(|e| (e - e0).abs() / e0)
        .fold(0.0, |m: f64, x| if x.is_nan() { x } else { m.max(x) }))
}

#[cfg(test)]
mod tests {
    use super::interpolate;

    #[test]
    fn interpolation_is_linear_inside_the_series_and_nan_outside() {
        let (t, v) = ([0.0, 1.0, 3.0], [0.0, 2.0, 0.0]);
        assert_eq!(interpolate(&t, &v, 0.0), 0.0);
        assert_eq!(interpolate(&t, &v, 0.5), 1.0);
        assert_eq!(interpolate(&t, &v, 2.0), 1.0);
        assert_eq!(interpolate(&t, &v, 3.0), 0.0);
        assert!(interpolate(&t, &v, 3.5).is_nan());
        assert!(interpolate(&t, &v, -0.5).is_nan());
        assert!(interpolate(&[], &[], 0.0).is_nan());
    }
}
