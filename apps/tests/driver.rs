//! The driver of `pdsph run` (issue 7): it builds only the stages a scene declares (counted),
//! a restarted run is bitwise the uninterrupted one, and the guard stops a blow-up with the
//! step, time, particle and field named, a last frame and exit code 3.

use pdsph_apps::driver::{self, RunError, RunOptions, Simulation};
use pdsph_io::scene::{Scene, SceneSource};
use std::path::{Path, PathBuf};

/// A small block of soil (6 × 6 × 12 particles) pushed on its top, fixed at its base.
fn block(material: &str, effects: &str, time: &str) -> String {
    format!(
        r#"
schema = 1
name = "block"
precision = "f64"
dimension = 3
[lattice]
spacing = 0.1
[materials.soil]
{material}
[bodies.block]
material = "soil"
geometry = {{ box = {{ min = [0.0, 0.0, 0.0], max = [0.6, 0.6, 1.2] }} }}
horizon_ratio = 3.015
{effects}
[boundaries.bottom]
region = {{ box = {{ min = [-inf, -inf, -inf], max = [inf, inf, 0.1] }} }}
condition = "fixed"
[loads.top]
region = {{ box = {{ min = [-inf, -inf, 1.1], max = [inf, inf, inf] }} }}
kind = {{ pressure = {{ magnitude = 2.0e5, direction = [0.0, 0.0, -1.0], area = 0.36 }} }}
time_function = {{ ramp = {{ duration = 2e-3 }} }}
[solver.explicit]
unstable_dt = "warn"
[time]
{time}
[output.vtk]
every = 20
fields = ["displacement", "velocity", "stress"]
[output.series]
every = 5
quantities = ["kinetic_energy", "strain_energy", "external_work", "energy_balance", "linear_momentum"]
[output.probes.top]
position = [0.35, 0.35, 1.15]
fields = ["displacement", "velocity"]
"#
    )
}

const ELASTIC: &str =
    "elastic = { density = 1800.0, youngs_modulus = 98454200.0, poisson_ratio = 0.25 }";
const DP: &str = "drucker_prager = { density = 1800.0, youngs_modulus = 98454200.0, poisson_ratio = 0.25, \
     friction_angle = 0.5, dilation_angle = 0.2, cohesion = 2.0e4, beta = -1.0 }";
/// The same soil compacting along a crush curve (pressures the block's 0.2 MPa load reaches).
const DP_COMPACTING: &str = "drucker_prager = { density = 1800.0, youngs_modulus = 98454200.0, \
     poisson_ratio = 0.25, friction_angle = 0.5, dilation_angle = 0.2, cohesion = 2.0e4, beta = -1.0, \
     compaction = { density_ratio = [1.0, 1.002, 1.2], pressure = [0.0, 1.0e5, 1.0e6], \
     unloading_bulk_modulus = [1.0e8, 2.0e8, 5.0e8] } }";
const DP_EFFECTS: &str =
    "[effects.plasticity]\n[effects.artificial_viscosity]\nalpha = 1.0\nbeta = 2.0";
const STEPS: &str = "dt = 1e-5\nsteps = 60";

/// A small ball of TNT products (JWL) expanding into vacuum, with variable h (so the
/// neighbour list is rebuilt as it grows).
fn gas_ball(steps: u64) -> String {
    format!(
        r#"
schema = 1
name = "ball"
precision = "f64"
dimension = 3
[lattice]
spacing = 0.005
origin = [0.0, 0.0, 0.0]
[materials.tnt.jwl]
reference_density = 1630.0
a = 371.2e9
b = 3.231e9
r1 = 4.15
r2 = 0.95
omega = 0.30
detonation_energy = 7.0e9
[bodies.ball]
material = "tnt"
geometry = {{ sphere = {{ centre = [0.0, 0.0, 0.0], radius = 0.02 }} }}
smoothing_length_ratio = 1.5
initial = {{ density = 1630.0, specific_internal_energy = 4.29e6 }}
sph = {{ density = "continuity", kernel_correction = true, variable_smoothing_length = true }}
[effects.artificial_viscosity]
alpha = 1.0
beta = 2.0
[solver.explicit]
[time]
cfl = 0.3
steps = {steps}
[output.vtk]
every = 20
fields = ["velocity", "pressure", "density"]
[output.series]
every = 5
quantities = ["kinetic_energy", "internal_energy", "energy_balance", "linear_momentum"]
"#
    )
}

fn scene(text: &str) -> Scene {
    Scene::from_source(SceneSource::from_text("test.toml", text)).expect("valid scene")
}

fn build(s: &Scene) -> Box<dyn Simulation> {
    driver::build(s, &s.cases[0]).expect("builds")
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pdsph-driver-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn state(sim: &dyn Simulation) -> Vec<u8> {
    let mut v = Vec::new();
    sim.save(&mut v);
    v
}

#[test]
fn a_peridynamic_scene_builds_no_sph_machinery_and_an_elastic_one_no_return_mapping() {
    let s = scene(&block(ELASTIC, "", STEPS));
    let mut sim = build(&s);
    let info = sim.info().clone();
    assert_eq!(info.gas_particles, 0);
    assert_eq!(info.gas_model, "none");
    assert_eq!(info.pd_particles, 432);
    assert!(info.bond_entries > 0);
    // The elastic material is the linear elastic model: its update has no return mapping.
    assert_eq!(info.material_model, "elastic");
    assert!(
        !info.stages.iter().any(|s| s.starts_with("plasticity")),
        "{:?}",
        info.stages
    );
    assert!(
        !info
            .stages
            .iter()
            .any(|s| s.starts_with("artificial_viscosity"))
    );
    let summary = driver::run(
        &s,
        &s.cases[0],
        sim.as_mut(),
        &RunOptions::new(out_dir("pd")),
    )
    .unwrap();
    assert!(summary.finished);
    assert_eq!(summary.steps, 60);
    // Rows at steps 0, 5, …, 60 and frames at 0, 20, 40, 60: the end repeats none of them.
    assert_eq!(summary.series_rows, 13);
    assert_eq!(summary.frames, 4);
    // No SPH neighbour list was ever built.
    assert_eq!(sim.sph_list_builds(), 0);

    // A Drucker–Prager material without [effects.plasticity] is elastic too.
    let s = scene(&block(DP, "", STEPS));
    assert_eq!(build(&s).info().material_model, "elastic");
    // With it, the return mapping is compiled in, and the viscosity stage is built.
    let s = scene(&block(DP, DP_EFFECTS, STEPS));
    let info = build(&s).info().clone();
    assert_eq!(info.material_model, "drucker-prager");
    assert!(
        info.stages.iter().any(|s| s.starts_with("plasticity")),
        "{:?}",
        info.stages
    );
    assert!(
        info.stages
            .iter()
            .any(|s| s.starts_with("artificial_viscosity")),
        "{:?}",
        info.stages
    );
}

#[test]
fn a_gas_scene_allocates_no_bonds() {
    let s = scene(&gas_ball(40));
    let mut sim = build(&s);
    let info = sim.info().clone();
    assert_eq!(info.pd_particles, 0);
    assert_eq!(info.bond_entries, 0);
    assert_eq!(info.material_model, "none");
    assert!(info.gas_particles > 100, "{info:?}");
    driver::run(
        &s,
        &s.cases[0],
        sim.as_mut(),
        &RunOptions::new(out_dir("gas")),
    )
    .unwrap();
    assert!(sim.sph_list_builds() > 0);
}

/// Runs `text` straight through, then interrupted at `stop` steps and restarted; the final
/// states, the series and the frame collections must be identical.
fn restart_is_bitwise(text: &str, name: &str, stop: u64) {
    let s = scene(text);
    let c = &s.cases[0];
    let a_dir = out_dir(&format!("{name}-straight"));
    let mut a = build(&s);
    let mut opts = RunOptions::new(&a_dir);
    opts.checkpoint_every = Some(20);
    let sa = driver::run(&s, c, a.as_mut(), &opts).unwrap();
    assert!(sa.finished);

    let b_dir = out_dir(&format!("{name}-restarted"));
    let mut b = build(&s);
    let mut opts = RunOptions::new(&b_dir);
    opts.checkpoint_every = Some(20);
    opts.max_steps = Some(stop);
    let sb = driver::run(&s, c, b.as_mut(), &opts).unwrap();
    assert!(!sb.finished);
    assert_eq!(sb.steps, stop);
    drop(b);
    // A fresh process would build the simulation anew and restore the checkpoint.
    let mut b = build(&s);
    opts.max_steps = None;
    opts.restart = true;
    let sb = driver::run(&s, c, b.as_mut(), &opts).unwrap();
    assert!(sb.finished);
    assert_eq!(sa.steps, sb.steps);
    assert_eq!(sa.time.to_bits(), sb.time.to_bits());
    assert!(
        state(a.as_ref()) == state(b.as_ref()),
        "{name}: final states differ"
    );
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        read(&a_dir, "series.csv"),
        read(&b_dir, "series.csv"),
        "{name}: series differ"
    );
    assert_eq!(read(&a_dir, "frames.pvd"), read(&b_dir, "frames.pvd"));
    let last = pdsph_io::vtk::read_pvd(a_dir.join("frames.pvd"))
        .unwrap()
        .pop()
        .unwrap()
        .1;
    assert_eq!(
        std::fs::read(a_dir.join(&last)).unwrap(),
        std::fs::read(b_dir.join(&last)).unwrap(),
        "{name}: last frames differ"
    );
}

#[test]
fn a_restarted_peridynamic_run_is_bitwise_the_uninterrupted_one() {
    restart_is_bitwise(&block(DP, DP_EFFECTS, STEPS), "pd", 27);
    // Littlewood's hourglass force: its forces at both ends of a step (the trapezoidal work in
    // the series' energy_balance) are part of the checkpoint.
    let control = "\n[effects.zero_energy_control]\nmethod = \"littlewood\"\ncoefficient = 0.0035";
    let effects = format!("{DP_EFFECTS}{control}");
    restart_is_bitwise(&block(DP, &effects, STEPS), "pd-littlewood", 27);
    // A compacting soil: its points' volumetric strain and compaction are in the checkpoint.
    restart_is_bitwise(
        &block(DP_COMPACTING, DP_EFFECTS, STEPS),
        "pd-compaction",
        27,
    );
}

/// A malformed crush curve is refused when the scene is read, naming the list by its key.
#[test]
fn a_bad_crush_curve_names_its_field() {
    for (from, to, field) in [
        (
            "pressure = [0.0, 1.0e5, 1.0e6]",
            "pressure = [0.0, 1.0e5, 1.0e4]",
            "pressure[2]",
        ),
        (
            "density_ratio = [1.0, 1.002, 1.2]",
            "density_ratio = [1.0, 1.3, 1.2]",
            "density_ratio[2]",
        ),
        (
            "[1.0e8, 2.0e8, 5.0e8]",
            "[1.0e8, 2.0e8]",
            "unloading_bulk_modulus",
        ),
    ] {
        let bad = DP_COMPACTING.replace(from, to);
        let key = format!("materials.soil.drucker_prager.compaction.{field}");
        match Scene::from_source(SceneSource::from_text(
            "test.toml",
            &block(&bad, DP_EFFECTS, STEPS),
        )) {
            Ok(_) => panic!("{to} was accepted"),
            Err(e) => assert!(e.to_string().contains(&key), "{key} not in: {e}"),
        }
    }
}

#[test]
fn a_restarted_gas_run_is_bitwise_the_uninterrupted_one() {
    restart_is_bitwise(&gas_ball(60), "gas", 33);
}

/// The soil blast of Sec. 5.3 at Δ = 2.5 mm (about 3,600 soil and 8 gas particles), with
/// contact, to 20 µs (the dome measured within 6 mm of the axis: two spacings): every coupled stage (interphase zone, erosion, contact, plasticity,
/// viscosity across species) runs and carries state across the checkpoint.
fn small_blast() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join("scenes/soil-blast.toml")).unwrap();
    let cut = text[..text.find("[[sweep]]").unwrap()].to_string();
    let edited = cut
        .replace("spacing = 1.0e-3", "spacing = 2.5e-3")
        .replace("end_time = 50e-6", "end_time = 20e-6")
        .replace("axis_radius = 2e-3", "axis_radius = 6e-3")
        .replace(
            "[effects.bond_damage]",
            "[effects.contact]\ndistance_ratio = 0.9\nstiffness_ratio = 1.0\n\n[effects.bond_damage]",
        );
    assert!(
        edited.contains("spacing = 2.5e-3")
            && edited.contains("end_time = 20e-6")
            && edited.contains("axis_radius = 6e-3"),
        "the soil-blast scene changed"
    );
    edited
}

#[test]
fn a_restarted_coupled_run_is_bitwise_the_uninterrupted_one() {
    restart_is_bitwise(&small_blast(), "coupled", 23);
}

#[test]
fn a_restart_from_another_scene_is_refused() {
    let s = scene(&block(ELASTIC, "", STEPS));
    let dir = out_dir("other");
    let mut opts = RunOptions::new(&dir);
    opts.max_steps = Some(5);
    driver::run(&s, &s.cases[0], build(&s).as_mut(), &opts).unwrap();
    let other = scene(&block(DP, DP_EFFECTS, STEPS));
    opts.restart = true;
    let e = driver::run(&other, &other.cases[0], build(&other).as_mut(), &opts).unwrap_err();
    assert!(e.to_string().contains("another scene"), "{e}");
}

/// Twice the critical step (the scene allows it with a warning): the run must be stopped.
fn unstable() -> String {
    block(ELASTIC, "", "dt = 1e-3\nsteps = 2000")
}

#[test]
fn the_guard_stops_a_blow_up_with_step_field_and_a_last_frame() {
    let s = scene(&unstable());
    let dir = out_dir("blowup");
    let e = driver::run(&s, &s.cases[0], build(&s).as_mut(), &RunOptions::new(&dir)).unwrap_err();
    let RunError::BlowUp { step, time, what } = &e else {
        panic!("expected a blow-up, got {e}");
    };
    assert!(*step > 0 && *step < 2000, "{e}");
    assert!(*time > 0.0);
    assert!(
        what.contains("non-finite")
            || what.contains("energy balance moved")
            || what.contains("material update of particle"),
        "{what}"
    );
    assert!(what.contains("last frame"), "{what}");
    let frames = pdsph_io::vtk::read_pvd(dir.join("blowup.pvd")).unwrap();
    assert_eq!(frames.len(), 1);
}

/// A block falling (at 10⁴ g) onto another, held fixed, with a fixed Δt that the solid allows
/// but the contact springs, once the blocks meet, do not (`unstable_dt = "error"`): the run stops at the step
/// whose springs' critical step falls below Δt, with the error named and a last frame written.
/// (One body of two boxes 0.5 m apart, beyond the horizon: no bond joins them.)
#[test]
fn a_fixed_step_the_contact_springs_do_not_allow_stops_the_run_with_a_last_frame() {
    let text = r#"
schema = 1
name = "two-blocks"
precision = "f64"
dimension = 3
[lattice]
spacing = 0.1
[materials.soil.elastic]
density = 1800.0
youngs_modulus = 98454200.0
poisson_ratio = 0.25
[bodies.blocks]
material = "soil"
geometry = { union = [
    { box = { min = [0.0, 0.0, 0.0], max = [0.6, 0.6, 0.6] } },
    { box = { min = [0.0, 0.0, 1.0], max = [0.6, 0.6, 1.6] } },
] }
[boundaries.below]
region = { box = { min = [-inf, -inf, -inf], max = [inf, inf, 0.7] } }
condition = "fixed"
[effects.gravity]
acceleration = [0.0, 0.0, -1.0e5]
[effects.contact]
distance_ratio = 0.9
stiffness_ratio = 1.0e6
[solver.explicit]
[time]
dt = 1e-5
steps = 800
[output.vtk]
every = 200
fields = ["velocity"]
"#;
    let s = scene(text);
    let dir = out_dir("contact-step");
    let e = driver::run(&s, &s.cases[0], build(&s).as_mut(), &RunOptions::new(&dir)).unwrap_err();
    let RunError::Solver(what) = &e else {
        panic!("expected the springs' step to refuse the fixed Δt, got {e}");
    };
    assert!(
        what.contains("contact springs") && what.starts_with("at step "),
        "{what}"
    );
    assert!(what.contains("last frame"), "{what}");
    // "at step N, t = T s: …": the blocks met during the run, not at its start. The candidate
    // pairs (within 1.5 r_c = 1.35 Δ = 0.135 m) appear once 0.365 m of the 0.5 m gap has
    // closed, after √(2 × 0.365 / 10⁵) = 2.70 ms, and the pairs touch (r_c = 0.09 m) after
    // √(2 × 0.41 / 10⁵) = 2.86 ms: the step is between (270–286 steps, ± 2 for the first
    // half-step of the leapfrog and the search's skin).
    let (step, time) = what
        .strip_prefix("at step ")
        .and_then(|r| r.split_once(", t = "))
        .and_then(|(n, r)| {
            Some((
                n.parse::<u64>().ok()?,
                r.split_once(" s:")?.0.parse::<f64>().ok()?,
            ))
        })
        .unwrap_or_else(|| panic!("no step and time in {what}"));
    assert!((268..=288).contains(&step), "{what}");
    assert!((time / (step as f64 * 1e-5) - 1.0).abs() < 1e-9, "{what}");
    let frames = pdsph_io::vtk::read_pvd(dir.join("blowup.pvd")).unwrap();
    assert_eq!(frames.len(), 1);
    assert!(
        (frames[0].0 / time - 1.0).abs() < 1e-9,
        "last frame at {} s",
        frames[0].0
    );
    let series = pdsph_io::vtk::read_pvd(dir.join("frames.pvd")).unwrap();
    assert_eq!(series.len(), 2, "frames at steps 0 and 200");
}

#[test]
fn the_energy_guard_fires_at_its_threshold() {
    // A stable run whose energy balance moves only by the integrator's error: it passes with
    // the default threshold and stops when the threshold is set below that error.
    let s = scene(&block(ELASTIC, "", "dt = 1e-5\nsteps = 200"));
    let mut opts = RunOptions::new(out_dir("energy-ok"));
    driver::run(&s, &s.cases[0], build(&s).as_mut(), &opts).unwrap();
    opts.out = out_dir("energy-jump");
    opts.energy_jump = 1e-12;
    let e = driver::run(&s, &s.cases[0], build(&s).as_mut(), &opts).unwrap_err();
    assert!(e.to_string().contains("energy balance moved"), "{e}");
}

#[test]
fn pdsph_run_exits_3_on_a_blow_up() {
    let dir = out_dir("exit3");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("unstable.toml");
    std::fs::write(&file, unstable()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pdsph"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--threads",
            "1",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("blow-up at step"), "{err}");
}

#[test]
fn the_shock_tube_binary_runs_the_scene_through_the_driver_at_two_resolutions() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let dir = out_dir("shock-tube");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shock-tube"))
        .args([
            "--scene",
            root.join("scenes/shock-tube-sod.toml").to_str().unwrap(),
        ])
        .args([
            "--out",
            dir.to_str().unwrap(),
            "--n",
            "225,450",
            "--threads",
            "1",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = pdsph_io::csv::read_table(dir.join("errors.csv")).unwrap();
    let (p, p_exact) = (
        t.column("p_star").unwrap(),
        t.column("p_star_exact").unwrap(),
    );
    assert_eq!(p.len(), 2);
    // The star pressure within 2 % already at these coarse resolutions (issue 6's target at
    // 400 particles and above); the L1 density error falls with resolution.
    for (a, b) in p.iter().zip(&p_exact) {
        assert!((a / b - 1.0).abs() < 0.02, "p* {a} against {b}");
    }
    let l1 = t.column("l1_rho").unwrap();
    assert!(l1[1] < 0.7 * l1[0], "L1 error of rho {l1:?}");
    assert!(dir.join("n450/profile.final.csv").exists());
}

#[test]
fn the_soil_column_binary_runs_its_dynamic_cases_through_the_driver() {
    // The dynamic scene on a 2 m column for 0.05 s (1.6 periods of 4 H / c_p), so the
    // check runs in seconds; the full column is the binary's job.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let dir = out_dir("soil-column");
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    let text = std::fs::read_to_string(root.join("scenes/soil-column-dynamic.toml")).unwrap();
    let short = text
        .replace("max = [1.0, 1.0, 10.0]", "max = [1.0, 1.0, 2.0]")
        .replace("min = [-inf, -inf, 9.9]", "min = [-inf, -inf, 1.9]")
        .replace(
            "position = [0.55, 0.55, 9.95]",
            "position = [0.55, 0.55, 1.95]",
        )
        .replace("end_time = 1.0", "end_time = 0.05");
    assert_ne!(short, text);
    std::fs::write(scenes.join("soil-column-dynamic.toml"), short).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_soil-column"))
        .args(["--only", "dynamic", "--threads", "2"])
        .args(["--scenes", scenes.to_str().unwrap()])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let t = pdsph_io::csv::read_table(dir.join("dynamic.csv")).unwrap();
    let (u, period) = (
        t.column("amplitude_error").unwrap(),
        t.column("period_error").unwrap(),
    );
    let u_max = t.column("u_max_m").unwrap();
    assert_eq!(u.len(), 3);
    // Measured: amplitude −4.3 % (20 spacings along the column, sampled every 10 steps),
    // period +0.8 %; the bounds leave room for neither to be wrong by a factor.
    for (a, p) in u.iter().zip(&period) {
        assert!(a.abs() < 0.1 && p.abs() < 0.02, "amplitude {a}, period {p}");
    }
    // Linear elasticity: the 2 and 4 kPa answers scale with the load (to the finite-strain
    // correction, p/M ≈ 1e-5).
    assert!((u_max[1] / u_max[0] - 2.0).abs() < 1e-3, "{u_max:?}");
    assert!((u_max[2] / u_max[0] - 4.0).abs() < 2e-3, "{u_max:?}");
    for case in ["1kPa", "2kPa", "4kPa"] {
        assert!(dir.join("dynamic").join(case).join("series.csv").exists());
    }
}

/// The spherical-shell scene at its coarsest case (Δ = 0.1 m: 272 solid, 280 gas particles)
/// for 3 ms of the pressure ramp, with the series a conservation check needs.
fn coupled_shell(edit: impl Fn(String) -> String) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join("scenes/spherical-shell.toml")).unwrap();
    let text = text[..text.find("[[sweep]]").unwrap()]
        .replace("end_time = 0.05", "end_time = 0.003")
        .replace(
            r#"quantities = ["solid_mean_stress", "gas_mean_pressure", "kinetic_energy", "strain_energy", "damping_dissipation"]"#,
            r#"quantities = ["solid_mean_stress", "gas_mean_pressure", "external_work", "energy_balance", "linear_momentum", "time_step"]"#,
        );
    assert!(
        text.contains("\"energy_balance\""),
        "the scene's series changed"
    );
    edit(text)
}

/// A scene with a solid and a gas runs through the driver as the coupled solver: the gas's
/// mean pressure follows the control's target, linear momentum stays at round-off and the
/// energy balance (solid + gas − the control's work) closes. Measured: pressure within 9e-6
/// of the target (the mean is set before each step; one step's compression moves it), energy
/// drift 3.5e-8 of the work put in (the integrator's O(Δt²) error), |Σ m v| ≤ 4e-17 kg m/s.
#[test]
fn a_coupled_scene_runs_through_the_driver_with_its_pressure_control() {
    let s = scene(&coupled_shell(|t| t));
    let mut sim = build(&s);
    let info = sim.info().clone();
    assert_eq!((info.pd_particles, info.gas_particles), (272, 280));
    assert!(
        info.stages.iter().any(|x| x == "coupling"),
        "{:?}",
        info.stages
    );
    assert!(
        info.stages
            .iter()
            .any(|x| x.starts_with("pressure_control"))
    );
    let dir = out_dir("coupled-shell");
    let summary = driver::run(&s, &s.cases[0], sim.as_mut(), &RunOptions::new(&dir)).unwrap();
    assert!(summary.finished && summary.steps > 100, "{summary:?}");
    let t = pdsph_io::csv::read_table(dir.join("series.csv")).unwrap();
    let col = |n: &str| t.column(n).unwrap();
    let (time, dt, p) = (col("time"), col("time_step"), col("gas_mean_pressure"));
    for i in 1..time.len() {
        // The target at the middle of the step that ended at this row (cosine ramp, 10 ms).
        let tm = time[i] - 0.5 * dt[i];
        let target = 25e3 * 0.5 * (1.0 - (std::f64::consts::PI * tm / 0.01).cos());
        assert!(
            (p[i] / target - 1.0).abs() < 1e-4,
            "t = {}: mean pressure {} against {target}",
            time[i],
            p[i]
        );
    }
    let (balance, work) = (col("energy_balance"), col("external_work"));
    let drift = balance
        .iter()
        .map(|b| (b - balance[0]).abs())
        .fold(0.0, f64::max);
    let put_in = *work.last().unwrap();
    assert!(put_in > 1e3, "the control did work {put_in} J");
    assert!(
        drift < 1e-6 * put_in,
        "energy drift {drift} J of {put_in} J"
    );
    for axis in ["x", "y", "z"] {
        let m = col(&format!("linear_momentum_{axis}"));
        assert!(m.iter().all(|v| v.abs() < 1e-12), "momentum {axis}: {m:?}");
    }
    assert!(
        *col("solid_mean_stress").last().unwrap() > 0.0,
        "the wall is in tension"
    );
}

/// What a coupled scene must satisfy is checked with the field named.
#[test]
fn a_coupled_scene_names_what_it_lacks() {
    let expect = |text: String, field: &str| {
        let s = scene(&text);
        let e = driver::build(&s, &s.cases[0])
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains(field), "{field}: {e}");
    };
    expect(
        coupled_shell(|t| {
            let a = t.find("[effects.coupling]").unwrap();
            let b = a + t[a..].find("\n\n").unwrap();
            format!("{}{}", &t[..a], &t[b..])
        }),
        "effects.coupling",
    );
    expect(
        coupled_shell(|t| {
            t.replace(
                "smoothing_length_ratio = 1.5075",
                "smoothing_length_ratio = 1.3",
            )
        }),
        "bodies.gas.smoothing_length_ratio",
    );
    expect(
        coupled_shell(|t| t.replacen("kernel = \"cubic_spline\"", "kernel = \"wendland_c2\"", 1)),
        "bodies.shell.influence",
    );
}

/// The solid's series quantities of a blast (issue 8): the ejecta front's rise on an axis, the
/// surface's own rise there, the fragment count and the smallest unbonded pair distance, read
/// from a pushed block.
#[test]
fn ejecta_height_fragments_and_pair_distance_read_the_solid() {
    use pdsph_io::scene::model::{EjectaHeight, Field, Quantity, SurfaceRise};
    let effects = "[effects.bond_damage]\ncritical_stretch = 0.5\n\
                   [effects.contact]\ndistance_ratio = 0.9\nstiffness_ratio = 1.0";
    let s = scene(&block(ELASTIC, effects, STEPS));
    let mut sim = build(&s);
    let front = |body: &str| {
        Quantity::EjectaHeight(EjectaHeight {
            body: body.into(),
            surface_point: vec![0.3, 0.3, 1.2],
            axis: vec![0.0, 0.0, 2.0],
            axis_radius: 0.15,
            include_unbonded: false,
            surface_depth: None,
        })
    };
    // At rest the rise is zero although the top particles sit Δ/2 below the surface.
    assert_eq!(sim.quantity(&front("block")).unwrap(), vec![0.0]);
    assert_eq!(sim.quantity(&Quantity::FragmentCount).unwrap(), vec![1.0]);
    // In an intact lattice every pair near enough for contact is bonded: no candidate.
    assert_eq!(
        sim.quantity(&Quantity::MinPairDistance).unwrap(),
        vec![f64::INFINITY]
    );
    let err = sim.quantity(&front("gas")).unwrap_err().to_string();
    assert!(err.contains("ejecta_height.body"), "{err}");
    driver::run(
        &s,
        &s.cases[0],
        sim.as_mut(),
        &RunOptions::new(out_dir("ejecta")),
    )
    .unwrap();
    // The pressure pushed the top down: the rise is the highest near-axis top particle's.
    let (x, u) = (sim.reference(), sim.field(Field::Displacement).unwrap());
    let expected = (0..x.len())
        .filter(|&i| {
            let [a, b, _] = x[i];
            (a - 0.3).powi(2) + (b - 0.3).powi(2) <= 0.15f64.powi(2)
        })
        .map(|i| x[i][2] + u[3 * i + 2])
        .fold(f64::NEG_INFINITY, f64::max)
        - 1.15;
    let rise = sim.quantity(&front("block")).unwrap()[0];
    assert!(rise < 0.0, "{rise}");
    assert!(
        (rise - expected).abs() <= 1e-15,
        "{rise} against {expected}"
    );
    // The surface layer alone (reference height within 5 cm of the top layer's 1.15 m).
    let skin = sim
        .quantity(&Quantity::EjectaHeight(EjectaHeight {
            body: "block".into(),
            surface_point: vec![0.3, 0.3, 1.2],
            axis: vec![0.0, 0.0, 2.0],
            axis_radius: 0.15,
            include_unbonded: false,
            surface_depth: Some(0.05),
        }))
        .unwrap()[0];
    let expected_skin = (0..x.len())
        .filter(|&i| {
            let [a, b, z] = x[i];
            (a - 0.3).powi(2) + (b - 0.3).powi(2) <= 0.15f64.powi(2) && z >= 1.15 - 0.05
        })
        .map(|i| x[i][2] + u[3 * i + 2])
        .fold(f64::NEG_INFINITY, f64::max)
        - 1.15;
    assert!(
        (skin - expected_skin).abs() <= 1e-15,
        "{skin} against {expected_skin}"
    );
    // The surface layer's own rise, followed as material: the mean vertical displacement of
    // the particles that started within 0.15 m of the axis and 5 cm of the top (the lattice's
    // volumes are equal, so the volume weights cancel but for round-off: a few ulps).
    let rise = |body: &str| {
        sim.quantity(&Quantity::SurfaceRise(SurfaceRise {
            body: body.into(),
            surface_point: vec![0.3, 0.3, 1.2],
            axis: vec![0.0, 0.0, 2.0],
            axis_radius: 0.15,
            surface_depth: 0.05,
        }))
    };
    let patch: Vec<usize> = (0..x.len())
        .filter(|&i| {
            let [a, b, z] = x[i];
            (a - 0.3).powi(2) + (b - 0.3).powi(2) <= 0.15f64.powi(2) && z >= 1.15 - 0.05
        })
        .collect();
    let mean = patch.iter().map(|&i| u[3 * i + 2]).sum::<f64>() / patch.len() as f64;
    let material = rise("block").unwrap()[0];
    assert!(material < 0.0, "{material}");
    assert!(
        (material - mean).abs() <= 1e-14 * mean.abs(),
        "{material} against {mean}"
    );
    let err = rise("gas").unwrap_err().to_string();
    assert!(err.contains("surface_rise.body"), "{err}");
    assert_eq!(sim.quantity(&Quantity::FragmentCount).unwrap(), vec![1.0]);
    // One fragment of every particle: a single count in its size bin, and it is the largest.
    let n = x.len() as u64;
    let sizes = sim.quantity(&Quantity::FragmentSizes).unwrap();
    let mut expected = vec![0.0; sizes.len()];
    expected[n.ilog2() as usize] = 1.0;
    *expected.last_mut().unwrap() = n as f64;
    assert_eq!(sizes, expected);
}

/// Runs a verification binary on `scene` into `dir` with the cases listed, on 2 threads, and
/// asserts it exits 0 (its own acceptance checks held); returns its standard output.
fn run_verification(exe: &str, scene: &Path, dir: &Path, cases: &str) -> String {
    let out = std::process::Command::new(exe)
        .args(["--scene", scene.to_str().unwrap(), "--out"])
        .arg(dir)
        .args(["--cases", cases, "--threads", "2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// The soil-blast binary (Sec. 5.3) end to end on a coarse lattice (Δ = 2 mm) for 6 µs: the
/// scene runs through the driver and through the near-field crush (erosion takes about a
/// hundred particles here), writes dome.csv and blast.csv, and the energy budget closes within
/// issue 8's 2 %.
#[test]
fn the_soil_blast_binary_runs_its_scene_past_the_near_field_crush() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let dir = out_dir("soil-blast");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("scenes/soil-blast.toml")).unwrap();
    let sweep = text.find("[[sweep]]").expect("the scene's sweep");
    let text = text[..sweep].replace("end_time = 50e-6", "end_time = 6e-6")
        + "[[sweep]]\nkey = \"lattice.spacing\"\nvalues = [2.0e-3]\nlabels = [\"coarse\"]\n";
    let scene = dir.join("soil-blast.toml");
    std::fs::write(&scene, text).unwrap();
    run_verification(env!("CARGO_BIN_EXE_soil-blast"), &scene, &dir, "coarse");
    let dome = pdsph_io::csv::read_table(dir.join("coarse/dome.csv")).unwrap();
    let t = dome.column("time_s").unwrap();
    assert!((t.last().unwrap() - 6e-6).abs() < 1e-12, "{t:?}");
    let h = dome.column("dome_height_m").unwrap();
    assert_eq!(h[0], 0.0);
    assert!(h.iter().all(|x| x.is_finite()));
    let blast = pdsph_io::csv::read_table(dir.join("blast.csv")).unwrap();
    let e = blast.column("energy_rel_error").unwrap()[0];
    assert!(e < 0.02, "energy budget off by {e}");
    let fragments = blast.column("fragments").unwrap()[0];
    assert!(
        fragments > 1.0,
        "no particle eroded: {fragments} fragment(s)"
    );
    // The size distribution accounts for every fragment, and the largest is in it.
    let sizes = pdsph_io::csv::read_table(dir.join("coarse/fragments.csv")).unwrap();
    let bins: Vec<Vec<f64>> = pdsph_io::scene::model::Quantity::FragmentSizes
        .columns(3)
        .iter()
        .map(|c| {
            sizes
                .column(c.trim_start_matches("fragment_sizes."))
                .unwrap()
        })
        .collect();
    let (counts, largest) = bins.split_at(bins.len() - 1);
    let at_end: f64 = counts.iter().map(|c| *c.last().unwrap()).sum();
    assert_eq!(at_end, fragments, "the bins hold every fragment");
    let largest = *largest[0].last().unwrap();
    assert_eq!(largest, blast.column("largest_fragment").unwrap()[0]);
    let bin = pdsph_io::scene::model::fragment_size_bin(largest as u64);
    assert!(
        *counts[bin].last().unwrap() >= 1.0,
        "the largest fragment's bin"
    );
}

/// The buried-charge binary (Bergeron's barrel, Fig. 12) end to end on a small barrel
/// (radius 0.15 m) at Δ = 15 mm for 60 µs, both depths of burial, on the binary's default scene
/// (the sand compacting along its crush curve): the scene runs through the driver with the
/// cylindrical wall, the C4 (JWL) charge and erosion; the per-depth files are written; the
/// energy budget closes within issue 8's 2 % and the shallower charge's bubble is the higher
/// (the binary's own acceptance, exit code 0, with a single spacing).
#[test]
fn the_buried_charge_binary_runs_both_depths() {
    buried_charge_on_a_small_barrel("buried-charge-compacting.toml");
}

/// The same on the elastic–plastic sand without the crush curve (`--scene
/// scenes/buried-charge.toml`).
#[test]
fn the_buried_charge_binary_runs_both_depths_in_the_elastic_sand() {
    buried_charge_on_a_small_barrel("buried-charge.toml");
}

fn buried_charge_on_a_small_barrel(scene_file: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let dir = out_dir(scene_file.trim_end_matches(".toml"));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("scenes").join(scene_file)).unwrap();
    let sweep = text.find("[[sweep]]").expect("the scene's sweep");
    assert_eq!(text.matches("radius = 0.4572").count(), 2, "body and wall");
    let text = text[..sweep]
        .replace("radius = 0.4572", "radius = 0.15")
        .replace("end_time = 0.8e-3", "end_time = 60e-6")
        .replace("interval = 0.05e-3", "interval = 30e-6")
        + "[[sweep]]\nkey = \"bodies.c4.geometry.charge.top\"\n\
           values = [[0.0, 0.0, 0.6807], [0.0, 0.0, 0.6307]]\nlabels = [\"dob3\", \"dob8\"]\n\
           [[sweep]]\nkey = \"lattice.spacing\"\nvalues = [0.015]\nlabels = [\"coarse\"]\n";
    let scene = dir.join(scene_file);
    std::fs::write(&scene, text).unwrap();
    run_verification(
        env!("CARGO_BIN_EXE_buried-charge"),
        &scene,
        &dir,
        "dob3-coarse,dob8-coarse",
    );
    let read = |f: &str| pdsph_io::csv::read_table(dir.join(f)).unwrap();
    let (b3, b8) = (read("bubble_dob3.csv"), read("bubble_dob8.csv"));
    let (h3, h8) = (
        b3.column("height_m").unwrap(),
        b8.column("height_m").unwrap(),
    );
    assert_eq!((h3[0], h8[0]), (0.0, 0.0));
    assert!(
        h3.last().unwrap() > h8.last().unwrap(),
        "{:?} against {:?}",
        h3.last(),
        h8.last()
    );
    let summary = read("buried.csv");
    let dob = summary.column("dob_m").unwrap();
    assert!(
        (dob[0] - 0.03).abs() < 1e-12 && (dob[1] - 0.08).abs() < 1e-12,
        "{dob:?}"
    );
    for e in summary.column("energy_rel_error").unwrap() {
        assert!(e < 0.02, "energy budget off by {e}");
    }
    assert!(dir.join("bubble_dob3.png").exists() && dir.join("bubble_dob8.png").exists());
    // The budget's wall and contact terms are in the series (the balance includes them).
    let series = read("dob3-coarse/series.csv");
    for (name, lower) in [("wall_dissipation", 0.0), ("contact_energy", 0.0)] {
        let col = series.column(name).unwrap();
        assert!(
            col.iter().all(|x| x.is_finite() && *x >= lower),
            "{name}: {col:?}"
        );
    }
}

/// The ideal-gas ball (γ = 1.4, e₀ = 4.29 MJ/kg, R = 5 cm) at Δ = 7.5 mm with the cubic
/// spline, the sweep case that stopped at step 292 (docs/accuracy-cost.md): the spline's
/// pairing instability leaves isolated pairs at the edge, whose continuity density reaches zero
/// as they separate, and the time step collapses. With the density floor (the default) the run
/// reaches its end (the driver's guard checks every field for NaN) and the energy balance
/// holds within the issue's 0.5 %; with
/// the floor off (`sph.density_floor = 0`) the same run still collapses, so the test can fail.
#[test]
fn the_density_floor_keeps_an_isolated_pair_from_collapsing() {
    let text = |floor: &str| {
        gas_ball(400)
            .replace("spacing = 0.005", "spacing = 0.0075")
            .replace("radius = 0.02", "radius = 0.05")
            .replace("smoothing_length_ratio = 1.5", "smoothing_length_ratio = 1.2")
            .replace(
                "[materials.tnt.jwl]\nreference_density = 1630.0\na = 371.2e9\nb = 3.231e9\nr1 = 4.15\nr2 = 0.95\nomega = 0.30\ndetonation_energy = 7.0e9",
                "[materials.tnt.ideal_gas]\ngamma = 1.4",
            )
            .replace(
                "variable_smoothing_length = true }",
                &format!("variable_smoothing_length = true{floor} }}"),
            )
            .replace(
                "\"linear_momentum\"]",
                "\"linear_momentum\", \"floored_particles\"]",
            )
    };
    let off = scene(&text(", density_floor = 0.0"));
    let e = driver::run(
        &off,
        &off.cases[0],
        build(&off).as_mut(),
        &RunOptions::new(out_dir("floor-off")),
    )
    .unwrap_err();
    let RunError::BlowUp { what, .. } = &e else {
        panic!("expected the time step to collapse without the floor, got {e}");
    };
    assert!(what.contains("time step collapsed"), "{what}");

    let on = scene(&text(""));
    let dir = out_dir("floor-on");
    driver::run(
        &on,
        &on.cases[0],
        build(&on).as_mut(),
        &RunOptions::new(&dir),
    )
    .expect("the floored run reaches its end");
    let balance = driver::cases::series_column(&dir, "energy_balance").unwrap();
    let e0 = balance[0];
    let drift = balance.iter().fold(0.0f64, |m, e| m.max((e - e0).abs())) / e0;
    // The floor did bind (what the test is about), and the series says so.
    let floored = driver::cases::series_column(&dir, "floored_particles").unwrap();
    let most = floored.iter().copied().fold(0.0f64, f64::max);
    println!("floored ball: energy drift {drift:.2e} over 400 steps, at most {most} floored");
    assert!(drift < 5e-3, "energy drift {drift}");
    assert!(floored[0] == 0.0 && most >= 1.0, "{floored:?}");
}

/// The solid's stable-step vote with `solver.explicit.stable_step = "conservative"` is the CFL
/// fraction of the stiffness bound 2/√λ̄ (`PdSolver::conservative_critical_step`, no eigenvalue
/// solve), and below the default vote from 2/ω_max, since the bound is a lower bound of the
/// critical step. In a coupled scene the conservative vote is taken at once, not deferred as
/// the eigenvalue estimate is.
#[test]
fn the_conservative_stable_step_is_the_bound_and_below_the_eigenvalue_step() {
    use constitutive::ConstitutiveModel;
    use pd_core::PdSolver;
    use pdsph_apps::pd_build::{BuildError, PdCase, PdJob, run_pd};
    struct Bound;
    impl PdJob<f64, 3> for Bound {
        type Output = f64;
        fn run<M: ConstitutiveModel<f64, 3> + 'static>(
            self,
            s: PdSolver<f64, 3, M>,
            _case: &PdCase<f64, 3>,
        ) -> Result<f64, BuildError> {
            Ok(s.conservative_critical_step())
        }
    }
    let conservative = |t: String| {
        t.replace(
            "[solver.explicit]",
            "[solver.explicit]\nstable_step = \"conservative\"",
        )
    };
    let solid_vote = |s: &Scene| {
        let votes = build(s).stable_dt().unwrap();
        votes
            .iter()
            .find(|v| v.0.starts_with("peridynamics"))
            .copied()
            .unwrap()
    };
    let time = "cfl = 0.5\nend_time = 1e-3";
    let eigen = solid_vote(&scene(&block(ELASTIC, "", time))).1;
    let s = scene(&conservative(block(ELASTIC, "", time)));
    let vote = solid_vote(&s).1;
    let bound = run_pd::<f64, 3, _>(&s, &s.cases[0], Bound).unwrap();
    println!("solid vote: eigenvalue {eigen:e} s, conservative {vote:e} s");
    assert_eq!(vote, 0.5 * bound);
    assert!(vote < eigen, "{vote} against {eigen}");

    let (name, dt) = solid_vote(&scene(&coupled_shell(conservative)));
    assert_eq!(name, "peridynamics");
    assert!(dt.is_finite() && dt > 0.0, "{dt}");
}
