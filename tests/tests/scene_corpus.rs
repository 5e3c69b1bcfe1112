//! Every scene in `scenes/` parses, validates and generates its particles in every sweep case;
//! every broken scene in `tests/scenes/broken/` fails with the error its header names; a shipped
//! scene warns only where its header declares it (`# expect-warning: KEY.PATH reason`).
//!
//! A broken scene starts with comment lines
//! `# expect-path: KEY.PATH`, `# expect-message: FRAGMENT` and optionally `# expect-line: N`;
//! the test requires an error diagnostic with exactly that key path, a message containing the
//! fragment and (if given) that line. Errors are looked for in loading (syntax, schema,
//! phase-1 validation) and then in particle generation (phase 2) of every case.

use pdsph_io::generate::generate;
use pdsph_io::scene::{Case, Diagnostic, Precision, Scene, SceneError};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The text of a file of the repository (`scenes/…`, `tests/scenes/broken/…`).
fn text_of(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A scene loaded from an edited text, as `Scene::load` would load it from a file.
fn load_text(text: &str) -> Result<Scene, SceneError> {
    Scene::from_source(pdsph_io::scene::SceneSource::from_text("edited.toml", text))
}

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn particles(scene: &Scene, case: &Case) -> Result<(usize, Vec<Diagnostic>), SceneError> {
    let s = &case.scene;
    macro_rules! go {
        ($t:ty, $d:literal) => {
            generate::<$t, $d>(scene, case).map(|p| (p.len(), p.warnings))
        };
    }
    match (s.precision, s.dimension) {
        (Precision::F32, 1) => go!(f32, 1),
        (Precision::F32, 2) => go!(f32, 2),
        (Precision::F32, _) => go!(f32, 3),
        (Precision::F64, 1) => go!(f64, 1),
        (Precision::F64, 2) => go!(f64, 2),
        (Precision::F64, _) => go!(f64, 3),
    }
}

/// All errors of loading, then of generating each case.
fn all_errors(path: &Path) -> Vec<Diagnostic> {
    match Scene::load(path) {
        Err(e) => match e {
            SceneError::Invalid { diagnostics } => diagnostics,
            other => panic!("{}: unexpected error kind: {other}", path.display()),
        },
        Ok(scene) => {
            let mut out = Vec::new();
            for c in &scene.cases {
                if let Err(e) = particles(&scene, c) {
                    out.extend(e.diagnostics().iter().cloned());
                }
            }
            out
        }
    }
}

#[test]
fn every_scene_parses_validates_and_generates() {
    let files = toml_files(&root().join("scenes"));
    assert!(files.len() >= 10, "scenes/ holds {} files", files.len());
    for f in &files {
        let scene = match Scene::load(f) {
            Ok(s) => s,
            Err(e) => panic!("{} does not load:\n{e}", f.display()),
        };
        assert!(!scene.cases.is_empty());
        for c in &scene.cases {
            match particles(&scene, c) {
                Ok((n, _)) => assert!(n > 0),
                Err(e) => panic!("{} case {:?}:\n{e}", f.display(), c.label),
            }
        }
    }
}

/// The warnings a shipped scene declares it knowingly carries: one `# expect-warning: KEY.PATH`
/// line per warning (the reason follows the path on the same line).
fn declared_warnings(text: &str) -> Vec<String> {
    let mut v: Vec<String> = text
        .lines()
        .filter_map(|l| l.strip_prefix("# expect-warning:"))
        .filter_map(|rest| rest.split_whitespace().next().map(str::to_string))
        .collect();
    v.sort();
    v
}

#[test]
fn the_shipped_scenes_warn_only_where_they_say_so() {
    // A warning on a shipped scene is a fault of the scene, a warning that fires on good input,
    // or a choice the scene makes knowingly (the paper's ν = 0.499, a default resolution that
    // is coarse on purpose) and then declares with its reason. Loading warnings of the scene,
    // then generation warnings of its first case; an undeclared warning and a declared one
    // that no longer fires both fail.
    let mut wrong = Vec::new();
    for f in &toml_files(&root().join("scenes")) {
        let text = std::fs::read_to_string(f).unwrap();
        let scene = Scene::load(f).unwrap();
        let mut got: Vec<(String, String)> = scene
            .warnings
            .iter()
            .map(|w| (w.path.clone(), w.message.clone()))
            .collect();
        let generated = particles(&scene, &scene.cases[0]).unwrap().1;
        got.extend(generated.into_iter().map(|w| (w.path, w.message)));
        let mut paths: Vec<String> = got.iter().map(|(p, _)| p.clone()).collect();
        paths.sort();
        if paths != declared_warnings(&text) {
            wrong.push(format!(
                "{}: declares {:?}, warns {got:?}",
                f.display(),
                declared_warnings(&text)
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_coarse_body_is_warned_below_a_cube_4_on_a_side() {
    // 4ᴰ particles: in 1D the shock tube's right state (50 particles, not coarse) at 4 and at 3
    // particles pins the edge; in 3D the buried charge's 32-particle charge (12 mm) warns, which
    // its scene declares (checked above).
    let text = text_of("scenes/shock-tube-sod.toml");
    let right = "geometry = { box = { min = [0.0], max = [0.5] } }\nspacing = 0.01\n";
    assert!(text.contains(right));
    let coarse = |text: &str| {
        let scene = load_text(text).unwrap();
        let (_, w) = particles(&scene, &scene.cases[0]).unwrap();
        w.into_iter()
            .filter(|w| w.path == "bodies.right.geometry" && w.message.contains("too coarse"))
            .count()
    };
    let at = |spacing: &str| text.replace(right, &right.replace("0.01", spacing));
    assert_eq!(coarse(&text), 0);
    // 0.5 m at 0.125 m holds 4 lattice points, at 0.16 m 3.
    assert_eq!(coarse(&at("0.125")), 0);
    assert_eq!(coarse(&at("0.16")), 1);
}

#[test]
fn the_paper_examples_are_expressed() {
    // Spot checks that the scenes carry the paper's numbers (not a full restatement).
    let s = Scene::load(root().join("scenes/soil-column.toml")).unwrap();
    // 3 loads × 2 loadings × 2 methods × 2 precisions, plus the scene as written.
    assert_eq!(s.cases.len(), 25);
    assert!(s.case(Some("4kPa-ramp-krylov-f32")).is_some());
    let s = Scene::load(root().join("scenes/buried-charge.toml")).unwrap();
    let c = s.case(Some("dob8-paper-sand")).unwrap();
    let (n, _) = particles(&s, c).unwrap();
    assert!((900_000..1_100_000).contains(&n), "{n} particles");
    let s = Scene::load(root().join("scenes/soil-blast.toml")).unwrap();
    let (n, _) = particles(&s, s.case(Some("paper")).unwrap()).unwrap();
    assert!(
        (300_000..360_000).contains(&n),
        "{n} particles (paper: 327,709)"
    );
}

struct Expect {
    path: String,
    message: String,
    line: Option<usize>,
}

fn expectation(f: &Path) -> Expect {
    let text = std::fs::read_to_string(f).unwrap();
    let get = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("# {k}:")))
            .map(|s| s.trim().to_string())
    };
    Expect {
        path: get("expect-path").unwrap_or_else(|| panic!("{}: no expect-path", f.display())),
        message: get("expect-message")
            .unwrap_or_else(|| panic!("{}: no expect-message", f.display())),
        line: get("expect-line").map(|s| s.parse().unwrap()),
    }
}

#[test]
fn every_broken_scene_fails_with_its_expected_error() {
    let files = toml_files(&root().join("tests/scenes/broken"));
    assert!(files.len() >= 40, "{} broken scenes", files.len());
    let mut failures = Vec::new();
    for f in &files {
        let e = expectation(f);
        let errors = all_errors(f);
        let hit = errors.iter().find(|d| {
            d.is_error()
                && d.path == e.path
                && d.message.contains(&e.message)
                && e.line
                    .is_none_or(|l| d.location.is_some_and(|x| x.line == l))
        });
        if hit.is_none() {
            let got: Vec<String> = errors.iter().map(|d| format!("    {d}")).collect();
            failures.push(format!(
                "{}: expected an error at {:?} (line {:?}) containing {:?}; got:\n{}",
                f.display(),
                e.path,
                e.line,
                e.message,
                got.join("\n")
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn a_good_scene_becomes_broken_by_each_edit() {
    // The corpus is derived from one good scene: make sure that scene is good, so each broken
    // file fails because of its own edit.
    let base = text_of("tests/scenes/broken/poisson-half.toml");
    let good = base.replace("poisson_ratio = 0.5", "poisson_ratio = 0.25");
    let dir = std::env::temp_dir().join(format!("pdsph-corpus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("good.toml");
    std::fs::write(&p, good).unwrap();
    let errors = all_errors(&p);
    assert!(errors.iter().all(|d| !d.is_error()), "{errors:?}");
}

#[test]
fn a_platen_may_share_particles_with_a_roller_on_another_component() {
    // The conflicting-boundaries scene pushes (velocity) a set that overlaps a fixed one. A
    // platen prescribing z only over a roller along x shares no component: accepted. The same
    // platen over a roller along z shares one: the conflict is named.
    let base = text_of("tests/scenes/broken/conflicting-boundaries.toml");
    let platen = base.replace(
        "condition = { velocity = { velocity = [0.0, 0.0, 1.0] } }",
        "condition = { velocity = { velocity = [0.0, 0.0, 1.0], components = [\"z\"] } }",
    );
    assert_ne!(platen, base);
    let dir = std::env::temp_dir().join(format!("pdsph-platen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, roller: &str| {
        let p = dir.join(name);
        let text = platen.replace(
            "condition = \"fixed\"",
            &format!("condition = {{ roller = {{ normal = {roller} }} }}"),
        );
        std::fs::write(&p, text).unwrap();
        p
    };
    let apart = all_errors(&write("apart.toml", "[1.0, 0.0, 0.0]"));
    assert!(apart.iter().all(|d| !d.is_error()), "{apart:?}");
    let shared = all_errors(&write("shared.toml", "[0.0, 0.0, 1.0]"));
    assert!(
        shared.iter().any(|d| d.is_error()
            && d.path == "boundaries.push.region"
            && d.message.contains("on the same component")),
        "{shared:?}"
    );
}

#[test]
fn a_displacement_controlled_static_solve_of_a_bare_body_is_warned() {
    // Issue 5: a bare column pushed at one end converged to an hourglass mode, silently. The
    // lubricated unconfined column is such a solve; it carries zero-energy-mode control, and
    // without it the scene still loads but warns.
    let text = text_of("scenes/soil-column-unconfined-lubricated.toml");
    let control = "[effects.zero_energy_control]\nmethod = \"silling\"\ncoefficient = 0.05\n";
    assert!(text.contains(control));
    let warned = |text: &str| {
        let s = load_text(text).unwrap();
        s.warnings.iter().any(|w| {
            w.path == "effects.zero_energy_control"
                && w.message.contains("bodies.column")
                && w.message.contains("hourglass")
        })
    };
    assert!(!warned(&text));
    assert!(warned(&text.replace(control, "")));
    // The filters: control listing the column covers it; a push listing the column is one.
    let listed = format!("{control}bodies = [\"column\"]\n");
    assert!(!warned(&text.replace(control, &listed)));
    let top = "[boundaries.top]\n";
    assert!(text.contains(top));
    let bare = text.replace(control, "");
    assert!(warned(
        &bare.replace(top, &format!("{top}bodies = [\"column\"]\n"))
    ));
}

#[test]
fn an_axis_probe_on_a_gas_body_is_refused_when_the_scene_loads() {
    // A surface probe follows a solid's particles; on the charge it used to fail only at the
    // first series row, after the particles were generated and the solver built.
    let text = text_of("scenes/buried-charge.toml");
    let probe = "{ surface_rise = { body = \"sand\"";
    assert!(text.contains(probe));
    assert!(load_text(&text).is_ok());
    let err = load_text(&text.replace(probe, "{ surface_rise = { body = \"c4\"")).unwrap_err();
    let shown = err.to_string();
    assert!(
        shown.contains("surface_rise.body") && shown.contains("gas (SPH) body"),
        "{shown}"
    );
}

/// The buried-charge scenes' material sweep (`merge = true`) sets one key of the sand per
/// variant and keeps the rest as written, the crush curve included; the base case is the
/// sand as written, which is how the buried-charge binary tells it from the variants.
#[test]
// 0.5236: the scene's 30° as written there (four digits), not π/6.
#[allow(clippy::approx_constant)]
fn the_buried_charge_sand_variants_change_one_key_each() {
    use pdsph_io::scene::model::{DruckerPragerMaterial, Material};
    for file in [
        "scenes/buried-charge.toml",
        "scenes/buried-charge-compacting.toml",
    ] {
        let scene = Scene::load(root().join(file)).unwrap();
        let sand = |label: Option<&str>| -> DruckerPragerMaterial {
            let case = scene
                .case(label)
                .unwrap_or_else(|| panic!("{file}: no case {label:?}"));
            match case.scene.materials.get("sand") {
                Some(Material::DruckerPrager(m)) => m.clone(),
                other => panic!("{file}: the sand is {other:?}"),
            }
        };
        let written = sand(None);
        assert_eq!(sand(Some("dob8-paper-sand")), written, "{file}");
        let mut expected = written.clone();
        expected.cohesion = 10.0e3;
        assert_eq!(sand(Some("dob3-default-c10kPa")), expected, "{file}");
        for (label, phi) in [("dob3-fine-phi30", 0.5236), ("dob8-finest-phi40", 0.6981)] {
            let mut expected = written.clone();
            expected.friction_angle = phi;
            assert_eq!(sand(Some(label)), expected, "{file} {label}");
        }
        assert_ne!(
            written.friction_angle, 0.5236,
            "{file}: the variant differs"
        );
    }
}
