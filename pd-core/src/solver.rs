//! The correspondence peridynamics solver: kinematics, material update, forces (with optional
//! artificial viscosity and zero-energy-mode stabilisation), bond breaking, explicit time
//! integration and the energy budget.
//!
//! One explicit step (velocity Verlet) from tⁿ to tⁿ⁺¹:
//! 1. half kick and drift: v ← v + ½Δt a, Δu = Δt v (velocity constraints applied), u ← u + Δu;
//! 2. ∇Δu (Eq. 69) from the displacement increments, never from differences of positions
//!    (PAPER-NOTES, Precision);
//! 3. the material update from (∇uⁿ, ∇Δu) with the Hughes–Winget increment (Eqs. 67–76),
//!    then ∇uⁿ⁺¹ = ∇uⁿ + ∇Δu;
//! 4. optional bond breaking; shape tensors of damaged particles recomputed;
//! 5. forces: P = J σ F⁻ᵀ, the force state T = ω P K⁻¹ ξ (Eq. 5) and the force density of
//!    Eq. (4), L_A = Σ_B [ω_A V_B P_A K_A⁻¹ + ω_B V_B P_B K_B⁻¹] ξ, plus viscosity and
//!    stabilisation; a = (L + b)/ρ₀;
//! 6. half kick v ← v + ½Δt a.
//!
//! Every pass is a gather over each particle's own bonds, in parallel over particles: no
//! particle writes another's data and no floating-point sum depends on the thread count, so
//! results are bitwise identical for 1 and N threads.

use crate::loads::{Constraint, Load, RigidCylinder, RigidWall};
use crate::{Body, Bonds, PdError, ShapeRule, ShapeTensors, gradient};
use bond_loop::BondLoop;
use constitutive::{ConstitutiveModel, StepKinematics};
use lanes::Lanes;
use nalgebra::{Matrix3, SMatrix, SVector};
use neighbors::{Dim, DimOps, Real};
use rayon::prelude::*;

/// Monaghan artificial viscosity between particle pairs (Eqs. 11–17 with PAPER-NOTES'
/// readings: v_AB = v_B − v_A, c̄ the mean sound speed, regulariser ε = 0.1 δ̄).
///
/// For an approaching pair (v_AB · x_AB < 0), φ_AB = δ̄ v_AB·x_AB / (|x_AB|² + (ε δ̄)²) and
/// Π_AB = (−α c̄ φ + β φ²) / ρ̄ (Eqs. 11–12). Eq. (18) is not dimensionally consistent as
/// printed; we use the pairwise viscous pressure q_AB = ρ_A ρ_B Π_AB acting along the bond,
/// with the force density on A
///
/// f_A = −Σ_B q_AB κ̄_AB ω̄_AB V_B x_AB,   κ̄ = ½ (D/m_A + D/m_B),  ω̄ = ½ (ω_A + ω_B),
///
/// where m = tr K, so that D/m is the isotropic part of K⁻¹ and the term is the SPH
/// viscosity −Σ m_B Π ∇̃W through the equivalence of Sec. 3.3. The pair forces are equal and
/// opposite (momentum is conserved exactly), vanish for separating pairs, and dissipate:
/// their power q κ̄ ω̄ V_A V_B x_AB·v_AB is never positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viscosity<T> {
    /// α of Eq. (11) (the paper uses 1).
    pub alpha: T,
    /// β of Eq. (11) (the paper uses 1).
    pub beta: T,
    /// ε of the regulariser ε δ̄ in Eq. (12) (the paper uses 0.1).
    pub epsilon: T,
}

impl<T: Real> Default for Viscosity<T> {
    fn default() -> Self {
        Self {
            alpha: T::one(),
            beta: T::one(),
            epsilon: T::c(0.1),
        }
    }
}

/// Zero-energy-mode control: a force on the non-affine part of the deformation,
/// z⟨ξ⟩ = Y⟨ξ⟩ − F ξ = (u_B − u_A) − ∇u_A ξ, which is zero for any affine deformation, so
/// homogeneous answers are untouched. Two forms ([`StabilizationForm`]), each with a
/// dimensionless coefficient C.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stabilization<T> {
    /// The coefficient C.
    pub coefficient: T,
    /// Which force.
    pub form: StabilizationForm,
}

impl<T> Stabilization<T> {
    /// Silling's (2017) force with coefficient `c`.
    pub fn silling(c: T) -> Self {
        Self {
            coefficient: c,
            form: StabilizationForm::Silling,
        }
    }

    /// Littlewood's hourglass force with coefficient `c`.
    pub fn littlewood(c: T) -> Self {
        Self {
            coefficient: c,
            form: StabilizationForm::Littlewood,
        }
    }
}

/// The two zero-energy-mode controls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StabilizationForm {
    /// After Silling (2017): the force state T_s⟨ξ⟩ = (G / m_A) ω(|ξ|) z⟨ξ⟩ with
    /// G = C · D · M (M the P-wave modulus, m_A = tr K_A). It derives from the energy
    /// W_s = (G / 2m) Σ ω |z|² V (the term through F vanishes because Σ ω z ⊗ ξ V = 0 by the
    /// definition of F), so it conserves energy, and the budget books W_s as a state function.
    /// C = 1 makes a non-affine mode about as stiff as an affine one; 0.01–0.1 is the usual
    /// range.
    Silling,
    /// After Littlewood (Peridigm's correspondence materials): a penalty along the deformed
    /// bond y = ξ + u_B − u_A on the stretch of the non-affine vector along it, s = z · ŷ / |ξ|,
    ///
    /// L_A += Σ_B [c_A ω_A (z_A · y) + c_B ω_B (z_B · y)] y V_B / (|ξ| |y|²),
    ///
    /// with z_B the same bond seen from B's deformation gradient, and the micromodulus
    /// c_A = C · 2D² K / Σ_B ω_A |ξ| V_B, the stiffness of a bond-based material of bulk
    /// modulus K on A's reference family (K the material's bulk modulus; for ω = 1 on a full
    /// sphere this is 18 K / (π δ⁴)). Each bond then pulls like a bond-based bond of that
    /// micromodulus stretched by s, and C is dimensionless. (Peridigm's
    /// `computeHourglassForce` multiplies c s by y instead of ŷ, a force a length too large, so
    /// that its coefficient depends on the length unit and the horizon; ours does not.) The pair
    /// terms are equal and opposite, so momentum is conserved. The force is not the gradient
    /// of an energy (F depends on the bonds it penalises), so the budget books its work,
    /// −∫ L_h · du, trapezoidal in the force. It resists only the longitudinal part of a
    /// non-affine motion.
    Littlewood,
}

/// Bond breaking criteria; a bond breaks for good when any criterion is met, at both ends in
/// the same step (each end evaluates the same symmetric quantity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damage<T> {
    /// Critical bond stretch s = |η|/|ξ| − 1.
    pub critical_stretch: Option<T>,
    /// Critical equivalent plastic strain at either end of the bond.
    pub critical_plastic_strain: Option<T>,
    /// Erosion: a particle whose volume ratio J = det F would fall below this in a step is
    /// crushed — all its bonds break (so it carries no stress and, having no family, no
    /// viscosity: it flies on ballistically, still felt by contact and a coupled gas) instead
    /// of reaching the material update with a near-singular or inverted F. The volumetric
    /// erosion of element codes (LS-DYNA's `*MAT_ADD_EROSION`), for soils driven far past any
    /// compaction their elastic law can resist (a blast's near field). In (0, 1).
    pub critical_jacobian: Option<T>,
}

/// What the solver simulates beyond the bare correspondence forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options<T> {
    /// Artificial viscosity, if any.
    pub viscosity: Option<Viscosity<T>>,
    /// Zero-energy-mode control, if any.
    pub stabilization: Option<Stabilization<T>>,
    /// Bond breaking, if any.
    pub damage: Option<Damage<T>>,
    /// Mass-proportional damping coefficient c (1/s): a force −c ρ₀ v per unit volume (the
    /// damping of Sec. 5.2, used to reach a steady state).
    pub damping: Option<T>,
    /// The rule for ill-conditioned shape tensors.
    pub shape_rule: ShapeRule<T>,
}

impl<T: Real> Options<T> {
    /// Bare correspondence forces in `d` dimensions.
    pub fn bare(d: usize) -> Self {
        Self {
            viscosity: None,
            stabilization: None,
            damage: None,
            damping: None,
            shape_rule: ShapeRule::new(d),
        }
    }
}

/// The energy budget, accumulated in f64 in a fixed order (deterministic).
///
/// Per unit of the body, in J: kinetic energy; the stress work done on the material (elastic
/// energy stored plus plastic dissipation); plastic dissipation alone; the stabilisation
/// energy (a state function); viscous dissipation; kinetic energy removed by rigid walls; work
/// of the external loads; work of the velocity constraints (their reactions, and the kinetic
/// energy a prescribed velocity that changes puts in). [`Energies::balance`]
/// is conserved by the exact dynamics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Σ ½ ρ₀ V |v|².
    pub kinetic: f64,
    /// Σ V ∫ J σ : d dt (stored elastic energy + plastic dissipation).
    pub internal_work: f64,
    /// Σ V ∫ J σ : dεᵖ.
    pub plastic_dissipation: f64,
    /// Σ V W_s for Silling's stabilisation (a state function); the work done against
    /// Littlewood's hourglass force, accumulated, for that one.
    pub stabilization: f64,
    /// Viscous dissipation.
    pub viscous_dissipation: f64,
    /// Kinetic energy removed at rigid walls.
    pub wall_dissipation: f64,
    /// Energy removed by mass-proportional damping.
    pub damping_dissipation: f64,
    /// Work of external loads.
    pub external_work: f64,
    /// Work of the constraints: their reactions, and ½ m (v₁² − v₀²) of each change of a
    /// prescribed velocity.
    pub constraint_work: f64,
    /// Work of a coupled solver's forces ([`PdSolver::add_coupling_force`]; included in
    /// `external_work`).
    pub coupling_work: f64,
    /// Potential of the short-range contact forces ([`Contact`]).
    pub contact: f64,
}

impl Energies {
    /// kinetic + internal + stabilisation + contact + viscous + wall − external − constraint:
    /// constant in time for the exact dynamics.
    pub fn balance(&self) -> f64 {
        self.kinetic
            + self.internal_work
            + self.stabilization
            + self.contact
            + self.viscous_dissipation
            + self.wall_dissipation
            + self.damping_dissipation
            - self.external_work
            - self.constraint_work
    }

    /// Stored elastic strain energy (internal work less plastic dissipation).
    pub fn strain(&self) -> f64 {
        self.internal_work - self.plastic_dissipation
    }
}

/// A correspondence peridynamic body in motion.
pub struct PdSolver<T: Real, const D: usize, M: ConstitutiveModel<T, D>>
where
    Dim<D>: DimOps<D>,
{
    body: Body<T, D>,
    bonds: Bonds<T, D>,
    /// Shape tensors of the real particles, then of the images.
    shape: ShapeTensors<T, D>,
    /// Number of real particles; per-particle arrays that bonds index into have the images
    /// appended after them.
    n: usize,
    /// Horizons, images included.
    horizon: Vec<T>,
    model: M,
    options: Options<T>,
    constraints: Vec<Constraint<T, D>>,
    /// Per particle and component: index of the constraint prescribing it, or u32::MAX.
    constrained: Vec<[u32; D]>,
    loads: Vec<Load<T, D>>,
    walls: Vec<RigidWall<T, D>>,
    cylinders: Vec<RigidCylinder<T, D>>,
    time: f64,
    steps: u64,
    /// Displacements (images included).
    u: Vec<SVector<T, D>>,
    /// Velocities (images included).
    v: Vec<SVector<T, D>>,
    /// Accelerations.
    a: Vec<SVector<T, D>>,
    /// Displacement gradients ∇u = F − I (images included).
    grad_u: Vec<SMatrix<T, D, D>>,
    /// Material states.
    states: Vec<M::State>,
    /// P K⁻¹ per particle (zero when unsupported; images included).
    pk: Vec<SMatrix<T, D, D>>,
    /// Current density ρ₀ / J (images included).
    rho: Vec<T>,
    /// Longitudinal wave speed √(M/ρ₀) (images included).
    sound_speed: Vec<T>,
    /// External force density b (per unit reference volume) at the current time.
    body_force: Vec<SVector<T, D>>,
    /// Constraint reaction force density at the current time.
    reaction: Vec<SVector<T, D>>,
    /// b and the reactions at the start of the step (trapezoidal work).
    body_force_old: Vec<SVector<T, D>>,
    reaction_old: Vec<SVector<T, D>>,
    // Scratch, reused every step.
    du: Vec<SVector<T, D>>,
    grad_du: Vec<SMatrix<T, D, D>>,
    force: Vec<SVector<T, D>>,
    step_work: Vec<(T, T)>,
    /// Particles crushed in this step's material update (erosion; see `break_bonds`).
    crushed: Vec<bool>,
    step_force_energy: Vec<(T, T)>,
    records: Vec<Neighbour<T, D>>,
    /// Littlewood's micromodulus c_A per particle, images included (empty for any other
    /// stabilisation or none; see [`StabilizationForm::Littlewood`]).
    hourglass: Vec<T>,
    /// Littlewood's hourglass force density at the current and the previous time (its work is
    /// booked trapezoidally; empty unless that form is on). The previous one is copied from the
    /// current one when a step's material update commits, so only the current one is state.
    hourglass_force: Vec<SVector<T, D>>,
    hourglass_force_old: Vec<SVector<T, D>>,
    energies: Energies,
    /// K⁻¹ of the force state for particles a coupled solver has set (ascending, usually
    /// empty).
    force_tensors: Vec<(u32, SMatrix<T, D, D>)>,
    /// A coupled solver's force density at the current and the previous time (empty when
    /// uncoupled).
    coupling_force: Vec<SVector<T, D>>,
    coupling_force_old: Vec<SVector<T, D>>,
    /// Short-range contact, if switched on.
    contact: contact::ContactState<T, D>,
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSolver<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    /// A body at rest, stress free, with its bonds.
    pub fn new(
        body: Body<T, D>,
        bonds: Bonds<T, D>,
        model: M,
        options: Options<T>,
    ) -> Result<Self, PdError> {
        if bonds.list.len() != body.len() {
            return Err(PdError::Input(neighbors::InputError::LengthMismatch {
                what: "bond list",
                expected: body.len(),
                got: bonds.list.len(),
            }));
        }
        if let Some(s) = options.stabilization
            && !(s.coefficient.is_finite() && s.coefficient >= T::zero())
        {
            return Err(PdError::InvalidParameter {
                name: "stabilization coefficient",
                value: s.coefficient.to_f64(),
                expected: "a finite value >= 0",
            });
        }
        if let Some(v) = options.viscosity {
            for (name, x) in [
                ("viscosity alpha", v.alpha),
                ("viscosity beta", v.beta),
                ("viscosity epsilon", v.epsilon),
            ] {
                if !(x.is_finite() && x >= T::zero()) {
                    return Err(PdError::InvalidParameter {
                        name,
                        value: x.to_f64(),
                        expected: "a finite value >= 0",
                    });
                }
            }
        }
        if let Some(jc) = options.damage.and_then(|d| d.critical_jacobian)
            && !(jc > T::zero() && jc < T::one())
        {
            return Err(PdError::InvalidParameter {
                name: "critical jacobian (erosion)",
                value: jc.to_f64(),
                expected: "a volume ratio in (0, 1)",
            });
        }
        let mut shape = ShapeTensors::compute(&bonds, &options.shape_rule);
        shape.extend_images(&bonds.images);
        let n = body.len();
        let ne = bonds.extended_len();
        let state0 = model.initial_state();
        // The initial state's modulus (a compacting model's elasticity() is its densest).
        let modulus = model.wave_modulus(&state0);
        let mut sound_speed: Vec<T> = body.density.iter().map(|&r| (modulus / r).sqrt()).collect();
        let mut rho = body.density.clone();
        let mut horizon = body.horizon.clone();
        for ext in [&mut sound_speed, &mut rho, &mut horizon] {
            ext.resize(ne, T::zero());
            bonds.images.sync_scalars(ext, n);
        }
        let hourglass = match options.stabilization {
            Some(s) if s.form == StabilizationForm::Littlewood => {
                crate::stiffness::micromodulus(&bonds, model.elasticity(), s.coefficient)
            }
            _ => Vec::new(),
        };
        let hourglass_force = vec![SVector::zeros(); if hourglass.is_empty() { 0 } else { n }];
        Ok(Self {
            hourglass_force_old: hourglass_force.clone(),
            hourglass_force,
            hourglass,
            rho,
            sound_speed,
            horizon,
            n,
            body,
            bonds,
            shape,
            model,
            options,
            constraints: Vec::new(),
            constrained: vec![[u32::MAX; D]; n],
            loads: Vec::new(),
            walls: Vec::new(),
            cylinders: Vec::new(),
            time: 0.0,
            steps: 0,
            u: vec![SVector::zeros(); ne],
            v: vec![SVector::zeros(); ne],
            a: vec![SVector::zeros(); n],
            grad_u: vec![SMatrix::zeros(); ne],
            states: vec![state0; n],
            pk: vec![SMatrix::zeros(); ne],
            body_force: vec![SVector::zeros(); n],
            reaction: vec![SVector::zeros(); n],
            body_force_old: vec![SVector::zeros(); n],
            reaction_old: vec![SVector::zeros(); n],
            du: vec![SVector::zeros(); ne],
            grad_du: vec![SMatrix::zeros(); n],
            force: vec![SVector::zeros(); n],
            step_work: vec![(T::zero(), T::zero()); n],
            crushed: vec![false; n],
            step_force_energy: vec![(T::zero(), T::zero()); n],
            records: Vec::new(),
            energies: Energies::default(),
            force_tensors: Vec::new(),
            coupling_force: Vec::new(),
            coupling_force_old: Vec::new(),
            contact: Default::default(),
        })
    }

    /// Adds a velocity constraint. A component prescribed twice must be prescribed the same
    /// way (e.g. a roller and a fixed set overlapping on an edge); otherwise the sets conflict.
    pub fn add_constraint(&mut self, c: Constraint<T, D>) -> Result<(), PdError> {
        c.time.validate()?;
        let id = self.constraints.len() as u32;
        for &p in &c.particles {
            let slot =
                self.constrained
                    .get_mut(p as usize)
                    .ok_or_else(|| PdError::BadBoundary {
                        what: format!(
                            "constraint names particle {p}, but the body has {} particles",
                            self.body.len()
                        ),
                    })?;
            for k in 0..D {
                if !c.components[k] {
                    continue;
                }
                if slot[k] != u32::MAX {
                    let other = &self.constraints[slot[k] as usize];
                    let same = other.velocity[k] == c.velocity[k] && other.time == c.time;
                    if !same {
                        return Err(PdError::BadBoundary {
                            what: format!(
                                "particle {p}: component {k} is prescribed by two constraint sets with different velocities (conflicting boundary sets)"
                            ),
                        });
                    }
                } else {
                    slot[k] = id;
                }
            }
        }
        self.constraints.push(c);
        Ok(())
    }

    /// Adds an external load.
    pub fn add_load(&mut self, load: Load<T, D>) -> Result<(), PdError> {
        match &load {
            Load::Traction {
                particles,
                force,
                time,
                ..
            } => {
                time.validate()?;
                if particles.len() != force.len() {
                    return Err(PdError::BadBoundary {
                        what: format!(
                            "traction: {} particles but {} forces",
                            particles.len(),
                            force.len()
                        ),
                    });
                }
                if let Some(&p) = particles.iter().find(|&&p| p as usize >= self.body.len()) {
                    return Err(PdError::BadBoundary {
                        what: format!(
                            "traction names particle {p}, but the body has {} particles",
                            self.body.len()
                        ),
                    });
                }
            }
            Load::BodyForce { time, .. } => time.validate()?,
        }
        self.loads.push(load);
        self.update_body_force();
        // The next step's first half kick uses the accelerations: they must see the load.
        self.accelerate();
        Ok(())
    }

    /// The forces (N) on `particles` that make the uniform stress `sigma` an equilibrium near a
    /// free surface: −V_A L_A[σ], L the force density of Eq. (4) for P K⁻¹ = σ K⁻¹ in the
    /// reference configuration (images reflected).
    ///
    /// A traction t on a face of a nonlocal body does not act on the outermost particles alone:
    /// a uniform stress produces force densities on every particle within a horizon of the
    /// face (the surface effect), and a traction applied to the outer layer only leaves those
    /// unbalanced. With σ chosen so that σ n = t on the face (σ = −p n ⊗ n for a pressure p)
    /// and `particles` the particles within a horizon of that face, these forces are the
    /// consistent distribution of the traction.
    pub fn consistent_traction(
        &self,
        sigma: &SMatrix<T, D, D>,
        particles: &[u32],
    ) -> Vec<SVector<T, D>> {
        let n = self.n;
        let mut pk: Vec<SMatrix<T, D, D>> = (0..n).map(|a| sigma * self.shape.k_inv[a]).collect();
        pk.resize(self.bonds.extended_len(), SMatrix::zeros());
        self.bonds.images.sync_tensors(&mut pk, n);
        let offsets = self.bonds.list.offsets();
        let indices = self.bonds.list.indices();
        particles
            .iter()
            .map(|&a| {
                let a = a as usize;
                let mut l = SVector::<T, D>::zeros();
                for e in offsets[a]..offsets[a + 1] {
                    let b = indices[e] as usize;
                    l += (pk[a] * self.bonds.w_own[e] + pk[b] * self.bonds.w_other(e))
                        * self.bonds.xi(a, e);
                }
                -l * self.body.volume[a]
            })
            .collect()
    }

    /// Adds a rigid wall.
    pub fn add_wall(&mut self, wall: RigidWall<T, D>) {
        self.walls.push(wall);
    }

    /// Adds a rigid cylindrical wall around the body (a barrel).
    pub fn add_cylinder_wall(&mut self, wall: RigidCylinder<T, D>) -> Result<(), PdError> {
        let axis = wall.axis.norm().to_f64();
        if !(wall.radius.is_finite() && wall.radius > T::zero())
            || !(axis == 0.0 || (axis - 1.0).abs() < 1e-6)
            || !wall.centre.iter().all(|c| c.is_finite())
        {
            return Err(PdError::BadBoundary {
                what: format!(
                    "cylinder wall: radius {} and |axis| {axis}; expected a finite radius > 0 \
                     and a unit axis (or a zero one for a circle)",
                    wall.radius.to_f64()
                ),
            });
        }
        if let Some(l) = wall.length
            && (!(l.is_finite() && l > T::zero()) || axis == 0.0)
        {
            return Err(PdError::BadBoundary {
                what: format!(
                    "cylinder wall: length {} with |axis| {axis}; expected a finite length > 0 \
                     along a unit axis",
                    l.to_f64()
                ),
            });
        }
        self.cylinders.push(wall);
        Ok(())
    }

    /// Puts every supported particle in the (3D) Cauchy stress `sigma` (e.g. a patch test's
    /// pre-stress), recomputing the forces.
    pub fn set_prestress(&mut self, sigma: &Matrix3<T>) {
        for s in &mut self.states {
            *s = self.model.prestressed(sigma);
        }
        self.refresh_forces();
    }

    /// Sets all velocities (e.g. an impact).
    pub fn set_velocity(&mut self, f: impl Fn(usize, &SVector<T, D>) -> SVector<T, D>) {
        for (a, v) in self.v[..self.n].iter_mut().enumerate() {
            *v = f(a, &self.body.reference[a]);
        }
        self.bonds.images.sync_vectors(&mut self.v, self.n);
        self.energies.kinetic = self.kinetic_energy();
    }

    // --- accessors -------------------------------------------------------------------------

    /// The body.
    pub fn body(&self) -> &Body<T, D> {
        &self.body
    }
    /// The bonds.
    pub fn bonds(&self) -> &Bonds<T, D> {
        &self.bonds
    }
    /// The shape tensors.
    pub fn shape(&self) -> &ShapeTensors<T, D> {
        &self.shape
    }
    /// The material model.
    pub fn model(&self) -> &M {
        &self.model
    }
    /// The options.
    pub fn options(&self) -> &Options<T> {
        &self.options
    }
    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Displacements.
    pub fn displacement(&self) -> &[SVector<T, D>] {
        &self.u[..self.n]
    }
    /// Velocities.
    pub fn velocity(&self) -> &[SVector<T, D>] {
        &self.v[..self.n]
    }
    /// Accelerations.
    pub fn acceleration(&self) -> &[SVector<T, D>] {
        &self.a
    }
    /// Displacement gradients ∇u = F − I.
    pub fn displacement_gradient(&self) -> &[SMatrix<T, D, D>] {
        &self.grad_u[..self.n]
    }
    /// Material states.
    pub fn states(&self) -> &[M::State] {
        &self.states
    }
    /// The 3D Cauchy stress of particle `a` (zero for an unsupported particle, which carries
    /// none: see [`ShapeRule`]).
    pub fn stress(&self, a: usize) -> Matrix3<T> {
        if !self.shape.supported[a] {
            return Matrix3::zeros();
        }
        self.model.stress3(&self.states[a])
    }
    /// The energy budget.
    pub fn energies(&self) -> &Energies {
        &self.energies
    }
    /// Current positions X + u.
    pub fn positions(&self) -> Vec<SVector<T, D>> {
        self.body
            .reference
            .iter()
            .zip(&self.u[..self.n])
            .map(|(x, u)| x + u)
            .collect()
    }
    /// The force the constraints exert on a set of particles, Σ V R (N): the reactions that
    /// hold the constrained velocity components, e.g. the load a displacement-controlled
    /// boundary carries.
    pub fn reaction_force(&self, particles: &[u32]) -> SVector<f64, D> {
        let mut r = SVector::<f64, D>::zeros();
        for &p in particles {
            let p = p as usize;
            for k in 0..D {
                r[k] += (self.reaction[p][k] * self.body.volume[p]).to_f64();
            }
        }
        r
    }

    /// The internal force density L of the current configuration (without loads).
    pub fn internal_force(&self) -> &[SVector<T, D>] {
        &self.force
    }

    // --- time step ---------------------------------------------------------------------------

    /// A conservative stable time step: 0.9 (a safety factor) × the bound
    /// [`PdSolver::conservative_critical_step`].
    pub fn stable_time_step(&self) -> T {
        let lam = self.eigenvalue_bound();
        if lam > 0.0 {
            T::c(0.9 * 2.0 / lam.sqrt())
        } else {
            T::MAX
        }
    }

    /// A lower bound of the critical time step 2/ω_max: 2/√λ with λ a Gershgorin-type upper
    /// bound of the largest eigenvalue of ρ₀⁻¹ times the linearised elastic stiffness (bonds
    /// in the reference configuration, the elastic constants of the material, plus the
    /// stabilisation stiffness); infinite for a body without stiffness. See
    /// [`crate::stiffness_bound`].
    pub fn conservative_critical_step(&self) -> f64 {
        let lam = self.eigenvalue_bound();
        if lam > 0.0 {
            2.0 / lam.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// λ of [`PdSolver::conservative_critical_step`]: the largest ratio of a particle's
    /// stiffness bound to its density (0 without stiffness).
    fn eigenvalue_bound(&self) -> f64 {
        let bound = self.stiffness_bounds();
        bound
            .iter()
            .zip(&self.body.density)
            .map(|(&k, &r)| (k / r).to_f64())
            .fold(0.0_f64, f64::max)
    }

    /// Checks a time step for stability, in two tiers. A step within the conservative bound
    /// [`PdSolver::stable_time_step`] passes at once. Above it, the bound (a Gershgorin sum
    /// over ~100 bonds, typically several times too low for a lattice) is not the last word:
    /// the largest eigenvalue of the linearised M⁻¹K is estimated by Krylov–Schur
    /// ([`PdSolver::largest_eigenvalue`], a few hundred force evaluations) and the step
    /// passes if it is within 0.9 × 2/ω_max. The margin covers the damping of the artificial
    /// viscosity (central differences with damping ratio ξ are stable to 2(√(1+ξ²) − ξ)/ω,
    /// 0.9 × 2/ω for ξ ≈ 0.1) and stiffening under moderate compression; the estimate is
    /// taken at the current state, so a run that compresses strongly should re-check.
    pub fn check_time_step(&self, dt: T) -> Result<TimeStepCheck, PdError> {
        if !(dt.is_finite() && dt > T::zero()) {
            return Err(PdError::InvalidParameter {
                name: "time step",
                value: dt.to_f64(),
                expected: "a finite value > 0 (s)",
            });
        }
        let bound = self.stable_time_step().to_f64();
        if dt.to_f64() <= bound {
            return Ok(TimeStepCheck {
                stable: bound,
                how: "conservative stiffness bound",
            });
        }
        let how =
            "0.9 × 2/ω_max, ω_max² the Krylov–Schur estimate of the largest eigenvalue of M⁻¹K";
        let eig = self.largest_eigenvalue(1e-6)?;
        let stable = 0.9 * eig.critical_time_step;
        if dt.to_f64() <= stable {
            Ok(TimeStepCheck { stable, how })
        } else {
            Err(PdError::UnstableTimeStep {
                dt: dt.to_f64(),
                stable,
                how,
            })
        }
    }

    // --- stepping ----------------------------------------------------------------------------

    /// One explicit velocity-Verlet step of `dt` (the caller checks it against the stable step
    /// once with [`PdSolver::check_time_step`]).
    ///
    /// The step is the sequence [`step_begin`](Self::step_begin) (half kick, drift),
    /// [`step_kinematics`](Self::step_kinematics) (deformation, material update, bond breaking,
    /// loads at tⁿ⁺¹), [`step_forces`](Self::step_forces) (internal forces) and
    /// [`step_end`](Self::step_end) (accelerations, half kick, energy budget). A coupled solver
    /// calls the four itself and adds its forces between the last two
    /// ([`add_coupling_force`](Self::add_coupling_force)).
    pub fn step(&mut self, dt: T) -> Result<(), PdError> {
        self.step_begin(dt);
        self.step_kinematics(dt)?;
        self.step_forces();
        self.step_end(dt);
        Ok(())
    }

    /// Half kick to tⁿ⁺½ and drift of the displacements to tⁿ⁺¹ (walls applied).
    pub fn step_begin(&mut self, dt: T) {
        let half = T::c(0.5) * dt;
        let t_half = self.time + 0.5 * dt.to_f64();
        self.kick(half, t_half);
        let n = self.n;
        self.du[..n]
            .par_iter_mut()
            .zip(self.v[..n].par_iter())
            .for_each(|(d, v)| *d = v * dt);
        self.u[..n]
            .par_iter_mut()
            .zip(self.du[..n].par_iter())
            .for_each(|(u, d)| *u += d);
        if !self.walls.is_empty() || !self.cylinders.is_empty() {
            self.apply_walls();
        }
        self.bonds.images.sync_vectors(&mut self.du, n);
        self.bonds.images.sync_vectors(&mut self.u, n);
    }

    /// The deformation and the material update of the drifted step, bond breaking, and the
    /// loads at tⁿ⁺¹ (the clock moves to tⁿ⁺¹): [`step_deformation`](Self::step_deformation)
    /// then [`step_material`](Self::step_material).
    pub fn step_kinematics(&mut self, dt: T) -> Result<(), PdError> {
        self.step_deformation();
        self.step_material(dt)
    }

    /// The increment gradient ∇Δu = ΔN K⁻¹ of the drifted step (Eqs. 67–70), which a coupled
    /// solver may then replace for particles whose family it extends
    /// ([`set_increment_gradient`](Self::set_increment_gradient)).
    pub fn step_deformation(&mut self) {
        gradient(&self.bonds, &self.shape, &self.du, &mut self.grad_du);
    }

    /// The increment gradient of particle `a` in this step.
    pub fn increment_gradient(&self, a: usize) -> SMatrix<T, D, D> {
        self.grad_du[a]
    }

    /// Replaces the increment gradient of particle `a` for this step, between
    /// [`step_deformation`](Self::step_deformation) and [`step_material`](Self::step_material).
    pub fn set_increment_gradient(&mut self, a: usize, g: SMatrix<T, D, D>) {
        self.grad_du[a] = g;
    }

    /// The material update with the step's increment gradients, bond breaking, and the loads
    /// at tⁿ⁺¹ (the clock moves to tⁿ⁺¹).
    pub fn step_material(&mut self, dt: T) -> Result<(), PdError> {
        self.material_update()?;
        if self.options.damage.is_some() {
            self.break_bonds();
        }
        self.body_force_old.copy_from_slice(&self.body_force);
        self.reaction_old.copy_from_slice(&self.reaction);
        self.hourglass_force_old
            .copy_from_slice(&self.hourglass_force);
        self.time += dt.to_f64();
        self.update_body_force();
        Ok(())
    }

    /// The internal force density at tⁿ⁺¹ (P K⁻¹ with any tensors set by
    /// [`set_force_tensors`](Self::set_force_tensors), then the bond sums).
    pub fn step_forces(&mut self) {
        self.compute_pk();
        self.force_pass();
        self.contact_forces();
    }

    /// Accelerations, the closing half kick and the energy budget of the step.
    pub fn step_end(&mut self, dt: T) {
        self.accelerate();
        self.kick(T::c(0.5) * dt, self.time);
        self.steps += 1;
        self.account_work(Some(dt));
    }

    /// P K⁻¹ of every particle (the force state's tensor; images included), as of the last
    /// [`step_forces`](Self::step_forces).
    pub fn pk(&self) -> &[SMatrix<T, D, D>] {
        &self.pk
    }

    /// Recomputes the accelerations from the current internal and external forces (after
    /// [`add_coupling_force`](Self::add_coupling_force) outside a step: a coupled solver's
    /// first forces).
    pub fn apply_forces(&mut self) {
        self.accelerate();
    }

    /// Adds a coupled solver's force density `f` (per unit reference volume) on particle `a`
    /// for the current step, between [`step_kinematics`](Self::step_kinematics) and
    /// [`step_end`](Self::step_end): an external force density whose work is counted as
    /// external work and also as [`Energies::coupling_work`].
    pub fn add_coupling_force(&mut self, a: usize, f: SVector<T, D>) {
        if self.coupling_force.is_empty() {
            self.coupling_force = vec![SVector::zeros(); self.n];
            self.coupling_force_old = vec![SVector::zeros(); self.n];
        }
        self.coupling_force[a] += f;
        self.body_force[a] += f;
    }

    /// Replaces K⁻¹ in the force state T = ω P K⁻¹ ξ of the listed particles (a coupled
    /// solver's mixed tensors; the deformation gradient keeps the body's own K) from the next
    /// [`step_forces`](Self::step_forces) on; an empty list restores the body's tensors.
    pub fn set_force_tensors(&mut self, tensors: Vec<(u32, SMatrix<T, D, D>)>) {
        self.force_tensors = tensors;
    }

    /// The tensors set by [`set_force_tensors`](Self::set_force_tensors).
    pub fn force_tensors(&self) -> &[(u32, SMatrix<T, D, D>)] {
        &self.force_tensors
    }

    /// v ← v + h a, then the constraints at time t.
    fn kick(&mut self, h: T, t: f64) {
        let (constrained, constraints) = (&self.constrained, &self.constraints);
        let n = self.n;
        if !constraints.is_empty() {
            // A prescribed velocity that changes (a ramp, a step at the start) jumps the
            // constrained components past what the forces give, by the impulse m Δv of the
            // constraint, whose work is the kinetic energy it adds, ½ m (v₁² − v₀²) (the
            // reaction −(L + b) of `accelerate` balances the forces only). Summed in particle
            // order, the same for any thread count.
            let (density, volume) = (&self.body.density, &self.body.volume);
            let mut jump = 0.0;
            for (a, c) in constrained[..n].iter().enumerate() {
                for k in 0..D {
                    if c[k] != u32::MAX {
                        let con = &constraints[c[k] as usize];
                        let v1 = (con.velocity[k] * T::c(con.time.at(t))).to_f64();
                        let v0 = (self.v[a][k] + self.a[a][k] * h).to_f64();
                        let m = (density[a] * volume[a]).to_f64();
                        jump += 0.5 * m * (v1 * v1 - v0 * v0);
                    }
                }
            }
            self.energies.constraint_work += jump;
        }
        self.v[..n]
            .par_iter_mut()
            .zip(self.a.par_iter())
            .zip(constrained.par_iter())
            .for_each(|((v, a), c)| {
                *v += a * h;
                for k in 0..D {
                    if c[k] != u32::MAX {
                        let con = &constraints[c[k] as usize];
                        v[k] = con.velocity[k] * T::c(con.time.at(t));
                    }
                }
            });
        self.bonds.images.sync_vectors(&mut self.v, n);
    }

    fn apply_walls(&mut self) {
        let mut removed = 0.0;
        for a in 0..self.n {
            let x = self.body.reference[a] + self.u[a];
            for (gap, normal) in wall_gaps(&self.walls, &self.cylinders, &x) {
                if gap < T::zero() {
                    self.u[a] -= normal * gap;
                    self.du[a] -= normal * gap;
                    let vn = self.v[a].dot(&normal);
                    if vn < T::zero() {
                        let m = (self.body.density[a] * self.body.volume[a]).to_f64();
                        removed += 0.5 * m * vn.to_f64() * vn.to_f64();
                        self.v[a] -= normal * vn;
                    }
                }
            }
        }
        self.energies.wall_dissipation += removed;
    }

    fn material_update(&mut self) -> Result<(), PdError> {
        let model = &self.model;
        let supported = &self.shape.supported;
        let step = self.steps;
        let n = self.n;
        let crush = self.options.damage.and_then(|d| d.critical_jacobian);
        let result: Result<(), PdError> = self
            .states
            .par_iter_mut()
            .zip(self.grad_u[..n].par_iter_mut())
            .zip(self.grad_du[..n].par_iter())
            .zip(self.step_work.par_iter_mut())
            .zip(self.crushed.par_iter_mut())
            .enumerate()
            .try_for_each(|(a, ((((state, h), g), work), crushed))| {
                *crushed = false;
                if !supported[a] {
                    *work = (T::zero(), T::zero());
                    return Ok(());
                }
                // A particle crushed in this step is not updated and keeps its last admissible
                // F (J ≥ the limit): `break_bonds` erodes it.
                if let Some(jc) = crush
                    && jacobian(&(*h + g)) < jc
                {
                    *crushed = true;
                    *work = (T::zero(), T::zero());
                    return Ok(());
                }
                let up = model
                    .update(state, &StepKinematics::new(*h, *g))
                    .map_err(|source| PdError::Material {
                        particle: a,
                        step,
                        source,
                    })?;
                *state = up.state;
                *h += g;
                *work = (up.work, up.plastic_dissipation);
                Ok(())
            });
        self.bonds.images.sync_tensors(&mut self.grad_u, n);
        result
    }

    /// Breaks the bonds that meet a criterion, then recomputes the shape tensors and the
    /// deformation gradients of the particles that lost bonds. A particle's gradient over its
    /// remaining (possibly lopsided) family can come out crushed or inverted although the
    /// particle was not: such a particle loses its remaining bonds too (below the erosion
    /// limit, or at det F ≤ 0 without erosion), and so on until every particle that carries
    /// stress has an admissible F. A particle left without support keeps the F it had on
    /// entry (its last admissible one), so that its volume V₀ J, which a coupled gas sees, does
    /// not jump.
    fn break_bonds(&mut self) {
        let Some(dmg) = self.options.damage else {
            return;
        };
        let n = self.n;
        let ne = self.bonds.extended_len();
        let mut eps: Vec<T> = match dmg.critical_plastic_strain {
            Some(_) => self
                .states
                .par_iter()
                .map(|s| self.model.plastic_strain(s))
                .collect(),
            None => Vec::new(),
        };
        if !eps.is_empty() {
            eps.resize(ne, T::zero());
            self.bonds.images.sync_scalars(&mut eps, n);
        }
        let crushed = |j: T| match dmg.critical_jacobian {
            Some(jc) => j < jc,
            None => !(j > T::zero()),
        };
        let mut before: Option<Vec<SMatrix<T, D, D>>> = None;
        loop {
            // Of the three criteria, crushing and plastic strain belong to a particle: a bond
            // breaks when either end fails (min(J_A, J_B) < J_c is J_A < J_c or J_B < J_c;
            // likewise the larger plastic strain), so they are tested once per particle, and
            // in a step where no particle fails and bonds have no critical stretch, nothing
            // breaks and the bonds are not visited. Volume ratios at the end of the step
            // (see `Damage::critical_jacobian`); a particle crushed in the material update
            // counts as J = 0.
            // With symmetric families (one horizon, no symmetry images, whose bonds' two ends
            // can differ in the last bit of their stretch) a failed particle that has no intact
            // bond left has nothing more to break, at either end: it does not count (a particle
            // past the plastic-strain limit stays past it, and would make every later step
            // visit every bond).
            let symmetric = self.bonds.w_other.is_none() && self.bonds.images.source.is_empty();
            let (offsets, alive) = (self.bonds.list.offsets(), &self.bonds.alive);
            let mut fails: Vec<bool> = self.grad_u[..n]
                .par_iter()
                .zip(self.crushed.par_iter())
                .enumerate()
                .map(|(a, (h, &c))| {
                    let j = if c { T::zero() } else { jacobian(h) };
                    (crushed(j) || dmg.critical_plastic_strain.is_some_and(|ep| eps[a] > ep))
                        && (!symmetric || alive[offsets[a]..offsets[a + 1]].contains(&true))
                })
                .collect();
            if dmg.critical_stretch.is_none() && !fails.contains(&true) {
                return;
            }
            fails.resize(ne, false);
            for (i, &src) in self.bonds.images.source.iter().enumerate() {
                fails[n + i] = fails[src as usize];
            }
            let (u, bonds) = (&self.u, &self.bonds);
            let (offsets, indices) = (bonds.list.offsets(), bonds.list.indices());
            let broken: Vec<Vec<usize>> = (0..n)
                .into_par_iter()
                .map(|a| {
                    let mut out = Vec::new();
                    for e in offsets[a]..offsets[a + 1] {
                        if !bonds.alive[e] {
                            continue;
                        }
                        let b = indices[e] as usize;
                        let mut brk = fails[a] || fails[b];
                        if let (false, Some(sc)) = (brk, dmg.critical_stretch) {
                            let xi = bonds.xi(a, e);
                            let eta = xi + (u[b] - u[a]);
                            brk = eta.norm() / xi.norm() - T::one() > sc;
                        }
                        if brk {
                            out.push(e);
                        }
                    }
                    out
                })
                .collect();
            let mut touched = Vec::new();
            for (a, list) in broken.iter().enumerate() {
                if !list.is_empty() {
                    touched.push(a as u32);
                }
                for &e in list {
                    // A pair that loses its bond inside the contact distance (a crushed,
                    // eroding particle's neighbours) gets its distance then as its contact
                    // distance: its spring starts unloaded.
                    let b = self.bonds.list.indices()[e] as usize;
                    if self.contact.model.is_some() && b < n {
                        let r = (self.bonds.xi(a, e) + (self.u[b] - self.u[a])).norm();
                        self.contact.bond_broke(a, b, r);
                    }
                    self.bonds.break_entry(e);
                }
            }
            if touched.is_empty() {
                return;
            }
            self.contact.lost_bonds(&touched, n);
            self.shape
                .recompute(&self.bonds, &self.options.shape_rule, &touched);
            self.shape.extend_images(&self.bonds.images);
            // The deformation gradient of a damaged particle is recomputed from the
            // displacements over its remaining bonds (accumulated increments would keep the old
            // K).
            let before = before.get_or_insert_with(|| self.grad_u[..n].to_vec());
            let mut fresh = vec![SMatrix::zeros(); n];
            gradient(&self.bonds, &self.shape, &self.u, &mut fresh);
            for &a in &touched {
                let a = a as usize;
                self.grad_u[a] = if self.shape.supported[a] {
                    fresh[a]
                } else {
                    before[a]
                };
            }
            self.bonds.images.sync_tensors(&mut self.grad_u, n);
        }
    }

    fn compute_pk(&mut self) {
        let model = &self.model;
        let shape = &self.shape;
        let density = &self.body.density;
        let n = self.n;
        self.pk[..n]
            .par_iter_mut()
            .zip(self.rho[..n].par_iter_mut())
            .zip(self.states.par_iter())
            .zip(self.grad_u[..n].par_iter())
            .enumerate()
            .for_each(|(a, (((pk, rho), state), h))| {
                if !shape.supported[a] {
                    *pk = SMatrix::zeros();
                    *rho = density[a];
                    return;
                }
                let f = SMatrix::<T, D, D>::identity() + h;
                let j = Dim::<D>::det(&f);
                let sigma = model.stress(state);
                // P = J σ F⁻ᵀ (Eq. 37); a particle whose F cannot be inverted carries none.
                *pk = match Dim::<D>::inverse(&f) {
                    Some(f_inv) => sigma * f_inv.transpose() * j * shape.k_inv[a],
                    None => SMatrix::zeros(),
                };
                *rho = density[a] / j;
            });
        for &(a, k_inv) in &self.force_tensors {
            let a = a as usize;
            if !shape.supported[a] {
                continue;
            }
            let f = SMatrix::<T, D, D>::identity() + self.grad_u[a];
            let sigma = model.stress(&self.states[a]);
            if let Some(f_inv) = Dim::<D>::inverse(&f) {
                self.pk[a] = sigma * f_inv.transpose() * Dim::<D>::det(&f) * k_inv;
            }
        }
        self.bonds.images.sync_tensors(&mut self.pk, n);
        self.bonds.images.sync_scalars(&mut self.rho, n);
        self.update_sound_speeds();
    }

    /// Artificial viscosity's sound speeds √(M/ρ₀) from the states' P-wave moduli, images
    /// included: after every force evaluation and a restored state, when the model's stiffness
    /// follows its state (compaction); otherwise they keep the values of [`PdSolver::new`].
    pub(crate) fn update_sound_speeds(&mut self) {
        if !self.model.varying_wave_modulus() {
            return;
        }
        let (model, density, n) = (&self.model, &self.body.density, self.n);
        self.sound_speed[..n]
            .par_iter_mut()
            .zip(self.states.par_iter())
            .enumerate()
            .for_each(|(a, (c, state))| *c = (model.wave_modulus(state) / density[a]).sqrt());
        self.bonds.images.sync_scalars(&mut self.sound_speed, n);
    }

    /// The sound speed √(M/ρ₀) of every particle (images included), M the P-wave modulus of
    /// its state as of the last force evaluation or restore (the initial one unless the model's
    /// stiffness evolves): artificial viscosity's.
    pub fn sound_speed(&self) -> &[T] {
        &self.sound_speed
    }

    /// Recomputes P K⁻¹ and the forces of the current configuration (after a change of state
    /// that did not go through a step).
    pub fn refresh_forces(&mut self) {
        self.step_forces();
        self.accelerate();
    }

    fn force_pass(&mut self) {
        let ctx = ForceContext {
            bonds: &self.bonds,
            shape: &self.shape,
            horizon: &self.horizon,
            sound_speed: &self.sound_speed,
            viscosity: self.options.viscosity,
            g_stab: self.stabilization_modulus(),
            hourglass: &self.hourglass,
        };
        let fields = Fields {
            u: &self.u,
            v: &self.v,
            pk: &self.pk,
            grad_u: &self.grad_u,
            rho: &self.rho,
        };
        ctx.run(
            &fields,
            &mut self.force,
            &mut self.step_force_energy,
            &mut self.records,
            &mut self.hourglass_force,
        );
    }

    /// G = C · D · M of Silling's stabilisation, or zero without it (Littlewood's form has its
    /// own pass, [`ForceContext::hourglass`]).
    pub(crate) fn stabilization_modulus(&self) -> T {
        match self.options.stabilization {
            Some(s) if s.form == StabilizationForm::Silling => {
                s.coefficient * T::count(D) * self.model.elasticity().p_wave_modulus()
            }
            _ => T::zero(),
        }
    }

    /// [`crate::stiffness_bound`] of this body with its stabilisation: the factor c_A per
    /// particle, images included, G / m_A for Silling's form and the micromodulus for
    /// Littlewood's.
    pub(crate) fn stiffness_bounds(&self) -> Vec<T> {
        let g = self.stabilization_modulus();
        let silling: Vec<T>;
        let stabilization = if g > T::zero() {
            silling = self.shape.inv_trace.iter().map(|&i| g * i).collect();
            Some((StabilizationForm::Silling, silling.as_slice()))
        } else if !self.hourglass.is_empty() {
            Some((StabilizationForm::Littlewood, self.hourglass.as_slice()))
        } else {
            None
        };
        crate::stiffness_bound(
            &self.body,
            &self.bonds,
            &self.shape,
            self.model.elasticity(),
            stabilization,
        )
    }

    /// a = (L + b)/ρ₀ on free components; reactions on constrained ones.
    fn accelerate(&mut self) {
        let density = &self.body.density;
        let constrained = &self.constrained;
        let damping = self.options.damping.unwrap_or(T::zero());
        let v = &self.v;
        self.a
            .par_iter_mut()
            .zip(self.reaction.par_iter_mut())
            .zip(self.force.par_iter())
            .zip(self.body_force.par_iter())
            .enumerate()
            .for_each(|(i, (((a, r), f), b))| {
                let total = f + b;
                // Damping acts on the velocity at hand (v^{n+½} within a step).
                *a = total / density[i] - v[i] * damping;
                *r = SVector::zeros();
                for k in 0..D {
                    if constrained[i][k] != u32::MAX {
                        // The constraint holds the velocity: its reaction balances the rest.
                        r[k] = -total[k];
                        a[k] = T::zero();
                    }
                }
            });
        if !self.walls.is_empty() || !self.cylinders.is_empty() {
            self.hold_at_walls();
        }
    }

    /// The rigid walls' unilateral constraint on the accelerations: a particle touching a wall
    /// (its gap within round-off of zero, where [`apply_walls`](Self::apply_walls) left it)
    /// loses the component of its acceleration into the wall. The wall's reaction balances the
    /// push, as a real wall does, and, the wall being rigid, does no work. Without this a
    /// particle pressed against a wall would be kicked into it by every half kick and stopped
    /// by every drift, and the budget would book as wall dissipation, every step, kinetic
    /// energy that no force's work had supplied (Δt² |a|² m / 2 per particle and step: 38 %
    /// of the initial kinetic energy over the impact test's four transits).
    fn hold_at_walls(&mut self) {
        let (walls, cylinders) = (&self.walls, &self.cylinders);
        let (reference, u, horizon) = (&self.body.reference, &self.u, &self.body.horizon);
        let constrained = &self.constrained;
        let tol = T::EPSILON.sqrt();
        self.a.par_iter_mut().enumerate().for_each(|(i, a)| {
            let x = reference[i] + u[i];
            let mut held = false;
            for (gap, normal) in wall_gaps(walls, cylinders, &x) {
                let an = a.dot(&normal);
                if gap <= tol * horizon[i] && an < T::zero() {
                    *a -= normal * an;
                    held = true;
                }
            }
            // A velocity constraint keeps its components (a wall normal off the axes would
            // otherwise write into them).
            if held {
                for k in 0..D {
                    if constrained[i][k] != u32::MAX {
                        a[k] = T::zero();
                    }
                }
            }
        });
    }

    fn update_body_force(&mut self) {
        for b in &mut self.body_force {
            *b = SVector::zeros();
        }
        if !self.coupling_force.is_empty() {
            std::mem::swap(&mut self.coupling_force, &mut self.coupling_force_old);
            for c in &mut self.coupling_force {
                *c = SVector::zeros();
            }
        }
        for load in &self.loads {
            match load {
                Load::Traction {
                    particles,
                    force,
                    amplitude,
                    time,
                } => {
                    let s = *amplitude * T::c(time.at(self.time));
                    for (&p, f) in particles.iter().zip(force) {
                        let p = p as usize;
                        self.body_force[p] += f * (s / self.body.volume[p]);
                    }
                }
                Load::BodyForce { acceleration, time } => {
                    let s = T::c(time.at(self.time));
                    for (b, &r) in self.body_force.iter_mut().zip(&self.body.density) {
                        *b += acceleration * (s * r);
                    }
                }
            }
        }
    }

    /// The energy budget of one step: the works of the loads, of the constraints' reactions and
    /// of the stress over the step's displacement increment `du` (trapezoidal in the forces),
    /// the stabilisation energy of the current state and, for a dynamic step of length `dt`,
    /// the viscous and damping dissipation and the kinetic energy. A static step (`None`: a
    /// committed load step of the quasi-static or relaxation solver) has no velocity: its
    /// kinetic energy is zero and it dissipates nothing by viscosity or damping.
    fn account_work(&mut self, dt: Option<T>) {
        let vol = &self.body.volume;
        let mut e = self.energies;
        let (mut ext, mut con, mut work, mut plastic, mut visc, mut stab, mut damp) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut coupled, mut hourglass) = (0.0, 0.0);
        let c = match dt {
            Some(_) => self.options.damping.map(|c| c.to_f64()).unwrap_or(0.0),
            None => 0.0,
        };
        for a in 0..vol.len() {
            let va = vol[a].to_f64();
            let du = self.du[a];
            ext += va
                * 0.5
                * (self.body_force_old[a] + self.body_force[a])
                    .dot(&du)
                    .to_f64();
            con += va * 0.5 * (self.reaction_old[a] + self.reaction[a]).dot(&du).to_f64();
            if let (Some(c), Some(c_old)) =
                (self.coupling_force.get(a), self.coupling_force_old.get(a))
            {
                coupled += va * 0.5 * (c_old + c).dot(&du).to_f64();
            }
            work += va * self.step_work[a].0.to_f64();
            plastic += va * self.step_work[a].1.to_f64();
            visc += va * self.step_force_energy[a].0.to_f64();
            stab += va * self.step_force_energy[a].1.to_f64();
            if let (Some(h), Some(h_old)) =
                (self.hourglass_force.get(a), self.hourglass_force_old.get(a))
            {
                // The hourglass force's work on the body, negated: what it stores or dissipates.
                hourglass -= va * 0.5 * (h_old + h).dot(&du).to_f64();
            }
            if let (Some(dt), true) = (dt, c > 0.0) {
                // Power c ρ₀ |v|² at the mid-step velocity Δu/Δt.
                let v = du / dt;
                damp += va * c * self.body.density[a].to_f64() * v.norm_squared().to_f64();
            }
        }
        e.external_work += ext;
        e.constraint_work += con;
        e.coupling_work += coupled;
        e.internal_work += work;
        e.plastic_dissipation += plastic;
        if let Some(dt) = dt {
            e.viscous_dissipation += visc * dt.to_f64();
            e.damping_dissipation += damp * dt.to_f64();
            e.kinetic = self.kinetic_energy();
        } else {
            e.kinetic = 0.0;
        }
        // Silling's form books its energy, a state function; Littlewood's its work.
        e.stabilization = if self.hourglass.is_empty() {
            stab
        } else {
            e.stabilization + hourglass
        };
        e.contact = self.contact.energy;
        self.energies = e;
    }

    fn kinetic_energy(&self) -> f64 {
        self.v[..self.n]
            .iter()
            .zip(&self.body.volume)
            .zip(&self.body.density)
            .map(|((v, &vol), &r)| 0.5 * (r * vol).to_f64() * v.norm_squared().to_f64())
            .sum()
    }

    /// Total linear momentum Σ ρ₀ V v.
    pub fn momentum(&self) -> SVector<f64, D> {
        let mut p = SVector::<f64, D>::zeros();
        for ((v, &vol), &r) in self.v[..self.n]
            .iter()
            .zip(&self.body.volume)
            .zip(&self.body.density)
        {
            let m = (r * vol).to_f64();
            for k in 0..D {
                p[k] += m * v[k].to_f64();
            }
        }
        p
    }

    /// Total internal force Σ V L (zero for exact momentum conservation).
    pub fn total_internal_force(&self) -> SVector<f64, D> {
        let mut p = SVector::<f64, D>::zeros();
        for (f, &vol) in self.force.iter().zip(&self.body.volume) {
            for k in 0..D {
                p[k] += (f[k] * vol).to_f64();
            }
        }
        p
    }

    /// The non-affine norm Σ_A Σ_B ω |η − F_A ξ|² V_B / Σ_A Σ_B ω |ξ|² V_B, a measure of
    /// zero-energy (hourglass) modes.
    pub fn non_affine_norm(&self) -> f64 {
        let offsets = self.bonds.list.offsets();
        let indices = self.bonds.list.indices();
        let (mut num, mut den) = (0.0, 0.0);
        for a in 0..self.body.len() {
            for e in offsets[a]..offsets[a + 1] {
                let b = indices[e] as usize;
                let xi = self.bonds.xi(a, e);
                let z = (self.u[b] - self.u[a]) - self.grad_u[a] * xi;
                let w = self.bonds.w_own[e].to_f64();
                num += w * z.norm_squared().to_f64();
                den += w * xi.norm_squared().to_f64();
            }
        }
        num / den
    }
}

/// The fixed data a force pass reads.
pub(crate) struct ForceContext<'a, T: Real, const D: usize> {
    pub bonds: &'a Bonds<T, D>,
    pub shape: &'a ShapeTensors<T, D>,
    pub horizon: &'a [T],
    pub sound_speed: &'a [T],
    pub viscosity: Option<Viscosity<T>>,
    pub g_stab: T,
    /// Littlewood's micromodulus per particle (images included), empty when that form is off.
    pub hourglass: &'a [T],
}

/// The per-particle fields a force pass reads.
pub(crate) struct Fields<'a, T: Real, const D: usize> {
    pub u: &'a [SVector<T, D>],
    pub v: &'a [SVector<T, D>],
    pub pk: &'a [SMatrix<T, D, D>],
    pub grad_u: &'a [SMatrix<T, D, D>],
    pub rho: &'a [T],
}

/// What the force pass reads of a neighbour, packed in one record so that visiting a bond
/// touches a few cache lines and one bounds check instead of eight arrays. The vectors and the
/// columns of P K⁻¹ are padded to four lanes so that each is one packed load and one packed
/// operation (the record is aligned to 32 bytes so that no group of lanes straddles two cache
/// lines).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(crate) struct Neighbour<T: Real, const D: usize> {
    x: Lanes<T>,
    u: Lanes<T>,
    v: Lanes<T>,
    /// The columns of P K⁻¹.
    pk: [Lanes<T>; D],
    /// ρ, ½ α c (the particle's share of α c̄ in Eq. 11), 1/m and δ, in one group of lanes
    /// so that the AVX2 build can load four bonds' and transpose them.
    s: Lanes<T>,
}

impl<T: Real, const D: usize> Neighbour<T, D> {
    #[inline(always)]
    fn rho(&self) -> T {
        self.s.0[0]
    }
    #[inline(always)]
    fn half_alpha_c(&self) -> T {
        self.s.0[1]
    }
    #[inline(always)]
    fn inv_m(&self) -> T {
        self.s.0[2]
    }
    #[inline(always)]
    fn delta(&self) -> T {
        self.s.0[3]
    }
}

impl<T: Real, const D: usize> Default for Neighbour<T, D> {
    fn default() -> Self {
        Self {
            x: Lanes::zero(),
            u: Lanes::zero(),
            v: Lanes::zero(),
            pk: [Lanes::zero(); D],
            s: Lanes::zero(),
        }
    }
}

impl<T: Real, const D: usize> ForceContext<'_, T, D> {
    /// The force density of every particle into `force`, and (viscous power, stabilisation
    /// energy) densities into `energy`; `records` is scratch space, reused between calls.
    /// With Littlewood's form on, its hourglass force density, a second pass over the bonds,
    /// goes into `hourglass` as well as into `force` (and `hourglass` is left alone otherwise).
    pub fn run(
        &self,
        fields: &Fields<'_, T, D>,
        force: &mut [SVector<T, D>],
        energy: &mut [(T, T)],
        records: &mut Vec<Neighbour<T, D>>,
        hourglass: &mut Vec<SVector<T, D>>,
    ) {
        self.fill_records(fields, records);
        let bonds_loop = self.bond_loop(fields, records);
        let var = self.bonds.w_other.is_some();
        let l = &bonds_loop;
        match (self.viscosity.is_some(), self.g_stab > T::zero(), var) {
            (false, false, false) => l.run::<false, false, false>(force, energy),
            (true, false, false) => l.run::<true, false, false>(force, energy),
            (false, true, false) => l.run::<false, true, false>(force, energy),
            (true, true, false) => l.run::<true, true, false>(force, energy),
            (false, false, true) => l.run::<false, false, true>(force, energy),
            (true, false, true) => l.run::<true, false, true>(force, energy),
            (false, true, true) => l.run::<false, true, true>(force, energy),
            (true, true, true) => l.run::<true, true, true>(force, energy),
        }
        if !self.hourglass.is_empty() {
            hourglass.resize(force.len(), SVector::zeros());
            if var {
                l.hourglass::<true>(self.hourglass, hourglass);
            } else {
                l.hourglass::<false>(self.hourglass, hourglass);
            }
            force
                .par_iter_mut()
                .zip(hourglass.par_iter())
                .for_each(|(f, h)| *f += h);
        }
    }

    /// The neighbour records of every particle, images included.
    fn fill_records(&self, fields: &Fields<'_, T, D>, records: &mut Vec<Neighbour<T, D>>) {
        const { assert!(D <= 4, "the force pass packs vectors in four lanes") };
        let ne = self.bonds.extended_len();
        records.resize(ne, Neighbour::default());
        let (bonds, shape) = (self.bonds, self.shape);
        let half_alpha = T::c(0.5) * self.viscosity.map_or(T::zero(), |v| v.alpha);
        records.par_iter_mut().enumerate().for_each(|(b, r)| {
            *r = Neighbour {
                x: Lanes::from_vector(&bonds.points[b]),
                u: Lanes::from_vector(&fields.u[b]),
                v: Lanes::from_vector(&fields.v[b]),
                pk: std::array::from_fn(|j| Lanes::column(&fields.pk[b], j)),
                s: Lanes([
                    fields.rho[b],
                    half_alpha * self.sound_speed[b],
                    shape.inv_trace[b],
                    self.horizon[b],
                ]),
            };
        });
    }

    /// The bond loop over `records` (filled by [`fill_records`](Self::fill_records)).
    fn bond_loop<'r>(
        &'r self,
        fields: &Fields<'r, T, D>,
        records: &'r [Neighbour<T, D>],
    ) -> BondLoop<'r, T, D> {
        let bonds = self.bonds;
        BondLoop {
            records,
            offsets: bonds.list.offsets(),
            indices: bonds.list.indices(),
            w_own: &bonds.w_own,
            w_other: bonds.w_other.as_deref().unwrap_or(&bonds.w_own),
            moment: &self.shape.moment,
            grad_u: fields.grad_u,
            visc: self.viscosity.unwrap_or_default(),
            g_stab: self.g_stab,
        }
    }
}

/// The gap to each rigid wall at `x` (negative beyond it) with the wall's normal into the free
/// side: the planes, then the cylinders that reach `x` (see [`RigidCylinder`]).
fn wall_gaps<'w, T: Real, const D: usize>(
    walls: &'w [RigidWall<T, D>],
    cylinders: &'w [RigidCylinder<T, D>],
    x: &'w SVector<T, D>,
) -> impl Iterator<Item = (T, SVector<T, D>)> + 'w {
    let planes = walls
        .iter()
        .map(move |w| Some(((x - w.point).dot(&w.normal), w.normal)));
    let curved = cylinders.iter().map(move |c| c.gap(x));
    planes.chain(curved).flatten()
}

/// det F of a displacement gradient H, F = I + H.
fn jacobian<T: Real, const D: usize>(h: &SMatrix<T, D, D>) -> T
where
    Dim<D>: DimOps<D>,
{
    Dim::<D>::det(&(SMatrix::<T, D, D>::identity() + h))
}

mod adr;
mod bond_loop;
mod contact;
mod lanes;
mod quasistatic;
mod snapshot;
pub use adr::{Adr, AdrProgress, AdrReport};
pub use contact::Contact;

/// The critical step of two stiffnesses acting together, from the critical steps 2/√λ₁ and
/// 2/√λ₂ of each alone: 2/√(λ₁ + λ₂), which bounds the pair's from below (Weyl's inequality
/// λ_max(K₁ + K₂) ≤ λ_max(K₁) + λ_max(K₂), both mass-scaled). An infinite step (no stiffness)
/// leaves the other as it is. Used for a body's own step and its contact springs'
/// ([`PdSolver::contact_critical_step`]).
pub fn combined_critical_step(dt1: f64, dt2: f64) -> f64 {
    if dt1 == f64::INFINITY {
        dt2
    } else if dt2 == f64::INFINITY {
        dt1
    } else {
        1.0 / (1.0 / (dt1 * dt1) + 1.0 / (dt2 * dt2)).sqrt()
    }
}

/// The outcome of [`PdSolver::check_time_step`]: the stable step the request was held
/// against and how it was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStepCheck {
    /// The stable time step (s).
    pub stable: f64,
    /// How it was estimated.
    pub how: &'static str,
}

/// The round-off floor of a static residual ‖R‖ / load scale. The residual of the force sums
/// at an exact solution is a few ε (measured on the 256-particle test column: 1.5 ε in f32),
/// growing slowly with the particle count; a requested tolerance below ε is raised to it, and
/// a solver whose residual has stopped falling once below 10³ ε (1.2e-4 in f32, 2.2e-13 in
/// f64) has converged as far as the precision allows: it stops and says so. (A fixed floor of
/// 10³ ε left 1.3 % error in the f32 test column; stopping at stagnation leaves 3e-4.)
#[derive(Clone, Copy, Debug)]
pub(crate) struct RoundOff {
    /// The tolerance to aim for.
    pub target: f64,
    /// Below this a stagnating residual is accepted.
    pub accept: f64,
}

impl RoundOff {
    pub fn of<T: Real>(tolerance: f64) -> Self {
        let eps = T::EPSILON.to_f64();
        Self {
            target: tolerance.max(eps),
            accept: tolerance.max(1e3 * eps),
        }
    }

    /// The relaxation's best residual `best` has not improved by 1 % for `since` of its
    /// `done` iterations: stagnation once below `accept` and flat for 1000 iterations and a
    /// fifth of the run.
    pub fn stagnated(&self, best: f64, since: usize, done: usize) -> bool {
        best <= self.accept && since >= 1000.max(done / 5)
    }
}
pub use quasistatic::{Krylov, QuasiStatic, QuasiStaticReport, StableStep, TrialBuffers};
