//! `tnt-slab`: the one-dimensional TNT slab after Liu & Liu (0.1 m of TNT, JWL), in two modes:
//!
//! - constant-volume detonation: every particle starts at the detonation state (ρ₀, e₀), with
//!   p(ρ₀, e₀) = 8.38 GPa, and the products expand from the free end;
//! - programmed burn: the front is lit at the wall x = 0 and runs at D = 6,930 m/s; each
//!   particle's pressure is F p_JWL with the burn fraction F of
//!   [`sph_core::gas::ProgrammedBurn`]. The front must reach the Chapman–Jouguet pressure
//!   (computed from the JWL constants, 21.0 GPa) within 10 %.
//!
//! Probes at fixed positions record the pressure interpolated from the particles
//! (Shepard-normalised kernel sum, p(x) = Σ V_B p_B W / Σ V_B W with each particle's own h).

use crate::common::{GasRun, KernelChoice, Precision, RunError, dispatch, write_csv};
use nalgebra::SVector;
use neighbors::Real;
use serde::{Deserialize, Serialize};
use sph_core::gas::{
    Boundary, GasConfig, GasParticles, GasSolver, Initiation, ProgrammedBurn, SmoothingLength,
};
use sph_core::{EquationOfState, JwlParams, Kernel};
use std::path::Path;
use std::time::Instant;

/// How the slab is detonated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Detonation {
    /// Every particle at (ρ₀, e₀) at t = 0.
    ConstantVolume,
    /// A front from x = 0 at the detonation velocity.
    ProgrammedBurn,
}

/// Everything a slab run needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TntSlabConfig {
    /// Slab length, m (a wall at x = 0, a free surface at x = length).
    pub length: f64,
    /// Particles across the slab.
    pub particles: usize,
    /// JWL constants (TNT).
    pub jwl: JwlParams,
    /// Detonation velocity of the programmed burn, m/s.
    pub detonation_velocity: f64,
    /// Width of the burn ramp in particle spacings.
    pub ramp_spacings: f64,
    /// Modes to run.
    pub modes: Vec<Detonation>,
    /// Final time, s.
    pub t_end: f64,
    /// Probe positions, m.
    pub probes: Vec<f64>,
    /// Time between probe samples, s.
    pub sample_every: f64,
    /// h per spacing.
    pub h_over_dx: f64,
    /// Kernel.
    pub kernel: KernelChoice,
    /// Precision.
    pub precision: Precision,
    /// Solver settings (the boundaries are set here).
    pub solver: GasConfig,
}

impl Default for TntSlabConfig {
    /// 0.1 m of TNT in 2,000 particles, D = 6,930 m/s, both modes, to 20 µs, probes every
    /// 2 cm.
    fn default() -> Self {
        Self {
            length: 0.1,
            particles: 2000,
            jwl: JwlParams::TNT,
            detonation_velocity: 6930.0,
            ramp_spacings: 2.0,
            modes: vec![Detonation::ConstantVolume, Detonation::ProgrammedBurn],
            t_end: 20e-6,
            probes: vec![0.02, 0.04, 0.06, 0.08],
            sample_every: 0.05e-6,
            h_over_dx: 1.5,
            kernel: KernelChoice::CubicSpline,
            precision: Precision::F64,
            solver: GasConfig::default(),
        }
    }
}

/// What one mode gave.
#[derive(Clone, Debug, PartialEq)]
pub struct TntSlabRun {
    /// Mode.
    pub mode: Detonation,
    /// Sample times, s.
    pub times: Vec<f64>,
    /// Pressure at each probe, per sample (outer: sample, inner: probe), Pa.
    pub pressure: Vec<Vec<f64>>,
    /// Peak pressure at each probe, Pa.
    pub peaks: Vec<f64>,
    /// Time of the peak at each probe, s.
    pub peak_times: Vec<f64>,
    /// Largest particle pressure seen, Pa.
    pub max_particle_pressure: f64,
    /// Relative energy drift.
    pub energy_drift: f64,
    /// Steps.
    pub steps: u64,
    /// Wall time, s.
    pub wall_s: f64,
}

struct One<'a> {
    cfg: &'a TntSlabConfig,
    mode: Detonation,
}

impl GasRun for One<'_> {
    type Output = Result<TntSlabRun, RunError>;
    fn run<T: Real, K, E: EquationOfState<T>>(self, kernel: K, eos: E) -> Self::Output
    where
        K: Kernel<T, 1> + Kernel<T, 2> + Kernel<T, 3>,
    {
        let c = self.cfg;
        let dx = c.length / c.particles as f64;
        let x: Vec<SVector<T, 1>> = (0..c.particles)
            .map(|i| SVector::<T, 1>::new(T::c((i as f64 + 0.5) * dx)))
            .collect();
        let gas = GasParticles::uniform(x, dx, c.jwl.rho0, c.jwl.specific_energy(), c.h_over_dx);
        let mut solver_cfg = c.solver.clone();
        solver_cfg.boundaries = vec![Boundary::Wall {
            lo: Some(0.0),
            hi: None,
        }];
        if let SmoothingLength::Adaptive { .. } = solver_cfg.smoothing {
            solver_cfg.smoothing = SmoothingLength::Adaptive { eta: c.h_over_dx };
        }
        let t0 = Instant::now();
        let mut s = match self.mode {
            Detonation::ConstantVolume => GasSolver::new(kernel, eos, gas, solver_cfg)?,
            Detonation::ProgrammedBurn => {
                let cj = c.jwl.chapman_jouguet();
                GasSolver::with_burn(
                    kernel,
                    eos,
                    gas,
                    solver_cfg,
                    ProgrammedBurn {
                        initiation: Initiation::Plane {
                            point: vec![0.0],
                            normal: vec![1.0],
                        },
                        velocity: c.detonation_velocity,
                        cj_relative_volume: cj.relative_volume,
                        ramp_width: c.ramp_spacings * dx,
                    },
                )?
            }
        };
        let e0 = s.diagnostics().total;
        let mut times = Vec::new();
        let mut pressure = Vec::new();
        let mut max_p = 0.0_f64;
        let sample = |s: &GasSolver<T, 1, K, E>| -> Vec<f64> {
            let st = s.particles();
            c.probes
                .iter()
                .map(|&xp| {
                    let (mut num, mut den) = (0.0, 0.0);
                    for i in 0..st.len() {
                        let h = st.h[i];
                        let r = (st.x[i][0].to_f64() - xp).abs();
                        let w = <K as Kernel<T, 1>>::w(&kernel, T::c(r), h).to_f64()
                            * (st.m[i] / st.rho[i]).to_f64();
                        num += w * s.pressure()[i].to_f64();
                        den += w;
                    }
                    if den > 0.0 { num / den } else { 0.0 }
                })
                .collect()
        };
        let mut steps = 0;
        let mut next = 0.0;
        while s.time() < c.t_end * (1.0 - 1e-12) {
            if s.time() >= next * (1.0 - 1e-12) {
                times.push(s.time());
                pressure.push(sample(&s));
                next += c.sample_every;
            }
            let dt = s.next_dt()?.min(next - s.time()).min(c.t_end - s.time());
            s.step_with(dt.max(1e-15 * c.t_end))?;
            steps += 1;
            max_p = s.pressure().iter().fold(max_p, |m, p| m.max(p.to_f64()));
        }
        times.push(s.time());
        pressure.push(sample(&s));
        let wall_s = t0.elapsed().as_secs_f64();
        let np = c.probes.len();
        let mut peaks = vec![0.0; np];
        let mut peak_times = vec![0.0; np];
        for (t, row) in times.iter().zip(&pressure) {
            for k in 0..np {
                if row[k] > peaks[k] {
                    peaks[k] = row[k];
                    peak_times[k] = *t;
                }
            }
        }
        Ok(TntSlabRun {
            mode: self.mode,
            times,
            pressure,
            peaks,
            peak_times,
            max_particle_pressure: max_p,
            energy_drift: (s.diagnostics().total - e0) / e0,
            steps,
            wall_s,
        })
    }
}

/// Runs every mode; writes `probes_constant_volume.csv` and `probes_programmed_burn.csv`
/// (`time_s,p_<x>m_pa,…`) and `peaks.csv` into `out`.
pub fn run(cfg: &TntSlabConfig, out: &Path) -> Result<Vec<TntSlabRun>, RunError> {
    if cfg.particles < 10 || cfg.length.is_nan() || cfg.length <= 0.0 {
        return Err(RunError::Config(format!(
            "length = {}, particles = {}; expected a length > 0 and at least 10 particles",
            cfg.length, cfg.particles
        )));
    }
    if !(cfg.sample_every > 0.0 && cfg.t_end > 0.0) {
        return Err(RunError::Config(
            "t_end and sample_every must be > 0".into(),
        ));
    }
    std::fs::create_dir_all(out)?;
    let eos = crate::common::EosChoice::Jwl(cfg.jwl);
    let mut runs = Vec::new();
    let header: String = std::iter::once("time_s".to_string())
        .chain(cfg.probes.iter().map(|x| format!("p_{x}m_pa")))
        .collect::<Vec<_>>()
        .join(",");
    for &mode in &cfg.modes {
        let r = dispatch(cfg.precision, cfg.kernel, eos, One { cfg, mode })??;
        let rows: Vec<Vec<f64>> = r
            .times
            .iter()
            .zip(&r.pressure)
            .map(|(t, p)| std::iter::once(*t).chain(p.iter().copied()).collect())
            .collect();
        let name = match mode {
            Detonation::ConstantVolume => "constant_volume",
            Detonation::ProgrammedBurn => "programmed_burn",
        };
        write_csv(&out.join(format!("probes_{name}.csv")), &header, &rows)?;
        runs.push(r);
    }
    let cj = cfg.jwl.chapman_jouguet();
    let rows: Vec<Vec<f64>> = runs
        .iter()
        .flat_map(|r| {
            let mode = match r.mode {
                Detonation::ConstantVolume => 0.0,
                Detonation::ProgrammedBurn => 1.0,
            };
            cfg.probes
                .iter()
                .enumerate()
                .map(move |(k, &x)| {
                    vec![
                        mode,
                        x,
                        r.peaks[k],
                        r.peak_times[k],
                        r.peaks[k] / cj.pressure,
                    ]
                })
                .collect::<Vec<_>>()
        })
        .collect();
    write_csv(
        &out.join("peaks.csv"),
        "mode_programmed_burn,probe_x_m,peak_pa,peak_time_s,peak_over_cj",
        &rows,
    )?;
    Ok(runs)
}
