//! The transmission test (issue 8), quasi-1D in 2D: a gas moving at u₀ onto a solid at rest,
//! both at the pressure p₀. The acoustic solution: the interface moves at
//! u_i = Z_g u₀ / (Z_g + Z_s) and both sides carry the overpressure Δp = Z_s Z_g u₀ / (Z_s + Z_g),
//! the transmitted stress wave in the solid and the reflected one in the gas (a rigid wall would
//! give Z_g u₀, 12 % more here). Z = ρ c with c the solid's P-wave speed √(M/ρ) and the gas's
//! √(γ p₀/ρ).
//!
//! The strip is 120 spacings wide (150 solid and 40 gas columns long) with symmetry planes
//! (solid) and walls (gas) on its long sides; the zone does not see the images across them, so
//! the corners of the interface are not exact: the stress is read on the centre line before
//! their disturbance arrives. The same run in f32 must give the f64 answers within 5 %.

use constitutive::LinearElastic;
use coupling::{CoupledSolver, KernelInfluence};
use nalgebra::{Matrix3, SMatrix, SVector};
use neighbors::{CellList, Real};
use pd_core::{Body, Bonds, Load, Options, PdSolver, SymmetryPlane, TimeFunction};
use sph_core::gas::{Boundary, GasConfig, GasParticles, GasSolver, SmoothingLength};
use sph_core::{IdealGas, WendlandC2};

/// (transmitted, reflected, acoustic) overpressures (Pa).
fn transmission<T: Real>() -> (f64, f64, f64) {
    let dx = 0.01;
    let h = 1.5075 * dx;
    let (ns, ng, ny) = (150usize, 40usize, 120usize);
    let width = ny as f64 * dx;
    let (rho_s, rho_g, gamma) = (1800.0f64, 1800.0f64, 1.4f64);
    let model = LinearElastic::<T>::new(1e8, 0.25).unwrap();
    let m: f64 = model.elasticity().p_wave_modulus().to_f64();
    // p₀ = M/100: the pre-stress changes the solid's tangent by O(p₀/M) = 1 %.
    let p0 = 0.01 * m;
    let c_s = (m / rho_s).sqrt();
    let c_g = (gamma * p0 / rho_g).sqrt();
    let (z_s, z_g) = (rho_s * c_s, rho_g * c_g);
    let u0 = 0.01 * c_g;
    let dp_exact = z_s * z_g * u0 / (z_s + z_g);

    let grid = |i0: i64, nx: usize| -> Vec<SVector<f64, 2>> {
        (0..nx)
            .flat_map(|i| {
                (0..ny).map(move |j| {
                    SVector::<f64, 2>::new(
                        (i0 + i as i64) as f64 * dx + 0.5 * dx,
                        (j as f64 + 0.5) * dx,
                    )
                })
            })
            .collect()
    };
    let solid = grid(0, ns);
    let n = solid.len();
    let body = Body::new(
        solid.iter().map(|x| x.map(T::c)).collect(),
        vec![T::c(dx * dx); n],
        vec![T::c(rho_s); n],
        vec![T::c(2.0 * h); n],
    )
    .unwrap();
    let planes = [
        SymmetryPlane {
            axis: 1,
            position: T::zero(),
            body_above: true,
        },
        SymmetryPlane {
            axis: 1,
            position: T::c(width),
            body_above: false,
        },
    ];
    let bonds = Bonds::build_with_symmetry(
        &body,
        &KernelInfluence::new(WendlandC2),
        &mut CellList::new(),
        &planes,
    )
    .unwrap();
    let mut pd = PdSolver::new(body, bonds, model, Options::bare(2)).unwrap();
    pd.set_prestress(&(Matrix3::<T>::identity() * T::c(-p0)));
    // The far face carries the consistent traction of −p₀ I.
    let far = ns as f64 * dx - 4.0 * h;
    let outer: Vec<u32> = (0..n as u32)
        .filter(|&a| solid[a as usize][0] > far)
        .collect();
    let force = pd.consistent_traction(&(SMatrix::<T, 2, 2>::identity() * T::c(-p0)), &outer);
    pd.add_load(Load::Traction {
        particles: outer,
        force,
        amplitude: T::one(),
        time: TimeFunction::Constant,
    })
    .unwrap();

    let mut particles = GasParticles::<T, 2>::uniform(
        grid(-(ng as i64), ng).iter().map(|x| x.map(T::c)).collect(),
        dx,
        rho_g,
        p0 / ((gamma - 1.0) * rho_g),
        h / dx,
    );
    for v in &mut particles.v {
        v[0] = T::c(u0);
    }
    let config = GasConfig {
        smoothing: SmoothingLength::Fixed,
        boundaries: vec![Boundary::Free, Boundary::walls(0.0, width)],
        ..GasConfig::default()
    };
    let gas = GasSolver::new(WendlandC2, IdealGas::new(gamma).unwrap(), particles, config).unwrap();
    let mut s = CoupledSolver::new(pd, gas, WendlandC2).unwrap();
    let dt = 0.9 * s.stable_dt();

    // The station: the solid column 10 spacings in, the middle third of the strip. The
    // transmitted front passes it at 10.5 Δ / c_s, but the gas (8.5 times slower) builds the
    // load at the interface over some 40 Δ / c_s, while the interface layer rings about u_i;
    // the corners' disturbance reaches the station after √(10.5² + 60²) Δ / c_s = 61 Δ / c_s.
    // Read the mean over [40, 60] Δ / c_s.
    let in_band = |y: f64| y > width / 3.0 && y < 2.0 * width / 3.0;
    let station: Vec<usize> = (0..n)
        .filter(|&a| {
            let x = solid[a];
            (x[0] - 10.5 * dx).abs() < 0.5 * dx && in_band(x[1])
        })
        .collect();
    let (t1, t2) = (40.0 * dx / c_s, 60.0 * dx / c_s);
    // And the reflected wave in the gas, read 2.5 spacings from the interface over
    // [60, 80] Δ / c_s: its front moves at c_g = 0.118 c_s and is spread over several spacings
    // (h = 1.5 Δ, viscosity), so its plateau reaches the station later.
    let (t3, t4) = (60.0 * dx / c_s, 80.0 * dx / c_s);
    let (mut gas_sum, mut gas_count) = (0.0, 0);
    let (mut sum, mut count) = (0.0, 0);
    let start = std::time::Instant::now();
    while s.time() < t4 {
        s.step(dt).unwrap();
        if s.time() >= t1 && s.time() < t2 {
            let mean = station
                .iter()
                .map(|&a| s.pd().stress(a)[(0, 0)].to_f64())
                .sum::<f64>()
                / station.len() as f64;
            sum += -mean - p0;
            count += 1;
        }
        if s.time() >= t3 {
            let g = s.gas().particles();
            let (mut gp, mut gn) = (0.0, 0);
            for i in 0..g.len() {
                let (x, y) = (g.x[i][0].to_f64(), g.x[i][1].to_f64());
                if (x + 2.5 * dx).abs() < 0.5 * dx && in_band(y) {
                    gp += s.gas().pressure()[i].to_f64();
                    gn += 1;
                }
            }
            gas_sum += gp / gn as f64 - p0;
            gas_count += 1;
        }
    }
    let dp = sum / count as f64;
    let dp_gas = gas_sum / gas_count as f64;
    let rigid = z_g * u0;
    println!(
        "transmission {}: Z_g/Z_s = {:.3}, u0 = {u0:.3} m/s; transmitted overpressure {dp:.4e} Pa \
         against the acoustic {dp_exact:.4e} Pa ({:+.2} %; a rigid wall: {rigid:.4e} Pa); \
         {} steps of {dt:.2e} s, averaged over {count}, {:.2} s",
        T::NAME,
        z_g / z_s,
        100.0 * (dp / dp_exact - 1.0),
        s.steps(),
        start.elapsed().as_secs_f64()
    );
    println!(
        "  reflected overpressure in the gas {dp_gas:.4e} Pa ({:+.2} %)",
        100.0 * (dp_gas / dp_exact - 1.0)
    );
    (dp, dp_gas, dp_exact)
}

#[test]
fn transmitted_and_reflected_pressures_match_the_acoustic_impedances_in_f64_and_f32() {
    let (dp, dp_gas, dp_exact) = transmission::<f64>();
    // The 5 %; the rigid-wall answer is 12 % away, so the test tells the two apart.
    assert!(
        (dp / dp_exact - 1.0).abs() < 0.05,
        "{dp:e} against {dp_exact:e}"
    );
    assert!(
        (dp_gas / dp_exact - 1.0).abs() < 0.05,
        "{dp_gas:e} against {dp_exact:e}"
    );
    let (dp32, dp_gas32, _) = transmission::<f32>();
    println!(
        "f32 against f64: transmitted {:+.2e}, reflected {:+.2e}",
        dp32 / dp - 1.0,
        dp_gas32 / dp_gas - 1.0
    );
    // The 5 % between precisions.
    assert!((dp32 / dp - 1.0).abs() < 0.05, "{dp32:e} against {dp:e}");
    assert!(
        (dp_gas32 / dp_gas - 1.0).abs() < 0.05,
        "{dp_gas32:e} against {dp_gas:e}"
    );
}
