//! The driver loop: time stepping (or the static solve), outputs, guards, checkpoints and the
//! progress bar.
//!
//! Files written in the output folder (all with provenance):
//! - `frames.pvd` + `frames_NNNNNN.vtu`: the `[output.vtk]` fields;
//! - `series.csv`: `time`, `step`, then the `[output.series]` quantities and the probes'
//!   columns;
//! - `profile.NAME.csv`: `time`, `s` (or `r`), the profile's fields, one block per time;
//! - `NAME.png`: the `[output.plots]`, drawn at the end from the series and profiles;
//! - `checkpoint.bin`: the latest checkpoint (with `[output.checkpoint]` or `--checkpoint`);
//! - `blowup.pvd` + `blowup_000000.vtu`: the last frame when the guard stops a run.
//!
//! **Restart.** A checkpoint holds the scene's SHA-256 and case, the step, the time, the output
//! schedules' counters and the simulation's state, bit for bit. A restart restores all of them,
//! keeps the series rows and frames up to the checkpoint's time and continues: the state at the
//! end is bitwise the one of an uninterrupted run (test `tests/driver.rs`).

use super::{RunError, RunInfo, Simulation, View};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::provenance::Provenance;
use pdsph_io::scene::model::{self as sm, Field, ProfileField, ProfilePath};
use pdsph_io::scene::{Case, Scene};
use pdsph_io::vtk::FrameSeries;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Program name recorded in the provenance (e.g. `pdsph run`).
    pub program: String,
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads (recorded in the provenance; the caller installs the pool).
    pub threads: usize,
    /// Draw a progress bar (the binary passes "stderr is a terminal").
    pub progress: bool,
    /// Steps between checkpoints; overrides `[output.checkpoint]`.
    pub checkpoint_every: Option<u64>,
    /// Continue from `out/checkpoint.bin`.
    pub restart: bool,
    /// Relative energy jump that counts as a blow-up: |E − E₀| > `energy_jump` × the largest
    /// energy term seen (explicit runs; the scene's loads and dissipation are in the balance,
    /// so only a numerical instability moves it). Default 0.25.
    pub energy_jump: f64,
    /// Stop after this many steps of this invocation (a checkpoint is written there), to
    /// interrupt a run on purpose.
    pub max_steps: Option<u64>,
    /// Print the pipeline and the summary.
    pub verbose: bool,
}

impl RunOptions {
    /// Defaults for output in `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            program: "pdsph run".into(),
            out: out.into(),
            threads: rayon::current_num_threads(),
            progress: false,
            checkpoint_every: None,
            restart: false,
            energy_jump: 0.25,
            max_steps: None,
            verbose: false,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// What was built.
    pub info: RunInfo,
    /// Steps (explicit) or load increments (static) at the end.
    pub steps: u64,
    /// Simulated time at the end (s).
    pub time: f64,
    /// Whether the run reached its end (false when `max_steps` stopped it).
    pub finished: bool,
    /// Wall time of this invocation (s).
    pub wall_s: f64,
    /// VTK frames in the collection.
    pub frames: usize,
    /// Series rows written by this invocation.
    pub series_rows: usize,
    /// Files written (series, profiles, plots, checkpoint).
    pub files: Vec<PathBuf>,
}

/// A schedule by simulated time or by steps.
#[derive(Clone, Copy, Debug)]
enum Schedule {
    Interval(f64),
    Every(u64),
}

impl Schedule {
    fn of(interval: Option<f64>, every: Option<u64>) -> Schedule {
        match (interval, every) {
            (Some(i), _) => Schedule::Interval(i),
            (None, Some(e)) => Schedule::Every(e.max(1)),
            (None, None) => Schedule::Every(1),
        }
    }
    /// Whether output is due at (`t`, `step`) given the count `k` of outputs so far; the k-th
    /// output of an interval schedule is due at t ≥ k · interval (within round-off).
    fn due(&self, t: f64, step: u64, k: u64) -> bool {
        match *self {
            Schedule::Interval(i) => t >= (k as f64) * i * (1.0 - 1e-12),
            Schedule::Every(e) => step.is_multiple_of(e),
        }
    }
    /// The count after an output at `t`.
    fn advance(&self, t: f64, k: u64) -> u64 {
        match *self {
            Schedule::Interval(i) => {
                let mut k = k + 1;
                while (k as f64) * i * (1.0 - 1e-12) <= t {
                    k += 1;
                }
                k
            }
            Schedule::Every(_) => k + 1,
        }
    }
}

/// The driver state a checkpoint carries besides the simulation's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Counters {
    frames: u64,
    rows: u64,
    /// Profile times written: bit j for the j-th (profile, time) pair in scene order.
    profiles: u64,
    energy0: f64,
    scale: f64,
}

const MAGIC: &[u8; 8] = b"PDSPHCK1";

struct Probe {
    name: String,
    particle: usize,
    fields: Vec<Field>,
}

struct ProfileOut {
    name: String,
    p: sm::Profile,
    times: Vec<f64>,
    /// Indices of the bodies sampled (`None`: all).
    bodies: Option<Vec<usize>>,
    w: Option<SeriesWriter>,
}

struct Writers {
    dir: PathBuf,
    prov: Provenance,
    d: usize,
    vtk: Option<(FrameSeries, Schedule, Vec<Field>)>,
    series: Option<(SeriesWriter, Schedule, Vec<sm::Quantity>)>,
    probes: Vec<Probe>,
    profiles: Vec<ProfileOut>,
    rows: usize,
    files: Vec<PathBuf>,
    /// (step, time bits) of the last frame and row written, so that the end does not repeat
    /// an output its last step already wrote.
    last_frame: Option<(u64, u64)>,
    last_row: Option<(u64, u64)>,
}

/// Whether an output is to be written: when due (always at the end) and not already written
/// at this (step, time).
fn fresh(last: bool, due: bool, written: Option<(u64, u64)>, key: Option<(u64, u64)>) -> bool {
    (last || due) && written != key
}

fn out_err(e: impl std::fmt::Display) -> RunError {
    RunError::Output(e.to_string())
}

impl Writers {
    fn open(
        scene: &Scene,
        case: &Case,
        sim: &dyn Simulation,
        opts: &RunOptions,
        resume_at: Option<f64>,
    ) -> Result<Writers, RunError> {
        let s = &case.scene;
        let o = &s.output;
        let d = sim.dimension();
        std::fs::create_dir_all(&opts.out)
            .map_err(|e| RunError::Output(format!("cannot create {}: {e}", opts.out.display())))?;
        let prov = Provenance::new(
            &opts.program,
            &scene.source,
            case.label.as_deref(),
            s.precision.name(),
            s.dimension,
            opts.threads,
            sim.info().stages.clone(),
        );
        let dir = opts.out.clone();
        let vtk = match &o.vtk {
            Some(v) => {
                let series = match resume_at {
                    Some(t) => FrameSeries::resume(&dir, "frames", prov.clone(), t),
                    None => Ok(FrameSeries::new(&dir, "frames", prov.clone())),
                }
                .map_err(out_err)?;
                Some((series, Schedule::of(v.interval, v.every), v.fields.clone()))
            }
            None => None,
        };
        // Probes: the particle nearest to the position at t = 0 (within the body, if given).
        let reference = sim.reference();
        let body = sim.field(Field::Body)?;
        let mut probes = Vec::new();
        for (name, p) in o.probes.iter() {
            let k = p.body.as_ref().and_then(|b| s.bodies.position(b));
            let mut best = (f64::INFINITY, 0);
            for (a, x) in reference.iter().enumerate() {
                if k.is_some_and(|k| body[a] as usize != k) {
                    continue;
                }
                let r2: f64 = (0..d).map(|c| (x[c] - p.position[c]).powi(2)).sum();
                if r2 < best.0 {
                    best = (r2, a);
                }
            }
            if !best.0.is_finite() {
                return Err(RunError::Output(format!(
                    "output.probes.{name}: no particle of body {:?}",
                    p.body.as_deref().unwrap_or("")
                )));
            }
            probes.push(Probe {
                name: name.to_string(),
                particle: best.1,
                fields: p.fields.clone(),
            });
        }
        let series = if o.series.is_some() || !probes.is_empty() {
            let (schedule, quantities) = match &o.series {
                Some(se) => (Schedule::of(se.interval, se.every), se.quantities.clone()),
                None => (Schedule::Every(1), Vec::new()),
            };
            let mut columns = vec!["time".to_string(), "step".to_string()];
            for q in &quantities {
                columns.extend(q.columns(d));
            }
            for p in &probes {
                for f in &p.fields {
                    columns.extend(f.columns(&format!("probe.{}.", p.name), d));
                }
            }
            let cols: Vec<&str> = columns.iter().map(String::as_str).collect();
            let path = dir.join("series.csv");
            let w = match resume_at {
                Some(t) => SeriesWriter::resume(&path, &cols, &prov, t),
                None => SeriesWriter::create(&path, &cols, &prov),
            }
            .map_err(out_err)?;
            Some((w, schedule, quantities))
        } else {
            None
        };
        let end = s.time.end_time.unwrap_or(f64::INFINITY);
        let mut profiles = Vec::new();
        for (name, p) in o.profiles.iter() {
            profiles.push(ProfileOut {
                name: name.to_string(),
                p: p.clone(),
                times: p.times.clone().unwrap_or_else(|| vec![end]),
                bodies: p
                    .bodies
                    .as_ref()
                    .map(|b| b.iter().filter_map(|n| s.bodies.position(n)).collect()),
                w: None,
            });
        }
        let total: usize = profiles.iter().map(|p| p.times.len()).sum();
        if total > 64 {
            return Err(RunError::Unsupported(format!(
                "{total} profile times in all (at most 64: a checkpoint records which were written)"
            )));
        }
        let mut w = Writers {
            dir,
            prov,
            d,
            vtk,
            series,
            probes,
            profiles,
            rows: 0,
            files: Vec::new(),
            last_frame: None,
            last_row: None,
        };
        if let Some(t) = resume_at {
            for k in 0..w.profiles.len() {
                w.open_profile(k, Some(t))?;
            }
        }
        Ok(w)
    }

    fn profile_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("profile.{name}.csv"))
    }

    fn open_profile(&mut self, k: usize, resume_at: Option<f64>) -> Result<(), RunError> {
        if self.profiles[k].w.is_some() {
            return Ok(());
        }
        let p = &self.profiles[k].p;
        let path = self.profile_path(&self.profiles[k].name);
        let x = match p.path {
            ProfilePath::Line { .. } => "s",
            ProfilePath::Radial { .. } => "r",
        };
        let mut columns = vec!["time", x];
        columns.extend(p.fields.iter().map(|f| f.name()));
        let w = match resume_at {
            Some(t) if path.exists() => SeriesWriter::resume(&path, &columns, &self.prov, t),
            _ => SeriesWriter::create(&path, &columns, &self.prov),
        }
        .map_err(out_err)?;
        self.profiles[k].w = Some(w);
        Ok(())
    }

    /// Writes what is due at the view's state; `last` forces every output (the end).
    fn write(&mut self, v: &dyn View, c: &mut Counters, last: bool) -> Result<(), RunError> {
        let (t, step) = (v.time(), v.steps());
        let key = Some((step, t.to_bits()));
        if let Some((series, schedule, fields)) = &mut self.vtk
            && fresh(last, schedule.due(t, step, c.frames), self.last_frame, key)
        {
            series.write(&v.frame(fields)?).map_err(out_err)?;
            c.frames = schedule.advance(t, c.frames);
            self.last_frame = key;
        }
        if let Some((w, schedule, quantities)) = &mut self.series
            && fresh(last, schedule.due(t, step, c.rows), self.last_row, key)
        {
            let mut row = vec![t, step as f64];
            for q in quantities.iter() {
                row.extend(v.quantity(q)?);
            }
            for p in &self.probes {
                for &f in &p.fields {
                    let n = f.components(self.d);
                    let all = v.field(f)?;
                    row.extend_from_slice(&all[p.particle * n..(p.particle + 1) * n]);
                }
            }
            w.row(&row).map_err(out_err)?;
            c.rows = schedule.advance(t, c.rows);
            self.rows += 1;
            self.last_row = key;
        }
        let mut index = 0;
        for k in 0..self.profiles.len() {
            for i in 0..self.profiles[k].times.len() {
                let tp = self.profiles[k].times[i];
                // One bit per (profile, time), in order (at most 64, checked at open).
                let bit = 1u64 << index;
                index += 1;
                let due = if tp.is_finite() {
                    t >= tp * (1.0 - 1e-12)
                } else {
                    last
                };
                if c.profiles & bit == 0 && (due || (last && tp >= t)) {
                    self.open_profile(k, None)?;
                    self.profile(k, v)?;
                    c.profiles |= bit;
                }
            }
        }
        Ok(())
    }

    /// Samples profile `k` at the view's state.
    fn profile(&mut self, k: usize, v: &dyn View) -> Result<(), RunError> {
        let d = self.d;
        let ProfileOut { p, bodies, w, .. } = &mut self.profiles[k];
        let w = w.as_mut().expect("opened");
        let reference = v.reference();
        let u = v.field(Field::Displacement)?;
        let x: Vec<[f64; 3]> = reference
            .iter()
            .enumerate()
            .map(|(a, r)| std::array::from_fn(|c| if c < d { r[c] + u[a * d + c] } else { 0.0 }))
            .collect();
        let body = v.field(Field::Body)?;
        let radius = v.field(Field::Radius)?;
        // Direction of the line (unit) or none for radial profiles.
        let (origin, dir): ([f64; 3], Option<[f64; 3]>) = match &p.path {
            ProfilePath::Line { start, end } => {
                let mut e = [0.0; 3];
                for c in 0..d {
                    e[c] = end[c] - start[c];
                }
                let len = e.iter().map(|v| v * v).sum::<f64>().sqrt();
                (
                    std::array::from_fn(|c| start.get(c).copied().unwrap_or(0.0)),
                    Some(e.map(|v| v / len)),
                )
            }
            ProfilePath::Radial { centre } => (
                std::array::from_fn(|c| centre.get(c).copied().unwrap_or(0.0)),
                None,
            ),
        };
        let length = match &p.path {
            ProfilePath::Line { start, end } => (0..d)
                .map(|c| (end[c] - start[c]).powi(2))
                .sum::<f64>()
                .sqrt(),
            ProfilePath::Radial { .. } => f64::INFINITY,
        };
        let needs = |f: ProfileField| p.fields.contains(&f);
        let get = |f: Field, want: bool| -> Result<Vec<f64>, RunError> {
            if want { v.field(f) } else { Ok(Vec::new()) }
        };
        let density = get(Field::Density, needs(ProfileField::Density))?;
        let pressure = get(Field::Pressure, needs(ProfileField::Pressure))?;
        let mean_pressure = get(Field::Pressure, needs(ProfileField::MeanStress))?;
        let energy = get(Field::InternalEnergy, needs(ProfileField::InternalEnergy))?;
        let velocity = get(Field::Velocity, needs(ProfileField::Velocity))?;
        let stress = get(
            Field::Stress,
            needs(ProfileField::HoopStress) || needs(ProfileField::RadialStress),
        )?;
        let mut rows: Vec<(f64, Vec<f64>)> = Vec::new();
        for a in 0..x.len() {
            if bodies
                .as_ref()
                .is_some_and(|b| !b.contains(&(body[a] as usize)))
            {
                continue;
            }
            let rel: [f64; 3] = std::array::from_fn(|c| x[a][c] - origin[c]);
            // The coordinate along the path and the unit direction of "along".
            let (s, e) = match dir {
                Some(e) => {
                    let s: f64 = (0..3).map(|c| rel[c] * e[c]).sum();
                    let off: f64 = (0..3)
                        .map(|c| (rel[c] - s * e[c]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    let tol = p.tolerance.unwrap_or(0.5 * radius[a] / 3.0);
                    if off > tol || s < -tol || s > length + tol {
                        continue;
                    }
                    (s, e)
                }
                None => {
                    let r = rel.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let e = if r > 0.0 {
                        rel.map(|v| v / r)
                    } else {
                        [0.0; 3]
                    };
                    (r, e)
                }
            };
            let along = |vec: &[f64]| (0..d).map(|c| vec[a * d + c] * e[c]).sum::<f64>();
            let sigma = |i: usize, j: usize| stress[a * d * d + i * d + j];
            let mut row = Vec::with_capacity(p.fields.len());
            for f in &p.fields {
                row.push(match f {
                    ProfileField::Density => density[a],
                    ProfileField::Pressure => pressure[a],
                    ProfileField::InternalEnergy => energy[a],
                    ProfileField::Velocity => along(&velocity),
                    ProfileField::Displacement => along(&u),
                    // −p with p = −tr σ / 3 of the full 3×3 stress (σ_zz counts in plane strain).
                    ProfileField::MeanStress => -mean_pressure[a],
                    ProfileField::RadialStress => (0..d)
                        .flat_map(|i| (0..d).map(move |j| (i, j)))
                        .map(|(i, j)| e[i] * sigma(i, j) * e[j])
                        .sum(),
                    ProfileField::HoopStress => {
                        // The mean of the normal stresses perpendicular to the radius: in 3D
                        // (tr σ − σ_rr)/2 (the two hoop stresses of a sphere are equal), in 2D
                        // tr σ − σ_rr (the in-plane hoop stress of a cylinder).
                        let tr: f64 = (0..d).map(|i| sigma(i, i)).sum();
                        let rr: f64 = (0..d)
                            .flat_map(|i| (0..d).map(move |j| (i, j)))
                            .map(|(i, j)| e[i] * sigma(i, j) * e[j])
                            .sum();
                        (tr - rr) / (d as f64 - 1.0)
                    }
                });
            }
            rows.push((s, row));
        }
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (s, vals) in rows {
            let mut r = vec![v.time(), s];
            r.extend(vals);
            w.row(&r).map_err(out_err)?;
        }
        Ok(())
    }

    /// Draws the plots from the files written.
    fn plots(&mut self, s: &sm::SceneFile) -> Result<(), RunError> {
        for (name, pl) in s.output.plots.iter() {
            let title = pl.title.clone().unwrap_or_else(|| name.to_string());
            let mut series = Vec::new();
            if pl.x == "time" {
                let t = pdsph_io::csv::read_table(self.dir.join("series.csv")).map_err(out_err)?;
                let x = t.column("time").unwrap_or_default();
                for y in &pl.y {
                    let yv = t
                        .column(y)
                        .ok_or_else(|| RunError::Output(format!("plot {name}: no column {y}")))?;
                    series.push(Series {
                        label: y.clone(),
                        points: x.iter().copied().zip(yv).collect(),
                        style: Style::Line,
                    });
                }
            } else {
                for y in &pl.y {
                    // `y` is `PROFILE.COLUMN` or a column of the profile whose x is `pl.x`.
                    let (prof, col) = match y.split_once('.') {
                        Some((p, c)) if s.output.profiles.get(p).is_some() => (p.to_string(), c),
                        _ => {
                            let p = self
                                .profiles
                                .iter()
                                .find(|o| {
                                    o.p.fields.iter().any(|f| f.name() == y)
                                        && matches!(
                                            (&o.p.path, pl.x.as_str()),
                                            (ProfilePath::Line { .. }, "s")
                                                | (ProfilePath::Radial { .. }, "r")
                                        )
                                })
                                .map(|o| o.name.clone())
                                .ok_or_else(|| {
                                    RunError::Output(format!("plot {name}: no profile with {y}"))
                                })?;
                            (p, y.as_str())
                        }
                    };
                    let t = pdsph_io::csv::read_table(self.profile_path(&prof)).map_err(out_err)?;
                    let (time, x, yv) = (
                        t.column("time").unwrap_or_default(),
                        t.column(&pl.x).unwrap_or_default(),
                        t.column(col).unwrap_or_default(),
                    );
                    let mut times: Vec<f64> = time.clone();
                    times.dedup();
                    for tp in times {
                        series.push(Series {
                            label: format!("{col}, t = {tp:.4e} s"),
                            points: (0..x.len())
                                .filter(|&i| time[i] == tp)
                                .map(|i| (x[i], yv[i]))
                                .collect(),
                            style: Style::Line,
                        });
                    }
                }
            }
            let plot = LinePlot {
                title,
                x_label: match pl.x.as_str() {
                    "time" => "time (s)".into(),
                    x => format!("{x} (m)"),
                },
                y_label: pl.y_label.clone().unwrap_or_else(|| pl.y[0].clone()),
                series,
            };
            let path = self.dir.join(format!("{name}.png"));
            write_png(&path, &plot, &self.prov, (1000, 700)).map_err(out_err)?;
            self.files.push(path);
        }
        Ok(())
    }
}

/// Runs `sim` (built from `case` of `scene`) to its end with the scene's outputs.
pub fn run(
    scene: &Scene,
    case: &Case,
    sim: &mut dyn Simulation,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let start = Instant::now();
    let s = &case.scene;
    let checkpoint_path = opts.out.join("checkpoint.bin");
    let mut counters = Counters::default();
    let mut resume_at = None;
    if opts.restart {
        let bytes = std::fs::read(&checkpoint_path).map_err(|e| {
            RunError::Output(format!(
                "--restart: cannot read {}: {e}",
                checkpoint_path.display()
            ))
        })?;
        let mut input = bytes.as_slice();
        counters = read_header(&mut input, scene, case)?;
        sim.restore(&mut input)?;
        resume_at = Some(sim.time());
    }
    let mut w = Writers::open(scene, case, sim, opts, resume_at)?;
    if opts.verbose {
        let i = sim.info();
        eprintln!(
            "pdsph: {}D {}, {} PD particles ({} bond entries, {}), {} SPH particles ({})",
            i.dimension,
            i.precision,
            i.pd_particles,
            i.bond_entries,
            i.material_model,
            i.gas_particles,
            i.gas_model
        );
        eprintln!("pdsph: pipeline: {}", i.stages.join(" → "));
    }
    if sim.is_static() {
        return run_static(s, sim, &mut w, &mut counters, opts, start);
    }
    let end_time = s.time.end_time.unwrap_or(f64::INFINITY);
    let max_steps = s.time.steps.unwrap_or(u64::MAX);
    let checkpoint_every = opts
        .checkpoint_every
        .or(s.output.checkpoint.as_ref().map(|c| c.every));
    if resume_at.is_none() {
        let (e0, scale) = sim.energy_balance();
        counters.energy0 = e0;
        counters.scale = scale;
        w.write(sim, &mut counters, false)?;
    }
    let bar = progress_bar(opts.progress);
    let mut taken = 0u64;
    let mut finished = false;
    loop {
        let (t, step) = (sim.time(), sim.steps());
        if step >= max_steps || t >= end_time * (1.0 - 1e-12) {
            finished = true;
            break;
        }
        if opts.max_steps.is_some_and(|m| taken >= m) {
            break;
        }
        let votes = match sim.stable_dt() {
            Ok(v) => v,
            Err(e) => return Err(failed(sim, &mut w, e)),
        };
        let mut dt = votes.iter().map(|v| v.1).fold(f64::INFINITY, f64::min);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(blow_up(
                sim,
                &mut w,
                format!("stable time step {dt:e} s ({votes:?})"),
            ));
        }
        // Land on the end time rather than overshoot it.
        if t + dt > end_time {
            dt = end_time - t;
        }
        if let Err(e) = sim.step(dt) {
            return Err(failed(sim, &mut w, e));
        }
        taken += 1;
        if let Some(nf) = sim.non_finite() {
            let what = format!(
                "non-finite {} = {} at particle {}",
                nf.field, nf.value, nf.particle
            );
            return Err(blow_up(sim, &mut w, what));
        }
        if sim.steps().is_multiple_of(50) {
            let (e, scale) = sim.energy_balance();
            counters.scale = counters.scale.max(scale);
            let jump = (e - counters.energy0).abs();
            if jump > opts.energy_jump * counters.scale && counters.scale > 0.0 {
                let what = format!(
                    "energy balance moved by {jump:e} J, more than {} × the largest energy term \
                     ({:e} J)",
                    opts.energy_jump, counters.scale
                );
                return Err(blow_up(sim, &mut w, what));
            }
        }
        w.write(sim, &mut counters, false)?;
        if checkpoint_every.is_some_and(|e| sim.steps().is_multiple_of(e)) {
            write_checkpoint(&checkpoint_path, scene, case, &counters, sim)?;
        }
        if let Some(b) = &bar {
            update_bar(b, sim.time(), sim.steps(), end_time, max_steps, start);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if finished {
        w.write(sim, &mut counters, true)?;
        w.plots(s)?;
    } else {
        write_checkpoint(&checkpoint_path, scene, case, &counters, sim)?;
        w.files.push(checkpoint_path.clone());
    }
    if checkpoint_every.is_some() && finished {
        w.files.push(checkpoint_path);
    }
    summary(sim, &w, finished, start)
}

fn summary(
    sim: &dyn Simulation,
    w: &Writers,
    finished: bool,
    start: Instant,
) -> Result<RunSummary, RunError> {
    Ok(RunSummary {
        info: sim.info().clone(),
        steps: sim.steps(),
        time: sim.time(),
        finished,
        wall_s: start.elapsed().as_secs_f64(),
        frames: w.vtk.as_ref().map_or(0, |v| v.0.len()),
        series_rows: w.rows,
        files: w.files.clone(),
    })
}

fn run_static(
    s: &sm::SceneFile,
    sim: &mut dyn Simulation,
    w: &mut Writers,
    counters: &mut Counters,
    opts: &RunOptions,
    start: Instant,
) -> Result<RunSummary, RunError> {
    let end = s.time.end_time.unwrap_or(1.0);
    w.write(sim, counters, false)?;
    let bar = progress_bar(opts.progress);
    {
        let mut observe = |v: &dyn View| -> Result<(), RunError> {
            w.write(v, counters, false)?;
            if let Some(b) = &bar {
                b.set_message(format!(
                    "pseudo-time {:.3e}, iteration {}",
                    v.time(),
                    v.steps()
                ));
                b.set_position((1000.0 * v.time() / end).min(1000.0) as u64);
            }
            if let Some(nf) = v.non_finite() {
                return Err(RunError::BlowUp {
                    step: v.steps(),
                    time: v.time(),
                    what: format!(
                        "non-finite {} = {} at particle {}",
                        nf.field, nf.value, nf.particle
                    ),
                });
            }
            Ok(())
        };
        if let Err(e) = sim.solve_static(end, &mut observe) {
            if matches!(e, RunError::BlowUp { .. }) {
                let _ = last_frame(sim, w);
            }
            return Err(e);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    w.write(sim, counters, true)?;
    w.plots(s)?;
    summary(sim, w, true, start)
}

/// Writes the last frame for inspection and returns the blow-up error.
fn blow_up(sim: &dyn Simulation, w: &mut Writers, what: String) -> RunError {
    let step = sim.steps();
    let time = sim.time();
    let what = with_last_frame(sim, w, what);
    RunError::BlowUp { step, time, what }
}

/// A failure of a step or of the stable-step votes during the run (a blow-up, or a solver's
/// error such as the contact springs' step falling below a fixed Δt), with the last frame
/// written for inspection once the run has stepped; the error keeps its kind (exit code).
fn failed(sim: &dyn Simulation, w: &mut Writers, e: RunError) -> RunError {
    match e {
        RunError::BlowUp { what, .. } => blow_up(sim, w, what),
        RunError::Solver(what) if sim.steps() > 0 => {
            let what = format!("at step {}, t = {:e} s: {what}", sim.steps(), sim.time());
            RunError::Solver(with_last_frame(sim, w, what))
        }
        e => e,
    }
}

/// `what` with where the last frame went (or why it could not be written).
fn with_last_frame(sim: &dyn Simulation, w: &mut Writers, what: String) -> String {
    match last_frame(sim, w) {
        Ok(p) => format!("{what}; last frame {}", p.display()),
        Err(e) => format!("{what}; the last frame could not be written: {e}"),
    }
}

fn last_frame(sim: &dyn Simulation, w: &mut Writers) -> Result<PathBuf, RunError> {
    let fields: Vec<Field> = match &w.vtk {
        Some((_, _, f)) => f.clone(),
        None => vec![Field::Velocity],
    };
    let mut series = FrameSeries::new(&w.dir, "blowup", w.prov.clone());
    series.write(&sim.frame(&fields)?).map_err(out_err)?;
    Ok(series.pvd_path())
}

fn write_checkpoint(
    path: &Path,
    scene: &Scene,
    case: &Case,
    c: &Counters,
    sim: &dyn Simulation,
) -> Result<(), RunError> {
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    let tag = checkpoint_tag(scene, case);
    out.extend_from_slice(&(tag.len() as u64).to_le_bytes());
    out.extend_from_slice(tag.as_bytes());
    for v in [
        c.frames,
        c.rows,
        c.profiles,
        c.energy0.to_bits(),
        c.scale.to_bits(),
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    sim.save(&mut out);
    // Write to a temporary file and rename, so that a crash never leaves half a checkpoint.
    let tmp = path.with_extension("bin.tmp");
    std::fs::write(&tmp, &out)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| RunError::Output(format!("{}: {e}", path.display())))
}

fn checkpoint_tag(scene: &Scene, case: &Case) -> String {
    format!(
        "{} {}",
        scene.source.sha256,
        case.label.as_deref().unwrap_or("")
    )
}

fn read_header(input: &mut &[u8], scene: &Scene, case: &Case) -> Result<Counters, RunError> {
    let bad = |what: &str| RunError::Output(format!("--restart: checkpoint.bin: {what}"));
    let take = |input: &mut &[u8], n: usize| -> Result<Vec<u8>, RunError> {
        if input.len() < n {
            return Err(bad("truncated"));
        }
        let (a, b) = input.split_at(n);
        *input = b;
        Ok(a.to_vec())
    };
    let u64_of = |input: &mut &[u8]| -> Result<u64, RunError> {
        Ok(u64::from_le_bytes(
            take(input, 8)?.try_into().expect("8 bytes"),
        ))
    };
    if take(input, 8)? != MAGIC {
        return Err(bad("not a pdsph checkpoint"));
    }
    let n = u64_of(input)? as usize;
    let tag = String::from_utf8(take(input, n)?).map_err(|_| bad("bad tag"))?;
    if tag != checkpoint_tag(scene, case) {
        return Err(bad(&format!(
            "written for another scene or case ({tag:?}; this run is {:?})",
            checkpoint_tag(scene, case)
        )));
    }
    Ok(Counters {
        frames: u64_of(input)?,
        rows: u64_of(input)?,
        profiles: u64_of(input)?,
        energy0: f64::from_bits(u64_of(input)?),
        scale: f64::from_bits(u64_of(input)?),
    })
}

fn progress_bar(on: bool) -> Option<indicatif::ProgressBar> {
    if !on {
        return None;
    }
    let bar = indicatif::ProgressBar::new(1000);
    let style = indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% ETA {eta} {msg}")
        .expect("valid template");
    bar.set_style(style);
    Some(bar)
}

fn update_bar(
    bar: &indicatif::ProgressBar,
    t: f64,
    step: u64,
    end_time: f64,
    max_steps: u64,
    start: Instant,
) {
    let frac = if end_time.is_finite() {
        t / end_time
    } else {
        step as f64 / max_steps as f64
    };
    bar.set_position((1000.0 * frac).min(1000.0) as u64);
    let wall = start.elapsed().as_secs_f64().max(1e-9);
    bar.set_message(format!(
        "step {step}, t = {t:.4e} s, {:.3e} s simulated per wall second",
        t / wall
    ));
}
