//! A material-point driver: applies a prescribed deformation history to any model and records
//! stress, state and energy histories. Tests and the accuracy report use it.
//!
//! Three ways to drive a point (all in displacement gradients H = F − I, which keep full
//! precision for small strains in f32; see [`crate::StepKinematics`]):
//! - [`drive`]: a prescribed displacement gradient H_k at each step k;
//! - [`drive_velocity_gradient`]: a velocity gradient L(t), integrated as
//!   Fⁿ⁺¹ = (I − ½ L Δt)⁻¹ (I + ½ L Δt) Fⁿ (the midpoint rule, exact for a constant spin);
//! - [`drive_mixed`]: per axis either a prescribed normal strain H_ii(t) or a prescribed normal
//!   stress σ_ii(t) (e.g. a triaxial test: axial strain controlled, confining stress held),
//!   solved each step by Newton's method on the unknown strains, re-running the update from
//!   the committed state for every trial, as an implicit solver would.

use crate::{Branch, ConstitutiveModel, MaterialError, StepKinematics};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix};
use neighbors::{Dim, DimOps, Real};

/// Histories of a driven material point: entry k is the state after step k (entry 0 the
/// initial state).
#[derive(Clone, Debug)]
pub struct PointHistory<T: Real, const D: usize, S> {
    /// Displacement gradients H = F − I.
    pub grad_u: Vec<SMatrix<T, D, D>>,
    /// States (stress and internal variables).
    pub states: Vec<S>,
    /// 3D Cauchy stresses.
    pub stress: Vec<Matrix3<T>>,
    /// Cumulative stress work per unit reference volume.
    pub work: Vec<T>,
    /// Cumulative plastic dissipation per unit reference volume.
    pub dissipation: Vec<T>,
    /// Dissipation of each step (entry 0 is zero).
    pub step_dissipation: Vec<T>,
    /// Branch of each step (entry 0 is `Elastic`).
    pub branches: Vec<Branch>,
}

impl<T: Real, const D: usize, S: Copy> PointHistory<T, D, S> {
    fn start<M: ConstitutiveModel<T, D, State = S>>(
        model: &M,
        initial: S,
        h0: SMatrix<T, D, D>,
    ) -> Self
    where
        Dim<D>: DimOps<D>,
    {
        Self {
            grad_u: vec![h0],
            states: vec![initial],
            stress: vec![model.stress3(&initial)],
            work: vec![T::zero()],
            dissipation: vec![T::zero()],
            step_dissipation: vec![T::zero()],
            branches: vec![Branch::Elastic],
        }
    }

    fn push<M: ConstitutiveModel<T, D, State = S>>(
        &mut self,
        model: &M,
        h: SMatrix<T, D, D>,
        up: crate::Update<T, S>,
    ) where
        Dim<D>: DimOps<D>,
    {
        let (w, d) = (
            *self.work.last().unwrap(),
            *self.dissipation.last().unwrap(),
        );
        self.grad_u.push(h);
        self.stress.push(model.stress3(&up.state));
        self.states.push(up.state);
        self.work.push(w + up.work);
        self.dissipation.push(d + up.plastic_dissipation);
        self.step_dissipation.push(up.plastic_dissipation);
        self.branches.push(up.branch);
    }

    /// Number of steps taken.
    pub fn steps(&self) -> usize {
        self.states.len() - 1
    }

    /// The final state.
    pub fn last(&self) -> &S {
        self.states.last().unwrap()
    }
}

/// Drives a point through the displacement gradients `grad_u(1), …, grad_u(steps)`, starting
/// from `grad_u(0)` and `initial`.
pub fn drive<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    model: &M,
    initial: M::State,
    steps: usize,
    grad_u: impl Fn(usize) -> SMatrix<T, D, D>,
) -> Result<PointHistory<T, D, M::State>, MaterialError>
where
    Dim<D>: DimOps<D>,
{
    let mut h = PointHistory::start(model, initial, grad_u(0));
    let mut state = initial;
    let mut h_old = grad_u(0);
    for k in 1..=steps {
        let h_new = grad_u(k);
        let up = model.update(&state, &StepKinematics::new(h_old, h_new - h_old))?;
        state = up.state;
        h.push(model, h_new, up);
        h_old = h_new;
    }
    Ok(h)
}

/// Drives a point with a velocity gradient `l(t)` over `steps` steps of `dt`, from F = I.
pub fn drive_velocity_gradient<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    model: &M,
    initial: M::State,
    dt: T,
    steps: usize,
    l: impl Fn(T) -> SMatrix<T, D, D>,
) -> Result<PointHistory<T, D, M::State>, MaterialError>
where
    Dim<D>: DimOps<D>,
{
    let id = SMatrix::<T, D, D>::identity();
    let mut h = PointHistory::start(model, initial, SMatrix::zeros());
    let mut state = initial;
    let mut h_old = SMatrix::<T, D, D>::zeros();
    let half = T::c(0.5);
    for k in 0..steps {
        let t_mid = (T::count(k) + half) * dt;
        let a = l(t_mid) * (dt * half);
        // Fⁿ⁺¹ − Fⁿ = [(I − A)⁻¹ (I + A) − I] Fⁿ = 2 (I − A)⁻¹ A Fⁿ, without forming F.
        let inv = Dim::<D>::inverse(&(id - a)).ok_or(MaterialError::NonFiniteKinematics)?;
        let grad_du = inv * a * (id + h_old) * T::c(2.0);
        let up = model.update(&state, &StepKinematics::new(h_old, grad_du))?;
        state = up.state;
        h_old += grad_du;
        h.push(model, h_old, up);
    }
    Ok(h)
}

/// How one axis of a [`drive_mixed`] test is controlled at time t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisControl<T> {
    /// The normal displacement gradient H_ii = F_ii − 1 is prescribed.
    Strain(T),
    /// The normal Cauchy stress σ_ii is prescribed (tension positive).
    Stress(T),
}

/// Drives a point with diagonal displacement gradients whose entries are either prescribed or
/// solved for prescribed normal stresses. `control(k)` gives the control of each axis at step
/// k; steps 1..=steps are taken. The stress targets are met to `rel_tol` relative to the
/// larger of the target and the stress magnitude.
pub fn drive_mixed<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    model: &M,
    initial: M::State,
    steps: usize,
    rel_tol: T,
    control: impl Fn(usize) -> [AxisControl<T>; D],
) -> Result<PointHistory<T, D, M::State>, MaterialError>
where
    Dim<D>: DimOps<D>,
{
    let mut h = PointHistory::start(model, initial, SMatrix::zeros());
    let mut state = initial;
    let mut f_old = SMatrix::<T, D, D>::zeros();
    for k in 1..=steps {
        let ctl = control(k);
        let mut f_new = f_old;
        for (i, c) in ctl.iter().enumerate() {
            if let AxisControl::Strain(s) = c {
                f_new[(i, i)] = *s;
            }
        }
        let free: Vec<usize> = (0..D)
            .filter(|&i| matches!(ctl[i], AxisControl::Stress(_)))
            .collect();
        let target = |i: usize| match ctl[i] {
            AxisControl::Stress(s) => s,
            AxisControl::Strain(_) => T::zero(),
        };
        // f_old / f_new hold displacement gradients here.
        let eval =
            |f: &SMatrix<T, D, D>| model.update(&state, &StepKinematics::new(f_old, *f - f_old));
        let mut up = eval(&f_new)?;
        let residual = |up: &crate::Update<T, M::State>| -> DVector<f64> {
            let s = model.stress3(&up.state);
            DVector::from_iterator(
                free.len(),
                free.iter().map(|&i| (s[(i, i)] - target(i)).to_f64()),
            )
        };
        let mut r = residual(&up);
        // Relative to the largest stress of the point (or target), so that a zero target is
        // met to the same absolute accuracy as the other components.
        let scale = |up: &crate::Update<T, M::State>| {
            let s = model.stress3(&up.state);
            let smax = s.iter().fold(0.0_f64, |a, x| a.max(x.to_f64().abs()));
            free.iter()
                .map(|&i| target(i).abs().to_f64())
                .fold(smax, f64::max)
                .max(1e-30)
        };
        let modulus = model.elasticity().p_wave_modulus().to_f64();
        let mut iterations = 0;
        while !free.is_empty() && r.amax() > rel_tol.to_f64() * scale(&up) {
            if iterations == 50 {
                return Err(MaterialError::NoConvergence {
                    what: "the stress-controlled step of drive_mixed",
                    residual: r.amax(),
                    iterations,
                });
            }
            // Finite-difference Jacobian of the controlled stresses in the free stretches,
            // each column a fresh trial from the committed state.
            let mut jac = DMatrix::<f64>::zeros(free.len(), free.len());
            // A perturbation of √ε times the point's typical strain (stress / modulus): small
            // enough not to cross the yield surface needlessly, large enough for round-off.
            let eps = T::EPSILON.to_f64().sqrt() * (scale(&up) / modulus).max(1e-6);
            for (col, &j) in free.iter().enumerate() {
                let mut fp = f_new;
                fp[(j, j)] += T::c(eps);
                let rp = residual(&eval(&fp)?);
                for row in 0..free.len() {
                    jac[(row, col)] = (rp[row] - r[row]) / eps;
                }
                if jac[(col, col)].abs() < 1e-12 * modulus {
                    // A flat direction (perfect plasticity): fall back to the elastic stiffness.
                    jac[(col, col)] = modulus;
                }
            }
            let dx = jac
                .lu()
                .solve(&(-&r))
                .ok_or(MaterialError::NonFiniteKinematics)?;
            for (col, &j) in free.iter().enumerate() {
                f_new[(j, j)] += T::c(dx[col]);
            }
            up = eval(&f_new)?;
            r = residual(&up);
            iterations += 1;
        }
        state = up.state;
        h.push(model, f_new, up);
        f_old = f_new;
    }
    Ok(h)
}
