//! Unit tests of the searches on hand-made inputs; the randomised comparisons of all three
//! searches live in the workspace's `tests` crate.

use nalgebra::{Vector1, Vector2, Vector3};
use neighbors::{
    AnySearch, BruteForce, CellList, InputError, KdTreeSearch, NeighborError, NeighborList,
    NeighborSearch, Radius, SearchMethod, SearchMode,
};

fn all_methods<const D: usize>() -> Vec<AnySearch<f64, D>>
where
    neighbors::Dim<D>: neighbors::DimOps<D>,
{
    SearchMethod::all()
        .iter()
        .map(|&m| AnySearch::new(m))
        .collect()
}

#[test]
fn one_dimensional_chain() {
    let pts: Vec<Vector1<f64>> = (0..6).map(|i| Vector1::new(i as f64)).collect();
    for mut s in all_methods::<1>() {
        let l = s
            .find(&pts, Radius::Uniform(2.0), SearchMode::Gather)
            .unwrap();
        assert_eq!(l.neighbors(0), &[1, 2], "{}", s.name());
        assert_eq!(l.neighbors(3), &[1, 2, 4, 5], "{}", s.name());
    }
}

#[test]
fn rows_of_the_first_points_only_are_the_full_list_cut() {
    // A rough 3D cloud with varying radii; rows for the first 40 of 64 points (the rest as
    // ghosts are: candidates without rows), in both modes, by every search.
    let pts: Vec<Vector3<f64>> = (0..64)
        .map(|i| {
            let f = |k: u64| ((i as u64 * 7919 + k * 104_729) % 1000) as f64 * 1e-3;
            Vector3::new(f(1), f(2), f(3))
        })
        .collect();
    let radii: Vec<f64> = (0..64).map(|i| 0.2 + 0.002 * i as f64).collect();
    for mut s in all_methods::<3>() {
        for mode in [SearchMode::Gather, SearchMode::Symmetric] {
            let full = s.find(&pts, Radius::PerParticle(&radii), mode).unwrap();
            let mut cut = NeighborList::new();
            s.find_rows_into(&pts, Radius::PerParticle(&radii), mode, 40, &mut cut)
                .unwrap();
            assert_eq!(cut.len(), 40, "{}", s.name());
            for i in 0..40 {
                assert_eq!(
                    cut.neighbors(i),
                    full.neighbors(i),
                    "{} {mode:?} {i}",
                    s.name()
                );
            }
            assert!(cut.total_pairs() > 0 && cut.total_pairs() < full.total_pairs());
            // More rows than points: all of them.
            s.find_rows_into(&pts, Radius::PerParticle(&radii), mode, 100, &mut cut)
                .unwrap();
            assert_eq!(cut.offsets(), full.offsets());
            assert_eq!(cut.indices(), full.indices());
        }
    }
}

#[test]
fn variable_radii_gather_versus_symmetric() {
    // Particle 0 has a large radius, the others a small one.
    let pts: Vec<Vector2<f64>> = (0..4).map(|i| Vector2::new(i as f64, 0.0)).collect();
    let radii = [2.5, 0.5, 0.5, 0.5];
    for mut s in all_methods::<2>() {
        let g = s
            .find(&pts, Radius::PerParticle(&radii), SearchMode::Gather)
            .unwrap();
        assert_eq!(g.neighbors(0), &[1, 2]);
        assert!(g.neighbors(1).is_empty() && g.neighbors(2).is_empty());
        assert!(!g.is_symmetric());
        let y = s
            .find(&pts, Radius::PerParticle(&radii), SearchMode::Symmetric)
            .unwrap();
        assert_eq!(y.neighbors(0), &[1, 2]);
        assert_eq!(y.neighbors(1), &[0]);
        assert_eq!(y.neighbors(2), &[0]);
        assert!(y.neighbors(3).is_empty());
        assert!(y.is_symmetric());
    }
}

#[test]
fn sparse_grid_far_apart_clusters() {
    // Two clusters 1e6 radii apart: the dense grid would need ~1e18 cells, so the cell list
    // must take its sparse path and still agree with brute force.
    let mut pts = Vec::new();
    for c in [0.0, 1.0e6] {
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    pts.push(Vector3::new(
                        c + i as f64 * 0.4,
                        c + j as f64 * 0.4,
                        k as f64 * 0.4,
                    ));
                }
            }
        }
    }
    let r = Radius::Uniform(1.0);
    let cells = CellList::new().find(&pts, r, SearchMode::Gather).unwrap();
    let brute = BruteForce::new().find(&pts, r, SearchMode::Gather).unwrap();
    let tree = KdTreeSearch::new()
        .find(&pts, r, SearchMode::Gather)
        .unwrap();
    assert_eq!(cells, brute);
    assert_eq!(tree, brute);
    assert!(cells.total_pairs() > 0);
}

#[test]
fn rebuild_in_place_after_motion() {
    let mut pts: Vec<Vector2<f32>> = (0..10).map(|i| Vector2::new(i as f32 * 0.5, 0.0)).collect();
    let mut s = CellList::new();
    let mut list = NeighborList::new();
    s.find_into(&pts, Radius::Uniform(0.6), SearchMode::Gather, &mut list)
        .unwrap();
    assert_eq!(list.neighbors(0), &[1]);
    pts[9] = Vector2::new(0.1, 0.1);
    s.find_into(&pts, Radius::Uniform(0.6), SearchMode::Gather, &mut list)
        .unwrap();
    assert_eq!(list.neighbors(0), &[1, 9]);
    assert_eq!(list.len(), 10);
}

#[test]
fn coincident_points_are_neighbours() {
    let pts = vec![Vector3::new(1.0, 1.0, 1.0); 3];
    for mut s in all_methods::<3>() {
        let l = s
            .find(&pts, Radius::Uniform(0.1), SearchMode::Gather)
            .unwrap();
        assert_eq!(l.neighbors(1), &[0, 2], "{}", s.name());
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let pts = vec![Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)];
    for mut s in all_methods::<2>() {
        let empty: Vec<Vector2<f64>> = vec![];
        assert_eq!(
            s.find(&empty, Radius::Uniform(1.0), SearchMode::Gather),
            Err(NeighborError::Input(InputError::Empty))
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = s
                .find(&pts, Radius::Uniform(bad), SearchMode::Gather)
                .unwrap_err();
            assert!(
                matches!(e, NeighborError::InvalidRadius { index: None, .. }),
                "{e}"
            );
        }
        let e = s
            .find(
                &pts,
                Radius::PerParticle(&[1.0, f64::NAN]),
                SearchMode::Symmetric,
            )
            .unwrap_err();
        assert!(matches!(
            e,
            NeighborError::InvalidRadius { index: Some(1), .. }
        ));
        assert!(e.to_string().contains("of particle 1"), "{e}");
        let e = s
            .find(&pts, Radius::PerParticle(&[1.0]), SearchMode::Gather)
            .unwrap_err();
        assert_eq!(
            e,
            NeighborError::Input(InputError::LengthMismatch {
                what: "search radii",
                expected: 2,
                got: 1
            })
        );
        let nan = vec![Vector2::new(0.0, 0.0), Vector2::new(f64::NAN, 0.0)];
        let e = s
            .find(&nan, Radius::Uniform(1.0), SearchMode::Gather)
            .unwrap_err();
        assert!(matches!(
            e,
            NeighborError::Input(InputError::NonFiniteCoordinate {
                index: 1,
                axis: 0,
                ..
            })
        ));
    }
}
