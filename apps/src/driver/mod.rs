//! The driver of `pdsph run`: a scene case becomes a [`Simulation`] made of only the stages the
//! scene asks for, and [`run`] advances it with outputs, guards, checkpoints and progress.
//!
//! **Composition.** [`build`] dispatches once on precision × dimension × what the scene holds
//! (solids, gases) × material model × kernel, and returns a boxed [`Simulation`]. Inside, the
//! solvers are fully monomorphised (`PdSolver<T, D, M>`, `GasSolver<T, D, K, E>`); the driver
//! loop, CLI, progress reporting and output see only `dyn Simulation`, so they are compiled
//! once. A stage that a scene does not declare is not built: a scene without a gas has no SPH
//! particles, neighbour list or EOS; a scene without solids has no bonds; an elastic material
//! (or a Drucker–Prager one without `[effects.plasticity]`) is the linear elastic model, whose
//! update has no return mapping; viscosity, stabilisation, damage and damping exist only when
//! asked for. [`RunInfo`] records what was built and goes into every output's provenance.
//!
//! **Time step.** Each stage votes a stable step: the peridynamic body `time.cfl` (default
//! 0.9) × 2/ω_max from the Krylov–Schur estimate of the largest eigenvalue of M⁻¹K, or × the
//! conservative stiffness bound with `solver.explicit.stable_step = "conservative"` (or the
//! scene's fixed Δt, checked against them), the gas its CFL, force and density votes. The step taken is the smallest vote.
//!
//! **Guards.** After every step the fields are scanned for non-finite values (a particle
//! turned inside out or a collapsing SPH step counts too) and, every 50 steps, the energy
//! balance is compared with its start: a NaN or an energy jump beyond the threshold stops the
//! run with the step, time, particle and field named, after a last VTK frame (exit code 3).

pub mod cases;
pub mod coupled;
pub mod eos;
pub mod gas;
pub mod output;
pub mod pd;

use crate::pd_build::BuildError;
use neighbors::{Dim, DimOps, Real};
use pdsph_io::scene::model::{self as sm, Field, Quantity};
use pdsph_io::scene::{Case, Scene};
use pdsph_io::vtk::Frame;

pub use output::{RunOptions, RunSummary, run};

/// What a run built: the pipeline and its sizes, for the start-up banner, the provenance and
/// the tests that check nothing unasked-for is built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunInfo {
    /// The stages built, in step order (e.g. `peridynamics[column]`, `plasticity[column]`).
    pub stages: Vec<String>,
    /// `f32` or `f64`.
    pub precision: &'static str,
    /// 1, 2 or 3.
    pub dimension: usize,
    /// Peridynamic particles (0 without solids).
    pub pd_particles: usize,
    /// Bond entries allocated (0 without solids).
    pub bond_entries: usize,
    /// The constitutive model compiled into the run (`none` without solids).
    pub material_model: &'static str,
    /// SPH particles (0 without gases).
    pub gas_particles: usize,
    /// The SPH kernel and EOS compiled into the run (`none` without gases).
    pub gas_model: String,
}

/// A non-finite value found by the guard.
#[derive(Clone, Debug, PartialEq)]
pub struct NonFinite {
    /// The field.
    pub field: &'static str,
    /// The particle (index in the run's particle order, as in the VTK frames).
    pub particle: usize,
    /// The value.
    pub value: f64,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scene could not be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A solver failed.
    #[error("{0}")]
    Solver(String),
    /// The guard found a non-finite value or an energy jump (exit code 3).
    #[error("blow-up at step {step}, t = {time:e} s: {what}")]
    BlowUp {
        /// Step.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// What was found (field, particle, value).
        what: String,
    },
    /// An output could not be written.
    #[error("output: {0}")]
    Output(String),
    /// The scene asks for an output this driver does not produce yet.
    #[error("not implemented yet: {0}")]
    Unsupported(String),
}

impl RunError {
    /// The process exit code: 3 for a blow-up, 2 for an invalid scene or parameter, 1 for
    /// anything else (including what is not implemented yet).
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::BlowUp { .. } => 3,
            RunError::Build(BuildError::Unsupported(_)) => 1,
            RunError::Build(_) => 2,
            RunError::Solver(_) | RunError::Output(_) | RunError::Unsupported(_) => 1,
        }
    }
}

impl From<pd_core::PdError> for RunError {
    fn from(e: pd_core::PdError) -> Self {
        RunError::Solver(e.to_string())
    }
}

impl From<sph_core::SphError> for RunError {
    fn from(e: sph_core::SphError) -> Self {
        RunError::Solver(e.to_string())
    }
}

/// Read access to a running (or relaxing) simulation, independent of its types.
pub trait View {
    /// Spatial dimension.
    fn dimension(&self) -> usize;
    /// Simulated (or pseudo-) time (s).
    fn time(&self) -> f64;
    /// Steps taken (explicit steps, or load increments of a static solver).
    fn steps(&self) -> u64;
    /// Number of particles (all species), in the run's order.
    fn len(&self) -> usize;
    /// Whether the run has no particles (never true for a built run).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Reference positions, padded to 3 components.
    fn reference(&self) -> Vec<[f64; 3]>;
    /// A VTK frame at the current positions with `fields`.
    fn frame(&self, fields: &[Field]) -> Result<Frame, RunError>;
    /// A point field, particle-major with `field.components(D)` values per particle.
    fn field(&self, field: Field) -> Result<Vec<f64>, RunError>;
    /// A global quantity: `quantity`'s columns.
    fn quantity(&self, quantity: &Quantity) -> Result<Vec<f64>, RunError>;
    /// The first non-finite value among the evolving fields, if any.
    fn non_finite(&self) -> Option<NonFinite>;
    /// The energy balance (J; constant for the exact dynamics) and a scale to judge changes of
    /// it by (the largest energy term's magnitude, J).
    fn energy_balance(&self) -> (f64, f64);
    /// Neighbour-list builds of the SPH stage so far (0 without gases).
    fn sph_list_builds(&self) -> u64;
}

/// Implements [`View`] for a type whose `view()` returns one.
macro_rules! delegate_view {
    () => {
        fn dimension(&self) -> usize {
            D
        }
        fn time(&self) -> f64 {
            self.view().time()
        }
        fn steps(&self) -> u64 {
            self.view().steps()
        }
        fn len(&self) -> usize {
            self.view().len()
        }
        fn reference(&self) -> Vec<[f64; 3]> {
            self.view().reference()
        }
        fn frame(&self, fields: &[Field]) -> Result<Frame, RunError> {
            self.view().frame(fields)
        }
        fn field(&self, field: Field) -> Result<Vec<f64>, RunError> {
            self.view().field(field)
        }
        fn quantity(&self, q: &Quantity) -> Result<Vec<f64>, RunError> {
            self.view().quantity(q)
        }
        fn non_finite(&self) -> Option<NonFinite> {
            self.view().non_finite()
        }
        fn energy_balance(&self) -> (f64, f64) {
            self.view().energy_balance()
        }
        fn sph_list_builds(&self) -> u64 {
            self.view().sph_list_builds()
        }
    };
}
pub(crate) use delegate_view;

/// A simulation built from a scene case.
pub trait Simulation: View {
    /// What was built.
    fn info(&self) -> &RunInfo;
    /// Whether the scene's solver is static (ADR or Newton–Krylov) rather than explicit.
    fn is_static(&self) -> bool;
    /// The stable-step votes of the stages (name, Δt in s); the run takes the smallest.
    fn stable_dt(&mut self) -> Result<Vec<(&'static str, f64)>, RunError>;
    /// One explicit step of `dt`.
    fn step(&mut self, dt: f64) -> Result<(), RunError>;
    /// The whole static solve to `end_time`; `observe` sees every load increment (and ADR
    /// progress).
    fn solve_static(
        &mut self,
        end_time: f64,
        observe: &mut dyn FnMut(&dyn View) -> Result<(), RunError>,
    ) -> Result<(), RunError>;
    /// Appends the evolving state (a checkpoint).
    fn save(&self, out: &mut Vec<u8>);
    /// Restores a checkpoint of the same scene case.
    fn restore(&mut self, input: &mut &[u8]) -> Result<(), RunError>;
}

/// Builds the simulation of `case`: the single dispatch on precision, dimension, species,
/// model, kernel and equation of state.
pub fn build(scene: &Scene, case: &Case) -> Result<Box<dyn Simulation>, BuildError> {
    let s = &case.scene;
    match (s.precision, s.dimension) {
        (sm::Precision::F64, 1) => build_typed::<f64, 1>(scene, case),
        (sm::Precision::F64, 2) => build_typed::<f64, 2>(scene, case),
        (sm::Precision::F64, 3) => build_typed::<f64, 3>(scene, case),
        (sm::Precision::F32, 1) => build_typed::<f32, 1>(scene, case),
        (sm::Precision::F32, 2) => build_typed::<f32, 2>(scene, case),
        (sm::Precision::F32, 3) => build_typed::<f32, 3>(scene, case),
        (_, d) => Err(BuildError::Unsupported(format!("dimension = {d}"))),
    }
}

fn build_typed<T: Real, const D: usize>(
    scene: &Scene,
    case: &Case,
) -> Result<Box<dyn Simulation>, BuildError>
where
    Dim<D>: DimOps<D>,
{
    let s = &case.scene;
    let is_gas = |b: &sm::Body| {
        s.materials
            .get(&b.material)
            .is_some_and(sm::Material::is_gas)
    };
    let gases = s.bodies.iter().filter(|(_, b)| is_gas(b)).count();
    let solids = s.bodies.len() - gases;
    match (solids, gases) {
        (0, 0) => Err(BuildError::Unsupported("a scene without bodies".into())),
        (_, 0) if D == 1 => Err(BuildError::Unsupported(
            "peridynamic bodies in 1D (dimension 2 or 3)".into(),
        )),
        (_, 0) => pd::build::<T, D>(scene, case),
        (0, _) => gas::build::<T, D>(scene, case),
        _ if D == 1 => Err(BuildError::Unsupported(
            "peridynamic bodies in 1D (dimension 2 or 3)".into(),
        )),
        _ => coupled::build::<T, D>(scene, case),
    }
}

/// Vectors flattened particle-major to f64.
pub(crate) fn flatten<T: Real, const D: usize>(v: &[nalgebra::SVector<T, D>]) -> Vec<f64> {
    v.iter()
        .flat_map(|x| x.iter().map(|c| c.to_f64()))
        .collect()
}

/// Pads a point to 3 components.
pub(crate) fn pad<T: Real, const D: usize>(x: &nalgebra::SVector<T, D>) -> [f64; 3] {
    let mut p = [0.0; 3];
    for k in 0..D.min(3) {
        p[k] = x[k].to_f64();
    }
    p
}
