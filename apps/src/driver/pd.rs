//! The peridynamic stage of the driver: a [`PdSolver`] built from the scene by
//! [`crate::pd_build::run_pd`], behind the type-independent [`Simulation`] interface.

use super::{NonFinite, RunError, RunInfo, Simulation, View, pad};
use crate::pd_build::{BuildError, PdCase, PdJob, adr_options, quasi_static_options, run_pd};
use constitutive::ConstitutiveModel;
use nalgebra::{SMatrix, SVector};
use neighbors::{Dim, DimOps, Real};
use pd_core::PdSolver;
use pdsph_io::scene::model::{self as sm, Field, Quantity};
use pdsph_io::scene::{Case, Pipeline, Scene};
use pdsph_io::vtk::Frame;

/// Builds the peridynamic simulation of a scene with solids only.
pub(super) fn build<T: Real, const D: usize>(
    scene: &Scene,
    case: &Case,
) -> Result<Box<dyn Simulation>, BuildError>
where
    Dim<D>: DimOps<D>,
{
    run_pd::<T, D, _>(scene, case, SimJob)
}

struct SimJob;

impl<T: Real, const D: usize> PdJob<T, D> for SimJob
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
        let info = RunInfo {
            stages: Pipeline::of(s).labels(),
            precision: T::NAME,
            dimension: D,
            pd_particles: solver.body().len(),
            bond_entries: solver.bonds().len(),
            material_model: solver.model().name(),
            gas_particles: 0,
            gas_model: "none".into(),
        };
        Ok(Box::new(PdSim {
            solver,
            meta: Meta::of(case),
            info,
            static_steps: 0,
            vote: None,
        }))
    }
}

/// What the views need besides the solver.
pub(super) struct Meta {
    scene: sm::SceneFile,
    sets: std::collections::HashMap<String, Vec<u32>>,
    body_of: Vec<u32>,
    /// The fragment sizes of the last state asked for, keyed by (steps, iteration, time bits):
    /// `fragment_count` and `fragment_sizes` of one series row share one union–find.
    fragments: std::sync::Mutex<Option<(StateKey, Vec<u32>)>>,
}

/// A state of the solid for caching what is computed from it: (steps, ADR iteration, time bits).
type StateKey = (u64, u64, u64);

impl Meta {
    /// The scene of the case.
    pub(super) fn scene(&self) -> &sm::SceneFile {
        &self.scene
    }

    /// The views' data of a built case.
    pub(super) fn of<T: Real, const D: usize>(case: &PdCase<T, D>) -> Self {
        Self {
            scene: case.scene.clone(),
            sets: case.sets.clone(),
            body_of: case
                .index
                .iter()
                .map(|&i| case.particles.body[i as usize])
                .collect(),
            fragments: std::sync::Mutex::new(None),
        }
    }
}

struct PdSim<T: Real, const D: usize, M: ConstitutiveModel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    solver: PdSolver<T, D, M>,
    meta: Meta,
    info: RunInfo,
    /// Steps of the static solve done (ADR iterations or load increments; 0 before it).
    static_steps: u64,
    /// The stable-step vote, found once (the body's stiffness hardly changes at the strains a
    /// solid survives; a run that compresses strongly should give a fixed, smaller Δt).
    vote: Option<f64>,
}

/// The solid's stable-step vote: the scene's fixed Δt checked against the body's stable step as
/// `unstable_dt` says, or the CFL fraction (default 0.9) of the critical step: 2/ω_max from the
/// Krylov–Schur estimate, or the conservative stiffness bound when `stable_step =
/// "conservative"`. Costly (an eigenvalue estimate): callers find it once.
pub(super) fn solid_vote<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    solver: &PdSolver<T, D, M>,
    scene: &sm::SceneFile,
) -> Result<f64, RunError>
where
    Dim<D>: DimOps<D>,
{
    Ok(match (scene.time.dt, scene.time.cfl) {
        (Some(dt), _) => {
            let policy = match &scene.solver {
                sm::Solver::Explicit(e) => e.unstable_dt,
                _ => sm::UnstableDt::Error,
            };
            match (solver.check_time_step(T::c(dt)), policy) {
                (Ok(_), _) => {}
                (Err(e), sm::UnstableDt::Error) => return Err(e.into()),
                (Err(e), sm::UnstableDt::Warn) => eprintln!("pdsph: warning: {e}"),
            }
            dt
        }
        (None, cfl) => {
            let critical = match scene.solver.stable_step() {
                sm::StableStep::Eigenvalue => solver.largest_eigenvalue(1e-6)?.critical_time_step,
                sm::StableStep::Conservative => solver.conservative_critical_step(),
            };
            cfl.unwrap_or(0.9) * critical
        }
    })
}

/// The solid's vote `solid` (its own stiffness, found once) with its contact springs added:
/// combined with the springs' critical step at the last force evaluation
/// ([`pd_core::combined_critical_step`]), the springs' step scaled by the CFL number as the
/// solid's own is (the combination is linear in that scale). Unchanged without unbonded
/// candidate pairs. A scene's fixed Δt stands, checked against 0.9 × the springs' critical
/// step alone (not combined with the solid's, whose critical step a fixed-Δt run does not
/// keep): an unstable-time-step error under `unstable_dt = "error"`, raised by the step in
/// which the springs' step falls below it (the driver writes the last frame with it); under
/// `"warn"` it stands unchecked and unwarned.
fn with_contact<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    solver: &PdSolver<T, D, M>,
    scene: &sm::SceneFile,
    solid: f64,
) -> Result<f64, RunError>
where
    Dim<D>: DimOps<D>,
{
    let springs = solver.contact_critical_step();
    if springs == f64::INFINITY {
        return Ok(solid);
    }
    match (scene.time.dt, scene.time.cfl) {
        (Some(dt), _) => {
            let policy = match &scene.solver {
                sm::Solver::Explicit(e) => e.unstable_dt,
                _ => sm::UnstableDt::Error,
            };
            let stable = 0.9 * springs;
            if dt > stable && policy == sm::UnstableDt::Error {
                return Err(pd_core::PdError::UnstableTimeStep {
                    dt,
                    stable,
                    how: "0.9 × 2/√λ_c, λ_c the contact springs' Gershgorin bound",
                }
                .into());
            }
            Ok(solid)
        }
        (None, cfl) => Ok(pd_core::combined_critical_step(
            solid,
            cfl.unwrap_or(0.9) * springs,
        )),
    }
}

/// The contact's travel vote for a step `dt` chosen from every other vote: where `dt` is
/// above the stiffest single contact pair's critical step (CFL-scaled), a pair that comes
/// into contact uncounted could be unstable, so the step is held to the travel in which no
/// particle moves more than r_c/4 (`None` otherwise, without contact and for a fixed Δt). See
/// [`PdSolver::contact_critical_step`].
fn contact_travel<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    solver: &PdSolver<T, D, M>,
    scene: &sm::SceneFile,
    dt: f64,
) -> Option<(&'static str, f64)>
where
    Dim<D>: DimOps<D>,
{
    let cfl = match (scene.time.dt, scene.time.cfl) {
        (Some(_), _) => return None,
        (None, cfl) => cfl.unwrap_or(0.9),
    };
    solver.contact()?;
    (dt > cfl * solver.contact_pair_critical_step())
        .then(|| ("contact travel", solver.contact_travel_step()))
}

/// The votes of the solid (`solid`, named `names[0]`), of the solid with its contact springs
/// (`names[1]`), the `others` (the gas's), and, where it applies, the contact's travel for the
/// step all of these allow.
pub(super) fn solid_votes<T: Real, const D: usize, M: ConstitutiveModel<T, D>>(
    solver: &PdSolver<T, D, M>,
    scene: &sm::SceneFile,
    names: [&'static str; 2],
    solid: f64,
    others: &[(&'static str, f64)],
) -> Result<Vec<(&'static str, f64)>, RunError>
where
    Dim<D>: DimOps<D>,
{
    let with = with_contact(solver, scene, solid)?;
    let mut votes = vec![(names[0], solid), (names[1], with)];
    votes.extend_from_slice(others);
    let dt = votes.iter().map(|v| v.1).fold(f64::INFINITY, f64::min);
    votes.extend(contact_travel(solver, scene, dt));
    Ok(votes)
}

/// A failed explicit step of the solid at `time` as the driver reports it: a particle turned
/// inside out (det F ≤ 0) is how an instability often shows first in a solid, so a blow-up.
pub(super) fn solid_failure(e: pd_core::PdError, time: f64) -> RunError {
    match e {
        pd_core::PdError::Material {
            particle,
            step,
            source,
        } => RunError::BlowUp {
            step,
            time,
            what: format!("material update of particle {particle} failed: {source}"),
        },
        e => e.into(),
    }
}

/// A read-only view of the solver; `displacement` overrides the solver's (ADR trial states).
pub(super) struct PdView<'a, T: Real, const D: usize, M: ConstitutiveModel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    pub solver: &'a PdSolver<T, D, M>,
    pub meta: &'a Meta,
    pub displacement: Option<&'a [SVector<T, D>]>,
    /// ADR pseudo-steps so far (reported as the step count while relaxing).
    pub iteration: Option<u64>,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdView<'_, T, D, M>
where
    Dim<D>: DimOps<D>,
{
    /// The sizes of the body's fragments ([`pd_core::Fragments`]), found once per state.
    fn fragment_sizes(&self) -> Vec<u32> {
        let s = self.solver;
        let key = (s.steps(), self.iteration.unwrap_or(0), s.time().to_bits());
        let mut cache = self
            .meta
            .fragments
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        match &*cache {
            Some((k, sizes)) if *k == key => sizes.clone(),
            _ => {
                let sizes = s.bonds().fragments().sizes;
                *cache = Some((key, sizes.clone()));
                sizes
            }
        }
    }

    fn u(&self) -> &[SVector<T, D>] {
        self.displacement
            .unwrap_or(&self.solver.displacement()[..self.solver.body().len()])
    }

    fn stress_dd(&self, a: usize) -> SMatrix<T, D, D> {
        let s = self.solver.stress(a);
        SMatrix::<T, D, D>::from_fn(|i, j| s[(i, j)])
    }

    fn density(&self, a: usize) -> T {
        let f = SMatrix::<T, D, D>::identity() + self.solver.displacement_gradient()[a];
        self.solver.body().density[a] / Dim::<D>::det(&f)
    }

    fn scalar(&self, field: Field) -> Result<Vec<T>, RunError> {
        let s = self.solver;
        let n = s.body().len();
        let b = s.body();
        Ok(match field {
            Field::Pressure => (0..n).map(|a| -s.stress(a).trace() / T::c(3.0)).collect(),
            Field::Density => (0..n).map(|a| self.density(a)).collect(),
            Field::Damage => (0..n).map(|a| s.bonds().damage(a)).collect(),
            Field::PlasticStrain => s
                .states()
                .iter()
                .map(|st| s.model().plastic_strain(st))
                .collect(),
            Field::Volume => b.volume.clone(),
            Field::Mass => b
                .volume
                .iter()
                .zip(&b.density)
                .map(|(v, r)| *v * *r)
                .collect(),
            Field::Kind => vec![T::zero(); n],
            Field::Body => self
                .meta
                .body_of
                .iter()
                .map(|&k| T::count(k as usize))
                .collect(),
            Field::Radius => b.horizon.clone(),
            Field::InternalEnergy | Field::BurnFraction => {
                return Err(RunError::Unsupported(format!(
                    "output field {:?} for peridynamic particles (a gas field)",
                    field.name()
                )));
            }
            Field::Displacement | Field::Velocity | Field::Acceleration | Field::Stress => {
                unreachable!("not a scalar")
            }
        })
    }

    fn vector(&self, field: Field) -> Option<&[SVector<T, D>]> {
        let n = self.solver.body().len();
        match field {
            Field::Displacement => Some(self.u()),
            Field::Velocity => Some(&self.solver.velocity()[..n]),
            Field::Acceleration => Some(&self.solver.acceleration()[..n]),
            _ => None,
        }
    }

    /// The particles of body `name`, the geometry of an axis through `point` along `axis`
    /// within `radius` of it, and the highest reference position along the axis of those
    /// within the radius, for the axis probes below; `key` names the quantity in errors.
    fn axis_probe(
        &self,
        key: &str,
        name: &str,
        (point, axis, radius): (&[f64], &[f64], f64),
    ) -> Result<(Vec<usize>, AxisProbe<D>, f64), RunError> {
        let k = self.meta.scene.bodies.position(name);
        let mine: Vec<usize> = (0..self.len())
            .filter(|&a| Some(self.meta.body_of[a] as usize) == k)
            .collect();
        if mine.is_empty() {
            return Err(RunError::Output(format!(
                "{key}.body: {name:?} is not a peridynamic body of this run"
            )));
        }
        let probe = AxisProbe {
            origin: SVector::from_fn(|c, _| point[c]),
            axis: SVector::<f64, D>::from_fn(|c, _| axis[c]).normalize(),
            r2: radius * radius,
        };
        let reference = &self.solver.body().reference;
        let start = probe.top(mine.iter().map(|&a| reference[a]));
        if start == f64::NEG_INFINITY {
            return Err(RunError::Output(format!(
                "{key}.axis_radius: no particle of {name:?} lies within {radius} m of the axis \
                 (widen it to at least half a lattice spacing)"
            )));
        }
        Ok((mine, probe, start))
    }

    /// The rise of the ejecta front on an axis (the bubble's leading particle; `surface_rise`
    /// below follows the surface layer as material): the highest current position
    /// along the axis of the body's particles now within `axis_radius` of it, less the highest
    /// reference position of those within `axis_radius` of it at the start. The top layer's
    /// particles sit half a spacing below the surface they represent, so the rise, not their
    /// height over `surface_point`, is what reads zero at t = 0 at every resolution and so
    /// compares across resolutions. `surface_point` places the axis. Particles that have lost
    /// every bond (eroded, or fully damaged: dust) are not part of the bubble and do not
    /// count, unless `include_unbonded` says they do; fragments of two or more particles
    /// always do. With `surface_depth`, only particles that started within that depth of the
    /// top (on the axis) count: the surface layer's leading particle.
    fn ejecta_height(&self, h: &sm::EjectaHeight) -> Result<f64, RunError> {
        let key = "output.series.quantities.ejecta_height";
        let geometry = (&h.surface_point[..], &h.axis[..], h.axis_radius);
        let (mine, probe, start) = self.axis_probe(key, &h.body, geometry)?;
        let bonds = self.solver.bonds();
        let reference = &self.solver.body().reference;
        let u = self.u();
        // Those that form the front: with a bond left (unless unbonded ones count too), and
        // within `surface_depth` of the top in the reference configuration if it is given.
        let skin = |a: usize| {
            h.surface_depth
                .is_none_or(|depth| probe.along(&reference[a]) >= start - depth)
        };
        let now = probe.top(
            mine.iter()
                .filter(|&&a| (h.include_unbonded || bonds.damage(a) < T::one()) && skin(a))
                .map(|&a| reference[a] + u[a]),
        );
        if now == f64::NEG_INFINITY {
            return Err(RunError::Output(format!(
                "{key}.axis_radius: no particle of {:?} lies within {} m of the axis any more \
                 (the front has left it; widen it)",
                h.body, h.axis_radius
            )));
        }
        Ok(now - start)
    }

    /// The rise of a surface on an axis followed as material (`surface_rise`): the
    /// volume-weighted mean of u · axis over the particles whose reference positions lie
    /// within `axis_radius` of the axis and within `surface_depth` below the highest of them,
    /// bonded or not. The same particles at every time, so it reads zero at t = 0 and does
    /// not jump when a particle leaves or enters a window.
    fn surface_rise(&self, h: &sm::SurfaceRise) -> Result<f64, RunError> {
        let key = "output.series.quantities.surface_rise";
        let geometry = (&h.surface_point[..], &h.axis[..], h.axis_radius);
        let (mine, probe, start) = self.axis_probe(key, &h.body, geometry)?;
        let body = self.solver.body();
        Ok(probe.material_rise(
            &mine,
            &body.reference,
            &body.volume,
            self.u(),
            start - h.surface_depth,
        ))
    }

    fn set(&self, key: &str) -> Result<&[u32], RunError> {
        self.meta
            .sets
            .get(key)
            .map(|v| v.as_slice())
            .ok_or_else(|| RunError::Output(format!("no particle set {key}")))
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> View for PdView<'_, T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn dimension(&self) -> usize {
        D
    }
    fn time(&self) -> f64 {
        self.solver.time()
    }
    fn steps(&self) -> u64 {
        self.iteration.unwrap_or(self.solver.steps())
    }
    fn len(&self) -> usize {
        self.solver.body().len()
    }
    fn reference(&self) -> Vec<[f64; 3]> {
        self.solver.body().reference.iter().map(pad).collect()
    }
    fn frame(&self, fields: &[Field]) -> Result<Frame, RunError> {
        let x: Vec<SVector<T, D>> = self
            .solver
            .body()
            .reference
            .iter()
            .zip(self.u())
            .map(|(x, u)| x + u)
            .collect();
        let mut frame = Frame::new(self.time(), self.steps(), &x);
        let out = |e: pdsph_io::vtk::VtkError| RunError::Output(e.to_string());
        for &f in fields {
            if let Some(v) = self.vector(f) {
                frame.vector(f.name(), v).map_err(out)?;
            } else if f == Field::Stress {
                let s: Vec<SMatrix<T, D, D>> = (0..self.len()).map(|a| self.stress_dd(a)).collect();
                frame.tensor(f.name(), &s).map_err(out)?;
            } else {
                frame.scalar(f.name(), &self.scalar(f)?).map_err(out)?;
            }
        }
        Ok(frame)
    }
    fn field(&self, field: Field) -> Result<Vec<f64>, RunError> {
        if let Some(v) = self.vector(field) {
            return Ok(super::flatten(v));
        }
        if field == Field::Stress {
            return Ok((0..self.len())
                .flat_map(|a| {
                    self.stress_dd(a)
                        .iter()
                        .map(|c| c.to_f64())
                        .collect::<Vec<_>>()
                })
                .collect());
        }
        Ok(self.scalar(field)?.iter().map(|v| v.to_f64()).collect())
    }
    fn quantity(&self, q: &Quantity) -> Result<Vec<f64>, RunError> {
        let s = self.solver;
        let e = s.energies();
        let n = s.body().len();
        Ok(match q {
            Quantity::KineticEnergy => vec![e.kinetic],
            Quantity::StrainEnergy => vec![e.strain()],
            Quantity::PlasticDissipation => vec![e.plastic_dissipation],
            Quantity::ViscousDissipation => vec![e.viscous_dissipation],
            Quantity::StabilisationEnergy => vec![e.stabilization],
            Quantity::DampingDissipation => vec![e.damping_dissipation],
            Quantity::WallDissipation => vec![e.wall_dissipation],
            Quantity::ContactEnergy => vec![e.contact],
            Quantity::ExternalWork => vec![e.external_work + e.constraint_work],
            Quantity::EnergyBalance => vec![e.balance()],
            Quantity::LinearMomentum => s.momentum().iter().copied().collect(),
            Quantity::MaxSpeed => vec![
                s.velocity()[..n]
                    .iter()
                    .map(|v| v.norm().to_f64())
                    .fold(0.0, f64::max),
            ],
            Quantity::SolidMeanStress => {
                let b = s.body();
                let (mut num, mut den) = (0.0, 0.0);
                for a in 0..n {
                    let v = b.volume[a].to_f64();
                    num += v * s.stress(a).trace().to_f64() / 3.0;
                    den += v;
                }
                vec![num / den]
            }
            Quantity::MaxDamage => vec![
                (0..n)
                    .map(|a| s.bonds().damage(a).to_f64())
                    .fold(0.0, f64::max),
            ],
            Quantity::ReactionForce(r) => {
                let set = self.set(&format!("boundaries.{}", r.boundary))?;
                s.reaction_force(set).iter().copied().collect()
            }
            Quantity::MeanDisplacement(md) => {
                let set = self.set(&md.set)?;
                let u = self.u();
                let mut sum = [0.0f64; D];
                for &a in set {
                    for (k, c) in sum.iter_mut().enumerate() {
                        *c += u[a as usize][k].to_f64();
                    }
                }
                let count = set.len().max(1) as f64;
                sum.iter().map(|c| c / count).collect()
            }
            Quantity::InternalEnergy
            | Quantity::ChemicalEnergy
            | Quantity::GasMeanPressure
            | Quantity::FlooredParticles
            | Quantity::FrontRadius(_) => {
                return Err(RunError::Unsupported(format!(
                    "series quantity {:?} in a scene without a gas",
                    q.name()
                )));
            }
            Quantity::FragmentCount => vec![self.fragment_sizes().len() as f64],
            Quantity::FragmentSizes => {
                sm::fragment_size_row(self.fragment_sizes().iter().map(|&n| n as u64))
            }
            Quantity::EjectaHeight(h) => vec![self.ejecta_height(h)?],
            Quantity::SurfaceRise(h) => vec![self.surface_rise(h)?],
            Quantity::MinPairDistance if s.contact().is_some() => {
                vec![s.min_contact_distance()]
            }
            Quantity::TimeStep | Quantity::MinPairDistance => {
                return Err(RunError::Unsupported(format!(
                    "series quantity {:?} for peridynamic runs",
                    q.name()
                )));
            }
        })
    }
    fn non_finite(&self) -> Option<NonFinite> {
        let n = self.len();
        let check = |name: &'static str, v: &[SVector<T, D>]| {
            v.iter().enumerate().find_map(|(a, x)| {
                x.iter().find(|c| !c.is_finite()).map(|c| NonFinite {
                    field: name,
                    particle: a,
                    value: c.to_f64(),
                })
            })
        };
        check("displacement", self.u())
            .or_else(|| check("velocity", &self.solver.velocity()[..n]))
            .or_else(|| check("acceleration", &self.solver.acceleration()[..n]))
    }
    fn energy_balance(&self) -> (f64, f64) {
        let e = self.solver.energies();
        let scale = [
            e.kinetic,
            e.internal_work,
            e.external_work,
            e.constraint_work,
            e.viscous_dissipation,
            e.stabilization,
        ]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
        (e.balance(), scale)
    }
    fn sph_list_builds(&self) -> u64 {
        0
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSim<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn view(&self) -> PdView<'_, T, D, M> {
        PdView {
            solver: &self.solver,
            meta: &self.meta,
            displacement: None,
            iteration: (self.static_steps > 0).then_some(self.static_steps),
        }
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> View for PdSim<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    super::delegate_view!();
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> Simulation for PdSim<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn info(&self) -> &RunInfo {
        &self.info
    }
    fn is_static(&self) -> bool {
        !matches!(self.meta.scene.solver, sm::Solver::Explicit(_))
    }
    fn stable_dt(&mut self) -> Result<Vec<(&'static str, f64)>, RunError> {
        let vote = match self.vote {
            Some(v) => v,
            None => solid_vote(&self.solver, &self.meta.scene)?,
        };
        self.vote = Some(vote);
        let names = ["peridynamics", "peridynamics + contact"];
        solid_votes(&self.solver, &self.meta.scene, names, vote, &[])
    }
    fn step(&mut self, dt: f64) -> Result<(), RunError> {
        let time = self.solver.time();
        self.solver
            .step(T::c(dt))
            .map_err(|e| solid_failure(e, time))
    }
    fn solve_static(
        &mut self,
        end_time: f64,
        observe: &mut dyn FnMut(&dyn View) -> Result<(), RunError>,
    ) -> Result<(), RunError> {
        let meta = &self.meta;
        let mut failure: Option<RunError> = None;
        let mut call = |v: &dyn View, failure: &mut Option<RunError>| {
            if failure.is_none()
                && let Err(e) = observe(v)
            {
                *failure = Some(e);
            }
        };
        match &meta.scene.solver {
            sm::Solver::DynamicRelaxation(o) => {
                let opts = adr_options(o);
                let r = self.solver.solve_adr(&opts, end_time, |p| {
                    let v = PdView {
                        solver: p.solver,
                        meta,
                        displacement: Some(p.displacement),
                        iteration: Some(p.iteration as u64),
                    };
                    call(&v, &mut failure);
                });
                // The observer's failure (a NaN found by the guard) explains a solver error
                // that follows it.
                if let Some(f) = failure {
                    return Err(f);
                }
                self.static_steps = r?.iterations as u64;
            }
            sm::Solver::QuasiStatic(o) => {
                let opts = quasi_static_options(o);
                // The committed load steps (increments and their cutback halves) count as
                // the steps of a Newton–Krylov solve.
                let mut increment = 0u64;
                let r = self.solver.solve_quasi_static(&opts, end_time, |s| {
                    increment += 1;
                    let v = PdView {
                        solver: s,
                        meta,
                        displacement: None,
                        iteration: Some(increment),
                    };
                    call(&v, &mut failure);
                });
                if let Some(f) = failure {
                    return Err(f);
                }
                let r = r?;
                if let Some(t) = r.relaxed_from {
                    eprintln!(
                        "pdsph: Newton failed at t = {t} s after {} cutbacks (past a limit \
                         load?); {} load steps relaxed by dynamic relaxation from there \
                         ({} pseudo-steps)",
                        r.cutbacks, r.relaxed_steps, r.relaxation_iterations
                    );
                }
                self.static_steps = increment;
            }
            sm::Solver::Explicit(_) => {
                return Err(RunError::Solver("solve_static on an explicit scene".into()));
            }
        }
        Ok(())
    }
    fn save(&self, out: &mut Vec<u8>) {
        // The stable-step vote first (NaN: not yet found), so that a restarted run takes the
        // very steps of the interrupted one.
        out.extend_from_slice(&self.vote.unwrap_or(f64::NAN).to_bits().to_le_bytes());
        self.solver.save_state(out);
    }
    fn restore(&mut self, input: &mut &[u8]) -> Result<(), RunError> {
        let Some((head, rest)) = input.split_first_chunk::<8>() else {
            return Err(RunError::Output("checkpoint truncated".into()));
        };
        let vote = f64::from_bits(u64::from_le_bytes(*head));
        *input = rest;
        self.vote = (!vote.is_nan()).then_some(vote);
        Ok(self.solver.restore_state(input)?)
    }
}

/// An axis through `origin` along the unit vector `axis`, and the squared radius about it
/// within which particles count (the `ejecta_height` and `surface_rise` probes).
struct AxisProbe<const D: usize> {
    origin: SVector<f64, D>,
    axis: SVector<f64, D>,
    r2: f64,
}

impl<const D: usize> AxisProbe<D> {
    /// Position along the axis.
    fn along<T: Real>(&self, x: &SVector<T, D>) -> f64 {
        (x.map(|c| c.to_f64()) - self.origin).dot(&self.axis)
    }
    /// Whether within the radius of the axis.
    fn within<T: Real>(&self, x: &SVector<T, D>) -> bool {
        let rel = x.map(|c| c.to_f64()) - self.origin;
        let along = rel.dot(&self.axis);
        rel.norm_squared() - along * along <= self.r2
    }
    /// The highest position along the axis of the points within the radius (−∞ for none).
    fn top<T: Real>(&self, points: impl Iterator<Item = SVector<T, D>>) -> f64 {
        points
            .filter(|x| self.within(x))
            .map(|x| self.along(&x))
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// `surface_rise`'s value: Σ V u · axis / Σ V over the particles of `mine` whose
    /// *reference* positions lie within the radius and at or above `floor` along the axis.
    fn material_rise<T: Real>(
        &self,
        mine: &[usize],
        reference: &[SVector<T, D>],
        volume: &[T],
        u: &[SVector<T, D>],
        floor: f64,
    ) -> f64 {
        let (mut vu, mut v) = (0.0, 0.0);
        for &a in mine {
            if self.within(&reference[a]) && self.along(&reference[a]) >= floor {
                let dv = volume[a].to_f64();
                vu += dv * u[a].map(|c| c.to_f64()).dot(&self.axis);
                v += dv;
            }
        }
        vu / v
    }
}

#[cfg(test)]
mod tests {
    use super::AxisProbe;
    use nalgebra::Vector3;

    /// `surface_rise` selects by reference position and weights by volume: particles that
    /// moved into the window do not count and one that moved out does, and the mean is
    /// volume-weighted (a current-position selection or an unweighted mean gives another
    /// value here, computed below).
    #[test]
    fn the_material_rise_selects_by_reference_position_and_weights_by_volume() {
        let probe = AxisProbe::<3> {
            origin: Vector3::zeros(),
            axis: Vector3::z(),
            r2: 0.1 * 0.1,
        };
        let v = Vector3::new;
        // In the window at the start: 0 and 1 (different volumes), 2 (which then leaves it
        // sideways). 3 starts outside the radius and moves in; 4 starts below the floor.
        let reference = [
            v(0.0, 0.0, 1.0),
            v(0.05, 0.0, 0.95),
            v(0.0, 0.08, 0.98),
            v(0.3, 0.0, 1.0),
            v(0.0, 0.0, 0.5),
        ];
        let volume = [1.0, 3.0, 2.0, 5.0, 7.0];
        let u = [
            v(0.0, 0.0, 0.10),
            v(0.0, 0.0, 0.20),
            v(0.0, 0.5, 0.40),
            v(-0.3, 0.0, 0.80),
            v(0.0, 0.0, 0.90),
        ];
        let mine = [0, 1, 2, 3, 4];
        let rise = probe.material_rise(&mine, &reference, &volume, &u, 0.9);
        let expected = (1.0 * 0.10 + 3.0 * 0.20 + 2.0 * 0.40) / (1.0 + 3.0 + 2.0);
        assert!(
            (rise - expected).abs() <= 1e-15,
            "{rise} against {expected}"
        );
        // What the wrong rules would give, so that the test tells them apart.
        let unweighted = (0.10 + 0.20 + 0.40) / 3.0;
        let current: Vec<usize> = mine
            .iter()
            .copied()
            .filter(|&a| {
                let x = reference[a] + u[a];
                probe.within(&x) && probe.along(&x) >= 0.9
            })
            .collect();
        assert_eq!(
            current,
            [0, 1, 3, 4],
            "the displaced particles change windows"
        );
        assert!((unweighted - expected).abs() > 0.01);
        // Only particles of `mine` count.
        let partial = probe.material_rise(&[1, 3], &reference, &volume, &u, 0.9);
        assert!((partial - 0.20).abs() <= 1e-15, "{partial}");
    }
}
