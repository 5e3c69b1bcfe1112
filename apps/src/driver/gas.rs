//! The SPH gas stage of the driver: the scene's gas bodies as one [`GasSolver`].
//!
//! Mapping from the scene (choices stated in `docs/scene-format.md` too):
//! - every gas body must use the same material and kernel (one EOS per run for now);
//! - mass m = ρ V with V the generated volume (divided by the kernel's lattice sum with
//!   summation density, so that it starts at ρ); h = `smoothing_length_ratio` × Δ; with
//!   `sph.variable_smoothing_length` the smoothing length follows h = η (m/ρ)^(1/D) with
//!   η = `smoothing_length_ratio`, else it stays fixed;
//! - `initial.pressure` is turned into e through the EOS (ideal gas: e = p / ((γ − 1) ρ),
//!   JWL: e = (p − f(V)) / (ω ρ)); a JWL body starts at ρ₀ and e₀ = E₀/ρ₀ unless the scene
//!   gives others;
//! - `chemical_energy` is Σ m e₀ F with F the burn fraction (1 without a programmed burn): the
//!   programmed burn keeps the chemical energy in e from the start and releases it by scaling
//!   the pressure, so the energy balance is kinetic + internal with nothing subtracted;
//! - plane walls with axis-aligned normals become the solver's mirror walls, a periodic
//!   `[domain]` its periodic axes; cylinders are refused;
//! - `time.cfl` is the Courant number of the solver's step control; `time.dt` a fixed step.

use super::eos::AnyEos;
use super::{NonFinite, RunError, RunInfo, Simulation, View, pad};
use crate::pd_build::{BuildError, applies};
use nalgebra::SVector;
use neighbors::{Dim, DimOps, Real};
use pdsph_io::generate::{Particles, generate};
use pdsph_io::scene::model::{self as sm, Field, Quantity};
use pdsph_io::scene::{Case, Pipeline, Scene};
use pdsph_io::vtk::Frame;
use sph_core::gas::{
    Boundary, DensityForm, GasConfig, GasParticles, GasSolver, GradientForm, Initiation,
    ProgrammedBurn, SmoothingLength, TimeStepControl, Viscosity,
};
use sph_core::{CubicSpline, EquationOfState, Gaussian, IdealGas, Jwl, Kernel, WendlandC2};

/// Builds the gas simulation of a scene with gases only.
pub(super) fn build<T: Real, const D: usize>(
    scene: &Scene,
    case: &Case,
) -> Result<Box<dyn Simulation>, BuildError>
where
    Dim<D>: DimOps<D>,
{
    let s = &case.scene;
    let particles = generate::<T, D>(scene, case)?;
    let all: Vec<usize> = (0..particles.bodies.len()).collect();
    let parts = gas_parts(s, &particles, &all)?;
    if let Some(name) = &parts.pressure_control {
        return Err(BuildError::Unsupported(format!(
            "bodies.{name}.pressure_control without a solid (it drives a gas against one)"
        )));
    }
    let info = |gas_model: String, n: usize| RunInfo {
        stages: Pipeline::of(s).labels(),
        precision: T::NAME,
        dimension: D,
        pd_particles: 0,
        bond_entries: 0,
        material_model: "none",
        gas_particles: n,
        gas_model,
    };
    fn finish<T: Real, const D: usize, K: Kernel<T, D> + 'static>(
        kernel: K,
        parts: GasParts<T, D>,
        info: RunInfo,
    ) -> Result<Box<dyn Simulation>, BuildError>
    where
        Dim<D>: DimOps<D>,
    {
        let solver = parts.solver(kernel)?;
        Ok(Box::new(GasSim {
            solver,
            meta: parts.meta,
            info,
        }))
    }
    let n = parts.gas.len();
    let model = parts.model_name();
    match parts.kernel_kind {
        sm::KernelKind::CubicSpline => finish(CubicSpline, parts, info(model, n)),
        sm::KernelKind::WendlandC2 => finish(WendlandC2, parts, info(model, n)),
        sm::KernelKind::Gaussian => finish(Gaussian::default(), parts, info(model, n)),
    }
}

/// The gas bodies of a scene made ready for a [`GasSolver`]: particles, configuration, EOS,
/// programmed burn and what the views need.
pub(super) struct GasParts<T: Real, const D: usize> {
    pub gas: GasParticles<T, D>,
    pub cfg: GasConfig,
    pub burn: Option<ProgrammedBurn>,
    pub eos: AnyEos<T>,
    pub kernel_kind: sm::KernelKind,
    pub meta: GasMeta<T, D>,
    /// The body with a `pressure_control`, if any (all gas bodies share one configuration).
    pub pressure_control: Option<String>,
}

impl<T: Real, const D: usize> GasParts<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// `kernel + EOS`, as the run's banner names the gas model.
    pub fn model_name(&self) -> String {
        let k = match self.kernel_kind {
            sm::KernelKind::CubicSpline => "cubic_spline",
            sm::KernelKind::WendlandC2 => "wendland_c2",
            sm::KernelKind::Gaussian => "gaussian",
        };
        format!("{k} + {}", self.eos.name())
    }

    /// The solver, on a copy of the particles (the rest stays for the views).
    pub fn solver<K: Kernel<T, D>>(
        &self,
        kernel: K,
    ) -> Result<GasSolver<T, D, K, AnyEos<T>>, BuildError> {
        let gas = self.gas.clone();
        let cfg = self.cfg.clone();
        Ok(match &self.burn {
            Some(b) => GasSolver::with_burn(kernel, self.eos, gas, cfg, b.clone())?,
            None => GasSolver::new(kernel, self.eos, gas, cfg)?,
        })
    }
}

/// Prepares the gas bodies `gas_bodies` (indices among the scene's bodies and the generated
/// `particles`' body reports) of scene `s`.
pub(super) fn gas_parts<T: Real, const D: usize>(
    s: &sm::SceneFile,
    particles: &Particles<T, D>,
    gas_bodies: &[usize],
) -> Result<GasParts<T, D>, BuildError>
where
    Dim<D>: DimOps<D>,
{
    let unsupported = |w: String| BuildError::Unsupported(w);
    let all: Vec<(&str, &sm::Body)> = s.bodies.iter().collect();
    let bodies: Vec<(&str, &sm::Body)> = gas_bodies.iter().map(|&k| all[k]).collect();
    let first = bodies[0].1;
    if let Some((name, _)) = bodies.iter().find(|(_, b)| b.material != first.material) {
        return Err(unsupported(format!(
            "bodies.{name}: gas bodies of different materials in one run (one EOS per run)"
        )));
    }
    let kernel_kind = first.kernel.unwrap_or(sm::KernelKind::CubicSpline);
    if let Some((name, _)) = bodies
        .iter()
        .find(|(_, b)| b.kernel.unwrap_or(sm::KernelKind::CubicSpline) != kernel_kind)
    {
        return Err(unsupported(format!(
            "bodies.{name}: gas bodies with different kernels"
        )));
    }
    // One solver configuration for all gas bodies: the settings that configure it must agree.
    if let Some((name, _)) = bodies.iter().find(|(_, b)| {
        b.smoothing_length_ratio != first.smoothing_length_ratio
            || b.sph.density != first.sph.density
            || b.sph.kernel_correction != first.sph.kernel_correction
            || b.sph.variable_smoothing_length != first.sph.variable_smoothing_length
            || b.sph.density_floor != first.sph.density_floor
            || format!("{:?}", b.detonation) != format!("{:?}", first.detonation)
            || format!("{:?}", b.pressure_control) != format!("{:?}", first.pressure_control)
    }) {
        return Err(unsupported(format!(
            "bodies.{name}: gas bodies with different smoothing_length_ratio, sph options, \
             detonation or pressure_control (one solver configuration per run)"
        )));
    }
    let pressure_control = first
        .pressure_control
        .as_ref()
        .map(|_| bodies[0].0.to_string());
    let material = s.materials.get(&first.material).expect("validated");
    let (eos, jwl) = match material {
        sm::Material::IdealGas(g) => (AnyEos::Ideal(IdealGas::<T>::new(g.gamma)?), None),
        sm::Material::Jwl(j) => {
            let p = super::eos::jwl_params(j);
            (AnyEos::Jwl(Jwl::<T>::new(p)?), Some(p))
        }
        _ => unreachable!("a gas body has a gas"),
    };

    // Particles, body by body, in generation order.
    let mut gas = GasParticles::<T, D>::default();
    let mut body_of = Vec::new();
    let mut spacing = f64::INFINITY;
    let ratio = first.smoothing_length_ratio.unwrap_or(1.5);
    for (j, &k) in gas_bodies.iter().enumerate() {
        let report = &particles.bodies[k];
        let body = bodies[j].1;
        let init = &body.initial;
        let rho = init.density.or(jwl.map(|p| p.rho0)).ok_or_else(|| {
            unsupported(format!(
                "bodies.{}.initial.density (required for an ideal gas)",
                bodies[j].0
            ))
        })?;
        let e = match (init.specific_internal_energy, init.pressure, &eos) {
            (Some(e), _, _) => e,
            (None, Some(p), _) => match material {
                sm::Material::IdealGas(m) => pdsph_io::scene::eos::ideal_gas_energy(m, rho, p),
                // JWL is linear in e: e = (p − f(V)) / (ω ρ).
                sm::Material::Jwl(m) => pdsph_io::scene::eos::jwl_energy(m, rho, p),
                _ => unreachable!("a gas body has a gas"),
            },
            (None, None, _) => match jwl {
                Some(p) => p.e0 / p.rho0,
                None => {
                    return Err(unsupported(format!(
                        "bodies.{}.initial: an ideal gas needs pressure or specific_internal_energy",
                        bodies[j].0
                    )));
                }
            },
        };
        let v0: SVector<T, D> = SVector::from_fn(|c, _| {
            T::c(
                init.velocity
                    .as_ref()
                    .and_then(|v| v.get(c).copied())
                    .unwrap_or(0.0),
            )
        });
        spacing = spacing.min(report.spacing);
        for i in report.range.clone() {
            let vol = particles.volume[i];
            gas.x.push(particles.position[i]);
            gas.v.push(v0);
            gas.m.push(vol * T::c(rho));
            gas.rho.push(T::c(rho));
            gas.e.push(T::c(e));
            gas.h.push(T::c(ratio * report.spacing));
            body_of.push(k as u32);
        }
    }

    // With summation density a lattice of spacing Δ and masses ρ Δ^D sums to ρ times the
    // kernel's lattice sum at h/Δ = η, not ρ: divide the masses by it so that the run starts at
    // the prescribed density (interior particles; free surfaces sum to less).
    if first.sph.density == sm::DensityUpdate::Summation {
        let q = match kernel_kind {
            sm::KernelKind::CubicSpline => Kernel::<T, D>::lattice_sum(&CubicSpline, ratio),
            sm::KernelKind::WendlandC2 => Kernel::<T, D>::lattice_sum(&WendlandC2, ratio),
            sm::KernelKind::Gaussian => Kernel::<T, D>::lattice_sum(&Gaussian::default(), ratio),
        };
        for m in &mut gas.m {
            *m /= T::c(q);
        }
    }

    // Configuration.
    let opts = &first.sph;
    let mut cfg = GasConfig {
        density: match opts.density {
            sm::DensityUpdate::Continuity => DensityForm::Continuity,
            sm::DensityUpdate::Summation => DensityForm::Summation,
        },
        gradient: if opts.kernel_correction {
            GradientForm::Corrected
        } else {
            GradientForm::Standard
        },
        smoothing: if opts.variable_smoothing_length {
            SmoothingLength::Adaptive { eta: ratio }
        } else {
            SmoothingLength::Fixed
        },
        viscosity: s.effects.artificial_viscosity.as_ref().map(|v| Viscosity {
            alpha: v.alpha,
            beta: v.beta,
            epsilon: v.epsilon,
        }),
        density_floor: opts.density_floor,
        time_step: TimeStepControl {
            cfl: s.time.cfl.unwrap_or(TimeStepControl::default().cfl),
            fixed: s.time.dt,
            ..TimeStepControl::default()
        },
        ..GasConfig::default()
    };
    if let Some(r) = s.numerics.min_rcond {
        cfg.rcond_min = r;
    }
    let mut boundaries = vec![Boundary::Free; D];
    for (name, w) in s.walls.iter() {
        // A wall listed for other bodies only (e.g. the solid of a coupled scene) is not the
        // gas's.
        if !bodies.iter().any(|(b, _)| applies(&w.bodies, b)) {
            continue;
        }
        let sm::WallShape::Plane { point, normal } = &w.shape else {
            return Err(unsupported(format!(
                "walls.{name}: cylindrical walls for gases"
            )));
        };
        if w.friction != 0.0 {
            return Err(unsupported(format!(
                "walls.{name}.friction = {}: a gas wall reflects without friction (expected 0)",
                w.friction
            )));
        }
        let nonzero: Vec<usize> = (0..D)
            .filter(|&k| normal.get(k).is_some_and(|v| *v != 0.0))
            .collect();
        if nonzero.len() != 1 {
            return Err(unsupported(format!(
                "walls.{name}: a gas wall not normal to an axis"
            )));
        }
        let k = nonzero[0];
        let (lo, hi) = match boundaries[k] {
            Boundary::Wall { lo, hi } => (lo, hi),
            _ => (None, None),
        };
        boundaries[k] = if normal[k] > 0.0 {
            Boundary::Wall {
                lo: Some(point[k]),
                hi,
            }
        } else {
            Boundary::Wall {
                lo,
                hi: Some(point[k]),
            }
        };
    }
    if let Some(dom) = &s.domain
        && let Some(per) = &dom.periodic
    {
        for k in 0..D {
            if per.get(k).copied().unwrap_or(false) {
                boundaries[k] = Boundary::Periodic {
                    lo: dom.min[k],
                    hi: dom.max[k],
                };
            }
        }
    }
    cfg.boundaries = boundaries;

    let burn = match &first.detonation {
        Some(sm::Detonation::ProgrammedBurn(b)) => {
            let Some(p) = jwl else {
                return Err(unsupported("a programmed burn of an ideal gas".into()));
            };
            Some(ProgrammedBurn {
                initiation: match &b.initiation {
                    sm::Initiation::Point { position } => Initiation::Point(position.clone()),
                    sm::Initiation::Plane { point, normal } => Initiation::Plane {
                        point: point.clone(),
                        normal: normal.clone(),
                    },
                },
                velocity: b.velocity,
                cj_relative_volume: p.chapman_jouguet().relative_volume,
                ramp_width: b.front_width_ratio * spacing,
            })
        }
        _ => None,
    };
    let meta = GasMeta {
        ideal: matches!(eos, AnyEos::Ideal(_)),
        e0: gas.e.iter().map(|e| e.to_f64()).collect(),
        x0: gas.x.clone(),
        body_of,
        scene: s.clone(),
        support: kernel_kind.support_factor(),
    };
    Ok(GasParts {
        gas,
        cfg,
        burn,
        eos,
        kernel_kind,
        meta,
        pressure_control,
    })
}

pub(super) struct GasMeta<T: Real, const D: usize> {
    x0: Vec<SVector<T, D>>,
    /// Initial specific internal energies (J/kg), for the chemical energy released.
    e0: Vec<f64>,
    /// Whether the EOS is the ideal gas (no chemical energy).
    ideal: bool,
    body_of: Vec<u32>,
    scene: sm::SceneFile,
    support: f64,
}

/// The gas's stable-step vote; a collapsing step (how a gas instability shows) is a blow-up.
pub(super) fn gas_vote<T: Real, const D: usize, K: Kernel<T, D>>(
    solver: &mut GasSolver<T, D, K, AnyEos<T>>,
) -> Result<f64, RunError>
where
    Dim<D>: DimOps<D>,
{
    match solver.next_dt() {
        Ok(dt) => Ok(dt),
        Err(e @ sph_core::SphError::TimeStepCollapse { .. }) => Err(RunError::BlowUp {
            step: solver.steps(),
            time: solver.time(),
            what: e.to_string(),
        }),
        Err(e) => Err(e.into()),
    }
}

struct GasSim<T: Real, const D: usize, K: Kernel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    solver: GasSolver<T, D, K, AnyEos<T>>,
    meta: GasMeta<T, D>,
    info: RunInfo,
}

/// A read-only view of a gas solver with what the outputs need.
pub(super) struct GasView<'a, T: Real, const D: usize, K: Kernel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    pub solver: &'a GasSolver<T, D, K, AnyEos<T>>,
    pub meta: &'a GasMeta<T, D>,
}

impl<T: Real, const D: usize, K: Kernel<T, D>> GasSim<T, D, K>
where
    Dim<D>: DimOps<D>,
{
    fn view(&self) -> GasView<'_, T, D, K> {
        GasView {
            solver: &self.solver,
            meta: &self.meta,
        }
    }
}

impl<T: Real, const D: usize, K: Kernel<T, D>> GasView<'_, T, D, K>
where
    Dim<D>: DimOps<D>,
{
    fn scalar(&self, field: Field) -> Result<Vec<T>, RunError> {
        let p = self.solver.particles();
        let n = p.len();
        Ok(match field {
            Field::Pressure => self.solver.pressure().to_vec(),
            Field::Density => p.rho.clone(),
            Field::InternalEnergy => p.e.clone(),
            Field::Volume => p.m.iter().zip(&p.rho).map(|(m, r)| *m / *r).collect(),
            Field::Mass => p.m.clone(),
            Field::Kind => vec![T::one(); n],
            Field::Body => self
                .meta
                .body_of
                .iter()
                .map(|&k| T::count(k as usize))
                .collect(),
            Field::Radius => p.h.iter().map(|h| *h * T::c(self.meta.support)).collect(),
            Field::BurnFraction => match self.solver.burn_fraction() {
                Some(f) => f.to_vec(),
                None => vec![T::one(); n],
            },
            Field::Damage | Field::PlasticStrain => vec![T::zero(); n],
            Field::Stress | Field::Acceleration => {
                return Err(RunError::Unsupported(format!(
                    "output field {:?} for gas particles",
                    field.name()
                )));
            }
            Field::Displacement | Field::Velocity => unreachable!("not a scalar"),
        })
    }

    fn vector(&self, field: Field) -> Option<Vec<SVector<T, D>>> {
        let p = self.solver.particles();
        match field {
            Field::Displacement => Some(
                p.x.iter()
                    .zip(&self.meta.x0)
                    .map(|(x, x0)| x - x0)
                    .collect(),
            ),
            Field::Velocity => Some(p.v.clone()),
            _ => None,
        }
    }
}

impl<T: Real, const D: usize, K: Kernel<T, D>> View for GasSim<T, D, K>
where
    Dim<D>: DimOps<D>,
{
    super::delegate_view!();
}

impl<T: Real, const D: usize, K: Kernel<T, D>> View for GasView<'_, T, D, K>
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
        self.solver.steps()
    }
    fn len(&self) -> usize {
        self.solver.particles().len()
    }
    fn reference(&self) -> Vec<[f64; 3]> {
        self.meta.x0.iter().map(pad).collect()
    }
    fn frame(&self, fields: &[Field]) -> Result<Frame, RunError> {
        let mut frame = Frame::new(self.time(), self.steps(), &self.solver.particles().x);
        let out = |e: pdsph_io::vtk::VtkError| RunError::Output(e.to_string());
        for &f in fields {
            if let Some(v) = self.vector(f) {
                frame.vector(f.name(), &v).map_err(out)?;
            } else {
                frame.scalar(f.name(), &self.scalar(f)?).map_err(out)?;
            }
        }
        Ok(frame)
    }
    fn field(&self, field: Field) -> Result<Vec<f64>, RunError> {
        if let Some(v) = self.vector(field) {
            return Ok(super::flatten(&v));
        }
        Ok(self.scalar(field)?.iter().map(|v| v.to_f64()).collect())
    }
    fn quantity(&self, q: &Quantity) -> Result<Vec<f64>, RunError> {
        let d = self.solver.diagnostics();
        let p = self.solver.particles();
        Ok(match q {
            Quantity::KineticEnergy => vec![d.kinetic],
            Quantity::InternalEnergy => vec![d.internal],
            Quantity::EnergyBalance => vec![d.total],
            Quantity::LinearMomentum => d.momentum.to_vec(),
            Quantity::MaxSpeed => vec![p.v.iter().map(|v| v.norm().to_f64()).fold(0.0, f64::max)],
            Quantity::TimeStep => vec![d.dt],
            Quantity::FlooredParticles => vec![d.floored as f64],
            // An ideal gas carries no chemical energy.
            Quantity::ChemicalEnergy if self.meta.ideal => vec![0.0],
            Quantity::ChemicalEnergy => {
                let f = self.solver.burn_fraction();
                vec![
                    (0..p.len())
                        .map(|i| {
                            let fi = f.map_or(1.0, |f| f[i].to_f64());
                            p.m[i].to_f64() * self.meta.e0[i] * fi
                        })
                        .sum(),
                ]
            }
            Quantity::GasMeanPressure => {
                let (mut num, mut den) = (0.0, 0.0);
                for i in 0..p.len() {
                    let v = (p.m[i] / p.rho[i]).to_f64();
                    num += v * self.solver.pressure()[i].to_f64();
                    den += v;
                }
                vec![num / den]
            }
            Quantity::FrontRadius(f) => {
                let k = self
                    .meta
                    .scene
                    .bodies
                    .position(&f.body)
                    .ok_or_else(|| RunError::Output(format!("no body {}", f.body)))?;
                // The front: the outermost particles of the body, those beyond the 90th
                // percentile of the distance to the centre.
                let mut r: Vec<f64> = (0..p.len())
                    .filter(|&i| self.meta.body_of[i] as usize == k)
                    .map(|i| {
                        (0..D)
                            .map(|c| {
                                (p.x[i][c].to_f64() - f.centre.get(c).copied().unwrap_or(0.0))
                                    .powi(2)
                            })
                            .sum::<f64>()
                            .sqrt()
                    })
                    .collect();
                r.sort_by(f64::total_cmp);
                let front = &r[(r.len() * 9) / 10..];
                let mean = front.iter().sum::<f64>() / front.len() as f64;
                let var =
                    front.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / front.len() as f64;
                vec![mean, var.sqrt()]
            }
            Quantity::StrainEnergy
            | Quantity::PlasticDissipation
            | Quantity::StabilisationEnergy
            | Quantity::SolidMeanStress
            | Quantity::MaxDamage
            | Quantity::FragmentCount
            | Quantity::FragmentSizes
            | Quantity::ReactionForce(_)
            | Quantity::MeanDisplacement(_)
            | Quantity::EjectaHeight(_)
            | Quantity::SurfaceRise(_) => {
                return Err(RunError::Unsupported(format!(
                    "series quantity {:?} in a scene without solids",
                    q.name()
                )));
            }
            Quantity::ViscousDissipation
            | Quantity::DampingDissipation
            | Quantity::WallDissipation
            | Quantity::ContactEnergy
            | Quantity::ExternalWork
            | Quantity::MinPairDistance => {
                return Err(RunError::Unsupported(format!(
                    "series quantity {:?} for gas runs",
                    q.name()
                )));
            }
        })
    }
    fn non_finite(&self) -> Option<NonFinite> {
        let p = self.solver.particles();
        let vec = |name: &'static str, v: &[SVector<T, D>]| {
            v.iter().enumerate().find_map(|(i, x)| {
                x.iter().find(|c| !c.is_finite()).map(|c| NonFinite {
                    field: name,
                    particle: i,
                    value: c.to_f64(),
                })
            })
        };
        let sca = |name: &'static str, v: &[T]| {
            v.iter()
                .enumerate()
                .find(|(_, c)| !c.is_finite())
                .map(|(i, c)| NonFinite {
                    field: name,
                    particle: i,
                    value: c.to_f64(),
                })
        };
        vec("position", &p.x)
            .or_else(|| vec("velocity", &p.v))
            .or_else(|| sca("density", &p.rho))
            .or_else(|| sca("internal_energy", &p.e))
            .or_else(|| sca("pressure", self.solver.pressure()))
    }
    fn energy_balance(&self) -> (f64, f64) {
        let d = self.solver.diagnostics();
        (d.total, d.kinetic.abs().max(d.internal.abs()))
    }
    fn sph_list_builds(&self) -> u64 {
        self.solver.rebuilds()
    }
}

impl<T: Real, const D: usize, K: Kernel<T, D>> Simulation for GasSim<T, D, K>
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
        Ok(vec![("sph", gas_vote(&mut self.solver)?)])
    }
    fn step(&mut self, dt: f64) -> Result<(), RunError> {
        match self.solver.step_with(dt) {
            Ok(_) => Ok(()),
            Err(e @ sph_core::SphError::TimeStepCollapse { .. }) => Err(RunError::BlowUp {
                step: self.solver.steps(),
                time: self.solver.time(),
                what: e.to_string(),
            }),
            Err(e) => Err(e.into()),
        }
    }
    fn solve_static(
        &mut self,
        _end_time: f64,
        _observe: &mut dyn FnMut(&dyn View) -> Result<(), RunError>,
    ) -> Result<(), RunError> {
        Err(RunError::Unsupported("static solvers for gases".into()))
    }
    fn save(&self, out: &mut Vec<u8>) {
        self.solver.save_state(out);
    }
    fn restore(&mut self, input: &mut &[u8]) -> Result<(), RunError> {
        Ok(self.solver.restore_state(input)?)
    }
}
