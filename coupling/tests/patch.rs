//! The coupled patch test (issue 8): gas at a uniform pressure p filling a cavity of a solid
//! pre-stressed to −p I, everything at rest, must stay at rest. The solid's outer faces carry the
//! consistent traction of −p I (the surroundings at the same pressure), so the only interface
//! that could move is the coupled one. Measured: the largest speed over the run against the
//! speed p/(ρ c) a pressure jump p would give (acoustic impedance), the largest momentum, and
//! the drift of the coupled energy budget.

use constitutive::LinearElastic;
use coupling::{CoupledSolver, KernelInfluence};
use nalgebra::{Matrix3, SMatrix, SVector};
use neighbors::{CellList, Dim, DimOps};
use pd_core::{Body, Bonds, Load, Options, PdSolver, TimeFunction};
use sph_core::gas::{GasConfig, GasParticles, GasSolver, SmoothingLength};
use sph_core::{IdealGas, WendlandC2};

const DX: f64 = 0.1;
/// δ = 2h = 3.015 Δ (the paper's horizon): the horizon equals the kernel's support. The kernel
/// is Wendland C2: a gas lattice at rest with the cubic spline at h = 1.5 Δ is unstable (it
/// rearranges within ~0.1 s here, gas alone in a walled box too; docs/coupling.md).
const H: f64 = 1.5075 * DX;
const P: f64 = 25e3;
const RHO_SOLID: f64 = 1800.0;
const RHO_GAS: f64 = 1.2;
const GAMMA: f64 = 1.4;

struct Run {
    /// Largest speed over the run (m/s).
    v_max: f64,
    /// p/(ρ c) of the solid and of the gas (m/s).
    v_scale: (f64, f64),
    /// Largest |Σ m v| (kg m/s).
    momentum: f64,
    /// Largest |E(t) − E(0)| over the run (J) and the energy scale p · volume (J).
    energy: (f64, f64),
    /// Largest kinetic energy of both species (J).
    kinetic: f64,
    zone: usize,
    wall_s: f64,
}

/// A cube of `cavity + 2 · wall` spacings per side, the central `cavity`-wide cube gas at
/// `overpressure` × p (1 for the patch test), `steps` of `dt_factor` × the stable step.
fn patch<const D: usize>(
    cavity: usize,
    wall: usize,
    steps: usize,
    overpressure: f64,
    dt_factor: f64,
) -> Run
where
    Dim<D>: DimOps<D>,
{
    let side = cavity + 2 * wall;
    let inside = |i: &[usize]| i.iter().all(|&k| k >= wall && k < wall + cavity);
    let (mut solid, mut gas) = (Vec::new(), Vec::new());
    for flat in 0..side.pow(D as u32) {
        let mut i = [0usize; D];
        let mut r = flat;
        for k in (0..D).rev() {
            i[k] = r % side;
            r /= side;
        }
        let x = SVector::<f64, D>::from_fn(|k, _| (i[k] as f64 + 0.5) * DX);
        if inside(&i) {
            gas.push(x)
        } else {
            solid.push(x)
        }
    }
    let n = solid.len();
    let vol = DX.powi(D as i32);
    let kernel = WendlandC2;
    let body = Body::new(
        solid.clone(),
        vec![vol; n],
        vec![RHO_SOLID; n],
        vec![2.0 * H; n],
    )
    .unwrap();
    let influence = KernelInfluence::new(kernel);
    let bonds = Bonds::build(&body, &influence, &mut CellList::new()).unwrap();
    let model = LinearElastic::new(1e8, 0.25).unwrap();
    let c_solid = model.elasticity().p_wave_speed(RHO_SOLID);
    let mut pd = PdSolver::new(body, bonds, model, Options::bare(D)).unwrap();
    pd.set_prestress(&(Matrix3::identity() * -P));
    // The outer faces: the consistent traction of −p I on every particle within two horizons
    // of the outside (beyond that it vanishes), as if the surroundings were at p too.
    let edge = 2.0 * (2.0 * H);
    let size = side as f64 * DX;
    let outer: Vec<u32> = (0..n as u32)
        .filter(|&a| {
            let x = &solid[a as usize];
            x.iter().any(|&c| c < edge || c > size - edge)
        })
        .collect();
    let force = pd.consistent_traction(&(SMatrix::<f64, D, D>::identity() * -P), &outer);
    pd.add_load(Load::Traction {
        particles: outer,
        force,
        amplitude: 1.0,
        time: TimeFunction::Constant,
    })
    .unwrap();
    let e = overpressure * P / ((GAMMA - 1.0) * RHO_GAS);
    let c_gas = (GAMMA * P / RHO_GAS).sqrt();
    let particles = GasParticles::uniform(gas, DX, RHO_GAS, e, H / DX);
    let g = GasSolver::new(
        kernel,
        IdealGas::new(GAMMA).unwrap(),
        particles,
        // The gas keeps h = δ/2 so the supports match the horizons (Sec. 3.3).
        GasConfig {
            smoothing: SmoothingLength::Fixed,
            ..GasConfig::default()
        },
    )
    .unwrap();
    let mut s = CoupledSolver::new(pd, g, kernel).unwrap();
    let zone = s.zone().members().len();
    let dt = dt_factor * s.stable_dt();
    let e0 = s.energies().total();
    let (mut v_max, mut momentum, mut de, mut ke_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let start = std::time::Instant::now();
    for _ in 0..steps {
        s.step(dt).unwrap();
        let vp = s.pd().velocity()[..n]
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        let vg = s
            .gas()
            .particles()
            .v
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        v_max = v_max.max(vp).max(vg);
        momentum = momentum.max(s.momentum().norm());
        let en = s.energies();
        de = de.max((en.total() - e0).abs());
        ke_max = ke_max.max(en.gas_kinetic + s.pd().energies().kinetic);
    }
    Run {
        v_max,
        v_scale: (P / (RHO_SOLID * c_solid), P / (RHO_GAS * c_gas)),
        momentum,
        energy: (de, P * size.powi(D as i32)),
        kinetic: ke_max,
        zone,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

fn report<const D: usize>(r: &Run, steps: usize) {
    println!(
        "patch test {D}D, {steps} steps ({} particles in the zone): largest speed {:.2e} m/s = \
         {:.2e} of p/(ρc) in the solid, {:.2e} in the gas; largest |Σ m v| {:.2e} kg m/s; \
         energy drift {:.2e} J = {:.2e} of p V; {:.2} s",
        r.zone,
        r.v_max,
        r.v_max / r.v_scale.0,
        r.v_max / r.v_scale.1,
        r.momentum,
        r.energy.0,
        r.energy.0 / r.energy.1,
        r.wall_s
    );
}

/// Steps of the 2D run: `PATCH_STEPS` if set (the 10⁴ for the report in
/// docs/coupling.md), else 2,000 to keep the suite short.
fn steps_2d() -> usize {
    std::env::var("PATCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

// Bounds: at rest the forces cancel to ~1e-13 p/Δ (the static test in interphase.rs and the
// outer consistent traction); measured over 10⁴ steps in 2D the largest speed is 4e-7 p/(ρc)
// and the energy moves by 2e-12 p V. The bounds, 1e-5 p/(ρc) and 1e-9 p V, leave a margin of 25
// and 600 while a wrong coupling (each method's own tensors: 0.41 p/Δ at t = 0) fails them at
// the first steps.
const V_BOUND: f64 = 1e-5;
const E_BOUND: f64 = 1e-9;

#[test]
fn the_patch_stays_at_rest_2d() {
    let steps = steps_2d();
    let r = patch::<2>(6, 10, steps, 1.0, 0.9);
    report::<2>(&r, steps);
    assert!(r.zone > 0);
    assert!(r.v_max <= V_BOUND * r.v_scale.0, "{:e}", r.v_max);
    assert!(r.energy.0 <= E_BOUND * r.energy.1, "{:e}", r.energy.0);
}

#[test]
fn the_patch_stays_at_rest_3d() {
    let steps = 200;
    let r = patch::<3>(4, 10, steps, 1.0, 0.9);
    report::<3>(&r, steps);
    assert!(r.zone > 0);
    assert!(r.v_max <= V_BOUND * r.v_scale.0, "{:e}", r.v_max);
    assert!(r.energy.0 <= E_BOUND * r.energy.1, "{:e}", r.energy.0);
}

/// The gas at twice the pressure the solid holds: the cavity expands and rings. Linear momentum
/// stays at round-off (the pair forces are antisymmetric); the coupled energy moves only by the
/// time integrator's error: judged against the largest kinetic energy the run reaches, and
/// shown to be the integrator's by falling with Δt² (the same 2,000 steps at half the step).
#[test]
fn an_overpressured_cavity_conserves_momentum_and_energy() {
    let steps = 2000;
    let coarse = patch::<2>(6, 10, steps, 2.0, 0.9);
    let fine = patch::<2>(6, 10, steps, 2.0, 0.45);
    for (r, f) in [(&coarse, 0.9), (&fine, 0.45)] {
        report::<2>(r, steps);
        println!(
            "  Δt = {f} × stable: largest kinetic energy {:.3e} J, energy drift {:.2e} of it",
            r.kinetic,
            r.energy.0 / r.kinetic
        );
        // The overpressure p moves the solid at about p/(ρc) (measured: twice that).
        assert!(
            r.v_max > 0.5 * r.v_scale.0,
            "the cavity did not move: {:e}",
            r.v_max
        );
        // Momentum: Σ|m v| is at most the total mass times v_max; round-off of the pair sums
        // is ~1e-13 of it.
        let mass = 2.6f64.powi(2) * RHO_SOLID;
        assert!(r.momentum <= 1e-12 * mass * r.v_max, "{:e}", r.momentum);
    }
    // Measured: 6.7e-3 of the kinetic energy at 0.9 of the stable step, 1.7e-3 at 0.45.
    assert!(
        coarse.energy.0 <= 2e-2 * coarse.kinetic,
        "{:e} of {:e}",
        coarse.energy.0,
        coarse.kinetic
    );
    assert!(
        fine.energy.0 * 3.0 <= coarse.energy.0,
        "the drift does not fall like Δt²: {:e} → {:e}",
        coarse.energy.0,
        fine.energy.0
    );
}
