//! Static solutions: the trial residual (no state committed), a matrix-free Newton–Krylov
//! solver on faer's Krylov methods, and the largest stable time step from faer's
//! Krylov–Schur eigensolver.

use super::{Fields, ForceContext, PdSolver};
use crate::{PdError, gradient};
use constitutive::{ConstitutiveModel, StepKinematics};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::matrix_free::{
    IdentityPrecond, LinOp, Precond,
    bicgstab::{BicgParams, bicgstab, bicgstab_scratch},
    conjugate_gradient::{CgParams, conjugate_gradient, conjugate_gradient_scratch},
    eigen::{PartialEigenParams, partial_self_adjoint_eigen, partial_self_adjoint_eigen_scratch},
};
use faer::{Col, Mat, MatMut, MatRef, Par};
use nalgebra::{SMatrix, SVector};
use neighbors::{Dim, DimOps, Real};
use rayon::prelude::*;
use std::time::Instant;

/// Parameters of the Newton–Krylov quasi-static solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuasiStatic {
    /// Load increments from zero to the full load.
    pub increments: usize,
    /// Converged when ‖R‖ ≤ tolerance × the load scale (Σ V |b|).
    pub tolerance: f64,
    /// Newton iterations per increment at most.
    pub max_newton: usize,
    /// Relative tolerance of each linear solve.
    pub linear_tolerance: f64,
    /// Krylov iterations per linear solve at most.
    pub max_linear: usize,
}

impl Default for QuasiStatic {
    fn default() -> Self {
        Self {
            increments: 1,
            tolerance: 1e-8,
            max_newton: 20,
            linear_tolerance: 1e-6,
            max_linear: 2000,
        }
    }
}

/// What a quasi-static solve did and what it cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuasiStaticReport {
    /// "cg" (symmetric tangent) or "bicgstab".
    pub method: &'static str,
    /// Load increments taken.
    pub increments: usize,
    /// Newton iterations in all.
    pub newton_iterations: usize,
    /// Krylov iterations in all.
    pub linear_iterations: usize,
    /// Residual evaluations (each a full force evaluation) in all.
    pub residual_evaluations: usize,
    /// Final ‖R‖ / load scale.
    pub residual: f64,
    /// Wall time (s).
    pub wall_s: f64,
}

/// The estimate of the largest eigenvalue of M⁻¹K and the time step it allows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StableStep {
    /// Largest eigenvalue ω²_max of M⁻¹K (1/s²).
    pub eigenvalue: f64,
    /// 2/ω_max (s): the exact stability limit of the linearised central-difference scheme.
    pub critical_time_step: f64,
    /// Operator applications (force evaluations) used.
    pub applications: usize,
    /// Wall time (s).
    pub wall_s: f64,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSolver<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    /// The force residual R_A = V_A (L_A(u) + λ b_A) for trial displacements `u`, with the
    /// material updated from the committed states by the step u − uⁿ and nothing committed.
    /// Constrained components are zero.
    /// `u` and `out` cover the real particles.
    pub fn trial_residual(
        &self,
        u: &[SVector<T, D>],
        lambda: T,
        out: &mut [SVector<T, D>],
    ) -> Result<(), PdError> {
        let n = self.n;
        let ne = self.bonds.extended_len();
        let images = &self.bonds.images;
        let mut u_ext = u[..n].to_vec();
        u_ext.resize(ne, SVector::zeros());
        images.sync_vectors(&mut u_ext, n);
        let du: Vec<SVector<T, D>> = u_ext.iter().zip(&self.u).map(|(a, b)| a - b).collect();
        let mut grad_du = vec![SMatrix::zeros(); n];
        gradient(&self.bonds, &self.shape, &du, &mut grad_du);
        let mut pk = vec![SMatrix::zeros(); ne];
        let mut rho = vec![T::zero(); ne];
        let mut grad_u = vec![SMatrix::zeros(); ne];
        let model = &self.model;
        let shape = &self.shape;
        pk[..n]
            .par_iter_mut()
            .zip(rho[..n].par_iter_mut())
            .zip(grad_u[..n].par_iter_mut())
            .enumerate()
            .try_for_each(|(a, ((pk, rho), gu))| {
                *gu = self.grad_u[a] + grad_du[a];
                *rho = self.body.density[a];
                if !shape.supported[a] {
                    *pk = SMatrix::zeros();
                    return Ok(());
                }
                let up = model
                    .update(
                        &self.states[a],
                        &StepKinematics::new(self.grad_u[a], grad_du[a]),
                    )
                    .map_err(|source| PdError::Material {
                        particle: a,
                        step: self.steps,
                        source,
                    })?;
                let f = SMatrix::<T, D, D>::identity() + *gu;
                let j = Dim::<D>::det(&f);
                *rho = self.body.density[a] / j;
                *pk = match Dim::<D>::inverse(&f) {
                    Some(fi) => model.stress(&up.state) * fi.transpose() * j * shape.k_inv[a],
                    None => SMatrix::zeros(),
                };
                Ok::<(), PdError>(())
            })?;
        images.sync_tensors(&mut pk, n);
        images.sync_tensors(&mut grad_u, n);
        images.sync_scalars(&mut rho, n);
        let v = vec![SVector::zeros(); ne];
        let ctx = ForceContext {
            bonds: &self.bonds,
            shape: &self.shape,
            horizon: &self.horizon,
            sound_speed: &self.sound_speed,
            viscosity: None,
            g_stab: self.stabilization_modulus(),
        };
        let fields = Fields {
            u: &u_ext,
            v: &v,
            pk: &pk,
            grad_u: &grad_u,
            rho: &rho,
        };
        let mut energy = vec![(T::zero(), T::zero()); n];
        ctx.run(&fields, &mut out[..n], &mut energy, &mut Vec::new());
        for a in 0..n {
            out[a] = (out[a] + self.body_force[a] * lambda) * self.body.volume[a];
            for k in 0..D {
                if self.constrained[a][k] != u32::MAX {
                    out[a][k] = T::zero();
                }
            }
        }
        Ok(())
    }

    /// Σ V |b|, the scale residuals are measured against (falls back to Σ V |L|).
    pub(crate) fn load_scale(&self) -> f64 {
        let ext: f64 = self
            .body_force
            .iter()
            .zip(&self.body.volume)
            .map(|(b, &v)| (b.norm() * v).to_f64())
            .sum();
        if ext > 0.0 {
            ext
        } else {
            self.force
                .iter()
                .zip(&self.body.volume)
                .map(|(f, &v)| (f.norm() * v).to_f64())
                .sum::<f64>()
                .max(f64::MIN_POSITIVE)
        }
    }

    /// A typical stiffness per degree of freedom (N/m), from the stiffness bound: scales the
    /// finite-difference step of Jacobian–vector products and serves as a Jacobi
    /// preconditioner.
    fn dof_stiffness(&self) -> Vec<f64> {
        let bound = crate::stiffness_bound(
            &self.body,
            &self.bonds,
            &self.shape,
            self.model.elasticity(),
            self.options.stabilization,
        );
        bound
            .iter()
            .zip(&self.body.volume)
            .map(|(&k, &v)| (0.25 * (k * v).to_f64()).max(f64::MIN_POSITIVE))
            .collect()
    }

    /// Solves the static problem L(u) + λ b = 0 with λ ramped to 1 in `opts.increments`
    /// increments (loads at the current time), by Newton's method with matrix-free Krylov
    /// solves: conjugate gradients when the model's tangent is symmetric, BiCGSTAB otherwise.
    /// Jacobian–vector products are finite differences of the residual; trial evaluations never
    /// commit material state; each converged increment is committed as one material step.
    pub fn solve_quasi_static(&mut self, opts: &QuasiStatic) -> Result<QuasiStaticReport, PdError> {
        let start = Instant::now();
        self.update_body_force();
        let scale = self.load_scale();
        let symmetric = self.model.symmetric_tangent();
        let k_dof = self.dof_stiffness();
        let n = self.n;
        let mut report = QuasiStaticReport {
            method: if symmetric { "cg" } else { "bicgstab" },
            increments: opts.increments.max(1),
            newton_iterations: 0,
            linear_iterations: 0,
            residual_evaluations: 0,
            residual: f64::INFINITY,
            wall_s: 0.0,
        };
        let mut u = self.u[..n].to_vec();
        let mut r = vec![SVector::<T, D>::zeros(); n];
        for inc in 1..=report.increments {
            let lambda = T::c(inc as f64 / report.increments as f64);
            for newton in 0..=opts.max_newton {
                self.trial_residual(&u, lambda, &mut r)?;
                report.residual_evaluations += 1;
                let rn = norm(&r);
                report.residual = rn / scale;
                if report.residual <= opts.tolerance {
                    break;
                }
                if newton == opts.max_newton {
                    return Err(PdError::NoConvergence {
                        what: "Newton iteration of the quasi-static solver",
                        residual: report.residual,
                        iterations: newton,
                    });
                }
                let op = Jacobian {
                    solver: self,
                    u: &u,
                    r0: &r,
                    lambda,
                    k_dof: &k_dof,
                    evaluations: std::sync::atomic::AtomicUsize::new(0),
                };
                let precond = Jacobi {
                    inv_diag: k_dof
                        .iter()
                        .flat_map(|&k| std::iter::repeat_n(1.0 / k, D))
                        .collect(),
                };
                let rhs = flatten(&r);
                let mut x = Mat::<f64>::zeros(n * D, 1);
                let iters = if symmetric {
                    let mut mem =
                        MemBuffer::new(conjugate_gradient_scratch(&precond, &op, 1, Par::Seq));
                    let params = CgParams {
                        abs_tolerance: 0.0,
                        rel_tolerance: opts.linear_tolerance,
                        max_iters: opts.max_linear,
                        ..Default::default()
                    };
                    match conjugate_gradient(
                        x.as_mut(),
                        &precond,
                        &op,
                        rhs.as_ref(),
                        params,
                        |_| {},
                        Par::Seq,
                        MemStack::new(&mut mem),
                    ) {
                        Ok(info) => info.iter_count,
                        Err(e) => {
                            return Err(PdError::LinearSolver {
                                what: format!("conjugate gradient: {e:?}"),
                            });
                        }
                    }
                } else {
                    let mut mem = MemBuffer::new(bicgstab_scratch(
                        &precond,
                        &IdentityPrecond { dim: n * D },
                        &op,
                        1,
                        Par::Seq,
                    ));
                    let params = BicgParams {
                        abs_tolerance: 0.0,
                        rel_tolerance: opts.linear_tolerance,
                        max_iters: opts.max_linear,
                        ..Default::default()
                    };
                    match bicgstab(
                        x.as_mut(),
                        &precond,
                        IdentityPrecond { dim: n * D },
                        &op,
                        rhs.as_ref(),
                        params,
                        |_| {},
                        Par::Seq,
                        MemStack::new(&mut mem),
                    ) {
                        Ok(info) => info.iter_count,
                        Err(e) => {
                            return Err(PdError::LinearSolver {
                                what: format!("BiCGSTAB: {e:?}"),
                            });
                        }
                    }
                };
                report.linear_iterations += iters;
                report.residual_evaluations +=
                    op.evaluations.load(std::sync::atomic::Ordering::Relaxed);
                report.newton_iterations += 1;
                for a in 0..n {
                    for k in 0..D {
                        u[a][k] += T::c(x[(a * D + k, 0)]);
                    }
                }
            }
            // Commit the increment as one material step.
            self.commit_displacement(&u)?;
        }
        for v in &mut self.v {
            *v = SVector::zeros();
        }
        for a in &mut self.a {
            *a = SVector::zeros();
        }
        report.wall_s = start.elapsed().as_secs_f64();
        Ok(report)
    }

    /// Moves to displacements `u` in one material step from the committed state and commits.
    pub(crate) fn commit_displacement(&mut self, u: &[SVector<T, D>]) -> Result<(), PdError> {
        let n = self.n;
        for a in 0..n {
            self.du[a] = u[a] - self.u[a];
        }
        self.bonds.images.sync_vectors(&mut self.du, n);
        gradient(&self.bonds, &self.shape, &self.du, &mut self.grad_du);
        self.material_update()?;
        self.u[..n].copy_from_slice(&u[..n]);
        self.bonds.images.sync_vectors(&mut self.u, n);
        self.refresh_forces();
        Ok(())
    }

    /// The largest eigenvalue of M⁻¹K (K the tangent stiffness at the current state, by
    /// finite-difference Jacobian–vector products; M the lumped mass ρ₀V) from faer's
    /// Krylov–Schur eigensolver on the symmetric form M^(−½) K M^(−½), and the critical time
    /// step 2/ω_max it implies.
    pub fn largest_eigenvalue(&self, tolerance: f64) -> Result<StableStep, PdError> {
        let start = Instant::now();
        let n = self.n;
        let mut r0 = vec![SVector::<T, D>::zeros(); n];
        self.trial_residual(&self.u[..n], T::one(), &mut r0)?;
        let k_dof = self.dof_stiffness();
        let mass: Vec<f64> = self
            .body
            .density
            .iter()
            .zip(&self.body.volume)
            .map(|(&r, &v)| (r * v).to_f64())
            .collect();
        let jac = Jacobian {
            solver: self,
            u: &self.u[..n],
            r0: &r0,
            lambda: T::one(),
            k_dof: &k_dof,
            evaluations: std::sync::atomic::AtomicUsize::new(0),
        };
        let op = MassScaled {
            jac: &jac,
            inv_sqrt_mass: mass
                .iter()
                .flat_map(|&m| std::iter::repeat_n(1.0 / m.sqrt(), D))
                .collect(),
        };
        let dim = n * D;
        let params = PartialEigenParams::default();
        let mut mem = MemBuffer::new(
            partial_self_adjoint_eigen_scratch(&op, 1, Par::Seq, params).or(StackReq::EMPTY),
        );
        let mut vecs = Mat::<f64>::zeros(dim, 1);
        let mut vals = [0.0f64];
        // A deterministic start vector with components in every direction.
        let v0 = Col::<f64>::from_fn(dim, |i| 1.0 + 0.5 * ((i as f64) * 0.7548776662).sin());
        let info = partial_self_adjoint_eigen(
            vecs.as_mut(),
            &mut vals,
            &op,
            v0.as_ref(),
            tolerance,
            Par::Seq,
            MemStack::new(&mut mem),
            params,
        );
        if info.n_converged_eigen == 0 {
            return Err(PdError::NoConvergence {
                what: "Krylov–Schur estimate of the largest eigenvalue",
                residual: f64::NAN,
                iterations: 0,
            });
        }
        let lam = vals[0].abs();
        Ok(StableStep {
            eigenvalue: lam,
            critical_time_step: 2.0 / lam.sqrt(),
            applications: jac.evaluations.load(std::sync::atomic::Ordering::Relaxed),
            wall_s: start.elapsed().as_secs_f64(),
        })
    }
}

fn norm<T: Real, const D: usize>(r: &[SVector<T, D>]) -> f64 {
    r.iter()
        .map(|x| x.norm_squared().to_f64())
        .sum::<f64>()
        .sqrt()
}

fn flatten<T: Real, const D: usize>(r: &[SVector<T, D>]) -> Mat<f64> {
    Mat::from_fn(r.len() * D, 1, |i, _| r[i / D][i % D].to_f64())
}

/// −∂R/∂u as a matrix-free operator: finite differences of the trial residual (constrained
/// degrees of freedom map to themselves, so the operator stays non-singular).
struct Jacobian<'a, T: Real, const D: usize, M: ConstitutiveModel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    solver: &'a PdSolver<T, D, M>,
    u: &'a [SVector<T, D>],
    r0: &'a [SVector<T, D>],
    lambda: T,
    k_dof: &'a [f64],
    evaluations: std::sync::atomic::AtomicUsize,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> core::fmt::Debug for Jacobian<'_, T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Jacobian({} dofs)", self.u.len() * D)
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> Jacobian<'_, T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn apply_vec(&self, x: &[f64], out: &mut [f64]) {
        let n = self.u.len();
        let xn = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if xn == 0.0 {
            out.iter_mut().for_each(|o| *o = 0.0);
            return;
        }
        // Step so that h K x is about √ε of the residual or of the stiffness scale.
        let eps = T::EPSILON.to_f64().sqrt();
        let k_mean = self.k_dof.iter().sum::<f64>() / n as f64;
        let r_scale = self
            .r0
            .iter()
            .map(|r| r.amax().to_f64())
            .fold(0.0, f64::max);
        let u_scale = self.u.iter().map(|u| u.amax().to_f64()).fold(0.0, f64::max);
        let h = eps * (u_scale + r_scale / k_mean).max(f64::MIN_POSITIVE) / xn;
        let trial: Vec<SVector<T, D>> = (0..n)
            .map(|a| SVector::<T, D>::from_fn(|k, _| self.u[a][k] + T::c(h * x[a * D + k])))
            .collect();
        let mut r = vec![SVector::<T, D>::zeros(); n];
        self.evaluations
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if self
            .solver
            .trial_residual(&trial, self.lambda, &mut r)
            .is_err()
        {
            out.iter_mut().for_each(|o| *o = f64::NAN);
            return;
        }
        for a in 0..n {
            for k in 0..D {
                let i = a * D + k;
                out[i] = if self.solver.constrained[a][k] != u32::MAX {
                    x[i] * self.k_dof[a]
                } else {
                    -(r[a][k] - self.r0[a][k]).to_f64() / h
                };
            }
        }
    }
}

fn apply_through<F: Fn(&[f64], &mut [f64])>(f: F, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>) {
    let mut out = out;
    for c in 0..rhs.ncols() {
        let x: Vec<f64> = (0..rhs.nrows()).map(|i| rhs[(i, c)]).collect();
        let mut y = vec![0.0; x.len()];
        f(&x, &mut y);
        for (i, v) in y.into_iter().enumerate() {
            out[(i, c)] = v;
        }
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> LinOp<f64> for Jacobian<'_, T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.u.len() * D
    }
    fn ncols(&self) -> usize {
        self.u.len() * D
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        apply_through(|x, y| self.apply_vec(x, y), out, rhs);
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

/// M^(−½) K M^(−½) for the eigenvalue estimate.
struct MassScaled<'a, J> {
    jac: &'a J,
    inv_sqrt_mass: Vec<f64>,
}

impl<J> core::fmt::Debug for MassScaled<'_, J> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "MassScaled({} dofs)", self.inv_sqrt_mass.len())
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> LinOp<f64>
    for MassScaled<'_, Jacobian<'_, T, D, M>>
where
    Dim<D>: DimOps<D>,
{
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.inv_sqrt_mass.len()
    }
    fn ncols(&self) -> usize {
        self.inv_sqrt_mass.len()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        apply_through(
            |x, y| {
                let scaled: Vec<f64> = x
                    .iter()
                    .zip(&self.inv_sqrt_mass)
                    .map(|(a, s)| a * s)
                    .collect();
                self.jac.apply_vec(&scaled, y);
                for (v, s) in y.iter_mut().zip(&self.inv_sqrt_mass) {
                    *v *= s;
                }
            },
            out,
            rhs,
        );
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

/// A diagonal (Jacobi) preconditioner.
#[derive(Debug)]
struct Jacobi {
    inv_diag: Vec<f64>,
}

impl LinOp<f64> for Jacobi {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.inv_diag.len()
    }
    fn ncols(&self) -> usize {
        self.inv_diag.len()
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        _par: Par,
        _stack: &mut MemStack,
    ) {
        for c in 0..rhs.ncols() {
            for i in 0..rhs.nrows() {
                out[(i, c)] = rhs[(i, c)] * self.inv_diag[i];
            }
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

impl Precond<f64> for Jacobi {}
