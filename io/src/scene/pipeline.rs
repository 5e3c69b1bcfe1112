//! The stages a scene asks for, so a driver builds only those (issue 7).

use super::model::*;
use super::validate::applies;

/// One stage of the solver pipeline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Peridynamic bonds, shape tensors and correspondence forces for these bodies.
    PeridynamicForces(Vec<String>),
    /// SPH gas dynamics (neighbour search, EOS, rates) for these bodies.
    SphGas(Vec<String>),
    /// Drucker–Prager return mapping for these bodies.
    Plasticity(Vec<String>),
    /// Monaghan artificial viscosity for these bodies.
    ArtificialViscosity(Vec<String>),
    /// Zero-energy-mode control for these bodies.
    ZeroEnergyControl(Vec<String>),
    /// Bond breaking for these bodies.
    BondDamage(Vec<String>),
    /// Short-range contact.
    Contact,
    /// Gravity.
    Gravity,
    /// PD–SPH coupling in the interphase zone.
    Coupling,
    /// Mass-proportional damping for these bodies.
    Damping(Vec<String>),
    /// Programmed burn of these bodies.
    ProgrammedBurn(Vec<String>),
    /// Pressure control of these gas bodies.
    PressureControl(Vec<String>),
    /// Kinematic boundary conditions.
    BoundaryConditions,
    /// Rigid walls.
    RigidWalls,
    /// External loads.
    Loads,
    /// Periodic domain.
    Periodic,
    /// Explicit time integration.
    ExplicitIntegrator,
    /// Adaptive dynamic relaxation.
    DynamicRelaxation,
    /// Newton–Krylov quasi-static solver.
    QuasiStatic,
}

impl Stage {
    /// A short name for logs and provenance, e.g. `plasticity[soil]`.
    pub fn label(&self) -> String {
        let (n, b): (&str, Option<&Vec<String>>) = match self {
            Stage::PeridynamicForces(b) => ("peridynamics", Some(b)),
            Stage::SphGas(b) => ("sph", Some(b)),
            Stage::Plasticity(b) => ("plasticity", Some(b)),
            Stage::ArtificialViscosity(b) => ("artificial_viscosity", Some(b)),
            Stage::ZeroEnergyControl(b) => ("zero_energy_control", Some(b)),
            Stage::BondDamage(b) => ("bond_damage", Some(b)),
            Stage::Contact => ("contact", None),
            Stage::Gravity => ("gravity", None),
            Stage::Coupling => ("coupling", None),
            Stage::Damping(b) => ("damping", Some(b)),
            Stage::ProgrammedBurn(b) => ("programmed_burn", Some(b)),
            Stage::PressureControl(b) => ("pressure_control", Some(b)),
            Stage::BoundaryConditions => ("boundary_conditions", None),
            Stage::RigidWalls => ("rigid_walls", None),
            Stage::Loads => ("loads", None),
            Stage::Periodic => ("periodic", None),
            Stage::ExplicitIntegrator => ("explicit", None),
            Stage::DynamicRelaxation => ("dynamic_relaxation", None),
            Stage::QuasiStatic => ("quasi_static", None),
        };
        match b {
            Some(b) => format!("{n}[{}]", b.join(",")),
            None => n.to_string(),
        }
    }
}

/// The ordered stages of a validated scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pipeline {
    /// Stages in the order a step runs them (the integrator last).
    pub stages: Vec<Stage>,
}

impl Pipeline {
    /// The pipeline a scene asks for: only the stages of the effects it declares, only for the
    /// bodies they apply to.
    pub fn of(scene: &SceneFile) -> Pipeline {
        let is_gas = |b: &Body| scene.is_gas_body(b);
        let select = |f: &dyn Fn(&str, &Body) -> bool| -> Vec<String> {
            scene
                .bodies
                .iter()
                .filter(|(n, b)| f(n, b))
                .map(|(n, _)| n.to_string())
                .collect()
        };
        let mut s = Vec::new();
        let solids = select(&|_, b| !is_gas(b));
        let gases = select(&|_, b| is_gas(b));
        if !solids.is_empty() {
            s.push(Stage::PeridynamicForces(solids));
        }
        if !gases.is_empty() {
            s.push(Stage::SphGas(gases));
        }
        let e = &scene.effects;
        if let Some(p) = &e.plasticity {
            let b = select(&|n, b| {
                applies(scene, &p.bodies, n, Some(false))
                    && matches!(
                        scene.materials.get(&b.material),
                        Some(Material::DruckerPrager(_))
                    )
            });
            if !b.is_empty() {
                s.push(Stage::Plasticity(b));
            }
        }
        if let Some(a) = &e.artificial_viscosity {
            s.push(Stage::ArtificialViscosity(select(&|n, _| {
                applies(scene, &a.bodies, n, None)
            })));
        }
        if let Some(z) = &e.zero_energy_control {
            let b = select(&|n, b| !is_gas(b) && applies(scene, &z.bodies, n, Some(false)));
            if !b.is_empty() {
                s.push(Stage::ZeroEnergyControl(b));
            }
        }
        if let Some(d) = &e.bond_damage {
            let b = select(&|n, b| !is_gas(b) && applies(scene, &d.bodies, n, Some(false)));
            if !b.is_empty() {
                s.push(Stage::BondDamage(b));
            }
        }
        if e.contact.is_some() {
            s.push(Stage::Contact);
        }
        if e.gravity.is_some() {
            s.push(Stage::Gravity);
        }
        if e.coupling.is_some()
            && s.iter().any(|x| matches!(x, Stage::SphGas(_)))
            && s.iter().any(|x| matches!(x, Stage::PeridynamicForces(_)))
        {
            s.push(Stage::Coupling);
        }
        if let Some(d) = &e.damping {
            s.push(Stage::Damping(select(&|n, b| {
                applies(scene, &d.bodies, n, Some(false)) && (d.bodies.is_some() || !is_gas(b))
            })));
        }
        let burn = select(&|_, b| matches!(b.detonation, Some(Detonation::ProgrammedBurn(_))));
        if !burn.is_empty() {
            s.push(Stage::ProgrammedBurn(burn));
        }
        let pc = select(&|_, b| b.pressure_control.is_some());
        if !pc.is_empty() {
            s.push(Stage::PressureControl(pc));
        }
        if !scene.boundaries.is_empty() {
            s.push(Stage::BoundaryConditions);
        }
        if !scene.walls.is_empty() {
            s.push(Stage::RigidWalls);
        }
        if !scene.loads.is_empty() {
            s.push(Stage::Loads);
        }
        if scene
            .domain
            .as_ref()
            .and_then(|d| d.periodic.as_ref())
            .is_some_and(|p| p.iter().any(|x| *x))
        {
            s.push(Stage::Periodic);
        }
        s.push(match scene.solver {
            Solver::Explicit(_) => Stage::ExplicitIntegrator,
            Solver::DynamicRelaxation(_) => Stage::DynamicRelaxation,
            Solver::QuasiStatic(_) => Stage::QuasiStatic,
        });
        Pipeline { stages: s }
    }

    /// True if a stage of this kind is present.
    pub fn has(&self, pred: impl Fn(&Stage) -> bool) -> bool {
        self.stages.iter().any(pred)
    }

    /// Stage labels.
    pub fn labels(&self) -> Vec<String> {
        self.stages.iter().map(Stage::label).collect()
    }
}
