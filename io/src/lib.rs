//! # pdsph-io
//!
//! Scene files, particle generation and output for the pdsph workspace.
//!
//! - [`scene`]: the TOML scene format (documented key by key in `docs/scene-format.md`), read
//!   with serde (`deny_unknown_fields` everywhere) into a typed model, validated before any
//!   particle exists; every problem is a [`scene::Diagnostic`] with file, line, column, key path
//!   and what was expected. [`scene::Pipeline`] lists the solver stages a scene asks for.
//! - [`geometry`] and [`generate`]: shapes and the cell-centred lattice generator, generic over
//!   `f32`/`f64` and D = 1, 2, 3, with the discrete volume matched to the exact one.
//! - [`vtk`]: VTK XML UnstructuredGrid files with raw appended binary data, a `.pvd` collection
//!   for ParaView, and a reader for round trips. [`csv`]: time series and particle files.
//!   [`plot`]: PNG line plots with an embedded font. [`provenance`]: what every output records.
//!
//! ```
//! use pdsph_io::scene::{Scene, SceneSource};
//! let text = r#"
//! schema = 1
//! name = "ball"
//! precision = "f64"
//! dimension = 3
//! [materials.air.ideal_gas]
//! gamma = 1.4
//! [bodies.ball]
//! material = "air"
//! geometry = { sphere = { centre = [0, 0, 0], radius = 1.0 } }
//! spacing = 0.25
//! initial = { density = 1.0, pressure = 1e5 }
//! [solver.explicit]
//! [time]
//! cfl = 0.3
//! end_time = 1e-3
//! "#;
//! let scene = Scene::from_source(SceneSource::from_text("ball.toml", text)).unwrap();
//! let case = &scene.cases[0];
//! let particles = pdsph_io::generate::generate::<f64, 3>(&scene, case).unwrap();
//! assert_eq!(particles.bodies[0].name, "ball");
//! // Volumes are scaled so the body's total is the sphere's exact 4/3 π.
//! let total: f64 = particles.volume.iter().sum();
//! assert!((total - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
//!
//! // A physically impossible value is an error naming the key, line and column.
//! let bad = text.replace("gamma = 1.4", "gamma = 0.9");
//! let err = Scene::from_source(SceneSource::from_text("ball.toml", &bad)).unwrap_err();
//! let d = &err.diagnostics()[0];
//! assert_eq!(d.path, "materials.air.ideal_gas.gamma");
//! assert_eq!(d.location.unwrap().line, 7);
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is how validation rejects NaN together with the out-of-range values; the
// `partial_cmp` spelling clippy suggests hides that.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod csv;
pub mod generate;
pub mod geometry;
pub mod plot;
pub mod provenance;
pub mod scene;
pub mod vtk;
