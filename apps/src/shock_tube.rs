//! `shock-tube`: a one-dimensional Riemann problem in SPH, compared with the exact solution.
//!
//! The n particles are split between the two sides in proportion to their masses, so that
//! all particles have nearly the same mass (for Sod at n = 400: 356 and 44 particles, masses
//! 1.404e-3 and 1.420e-3), evenly spaced on each side; reflecting walls at both ends; adaptive
//! smoothing lengths h = η m/ρ. For the ideal gas the exact solution
//! ([`sph_core::riemann`]) gives:
//!
//! - L1 errors of ρ, u, p: Σ_i |q_i − q(x_i)| m_i/ρ_i, over the whole tube;
//! - the star state: the mean p and u of the particles between the rarefaction tail and the
//!   shock, each end trimmed by three smoothing lengths (the smeared waves);
//! - the shock position: where ρ crosses ½(ρ_R + ρ*_R), scanning from the right; the contact:
//!   where ρ crosses ½(ρ*_L + ρ*_R) between tail and shock. Their errors are given in particle
//!   spacings of the shocked gas, m_R/ρ*_R for the shock and the mean of m_L/ρ*_L and m_R/ρ*_R
//!   for the contact.

use crate::common::{EosChoice, GasRun, KernelChoice, Precision, RunError, dispatch, write_csv};
use crate::driver::RunError as DriverError;
use crate::driver::cases::CaseRun;
use nalgebra::SVector;
use neighbors::Real;
use pdsph_io::scene::Case;
use pdsph_io::scene::model::{Field, Geometry, KernelKind, Material};
use serde::{Deserialize, Serialize};
use sph_core::gas::{Boundary, DensityForm, GasConfig, GasParticles, GasSolver, SmoothingLength};
use sph_core::riemann::{ExactRiemann, Primitive, Wave};
use sph_core::{EquationOfState, Kernel};
use std::path::Path;
use std::time::Instant;

/// Everything a shock-tube run needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ShockTubeConfig {
    /// Left state (ρ, u, p).
    pub left: Primitive,
    /// Right state.
    pub right: Primitive,
    /// Equation of state (the exact comparison needs the ideal gas).
    pub eos: EosChoice,
    /// Left end of the tube (a wall).
    pub x_min: f64,
    /// Right end (a wall).
    pub x_max: f64,
    /// Initial position of the discontinuity.
    pub x_interface: f64,
    /// Final time.
    pub t_end: f64,
    /// Total particle numbers to run (a convergence study).
    pub resolutions: Vec<usize>,
    /// Smoothing lengths per particle spacing, η in h = η m/ρ.
    pub h_over_dx: f64,
    /// Kernel.
    pub kernel: KernelChoice,
    /// Precision.
    pub precision: Precision,
    /// Solver settings (the boundaries are set to walls at the ends).
    pub solver: GasConfig,
}

impl Default for ShockTubeConfig {
    /// Sod's problem: (ρ, u, p) = (1, 0, 1) | (0.125, 0, 0.1), γ = 1.4, t = 0.2, on [0, 1] with
    /// the diaphragm at 0.5; 400, 800 and 1,600 particles; η = 1.5.
    fn default() -> Self {
        Self {
            left: Primitive::new(1.0, 0.0, 1.0),
            right: Primitive::new(0.125, 0.0, 0.1),
            eos: EosChoice::IdealGas { gamma: 1.4 },
            x_min: 0.0,
            x_max: 1.0,
            x_interface: 0.5,
            t_end: 0.2,
            resolutions: vec![400, 800, 1600],
            h_over_dx: 1.5,
            kernel: KernelChoice::CubicSpline,
            precision: Precision::F64,
            solver: GasConfig {
                // Summation density keeps volumes consistent with positions at the contact. With
                // the mass-weighted form and continuity density the first right particle, whose
                // h is 8× its neighbours', is compressed to ρ ≈ 0.7 at t = 0.02 and stays as a
                // spike; with the default volume form continuity density also meets the
                // targets, with a larger L1 error (docs/sph.md).
                density: DensityForm::Summation,
                ..GasConfig::default()
            },
        }
    }
}

/// One particle of the final profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfilePoint {
    /// Position.
    pub x: f64,
    /// Density.
    pub rho: f64,
    /// Velocity.
    pub u: f64,
    /// Pressure.
    pub p: f64,
    /// Specific internal energy.
    pub e: f64,
    /// Mass.
    pub m: f64,
    /// Smoothing length.
    pub h: f64,
}

/// What one resolution gave.
#[derive(Clone, Debug, PartialEq)]
pub struct ShockTubeRun {
    /// Particles.
    pub n: usize,
    /// Steps taken.
    pub steps: u64,
    /// Wall time of the run (set-up and stepping), s.
    pub wall_s: f64,
    /// Final profile, sorted by x.
    pub profile: Vec<ProfilePoint>,
    /// Relative change of total energy (walls do no work on a free-slip gas at rest there).
    pub energy_drift: f64,
    /// Comparison with the exact solution (ideal gas only).
    pub exact: Option<ExactComparison>,
}

/// The errors of one run against the exact solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactComparison {
    /// L1 error of density.
    pub l1_rho: f64,
    /// L1 error of velocity.
    pub l1_u: f64,
    /// L1 error of pressure.
    pub l1_p: f64,
    /// Measured star pressure.
    pub p_star: f64,
    /// Measured star velocity.
    pub u_star: f64,
    /// Exact star pressure.
    pub p_star_exact: f64,
    /// Exact star velocity.
    pub u_star_exact: f64,
    /// Measured shock position.
    pub shock_x: f64,
    /// Exact shock position.
    pub shock_x_exact: f64,
    /// Shock position error in spacings of the shocked gas.
    pub shock_error_spacings: f64,
    /// Measured contact position.
    pub contact_x: f64,
    /// Exact contact position.
    pub contact_x_exact: f64,
    /// Contact position error in spacings.
    pub contact_error_spacings: f64,
}

struct One<'a> {
    cfg: &'a ShockTubeConfig,
    n: usize,
}

impl GasRun for One<'_> {
    type Output = Result<(Vec<ProfilePoint>, u64, f64, f64), RunError>;
    fn run<T: Real, K, E: EquationOfState<T>>(self, kernel: K, eos: E) -> Self::Output
    where
        K: Kernel<T, 1> + Kernel<T, 2> + Kernel<T, 3>,
    {
        let c = self.cfg;
        let (len_l, len_r) = (c.x_interface - c.x_min, c.x_max - c.x_interface);
        let (mass_l, mass_r) = (c.left.rho * len_l, c.right.rho * len_r);
        let n_r = ((self.n as f64 * mass_r / (mass_l + mass_r)).round() as usize).max(1);
        let n_l = self.n.saturating_sub(n_r).max(1);
        let mut p = GasParticles::<T, 1>::default();
        let e_l = c.eos.energy(c.left.rho, c.left.p);
        let e_r = c.eos.energy(c.right.rho, c.right.p);
        for (count, x0, len, s, e) in [
            (n_l, c.x_min, len_l, c.left, e_l),
            (n_r, c.x_interface, len_r, c.right, e_r),
        ] {
            let dx = len / count as f64;
            for i in 0..count {
                p.x.push(SVector::<T, 1>::new(T::c(x0 + (i as f64 + 0.5) * dx)));
                p.v.push(SVector::<T, 1>::new(T::c(s.u)));
                p.m.push(T::c(s.rho * dx));
                p.rho.push(T::c(s.rho));
                p.e.push(T::c(e));
                p.h.push(T::c(c.h_over_dx * dx));
            }
        }
        // With summation density a lattice of spacing Δ and mass ρΔ sums to ρ·Σ_j W(jΔ, ηΔ)Δ,
        // not exactly ρ (1.0042 for the cubic spline at η = 1.5): scale the masses so that the
        // initial summed density is the prescribed one.
        if c.solver.density == DensityForm::Summation {
            let q = Kernel::<T, 1>::lattice_sum(&kernel, c.h_over_dx);
            for m in &mut p.m {
                *m /= T::c(q);
            }
        }
        let mut solver_cfg = c.solver.clone();
        solver_cfg.boundaries = vec![Boundary::walls(c.x_min, c.x_max)];
        if let SmoothingLength::Adaptive { .. } = solver_cfg.smoothing {
            solver_cfg.smoothing = SmoothingLength::Adaptive { eta: c.h_over_dx };
        }
        let t0 = Instant::now();
        let mut s = GasSolver::new(kernel, eos, p, solver_cfg)?;
        let e0 = s.diagnostics().total;
        let steps = s.advance_to(c.t_end)?;
        let wall = t0.elapsed().as_secs_f64();
        let drift = (s.diagnostics().total - e0) / e0;
        let st = s.particles();
        let mut prof: Vec<ProfilePoint> = (0..st.len())
            .map(|i| ProfilePoint {
                x: st.x[i][0].to_f64(),
                rho: st.rho[i].to_f64(),
                u: st.v[i][0].to_f64(),
                p: s.pressure()[i].to_f64(),
                e: st.e[i].to_f64(),
                m: st.m[i].to_f64(),
                h: st.h[i].to_f64(),
            })
            .collect();
        prof.sort_by(|a, b| a.x.total_cmp(&b.x));
        Ok((prof, steps, wall, drift))
    }
}

/// Runs one resolution.
pub fn run_one(cfg: &ShockTubeConfig, n: usize) -> Result<ShockTubeRun, RunError> {
    if n < 4 {
        return Err(RunError::Config(format!(
            "resolution {n}; expected at least 4 particles"
        )));
    }
    if !(cfg.x_min < cfg.x_interface && cfg.x_interface < cfg.x_max) {
        return Err(RunError::Config(format!(
            "x_min = {}, x_interface = {}, x_max = {}; expected x_min < x_interface < x_max",
            cfg.x_min, cfg.x_interface, cfg.x_max
        )));
    }
    if !(cfg.t_end.is_finite() && cfg.t_end > 0.0) {
        return Err(RunError::Config(format!(
            "t_end = {}; expected a time > 0",
            cfg.t_end
        )));
    }
    let (profile, steps, wall_s, energy_drift) =
        dispatch(cfg.precision, cfg.kernel, cfg.eos, One { cfg, n })??;
    let exact = match cfg.eos {
        EosChoice::IdealGas { gamma } => Some(compare(cfg, gamma, &profile)?),
        EosChoice::Jwl(_) => None,
    };
    Ok(ShockTubeRun {
        n,
        steps,
        wall_s,
        profile,
        energy_drift,
        exact,
    })
}

/// Compares a profile with the exact solution.
pub fn compare(
    cfg: &ShockTubeConfig,
    gamma: f64,
    profile: &[ProfilePoint],
) -> Result<ExactComparison, RunError> {
    let ex = ExactRiemann::new(gamma, cfg.left, cfg.right)?;
    let (t, x0) = (cfg.t_end, cfg.x_interface);
    let at = |x: f64| ex.at(x, t, x0);
    let (mut l1_rho, mut l1_u, mut l1_p) = (0.0, 0.0, 0.0);
    for q in profile {
        let w = q.m / q.rho;
        let s = at(q.x);
        l1_rho += (q.rho - s.rho).abs() * w;
        l1_u += (q.u - s.u).abs() * w;
        l1_p += (q.p - s.p).abs() * w;
    }
    let (rho_sl, rho_sr) = ex.rho_star();
    let wave_x = |w: Option<Wave>, inner: bool| match w {
        Some(Wave::Shock { speed }) => x0 + speed * t,
        Some(Wave::Rarefaction { head, tail }) => x0 + if inner { tail } else { head } * t,
        None => x0,
    };
    let left_inner = wave_x(ex.left_wave(), true);
    let right_inner = wave_x(ex.right_wave(), true);
    let contact_exact = x0 + ex.u_star() * t;
    // Star plateau, trimmed by 3h at each end.
    let (mut sp, mut su, mut cnt) = (0.0, 0.0, 0usize);
    for q in profile {
        if q.x > left_inner + 3.0 * q.h && q.x < right_inner - 3.0 * q.h {
            sp += q.p;
            su += q.u;
            cnt += 1;
        }
    }
    if cnt == 0 {
        return Err(RunError::Config(
            "no particle in the star region: too coarse a resolution".into(),
        ));
    }
    // Crossing of level `lvl`, scanning from index `from` down to `to`, the first i with
    // rho_i on the `above` side and rho_{i+1} not.
    let crossing = |lvl: f64, lo_x: f64, hi_x: f64| -> Option<f64> {
        for i in (0..profile.len().saturating_sub(1)).rev() {
            let (a, b) = (&profile[i], &profile[i + 1]);
            if b.x > hi_x || a.x < lo_x {
                continue;
            }
            if (a.rho - lvl) * (b.rho - lvl) <= 0.0 && a.rho != b.rho {
                return Some(a.x + (lvl - a.rho) / (b.rho - a.rho) * (b.x - a.x));
            }
        }
        None
    };
    let (shock_exact, shocked_rho, pre_rho, shock_mass) = match ex.right_wave() {
        Some(Wave::Shock { .. }) => (
            right_inner,
            rho_sr,
            cfg.right.rho,
            profile.last().map_or(0.0, |q| q.m),
        ),
        _ => match ex.left_wave() {
            Some(Wave::Shock { .. }) => (
                left_inner,
                rho_sl,
                cfg.left.rho,
                profile.first().map_or(0.0, |q| q.m),
            ),
            _ => (f64::NAN, f64::NAN, f64::NAN, 0.0),
        },
    };
    let shock_x = if shock_exact.is_finite() {
        let lvl = 0.5 * (pre_rho + shocked_rho);
        let w = 0.25 * (cfg.x_max - cfg.x_min);
        crossing(lvl, shock_exact - w, shock_exact + w).unwrap_or(f64::NAN)
    } else {
        f64::NAN
    };
    let shock_spacing = shock_mass / shocked_rho;
    let (ml, mr) = (
        profile.first().map_or(0.0, |q| q.m),
        profile.last().map_or(0.0, |q| q.m),
    );
    let contact_spacing = 0.5 * (ml / rho_sl + mr / rho_sr);
    let contact_x = crossing(
        0.5 * (rho_sl + rho_sr),
        left_inner.min(contact_exact),
        right_inner.max(contact_exact),
    )
    .unwrap_or(f64::NAN);
    Ok(ExactComparison {
        l1_rho,
        l1_u,
        l1_p,
        p_star: sp / cnt as f64,
        u_star: su / cnt as f64,
        p_star_exact: ex.p_star(),
        u_star_exact: ex.u_star(),
        shock_x,
        shock_x_exact: shock_exact,
        shock_error_spacings: (shock_x - shock_exact).abs() / shock_spacing,
        contact_x,
        contact_x_exact: contact_exact,
        contact_error_spacings: (contact_x - contact_exact).abs() / contact_spacing,
    })
}

/// Runs every resolution of `cfg` and writes `profile.csv` (the finest), `profile_n{N}.csv`
/// (each), `exact.csv` (the exact solution on a fine grid), `errors.csv`
/// (`n,l1_rho,l1_u,l1_p,wall_s`) and `targets.csv` (star state and wave positions) into
/// `out`.
pub fn run(cfg: &ShockTubeConfig, out: &Path) -> Result<Vec<ShockTubeRun>, RunError> {
    std::fs::create_dir_all(out)?;
    let mut runs = Vec::new();
    for &n in &cfg.resolutions {
        let r = run_one(cfg, n)?;
        let rows: Vec<Vec<f64>> = r
            .profile
            .iter()
            .map(|q| vec![cfg.t_end, q.x, q.rho, q.u, q.p, q.e])
            .collect();
        write_csv(
            &out.join(format!("profile_n{n}.csv")),
            "t,x,rho,u,p,e",
            &rows,
        )?;
        runs.push(r);
    }
    if let Some(finest) = runs.iter().max_by_key(|r| r.n) {
        let rows: Vec<Vec<f64>> = finest
            .profile
            .iter()
            .map(|q| vec![cfg.t_end, q.x, q.rho, q.u, q.p, q.e])
            .collect();
        write_csv(&out.join("profile.csv"), "t,x,rho,u,p,e", &rows)?;
    }
    if let EosChoice::IdealGas { gamma } = cfg.eos {
        let ex = ExactRiemann::new(gamma, cfg.left, cfg.right)?;
        let m = 2000;
        let rows: Vec<Vec<f64>> = (0..=m)
            .map(|i| {
                let x = cfg.x_min + (cfg.x_max - cfg.x_min) * i as f64 / m as f64;
                let s = ex.at(x, cfg.t_end, cfg.x_interface);
                vec![cfg.t_end, x, s.rho, s.u, s.p, s.energy(gamma)]
            })
            .collect();
        write_csv(&out.join("exact.csv"), "t,x,rho,u,p,e", &rows)?;
        let errs: Vec<Vec<f64>> = runs
            .iter()
            .filter_map(|r| {
                r.exact
                    .map(|e| vec![r.n as f64, e.l1_rho, e.l1_u, e.l1_p, r.wall_s])
            })
            .collect();
        write_csv(&out.join("errors.csv"), "n,l1_rho,l1_u,l1_p,wall_s", &errs)?;
        let targets: Vec<Vec<f64>> = runs
            .iter()
            .filter_map(|r| {
                r.exact.map(|e| {
                    vec![
                        r.n as f64,
                        e.p_star,
                        e.p_star_exact,
                        e.u_star,
                        e.u_star_exact,
                        e.shock_x,
                        e.shock_x_exact,
                        e.shock_error_spacings,
                        e.contact_x,
                        e.contact_x_exact,
                        e.contact_error_spacings,
                        r.steps as f64,
                        r.energy_drift,
                    ]
                })
            })
            .collect();
        write_csv(
            &out.join("targets.csv"),
            "n,p_star,p_star_exact,u_star,u_star_exact,shock_x,shock_x_exact,shock_err_spacings,\
             contact_x,contact_x_exact,contact_err_spacings,steps,energy_drift",
            &targets,
        )?;
    } else {
        let rows: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| vec![r.n as f64, r.steps as f64, r.wall_s, r.energy_drift])
            .collect();
        write_csv(&out.join("runs.csv"), "n,steps,wall_s,energy_drift", &rows)?;
    }
    Ok(runs)
}

/// Observed orders of convergence log(e_k/e_{k+1}) / log(n_{k+1}/n_k) between successive runs.
pub fn observed_orders(runs: &[ShockTubeRun], pick: impl Fn(&ExactComparison) -> f64) -> Vec<f64> {
    runs.windows(2)
        .filter_map(|w| match (w[0].exact, w[1].exact) {
            (Some(a), Some(b)) => {
                Some((pick(&a) / pick(&b)).ln() / (w[1].n as f64 / w[0].n as f64).ln())
            }
            _ => None,
        })
        .collect()
}

// --- the scene-driven runs (the `shock-tube` binary and `pdsph sweep`) ---------------------

/// The Riemann problem of a two-body 1D scene, as the exact solver needs it.
pub fn problem(case: &Case) -> Result<(ShockTubeConfig, usize), String> {
    let s = &case.scene;
    if s.dimension != 1 || s.bodies.len() != 2 {
        return Err("shock-tube expects a 1D scene with two gas bodies".into());
    }
    let mut sides = Vec::new();
    let mut n0 = 0;
    for (name, b) in s.bodies.iter() {
        let Geometry::Box { min, max } = &b.geometry else {
            return Err(format!("bodies.{name}: shock-tube expects box geometries"));
        };
        let spacing = b
            .spacing
            .or(s.lattice.spacing)
            .ok_or("no lattice spacing")?;
        n0 += ((max[0] - min[0]) / spacing).round() as usize;
        let Some(Material::IdealGas(g)) = s.materials.get(&b.material) else {
            return Err(format!(
                "bodies.{name}: the exact comparison needs an ideal gas"
            ));
        };
        let rho = b
            .initial
            .density
            .ok_or(format!("bodies.{name}.initial.density"))?;
        let p = match (b.initial.pressure, b.initial.specific_internal_energy) {
            (Some(p), _) => p,
            (None, Some(e)) => (g.gamma - 1.0) * rho * e,
            (None, None) => return Err(format!("bodies.{name}.initial.pressure")),
        };
        let u = b.initial.velocity.as_ref().map_or(0.0, |v| v[0]);
        sides.push((min[0], max[0], Primitive::new(rho, u, p), g.gamma));
    }
    sides.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (l, r) = (sides[0], sides[1]);
    let cfg = ShockTubeConfig {
        left: l.2,
        right: r.2,
        eos: EosChoice::IdealGas { gamma: l.3 },
        x_min: l.0,
        x_max: r.1,
        x_interface: l.1,
        t_end: s.time.end_time.ok_or("time.end_time")?,
        ..ShockTubeConfig::default()
    };
    Ok((cfg, n0))
}

/// The case with every spacing scaled by `factor`.
pub fn scaled(case: &Case, factor: f64) -> Case {
    let mut c = case.clone();
    let s = &mut c.scene;
    if let Some(d) = &mut s.lattice.spacing {
        *d *= factor;
    }
    for (_, b) in s.bodies.0.iter_mut() {
        if let Some(d) = &mut b.spacing {
            *d *= factor;
        }
    }
    c
}

/// The final state of a finished driver run of a [`problem`] scene, compared with the exact
/// solution (ideal gas only).
pub fn verify(r: &CaseRun<'_>, cfg: &ShockTubeConfig) -> Result<ShockTubeRun, DriverError> {
    let sim = r.sim;
    let reference = sim.reference();
    let [u_disp, rho, v, p, e, m, radius] = [
        Field::Displacement,
        Field::Density,
        Field::Velocity,
        Field::Pressure,
        Field::InternalEnergy,
        Field::Mass,
        Field::Radius,
    ]
    .map(|f| sim.field(f));
    let (u_disp, rho, v, p, e, m, radius) = (u_disp?, rho?, v?, p?, e?, m?, radius?);
    let kernel = r
        .case
        .scene
        .bodies
        .iter()
        .next()
        .and_then(|(_, b)| b.kernel)
        .unwrap_or(KernelKind::CubicSpline);
    let mut profile: Vec<ProfilePoint> = (0..m.len())
        .map(|a| ProfilePoint {
            x: reference[a][0] + u_disp[a],
            rho: rho[a],
            u: v[a],
            p: p[a],
            e: e[a],
            m: m[a],
            h: radius[a] / kernel.support_factor(),
        })
        .collect();
    profile.sort_by(|a, b| a.x.total_cmp(&b.x));
    let gamma = match cfg.eos {
        EosChoice::IdealGas { gamma } => gamma,
        EosChoice::Jwl(_) => unreachable!("problem() accepts ideal gases only"),
    };
    let exact = compare(cfg, gamma, &profile).map_err(|e| DriverError::Output(e.to_string()))?;
    let energy = crate::driver::cases::series_column(&r.dir, "energy_balance")?;
    let (Some(&e_first), Some(&e_last)) = (energy.first(), energy.last()) else {
        return Err(DriverError::Output(
            "series.csv has no energy_balance rows".into(),
        ));
    };
    Ok(ShockTubeRun {
        n: m.len(),
        steps: r.summary.steps,
        wall_s: r.summary.wall_s,
        profile,
        energy_drift: (e_last - e_first) / e_first,
        exact: Some(exact),
    })
}
