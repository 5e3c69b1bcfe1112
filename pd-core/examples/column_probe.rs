//! Experiments with boundary treatments of the confined column (development aid).
use constitutive::LinearElastic;
use nalgebra::Vector3;
use neighbors::{CellList, lattice};
use pd_core::{
    Adr, Body, Bonds, Conical, Constraint, Load, Options, PdSolver, QuasiStatic, TimeFunction,
};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let nz: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let variant: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let method = args.get(3).cloned().unwrap_or("krylov".into());
    let dx = 0.1;
    let (nx, h) = (10, nz as f64 * dx);
    let x = lattice::cell_centred::<f64, 3>([nx, nx, nz], dx, [0.0; 3]);
    let n = x.len();
    let delta = 3.015 * dx;
    let body = Body::new(
        x.clone(),
        vec![dx * dx * dx; n],
        vec![1800.0; n],
        vec![delta; n],
    )
    .unwrap();
    let planes: Vec<pd_core::SymmetryPlane<f64>> = if variant & 4 != 0 {
        vec![
            pd_core::SymmetryPlane {
                axis: 0,
                position: 0.0,
                body_above: true,
            },
            pd_core::SymmetryPlane {
                axis: 0,
                position: 1.0,
                body_above: false,
            },
            pd_core::SymmetryPlane {
                axis: 1,
                position: 0.0,
                body_above: true,
            },
            pd_core::SymmetryPlane {
                axis: 1,
                position: 1.0,
                body_above: false,
            },
            pd_core::SymmetryPlane {
                axis: 2,
                position: 0.0,
                body_above: true,
            },
        ]
    } else {
        vec![]
    };
    let bonds = Bonds::build_with_symmetry(&body, &Conical, &mut CellList::new(), &planes).unwrap();
    let (e, nu) = (98_454_200.0, 0.25);
    let model = LinearElastic::new(e, nu).unwrap();
    let m_mod = e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let stab: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.1);
    let opts = Options {
        stabilization: (stab > 0.0).then_some(pd_core::Stabilization { coefficient: stab }),
        ..Options::bare(3)
    };
    let mut s = PdSolver::new(body, bonds, model, opts).unwrap();
    let layer = |c: f64, lo: f64, width: f64| c - lo < width;
    let w_side = if variant & 1 != 0 {
        delta
    } else {
        0.5 * dx + 1e-9
    };
    let w_bot = if variant & 2 != 0 {
        delta
    } else {
        0.5 * dx + 1e-9
    };
    let sel = |f: &dyn Fn(&Vector3<f64>) -> bool| -> Vec<u32> {
        (0..n).filter(|&i| f(&x[i])).map(|i| i as u32).collect()
    };
    if variant & 4 == 0 {
        s.add_constraint(Constraint::roller(
            sel(&|p| layer(p.x, 0.0, w_side) || layer(1.0, p.x, w_side)),
            0,
        ))
        .unwrap();
        s.add_constraint(Constraint::roller(
            sel(&|p| layer(p.y, 0.0, w_side) || layer(1.0, p.y, w_side)),
            1,
        ))
        .unwrap();
        s.add_constraint(Constraint::roller(sel(&|p| layer(p.z, 0.0, w_bot)), 2))
            .unwrap();
    }
    let p = 1000.0;
    let top = sel(&|q| layer(h, q.z, 0.5 * dx + 1e-9));
    if variant & 8 != 0 {
        let region = sel(&|q| layer(h, q.z, 2.0 * delta));
        let mut sig = nalgebra::Matrix3::zeros();
        sig[(2, 2)] = -1.0;
        let force = s.consistent_traction(&sig, &region);
        let total: Vector3<f64> = force.iter().sum();
        println!(
            "consistent traction: {} particles, total {total:?}",
            region.len()
        );
        s.add_load(Load::Traction {
            particles: region,
            force,
            amplitude: p,
            time: TimeFunction::Constant,
        })
        .unwrap();
    } else {
        let force = vec![Vector3::new(0.0, 0.0, -dx * dx); top.len()];
        s.add_load(Load::Traction {
            particles: top.clone(),
            force,
            amplitude: p,
            time: TimeFunction::Constant,
        })
        .unwrap();
    }
    let t = std::time::Instant::now();
    if method == "adr" {
        let r = s
            .solve_adr(&Adr {
                tolerance: 1e-7,
                max_iterations: 200000,
            })
            .unwrap();
        println!(
            "adr: {} iterations, residual {:.1e}",
            r.iterations, r.residual
        );
    } else {
        let r = s.solve_quasi_static(&QuasiStatic::default()).unwrap();
        println!("{r:?}");
    }
    let wall = t.elapsed().as_secs_f64();
    let z_top = h - 0.5 * dx;
    let u_top: f64 = top
        .iter()
        .map(|&i| -s.displacement()[i as usize].z)
        .sum::<f64>()
        / top.len() as f64;
    let exact = p * z_top / m_mod;
    println!(
        "variant {variant}: nz {nz} u_top {u_top:.6e} exact {exact:.6e} rel {:+.3}% wall {wall:.2}s",
        100.0 * (u_top / exact - 1.0)
    );
    // profile along the centre
    for k in (0..nz).filter(|&k| k < 5 || k + 5 >= nz || k % 10 == 0) {
        let i = (5 * nx + 5) * nz + k;
        let z = x[i].z;
        let corner = k; // corner column particle
        println!(
            "  z {z:.2} u {:.4e} exact {:.4e} diff {:+.3e} corner {:.4e} sigma_zz {:.1}",
            -s.displacement()[i].z,
            p * z / m_mod,
            -s.displacement()[i].z - p * z / m_mod,
            -s.displacement()[corner].z,
            s.stress(i)[(2, 2)]
        );
    }
}
