//! `pdsph sweep` end to end on a tiny grid (issue 9): the Sod shock tube at two resolutions,
//! run by the driver, measured against the exact Riemann solution, written as CSV, PNG and a
//! report section; and the sweep file's bad input named field by field.

use pdsph_apps::sweep::{
    Sweep, SweepError, observed_orders, pareto_front, run, write_outputs, write_report,
};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pdsph-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_sweep(dir: &Path, body: &str) -> PathBuf {
    let f = dir.join("tiny.toml");
    let scene = scenes().join("shock-tube-sod.toml");
    std::fs::write(
        &f,
        format!(
            "case = \"sod\"\nscene = {:?}\n{body}",
            scene.display().to_string()
        ),
    )
    .unwrap();
    f
}

const TINY: &str = r#"
convergence = "spacing"
targets = [0.015]
remove = ["output.plots"]
[[axis]]
name = "spacing"
values = [0.005, 0.0025]
scale = { "lattice.spacing" = 1.0, "bodies.right.spacing" = 8.0 }
"#;

#[test]
fn a_tiny_sod_sweep_runs_end_to_end_and_its_error_falls_with_the_spacing() {
    let dir = tmp("tiny");
    let sweep = Sweep::load(write_sweep(&dir, TINY)).unwrap();
    assert_eq!(sweep.points.len(), 2);
    sweep.check().unwrap();
    let out = dir.join("out");
    let runs = run(sweep, &out, Some(1)).unwrap();
    let (coarse, fine) = (&runs.runs[0], &runs.runs[1]);
    for m in [coarse, fine] {
        assert!(m.failure.is_none(), "{:?}", m.failure);
        assert!(m.error.is_finite() && m.error > 0.0);
        assert!(m.wall_s > 0.0);
        // 0.5/Δ + 0.5/(8Δ) particles.
        let dx: f64 = m.point.choices[0].parse().unwrap();
        let n = (0.5 / dx).round() as usize + (0.5 / (8.0 * dx)).round() as usize;
        assert_eq!(m.particles, n);
        #[cfg(target_os = "linux")]
        assert!(m.peak_mib > 1.0, "peak {} MiB", m.peak_mib);
    }
    // The error falls as Δ shrinks, at the L1 order of ρ issue 6 asks of this solver (≥ 0.6;
    // a smeared shock limits it to first order).
    assert!(
        fine.error < coarse.error,
        "{} !< {}",
        fine.error,
        coarse.error
    );
    let orders = observed_orders(&runs);
    assert_eq!(orders.len(), 1);
    assert!(orders[0].order >= 0.6, "order {}", orders[0].order);
    // The most accurate run is on the Pareto front whatever the timings.
    assert!(pareto_front(&runs.runs).contains(&1));

    let (csv, png) = write_outputs(&runs, &out).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows[0], "case,spacing,error,wall_s,peak_mib");
    assert_eq!(rows.len(), 3);
    assert!(rows[1].starts_with("tiny,0.005,"), "{}", rows[1]);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    // Each run's scene is kept beside its outputs.
    assert!(out.join("tiny/0.0025/scene.toml").exists());

    let report = dir.join("report.md");
    write_report(&report, &[runs], &out, "pdsph sweep tiny.toml").unwrap();
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(
        md.contains("| spacing | particles | steps | error |"),
        "{md}"
    );
    assert!(md.contains("Observed orders along `spacing`"));
    assert!(md.contains("For an error of"));
    assert!(dir.join("report/tiny.png").exists() && dir.join("report/tiny.csv").exists());
}

fn load_err(body: &str) -> SweepError {
    let dir = tmp("bad");
    let f = write_sweep(&dir, body);
    Sweep::load(&f).and_then(|s| s.check()).unwrap_err()
}

#[test]
fn bad_sweep_files_name_the_field_and_what_was_expected() {
    let axis = "[[axis]]\nname = \"precision\"\nkey = \"precision\"\nvalues = [\"f64\"]\n";
    let cases: Vec<(String, &[&str], u8)> = vec![
        (
            format!("{axis}[[axis]]\nname = \"x\"\nkye = \"a\"\nvalues = [1]\n"),
            &["axis[1]", "unknown field `kye`"],
            2,
        ),
        (
            "[[axis]]\nname = \"x\"\nkey = \"a\"\nthreads = true\nvalues = [1]\n".into(),
            &["axis[0] (x)", "exactly one of key, keys, scale or threads"],
            2,
        ),
        (
            "[[axis]]\nname = \"error\"\nkey = \"precision\"\nvalues = [\"f64\"]\n".into(),
            &["axis[0] (error): name"],
            2,
        ),
        (
            "[[axis]]\nname = \"s\"\nkey = \"solver\"\nvalues = [{ explicit = {} }]\n".into(),
            &["values[0]", "needs labels"],
            2,
        ),
        (
            format!("convergence = \"spacing\"\n{axis}"),
            &["convergence", "\"spacing\" is not the name of an axis"],
            2,
        ),
        (
            format!("targets = [-1.0]\n{axis}"),
            &["targets[0]", "positive"],
            2,
        ),
        (
            "[[axis]]\nname = \"p\"\nkey = \"nosuch.table.key\"\nvalues = [1]\n".into(),
            &["point 1", "the scene has no table \"nosuch\""],
            2,
        ),
        (
            "[[axis]]\nname = \"p\"\nkey = \"precision\"\nvalues = [\"f16\"]\n".into(),
            &["point f16", "precision"],
            2,
        ),
        (
            format!("remove = [\"output.nothing\"]\n{axis}"),
            &["remove[0]", "no key \"output.nothing\""],
            2,
        ),
        ("".into(), &["axis"], 2),
        (
            "[[axis]]\nname = \"p\"\nkey = \"precision\"\nvalues = [\"f64\"]\nlabels = [\"../x\"]\n".into(),
            &["axis[0] (p): labels[0]", "folder name"],
            2,
        ),
        (
            "[[axis]]\nname = \"p\"\nkey = \"precision\"\nvalues = [\"f64\", \"f32\"]\nlabels = [\"a\", \"a\"]\n".into(),
            &["labels[1]", "twice"],
            2,
        ),
        (
            format!("[fixed]\ntime.cfl = 0.3\n{axis}"),
            &["fixed.time: would replace the scene's table [time]", "end_time"],
            2,
        ),
        (
            "convergence = \"s\"\n[[axis]]\nname = \"s\"\nkey = \"lattice.spacing\"\nvalues = [0.01, 0.01]\nlabels = [\"a\", \"b\"]\n".into(),
            &["convergence", "repeats a value"],
            2,
        ),
        (
            format!("reference = 0.3\n{axis}"),
            &["reference", "expected no reference"],
            2,
        ),
    ];
    for (body, needles, code) in cases {
        let e = load_err(&body);
        let msg = e.to_string();
        for n in needles {
            assert!(msg.contains(n), "{body}\n→ {msg}\n(expected {n:?})");
        }
        assert_eq!(e.exit_code(), code, "{msg}");
    }
    // A convergence study without its reference.
    let dir = tmp("bad-reference");
    let f = dir.join("bubble.toml");
    let scene = scenes().join("buried-charge.toml");
    std::fs::write(
        &f,
        format!(
            "case = \"buried-charge\"\nscene = {:?}\n{axis}",
            scene.display().to_string()
        ),
    )
    .unwrap();
    let msg = Sweep::load(&f).unwrap_err().to_string();
    assert!(
        msg.contains("reference: missing") && msg.contains("finest"),
        "{msg}"
    );
}

#[test]
fn a_material_point_sweep_converges_at_first_order_in_simple_shear() {
    let dir = tmp("mp");
    let f = dir.join("mp.toml");
    std::fs::write(
        &f,
        r#"
case = "material-point"
convergence = "increment"
[material_point]
path = "simple_shear"
strain = 0.02
reference_increment = 1e-5
[material_point.material]
dilation_angle = 0.0
[[axis]]
name = "increment"
key = "increment"
values = [1e-3, 5e-4]
"#,
    )
    .unwrap();
    let sweep = Sweep::load(&f).unwrap();
    sweep.check().unwrap();
    let runs = run(sweep, &dir.join("out"), Some(1)).unwrap();
    for m in &runs.runs {
        assert!(m.failure.is_none(), "{:?}", m.failure);
        assert_eq!(m.particles, 1);
    }
    assert_eq!((runs.runs[0].steps, runs.runs[1].steps), (20, 40));
    // The return mapping is backward Euler: first order in the strain increment along a path
    // whose principal frame rotates (the measured order is 1.00; the bound leaves room for
    // the reference's own error at 1e-5, 2 % of the finer run's).
    let orders = observed_orders(&runs);
    assert!(
        (0.9..1.1).contains(&orders[0].order),
        "order {}",
        orders[0].order
    );
}

#[test]
fn bad_material_point_sweeps_name_the_field() {
    let dir = tmp("mpbad");
    let cases: &[(&str, &str)] = &[
        (
            "[material_point]\nincrement = -1.0\n",
            "material_point.increment: -1",
        ),
        ("[material_point]\nstrian = 0.1\n", "unknown field `strian`"),
        (
            "[material_point]\nconfining_pressure = -1.0\n",
            "material_point.confining_pressure",
        ),
        (
            "[material_point.material]\npoisson_ratio = 0.5\n",
            "material_point.material: poisson_ratio",
        ),
        (
            "scene = \"x.toml\"\n",
            "scene: the material point runs no scene",
        ),
    ];
    for (body, needle) in cases {
        let f = dir.join("mp.toml");
        std::fs::write(
            &f,
            format!(
                "case = \"material-point\"\n{body}[[axis]]\nname = \"p\"\nkey = \"precision\"\nvalues = [\"f64\"]\n"
            ),
        )
        .unwrap();
        let e = Sweep::load(&f).and_then(|s| s.check()).unwrap_err();
        assert!(e.to_string().contains(needle), "{body}→ {e}");
        assert_eq!(e.exit_code(), 2);
    }
}

/// Every sweep file the project ships loads, and every point of it is a valid scene, so that
/// the report's command cannot fail on its input hours into a run.
#[test]
fn every_committed_sweep_file_loads_and_its_points_validate() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sweeps");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for f in &files {
        let s = Sweep::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        s.check().unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
}

/// The shell verification (`apps::shell::verify`, what the `shell` sweep case measures) on the
/// paper's coarse Δ = 0.1 m with ν = 0.45 over 30 ms (about 1.5 s): the gas reaches its
/// pressure, and the wall's mean stress and mid-wall hoop stress come out tensile, as Lamé's
/// are for an inner pressure, with finite errors. Not an accuracy test: at this spacing the wall
/// is one particle thick (docs/accuracy-cost.md: errors of several hundred per cent).
#[test]
fn the_shell_verification_reads_a_finished_coarse_shell() {
    use pdsph_apps::driver::cases::run_listed;
    use pdsph_io::scene::{Scene, SceneSource};
    let text = std::fs::read_to_string(scenes().join("spherical-shell.toml")).unwrap();
    let text = text[..text.find("[[sweep]]").unwrap()]
        .replace("end_time = 0.05", "end_time = 0.03")
        .replace("poisson_ratio = 0.499", "poisson_ratio = 0.45");
    let scene = Scene::from_source(SceneSource::from_text("shell.toml", &text)).unwrap();
    let case = scene.cases[0].clone();
    let out = tmp("shell");
    let runs = run_listed(
        scene,
        &[("coarse".into(), case)],
        &out,
        Some(2),
        "test",
        pdsph_apps::shell::verify,
    )
    .unwrap();
    let v = &runs.results[0].1;
    println!(
        "p {:.4e} Pa, mean stress {:.4e} against {:.4e}, hoop {:.4e} against {:.4e} ({} mid-wall)",
        v.pressure, v.mean_stress, v.lame_mean, v.hoop_mid, v.lame_hoop_mid, v.mid_particles
    );
    assert!(v.pressure > 0.0 && v.lame_mean > 0.0 && v.lame_hoop_mid > 0.0);
    assert!(v.mean_stress > 0.0, "mean stress {}", v.mean_stress);
    assert!(v.hoop_mid > 0.0, "hoop {}", v.hoop_mid);
    assert!(v.mid_particles > 0);
    assert!(v.mean_error().is_finite() && v.hoop_error().is_finite());
}
