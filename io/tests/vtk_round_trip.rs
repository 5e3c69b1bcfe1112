//! Write VTK frames with every field kind, read them back, compare bit for bit.

use nalgebra::{SMatrix, SVector};
use neighbors::Real;
use pdsph_io::provenance::Provenance;
use pdsph_io::vtk::{Frame, FrameSeries, Values, read_pvd, read_vtu};

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("pdsph-vtk-{}-{name}", std::process::id()))
}

/// Awkward but legal values: signed zero, subnormal, extremes, NaN, infinities.
fn special<T: Real>(i: usize) -> T {
    let table = [
        0.0,
        -0.0,
        1e-310,
        1.0 / 3.0,
        -2.5e30,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        7.0,
    ];
    T::c(table[i % table.len()] * if i.is_multiple_of(2) { 1.0 } else { -1.0 })
}

fn frame<T: Real, const D: usize>(n: usize) -> Frame {
    let pos: Vec<SVector<T, D>> = (0..n)
        .map(|i| SVector::from_fn(|k, _| T::c((i * 3 + k) as f64 * 0.1 + 1e-3)))
        .collect();
    let vec: Vec<SVector<T, D>> = (0..n)
        .map(|i| SVector::from_fn(|k, _| special::<T>(i + k)))
        .collect();
    let ten: Vec<SMatrix<T, D, D>> = (0..n)
        .map(|i| SMatrix::from_fn(|a, b| special::<T>(i + 3 * a + b)))
        .collect();
    let sc: Vec<T> = (0..n).map(special::<T>).collect();
    let mut f = Frame::new(1.25e-6, 42, &pos);
    for name in ["displacement", "velocity"] {
        f.vector(name, &vec).unwrap();
    }
    f.tensor("stress", &ten).unwrap();
    for name in [
        "pressure",
        "density",
        "internal_energy",
        "damage",
        "plastic_strain",
    ] {
        f.scalar(name, &sc).unwrap();
    }
    f.values(
        "kind",
        1,
        Values::U8((0..n).map(|i| (i % 2) as u8).collect()),
    )
    .unwrap();
    f.values(
        "body",
        1,
        Values::U32((0..n).map(|i| (i % 3) as u32).collect()),
    )
    .unwrap();
    f.values("id", 1, Values::I32((0..n).map(|i| i as i32 - 5).collect()))
        .unwrap();
    f
}

fn round_trip<T: Real, const D: usize>() {
    let f = frame::<T, D>(37);
    let path = tmp(&format!("{}-{D}.vtu", T::NAME));
    let prov = Provenance::for_test();
    pdsph_io::vtk::write_vtu(&path, &f, &prov).unwrap();
    let back = read_vtu(&path).unwrap();
    assert_eq!(back.provenance.as_ref(), Some(&prov));
    let g = back.frame;
    assert_eq!(g.time.to_bits(), f.time.to_bits());
    assert_eq!(g.step, f.step);
    assert!(g.points.values.bitwise_eq(&f.points.values));
    assert_eq!(g.point_data.len(), f.point_data.len());
    for (a, b) in f.point_data.iter().zip(&g.point_data) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.components, b.components);
        assert!(a.values.bitwise_eq(&b.values), "{}", a.name);
    }
    // Vectors carry three components and tensors nine, padded with zeros below 3D.
    let stress = g.get("stress").unwrap();
    assert_eq!(stress.components, 9);
    if D == 2 {
        match &stress.values {
            Values::F32(v) => assert_eq!(v[8], 0.0),
            Values::F64(v) => assert_eq!(v[8], 0.0),
            _ => panic!("stress type"),
        }
    }
    // The precision is kept: f32 fields stay Float32.
    assert!(matches!(
        (&g.points.values, T::NAME),
        (Values::F32(_), "f32") | (Values::F64(_), "f64")
    ));
}

#[test]
fn vtu_round_trip_is_bitwise() {
    round_trip::<f32, 2>();
    round_trip::<f32, 3>();
    round_trip::<f64, 2>();
    round_trip::<f64, 3>();
    round_trip::<f64, 1>();
}

#[test]
fn wrong_lengths_are_errors() {
    let pos = vec![SVector::<f64, 3>::zeros(); 4];
    let mut f = Frame::new(0.0, 0, &pos);
    assert!(f.scalar("pressure", &[1.0f64; 3]).is_err());
    assert!(f.values("kind", 1, Values::U8(vec![0; 4])).is_ok());
}

#[test]
fn collection_lists_frames_in_order() {
    let dir = tmp("series");
    let mut s = FrameSeries::new(&dir, "run", Provenance::for_test());
    let pos = vec![SVector::<f64, 3>::new(0.0, 1.0, 2.0)];
    for k in 0..3 {
        let mut f = Frame::new(k as f64 * 0.5, k * 10, &pos);
        f.scalar("pressure", &[k as f64]).unwrap();
        s.write(&f).unwrap();
    }
    let e = read_pvd(s.pvd_path()).unwrap();
    assert_eq!(
        e,
        vec![
            (0.0, "run_000000.vtu".into()),
            (0.5, "run_000001.vtu".into()),
            (1.0, "run_000002.vtu".into())
        ]
    );
    let last = read_vtu(dir.join(&e[2].1)).unwrap().frame;
    assert_eq!(last.step, 20);
    assert_eq!(last.get("pressure").unwrap().values, Values::F64(vec![2.0]));
    // A truncated file is a format error, not a panic.
    let bytes = std::fs::read(dir.join(&e[0].1)).unwrap();
    let cut = dir.join("cut.vtu");
    std::fs::write(&cut, &bytes[..bytes.len() - 40]).unwrap();
    assert!(read_vtu(&cut).is_err());
}
