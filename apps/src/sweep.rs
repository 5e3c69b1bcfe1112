//! `pdsph sweep`: a verification case over a grid of choices — what accuracy costs in time.
//!
//! A **sweep file** (TOML, `sweeps/*.toml`) names a verification, the scene it starts from and
//! the axes of choices; every point of the product of the axes (first axis slowest) is a scene
//! of its own — the base scene with its own `[[sweep]]` removed, then `fixed`, `remove` and the
//! point's values applied — run by the driver of `pdsph run` into `OUT/<sweep>/<point>/` (its
//! scene as `scene.toml` beside the outputs, so `pdsph run OUT/<sweep>/<point>/scene.toml`
//! repeats it). For each run the verification's error, the wall time (particle generation,
//! bond or neighbour build, the solve and the outputs: what a user waits for) and the peak
//! resident memory of the run are recorded.
//!
//! ```toml
//! case = "sod"                             # the verification that measures the error
//! scene = "../scenes/shock-tube-sod.toml"  # relative to the sweep file
//! title = "Sod shock tube"
//! convergence = "spacing"                  # observed orders along this (numeric) axis
//! targets = [0.01, 0.005]                  # "for this error use …" in the report
//! problem = []                             # axes that define the problem, not a choice
//! remove = ["output.plots"]                # keys dropped from the scene
//! [fixed]                                  # keys set in every point
//! "time.cfl" = 0.3
//! [[axis]]
//! name = "spacing"                         # the CSV column
//! values = [0.005, 0.0025]
//! scale = { "lattice.spacing" = 1.0, "bodies.right.spacing" = 8.0 }  # key = value × factor
//! [[axis]]
//! name = "precision"
//! key = "precision"                        # one scene key takes the value
//! values = ["f64", "f32"]
//! ```
//!
//! An axis sets its values by exactly one of `key` (one dotted scene key), `keys` (several keys,
//! the same value), `scale` (a table key → factor: each key gets value × factor; numeric values)
//! or `threads = true` (the run's worker threads). `labels` name the values (default: the value
//! itself; required for table values such as a whole `solver`).
//!
//! The verifications ([`Verification`]) and their error measures (`error = "…"`, the first is
//! the default): `soil-column` — `linear`, |u_top / (p z / M) − 1| of the top set (Sec. 5.1),
//! or `finite_strain`, against our formulation's own exact (1 − e^(−p/M)) z;
//! `soil-column-dynamic` — `period`, |T / (4 H / c_p) − 1| of the undamped step response, or
//! `amplitude`, |u_max / (2 p H / M) − 1|; `sod` — `l1_rho`,
//! `l1_u`, `l1_p`, the L1 errors against the exact Riemann solution, normalised by the initial
//! state's L1 norm over the tube (by |u*| × length for u); `gas-ball` — `energy`, the largest
//! relative drift of total energy; `material-point` — `path_stress`, a Drucker–Prager point
//! along a strain path against fine f64 steps ([`crate::material_point`]; no scene: the
//! `[material_point]` table is the base and axis keys are relative to it); `buried-charge` —
//! `bubble`, |h(0.5 ms) / h_ref − 1| of the scene's `surface_rise` (else its `ejecta_height`),
//! against the sweep file's `reference = h_ref` (m: the finest run one could afford; there is
//! no exact answer, so this is a convergence study, and `reference` is refused for the other
//! verifications); `shell` —
//! `mean_stress`, |σ_m / (p a³/(b³ − a³)) − 1| of the pressurised shell's wall against Lamé, or
//! `hoop`, the mid-wall hoop stress against Lamé ([`crate::shell`]).
//!
//! Outputs ([`write_outputs`]): `OUT/<sweep>.csv` with the header
//! `case,<one column per axis>,error,wall_s,peak_mib` (a failed run has `NaN` error; why it
//! failed is printed and in the report), `OUT/<sweep>.png` (error against wall time on log–log
//! axes, the Pareto front marked) and, with `--report FILE`, the accuracy–cost report
//! ([`report`]): tables, plots, observed orders and a recommendation per target, with the PNG
//! and CSV copied beside it.
//!
//! Peak memory: on Linux the kernel's high-water mark of the process is reset before each run
//! (`/proc/self/clear_refs`, value 5) and read after it (`VmHWM`). The reset sets the mark to
//! the *current* resident size, which includes the process's baseline and whatever the
//! allocator kept from earlier runs; with glibc the free memory of its heaps is handed back
//! first (`malloc_trim`), so what remains is the baseline and fragmentation. A run's figure is
//! an upper bound of its own peak that can still creep a little along a sweep; to measure one
//! choice alone, sweep it alone. Elsewhere it is `NaN`. Wall time is the whole run as the driver does it, including the verification's own
//! reading of the outputs (the soil column regenerates its particles to find the top set's
//! height: a fraction of a second at 5,120 particles).
//!
//! Keys in `[fixed]` must be quoted when dotted (`"time.cfl" = 0.3`): unquoted, TOML reads
//! `time.cfl` as a table `time = { cfl = … }`, which would replace the scene's whole `[time]`;
//! a `fixed` table that would drop keys of the scene's table is refused. The convergence axis
//! holds a size h (larger is coarser: a spacing, an increment), each value once. `scale` writes
//! floats.

use crate::driver::RunError;
use crate::driver::cases::{
    BUBBLE_TIME, CaseRun, bubble_probe, interpolate, max_relative_drift, run_listed, series_column,
};
use crate::material_point::{MaterialPointConfig, StressPath};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png_log_log};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::{Pipeline, Scene, SceneSource};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What can go wrong before or around the runs (a run's own failure is a result, not this).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file cannot be read or is not a valid sweep (exit code 2).
    #[error("{}: {message}", file.display())]
    Input {
        /// The sweep file.
        file: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A point's scene is invalid (exit code 2).
    #[error("{}: point {point}: {message}", file.display())]
    Scene {
        /// The sweep file.
        file: PathBuf,
        /// The point's label.
        point: String,
        /// The scene's diagnostics.
        message: String,
    },
    /// An output could not be written, or every run failed (exit code 1).
    #[error("{0}")]
    Output(String),
}

impl SweepError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            SweepError::Input { .. } | SweepError::Scene { .. } => 2,
            SweepError::Output(_) => 1,
        }
    }
}

/// The verification a sweep measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verification {
    /// The confined soil column of Sec. 5.1: |u_top / (p z / M) − 1| of the `loads.top` set.
    SoilColumn,
    /// The confined column under an undamped step load: the period error against 4 H / c_p
    /// (or the overshoot's against 2 p H / M).
    SoilColumnDynamic,
    /// A 1D Riemann problem of two ideal-gas bodies: the L1 error of ρ against the exact
    /// solution over the L1 norm of the exact ρ.
    Sod,
    /// A gas expanding into vacuum: the largest |E(t) − E(0)| / E(0) of `energy_balance`.
    GasBall,
    /// A Drucker–Prager material point along a strain path against fine f64 steps
    /// ([`crate::material_point`]); no scene.
    MaterialPoint,
    /// A buried charge's soil bubble (the scene's `surface_rise`, else its `ejecta_height`) at
    /// 0.5 ms against the
    /// sweep's `reference` (the finest resolution one could afford): a convergence study.
    BuriedCharge,
    /// The pressurised shell of Sec. 5.2 ([`crate::shell`]): the wall's volume-averaged mean
    /// stress (or the mid-wall hoop stress) against Lamé.
    Shell,
}

impl Verification {
    /// The name in sweep files.
    pub fn name(self) -> &'static str {
        match self {
            Verification::SoilColumn => "soil-column",
            Verification::SoilColumnDynamic => "soil-column-dynamic",
            Verification::Sod => "sod",
            Verification::GasBall => "gas-ball",
            Verification::MaterialPoint => "material-point",
            Verification::BuriedCharge => "buried-charge",
            Verification::Shell => "shell",
        }
    }

    /// The error measures it offers; the first is the default.
    pub fn measures(self) -> &'static [&'static str] {
        match self {
            Verification::SoilColumn => &["linear", "finite_strain"],
            Verification::SoilColumnDynamic => &["period", "amplitude"],
            Verification::Sod => &["l1_rho", "l1_u", "l1_p"],
            Verification::GasBall => &["energy"],
            Verification::MaterialPoint => &["path_stress"],
            Verification::BuriedCharge => &["bubble"],
            Verification::Shell => &["mean_stress", "hoop"],
        }
    }

    /// What the error measure `measure` means.
    pub fn error_meaning(self, measure: &str) -> &'static str {
        match (self, measure) {
            (Verification::SoilColumn, "finite_strain") => {
                "|u_top / ((1 − exp(−p/M)) z) − 1| of the top set"
            }
            (Verification::SoilColumn, _) => "|u_top / (p z / M) − 1| of the top set",
            (Verification::SoilColumnDynamic, "amplitude") => "|u_max / (2 p H / M) − 1|",
            (Verification::SoilColumnDynamic, _) => {
                "|T / (4 H / c_p) − 1| of the top's oscillation"
            }
            (Verification::Sod, "l1_u") => "L1 error of u / (|u*| × tube length)",
            (Verification::Sod, "l1_p") => "L1 error of p / initial ∫ p dx",
            (Verification::Sod, _) => "L1 error of ρ / L1 norm of the exact ρ",
            (Verification::GasBall, _) => "largest |E(t) − E(0)| / E(0)",
            (Verification::MaterialPoint, _) => {
                "largest ‖σ − σ_ref‖ at 10 checkpoints / largest ‖σ_ref‖"
            }
            (Verification::BuriedCharge, _) => {
                "|h(0.5 ms) / h_ref − 1| of the soil bubble, h_ref the sweep's reference"
            }
            (Verification::Shell, "hoop") => {
                "|σ_θθ / σ_θθ,Lamé − 1| averaged over the mid-wall particles"
            }
            (Verification::Shell, _) => "|σ_m / (p a³/(b³ − a³)) − 1| of the wall's mean stress",
        }
    }

    fn measure(
        self,
        measure: &str,
        reference: Option<f64>,
        r: &CaseRun<'_>,
    ) -> Result<f64, RunError> {
        match self {
            Verification::SoilColumn => {
                let (z, u_top, linear) = crate::soil_column::static_error(r)?;
                if measure == "finite_strain" {
                    // Our finite-strain formulation's exact answer in uniaxial strain under a
                    // dead load (σ = M ln F): u = (1 − e^(−p/M)) z, a relative p/2M below
                    // p z / M.
                    let s = &r.case.scene;
                    let m = crate::soil_column::p_wave_modulus(s)?;
                    let p = crate::soil_column::top_pressure(s)?;
                    Ok((u_top / (-(-p / m).exp_m1() * z) - 1.0).abs())
                } else {
                    Ok(linear.abs())
                }
            }
            Verification::SoilColumnDynamic => {
                let resp = crate::soil_column::dynamic_response(r)?;
                Ok(if measure == "amplitude" {
                    resp.amplitude_error().abs()
                } else {
                    resp.period_error().abs()
                })
            }
            Verification::Sod => {
                let (cfg, _) = crate::shock_tube::problem(r.case).map_err(RunError::Output)?;
                let run = crate::shock_tube::verify(r, &cfg)?;
                let exact = run
                    .exact
                    .ok_or_else(|| RunError::Output("no exact comparison".into()))?;
                // Normalise by the initial state's L1 norm over the tube (what the exact
                // solution's norm is for ρ, which the waves only move around).
                let (wl, wr) = (cfg.x_interface - cfg.x_min, cfg.x_max - cfg.x_interface);
                let norm = |l: f64, r: f64| (l * wl + r * wr).abs();
                Ok(match measure {
                    "l1_u" => exact.l1_u / exact.u_star_exact.abs() / (wl + wr),
                    "l1_p" => exact.l1_p / norm(cfg.left.p, cfg.right.p),
                    _ => exact.l1_rho / norm(cfg.left.rho, cfg.right.rho),
                })
            }
            Verification::GasBall => max_relative_drift(&r.dir, "energy_balance"),
            Verification::MaterialPoint => Err(RunError::Output(
                "the material point is not a scene case".into(),
            )),
            Verification::BuriedCharge => {
                let h_ref = reference.ok_or_else(|| {
                    RunError::Output("buried-charge needs the sweep's reference".into())
                })?;
                let probe = bubble_probe(&r.case.scene).ok_or_else(|| {
                    RunError::Output("the scene records no surface_rise or ejecta_height".into())
                })?;
                let t = series_column(&r.dir, "time")?;
                let h = series_column(&r.dir, probe.column)?;
                let at = interpolate(&t, &h, BUBBLE_TIME);
                if at.is_nan() {
                    return Err(RunError::Output(format!(
                        "the series ends at t = {:e} s, before the bubble's {BUBBLE_TIME:e} s \
                         (or its height there is not a number)",
                        t.last().copied().unwrap_or(0.0)
                    )));
                }
                Ok((at / h_ref - 1.0).abs())
            }
            Verification::Shell => {
                let v = crate::shell::verify(r)?;
                Ok(if measure == "hoop" {
                    v.hoop_error().abs()
                } else {
                    v.mean_error().abs()
                })
            }
        }
    }
}

/// A sweep file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// The verification.
    pub case: Verification,
    /// The base scene, relative to the sweep file (every case but `material-point`).
    #[serde(default)]
    pub scene: Option<PathBuf>,
    /// The base configuration of a `material-point` sweep
    /// ([`crate::material_point::MaterialPointConfig`]); axis keys are relative to it.
    #[serde(default)]
    pub material_point: Option<toml::Table>,
    /// The error measure (default the verification's first, see [`Verification::measures`]).
    #[serde(default)]
    pub error: Option<String>,
    /// A title for the report (default: the sweep's name).
    #[serde(default)]
    pub title: Option<String>,
    /// A paragraph for the report.
    #[serde(default)]
    pub description: Option<String>,
    /// Dotted scene keys set in every point.
    #[serde(default)]
    pub fixed: toml::Table,
    /// Dotted scene keys removed in every point.
    #[serde(default)]
    pub remove: Vec<String>,
    /// The numeric axis along which observed orders are reported.
    #[serde(default)]
    pub convergence: Option<String>,
    /// Error targets for the report's recommendations.
    #[serde(default)]
    pub targets: Vec<f64>,
    /// The reference value a convergence study compares with (`buried-charge`: the bubble
    /// height at 0.5 ms of the finest run one could afford, m); required there, refused
    /// elsewhere.
    #[serde(default)]
    pub reference: Option<f64>,
    /// Axes that define the problem rather than a choice of method (a strain path, an
    /// equation of state): Pareto fronts and recommendations are made per problem.
    #[serde(default)]
    pub problem: Vec<String>,
    /// Worker threads when no axis sets them (default: the command's `--threads`, else all
    /// cores).
    #[serde(default)]
    pub threads: Option<usize>,
    /// The axes.
    #[serde(rename = "axis")]
    pub axes: Vec<Axis>,
}

/// One axis of choices.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Its CSV column.
    pub name: String,
    /// Its values.
    pub values: Vec<toml::Value>,
    /// One label per value (default: the value).
    #[serde(default)]
    pub labels: Option<Vec<String>>,
    /// One scene key takes the value.
    #[serde(default)]
    pub key: Option<String>,
    /// Several scene keys take the value.
    #[serde(default)]
    pub keys: Option<Vec<String>>,
    /// Scene key → factor: each key takes value × factor.
    #[serde(default)]
    pub scale: Option<toml::Table>,
    /// The value is the run's worker-thread count.
    #[serde(default)]
    pub threads: bool,
}

/// One point of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Its folder name: the labels joined by `-`.
    pub label: String,
    /// The label of each axis's value, in axis order.
    pub choices: Vec<String>,
    /// The numeric value of each axis's value (`None` for strings and tables).
    pub numbers: Vec<Option<f64>>,
    /// The scene keys it sets.
    pub overrides: Vec<(String, toml::Value)>,
    /// Worker threads, if an axis sets them.
    pub threads: Option<usize>,
}

/// A sweep read and checked.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Its name (the file stem): the `case` column and the output names.
    pub name: String,
    /// The sweep file.
    pub file: PathBuf,
    /// Its source (for the provenance).
    pub source: SceneSource,
    /// The parsed file.
    pub spec: SweepFile,
    /// The base scene's path (`None` for the material point).
    pub scene_path: Option<PathBuf>,
    /// The base scene as a table (its `[[sweep]]` removed), or the material point's
    /// configuration.
    base: toml::Table,
    /// The points, first axis slowest.
    pub points: Vec<Point>,
}

fn value_label(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// Sets the dotted `key` of `doc` to `value`; every parent table must exist.
fn set_key(doc: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) || parts[0] == "sweep" {
        return Err(format!("{key:?} is not a key path of the scene"));
    }
    let mut table = doc;
    for (k, p) in parts[..parts.len() - 1].iter().enumerate() {
        table = match table.get_mut(*p) {
            Some(toml::Value::Table(t)) => t,
            _ => {
                return Err(format!(
                    "{key:?}: the scene has no table {:?}",
                    parts[..=k].join(".")
                ));
            }
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Merges `over` into `base`, table by table (a value of `over` replaces the one of `base`).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The value at the dotted `key` of `doc`, if any.
fn get_key<'a>(doc: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = doc.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Removes the dotted `key` of `doc`; it must exist.
fn remove_key(doc: &mut toml::Table, key: &str) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    for p in &parts[..parts.len() - 1] {
        table = match table.get_mut(*p) {
            Some(toml::Value::Table(t)) => t,
            _ => return Err(format!("the scene has no key {key:?}")),
        };
    }
    table
        .remove(parts[parts.len() - 1])
        .map(|_| ())
        .ok_or_else(|| format!("the scene has no key {key:?}"))
}

impl Sweep {
    /// Reads and checks a sweep file and its base scene (no point is run or validated yet:
    /// [`Sweep::scene`] validates a point's scene).
    pub fn load(file: impl AsRef<Path>) -> Result<Sweep, SweepError> {
        let file = file.as_ref().to_path_buf();
        let input = |message: String| SweepError::Input {
            file: file.clone(),
            message,
        };
        let text = std::fs::read_to_string(&file)
            .map_err(|e| input(format!("cannot read the sweep file: {e}")))?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| input(format!("TOML syntax: {}", e.message())))?;
        let spec: SweepFile =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let path = e.path().to_string();
                let msg = e.into_inner().message().trim().to_string();
                if path == "." {
                    input(msg)
                } else {
                    input(format!("{path}: {msg}"))
                }
            })?;
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        if let Some(m) = &spec.error
            && !spec.case.measures().contains(&m.as_str())
        {
            return Err(input(format!(
                "error: {m:?} is not an error measure of {} (expected one of {})",
                spec.case.name(),
                spec.case.measures().join(", ")
            )));
        }
        if spec.axes.is_empty() {
            return Err(input("axis: expected at least one [[axis]] table".into()));
        }
        match (spec.case, spec.reference) {
            (Verification::BuriedCharge, Some(r)) if r.is_finite() && r != 0.0 => {}
            (Verification::BuriedCharge, r) => {
                return Err(input(format!(
                    "reference: {}; buried-charge compares with it (expected the finest \
                     run's bubble height at 0.5 ms, a finite non-zero number in m)",
                    r.map_or("missing".to_string(), |r| format!("{r} is unusable"))
                )));
            }
            (_, Some(_)) => {
                return Err(input(format!(
                    "reference: {} measures against an exact answer (expected no reference)",
                    spec.case.name()
                )));
            }
            (_, None) => {}
        }
        for (i, t) in spec.targets.iter().enumerate() {
            if !(*t > 0.0) || !t.is_finite() {
                return Err(input(format!(
                    "targets[{i}]: {t} is not an error target (expected a positive number)"
                )));
            }
        }
        if spec.threads == Some(0) {
            return Err(input("threads: expected at least 1".into()));
        }
        let mut names: Vec<&str> = vec!["case", "error", "wall_s", "peak_mib"];
        for (i, a) in spec.axes.iter().enumerate() {
            let at = |m: &str| input(format!("axis[{i}] ({}): {m}", a.name));
            if a.name.is_empty() || a.name.contains([',', '"', '\n']) {
                return Err(at(
                    "name: expected a non-empty CSV column name without , or \"",
                ));
            }
            if names.contains(&a.name.as_str()) {
                return Err(at("name: already taken by another column"));
            }
            names.push(&a.name);
            if a.values.is_empty() {
                return Err(at("values: expected at least one value"));
            }
            let setters = a.key.is_some() as u8
                + a.keys.is_some() as u8
                + a.scale.is_some() as u8
                + a.threads as u8;
            if setters != 1 {
                return Err(at(
                    "expected exactly one of key, keys, scale or threads = true (what the values set)",
                ));
            }
            if let Some(l) = &a.labels
                && l.len() != a.values.len()
            {
                return Err(at(&format!(
                    "labels: {} labels for {} values (expected one per value)",
                    l.len(),
                    a.values.len()
                )));
            }
            if a.labels.is_none()
                && let Some(k) = a.values.iter().position(|v| value_label(v).is_none())
            {
                return Err(at(&format!(
                    "values[{k}]: a table or array needs labels (expected labels = [..])"
                )));
            }
            let labels: Vec<String> = a
                .values
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    a.labels
                        .as_ref()
                        .map(|l| l[k].clone())
                        .or_else(|| value_label(v))
                        .unwrap_or_default()
                })
                .collect();
            for (k, l) in labels.iter().enumerate() {
                // Labels name folders and fill CSV cells.
                if l.is_empty()
                    || l == "."
                    || l == ".."
                    || l.contains(['/', '\\', ',', '"', '\n', '\r'])
                {
                    return Err(at(&format!(
                        "labels[{k}]: {l:?} (expected a non-empty label without / \\ , \" or a line break, usable as a folder name and a CSV cell)"
                    )));
                }
                if labels[..k].contains(l) {
                    return Err(at(&format!(
                        "labels[{k}]: {l:?} twice (expected one label per value)"
                    )));
                }
            }
            if (a.scale.is_some() || a.threads)
                && let Some(k) = a.values.iter().position(|v| number(v).is_none())
            {
                return Err(at(&format!("values[{k}]: expected a number")));
            }
            if let Some(s) = &a.scale {
                for (k, f) in s {
                    if number(f).is_none() {
                        return Err(at(&format!("scale.{k:?}: expected a number (the factor)")));
                    }
                }
            }
            if a.threads
                && let Some(k) = a
                    .values
                    .iter()
                    .position(|v| !matches!(v, toml::Value::Integer(n) if *n >= 1))
            {
                return Err(at(&format!("values[{k}]: expected a thread count ≥ 1")));
            }
        }
        if let Some(c) = &spec.convergence {
            let Some(a) = spec.axes.iter().find(|a| &a.name == c) else {
                return Err(input(format!(
                    "convergence: {c:?} is not the name of an axis"
                )));
            };
            if a.values.iter().any(|v| !number(v).is_some_and(|x| x > 0.0)) {
                return Err(input(format!(
                    "convergence: axis {c:?} needs positive numeric values"
                )));
            }
            let h: Vec<f64> = a.values.iter().filter_map(number).collect();
            if (1..h.len()).any(|k| h[..k].contains(&h[k])) {
                return Err(input(format!(
                    "convergence: axis {c:?} repeats a value (expected each size once)"
                )));
            }
        }
        for (i, p) in spec.problem.iter().enumerate() {
            if !spec.axes.iter().any(|a| &a.name == p) {
                return Err(input(format!(
                    "problem[{i}]: {p:?} is not the name of an axis"
                )));
            }
            if spec.convergence.as_ref() == Some(p) {
                return Err(input(format!(
                    "problem[{i}]: {p:?} is the convergence axis (a choice of resolution, not a problem)"
                )));
            }
        }
        let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let (scene_path, mut base) = match (&spec.scene, &spec.material_point, spec.case) {
            (None, t, Verification::MaterialPoint) => {
                // The defaults written out, so that a table such as [material_point.material]
                // overrides single keys of Table 1 instead of having to give all of them.
                let mut base = match toml::Value::try_from(MaterialPointConfig::default()) {
                    Ok(toml::Value::Table(d)) => d,
                    _ => toml::Table::new(),
                };
                merge(&mut base, t.clone().unwrap_or_default());
                (None, base)
            }
            (Some(_), _, Verification::MaterialPoint) => {
                return Err(input(
                    "scene: the material point runs no scene (expected [material_point])".into(),
                ));
            }
            (_, Some(_), _) => {
                return Err(input(format!(
                    "material_point: only for case = \"material-point\", not {:?}",
                    spec.case.name()
                )));
            }
            (None, None, _) => {
                return Err(input(format!(
                    "scene: expected the base scene of case {:?}",
                    spec.case.name()
                )));
            }
            (Some(scene), None, _) => {
                let scene_path = dir.join(scene);
                let scene_text = std::fs::read_to_string(&scene_path).map_err(|e| {
                    input(format!("scene: cannot read {}: {e}", scene_path.display()))
                })?;
                let base: toml::Table = toml::from_str(&scene_text).map_err(|e| {
                    input(format!(
                        "scene: {}: TOML syntax: {}",
                        scene_path.display(),
                        e.message()
                    ))
                })?;
                (Some(scene_path), base)
            }
        };
        base.remove("sweep");
        for (k, v) in &spec.fixed {
            if let (toml::Value::Table(new), Some(toml::Value::Table(old))) = (v, get_key(&base, k))
            {
                let dropped: Vec<&str> = old
                    .keys()
                    .filter(|o| !new.contains_key(*o))
                    .map(String::as_str)
                    .collect();
                if !dropped.is_empty() {
                    return Err(input(format!(
                        "fixed.{k}: would replace the scene's table [{k}] and drop its keys {} (quote a dotted key, \"{k}.name\" = …, to set one key)",
                        dropped.join(", ")
                    )));
                }
            }
            set_key(&mut base, k, v.clone()).map_err(|m| input(format!("fixed: {m}")))?;
        }
        for (i, k) in spec.remove.iter().enumerate() {
            remove_key(&mut base, k).map_err(|m| input(format!("remove[{i}]: {m}")))?;
        }
        let points = Self::points(&spec);
        Ok(Sweep {
            name,
            source: SceneSource::from_text(&file, &text),
            file,
            spec,
            scene_path,
            base,
            points,
        })
    }

    fn points(spec: &SweepFile) -> Vec<Point> {
        let mut points = vec![Point {
            label: String::new(),
            choices: Vec::new(),
            numbers: Vec::new(),
            overrides: Vec::new(),
            threads: None,
        }];
        for a in &spec.axes {
            let mut next = Vec::new();
            for p in &points {
                for (k, v) in a.values.iter().enumerate() {
                    let label = a
                        .labels
                        .as_ref()
                        .map(|l| l[k].clone())
                        .or_else(|| value_label(v))
                        .unwrap_or_default();
                    let mut q = p.clone();
                    q.label = if q.label.is_empty() {
                        label.clone()
                    } else {
                        format!("{}-{label}", q.label)
                    };
                    q.choices.push(label);
                    q.numbers.push(number(v));
                    if let Some(key) = &a.key {
                        q.overrides.push((key.clone(), v.clone()));
                    }
                    for key in a.keys.iter().flatten() {
                        q.overrides.push((key.clone(), v.clone()));
                    }
                    for (key, f) in a.scale.iter().flatten() {
                        let x = number(v).unwrap_or(f64::NAN) * number(f).unwrap_or(f64::NAN);
                        q.overrides.push((key.clone(), toml::Value::Float(x)));
                    }
                    if a.threads {
                        q.threads = number(v).map(|n| n as usize);
                    }
                    next.push(q);
                }
            }
            points = next;
        }
        points
    }

    /// The scene text of a point: the base scene with the point's values set.
    pub fn scene_text(&self, point: &Point) -> Result<String, SweepError> {
        let mut doc = self.base.clone();
        for (k, v) in &point.overrides {
            set_key(&mut doc, k, v.clone()).map_err(|message| SweepError::Scene {
                file: self.file.clone(),
                point: point.label.clone(),
                message,
            })?;
        }
        toml::to_string(&doc).map_err(|e| SweepError::Scene {
            file: self.file.clone(),
            point: point.label.clone(),
            message: e.to_string(),
        })
    }

    /// The validated scene of a point (its file name is the base scene's, so relative paths in
    /// it resolve as in the base scene).
    pub fn scene(&self, point: &Point) -> Result<Scene, SweepError> {
        let Some(scene_path) = &self.scene_path else {
            return Err(SweepError::Scene {
                file: self.file.clone(),
                point: point.label.clone(),
                message: "the material point runs no scene".into(),
            });
        };
        let text = self.scene_text(point)?;
        Scene::from_source(SceneSource::from_text(scene_path, &text)).map_err(|e| {
            SweepError::Scene {
                file: self.file.clone(),
                point: point.label.clone(),
                message: format!(
                    "{e}\n(line and column are those of the point's scene, the base scene with the point's values, which a run writes to OUT/{}/{}/scene.toml)",
                    self.name, point.label
                ),
            }
        })
    }

    /// The error measure in use.
    pub fn measure(&self) -> &str {
        self.spec
            .error
            .as_deref()
            .unwrap_or(self.spec.case.measures()[0])
    }

    /// What the error column means.
    pub fn error_meaning(&self) -> &'static str {
        self.spec.case.error_meaning(self.measure())
    }

    /// The material-point configuration of a point, checked.
    pub fn material_point(&self, point: &Point) -> Result<MaterialPointConfig, SweepError> {
        let text = self.scene_text(point)?;
        let fail = |message: String| SweepError::Scene {
            file: self.file.clone(),
            point: point.label.clone(),
            message,
        };
        let table: toml::Table = toml::from_str(&text).map_err(|e| fail(e.to_string()))?;
        let cfg: MaterialPointConfig = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let path = e.path().to_string();
                fail(format!(
                    "material_point{}: {}",
                    if path == "." {
                        String::new()
                    } else {
                        format!(".{path}")
                    },
                    e.into_inner().message().trim()
                ))
            })?;
        crate::material_point::check(&cfg).map_err(|m| fail(format!("material_point.{m}")))?;
        Ok(cfg)
    }

    /// Validates every point's scene (or material-point configuration) without running it.
    pub fn check(&self) -> Result<(), SweepError> {
        for p in &self.points {
            if self.spec.case == Verification::MaterialPoint {
                self.material_point(p)?;
            } else {
                self.scene(p)?;
            }
        }
        Ok(())
    }
}

/// What one run gave.
#[derive(Clone, Debug)]
pub struct Measurement {
    /// The point.
    pub point: Point,
    /// Its error (`NaN` if it failed).
    pub error: f64,
    /// Wall time of the whole run (s).
    pub wall_s: f64,
    /// Peak resident memory during the run (MiB; `NaN` where not measurable).
    pub peak_mib: f64,
    /// Particles.
    pub particles: usize,
    /// Steps (explicit) or iterations/increments (static) at the end.
    pub steps: u64,
    /// Threads used.
    pub threads: usize,
    /// Why it failed, if it did.
    pub failure: Option<String>,
}

/// A sweep's runs.
#[derive(Clone, Debug)]
pub struct SweepRuns {
    /// The sweep.
    pub sweep: Sweep,
    /// One measurement per point, in point order.
    pub runs: Vec<Measurement>,
}

/// Hands the free memory the allocator keeps back to the kernel, then resets the process's
/// high-water mark to its resident size; false where the reset is not available.
fn reset_peak_rss() -> bool {
    release_freed_memory();
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// glibc keeps freed blocks of earlier runs in its heaps (one per thread that allocated), and a
/// high-water mark reset starts from the resident size they hold, so a small run after a large
/// one reported the large one's memory. Measured (`pdsph sweep
/// sweeps/soil-column-time-step.toml sweeps/shell.toml`): the Δ = 0.125 m conservative-step run
/// after the eigenvalue one, 61.1 MiB without this and 45.7 MiB with it; the shell's Δ = 0.1 m
/// run after that sweep still reads 48.7 MiB against 18 MiB alone (what is not free — live
/// data, fragmentation — stays).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn release_freed_memory() {
    unsafe extern "C" {
        fn malloc_trim(pad: usize) -> std::ffi::c_int;
    }
    // SAFETY: malloc_trim takes no pointers and only returns the free pages of glibc's heaps
    // to the kernel; it is safe to call at any time.
    unsafe {
        malloc_trim(0);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn release_freed_memory() {}

/// What the report's peak-memory column is, as [`reset_peak_rss`] measures it here.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const PEAK_MEANING: &str =
    "reset before it, after the allocator returned what earlier runs freed: an upper bound";
#[cfg(all(target_os = "linux", not(target_env = "gnu")))]
const PEAK_MEANING: &str =
    "reset before it to the resident size, which holds what earlier runs left: an upper bound";
#[cfg(not(target_os = "linux"))]
const PEAK_MEANING: &str = "not measured on this platform: NaN";

fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Runs every point of `sweep` into `out/<sweep>/<point>/`; `threads` applies where neither an
/// axis nor the sweep file sets them (default all cores). A run that fails or blows up is a
/// result (error `NaN`, the reason kept); invalid scenes stop the sweep before anything runs.
pub fn run(sweep: Sweep, out: &Path, threads: Option<usize>) -> Result<SweepRuns, SweepError> {
    let material_point = sweep.spec.case == Verification::MaterialPoint;
    let mut scenes: Vec<Option<Scene>> = Vec::new();
    let mut configs = Vec::new();
    for p in &sweep.points {
        if material_point {
            configs.push(sweep.material_point(p)?);
            scenes.push(None);
        } else {
            scenes.push(Some(sweep.scene(p)?));
        }
    }
    let dir = out.join(&sweep.name);
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut runs = Vec::new();
    // Reference paths, shared by the points that differ only in increment and precision.
    let mut references: Vec<(MaterialPointConfig, StressPath)> = Vec::new();
    for (k, (point, scene)) in sweep.points.iter().zip(scenes).enumerate() {
        let threads = point
            .threads
            .or(sweep.spec.threads)
            .or(threads)
            .unwrap_or(all);
        // The material point's shared reference is computed before the reset, so that it does
        // not count in the first run's peak.
        let reference = match scene {
            None => Some(material_point_reference(&configs[k], &mut references)),
            Some(_) => None,
        };
        let measured = reset_peak_rss();
        let (result, wall_s) = match scene {
            None => match reference.expect("computed above for the material point") {
                Ok(r) => material_point_run(&configs[k], &r),
                Err(e) => (Err(e), 0.0),
            },
            Some(scene) => {
                let case = scene.cases[0].clone();
                let run_dir = dir.join(&point.label);
                std::fs::create_dir_all(&run_dir)
                    .and_then(|_| std::fs::write(run_dir.join("scene.toml"), &scene.source.text))
                    .map_err(|e| SweepError::Output(format!("{}: {e}", run_dir.display())))?;
                let t0 = Instant::now();
                let kind = sweep.spec.case;
                let measure = sweep.measure();
                let reference = sweep.spec.reference;
                let result = run_listed(
                    scene,
                    &[(point.label.clone(), case)],
                    &dir,
                    Some(threads),
                    "pdsph sweep",
                    |r| {
                        Ok((
                            kind.measure(measure, reference, r)?,
                            r.sim.reference().len(),
                            r.summary.steps,
                        ))
                    },
                );
                let wall_s = t0.elapsed().as_secs_f64();
                (
                    result.map(|r| r.results[0].1).map_err(|e| e.to_string()),
                    wall_s,
                )
            }
        };
        let peak_mib = if measured {
            peak_rss_mib().unwrap_or(f64::NAN)
        } else {
            f64::NAN
        };
        let m = match result {
            Ok((error, particles, steps)) => Measurement {
                point: point.clone(),
                error,
                wall_s,
                peak_mib,
                particles,
                steps,
                threads,
                failure: (!error.is_finite()).then(|| "the error is not finite".into()),
            },
            Err(e) => Measurement {
                point: point.clone(),
                error: f64::NAN,
                wall_s,
                peak_mib,
                particles: 0,
                steps: 0,
                threads,
                failure: Some(e),
            },
        };
        println!(
            "{} {:<40} error {:.3e}  {:>9} s  {:7.1} MiB{}",
            sweep.name,
            point.label,
            m.error,
            secs(m.wall_s),
            m.peak_mib,
            m.failure
                .as_ref()
                .map(|f| format!("  FAILED: {f}"))
                .unwrap_or_default()
        );
        runs.push(m);
    }
    if runs.iter().all(|m| m.failure.is_some()) {
        return Err(SweepError::Output(format!(
            "{}: every run failed (first: {})",
            sweep.file.display(),
            runs[0].failure.as_deref().unwrap_or("")
        )));
    }
    Ok(SweepRuns { sweep, runs })
}

/// The f64 reference path of `cfg`, computed once per path and material and kept in
/// `references`.
fn material_point_reference(
    cfg: &MaterialPointConfig,
    references: &mut Vec<(MaterialPointConfig, StressPath)>,
) -> Result<StressPath, String> {
    let key = |c: &MaterialPointConfig| {
        let mut c = c.clone();
        c.increment = 0.0;
        c.precision = String::new();
        c
    };
    if let Some((_, r)) = references.iter().find(|(c, _)| *c == key(cfg)) {
        return Ok(r.clone());
    }
    let r = crate::material_point::reference_path(cfg)?;
    references.push((key(cfg), r.clone()));
    Ok(r)
}

/// One material-point run against its `reference`: its (error, particles = 1, steps) and its
/// wall time, the mean over repeats of at least 50 ms in all (one update takes microseconds).
fn material_point_run(
    cfg: &MaterialPointConfig,
    reference: &StressPath,
) -> (Result<(f64, usize, u64), String>, f64) {
    use crate::material_point::{path_error, stress_path};
    let t0 = Instant::now();
    let mut repeats = 0u32;
    let mut path = Vec::new();
    while repeats == 0 || t0.elapsed().as_secs_f64() < 0.05 {
        path = match stress_path(cfg) {
            Ok(p) => p,
            Err(e) => return (Err(e), t0.elapsed().as_secs_f64()),
        };
        repeats += 1;
    }
    let wall_s = t0.elapsed().as_secs_f64() / f64::from(repeats);
    let steps = path.len() as u64 - 1;
    (Ok((path_error(&path, reference), 1, steps)), wall_s)
}

/// The indices of the runs on the Pareto front of (wall time, error): sorted by wall time,
/// each one more accurate than every cheaper run. Failed runs are never on it.
pub fn pareto_front(runs: &[Measurement]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..runs.len())
        .filter(|&i| runs[i].error.is_finite() && runs[i].failure.is_none())
        .collect();
    order.sort_by(|&a, &b| {
        runs[a]
            .wall_s
            .total_cmp(&runs[b].wall_s)
            .then(runs[a].error.total_cmp(&runs[b].error))
    });
    let mut best = f64::INFINITY;
    let mut front = Vec::new();
    for i in order {
        if runs[i].error < best {
            best = runs[i].error;
            front.push(i);
        }
    }
    front
}

/// The problem a run solves: the labels of the sweep's `problem` axes, `-`-joined (empty when
/// every axis is a choice).
pub fn problem_of(spec: &SweepFile, m: &Measurement) -> String {
    spec.axes
        .iter()
        .zip(&m.point.choices)
        .filter(|(a, _)| spec.problem.contains(&a.name))
        .map(|(_, c)| c.as_str())
        .collect::<Vec<_>>()
        .join("-")
}

/// The problems of a sweep in order of first appearance, each with the indices of its runs.
pub fn problems(runs: &SweepRuns) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, m) in runs.runs.iter().enumerate() {
        let p = problem_of(&runs.sweep.spec, m);
        match out.iter_mut().find(|(q, _)| *q == p) {
            Some((_, v)) => v.push(i),
            None => out.push((p, vec![i])),
        }
    }
    out
}

/// The Pareto front of each problem ([`pareto_front`] within it), as indices of the runs.
pub fn pareto_fronts(runs: &SweepRuns) -> Vec<(String, Vec<usize>)> {
    problems(runs)
        .into_iter()
        .map(|(p, idx)| {
            let sub: Vec<Measurement> = idx.iter().map(|&i| runs.runs[i].clone()).collect();
            let front = pareto_front(&sub).into_iter().map(|k| idx[k]).collect();
            (p, front)
        })
        .collect()
}

/// One observed order of convergence: between two runs that differ only on the convergence
/// axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Order {
    /// The other axes' labels, `-`-joined.
    pub group: String,
    /// Coarse and fine values of the convergence axis.
    pub h: (f64, f64),
    /// Their errors.
    pub errors: (f64, f64),
    /// ln(e_coarse / e_fine) / ln(h_coarse / h_fine).
    pub order: f64,
}

/// The observed orders along the sweep's convergence axis, per group of the other choices,
/// between successive values (coarse to fine).
pub fn observed_orders(runs: &SweepRuns) -> Vec<Order> {
    let Some(c) = &runs.sweep.spec.convergence else {
        return Vec::new();
    };
    let Some(axis) = runs.sweep.spec.axes.iter().position(|a| &a.name == c) else {
        return Vec::new();
    };
    let group_of = |m: &Measurement| {
        m.point
            .choices
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != axis)
            .map(|(_, s)| s.as_str())
            .collect::<Vec<_>>()
            .join("-")
    };
    let mut groups: Vec<String> = Vec::new();
    for m in &runs.runs {
        let g = group_of(m);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut out = Vec::new();
    for g in groups {
        let mut members: Vec<(f64, f64)> = runs
            .runs
            .iter()
            .filter(|m| group_of(m) == g && m.failure.is_none())
            .filter_map(|m| m.point.numbers[axis].map(|h| (h, m.error)))
            .collect();
        members.sort_by(|a, b| b.0.total_cmp(&a.0));
        for w in members.windows(2) {
            let ((h0, e0), (h1, e1)) = (w[0], w[1]);
            out.push(Order {
                group: g.clone(),
                h: (h0, h1),
                errors: (e0, e1),
                order: (e0 / e1).ln() / (h0 / h1).ln(),
            });
        }
    }
    out
}

fn provenance(runs: &SweepRuns) -> Provenance {
    let first = runs.runs.first();
    let swept = runs
        .sweep
        .spec
        .axes
        .iter()
        .any(|a| a.key.as_deref().is_some_and(|k| k == "precision"));
    let scene = runs.sweep.scene(&runs.sweep.points[0]).ok();
    let (precision, dimension, pipeline) = match &scene {
        Some(s) => {
            let c = &s.cases[0].scene;
            (
                c.precision.name().to_string(),
                c.dimension,
                Pipeline::of(c).labels(),
            )
        }
        None => (
            runs.sweep
                .material_point(&runs.sweep.points[0])
                .map(|c| c.precision)
                .unwrap_or_default(),
            3,
            vec!["material point".to_string()],
        ),
    };
    Provenance::new(
        "pdsph sweep",
        &runs.sweep.source,
        None,
        if swept { "swept" } else { &precision },
        dimension,
        first.map_or(1, |m| m.threads),
        pipeline,
    )
}

/// Writes `out/<sweep>.csv` and `out/<sweep>.png`; returns their paths.
pub fn write_outputs(runs: &SweepRuns, out: &Path) -> Result<(PathBuf, PathBuf), SweepError> {
    let name = &runs.sweep.name;
    let prov = provenance(runs);
    let csv = out.join(format!("{name}.csv"));
    let mut columns = vec!["case"];
    columns.extend(runs.sweep.spec.axes.iter().map(|a| a.name.as_str()));
    columns.extend(["error", "wall_s", "peak_mib"]);
    let io = |e: &dyn std::fmt::Display| SweepError::Output(e.to_string());
    let mut w = SeriesWriter::create(&csv, &columns, &prov).map_err(|e| io(&e))?;
    for m in &runs.runs {
        let mut labels = vec![name.as_str()];
        labels.extend(m.point.choices.iter().map(String::as_str));
        w.row_labelled(&labels, &[m.error, m.wall_s, m.peak_mib])
            .map_err(|e| io(&e))?;
    }
    let png = out.join(format!("{name}.png"));
    write_png_log_log(&png, &cost_plot(runs), &prov, (900, 600)).map_err(|e| io(&e))?;
    Ok((csv, png))
}

/// Error against wall time: one marker series per value of the first axis, the Pareto front
/// as a line.
fn cost_plot(runs: &SweepRuns) -> LinePlot {
    let axis = &runs.sweep.spec.axes[0];
    let mut series: Vec<Series> = Vec::new();
    for m in runs.runs.iter().filter(|m| m.failure.is_none()) {
        let label = format!("{} = {}", axis.name, m.point.choices[0]);
        let p = (m.wall_s, m.error);
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push(p),
            None => series.push(Series {
                label,
                points: vec![p],
                style: Style::Markers,
            }),
        }
    }
    for (p, front) in pareto_fronts(runs) {
        series.push(Series {
            label: if p.is_empty() {
                "Pareto front".into()
            } else {
                format!("Pareto front: {p}")
            },
            points: front
                .into_iter()
                .map(|i| (runs.runs[i].wall_s, runs.runs[i].error))
                .collect(),
            style: Style::Line,
        });
    }
    LinePlot {
        title: runs
            .sweep
            .spec
            .title
            .clone()
            .unwrap_or_else(|| runs.sweep.name.clone()),
        x_label: "wall time (s)".into(),
        y_label: format!("error: {}", runs.sweep.error_meaning()),
        series,
    }
}

/// Seconds: three significant digits below 0.1 s (a material point takes microseconds), two
/// decimals above.
fn secs(t: f64) -> String {
    if t < 0.1 {
        format!("{t:.2e}")
    } else {
        format!("{t:.2}")
    }
}

fn percent(e: f64) -> String {
    if e >= 1e-3 {
        format!("{:.3} %", 100.0 * e)
    } else {
        format!("{e:.2e}")
    }
}

/// The section of the accuracy–cost report for one sweep; `assets` is the folder the PNG and
/// CSV are referred to from the report.
pub fn report(runs: &SweepRuns, assets: &str) -> String {
    let sw = &runs.sweep;
    let spec = &sw.spec;
    let mut s = String::new();
    let title = spec.title.clone().unwrap_or_else(|| sw.name.clone());
    let _ = writeln!(s, "## {title}\n");
    if let Some(d) = &spec.description {
        let _ = writeln!(s, "{}\n", d.trim());
    }
    let _ = writeln!(
        s,
        "Sweep file `{}` (verification `{}`, base {}); error: {}. \
         Wall time is the whole run (generation, build, solve, outputs); peak memory is the \
         process's resident high-water mark during the run ({}). Data: [`{name}.csv`]({assets}/{name}.csv).\n",
        sw.file.display(),
        spec.case.name(),
        spec.scene
            .as_ref()
            .map_or("configuration `[material_point]`".to_string(), |p| format!(
                "scene `{}` (relative to the sweep file)",
                p.display()
            )),
        sw.error_meaning(),
        PEAK_MEANING,
        name = sw.name,
    );
    let front: Vec<usize> = pareto_fronts(runs)
        .into_iter()
        .flat_map(|(_, f)| f)
        .collect();
    let mut header = String::from("|");
    let mut rule = String::from("|");
    for a in &spec.axes {
        let _ = write!(header, " {} |", a.name);
        rule.push_str("---|");
    }
    header.push_str(" particles | steps | error | wall (s) | peak (MiB) | front |");
    rule.push_str("---:|---:|---:|---:|---:|:-:|");
    let _ = writeln!(s, "{header}\n{rule}");
    for (i, m) in runs.runs.iter().enumerate() {
        let mut row = String::from("|");
        for c in &m.point.choices {
            let _ = write!(row, " {c} |");
        }
        let err = match &m.failure {
            Some(f) => format!("failed: {}", f.replace('|', "/").replace('\n', " ")),
            None => format!("{:.3e}", m.error),
        };
        let _ = writeln!(
            s,
            "{row} {} | {} | {err} | {} | {:.0} | {} |",
            m.particles,
            m.steps,
            secs(m.wall_s),
            m.peak_mib,
            if front.contains(&i) { "●" } else { "" }
        );
    }
    let _ = writeln!(
        s,
        "\n![error against wall time]({assets}/{name}.png)\n",
        name = sw.name
    );
    let orders = observed_orders(runs);
    if !orders.is_empty() {
        let c = spec.convergence.as_deref().unwrap_or("");
        let _ = writeln!(
            s,
            "Observed orders along `{c}` (ln(e_coarse/e_fine)/ln(h_coarse/h_fine)):\n\n| other choices | {c} | errors | order |\n|---|---|---|---:|"
        );
        for o in &orders {
            let _ = writeln!(
                s,
                "| {} | {} → {} | {:.3e} → {:.3e} | {:.2} |",
                if o.group.is_empty() { "–" } else { &o.group },
                o.h.0,
                o.h.1,
                o.errors.0,
                o.errors.1,
                o.order
            );
        }
        s.push('\n');
    }
    let describe = |m: &Measurement| {
        spec.axes
            .iter()
            .zip(&m.point.choices)
            .filter(|(a, _)| !spec.problem.contains(&a.name))
            .map(|(a, c)| format!("{} = {c}", a.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (problem, idx) in problems(runs) {
        if !problem.is_empty() && !spec.targets.is_empty() {
            let _ = writeln!(s, "\nProblem {problem}:\n");
        }
        let ok = || {
            idx.iter()
                .map(|&i| &runs.runs[i])
                .filter(|m| m.failure.is_none())
        };
        for &t in &spec.targets {
            let best = ok()
                .filter(|m| m.error <= t)
                .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
            match best {
                Some(m) => {
                    let _ = writeln!(
                        s,
                        "- **For an error of {} or less** use {}: it costs {} s and {:.0} MiB (error {}).",
                        percent(t),
                        describe(m),
                        secs(m.wall_s),
                        m.peak_mib,
                        percent(m.error)
                    );
                }
                None => {
                    if let Some(m) = ok().min_by(|a, b| a.error.total_cmp(&b.error)) {
                        let _ = writeln!(
                            s,
                            "- **No run reached {}**; the most accurate, {}, gave {} in {} s.",
                            percent(t),
                            describe(m),
                            percent(m.error),
                            secs(m.wall_s)
                        );
                    }
                }
            }
        }
    }
    let failed = runs.runs.iter().filter(|m| m.failure.is_some()).count();
    if failed > 0 {
        let _ = writeln!(
            s,
            "\n{failed} of {} runs failed (see the table).",
            runs.runs.len()
        );
    }
    s.push('\n');
    s
}

/// The machine, as `/proc/cpuinfo` names it, and the cores available.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores available")
}

/// Writes the accuracy–cost report `path` from finished sweeps: a header (the command that
/// regenerates it, the machine, the commit), then one [`report`] section per sweep; each
/// sweep's CSV and PNG (from `out`) are copied into the folder `<path without .md>/` beside
/// it.
pub fn write_report(
    path: &Path,
    sweeps: &[SweepRuns],
    out: &Path,
    command: &str,
) -> Result<(), SweepError> {
    let io = |p: &Path, e: std::io::Error| SweepError::Output(format!("{}: {e}", p.display()));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "accuracy-cost".into());
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let assets = dir.join(&stem);
    std::fs::create_dir_all(&assets).map_err(|e| io(&assets, e))?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# What accuracy costs in time\n\n\
         Generated by `pdsph sweep` (issue 9); do not edit by hand — change the sweep files under \
         `sweeps/` and regenerate with\n\n```sh\n{command}\n```\n\n\
         Machine: {}. Build: pdsph {} (commit {}). Each run's error is measured against the \
         exact or reference answer of its verification; wall time and peak memory are of the \
         whole run. The Pareto front (● in the tables, the line in the plots) holds the runs \
         no cheaper run beats in accuracy.\n",
        machine(),
        pdsph_io::provenance::VERSION,
        pdsph_io::provenance::GIT_COMMIT,
    );
    for r in sweeps {
        for ext in ["csv", "png"] {
            let from = out.join(format!("{}.{ext}", r.sweep.name));
            let to = assets.join(format!("{}.{ext}", r.sweep.name));
            std::fs::copy(&from, &to).map_err(|e| io(&from, e))?;
        }
        s.push_str(&report(r, &stem));
    }
    std::fs::write(path, s).map_err(|e| io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(wall_s: f64, error: f64) -> Measurement {
        Measurement {
            point: Point {
                label: String::new(),
                choices: Vec::new(),
                numbers: Vec::new(),
                overrides: Vec::new(),
                threads: None,
            },
            error,
            wall_s,
            peak_mib: 1.0,
            particles: 1,
            steps: 1,
            threads: 1,
            failure: None,
        }
    }

    #[test]
    fn the_pareto_front_keeps_only_runs_no_cheaper_run_beats() {
        let mut failed = m(0.1, 1e-9);
        failed.failure = Some("blew up".into());
        let runs = vec![
            m(1.0, 1e-2),     // 0: cheapest
            m(2.0, 2e-2),     // 1: dominated by 0
            m(3.0, 1e-3),     // 2: on the front
            m(3.0, 5e-4),     // 3: same cost, more accurate: on it, 2 is not beaten by 3's cost
            m(4.0, f64::NAN), // 4: no error
            failed,           // 5: failed runs are never on it
            m(5.0, 5e-4),     // 6: a tie in error at a higher cost: off
        ];
        // Sorted by cost then error, 3 comes before 2 at equal cost and dominates it.
        assert_eq!(pareto_front(&runs), vec![0, 3]);
    }

    #[test]
    fn set_and_remove_name_the_missing_table_or_key() {
        let mut doc: toml::Table = toml::from_str("[a.b]\nc = 1\n").unwrap();
        set_key(&mut doc, "a.b.c", toml::Value::Integer(2)).unwrap();
        set_key(&mut doc, "a.b.d", toml::Value::Integer(3)).unwrap();
        assert_eq!(doc["a"]["b"]["c"].as_integer(), Some(2));
        assert_eq!(doc["a"]["b"]["d"].as_integer(), Some(3));
        let e = set_key(&mut doc, "a.x.c", toml::Value::Integer(1)).unwrap_err();
        assert!(e.contains("no table \"a.x\""), "{e}");
        assert!(set_key(&mut doc, "sweep.key", toml::Value::Integer(1)).is_err());
        assert!(set_key(&mut doc, "a..c", toml::Value::Integer(1)).is_err());
        remove_key(&mut doc, "a.b.d").unwrap();
        assert!(doc["a"]["b"].get("d").is_none());
        let e = remove_key(&mut doc, "a.b.d").unwrap_err();
        assert!(e.contains("no key \"a.b.d\""), "{e}");
        assert_eq!(get_key(&doc, "a.b.c").and_then(|v| v.as_integer()), Some(2));
        assert!(get_key(&doc, "a.q").is_none());
    }
}
