//! `gas-ball`: a 3D sphere of TNT detonation products at rest, expanding into vacuum.
//!
//! A cubic lattice of spacing Δ cut to a sphere of radius R, at the constant-volume detonation
//! state (ρ₀ = 1630 kg/m³, e₀ = E₀/ρ₀ = 4.29 MJ/kg), run for a fixed number of steps with
//! each equation of state (TNT JWL and an ideal gas with γ = 1.4 by default). Checked:
//!
//! - total energy Σ m (½|v|² + e) against its initial value (the semi-discrete equations
//!   conserve it exactly, so the drift is the time integrator's);
//! - total momentum Σ m v relative to Σ m |v| (round-off);
//! - the sphericity of the front: the particles are binned by direction (the nearest of
//!   `front_directions` directions of a Fibonacci sphere, seen from the centre of mass), the
//!   front radius of a bin is its farthest particle, and the spread is the largest minus the
//!   smallest front radius. It is reported in initial spacings Δ and in current spacings
//!   Δ·R_front/R (the lattice stretched with the ball; a homologous expansion keeps that the
//!   spacing of the front particles).

use crate::common::{EosChoice, GasRun, KernelChoice, Precision, RunError, dispatch, write_csv};
use nalgebra::SVector;
use neighbors::Real;
use serde::{Deserialize, Serialize};
use sph_core::gas::{GasConfig, GasParticles, GasSolver, SmoothingLength};
use sph_core::{EquationOfState, JwlParams, Kernel};
use std::path::Path;
use std::time::Instant;

/// Everything a gas-ball run needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GasBallConfig {
    /// Radius of the ball, m.
    pub radius: f64,
    /// Lattice spacing, m.
    pub spacing: f64,
    /// Initial density, kg/m³.
    pub rho0: f64,
    /// Initial specific internal energy, J/kg.
    pub e0: f64,
    /// The equations of state to run, one run each.
    pub eos: Vec<EosChoice>,
    /// Steps per run.
    pub steps: u64,
    /// Steps between rows of the energy history.
    pub output_every: u64,
    /// Directions for the front measurement.
    pub front_directions: usize,
    /// h per spacing.
    pub h_over_dx: f64,
    /// Kernel.
    pub kernel: KernelChoice,
    /// Precision.
    pub precision: Precision,
    /// Solver settings (boundaries are ignored: the ball is free).
    pub solver: GasConfig,
}

impl Default for GasBallConfig {
    /// R = 5 cm, Δ = 5 mm (4,169 particles), TNT products (JWL and ideal gas γ = 1.4), 10⁴
    /// steps.
    fn default() -> Self {
        Self {
            radius: 0.05,
            spacing: 0.005,
            rho0: JwlParams::TNT.rho0,
            e0: JwlParams::TNT.specific_energy(),
            eos: vec![
                EosChoice::Jwl(JwlParams::TNT),
                EosChoice::IdealGas { gamma: 1.4 },
            ],
            steps: 10_000,
            output_every: 100,
            front_directions: 48,
            h_over_dx: 1.2,
            kernel: KernelChoice::CubicSpline,
            precision: Precision::F64,
            // The default volume-weighted form: with the mass-weighted one the density of an
            // edge particle whose h is capped is driven towards zero (measured: ρ → 1e-91 and
            // Δt → 1e-99 s within 2,000 steps).
            solver: GasConfig::default(),
        }
    }
}

/// One row of the energy history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyRow {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Kinetic energy, J.
    pub kinetic: f64,
    /// Internal energy, J.
    pub internal: f64,
    /// Total, J.
    pub total: f64,
    /// Momentum, kg m/s.
    pub momentum: [f64; 3],
    /// |Σ m v| / Σ m |v|.
    pub momentum_relative: f64,
}

/// The front at the end of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Front {
    /// Mean front radius over directions, m.
    pub mean_radius: f64,
    /// Largest minus smallest front radius, m.
    pub spread: f64,
    /// Spread in initial spacings.
    pub spread_initial_spacings: f64,
    /// Spread in current spacings Δ R_front/R.
    pub spread_current_spacings: f64,
    /// Directions with at least one particle.
    pub directions: usize,
}

/// What one run gave.
#[derive(Clone, Debug, PartialEq)]
pub struct GasBallRun {
    /// EOS name.
    pub eos: &'static str,
    /// Particles.
    pub n: usize,
    /// Energy history.
    pub history: Vec<EnergyRow>,
    /// Largest |E(t) − E(0)|/E(0) over the history.
    pub max_energy_drift: f64,
    /// Largest |Σ m v| / Σ m |v| over the history (after the first step).
    pub max_momentum_relative: f64,
    /// Front at the end.
    pub front: Front,
    /// Front at the first output after the front radius doubled (None if it did not).
    pub front_early: Option<Front>,
    /// Wall time, s.
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Smallest density and energy met.
    pub min_rho: f64,
    /// Smallest specific internal energy met.
    pub min_e: f64,
    /// Simulated time at the end, s.
    pub end_time: f64,
}

/// The particles of the ball.
pub fn ball<T: Real>(cfg: &GasBallConfig) -> GasParticles<T, 3> {
    let n = (2.0 * cfg.radius / cfg.spacing).ceil() as usize + 1;
    let origin = -(n as f64) * cfg.spacing / 2.0;
    let x: Vec<SVector<T, 3>> =
        neighbors::lattice::cell_centred::<T, 3>([n; 3], cfg.spacing, [origin; 3])
            .into_iter()
            .filter(|p| p.map(|c| c.to_f64()).norm() <= cfg.radius)
            .collect();
    GasParticles::uniform(x, cfg.spacing, cfg.rho0, cfg.e0, cfg.h_over_dx)
}

fn fibonacci_sphere(n: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

/// Measures the front of particles `x` with masses `m`.
pub fn front(x: &[[f64; 3]], m: &[f64], directions: usize, r0: f64, dx: f64) -> Front {
    let mtot: f64 = m.iter().sum();
    let mut c = [0.0; 3];
    for (p, &mi) in x.iter().zip(m) {
        for k in 0..3 {
            c[k] += mi * p[k] / mtot;
        }
    }
    let dirs = fibonacci_sphere(directions);
    let mut far = vec![0.0_f64; directions];
    let mut seen = vec![false; directions];
    for p in x {
        let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let best = (0..directions)
            .max_by(|&a, &b| {
                let da: f64 = (0..3).map(|k| dirs[a][k] * d[k]).sum();
                let db: f64 = (0..3).map(|k| dirs[b][k] * d[k]).sum();
                da.total_cmp(&db)
            })
            .unwrap_or(0);
        far[best] = far[best].max(r);
        seen[best] = true;
    }
    let used: Vec<f64> = far
        .iter()
        .zip(&seen)
        .filter(|(_, s)| **s)
        .map(|(f, _)| *f)
        .collect();
    let max = used.iter().cloned().fold(0.0, f64::max);
    let min = used.iter().cloned().fold(f64::INFINITY, f64::min);
    let mean = used.iter().sum::<f64>() / used.len().max(1) as f64;
    let spread = max - min;
    Front {
        mean_radius: mean,
        spread,
        spread_initial_spacings: spread / dx,
        spread_current_spacings: spread / (dx * mean / r0),
        directions: used.len(),
    }
}

struct One<'a> {
    cfg: &'a GasBallConfig,
    name: &'static str,
}

impl GasRun for One<'_> {
    type Output = Result<GasBallRun, RunError>;
    fn run<T: Real, K, E: EquationOfState<T>>(self, kernel: K, eos: E) -> Self::Output
    where
        K: Kernel<T, 1> + Kernel<T, 2> + Kernel<T, 3>,
    {
        let c = self.cfg;
        let particles = ball::<T>(c);
        let n = particles.len();
        let mut solver_cfg = c.solver.clone();
        solver_cfg.boundaries.clear();
        if let SmoothingLength::Adaptive { .. } = solver_cfg.smoothing {
            solver_cfg.smoothing = SmoothingLength::Adaptive { eta: c.h_over_dx };
        }
        let t0 = Instant::now();
        let mut s = GasSolver::new(kernel, eos, particles, solver_cfg)?;
        let d0 = s.diagnostics();
        let e0 = d0.total;
        let row = |d: &sph_core::gas::GasDiagnostics<3>| EnergyRow {
            step: d.step,
            time: d.time,
            kinetic: d.kinetic,
            internal: d.internal,
            total: d.total,
            momentum: d.momentum,
            momentum_relative: if d.momentum_scale > 0.0 {
                d.momentum.iter().map(|p| p * p).sum::<f64>().sqrt() / d.momentum_scale
            } else {
                0.0
            },
        };
        let snapshot = |s: &GasSolver<T, 3, K, E>| {
            let st = s.particles();
            let x: Vec<[f64; 3]> =
                st.x.iter()
                    .map(|p| [p[0].to_f64(), p[1].to_f64(), p[2].to_f64()])
                    .collect();
            let m: Vec<f64> = st.m.iter().map(|v| v.to_f64()).collect();
            front(&x, &m, c.front_directions, c.radius, c.spacing)
        };
        let initial_front = snapshot(&s);
        let mut history = vec![row(&d0)];
        let (mut max_drift, mut max_mom) = (0.0_f64, 0.0_f64);
        let (mut min_rho, mut min_e) = (d0.min_rho, d0.min_e);
        let mut front_early = None;
        for k in 1..=c.steps {
            s.step()?;
            if k % c.output_every.max(1) == 0 || k == c.steps {
                let d = s.diagnostics();
                let r = row(&d);
                max_drift = max_drift.max(((d.total - e0) / e0).abs());
                max_mom = max_mom.max(r.momentum_relative);
                min_rho = min_rho.min(d.min_rho);
                min_e = min_e.min(d.min_e);
                history.push(r);
                if front_early.is_none() {
                    let f = snapshot(&s);
                    if f.mean_radius >= 2.0 * initial_front.mean_radius {
                        front_early = Some(f);
                    }
                }
            }
        }
        let wall_s = t0.elapsed().as_secs_f64();
        Ok(GasBallRun {
            eos: self.name,
            n,
            history,
            max_energy_drift: max_drift,
            max_momentum_relative: max_mom,
            front: snapshot(&s),
            front_early,
            wall_s,
            particle_steps_per_s: (n as f64 * c.steps as f64) / wall_s,
            min_rho,
            min_e,
            end_time: s.time(),
        })
    }
}

/// Runs every EOS of `cfg`; writes `energies_<eos>.csv` (step, time, energies, momentum) for
/// each and `front.csv` into `out`.
pub fn run(cfg: &GasBallConfig, out: &Path) -> Result<Vec<GasBallRun>, RunError> {
    if !(cfg.radius > 0.0 && cfg.spacing > 0.0 && cfg.spacing < cfg.radius) {
        return Err(RunError::Config(format!(
            "radius = {}, spacing = {}; expected 0 < spacing < radius",
            cfg.radius, cfg.spacing
        )));
    }
    std::fs::create_dir_all(out)?;
    let mut runs = Vec::new();
    for &eos in &cfg.eos {
        let name = match eos {
            EosChoice::Jwl(_) => "jwl",
            EosChoice::IdealGas { .. } => "ideal-gas",
        };
        let r = dispatch(cfg.precision, cfg.kernel, eos, One { cfg, name })??;
        let rows: Vec<Vec<f64>> = r
            .history
            .iter()
            .map(|h| {
                vec![
                    h.step as f64,
                    h.time,
                    h.kinetic,
                    h.internal,
                    h.total,
                    (h.total - r.history[0].total) / r.history[0].total,
                    h.momentum[0],
                    h.momentum[1],
                    h.momentum[2],
                    h.momentum_relative,
                ]
            })
            .collect();
        write_csv(
            &out.join(format!("energies_{name}.csv")),
            "step,time_s,kinetic_j,internal_j,total_j,relative_drift,momentum_x,momentum_y,momentum_z,momentum_relative",
            &rows,
        )?;
        runs.push(r);
    }
    let rows: Vec<Vec<f64>> = runs
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            let mut v = vec![];
            if let Some(f) = r.front_early {
                v.push(vec![
                    i as f64,
                    0.0,
                    f.mean_radius,
                    f.spread,
                    f.spread_initial_spacings,
                    f.spread_current_spacings,
                ]);
            }
            let f = r.front;
            v.push(vec![
                i as f64,
                1.0,
                f.mean_radius,
                f.spread,
                f.spread_initial_spacings,
                f.spread_current_spacings,
            ]);
            v
        })
        .collect();
    write_csv(
        &out.join("front.csv"),
        "eos_index,final,mean_radius_m,spread_m,spread_initial_spacings,spread_current_spacings",
        &rows,
    )?;
    Ok(runs)
}
