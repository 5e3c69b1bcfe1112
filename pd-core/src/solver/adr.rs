//! Adaptive dynamic relaxation (Sec. 4.2, Eqs. 77–81; Kilic & Madenci 2010).
//!
//! The static problem L(u) + b = 0 is solved as the steady state of the damped pseudo-dynamics
//! Λ ü + c Λ u̇ = L + b (Eq. 77) with a unit pseudo time step. The fictitious density follows
//! the stiffness bound, λ_A = ¼ Σ_C ‖K_AC‖ (the condition of Kilic & Madenci for a unit step
//! to be stable), not the physical density, which converges fastest and does not change the
//! static answer. The damping is recomputed every iteration from the Rayleigh quotient of the
//! local diagonal stiffness (Eqs. 80–81):
//! c = 2 √(uᵀ K u / uᵀ u), K_ii = −(F_iⁿ − F_iⁿ⁻¹) / (λ_i Δt v_i^{n−½}).
//! Every pseudo-step commits a material update, as the paper's ADR does: for a path-dependent
//! material the relaxation path is a loading path.

use super::PdSolver;
use crate::{PdError, gradient};
use constitutive::ConstitutiveModel;
use nalgebra::SVector;
use neighbors::{Dim, DimOps, Real};
use std::time::Instant;

/// Parameters of adaptive dynamic relaxation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adr {
    /// Converged when ‖R‖ ≤ tolerance × the load scale (Σ V |b|).
    pub tolerance: f64,
    /// Pseudo-steps at most.
    pub max_iterations: usize,
}

impl Default for Adr {
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            max_iterations: 200_000,
        }
    }
}

/// What a relaxation did.
#[derive(Clone, Debug, PartialEq)]
pub struct AdrReport {
    /// Pseudo-steps taken.
    pub iterations: usize,
    /// Final ‖R‖ / load scale.
    pub residual: f64,
    /// Residual every 100 pseudo-steps (for convergence plots).
    pub history: Vec<(usize, f64)>,
    /// Wall time (s).
    pub wall_s: f64,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSolver<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    /// Relaxes the body to static equilibrium under the loads at the current time.
    pub fn solve_adr(&mut self, opts: &Adr) -> Result<AdrReport, PdError> {
        let start = Instant::now();
        self.update_body_force();
        self.refresh_forces();
        let scale = self.load_scale();
        let n = self.n;
        let bound = crate::stiffness_bound(
            &self.body,
            &self.bonds,
            &self.shape,
            self.model.elasticity(),
            self.options.stabilization,
        );
        let lam: Vec<T> = bound.iter().map(|&k| T::c(0.25) * k).collect();
        let free = |a: usize, k: usize, c: &[[u32; D]]| c[a][k] == u32::MAX;
        // Residual force density F = L + b on the free components.
        let residual = |s: &Self| -> Vec<SVector<T, D>> {
            (0..n)
                .map(|a| {
                    let mut f = s.force[a] + s.body_force[a];
                    for k in 0..D {
                        if !free(a, k, &s.constrained) {
                            f[k] = T::zero();
                        }
                    }
                    f
                })
                .collect()
        };
        let norm = |f: &[SVector<T, D>], s: &Self| -> f64 {
            f.iter()
                .zip(&s.body.volume)
                .map(|(f, &v)| (f * v).norm_squared().to_f64())
                .sum::<f64>()
                .sqrt()
        };
        let mut f_old = residual(self);
        let mut report = AdrReport {
            iterations: 0,
            residual: norm(&f_old, self) / scale,
            history: Vec::new(),
            wall_s: 0.0,
        };
        // v^{1/2} = F⁰ / (2λ) (Δt = 1).
        let mut v: Vec<SVector<T, D>> = (0..n).map(|a| f_old[a] / (T::c(2.0) * lam[a])).collect();
        while report.residual > opts.tolerance {
            if report.iterations == opts.max_iterations {
                return Err(PdError::NoConvergence {
                    what: "adaptive dynamic relaxation",
                    residual: report.residual,
                    iterations: report.iterations,
                });
            }
            // u^{n+1} = u^n + v^{n+1/2}, one material step.
            self.du[..n].copy_from_slice(&v);
            for (u, d) in self.u[..n].iter_mut().zip(&self.du[..n]) {
                *u += d;
            }
            self.bonds.images.sync_vectors(&mut self.du, n);
            self.bonds.images.sync_vectors(&mut self.u, n);
            gradient(&self.bonds, &self.shape, &self.du, &mut self.grad_du);
            self.material_update()?;
            self.refresh_forces();
            let f = residual(self);
            // Eqs. (80)–(81): local stiffness and the Rayleigh-quotient damping.
            let (mut num, mut den) = (0.0, 0.0);
            for a in 0..n {
                for k in 0..D {
                    let u = self.u[a][k].to_f64();
                    den += u * u;
                    let vk = v[a][k].to_f64();
                    if vk != 0.0 {
                        let kii = -((f[a][k] - f_old[a][k]) / lam[a]).to_f64() / vk;
                        num += u * kii * u;
                    }
                }
            }
            let c = if den > 0.0 && num > 0.0 {
                2.0 * (num / den).sqrt()
            } else {
                0.0
            };
            let c = T::c(c.min(2.0));
            let two = T::c(2.0);
            for a in 0..n {
                v[a] = (v[a] * (two - c) + f[a] * (two / lam[a])) / (two + c);
            }
            f_old = f;
            report.iterations += 1;
            report.residual = norm(&f_old, self) / scale;
            if report.iterations.is_multiple_of(100) {
                report.history.push((report.iterations, report.residual));
            }
        }
        for (vv, a) in self.v[..n].iter_mut().zip(self.a.iter_mut()) {
            *vv = SVector::zeros();
            *a = SVector::zeros();
        }
        report.wall_s = start.elapsed().as_secs_f64();
        Ok(report)
    }
}
