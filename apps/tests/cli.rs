//! The `pdsph` binary: exit 0 on every good scene, 2 on every broken one and on unreadable or
//! non-UTF-8 files, never a panic; `generate` writes a VTK collection that reads back.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn pdsph(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pdsph"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tomls(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| p.display().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn good_scenes_exit_0() {
    let files = tomls(&root().join("scenes"));
    let mut args = vec!["check"];
    args.extend(files.iter().map(String::as_str));
    let (code, out, err) = pdsph(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    assert_eq!(out.matches(": ok").count(), files.len());
}

#[test]
fn broken_scenes_exit_2_with_a_located_message() {
    for f in tomls(&root().join("tests/scenes/broken")) {
        let (code, _, err) = pdsph(&["check", &f]);
        assert_eq!(code, 2, "{f}: exit {code}\n{err}");
        assert!(err.contains("error: "), "{f}: {err}");
        assert!(!err.contains("panicked"), "{f}: {err}");
    }
}

#[test]
fn unreadable_and_non_utf8_files_exit_2() {
    let dir = std::env::temp_dir().join(format!("pdsph-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("no-such-scene.toml");
    let (code, _, err) = pdsph(&["check", missing.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot read the scene file"), "{err}");
    // A directory is not a file.
    let (code, _, err) = pdsph(&["check", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    // Latin-1 bytes: 'ν' written as 0xF1 on line 2, column 10.
    let bad = dir.join("latin1.toml");
    std::fs::write(&bad, b"schema = 1\nname = \"n\xf1\"\n").unwrap();
    let (code, _, err) = pdsph(&["check", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("not UTF-8") && err.contains(":2:10:"), "{err}");
    // Empty file.
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let (code, _, err) = pdsph(&["check", empty.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("missing field"), "{err}");
    // Usage errors are clap's exit code 2 as well.
    let (code, _, _) = pdsph(&["check"]);
    assert_eq!(code, 2);
}

#[test]
fn generate_writes_a_vtk_collection_that_reads_back() {
    let dir = std::env::temp_dir().join(format!("pdsph-gen-{}", std::process::id()));
    let scene = root().join("scenes/spherical-shell.toml");
    let (code, out, err) = pdsph(&[
        "generate",
        scene.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    let entries = pdsph_io::vtk::read_pvd(dir.join("particles.pvd")).unwrap();
    assert_eq!(entries.len(), 1);
    let f = pdsph_io::vtk::read_vtu(dir.join(&entries[0].1)).unwrap();
    assert_eq!(f.frame.len(), 272 + 280);
    let prov = f.provenance.unwrap();
    assert_eq!(prov.threads, 2);
    assert_eq!(prov.scene_sha256.len(), 64);
    assert!(prov.pipeline.iter().any(|s| s == "coupling"));
    let table = pdsph_io::csv::read_table(dir.join("bodies.csv"));
    // bodies.csv has text columns; the numeric reader refuses it with a line number.
    assert!(table.is_err());
    // What the driver does not build yet exits 1 with a message: contact with friction.
    let text = std::fs::read_to_string(&scene).unwrap().replace(
        "[effects.coupling]",
        "[effects.contact]\ndistance_ratio = 0.9\nstiffness_ratio = 1.0\nfriction = 0.3\n\n[effects.coupling]",
    );
    let unsupported = dir.join("contact.toml");
    std::fs::write(&unsupported, text).unwrap();
    let (code, _, err) = pdsph(&["run", unsupported.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("not implemented yet: effects.contact.friction"),
        "{err}"
    );
    let (code, out, _) = pdsph(&["effects"]);
    assert_eq!(code, 0);
    assert!(out.contains("[effects.zero_energy_control]"));
}
