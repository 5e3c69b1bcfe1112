//! SPH gas dynamics of the explosive products (Sec. 2.2, Eqs. 31–34, with the signs and the
//! corrected-gradient form of PAPER-NOTES).
//!
//! With P_A = p_A/ρ_A², g_A = ∇_A W(x_A − x_B, h_A), g′_B = ∇_B W(x_B − x_A, h_B) (B's own
//! gradient of the pair, = −g_A for equal smoothing lengths) and C_A = M_A⁻¹ for corrected
//! gradients (M of Eq. 29) or I for the standard form, the rates are
//!
//! - continuity (Eq. 31): Dρ_A/Dt = Σ_B m_B (v_A − v_B)·C_A g_A (or summation density
//!   ρ_A = Σ_B m_B W_AB, self included, as an option);
//! - momentum (Eq. 32): Dv_A/Dt = −Σ_B m_B [P_A C_A g_A − P_B C_B g′_B + Π_AB ḡ_AB];
//! - energy (Eq. 33): De_A/Dt = Σ_B m_B [P_A (v_A − v_B)·C_A g_A + ½ Π_AB (v_A − v_B)·ḡ_AB]
//!   = P_A Dρ_A/Dt + viscous heating.
//!
//! That is the mass-weighted form ([`PressureForm::Mass`]); the default volume-weighted form
//! ([`PressureForm::Volume`], the stress divergence of Eq. 43 divided by ρ_A) replaces m_B by
//! V_B = m_B/ρ_B and P by p, multiplies Dρ/Dt by ρ_A and divides Dv/Dt by ρ_A, with
//! De_A/Dt = (p_A/ρ_A²) Dρ_A/Dt + viscous heating again; the conservation argument below is
//! the same with V_A V_B in place of m_A m_B.
//!
//! Each particle's own correction acts on its own pressure term (the per-particle form), so the
//! pair force m_A m_B [−P_A C_A g_A + P_B C_B g′_B] is antisymmetric in A ↔ B: linear momentum is
//! conserved exactly, and Σ m (v·Dv/Dt + De/Dt) = 0 pair by pair, so the semi-discrete total
//! energy is conserved exactly too — for any smoothing lengths, as long as the neighbour list is
//! symmetric. The energy equation is the compatible one, de = (p/ρ²) dρ along the discrete
//! continuity equation.
//!
//! Π_AB is Monaghan's viscosity (Eq. 11 with v_AB = v_B − v_A, PAPER-NOTES on Eq. 16): for
//! approaching pairs, μ = h̄ (v_B − v_A)·(x_B − x_A)/(r² + ε²), ε = 0.1 h̄, and
//! Π = (−α c̄ μ + β μ²)/ρ̄; it acts along the *uncorrected* symmetrised gradient
//! ḡ = ½ (g_A − g′_B), which is antisymmetric and keeps the pair's viscous heating
//! ½ Π (v_A − v_B)·ḡ non-negative (a corrected direction can make it negative).
//!
//! Where M_A is ill-conditioned (reciprocal condition number, Frobenius norm, below
//! `rcond_min`: free-surface corners, a line of particles in 2D) or too small (‖M⁻¹‖_F above
//! √D / `m_min`, i.e. for an isotropic M = λI, λ < `m_min`: a particle that has lost most of
//! its neighbours, as at the edge of a gas expanding into vacuum — in 1D the only test that
//! can fail, since a 1 × 1 matrix is perfectly conditioned), the particle falls back to
//! C_A = I: still conservative (the pair form does not need C_A = C_B), only first-order
//! inconsistent there. Without the second test an isotropically deficient M ≈ 0.01 I passes
//! the conditioning test and multiplies that particle's velocity divergence by 100 (measured:
//! edge densities of 1e-17 kg/m³ in the gas ball). The number of such particles is reported.
//!
//! Time integration: kick–drift–kick leapfrog with one rate evaluation per step (the rates at
//! the end of a step are those at the start of the next). ρ and e are advanced additively,
//! with a positivity guard that takes over only where a step would remove more than half of
//! the value (see `advance`). The step is the smallest of the CFL vote C_cfl h/(c + 1.2(α c + β μ_max)),
//! the force vote C_f √(h/|a|) and the density-change vote C_ρ ρ/|Dρ/Dt|, limited in growth.
//!
//! Neighbours: a cell list over the real particles and the ghosts of the boundaries
//! ([`Boundary`]), with radius κ h (1 + skin) and rebuilt only when some particle has moved, or
//! its smoothing length grown, by more than the skin allows (Verlet list). Pairs outside both
//! supports contribute exact zeros, so the results do not depend on the skin.
//!
//! Everything is parallel over particles with rayon, gather-style (each particle sums its own
//! row in a fixed order: by entry position, see `moment`): results are bitwise identical for
//! any number of threads. For f64 in 3D with the cubic spline on x86-64 with AVX2 (detected at
//! run time; `PDSPH_NO_SIMD=1` switches it off) the pair loops — the compaction to the entries
//! within reach, the correction matrices and the rates — run an explicit four-lane build that
//! does the same IEEE operations in the same order, so its results are bitwise those of the
//! portable build (module `simd`); with AVX-512 F and VL an eight-lane build of the same
//! operations runs instead (module `simd512`; `PDSPH_NO_AVX512=1` switches it off).

mod boundary;
mod burn;
mod pairs;
#[cfg(target_arch = "x86_64")]
mod simd;
#[cfg(target_arch = "x86_64")]
mod simd512;
mod snapshot;

pub use boundary::Boundary;
pub use burn::{Initiation, ProgrammedBurn};

use crate::{EquationOfState, Kernel, SphError};
use boundary::Ghosts;
use burn::BurnState;
use nalgebra::{SMatrix, SVector};
use neighbors::{
    CellList, Dim, DimOps, NeighborList, NeighborSearch, Radius, Real, SearchMode, rcond_of_inverse,
};
use pairs::Pairs;
use rayon::prelude::*;

/// How density is obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DensityForm {
    /// Integrate the continuity equation (Eq. 31). Right at free surfaces; the default.
    #[default]
    Continuity,
    /// ρ_A = Σ_B m_B W(x_A − x_B, h_A), self included (underestimates at free surfaces).
    Summation,
}

/// Which kernel gradient the pressure terms use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum GradientForm {
    /// ∇W as it is.
    Standard,
    /// M⁻¹ ∇W (Eqs. 28–30), each particle's own M on its own terms: the paper's form.
    #[default]
    Corrected,
}

/// How the pressure terms are weighted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum PressureForm {
    /// Mass weights, the form of PAPER-NOTES and Eqs. (31)–(33): Dρ_A/Dt = Σ m_B (…),
    /// Dv_A/Dt = −Σ m_B [P_A C_A g_A − P_B C_B g′_B], P = p/ρ². Fragile at a free surface
    /// expanding into vacuum: Dρ_A/Dt does not scale with ρ_A, so an edge particle whose
    /// density falls below its neighbours' is driven to zero (measured: the free end of the
    /// TNT slab reaches ρ = 0 at step 301).
    Mass,
    /// Volume weights, the stress divergence of Eq. (43) divided by ρ_A:
    /// Dρ_A/Dt = ρ_A Σ V_B (v_A − v_B)·C_A g_A, Dv_A/Dt = −(1/ρ_A) Σ V_B [p_A C_A g_A −
    /// p_B C_B g′_B], De_A/Dt = (p_A/ρ_A²) Dρ_A/Dt. Conserves the same way; the relative
    /// density rate is −∇·v whatever a particle's own density, which keeps near-vacuum
    /// particles consistent. The default.
    #[default]
    Volume,
}

/// How smoothing lengths evolve.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum SmoothingLength {
    /// Each particle keeps the h it was given.
    Fixed,
    /// h = η (m/ρ)^(1/D), from the current density (lagged by one evaluation with summation
    /// density). No grad-h terms: conservation is unaffected (see the module docs), the
    /// variation of h enters only as a consistency error.
    Adaptive {
        /// η, smoothing lengths per particle spacing (1.2–1.3 is usual).
        eta: f64,
    },
}

impl Default for SmoothingLength {
    fn default() -> Self {
        SmoothingLength::Adaptive { eta: 1.2 }
    }
}

/// Monaghan's artificial viscosity (Eqs. 11–17).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct Viscosity {
    /// Linear (bulk) coefficient α.
    pub alpha: f64,
    /// Quadratic (von Neumann–Richtmyer) coefficient β.
    pub beta: f64,
    /// ε / h̄, the regulariser of μ's denominator (the paper's 0.1).
    pub epsilon: f64,
}

impl Default for Viscosity {
    /// α = β = 1, ε = 0.1 h̄: the paper's values.
    fn default() -> Self {
        Self {
            alpha: 1.0,
            beta: 1.0,
            epsilon: 0.1,
        }
    }
}

/// Time-step control.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct TimeStepControl {
    /// Courant number of the CFL vote.
    pub cfl: f64,
    /// Coefficient of the force vote √(h/|a|).
    pub force: f64,
    /// Largest relative change of density per step (vote C_ρ ρ/|Dρ/Dt|).
    pub density: f64,
    /// Largest growth of the step from one step to the next.
    pub max_growth: f64,
    /// Upper bound on the step.
    pub dt_max: f64,
    /// A fixed step instead of the votes (as the paper's runs use); `None` for adaptive.
    pub fixed: Option<f64>,
    /// `step` and `advance_to` stop with [`SphError::TimeStepCollapse`] when the step falls
    /// below this fraction of the first one (0 to never stop).
    pub collapse: f64,
}

impl Default for TimeStepControl {
    fn default() -> Self {
        Self {
            cfl: 0.3,
            force: 0.25,
            density: 0.1,
            max_growth: 1.1,
            dt_max: f64::INFINITY,
            fixed: None,
            collapse: 1e-6,
        }
    }
}

/// Everything that configures the gas solver (every field can come from a scene file).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct GasConfig {
    /// Continuity or summation density.
    pub density: DensityForm,
    /// Standard or corrected gradients.
    pub gradient: GradientForm,
    /// Mass or volume weights of the pressure terms.
    pub form: PressureForm,
    /// Below this reciprocal condition number of M the particle uses the standard gradient.
    pub rcond_min: f64,
    /// Below this size of M (‖M⁻¹‖_F > √D / m_min) the particle uses the standard gradient.
    pub m_min: f64,
    /// Fixed or adaptive smoothing lengths.
    pub smoothing: SmoothingLength,
    /// Adaptive smoothing lengths stop growing at this multiple of each particle's initial h.
    /// Near vacuum (the edge of a gas expanding freely) h = η (m/ρ)^(1/D) grows without bound;
    /// one particle of huge h makes the cell list's cells huge and every query scan the whole
    /// set (measured: 773 pairs per particle and 80 ms per step for a 4,166-particle gas ball
    /// after 2,000 steps without a cap). Particles at the cap lose neighbours as they fly off
    /// and move ballistically, which is what near-vacuum gas does. `f64::INFINITY` for none.
    pub h_max_factor: f64,
    /// With continuity density, the density of a particle is kept at or above this fraction
    /// of its kernel sum Σ_B m_B W_AB (self included; the summation density), and does not
    /// fall further while it is there. Continuity density can drift below what a particle's
    /// kernel sees once its neighbourhood has gone sparse: an isolated pair of particles at the
    /// edge of a gas expanding into vacuum (a pair the cubic spline's pairing instability
    /// made) has Dρ/Dt = m v_AB·∇W whatever its density, which reaches zero in finite time as
    /// the pair separates, and with it the volume m/ρ, the acceleration and the time step
    /// collapse (measured: the ideal-gas ball at Δ = 7.5 mm with the cubic spline stopped at
    /// step 292). The floor is a consistency bound, not a model: 0.1 keeps it an order of
    /// magnitude below the density of every ordinary particle (interior particles have their
    /// kernel sum within a few % of their density, free-surface ones about half of it, and the
    /// 8 : 1 contact of the Sod tube leaves the first low-density particle at an estimated 0.2
    /// of its kernel sum). The energy equation keeps its pressure work, so total energy stays conserved when
    /// the floor holds. 0 turns it off.
    pub density_floor: f64,
    /// Artificial viscosity, if any.
    pub viscosity: Option<Viscosity>,
    /// Time-step control.
    pub time_step: TimeStepControl,
    /// Verlet skin as a fraction of the support radius (0: rebuild every step).
    pub skin: f64,
    /// One boundary per axis (missing axes are free).
    pub boundaries: Vec<Boundary>,
}

impl Default for GasConfig {
    fn default() -> Self {
        Self {
            density: DensityForm::Continuity,
            gradient: GradientForm::Corrected,
            form: PressureForm::Volume,
            rcond_min: 0.05,
            m_min: 0.25,
            smoothing: SmoothingLength::default(),
            h_max_factor: 10.0,
            density_floor: 0.1,
            viscosity: Some(Viscosity::default()),
            time_step: TimeStepControl::default(),
            skin: 0.15,
            boundaries: Vec::new(),
        }
    }
}

impl GasConfig {
    fn validate<const D: usize>(&self) -> Result<(), SphError> {
        let param = |name, value: f64, ok: bool, expected| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(SphError::InvalidParameter {
                    name,
                    value,
                    expected,
                })
            }
        };
        let ts = &self.time_step;
        param(
            "time_step.cfl",
            ts.cfl,
            ts.cfl > 0.0 && ts.cfl <= 1.0,
            "a Courant number in (0, 1]",
        )?;
        param(
            "time_step.force",
            ts.force,
            ts.force > 0.0,
            "a coefficient > 0",
        )?;
        param(
            "time_step.density",
            ts.density,
            ts.density > 0.0 && ts.density < 1.0,
            "a fraction in (0, 1)",
        )?;
        param(
            "time_step.max_growth",
            ts.max_growth,
            ts.max_growth >= 1.0,
            "a factor >= 1",
        )?;
        if ts.dt_max.is_nan() || ts.dt_max <= 0.0 {
            return Err(SphError::InvalidParameter {
                name: "time_step.dt_max",
                value: ts.dt_max,
                expected: "a step > 0 (infinity for none)",
            });
        }
        if let Some(dt) = ts.fixed {
            param("time_step.fixed", dt, dt > 0.0, "a finite step > 0")?;
        }
        param(
            "time_step.collapse",
            ts.collapse,
            (0.0..1.0).contains(&ts.collapse),
            "a fraction of the first step in [0, 1)",
        )?;
        param(
            "density_floor",
            self.density_floor,
            (0.0..1.0).contains(&self.density_floor),
            "a fraction of the kernel sum in [0, 1)",
        )?;
        param(
            "rcond_min",
            self.rcond_min,
            self.rcond_min >= 0.0 && self.rcond_min <= 1.0 / D as f64,
            "a reciprocal condition number in [0, 1/D]",
        )?;
        param(
            "m_min",
            self.m_min,
            self.m_min >= 0.0 && self.m_min < 1.0,
            "a fraction of I in [0, 1)",
        )?;
        if let SmoothingLength::Adaptive { eta } = self.smoothing {
            param("smoothing.eta", eta, eta > 0.0, "a finite factor > 0")?;
        }
        if let Some(v) = self.viscosity {
            param(
                "viscosity.alpha",
                v.alpha,
                v.alpha >= 0.0,
                "a coefficient >= 0",
            )?;
            param(
                "viscosity.beta",
                v.beta,
                v.beta >= 0.0,
                "a coefficient >= 0",
            )?;
            param(
                "viscosity.epsilon",
                v.epsilon,
                v.epsilon > 0.0,
                "a fraction of h > 0",
            )?;
        }
        param(
            "skin",
            self.skin,
            self.skin >= 0.0,
            "a fraction of the support >= 0",
        )?;
        if self.boundaries.len() > D {
            return Err(SphError::InvalidConfig {
                what: "boundaries",
                detail: format!(
                    "{} given for {D} axes; expected at most one per axis",
                    self.boundaries.len()
                ),
            });
        }
        for (k, b) in self.boundaries.iter().enumerate() {
            b.validate(k)?;
        }
        Ok(())
    }
}

/// The particles of a gas: positions, velocities, masses, densities, specific internal
/// energies and smoothing lengths.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GasParticles<T: Real, const D: usize> {
    /// Positions, m.
    pub x: Vec<SVector<T, D>>,
    /// Velocities, m/s.
    pub v: Vec<SVector<T, D>>,
    /// Masses, kg.
    pub m: Vec<T>,
    /// Densities, kg/m³.
    pub rho: Vec<T>,
    /// Specific internal energies, J/kg.
    pub e: Vec<T>,
    /// Smoothing lengths, m (recomputed from the density with adaptive smoothing).
    pub h: Vec<T>,
}

impl<T: Real, const D: usize> GasParticles<T, D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Particles at rest at `x` with uniform density and energy, each of volume `spacing^D`,
    /// with h = `eta` · spacing.
    pub fn uniform(x: Vec<SVector<T, D>>, spacing: f64, rho: f64, e: f64, eta: f64) -> Self {
        let n = x.len();
        Self {
            v: vec![SVector::zeros(); n],
            m: vec![T::c(rho * spacing.powi(D as i32)); n],
            rho: vec![T::c(rho); n],
            e: vec![T::c(e); n],
            h: vec![T::c(eta * spacing); n],
            x,
        }
    }

    fn validate(&self) -> Result<(), SphError> {
        let n = self.len();
        neighbors::check_positions(&self.x)?;
        neighbors::check_len("velocities", n, self.v.len())?;
        neighbors::check_len("masses", n, self.m.len())?;
        neighbors::check_len("densities", n, self.rho.len())?;
        neighbors::check_len("energies", n, self.e.len())?;
        neighbors::check_len("smoothing lengths", n, self.h.len())?;
        neighbors::check_positive("mass", &self.m)?;
        neighbors::check_positive("smoothing length", &self.h)?;
        for (i, v) in self.v.iter().enumerate() {
            if let Some(k) = (0..D).find(|&k| !v[k].is_finite()) {
                return Err(SphError::InvalidState {
                    what: "velocity",
                    index: i,
                    value: v[k].to_f64(),
                    expected: "finite components",
                });
            }
        }
        Ok(())
    }
}

/// What [`GasSolver::diagnostics`] reports (sums in f64).
#[derive(Clone, Debug, PartialEq)]
pub struct GasDiagnostics<const D: usize> {
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The last step, s.
    pub dt: f64,
    /// Σ ½ m |v|², J.
    pub kinetic: f64,
    /// Σ m e, J.
    pub internal: f64,
    /// kinetic + internal.
    pub total: f64,
    /// Σ m v, kg m/s.
    pub momentum: [f64; D],
    /// Σ m |v|, the scale against which momentum round-off is judged.
    pub momentum_scale: f64,
    /// Smallest density.
    pub min_rho: f64,
    /// Smallest specific internal energy.
    pub min_e: f64,
    /// Largest pressure.
    pub max_p: f64,
    /// Smallest smoothing length.
    pub min_h: f64,
    /// Largest smoothing length.
    pub max_h: f64,
    /// Particles whose M fell back to the identity at the last evaluation.
    pub fallback: usize,
    /// Particles held at the continuity density floor (`GasConfig::density_floor` × the
    /// kernel sum) by the last step: where the floor binds, continuity density has drifted
    /// below what the particle's kernel sees (0 with summation density or no floor).
    pub floored: usize,
    /// Neighbour-list rebuilds so far.
    pub rebuilds: u64,
    /// Ghost particles of the current list.
    pub ghosts: usize,
    /// Entries of the real particles' Verlet lists (directed pairs within the support and
    /// skin; the pair loops visit those of them within reach).
    pub pairs: usize,
}

/// A neighbour's data, packed for the pair loops. (`repr(C)`: the AVX2 builds load x and the
/// scalars by offset. In f64 3D a record is two cache lines, aligned: the first holds what
/// the compaction to the entries within reach and the correction matrices read, x, κ²h², v
/// and V.)
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Nb<T: Real, const D: usize> {
    x: SVector<T, D>,
    /// (κ h)², the squared support radius.
    s2: T,
    v: SVector<T, D>,
    vol: T,
    m: T,
    rho: T,
    h: T,
    inv_h: T,
    /// The neighbour-side weight times P (mass form: m P; volume form: V p).
    wpr: T,
    c: T,
    pr: T,
    /// Padding to 16 scalars: the AVX2 builds load a record as four groups of four.
    pad: T,
}

impl<T: Real, const D: usize> Nb<T, D> {
    /// The squared reach of the pair of this particle A and B: A's support, or the larger of
    /// both (`VARH`).
    #[inline(always)]
    fn reach2<const VARH: bool>(&self, b: &Self) -> T {
        if VARH { self.s2.max(b.s2) } else { self.s2 }
    }
}

impl<T: Real, const D: usize> Default for Nb<T, D> {
    fn default() -> Self {
        Self {
            x: SVector::zeros(),
            v: SVector::zeros(),
            m: T::zero(),
            vol: T::zero(),
            rho: T::one(),
            h: T::one(),
            inv_h: T::one(),
            s2: T::one(),
            wpr: T::zero(),
            c: T::zero(),
            pr: T::zero(),
            pad: T::zero(),
        }
    }
}

/// The rates of one particle.
#[derive(Clone, Copy, Debug)]
struct Rate<T: Real, const D: usize> {
    drho: T,
    acc: SVector<T, D>,
    de: T,
    /// max over approaching neighbours of |μ| (for the CFL vote).
    mu: T,
    /// The lowest density continuity may give the particle: `density_floor` × its kernel sum
    /// Σ_B m_B W_AB (self included) at the evaluation (0 for summation density or no floor).
    rho_floor: T,
}

impl<T: Real, const D: usize> Default for Rate<T, D> {
    fn default() -> Self {
        Self {
            drho: T::zero(),
            acc: SVector::zeros(),
            de: T::zero(),
            mu: T::zero(),
            rho_floor: T::zero(),
        }
    }
}

/// The largest ratio of the largest to the smallest search radius for which the list is built
/// by the symmetric search (see `rebuild`).
const SYMMETRIC_SPREAD: f64 = 1.25;

/// Parallel chunk length: large enough to amortise scheduling.
const MIN_LEN: usize = 256;

/// The SPH gas solver: particles, equation of state, kernel, boundaries and time integration.
///
/// ```
/// use neighbors::lattice;
/// use sph_core::gas::{GasConfig, GasParticles, GasSolver};
/// use sph_core::{CubicSpline, IdealGas};
/// // A 2D square of gas at rest, expanding into vacuum.
/// let x = lattice::cell_centred::<f64, 2>([12, 12], 0.1, [0.0; 2]);
/// let gas = GasParticles::uniform(x, 0.1, 1.0, 2.5, 1.2);
/// let eos = IdealGas::new(1.4).unwrap();
/// let mut s = GasSolver::new(CubicSpline, eos, gas, GasConfig::default()).unwrap();
/// let e0 = s.diagnostics().total;
/// for _ in 0..50 {
///     s.step().unwrap();
/// }
/// let d = s.diagnostics();
/// assert!(d.kinetic > 0.0);
/// assert!(((d.total - e0) / e0).abs() < 1e-3);
/// assert!(d.momentum.iter().all(|p| p.abs() < 1e-12 * d.momentum_scale));
/// ```
pub struct GasSolver<T: Real, const D: usize, K, E> {
    kernel: K,
    eos: E,
    cfg: GasConfig,
    boundaries: Vec<Boundary>,
    state: GasParticles<T, D>,
    p: Vec<T>,
    c: Vec<T>,
    rates: Vec<Rate<T, D>>,
    v_half: Vec<SVector<T, D>>,
    rho_half: Vec<T>,
    e_half: Vec<T>,
    nb: Vec<Nb<T, D>>,
    m_inv: Vec<SMatrix<T, D, D>>,
    q: Vec<SMatrix<T, D, D>>,
    fallback: Vec<bool>,
    /// Terms of M from particles outside the gas (a coupled solver's), per particle; empty
    /// when there are none.
    extra_m: Vec<SMatrix<T, D, D>>,
    search: CellList<T, D>,
    list: NeighborList,
    pairs: Pairs,
    ghosts: Ghosts<T, D>,
    ext_x: Vec<SVector<T, D>>,
    radii: Vec<T>,
    x_built: Vec<SVector<T, D>>,
    h_built: Vec<T>,
    h_cap: Vec<T>,
    needs_rebuild: bool,
    burn: Option<BurnState<T>>,
    time: f64,
    step: u64,
    dt: f64,
    dt_first: f64,
    rebuilds: u64,
}

impl<T: Real, const D: usize, K: Kernel<T, D>, E: EquationOfState<T>> GasSolver<T, D, K, E>
where
    Dim<D>: DimOps<D>,
{
    /// A solver for `particles`; checks every input and evaluates the initial rates.
    pub fn new(
        kernel: K,
        eos: E,
        particles: GasParticles<T, D>,
        config: GasConfig,
    ) -> Result<Self, SphError> {
        Self::build(kernel, eos, particles, config, None)
    }

    /// A solver whose pressure follows a programmed burn (see [`ProgrammedBurn`]).
    pub fn with_burn(
        kernel: K,
        eos: E,
        particles: GasParticles<T, D>,
        config: GasConfig,
        burn: ProgrammedBurn,
    ) -> Result<Self, SphError> {
        Self::build(kernel, eos, particles, config, Some(burn))
    }

    fn build(
        kernel: K,
        eos: E,
        particles: GasParticles<T, D>,
        config: GasConfig,
        burn: Option<ProgrammedBurn>,
    ) -> Result<Self, SphError> {
        config.validate::<D>()?;
        particles.validate()?;
        for i in 0..particles.len() {
            eos.check_state(i, particles.rho[i], particles.e[i])?;
        }
        let n = particles.len();
        let mut boundaries = config.boundaries.clone();
        boundaries.resize(D, Boundary::Free);
        for (k, b) in boundaries.iter().enumerate() {
            if let Boundary::Wall { lo, hi } = *b {
                for (i, x) in particles.x.iter().enumerate() {
                    let xk = x[k].to_f64();
                    if lo.is_some_and(|w| xk < w) || hi.is_some_and(|w| xk > w) {
                        return Err(SphError::InvalidConfig {
                            what: "boundaries",
                            detail: format!(
                                "particle {i} at {xk} is outside the walls of axis {k}; expected \
                                 every particle between its walls"
                            ),
                        });
                    }
                }
            }
        }
        let burn = match burn {
            Some(b) => Some(BurnState::new(b, &particles.x, &particles.rho)?),
            None => None,
        };
        let h_cap = match config.smoothing {
            SmoothingLength::Adaptive { eta } => {
                let inv_d = 1.0 / D as f64;
                (0..n)
                    .map(|i| {
                        let h0 = eta * (particles.m[i] / particles.rho[i]).to_f64().powf(inv_d);
                        T::c((h0 * config.h_max_factor).min(T::MAX.to_f64()))
                    })
                    .collect()
            }
            SmoothingLength::Fixed => Vec::new(),
        };
        let mut s = Self {
            kernel,
            eos,
            cfg: config,
            boundaries,
            p: vec![T::zero(); n],
            c: vec![T::zero(); n],
            rates: vec![Rate::default(); n],
            v_half: particles.v.clone(),
            rho_half: particles.rho.clone(),
            e_half: particles.e.clone(),
            nb: Vec::new(),
            m_inv: vec![SMatrix::identity(); n],
            q: Vec::new(),
            fallback: vec![false; n],
            extra_m: Vec::new(),
            search: CellList::new(),
            list: NeighborList::new(),
            pairs: Pairs::default(),
            ghosts: Ghosts::default(),
            ext_x: Vec::new(),
            radii: Vec::new(),
            x_built: Vec::new(),
            h_built: Vec::new(),
            h_cap,
            needs_rebuild: true,
            burn,
            time: 0.0,
            step: 0,
            dt: 0.0,
            dt_first: 0.0,
            rebuilds: 0,
            state: particles,
        };
        s.evaluate()?;
        Ok(s)
    }

    /// The particles (positions, velocities, densities, energies, smoothing lengths).
    pub fn particles(&self) -> &GasParticles<T, D> {
        &self.state
    }

    /// The specific internal energies, to change between steps (a pressure control drives a
    /// gas this way). What is added is an energy source outside the solver's budget: the
    /// caller books it. Pressures follow at the next evaluation.
    pub fn internal_energy_mut(&mut self) -> &mut [T] {
        &mut self.state.e
    }

    /// Pressures at the last evaluation (burn fraction applied).
    pub fn pressure(&self) -> &[T] {
        &self.p
    }

    /// Sound speeds at the last evaluation.
    pub fn sound_speed(&self) -> &[T] {
        &self.c
    }

    /// Burn fractions, if there is a programmed burn.
    pub fn burn_fraction(&self) -> Option<&[T]> {
        self.burn.as_ref().map(|b| b.fraction.as_slice())
    }

    /// Dρ/Dt, Dv/Dt and De/Dt of particle `i` at the last evaluation.
    pub fn rates_of(&self, i: usize) -> (T, SVector<T, D>, T) {
        let r = &self.rates[i];
        (r.drho, r.acc, r.de)
    }

    /// M⁻¹ of every particle at the last evaluation (the identity where the fallback applied,
    /// and for standard gradients).
    pub fn correction_inverses(&self) -> &[SMatrix<T, D, D>] {
        &self.m_inv
    }

    /// Which particles fell back to the standard gradient at the last evaluation.
    pub fn fallback(&self) -> &[bool] {
        &self.fallback
    }

    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken (as in [`GasSolver::diagnostics`], without its pass over the particles).
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Neighbour-list rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// The configuration.
    pub fn config(&self) -> &GasConfig {
        &self.cfg
    }

    /// The current neighbours of real particle `i` (indices ≥ the number of particles are
    /// ghosts), ascending: every particle within κ h (1 + skin) of `i` by `i`'s or its own h.
    pub fn neighbors_of(&self, i: usize) -> &[u32] {
        self.pairs.neighbors(i)
    }

    /// Energies, momentum and extremes of the current state.
    pub fn diagnostics(&self) -> GasDiagnostics<D> {
        let s = &self.state;
        let mut d = GasDiagnostics {
            time: self.time,
            step: self.step,
            dt: self.dt,
            kinetic: 0.0,
            internal: 0.0,
            total: 0.0,
            momentum: [0.0; D],
            momentum_scale: 0.0,
            min_rho: f64::INFINITY,
            min_e: f64::INFINITY,
            max_p: f64::NEG_INFINITY,
            min_h: f64::INFINITY,
            max_h: 0.0,
            fallback: self.fallback.iter().filter(|&&f| f).count(),
            floored: s
                .rho
                .iter()
                .zip(&self.rates)
                .filter(|(rho, r)| r.rho_floor > T::zero() && **rho <= r.rho_floor)
                .count(),
            rebuilds: self.rebuilds,
            ghosts: self.ghosts.len(),
            pairs: self.pairs.total(),
        };
        for i in 0..s.len() {
            let m = s.m[i].to_f64();
            let mut v2 = 0.0;
            for k in 0..D {
                let vk = s.v[i][k].to_f64();
                v2 += vk * vk;
                d.momentum[k] += m * vk;
            }
            d.kinetic += 0.5 * m * v2;
            d.momentum_scale += m * v2.sqrt();
            d.internal += m * s.e[i].to_f64();
            d.min_rho = d.min_rho.min(s.rho[i].to_f64());
            d.min_e = d.min_e.min(s.e[i].to_f64());
            d.max_p = d.max_p.max(self.p[i].to_f64());
            d.min_h = d.min_h.min(s.h[i].to_f64());
            d.max_h = d.max_h.max(s.h[i].to_f64());
        }
        d.total = d.kinetic + d.internal;
        d
    }

    /// Re-evaluates p, c and the rates at the current state (after a step they were evaluated
    /// at the predicted state of the kick–drift–kick scheme). For checks of the semi-discrete
    /// equations; a run never needs it.
    pub fn evaluate_rates(&mut self) -> Result<(), SphError> {
        self.evaluate()
    }

    /// The step the controller would take now.
    pub fn stable_dt(&self) -> f64 {
        self.vote().0
    }

    /// The controller's step and the particle whose vote set it (the smallest index among
    /// equal votes, so the answer does not depend on the number of threads); `None` for a
    /// fixed step or when the growth limit or `dt_max` set it.
    fn vote(&self) -> (f64, Option<usize>) {
        let ts = &self.cfg.time_step;
        if let Some(dt) = ts.fixed {
            return (dt, None);
        }
        let (alpha, beta) = self.cfg.viscosity.map_or((0.0, 0.0), |v| (v.alpha, v.beta));
        let s = &self.state;
        let (vote, who) = (0..s.len())
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                let h = s.h[i].to_f64();
                let c = self.c[i].to_f64();
                let r = &self.rates[i];
                let mu = r.mu.to_f64();
                let signal = c + 1.2 * (alpha * c + beta * mu);
                let mut dt = if signal > 0.0 {
                    ts.cfl * h / signal
                } else {
                    f64::INFINITY
                };
                let a = r.acc.norm().to_f64();
                if a > 0.0 {
                    dt = dt.min(ts.force * (h / a).sqrt());
                }
                let drho = r.drho.to_f64().abs();
                if drho > 0.0 {
                    dt = dt.min(ts.density * s.rho[i].to_f64() / drho);
                }
                (dt, i)
            })
            .reduce(
                || (f64::INFINITY, usize::MAX),
                |a, b| {
                    if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
                        b
                    } else {
                        a
                    }
                },
            );
        let mut dt = vote;
        let mut limiting = (who != usize::MAX).then_some(who);
        if ts.dt_max < dt {
            dt = ts.dt_max;
            limiting = None;
        }
        if self.dt > 0.0 && ts.max_growth * self.dt < dt {
            dt = ts.max_growth * self.dt;
            limiting = None;
        }
        (dt, limiting)
    }

    /// The controller's step, or an error if it has collapsed below `collapse` × the first
    /// step (a run that would otherwise crawl forever). For drivers that shorten steps
    /// themselves (to hit output times) before calling [`GasSolver::step_with`].
    pub fn next_dt(&mut self) -> Result<f64, SphError> {
        let (dt, who) = self.vote();
        if self.dt_first == 0.0 {
            self.dt_first = dt;
        }
        let floor = self.cfg.time_step.collapse * self.dt_first;
        if dt < floor {
            return Err(SphError::TimeStepCollapse {
                dt,
                first: self.dt_first,
                particle: who,
                step: self.step,
                time: self.time,
            });
        }
        Ok(dt)
    }

    /// One step with the controller's Δt.
    pub fn step(&mut self) -> Result<f64, SphError> {
        let dt = self.next_dt()?;
        self.step_with(dt)
    }

    /// Advances to `t_end` (the last step shortened to land on it); returns the steps taken.
    pub fn advance_to(&mut self, t_end: f64) -> Result<u64, SphError> {
        let mut n = 0;
        while self.time < t_end * (1.0 - 1e-12) {
            let dt = self.next_dt()?.min(t_end - self.time);
            self.step_with(dt)?;
            n += 1;
        }
        Ok(n)
    }

    /// One kick–drift–kick step of length `dt`: [`step_begin`](Self::step_begin) (kick to the
    /// half step, drift, predicted density and energy), [`step_evaluate`](Self::step_evaluate)
    /// (p, c and the rates at tⁿ⁺¹) and [`step_end`](Self::step_end) (the closing kick). A
    /// coupled solver calls the three itself, setting [`set_extra_corrections`]
    /// (Self::set_extra_corrections) before the evaluation and adding its rates
    /// ([`add_rates`](Self::add_rates)) after it.
    pub fn step_with(&mut self, dt: f64) -> Result<f64, SphError> {
        self.step_begin(dt)?;
        self.step_evaluate()?;
        self.step_end();
        Ok(dt)
    }

    /// Kick to the half step, drift to tⁿ⁺¹ and the predicted density and energy there (the
    /// clock moves to tⁿ⁺¹).
    pub fn step_begin(&mut self, dt: f64) -> Result<(), SphError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SphError::InvalidParameter {
                name: "dt",
                value: dt,
                expected: "a finite step > 0 (the sound speed or the rates may have vanished)",
            });
        }
        let half = T::c(0.5 * dt);
        let full = T::c(dt);
        let summation = self.cfg.density == DensityForm::Summation;
        {
            let st = &mut self.state;
            let rates = &self.rates;
            // Kick to the half step, drift, and predict the end-of-step values for the rates.
            (
                st.x.par_iter_mut(),
                st.v.par_iter_mut(),
                st.rho.par_iter_mut(),
                st.e.par_iter_mut(),
                self.v_half.par_iter_mut(),
                self.rho_half.par_iter_mut(),
                self.e_half.par_iter_mut(),
                rates.par_iter(),
            )
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .for_each(|(x, v, rho, e, vh, rh, eh, r)| {
                    *vh = *v + r.acc * half;
                    *x += *vh * full;
                    *v = *vh + r.acc * half;
                    if !summation {
                        *rh = advance(*rho, r.drho, half).max(r.rho_floor);
                        *rho = advance(*rh, r.drho, half).max(r.rho_floor);
                    }
                    *eh = advance(*e, r.de, half);
                    *e = advance(*eh, r.de, half);
                });
            boundary::enforce(
                &mut st.x,
                &mut st.v,
                &mut self.v_half,
                &self.boundaries,
                false,
            );
        }
        self.time += dt;
        self.step += 1;
        self.dt = dt;
        Ok(())
    }

    /// p, c and the rates at the drifted state.
    pub fn step_evaluate(&mut self) -> Result<(), SphError> {
        self.evaluate()
    }

    /// The closing kick of the step begun by [`step_begin`](Self::step_begin).
    pub fn step_end(&mut self) {
        let half = T::c(0.5 * self.dt);
        let summation = self.cfg.density == DensityForm::Summation;
        let st = &mut self.state;
        (
            st.v.par_iter_mut(),
            st.rho.par_iter_mut(),
            st.e.par_iter_mut(),
            self.v_half.par_iter(),
            self.rho_half.par_iter(),
            self.e_half.par_iter(),
            self.rates.par_iter(),
        )
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .for_each(|(v, rho, e, vh, rh, eh, r)| {
                *v = *vh + r.acc * half;
                if !summation {
                    *rho = advance(*rh, r.drho, half).max(r.rho_floor);
                }
                *e = advance(*eh, r.de, half);
            });
    }

    /// Terms of the correction matrices M_A from particles the gas solver does not hold (a
    /// coupled solver's solid neighbours, Σ (x_B − x_A) ⊗ ∇_A W_AB V_B), one per particle,
    /// added before M is inverted in every evaluation until replaced; an empty vector removes
    /// them.
    pub fn set_extra_corrections(&mut self, m: Vec<SMatrix<T, D, D>>) -> Result<(), SphError> {
        if !m.is_empty() {
            neighbors::check_len("extra corrections", self.state.len(), m.len())?;
        }
        self.extra_m = m;
        Ok(())
    }

    /// Adds rates of particle `i` (acceleration, density rate, specific energy rate) after an
    /// evaluation: a coupled solver's terms from particles the gas solver does not hold.
    pub fn add_rates(&mut self, i: usize, acc: SVector<T, D>, drho: T, de: T) {
        let r = &mut self.rates[i];
        r.acc += acc;
        r.drho += drho;
        r.de += de;
    }

    /// Whether the neighbour list must be rebuilt before the next evaluation.
    fn list_is_stale(&self) -> bool {
        if self.needs_rebuild || self.x_built.len() != self.state.len() {
            return true;
        }
        let kappa = self.kernel.support_factor();
        let half_skin = T::c(0.5 * self.cfg.skin) * kappa;
        let s = &self.state;
        (0..s.len()).into_par_iter().with_min_len(MIN_LEN).any(|i| {
            let d = (s.x[i] - self.x_built[i]).norm();
            let grow = (s.h[i] - self.h_built[i]).max(T::zero()) * kappa;
            d + grow > half_skin * self.h_built[i]
        })
    }

    fn rebuild(&mut self) -> Result<(), SphError> {
        let n = self.state.len();
        boundary::enforce(
            &mut self.state.x,
            &mut self.state.v,
            &mut self.v_half,
            &self.boundaries,
            true,
        );
        let kappa = self.kernel.support_factor();
        let grow = T::one() + T::c(self.cfg.skin);
        let h = &self.state.h;
        let uniform = h.iter().all(|&hi| hi == h[0]);
        let band = h.iter().fold(T::zero(), |a, &b| a.max(b)) * kappa * grow;
        self.ghosts
            .build(&self.state.x, &self.boundaries, band.to_f64())?;
        let g = self.ghosts.len();
        self.ext_x.clear();
        self.ext_x.extend_from_slice(&self.state.x);
        for k in 0..g {
            let p = self.ghosts.position(k, &self.state.x);
            self.ext_x.push(p);
        }
        // The list needs B ∈ N(A) when either support reaches (`pairs`). One radius: the
        // gather rows of the real particles are that list. Radii within a factor
        // `SYMMETRIC_SPREAD` of each other: the symmetric search of the real particles' rows
        // (each queried with the largest radius, at most that factor cubed more candidates)
        // gives it directly. Otherwise (a gas expanding into vacuum): gather rows of every
        // particle, ghosts included, made symmetric by adding their transpose. All three give
        // the same list.
        let (radius, symmetric) = if uniform {
            (Radius::Uniform(band), false)
        } else {
            self.radii.clear();
            self.radii.extend(h.iter().map(|&hi| hi * kappa * grow));
            for k in 0..g {
                let r = self.radii[self.ghosts.src[k] as usize];
                self.radii.push(r);
            }
            let h_min = h.iter().fold(T::MAX, |a, &b| a.min(b));
            let spread = band / (h_min * kappa * grow);
            (
                Radius::PerParticle(&self.radii),
                spread <= T::c(SYMMETRIC_SPREAD),
            )
        };
        let (mode, rows) = match (uniform, symmetric) {
            (true, _) => (SearchMode::Gather, n),
            (false, true) => (SearchMode::Symmetric, n),
            (false, false) => (SearchMode::Gather, n + g),
        };
        self.search
            .find_rows_into(&self.ext_x, radius, mode, rows, &mut self.list)?;
        if uniform || symmetric {
            self.pairs.copy_rows(&self.list, n);
        } else {
            self.pairs.symmetrise(&self.list, n);
        }
        self.x_built.clear();
        self.x_built.extend_from_slice(&self.state.x);
        self.h_built.clear();
        self.h_built.extend_from_slice(&self.state.h);
        self.nb.resize(n + g, Nb::default());
        self.q.resize(n + g, SMatrix::identity());
        self.needs_rebuild = false;
        self.rebuilds += 1;
        Ok(())
    }

    /// Fills the packed neighbour data of the ghosts from their sources.
    fn fill_ghosts(&mut self) {
        let n = self.state.len();
        let (real, ghost) = self.nb.split_at_mut(n);
        let gh = &self.ghosts;
        let x = &self.state.x;
        ghost
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(k, g)| {
                let src = &real[gh.src[k] as usize];
                *g = Nb {
                    x: gh.position(k, x),
                    v: gh.vector(k, &src.v),
                    ..*src
                };
            });
    }

    /// Evaluates p, c and the rates at the current state.
    fn evaluate(&mut self) -> Result<(), SphError> {
        let n = self.state.len();
        // 1. Smoothing lengths from the density.
        if let SmoothingLength::Adaptive { eta } = self.cfg.smoothing {
            let eta = T::c(eta);
            let inv_d = T::c(1.0 / D as f64);
            let st = &mut self.state;
            (
                st.h.par_iter_mut(),
                st.m.par_iter(),
                st.rho.par_iter(),
                self.h_cap.par_iter(),
            )
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .for_each(|(h, &m, &rho, &cap)| *h = (eta * (m / rho).powf(inv_d)).min(cap));
        }
        // 2. Neighbours.
        if self.list_is_stale() {
            self.rebuild()?;
        }
        // 3. The packed neighbour data, the density, the burn fraction and the equation of
        // state: per particle its record's geometry, p and c, then the record's rest. Under
        // continuity density ρ is known and one pass does all three; summation density needs
        // every record's geometry before any density, so the geometry has its own pass there.
        let summation = self.cfg.density == DensityForm::Summation;
        if summation {
            let (st, kernel) = (&self.state, &self.kernel);
            self.nb[..n]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, b)| pack_geometry(b, st, kernel, i));
            self.fill_ghosts();
            let (nb, list, kernel) = (&self.nb, &self.pairs, &self.kernel);
            self.state
                .rho
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(a, rho)| {
                    let na = &nb[a];
                    let mut s = na.m * kernel.w(T::zero(), na.h);
                    for &j in list.neighbors(a) {
                        let b = &nb[j as usize];
                        s += b.m * kernel.w((na.x - b.x).norm(), na.h);
                    }
                    *rho = s;
                });
        }
        if let Some(b) = &mut self.burn {
            b.update(self.time, &self.state.rho);
        }
        let vol = self.cfg.form == PressureForm::Volume;
        let bad = {
            let (st, kernel, eos) = (&self.state, &self.kernel, &self.eos);
            let burn = self.burn.as_ref().map(|b| b.fraction.as_slice());
            (
                self.nb[..n].par_iter_mut(),
                self.p.par_iter_mut(),
                self.c.par_iter_mut(),
            )
                .into_par_iter()
                .enumerate()
                .with_min_len(MIN_LEN)
                .filter_map(|(i, (b, p, c))| {
                    if !summation {
                        pack_geometry(b, st, kernel, i);
                    }
                    let rho = st.rho[i];
                    let (pi, c2) = eos.pressure_and_sound_speed2(rho, st.e[i]);
                    *p = match burn {
                        Some(f) => f[i] * pi,
                        None => pi,
                    };
                    // A NaN c² stays NaN and is reported below.
                    *c = if c2 >= T::zero() {
                        c2.sqrt()
                    } else {
                        -T::one()
                    };
                    b.rho = rho;
                    b.vol = b.m / rho;
                    b.pr = if vol { *p } else { *p / (rho * rho) };
                    b.wpr = if vol { b.vol * b.pr } else { b.m * b.pr };
                    b.c = *c;
                    (!(*c >= T::zero() && c.is_finite())).then_some(i)
                })
                .min()
        };
        if let Some(i) = bad {
            let st = &self.state;
            let (rho, e) = (st.rho[i], st.e[i]);
            if !(rho.is_finite() && rho > T::zero()) {
                return Err(SphError::NonFinite {
                    field: "density",
                    index: i,
                    step: self.step,
                    time: self.time,
                });
            }
            if !e.is_finite() {
                return Err(SphError::NonFinite {
                    field: "specific internal energy",
                    index: i,
                    step: self.step,
                    time: self.time,
                });
            }
            return Err(SphError::NonPhysicalSoundSpeed {
                eos: self.eos.name(),
                params: self.eos.describe(),
                index: i,
                rho: rho.to_f64(),
                e: e.to_f64(),
                c2: self.eos.sound_speed2(rho, e).to_f64(),
            });
        }
        self.fill_ghosts();
        // 4. The entries within reach, once for both pair loops.
        let var_h = !matches!(self.cfg.smoothing, SmoothingLength::Fixed)
            || self.state.h.iter().any(|&h| h != self.state.h[0]);
        {
            let (nb, pairs) = (&self.nb, &mut self.pairs);
            if var_h {
                pairs.compact(&|a, row, out| within_reach_dispatch::<T, D, true>(nb, row, a, out));
            } else {
                pairs.compact(&|a, row, out| within_reach_dispatch::<T, D, false>(nb, row, a, out));
            }
        }
        // 5. Correction matrices.
        let corrected = self.cfg.gradient == GradientForm::Corrected;
        if corrected {
            self.corrections();
        }
        // 6. Rates.
        let visc = self.cfg.viscosity.is_some();
        macro_rules! pass {
            ($($c:literal $h:literal $v:literal $w:literal),*) => {
                match (corrected, var_h, visc, vol) {
                    $(($c, $h, $v, $w) => self.rates_pass::<$c, $h, $v, $w>(),)*
                }
            };
        }
        let bad = pass!(
            true true true true, true true true false, true true false true, true true false false,
            true false true true, true false true false, true false false true, true false false false,
            false true true true, false true true false, false true false true, false true false false,
            false false true true, false false true false, false false false true, false false false false
        );
        if let Some(i) = bad {
            return Err(SphError::NonFinite {
                field: "rates (acceleration, density or energy rate)",
                index: i,
                step: self.step,
                time: self.time,
            });
        }
        Ok(())
    }

    /// M_A (Eq. 29) = −Σ_B V_B (W′/r)(h_A) x_AB ⊗ x_AB, its inverse with the fallback, and
    /// q_A = P_A M_A⁻¹ for the neighbours' terms.
    fn corrections(&mut self) {
        let n = self.state.len();
        let (nb, list, kernel) = (&self.nb, &self.pairs, &self.kernel);
        let rcond_min = T::c(self.cfg.rcond_min);
        let inv_max = if self.cfg.m_min > 0.0 {
            T::c((D as f64).sqrt() / self.cfg.m_min)
        } else {
            T::MAX
        };
        let extra = &self.extra_m;
        let (real_q, ghost_q) = self.q.split_at_mut(n);
        (
            self.m_inv.par_iter_mut(),
            real_q.par_iter_mut(),
            self.fallback.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(a, (minv, q, fb))| {
                let mut m = moment_dispatch(kernel, nb, list.within(a), a);
                if let Some(e) = extra.get(a) {
                    m += e;
                }
                let inv = match Dim::<D>::inverse(&m) {
                    Some(inv)
                        if rcond_of_inverse(&m, &inv) >= rcond_min && inv.norm() <= inv_max =>
                    {
                        Some(inv)
                    }
                    _ => None,
                };
                *fb = inv.is_none();
                *minv = inv.unwrap_or_else(SMatrix::identity);
                // The neighbour-side factor of the rate pass, weight included.
                *q = *minv * nb[a].wpr;
            });
        let gh = &self.ghosts;
        ghost_q
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(k, q)| *q = gh.tensor(k, &real_q[gh.src[k] as usize]));
    }

    /// The rates of every particle; returns the first whose rates are not finite.
    fn rates_pass<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
        &mut self,
    ) -> Option<usize> {
        let (alpha, beta, eps) = self
            .cfg
            .viscosity
            .map_or((T::zero(), T::zero(), T::zero()), |v| {
                (T::c(v.alpha), T::c(v.beta), T::c(v.epsilon))
            });
        let floor = if self.cfg.density == DensityForm::Continuity {
            T::c(self.cfg.density_floor)
        } else {
            T::zero()
        };
        let ctx = RateContext {
            kernel: &self.kernel,
            nb: &self.nb,
            q: &self.q,
            m_inv: &self.m_inv,
            alpha,
            beta,
            eps2: eps * eps,
            floor,
        };
        let list = &self.pairs;
        self.rates
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .filter_map(|(a, out)| {
                let r = ctx.rates_dispatch::<CORR, VARH, VISC, VOL>(list.within(a), a);
                *out = r;
                let finite =
                    r.drho.is_finite() && r.de.is_finite() && r.acc.iter().all(|a| a.is_finite());
                (!finite).then_some(a)
            })
            .min()
    }
}

/// What the rate pass of every particle shares.
struct RateContext<'a, T: Real, const D: usize, K> {
    kernel: &'a K,
    nb: &'a [Nb<T, D>],
    q: &'a [SMatrix<T, D, D>],
    m_inv: &'a [SMatrix<T, D, D>],
    alpha: T,
    beta: T,
    /// ε² of the viscosity's regulariser.
    eps2: T,
    /// `density_floor` under continuity density, else 0 (no floor).
    floor: T,
}

/// The sums of a particle's rate pass (one part of them, see [`moment`]).
#[derive(Clone, Copy)]
struct RateSums<T: Real, const D: usize> {
    /// Σ_B m_B W(r/h_A, 1) (the density floor's kernel sum, self included in part 0).
    kernel_sum: T,
    /// Σ_B v_AB ⊗ w_B (corrected gradients).
    g_mat: SMatrix<T, D, D>,
    /// Σ_B v_AB · w_B (standard gradients).
    drho: T,
    /// Σ_B w_B, w_B = (V_B or m_B) g_A.
    s: SVector<T, D>,
    /// Σ_B of the neighbours' pressure terms.
    fb: SVector<T, D>,
    /// Σ_B of the viscous accelerations.
    fv: SVector<T, D>,
    /// Σ_B of the viscous heating.
    heat: T,
}

impl<T: Real, const D: usize> RateSums<T, D> {
    fn zero() -> Self {
        Self {
            kernel_sum: T::zero(),
            g_mat: SMatrix::zeros(),
            drho: T::zero(),
            s: SVector::zeros(),
            fb: SVector::zeros(),
            fv: SVector::zeros(),
            heat: T::zero(),
        }
    }
}

impl<T: Real, const D: usize> core::ops::Add for RateSums<T, D> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            kernel_sum: self.kernel_sum + o.kernel_sum,
            g_mat: self.g_mat + o.g_mat,
            drho: self.drho + o.drho,
            s: self.s + o.s,
            fb: self.fb + o.fb,
            fv: self.fv + o.fv,
            heat: self.heat + o.heat,
        }
    }
}

impl<T: Real, const D: usize, K: Kernel<T, D>> RateContext<'_, T, D, K> {
    /// Particle `a`'s rates by the AVX-512 or the AVX2 build where one applies, else by the
    /// portable one.
    #[inline(always)]
    fn rates_dispatch<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
        &self,
        within: &[u32],
        a: usize,
    ) -> Rate<T, D> {
        #[cfg(target_arch = "x86_64")]
        if let Some(r) = simd512::rates_f64x3::<T, D, K, CORR, VARH, VISC, VOL>(self, within, a) {
            return r;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(r) = simd::rates_f64x3::<T, D, K, CORR, VARH, VISC, VOL>(self, within, a) {
            return r;
        }
        self.rates::<CORR, VARH, VISC, VOL>(within, a)
    }

    /// Particle `a`'s rates over the entries of its row within reach of the pair (`within`,
    /// from [`within_reach`]): the portable build. The sums are taken by position (see
    /// [`moment`]).
    fn rates<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
        &self,
        within: &[u32],
        a: usize,
    ) -> Rate<T, D> {
        let mut parts = [RateSums::zero(); 4];
        parts[0].kernel_sum = self.kernel_sum_init(a);
        let mut mu_max = T::zero();
        for (c, &j) in within.iter().enumerate() {
            self.entry::<CORR, VARH, VISC, VOL>(a, j as usize, &mut parts[c % 4], &mut mu_max);
        }
        self.finish::<CORR, VOL>(a, sum_parts(parts), mu_max)
    }

    /// Part 0's kernel sum starts with A's own term m_A W(0, 1) when the floor is on.
    #[inline(always)]
    fn kernel_sum_init(&self, a: usize) -> T {
        if self.floor > T::zero() {
            self.nb[a].m * self.kernel.w(T::zero(), T::one())
        } else {
            T::zero()
        }
    }

    /// Entry B = `j` of A's row added to `sums` (nothing outside both supports).
    #[inline(always)]
    fn entry<const CORR: bool, const VARH: bool, const VISC: bool, const VOL: bool>(
        &self,
        a: usize,
        j: usize,
        sums: &mut RateSums<T, D>,
        mu_max: &mut T,
    ) {
        let (na, b, kernel) = (&self.nb[a], &self.nb[j], self.kernel);
        let half = T::c(0.5);
        let x_ab = na.x - b.x;
        let r2 = norm2(&x_ab);
        if r2 >= na.reach2::<VARH>(b) {
            return;
        }
        let r = r2.sqrt();
        let inv_r = T::one() / r;
        if self.floor > T::zero() {
            // Σ_B m_B W(r, h_A) = h_A^−D Σ_B m_B W(r/h_A, 1): no division per pair.
            sums.kernel_sum += b.m * kernel.w(r * na.inv_h, T::one());
        }
        let g_a = x_ab * kernel.dw_dr_over_r_fast(r, inv_r, na.inv_h);
        let g_b = if VARH {
            x_ab * (-kernel.dw_dr_over_r_fast(r, inv_r, b.inv_h))
        } else {
            -g_a
        };
        let v_ab = na.v - b.v;
        let wt = if VOL { b.vol } else { b.m };
        let w = g_a * wt;
        if CORR {
            sums.g_mat += SMatrix::from_fn(|i, k| v_ab[i] * w[k]);
            sums.fb += mat_vec(&self.q[j], &g_b);
        } else {
            sums.drho += dot(&v_ab, &w);
            sums.fb += g_b * b.wpr;
        }
        sums.s += w;
        if VISC {
            let vx = dot(&v_ab, &x_ab);
            if vx < T::zero() {
                let hbar = half * (na.h + b.h);
                // μ with v_AB = v_B − v_A, x_AB = x_B − x_A: the same product.
                let mu = hbar * vx / (r2 + self.eps2 * hbar * hbar);
                let cbar = half * (na.c + b.c);
                let rhobar = half * (na.rho + b.rho);
                let pi = (-self.alpha * cbar * mu + self.beta * mu * mu) / rhobar;
                let gbar = (g_a - g_b) * half;
                sums.fv -= gbar * (b.m * pi);
                sums.heat += half * b.m * pi * dot(&v_ab, &gbar);
                *mu_max = mu_max.max(-mu);
            }
        }
    }

    /// Particle `a`'s rates from its sums.
    #[inline(always)]
    fn finish<const CORR: bool, const VOL: bool>(
        &self,
        a: usize,
        sums: RateSums<T, D>,
        mu_max: T,
    ) -> Rate<T, D> {
        let na = &self.nb[a];
        let (press, mut drho) = if CORR {
            let m_inv = &self.m_inv[a];
            (
                sums.fb - m_inv * (sums.s * na.pr),
                m_inv.component_mul(&sums.g_mat).sum(),
            )
        } else {
            (sums.fb - sums.s * na.pr, sums.drho)
        };
        let mut out = Rate::default();
        if VOL {
            // nb.pr holds p here: a = −(1/ρ_A) Σ V_B [...], Dρ/Dt = ρ_A Σ V_B (...).
            out.acc = press / na.rho + sums.fv;
            drho *= na.rho;
            out.de = na.pr / (na.rho * na.rho) * drho + sums.heat;
        } else {
            out.acc = press + sums.fv;
            out.de = na.pr * drho + sums.heat;
        }
        // At the floor the density stops falling; the energy keeps its pressure work.
        let inv_hd = match D {
            1 => na.inv_h,
            2 => na.inv_h * na.inv_h,
            _ => na.inv_h * na.inv_h * na.inv_h,
        };
        let floored = self.floor > T::zero();
        out.rho_floor = self.floor * sums.kernel_sum * inv_hd;
        out.drho = if floored && na.rho <= out.rho_floor && drho < T::zero() {
            T::zero()
        } else {
            drho
        };
        out.mu = mu_max;
        out
    }
}

/// The geometry of particle `i`'s packed record: x, v, m, h, 1/h and (κ h)².
#[inline(always)]
fn pack_geometry<T: Real, const D: usize, K: Kernel<T, D>>(
    b: &mut Nb<T, D>,
    st: &GasParticles<T, D>,
    kernel: &K,
    i: usize,
) {
    b.x = st.x[i];
    b.v = st.v[i];
    b.m = st.m[i];
    b.h = st.h[i];
    b.inv_h = T::one() / st.h[i];
    let support = kernel.support_radius(st.h[i]);
    b.s2 = support * support;
}

/// a · b as ((a₀ b₀ + a₁ b₁) + a₂ b₂) (the AVX2 builds' order).
#[inline(always)]
fn dot<T: Real, const D: usize>(a: &SVector<T, D>, b: &SVector<T, D>) -> T {
    let mut s = a[0] * b[0];
    for k in 1..D {
        s += a[k] * b[k];
    }
    s
}

/// m x with each component as [`dot`] of a row and x.
#[inline(always)]
fn mat_vec<T: Real, const D: usize>(m: &SMatrix<T, D, D>, x: &SVector<T, D>) -> SVector<T, D> {
    SVector::from_fn(|i, _| {
        let mut s = m[(i, 0)] * x[0];
        for k in 1..D {
            s += m[(i, k)] * x[k];
        }
        s
    })
}

/// `moment` by the AVX-512 or the AVX2 build where one applies, else by the portable one.
#[inline(always)]
fn moment_dispatch<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    nb: &[Nb<T, D>],
    within: &[u32],
    a: usize,
) -> SMatrix<T, D, D> {
    #[cfg(target_arch = "x86_64")]
    if let Some(m) = simd512::moment_f64x3::<T, D, K>(nb, within, a) {
        return m;
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(m) = simd::moment_f64x3(kernel, nb, within, a) {
        return m;
    }
    moment(kernel, nb, within, a)
}

/// M_A of Eq. (29) without the terms from outside the gas, over the entries of A's row within
/// reach of the pair (`within`, from [`within_reach`]; the terms outside A's own support are
/// zero): the portable build. Like every sum of the pair loops it is taken by position: the
/// c-th entry within reach into part c mod 4, and the four parts added at the end
/// ([`sum_parts`]). The AVX2 builds hold the parts as the four lanes of their registers, one
/// entry per lane (the AVX-512 builds add a group's two halves of four lanes in turn), so the
/// builds are bitwise equal; and since only entries within reach
/// count, the sums do not depend on the Verlet skin (the entries beyond both supports).
fn moment<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    nb: &[Nb<T, D>],
    within: &[u32],
    a: usize,
) -> SMatrix<T, D, D> {
    let na = &nb[a];
    let mut parts = [SMatrix::<T, D, D>::zeros(); 4];
    for (c, &j) in within.iter().enumerate() {
        if let Some(t) = moment_term(kernel, na, &nb[j as usize]) {
            parts[c % 4] -= t;
        }
    }
    sum_parts(parts)
}

/// [`within_reach`] by the AVX-512 or the AVX2 build where one applies, else by the portable
/// one.
#[inline(always)]
fn within_reach_dispatch<T: Real, const D: usize, const VARH: bool>(
    nb: &[Nb<T, D>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if let Some(m) = simd512::within_reach_f64x3::<T, D, VARH>(nb, row, a, out) {
        return m;
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(m) = simd::within_reach_f64x3::<T, D, VARH>(nb, row, a, out) {
        return m;
    }
    within_reach::<T, D, VARH>(nb, row, a, out)
}

/// The entries of A's row within reach of the pair (A's support, or with `VARH` the larger of
/// both), in row order, to the front of `out` (as long as the row); returns how many. Both
/// pair loops run over these (`Pairs::within`).
#[inline(always)]
fn within_reach<T: Real, const D: usize, const VARH: bool>(
    nb: &[Nb<T, D>],
    row: &[u32],
    a: usize,
    out: &mut [u32],
) -> usize {
    // Branch-free: every entry is written, and the end advances past the kept ones only (the
    // test fails for about a third of a Verlet list's entries, unpredictably).
    let na = &nb[a];
    let mut m = 0;
    for &j in row {
        let b = &nb[j as usize];
        let reach2 = na.reach2::<VARH>(b);
        out[m] = j;
        m += usize::from(!(norm2(&(na.x - b.x)) >= reach2));
    }
    m
}

/// V_B (W′/r)(h_A) x_AB ⊗ x_AB, the term of M_A that B subtracts, if B is within A's support.
#[inline(always)]
fn moment_term<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    na: &Nb<T, D>,
    b: &Nb<T, D>,
) -> Option<SMatrix<T, D, D>> {
    let x_ab = na.x - b.x;
    let r2 = norm2(&x_ab);
    if r2 >= na.s2 {
        return None;
    }
    let r = r2.sqrt();
    let f = kernel.dw_dr_over_r_fast(r, T::one() / r, na.inv_h) * b.vol;
    let y = x_ab * f;
    // Symmetric by construction: entry (i, k) and (k, i) are both y_min(i,k) x_max(i,k), the
    // upper triangle's product (the AVX2 build forms only those).
    Some(SMatrix::from_fn(|i, k| y[i.min(k)] * x_ab[i.max(k)]))
}

/// ((p₀ + p₁) + p₂) + p₃: the parts of a sum by position, added.
#[inline(always)]
fn sum_parts<X: Copy + core::ops::Add<Output = X>>(p: [X; 4]) -> X {
    ((p[0] + p[1]) + p[2]) + p[3]
}

/// |x|² as ((x₀² + x₁²) + x₂²) (the AVX2 builds' order).
#[inline(always)]
fn norm2<T: Real, const D: usize>(x: &SVector<T, D>) -> T {
    let mut s = x[0] * x[0];
    for k in 1..D {
        s += x[k] * x[k];
    }
    s
}

/// q + Δt q̇, except where that would remove more than half of q: there
/// q · ½ exp(1 − 2x) with x = −Δt q̇/q, which continues q (1 − x) with the same value and slope
/// at x = ½ and stays positive for any step (a positivity guard for near-vacuum particles and
/// strong rarefactions; the time-step votes keep x ≤ 0.1 in ordinary steps, where the update is
/// the plain second-order one).
#[inline(always)]
fn advance<T: Real>(q: T, rate: T, dt: T) -> T {
    let dq = rate * dt;
    let half = T::c(0.5);
    if dq >= -half * q {
        q + dq
    } else {
        let x = -dq / q;
        q * half * (T::one() - x - x).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CubicSpline, IdealGas};
    use neighbors::lattice;

    /// A state that goes bad in the middle of the particle range is reported at that particle
    /// (the packing pass's min-reduction, like a first-position search), with the field named.
    #[test]
    fn a_bad_particle_is_named_by_its_index() {
        let x = lattice::cell_centred::<f64, 2>([10, 10], 0.1, [0.0; 2]);
        let gas = GasParticles::uniform(x, 0.1, 1.0, 2.5, 1.2);
        let eos = IdealGas::new(1.4).unwrap();
        let mut s = GasSolver::new(CubicSpline, eos, gas, GasConfig::default()).unwrap();
        s.step().unwrap();
        s.internal_energy_mut()[57] = f64::NAN;
        s.internal_energy_mut()[83] = f64::NAN;
        let e = s.evaluate_rates().unwrap_err();
        assert!(
            matches!(
                e,
                SphError::NonFinite {
                    field: "specific internal energy",
                    index: 57,
                    ..
                }
            ),
            "{e}"
        );
    }
}
