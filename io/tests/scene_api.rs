//! Scene reading through the public API: sweeps, pipelines, volumes, time functions.

use pdsph_io::generate::generate;
use pdsph_io::scene::{Scene, SceneSource, Stage, TimeFunction};

const BALL: &str = r#"
schema = 1
name = "ball"
precision = "f64"
dimension = 3
[lattice]
spacing = 0.1
[materials.rock.elastic]
density = 2000.0
youngs_modulus = 1e9
poisson_ratio = 0.2
[bodies.ball]
material = "rock"
geometry = { sphere = { centre = [0.0, 0.0, 0.0], radius = 0.5 } }
[solver.explicit]
[time]
cfl = 0.5
end_time = 1e-3
[[sweep]]
key = "lattice.spacing"
values = [0.1, 0.05]
[[sweep]]
key = "bodies.ball.volume"
values = ["exact", "lattice"]
"#;

fn load(text: &str) -> Scene {
    Scene::from_source(SceneSource::from_text("t.toml", text)).unwrap()
}

#[test]
fn sweeps_make_the_product_of_their_axes() {
    let s = load(BALL);
    let labels: Vec<String> = s
        .cases
        .iter()
        .map(|c| c.label.clone().unwrap_or_default())
        .collect();
    assert_eq!(
        labels,
        [
            "",
            "spacing=0.1-volume=exact",
            "spacing=0.1-volume=lattice",
            "spacing=0.05-volume=exact",
            "spacing=0.05-volume=lattice"
        ]
    );
    let c = s.case(Some("spacing=0.05-volume=lattice")).unwrap();
    let p = generate::<f32, 3>(&s, c).unwrap();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.125;
    let b = &p.bodies[0];
    assert_eq!(b.volume_scale, 1.0);
    assert!((b.lattice_volume - b.range.len() as f64 * 1.25e-4).abs() < 1e-12);
    assert!(b.volume_error().unwrap().abs() < 0.06);
    // The exact rule scales each volume so the total is the sphere's.
    let c = s.case(Some("spacing=0.05-volume=exact")).unwrap();
    let p = generate::<f64, 3>(&s, c).unwrap();
    let total: f64 = p.volume.iter().sum();
    assert!((total / exact - 1.0).abs() < 1e-12);
    // Generating in the wrong dimension is an error, not a panic.
    assert!(generate::<f64, 2>(&s, c).is_err());
}

#[test]
fn an_elastic_solid_scene_builds_no_gas_or_plasticity_stage() {
    let s = load(BALL);
    let p = pdsph_io::scene::Pipeline::of(&s.cases[0].scene);
    assert_eq!(
        p.stages,
        vec![
            Stage::PeridynamicForces(vec!["ball".into()]),
            Stage::ExplicitIntegrator
        ]
    );
    let with = BALL.replace("[solver.explicit]", "[effects.artificial_viscosity]\nalpha = 1.0\nbeta = 1.0\n[effects.gravity]\nacceleration = [0.0, 0.0, -9.81]\n[solver.explicit]");
    let p = pdsph_io::scene::Pipeline::of(&load(&with).cases[0].scene);
    assert!(p.has(|s| matches!(s, Stage::ArtificialViscosity(_))));
    assert!(p.has(|s| *s == Stage::Gravity));
    assert!(!p.has(|s| matches!(s, Stage::SphGas(_) | Stage::Plasticity(_) | Stage::Coupling)));
}

#[test]
fn time_functions() {
    let ramp = TimeFunction::Ramp {
        duration: 2.0,
        profile: Default::default(),
    };
    assert_eq!(ramp.eval(0.0), 0.0);
    assert!((ramp.eval(1.0) - 0.5).abs() < 1e-15);
    assert_eq!(ramp.eval(3.0), 1.0);
    assert_eq!(TimeFunction::Step.eval(0.0), 1.0);
    let t = TimeFunction::Table {
        times: vec![0.0, 1.0, 3.0],
        values: vec![0.0, 2.0, 0.0],
    };
    assert_eq!(t.eval(-1.0), 0.0);
    assert_eq!(t.eval(0.5), 1.0);
    assert_eq!(t.eval(2.0), 1.0);
    assert_eq!(t.eval(9.0), 0.0);
}

#[test]
fn warnings_do_not_stop_a_scene() {
    let s = load(&BALL.replace("[bodies.ball]\n", "[bodies.ball]\nhorizon_ratio = 3.0\n"));
    assert!(
        s.warnings
            .iter()
            .any(|w| w.path == "bodies.ball.horizon_ratio" && w.message.contains("3.015")),
        "{:?}",
        s.warnings
    );
}

/// `merge = true`: a swept table sets its keys in the table at the sweep's key and keeps the
/// rest as written, nested tables merged in turn; `{}` is the scene as written.
#[test]
fn a_merging_sweep_varies_one_key_of_a_table() {
    use pdsph_io::scene::model::{Geometry, Material};
    let text = BALL[..BALL.find("[[sweep]]").unwrap()].to_string()
        + "[[sweep]]\nkey = \"materials.rock.elastic\"\nmerge = true\n\
           values = [{}, { youngs_modulus = 2e9 }]\nlabels = [\"base\", \"stiff\"]\n\
           [[sweep]]\nkey = \"bodies.ball.geometry\"\nmerge = true\n\
           values = [{ sphere = { radius = 0.3 } }]\nlabels = [\"small\"]\n";
    let s = load(&text);
    let rock = |label: &str| {
        let c = s.case(Some(label)).unwrap();
        let Some(Material::Elastic(m)) = c.scene.materials.get("rock") else {
            panic!("rock is elastic");
        };
        let Geometry::Sphere { centre, radius } = &c.scene.bodies.get("ball").unwrap().geometry
        else {
            panic!("the ball stays a sphere");
        };
        (m.clone(), centre.clone(), *radius)
    };
    let (base, centre, radius) = rock("base-small");
    assert_eq!(
        (base.density, base.youngs_modulus, base.poisson_ratio),
        (2000.0, 1e9, 0.2)
    );
    assert_eq!((centre, radius), (vec![0.0; 3], 0.3));
    let (stiff, _, _) = rock("stiff-small");
    assert_eq!(
        (stiff.density, stiff.youngs_modulus, stiff.poisson_ratio),
        (2000.0, 2e9, 0.2)
    );
    // Without merge the same table value replaces the material, which then lacks its density.
    let replacing = text.replacen("merge = true\n", "", 1);
    let e = Scene::from_source(SceneSource::from_text("t.toml", &replacing)).unwrap_err();
    assert!(e.to_string().contains("density"), "{e}");
}
