//! The coupled stage of the driver: one peridynamic body and the scene's gas bodies as one
//! [`CoupledSolver`] (Sec. 3; `docs/coupling.md`), behind the [`Simulation`] interface.
//!
//! What a scene must satisfy (checked here, each with an error naming the field):
//! - `[effects.coupling]` is present and its `kernel` is the kernel of the gas bodies and of the
//!   solid's kernel influence function (`influence = "kernel"`), so that K = M (Eqs. 46–51);
//! - the gas uses a fixed smoothing length with continuity density, and its support κ h equals
//!   the solid's horizon δ (to 1e-6) — `smoothing_length_ratio` = `horizon_ratio` / κ;
//! - an explicit solver.
//!
//! It warns when the solid and a gas body carry different volume scales (the `exact` volume
//! rule rescales each body's cell volume by its own factor): a uniform pressure balances across
//! the interface only with equal volumes on the shared lattice.
//!
//! Choices stated (also in `docs/coupling.md`):
//! - **particle order** in frames, fields and the guard: the solid's particles, then the gas's;
//!   a field that one species does not have is written as 0 for it (internal energy and burn
//!   fraction of solid particles; damage and plastic strain of gas particles are 0 anyway),
//!   and a gas particle's stress is −p I, its acceleration its momentum rate;
//! - **pressure control** (`bodies.NAME.pressure_control`, ideal gas only): before each step the
//!   gas's specific internal energies are scaled by p_target(t + Δt/2) / p̄, p̄ the
//!   volume-averaged pressure Σ (m/ρ) p / Σ (m/ρ), which keeps the gas's own pressure
//!   variations and sets its mean; from e = 0 (p̄ = 0) every particle gets
//!   e = p_target / ((γ − 1) ρ). The energy added is booked as external work, so the balance
//!   (solid + gas kinetic + gas internal − that work) stays a conservation check;
//! - **time step**: the votes of the solid (2/ω_max from the Krylov–Schur estimate, times the
//!   CFL number, found once, as for a solid alone) and of the gas (its CFL, force and density
//!   votes at the current state). The estimate costs a few hundred force evaluations (minutes
//!   for a million particles), and in a blast the gas's step is far below the solid's: while
//!   the gas's vote is below the solid's conservative bound (0.9 × 2/√λ̄ with λ̄ the Gershgorin
//!   bound, which 2/ω_max never undercuts, times the CFL number over 0.9), the estimate cannot
//!   change the step and is not made; it is made (at the state of that moment, announced on
//!   stderr; if it fails there, the bound, itself a stable step, stands in) the first time the
//!   gas's vote reaches the bound. A run whose gas stays below the bound takes the same steps
//!   as with the estimate made at the start; one whose gas starts above it makes the estimate
//!   at t = 0 as before;
//! - **checkpoints** hold the driver's choices (the solid's vote and bound, the last step, the
//!   pressure control's work) and both species' states, the solid's coupling forces and
//!   contact candidates' positions included ([`CoupledSolver::save_state`]): a restarted run
//!   is bitwise the uninterrupted one (test).

use super::eos::AnyEos;
use super::gas::{GasMeta, GasParts, GasView, gas_parts};
use super::pd::{Meta, PdView};
use super::{NonFinite, RunError, RunInfo, Simulation, View};
use crate::pd_build::{BuildError, PdCase, PdJob, run_pd, to_time_function};
use constitutive::ConstitutiveModel;
use coupling::CoupledSolver;
use nalgebra::{SMatrix, SVector};
use neighbors::snapshot::Snapshot;
use neighbors::{Dim, DimOps, Real};
use pd_core::{PdSolver, TimeFunction};
use pdsph_io::scene::model::{self as sm, Field, Quantity};
use pdsph_io::scene::{Case, Pipeline, Scene};
use pdsph_io::vtk::Frame;
use sph_core::gas::{DensityForm, SmoothingLength};
use sph_core::{CubicSpline, Gaussian, Kernel, WendlandC2};

/// Builds the coupled simulation of a scene with one solid and gases.
pub(super) fn build<T: Real, const D: usize>(
    scene: &Scene,
    case: &Case,
) -> Result<Box<dyn Simulation>, BuildError>
where
    Dim<D>: DimOps<D>,
{
    run_pd::<T, D, _>(scene, case, CoupledJob)
}

struct CoupledJob;

fn invalid(field: &str, what: String) -> BuildError {
    BuildError::Unsupported(format!("{field}: {what}"))
}

impl<T: Real, const D: usize> PdJob<T, D> for CoupledJob
where
    Dim<D>: DimOps<D>,
{
    type Output = Box<dyn Simulation>;
    fn run<M: ConstitutiveModel<T, D> + 'static>(
        self,
        solver: PdSolver<T, D, M>,
        case: &PdCase<T, D>,
    ) -> Result<Box<dyn Simulation>, BuildError> {
        let s = &case.scene;
        let Some(coupling) = &s.effects.coupling else {
            return Err(invalid(
                "effects.coupling",
                "a scene with solids and gases needs [effects.coupling] (its kernel)".into(),
            ));
        };
        if !matches!(s.solver, sm::Solver::Explicit(_)) {
            return Err(invalid(
                "solver",
                "a coupled scene runs with solver.explicit".into(),
            ));
        }
        let particles = &case.particles;
        let gas_bodies: Vec<usize> = (0..particles.bodies.len())
            .filter(|&b| particles.bodies[b].gas)
            .collect();
        let parts = gas_parts(s, particles, &gas_bodies)?;
        let (solid_name, solid) = s
            .bodies
            .iter()
            .find(|(_, b)| {
                !s.materials
                    .get(&b.material)
                    .is_some_and(sm::Material::is_gas)
            })
            .expect("run_pd found one solid");
        let gas_name = s.bodies.iter().nth(gas_bodies[0]).expect("generated").0;
        if parts.kernel_kind != coupling.kernel {
            return Err(invalid(
                &format!("bodies.{gas_name}.kernel"),
                format!(
                    "{:?}, but effects.coupling.kernel is {:?}: one kernel for both species",
                    parts.kernel_kind, coupling.kernel
                ),
            ));
        }
        if solid.influence.unwrap_or(sm::InfluenceKind::Kernel) != sm::InfluenceKind::Kernel
            || solid.kernel.unwrap_or(sm::KernelKind::CubicSpline) != coupling.kernel
        {
            return Err(invalid(
                &format!("bodies.{solid_name}.influence"),
                format!(
                    "a coupled solid needs influence = \"kernel\" with kernel = {:?} \
                     (effects.coupling.kernel), so that K = M",
                    coupling.kernel
                ),
            ));
        }
        if parts.cfg.smoothing != SmoothingLength::Fixed
            || parts.cfg.density != DensityForm::Continuity
        {
            return Err(invalid(
                &format!("bodies.{gas_name}.sph"),
                "a coupled gas needs a fixed smoothing length and continuity density".into(),
            ));
        }
        let support = coupling.kernel.support_factor();
        let delta = solver
            .body()
            .horizon
            .iter()
            .map(|h| h.to_f64())
            .fold(0.0, f64::max);
        if let Some(h) = parts
            .gas
            .h
            .iter()
            .map(|h| h.to_f64() * support)
            .find(|r| (r - delta).abs() > 1e-6 * delta)
        {
            return Err(invalid(
                &format!("bodies.{gas_name}.smoothing_length_ratio"),
                format!(
                    "the gas's support κh = {h:e} m differs from the solid's horizon \
                     δ = {delta:e} m: K = M needs κh = δ (ratio = horizon_ratio / {support})"
                ),
            ));
        }
        if !coupling.viscosity_across_species && parts.cfg.viscosity.is_some() {
            return Err(BuildError::Unsupported(
                "effects.coupling.viscosity_across_species = false (the gas's artificial \
                 viscosity always acts across species)"
                    .into(),
            ));
        }
        // Equal particle volumes on a shared lattice are what lets a uniform pressure balance
        // across the interface (the patch test); bodies whose volumes were rescaled to their
        // exact geometric volume by different factors push it.
        let scale_of = |k: usize| particles.bodies[k].volume_scale;
        let solid_index = (0..particles.bodies.len())
            .find(|&b| !particles.bodies[b].gas)
            .expect("one solid");
        for &g in &gas_bodies {
            let (a, b) = (scale_of(solid_index), scale_of(g));
            if (a / b - 1.0).abs() > 1e-9 {
                eprintln!(
                    "pdsph: warning: bodies.{solid_name} and bodies.{} have volume scales {a} and \
                     {b}: a uniform gas pressure will push the interface; volume = \"lattice\" on \
                     both keeps the coupling's pressure balance",
                    particles.bodies[g].name
                );
            }
        }
        let control = match &parts.pressure_control {
            None => None,
            Some(name) => {
                let body = s.bodies.get(name).expect("named by gas_parts");
                let gamma = match parts.eos {
                    AnyEos::Ideal(g) => g.gamma().to_f64(),
                    AnyEos::Jwl(_) => {
                        return Err(BuildError::Unsupported(format!(
                            "bodies.{name}.pressure_control of a JWL gas (ideal gas only)"
                        )));
                    }
                };
                let pc = body.pressure_control.as_ref().expect("named");
                Some(PressureControl {
                    mean_pressure: pc.mean_pressure,
                    time: to_time_function(&pc.time_function),
                    gamma,
                    work: 0.0,
                })
            }
        };
        let info = RunInfo {
            stages: Pipeline::of(s).labels(),
            precision: T::NAME,
            dimension: D,
            pd_particles: solver.body().len(),
            bond_entries: solver.bonds().len(),
            material_model: solver.model().name(),
            gas_particles: parts.gas.len(),
            gas_model: parts.model_name(),
        };
        let meta = Meta::of(case);
        fn finish<T: Real, const D: usize, M, K>(
            kernel: K,
            pd: PdSolver<T, D, M>,
            parts: GasParts<T, D>,
            meta: Meta,
            info: RunInfo,
            control: Option<PressureControl>,
        ) -> Result<Box<dyn Simulation>, BuildError>
        where
            Dim<D>: DimOps<D>,
            M: ConstitutiveModel<T, D> + 'static,
            K: Kernel<T, D> + 'static,
        {
            let gas = parts.solver(kernel)?;
            let solver = CoupledSolver::new(pd, gas, kernel)
                .map_err(|e| BuildError::Unsupported(format!("coupling: {e}")))?;
            Ok(Box::new(CoupledSim {
                solver,
                pd_meta: meta,
                gas_meta: parts.meta,
                info,
                control,
                vote: None,
                vote_floor: None,
                last_dt: 0.0,
            }))
        }
        match coupling.kernel {
            sm::KernelKind::CubicSpline => finish(CubicSpline, solver, parts, meta, info, control),
            sm::KernelKind::WendlandC2 => finish(WendlandC2, solver, parts, meta, info, control),
            sm::KernelKind::Gaussian => {
                finish(Gaussian::default(), solver, parts, meta, info, control)
            }
        }
    }
}

/// The mean-pressure control of the gas (module documentation).
struct PressureControl {
    mean_pressure: f64,
    time: TimeFunction,
    gamma: f64,
    /// Energy added so far (J).
    work: f64,
}

struct CoupledSim<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    solver: CoupledSolver<T, D, M, K, AnyEos<T>>,
    pd_meta: Meta,
    gas_meta: GasMeta<T, D>,
    info: RunInfo,
    control: Option<PressureControl>,
    /// The solid's stable-step vote, found once.
    vote: Option<f64>,
    /// A lower bound of the solid's vote that costs no eigenvalue estimate (CFL runs only),
    /// found once; `Some(None)` when the scene fixes Δt (the vote is then cheap itself).
    vote_floor: Option<Option<f64>>,
    /// The last step taken (s).
    last_dt: f64,
}

/// Both species' views side by side: the solid's particles first.
struct CoupledView<'a, T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    sim: &'a CoupledSim<T, D, M, K>,
    pd: PdView<'a, T, D, M>,
    gas: GasView<'a, T, D, K>,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>> CoupledSim<T, D, M, K>
where
    Dim<D>: DimOps<D>,
{
    fn view(&self) -> CoupledView<'_, T, D, M, K> {
        CoupledView {
            sim: self,
            pd: PdView {
                solver: self.solver.pd(),
                meta: &self.pd_meta,
                displacement: None,
                iteration: Some(self.solver.steps()),
            },
            gas: GasView {
                solver: self.solver.gas(),
                meta: &self.gas_meta,
            },
        }
    }

    /// The votes of the solid (`solid`, named `names[0]`), of the solid with its contact
    /// springs (`names[1]`), of the gas and, where it applies, of the contact's travel.
    fn votes(
        &self,
        names: [&'static str; 2],
        solid: f64,
        gas: f64,
    ) -> Result<Vec<(&'static str, f64)>, RunError> {
        let (pd, scene) = (self.solver.pd(), self.pd_meta.scene());
        super::pd::solid_votes(pd, scene, names, solid, &[("sph", gas)])
    }

    /// Scales the gas's internal energies to the target mean pressure at time `t`; returns the
    /// energy added (J).
    fn control_pressure(&mut self, t: f64) -> f64 {
        let Some(c) = &self.control else {
            return 0.0;
        };
        let target = c.mean_pressure * c.time.at(t);
        let gm1 = c.gamma - 1.0;
        let gas = self.solver.gas_mut();
        let (m, rho): (Vec<f64>, Vec<f64>) = {
            let p = gas.particles();
            (
                p.m.iter().map(|v| v.to_f64()).collect(),
                p.rho.iter().map(|v| v.to_f64()).collect(),
            )
        };
        let e = gas.internal_energy_mut();
        let (mut pv, mut vol) = (0.0, 0.0);
        for i in 0..e.len() {
            let v = m[i] / rho[i];
            pv += v * gm1 * rho[i] * e[i].to_f64();
            vol += v;
        }
        let mean = pv / vol;
        let mut added = 0.0;
        for i in 0..e.len() {
            let old = e[i].to_f64();
            let new = if mean > 0.0 {
                old * target / mean
            } else {
                target / (gm1 * rho[i])
            };
            e[i] = T::c(new);
            added += m[i] * (e[i].to_f64() - old);
        }
        added
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>>
    CoupledView<'_, T, D, M, K>
where
    Dim<D>: DimOps<D>,
{
    fn n_pd(&self) -> usize {
        self.pd.len()
    }

    /// A field of both species, particle-major, with the fill rules of the module docs.
    fn both(&self, field: Field) -> Result<Vec<f64>, RunError> {
        let pd = match field {
            Field::InternalEnergy | Field::BurnFraction => vec![0.0; self.n_pd()],
            _ => self.pd.field(field)?,
        };
        let gas = match field {
            Field::Stress => {
                let p = self.gas.solver.pressure();
                p.iter()
                    .flat_map(|p| {
                        SMatrix::<f64, D, D>::from_diagonal_element(-p.to_f64())
                            .iter()
                            .copied()
                            .collect::<Vec<_>>()
                    })
                    .collect()
            }
            Field::Acceleration => (0..self.gas.len())
                .flat_map(|i| {
                    let (_, a, _) = self.gas.solver.rates_of(i);
                    a.iter().map(|c| c.to_f64()).collect::<Vec<_>>()
                })
                .collect(),
            _ => self.gas.field(field)?,
        };
        Ok(pd.into_iter().chain(gas).collect())
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>> View
    for CoupledView<'_, T, D, M, K>
where
    Dim<D>: DimOps<D>,
{
    fn dimension(&self) -> usize {
        D
    }
    fn time(&self) -> f64 {
        self.sim.solver.time()
    }
    fn steps(&self) -> u64 {
        self.sim.solver.steps()
    }
    fn len(&self) -> usize {
        self.pd.len() + self.gas.len()
    }
    fn reference(&self) -> Vec<[f64; 3]> {
        let mut r = self.pd.reference();
        r.extend(self.gas.reference());
        r
    }
    fn frame(&self, fields: &[Field]) -> Result<Frame, RunError> {
        let mut x: Vec<SVector<f64, D>> = self
            .pd
            .solver
            .body()
            .reference
            .iter()
            .zip(self.pd.solver.displacement())
            .map(|(x, u)| (x + u).map(|c| c.to_f64()))
            .collect();
        x.extend(
            self.gas
                .solver
                .particles()
                .x
                .iter()
                .map(|p| p.map(|c| c.to_f64())),
        );
        let mut frame = Frame::new(self.time(), self.steps(), &x);
        let out = |e: pdsph_io::vtk::VtkError| RunError::Output(e.to_string());
        for &f in fields {
            let v = self.both(f)?;
            match f {
                Field::Displacement | Field::Velocity | Field::Acceleration => {
                    let v: Vec<SVector<f64, D>> = v
                        .chunks_exact(D)
                        .map(SVector::<f64, D>::from_column_slice)
                        .collect();
                    frame.vector(f.name(), &v).map_err(out)?;
                }
                Field::Stress => {
                    let v: Vec<SMatrix<f64, D, D>> = v
                        .chunks_exact(D * D)
                        .map(SMatrix::<f64, D, D>::from_column_slice)
                        .collect();
                    frame.tensor(f.name(), &v).map_err(out)?;
                }
                _ => {
                    frame.scalar(f.name(), &v).map_err(out)?;
                }
            }
        }
        Ok(frame)
    }
    fn field(&self, field: Field) -> Result<Vec<f64>, RunError> {
        self.both(field)
    }
    fn quantity(&self, q: &Quantity) -> Result<Vec<f64>, RunError> {
        let work = self.sim.control.as_ref().map_or(0.0, |c| c.work);
        let sum = |a: Vec<f64>, b: Vec<f64>| a.iter().zip(&b).map(|(x, y)| x + y).collect();
        Ok(match q {
            Quantity::KineticEnergy => sum(self.pd.quantity(q)?, self.gas.quantity(q)?),
            Quantity::LinearMomentum => self.sim.solver.momentum().iter().copied().collect(),
            Quantity::MaxSpeed => {
                let (a, b) = (self.pd.quantity(q)?, self.gas.quantity(q)?);
                vec![a[0].max(b[0])]
            }
            Quantity::EnergyBalance => vec![self.sim.solver.energies().total() - work],
            // The solid's loads and constraints (its external work less the gas's, which is
            // internal to the coupled system) and the pressure control's.
            Quantity::ExternalWork => {
                vec![self.pd.quantity(q)?[0] - self.sim.solver.energies().coupling_work + work]
            }
            Quantity::TimeStep => vec![self.sim.last_dt],
            Quantity::InternalEnergy
            | Quantity::ChemicalEnergy
            | Quantity::GasMeanPressure
            | Quantity::FlooredParticles
            | Quantity::FrontRadius(_) => self.gas.quantity(q)?,
            Quantity::StrainEnergy
            | Quantity::PlasticDissipation
            | Quantity::ViscousDissipation
            | Quantity::StabilisationEnergy
            | Quantity::DampingDissipation
            | Quantity::WallDissipation
            | Quantity::ContactEnergy
            | Quantity::SolidMeanStress
            | Quantity::MaxDamage
            | Quantity::ReactionForce(_)
            | Quantity::MeanDisplacement(_)
            | Quantity::FragmentCount
            | Quantity::FragmentSizes
            | Quantity::EjectaHeight(_)
            | Quantity::SurfaceRise(_)
            | Quantity::MinPairDistance => self.pd.quantity(q)?,
        })
    }
    fn non_finite(&self) -> Option<NonFinite> {
        let n = self.n_pd();
        self.pd.non_finite().or_else(|| {
            self.gas.non_finite().map(|f| NonFinite {
                particle: f.particle + n,
                ..f
            })
        })
    }
    fn energy_balance(&self) -> (f64, f64) {
        let e = self.sim.solver.energies();
        let work = self.sim.control.as_ref().map_or(0.0, |c| c.work);
        let scale = [
            self.pd.energy_balance().1,
            e.gas_kinetic,
            e.gas_internal,
            e.coupling_work,
            work,
        ]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
        (e.total() - work, scale)
    }
    fn sph_list_builds(&self) -> u64 {
        self.gas.sph_list_builds()
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>> View
    for CoupledSim<T, D, M, K>
where
    Dim<D>: DimOps<D>,
{
    super::delegate_view!();
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>, K: Kernel<T, D>> Simulation
    for CoupledSim<T, D, M, K>
where
    Dim<D>: DimOps<D>,
{
    fn info(&self) -> &RunInfo {
        &self.info
    }
    fn is_static(&self) -> bool {
        false
    }
    fn stable_dt(&mut self) -> Result<Vec<(&'static str, f64)>, RunError> {
        // The gas's vote (its fixed step when the scene gives one, as for a gas alone).
        let gas = super::gas::gas_vote(self.solver.gas_mut())?;
        // The solid's vote, found once (as for a solid alone), and only once it could set the
        // step: 2/ω_max ≥ 2/√λ̄ = stable_time_step / 0.9, so with the CFL number c the vote
        // is at least c × stable_time_step / 0.9.
        if self.vote.is_none() {
            let scene = self.pd_meta.scene();
            // The conservative estimate needs no eigenvalue solve: take it at once.
            if scene.solver.stable_step() == sm::StableStep::Conservative {
                self.vote = Some(super::pd::solid_vote(self.solver.pd(), scene)?);
            }
        }
        if self.vote.is_none() {
            let scene = self.pd_meta.scene();
            let floor = *self.vote_floor.get_or_insert_with(|| {
                scene.time.dt.is_none().then(|| {
                    scene.time.cfl.unwrap_or(0.9) * self.solver.pd().stable_time_step().to_f64()
                        / 0.9
                })
            });
            if let Some(floor) = floor
                && gas < floor
            {
                let names = ["peridynamics (bound)", "peridynamics (bound) + contact"];
                return self.votes(names, floor, gas);
            }
            // Made now, at the current state (at t = 0 for a run whose gas starts above the
            // bound). Past t = 0 the solid may be plastic, damaged and in contact, where the
            // estimate may not converge: then the bound, which is a stable step, stands in.
            self.vote = Some(match (floor, self.solver.time() > 0.0) {
                (Some(floor), true) => {
                    eprintln!(
                        "pdsph: the gas's step reached the solid's bound at t = {:e} s: \
                         estimating the solid's stable step at this state",
                        self.solver.time()
                    );
                    super::pd::solid_vote(self.solver.pd(), scene).unwrap_or_else(|e| {
                        eprintln!(
                            "pdsph: warning: the estimate failed ({e}); the solid's bound \
                             {floor:e} s stands in"
                        );
                        floor
                    })
                }
                _ => super::pd::solid_vote(self.solver.pd(), scene)?,
            });
        }
        let vote = self.vote.expect("found above");
        self.votes(["peridynamics", "peridynamics + contact"], vote, gas)
    }
    fn step(&mut self, dt: f64) -> Result<(), RunError> {
        let t_mid = self.solver.time() + 0.5 * dt;
        let added = self.control_pressure(t_mid);
        if let Some(c) = &mut self.control {
            c.work += added;
        }
        let time = self.solver.time();
        self.solver.step(dt).map_err(|e| match e {
            coupling::CouplingError::Pd(e) => super::pd::solid_failure(e, time),
            e => RunError::Solver(e.to_string()),
        })?;
        self.last_dt = dt;
        Ok(())
    }
    fn solve_static(
        &mut self,
        _end_time: f64,
        _observe: &mut dyn FnMut(&dyn View) -> Result<(), RunError>,
    ) -> Result<(), RunError> {
        Err(RunError::Unsupported(
            "static solvers for coupled scenes".into(),
        ))
    }
    fn save(&self, out: &mut Vec<u8>) {
        // The driver's own choices first, so that a restarted run takes the very steps of the
        // interrupted one: the solid's vote and its bound (each `None` until found), the last
        // step and the pressure control's work.
        let work = self.control.as_ref().map_or(0.0, |c| c.work);
        ((self.vote, self.vote_floor), (self.last_dt, work)).save(out);
        self.solver.save_state(out);
    }
    fn restore(&mut self, input: &mut &[u8]) -> Result<(), RunError> {
        let err = |e: String| RunError::Output(format!("checkpoint: {e}"));
        let ((vote, vote_floor), (last_dt, work)) =
            <((Option<f64>, Option<Option<f64>>), (f64, f64))>::load(input)
                .map_err(|e| err(e.to_string()))?;
        self.solver
            .restore_state(input)
            .map_err(|e| err(e.to_string()))?;
        (self.vote, self.vote_floor, self.last_dt) = (vote, vote_floor, last_dt);
        if let Some(c) = &mut self.control {
            c.work = work;
        }
        Ok(())
    }
}
