//! Drucker–Prager plasticity at finite strain with the Hughes–Winget update (Sec. 4.1,
//! Eqs. 52–66, with the corrections of PAPER-NOTES), including the return to the apex that the
//! paper leaves out.
//!
//! Stress is tension positive and p′ = tr σ / 3 (so compression, p′ < 0, raises the strength):
//!
//! - yield function (Eq. 52): f = ‖s‖ − (A(φ) c − B(φ) p′)
//! - plastic potential (Eq. 53): g = ‖s‖ − (A(ψ) c − B(ψ) p′), so Δεᵖ = Δγ (n̂ + B(ψ)/3 I)
//! - A(x) = 2√6 cos x / (3 + β sin x), B(x) = 2√6 sin x / (3 + β sin x); β = −1 puts the cone
//!   through the Mohr–Coulomb compression meridian, β = +1 through the extension meridian.
//! - linear hardening/softening (Eqs. 57–60): ċ = γ̇ Hᶜ A(φ), φ̇ = γ̇ Hᵠ (A′(φ) c − B′(φ) p′),
//!   ψ̇ = γ̇ Hᵠ (A′(ψ) c − B′(ψ) p′) (the last with Hψ); c is kept ≥ 0 and φ, ψ in [0, 89.9°].
//! - return (Eqs. 64–65): σ = σ_tr − Δγ (K B(ψ) I + 2μ n̂). Δγ solves the consistency
//!   condition f(σ, q) = 0 by Newton's method on the scalar Δγ; its first iterate is
//!   Δγ = f_tr / χ with the full denominator of Eq. (61),
//!   χ = 2μ + K B(φ) B(ψ) + Hᶜ A(φ)² + Hᵠ h_φ², h_φ = A′(φ) c − B′(φ) p′,
//!   which is the paper's Eq. (64) when Hᵠ = 0 (and exact then, f being linear in Δγ). The
//!   hardening rates and the flow direction are evaluated at the trial state.
//! - apex (tension cut-off): when the smooth return would reverse the deviator
//!   (2μ Δγ ≥ ‖s_tr‖) the trial stress lies beyond the apex of the cone; the stress returns to
//!   the apex σ = p′_apex I, p′_apex = A(φ) c / B(φ), the tensile strength, with the
//!   internal variables advanced by Δγ = ‖s_tr‖ / (2μ).
//!
//! J2 (von Mises) plasticity is the φ = ψ = 0 case: A = 2√6/3, so ‖s‖ = √(2/3) σ_y needs
//! c = σ_y / 2, and linear isotropic hardening H (σ_y + H ε̄ᵖ) is Hᶜ = H / 4
//! ([`DruckerPrager::von_mises`]).

use crate::compaction::CompactionCurve;
use crate::elastic::midpoint_work;
use crate::tensor::{deviator, mean, norm};
use crate::{Branch, ConstitutiveModel, Elasticity, Increment, MaterialError, Update};
use nalgebra::Matrix3;
use neighbors::{Dim, DimOps, Real};

/// The parameters of [`DruckerPrager`], as scene files name them (SI units, angles in
/// radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DruckerPragerParameters {
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
    /// Cohesion c (Pa), ≥ 0.
    pub cohesion: f64,
    /// Friction angle φ (rad), in [0, π/2).
    pub friction_angle: f64,
    /// Dilation angle ψ (rad), in [0, π/2); ψ ≠ φ is non-associative flow.
    pub dilation_angle: f64,
    /// β ∈ [−1, 1] of Eqs. (52)–(53).
    pub beta: f64,
    /// Hᶜ, linear hardening (> 0) or softening (< 0) modulus of the cohesion (Pa).
    pub hardening_cohesion: f64,
    /// Hᵠ, of the friction angle (rad per unit plastic multiplier per Pa of h_φ).
    pub hardening_friction: f64,
    /// Hψ, of the dilation angle.
    pub hardening_dilation: f64,
}

impl DruckerPragerParameters {
    /// Table 1 of the paper: E = 98,454,200 Pa, ν = 0.25, φ = ψ = 0.738663 rad,
    /// c = 208,848 Pa, β = −1, no hardening.
    pub fn table1() -> Self {
        Self {
            youngs_modulus: 98_454_200.0,
            poisson_ratio: 0.25,
            cohesion: 208_848.0,
            friction_angle: 0.738663,
            dilation_angle: 0.738663,
            beta: -1.0,
            hardening_cohesion: 0.0,
            hardening_friction: 0.0,
            hardening_dilation: 0.0,
        }
    }
}

impl Default for DruckerPragerParameters {
    fn default() -> Self {
        Self::table1()
    }
}

/// Largest friction or dilation angle hardening may reach (89.9°).
const MAX_ANGLE: f64 = 1.5690509975429023;

/// Drucker–Prager plasticity; see the module documentation for the equations.
///
/// ```
/// use constitutive::{ConstitutiveModel, DruckerPrager, DruckerPragerParameters};
/// let soil = DruckerPrager::<f64>::new(DruckerPragerParameters::table1()).unwrap();
/// // The unconfined compressive strength 2 c cos φ / (1 − sin φ) ≈ 945 kPa (PAPER-NOTES).
/// let p = DruckerPragerParameters::table1();
/// let q_u = 2.0 * p.cohesion * p.friction_angle.cos() / (1.0 - p.friction_angle.sin());
/// assert!((q_u - 945e3).abs() < 1e3);
/// assert!(!ConstitutiveModel::<f64, 3>::is_elastic(&soil));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DruckerPrager<T: Real> {
    elasticity: Elasticity<T>,
    params: DruckerPragerParameters,
    c0: T,
    phi0: T,
    psi0: T,
    beta: T,
    h_c: T,
    h_phi: T,
    h_psi: T,
    /// A(φ₀), B(φ₀), A(ψ₀), B(ψ₀), used while the angles do not harden.
    a_phi0: T,
    b_phi0: T,
    a_psi0: T,
    b_psi0: T,
    /// The crush curve of a compacting material ([`DruckerPrager::with_compaction`]).
    compaction: Option<CompactionCurve<T>>,
}

/// The history of a Drucker–Prager material point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DruckerPragerState<T: Real> {
    /// Cauchy stress (3D, tension positive).
    pub stress: Matrix3<T>,
    /// Current cohesion c.
    pub cohesion: T,
    /// Current friction angle φ.
    pub friction: T,
    /// Current dilation angle ψ.
    pub dilation: T,
    /// Accumulated plastic multiplier Σ Δγ.
    pub plastic_multiplier: T,
    /// Accumulated equivalent plastic strain Σ √(2/3) ‖Δεᵖ‖.
    pub plastic_strain: T,
    /// With compaction: the volumetric strain x = Σ −tr Δε (compression positive), ln(ρ/ρ₀) to
    /// the increments' second order; 0 otherwise.
    pub volumetric_strain: T,
    /// With compaction: x_max, the largest x on the crush curve so far; 0 otherwise.
    pub compaction: T,
}

use neighbors::snapshot::Snapshot;

impl<T: Real> Snapshot for DruckerPragerState<T> {
    fn save(&self, out: &mut Vec<u8>) {
        self.stress.save(out);
        for v in [
            self.cohesion,
            self.friction,
            self.dilation,
            self.plastic_multiplier,
            self.plastic_strain,
            self.volumetric_strain,
            self.compaction,
        ] {
            v.save(out);
        }
    }
    fn load(input: &mut &[u8]) -> Result<Self, neighbors::snapshot::SnapshotError> {
        Ok(Self {
            stress: Matrix3::load(input)?,
            cohesion: T::load(input)?,
            friction: T::load(input)?,
            dilation: T::load(input)?,
            plastic_multiplier: T::load(input)?,
            plastic_strain: T::load(input)?,
            volumetric_strain: T::load(input)?,
            compaction: T::load(input)?,
        })
    }
}

/// The outcome of a return mapping from a trial stress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Return<T: Real> {
    /// The returned stress and internal variables.
    pub state: DruckerPragerState<T>,
    /// The plastic multiplier of the step.
    pub delta_gamma: T,
    /// σⁿ⁺¹ : Δεᵖ, the plastic work of the step per unit current volume (≥ 0).
    pub plastic_work: T,
    /// Which branch.
    pub branch: Branch,
    /// Newton iterations on Δγ (0 for elastic and apex steps).
    pub iterations: u32,
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), MaterialError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(MaterialError::InvalidParameter {
            name,
            value,
            expected,
        })
    }
}

impl<T: Real> DruckerPrager<T> {
    /// A Drucker–Prager material; every parameter is checked.
    pub fn new(p: DruckerPragerParameters) -> Result<Self, MaterialError> {
        let elasticity = Elasticity::new(p.youngs_modulus, p.poisson_ratio)?;
        let half_pi = core::f64::consts::FRAC_PI_2;
        check(
            "cohesion",
            p.cohesion,
            p.cohesion >= 0.0,
            "a finite value >= 0 (Pa)",
        )?;
        check(
            "friction_angle",
            p.friction_angle,
            (0.0..half_pi).contains(&p.friction_angle),
            "an angle in [0, pi/2) rad",
        )?;
        check(
            "dilation_angle",
            p.dilation_angle,
            (0.0..half_pi).contains(&p.dilation_angle),
            "an angle in [0, pi/2) rad",
        )?;
        check(
            "beta",
            p.beta,
            (-1.0..=1.0).contains(&p.beta),
            "a value in [-1, 1]",
        )?;
        check(
            "hardening_cohesion",
            p.hardening_cohesion,
            true,
            "a finite modulus (Pa)",
        )?;
        check(
            "hardening_friction",
            p.hardening_friction,
            true,
            "a finite modulus",
        )?;
        check(
            "hardening_dilation",
            p.hardening_dilation,
            true,
            "a finite modulus",
        )?;
        let mut m = Self {
            elasticity,
            params: p,
            c0: T::c(p.cohesion),
            phi0: T::c(p.friction_angle),
            psi0: T::c(p.dilation_angle),
            beta: T::c(p.beta),
            h_c: T::c(p.hardening_cohesion),
            h_phi: T::c(p.hardening_friction),
            h_psi: T::c(p.hardening_dilation),
            a_phi0: T::zero(),
            b_phi0: T::zero(),
            a_psi0: T::zero(),
            b_psi0: T::zero(),
            compaction: None,
        };
        (m.a_phi0, m.b_phi0) = (m.a(m.phi0), m.b(m.phi0));
        (m.a_psi0, m.b_psi0) = (m.a(m.psi0), m.b(m.psi0));
        Ok(m)
    }

    /// J2 (von Mises) plasticity with yield stress σ_y and linear isotropic hardening
    /// modulus H (σ_y + H ε̄ᵖ): the φ = ψ = 0 case, c = σ_y/2, Hᶜ = H/4.
    pub fn von_mises(
        youngs_modulus: f64,
        poisson_ratio: f64,
        yield_stress: f64,
        hardening: f64,
    ) -> Result<Self, MaterialError> {
        check(
            "yield_stress",
            yield_stress,
            yield_stress >= 0.0,
            "a finite value >= 0 (Pa)",
        )?;
        Self::new(DruckerPragerParameters {
            youngs_modulus,
            poisson_ratio,
            cohesion: 0.5 * yield_stress,
            friction_angle: 0.0,
            dilation_angle: 0.0,
            beta: -1.0,
            hardening_cohesion: 0.25 * hardening,
            hardening_friction: 0.0,
            hardening_dilation: 0.0,
        })
    }

    /// The parameters it was built from.
    pub fn parameters(&self) -> &DruckerPragerParameters {
        &self.params
    }

    /// The elastic constants.
    pub fn elasticity(&self) -> &Elasticity<T> {
        &self.elasticity
    }

    /// A virgin state with the initial cohesion and angles, carrying the stress `sigma`. With
    /// compaction, a compressive mean stress puts the point on its crush curve (x = x_max at
    /// that pressure).
    pub fn state_with_stress(&self, sigma: &Matrix3<T>) -> DruckerPragerState<T> {
        let x = self
            .compaction
            .map_or(T::zero(), |c| c.strain_at(-mean(sigma)));
        DruckerPragerState {
            stress: *sigma,
            cohesion: self.c0,
            friction: self.phi0,
            dilation: self.psi0,
            plastic_multiplier: T::zero(),
            plastic_strain: T::zero(),
            volumetric_strain: x,
            compaction: x,
        }
    }

    /// The same cone over a crush curve for the mean stress (see [`crate::compaction`]): the
    /// bulk response becomes the curve's, the shear modulus stays E / (2 (1 + ν)) of the
    /// parameters, and [`DruckerPrager::elasticity`] reports the largest unloading modulus
    /// with that shear modulus (the stiffness stable steps need). The cone's parameters must
    /// not harden (`hardening_*` = 0).
    pub fn with_compaction(mut self, curve: CompactionCurve<T>) -> Result<Self, MaterialError> {
        for (name, h) in [
            ("hardening_cohesion", self.params.hardening_cohesion),
            ("hardening_friction", self.params.hardening_friction),
            ("hardening_dilation", self.params.hardening_dilation),
        ] {
            check(
                name,
                h,
                h == 0.0,
                "0 with compaction (the cone does not harden then)",
            )?;
        }
        let shear = self.elasticity.shear().to_f64();
        self.elasticity = Elasticity::from_bulk_shear(curve.max_modulus().to_f64(), shear)?;
        self.compaction = Some(curve);
        Ok(self)
    }

    /// The crush curve, if the material compacts.
    pub fn compaction(&self) -> Option<&CompactionCurve<T>> {
        self.compaction.as_ref()
    }

    /// The update of a compacting point (see [`crate::compaction`]).
    fn compaction_update(
        &self,
        curve: &CompactionCurve<T>,
        committed: &DruckerPragerState<T>,
        inc: &Increment<T>,
    ) -> Update<T, DruckerPragerState<T>> {
        let rotated = inc.rotate(&committed.stress);
        let two_mu = T::c(2.0) * self.elasticity.shear();
        let dx = -inc.strain.trace();
        let x1 = committed.volumetric_strain + dx;
        let k0 = curve.unloading_modulus(committed.compaction);
        // The trial pressure along the unloading line, cut to the curve and to the apex.
        let p0 = -mean(&rotated);
        let p_tr = p0 + k0 * dx;
        let (a_phi, b_phi, _) = self.coefficients(committed);
        let c = committed.cohesion;
        let tension = if b_phi > T::zero() {
            a_phi * c / b_phi
        } else {
            T::MAX
        };
        let cap = curve.pressure(x1);
        let (p1, x_max) = if p_tr >= cap {
            (cap, committed.compaction.max(x1))
        } else {
            (p_tr, committed.compaction)
        };
        let p1 = p1.max(-tension);
        let k1 = curve.unloading_modulus(x_max);
        let psi = |p: T, k: T| p * p / (T::c(2.0) * k);
        // P dxᵖ − P² dK/(2K²) with xᵖ = x − P/K, at the end of the step (as the cone's σⁿ⁺¹ :
        // Δεᵖ): zero on an unloading line, ≥ 0 on the curve (K ≥ its slope, K non-decreasing)
        // and at the apex, also for a step that runs part elastic, part on the curve.
        // The plastic volume change: what the step's Δx did not store elastically.
        let vol = dx - (p1 / k1 - p0 / k0);
        let d_vol = p1 * vol - p1 * p1 / T::c(2.0) * (k0.recip() - k1.recip());
        // Zero on an unloading line up to round-off, which alone is cut (a real negative value
        // would show in the budget and in the tests).
        let round_off = T::c(64.0)
            * T::EPSILON
            * ((p0.abs() + p1.abs()) * dx.abs() + psi(p0, k0) + psi(p1, k1));
        let d_vol = if d_vol < T::zero() && d_vol > -round_off {
            T::zero()
        } else {
            d_vol
        };
        // The deviator: trial, then radially to the cone at p1.
        let s_tr = deviator(&rotated) + deviator(&inc.strain) * two_mu;
        let s_norm = norm(&s_tr);
        let radius = (a_phi * c + b_phi * p1).max(T::zero());
        let (s1, dg) = if s_norm > radius {
            (s_tr * (radius / s_norm), (s_norm - radius) / two_mu)
        } else {
            (s_tr, T::zero())
        };
        let mut state = *committed;
        state.stress = s1 - Matrix3::identity() * p1;
        state.volumetric_strain = x1;
        state.compaction = x_max;
        state.plastic_multiplier += dg;
        state.plastic_strain +=
            T::c((2.0f64 / 3.0).sqrt()) * (dg * dg + vol * vol / T::c(3.0)).sqrt();
        let branch = if p1 == -tension && p_tr < -tension {
            Branch::Apex
        } else if dg > T::zero() || p_tr >= cap {
            Branch::Plastic
        } else {
            Branch::Elastic
        };
        Update {
            work: midpoint_work(inc, &rotated, &state.stress),
            state,
            plastic_dissipation: inc.j_mid * (d_vol + radius * dg),
            branch,
        }
    }

    #[inline(always)]
    fn denom(&self, x: T) -> T {
        T::c(3.0) + self.beta * x.sin()
    }
    /// A(x) = 2√6 cos x / (3 + β sin x).
    #[inline(always)]
    pub fn a(&self, x: T) -> T {
        T::c(2.0 * 6f64.sqrt()) * x.cos() / self.denom(x)
    }
    /// B(x) = 2√6 sin x / (3 + β sin x).
    #[inline(always)]
    pub fn b(&self, x: T) -> T {
        T::c(2.0 * 6f64.sqrt()) * x.sin() / self.denom(x)
    }
    /// A′(x) = −2√6 (3 sin x + β) / (3 + β sin x)².
    #[inline(always)]
    pub fn a_prime(&self, x: T) -> T {
        let d = self.denom(x);
        -T::c(2.0 * 6f64.sqrt()) * (T::c(3.0) * x.sin() + self.beta) / (d * d)
    }
    /// B′(x) = 6√6 cos x / (3 + β sin x)².
    #[inline(always)]
    pub fn b_prime(&self, x: T) -> T {
        let d = self.denom(x);
        T::c(6.0 * 6f64.sqrt()) * x.cos() / (d * d)
    }

    /// A and B of the friction angle and B of the dilation angle of a state.
    #[inline(always)]
    fn coefficients(&self, s: &DruckerPragerState<T>) -> (T, T, T) {
        let (a_phi, b_phi) = if s.friction == self.phi0 {
            (self.a_phi0, self.b_phi0)
        } else {
            (self.a(s.friction), self.b(s.friction))
        };
        let b_psi = if s.dilation == self.psi0 {
            self.b_psi0
        } else {
            self.b(s.dilation)
        };
        (a_phi, b_phi, b_psi)
    }

    /// The yield function f(σ, q) of Eq. (52).
    pub fn yield_function(&self, state: &DruckerPragerState<T>) -> T {
        let (a, b, _) = self.coefficients(state);
        norm(&deviator(&state.stress)) - (a * state.cohesion - b * mean(&state.stress))
    }

    /// The return mapping of Eqs. (62)–(66) from a trial stress, with the internal variables of
    /// the committed state.
    #[inline]
    pub fn return_map(&self, committed: &DruckerPragerState<T>, trial: &Matrix3<T>) -> Return<T> {
        let p_tr = mean(trial);
        let s_tr = deviator(trial);
        let s_norm = norm(&s_tr);
        let (a_phi, b_phi, b_psi) = self.coefficients(committed);
        let f_tr = s_norm - (a_phi * committed.cohesion - b_phi * p_tr);
        if f_tr <= T::zero() {
            let mut state = *committed;
            state.stress = *trial;
            return Return {
                state,
                delta_gamma: T::zero(),
                plastic_work: T::zero(),
                branch: Branch::Elastic,
                iterations: 0,
            };
        }
        self.plastic_return(committed, p_tr, &s_tr, s_norm, f_tr, (a_phi, b_phi, b_psi))
    }

    /// The plastic part of [`DruckerPrager::return_map`], for a trial state with f_tr > 0.
    #[inline(never)]
    fn plastic_return(
        &self,
        committed: &DruckerPragerState<T>,
        p_tr: T,
        s_tr: &Matrix3<T>,
        s_norm: T,
        f_tr: T,
        (a_phi, b_phi, b_psi): (T, T, T),
    ) -> Return<T> {
        let k = self.elasticity.bulk();
        let two_mu = T::c(2.0) * self.elasticity.shear();
        let c = committed.cohesion;
        let mut state = *committed;

        // Hardening rates per unit Δγ, at the trial state (Eqs. 58–60).
        let phi_n = committed.friction;
        let psi_n = committed.dilation;
        let rate_c = self.h_c * a_phi;
        let rate_phi = if self.h_phi != T::zero() {
            self.h_phi * (self.a_prime(phi_n) * c - self.b_prime(phi_n) * p_tr)
        } else {
            T::zero()
        };
        let rate_psi = if self.h_psi != T::zero() {
            self.h_psi * (self.a_prime(psi_n) * c - self.b_prime(psi_n) * p_tr)
        } else {
            T::zero()
        };
        let max_angle = T::c(MAX_ANGLE);
        let internal = |dg: T| {
            (
                (c + rate_c * dg).max(T::zero()),
                (phi_n + rate_phi * dg).max(T::zero()).min(max_angle),
                (psi_n + rate_psi * dg).max(T::zero()).min(max_angle),
            )
        };

        // Newton on the consistency condition r(Δγ) = 0 (linear, so exact in one step, when
        // the friction angle does not harden).
        let residual = |dg: T| {
            let (c1, phi1, _) = internal(dg);
            let (a1, b1) = if rate_phi == T::zero() {
                (a_phi, b_phi)
            } else {
                (self.a(phi1), self.b(phi1))
            };
            s_norm - two_mu * dg - (a1 * c1 - b1 * (p_tr - k * b_psi * dg))
        };
        let scale = s_norm + (a_phi * c).abs() + (b_phi * p_tr).abs();
        let tol = T::c(16.0) * T::EPSILON * scale;
        let mut dg = T::zero();
        let mut r = f_tr;
        let mut iterations = 0;
        if rate_phi == T::zero() {
            // Linear in Δγ (the angle is fixed): Eq. (64) with the cohesion term is exact,
            // unless softening would drive c below zero, where the kink needs Newton.
            let chi = two_mu + k * b_phi * b_psi + rate_c * a_phi;
            let dg1 = f_tr / chi;
            if c + rate_c * dg1 >= T::zero() {
                dg = dg1;
                r = T::zero();
                iterations = 1;
            }
        }
        while iterations < 25 && r.abs() > tol {
            let (c1, phi1, _) = internal(dg);
            let (a1, b1, da, db) = if rate_phi == T::zero() {
                (a_phi, b_phi, T::zero(), T::zero())
            } else {
                (
                    self.a(phi1),
                    self.b(phi1),
                    self.a_prime(phi1) * rate_phi,
                    self.b_prime(phi1) * rate_phi,
                )
            };
            let dc = if c + rate_c * dg > T::zero() {
                rate_c
            } else {
                T::zero()
            };
            // r′(Δγ) = −(2μ + A′φ̇ c + A ċ − B′φ̇ p′ + B K B(ψ)), −χ at Δγ = 0.
            let p1 = p_tr - k * b_psi * dg;
            let dr = -(two_mu + da * c1 + a1 * dc - db * p1 + b1 * k * b_psi);
            dg -= r / dr;
            if dg < T::zero() {
                dg = T::zero();
            }
            r = residual(dg);
            iterations += 1;
        }

        if two_mu * dg >= s_norm {
            // Beyond the apex: the deviator cannot reverse, the point goes to the apex, the
            // tensile strength A c / B (clamped to the trial mean stress so that the
            // volumetric plastic strain is dilatant). With φ = 0 there is no apex: a fully
            // softened J2 point (c = 0) keeps its trial mean stress.
            let dg_apex = s_norm / two_mu;
            let (c1, phi1, psi1) = internal(dg_apex);
            let b1 = self.b(phi1);
            let p_apex = if b1 > T::zero() {
                (self.a(phi1) * c1 / b1).min(p_tr)
            } else {
                p_tr
            };
            // Δεᵖ = s_tr / 2μ + (p_tr − p_apex)/(3K) I, so σ : Δεᵖ = p_apex (p_tr − p_apex)/K.
            let dev = s_norm / two_mu;
            let vol = (p_tr - p_apex) / k;
            state.stress = Matrix3::identity() * p_apex;
            state.cohesion = c1;
            state.friction = phi1;
            state.dilation = psi1;
            state.plastic_multiplier += dg_apex;
            state.plastic_strain +=
                T::c((2.0f64 / 3.0).sqrt()) * (dev * dev + vol * vol / T::c(3.0)).sqrt();
            return Return {
                state,
                delta_gamma: dg_apex,
                plastic_work: p_apex * vol,
                branch: Branch::Apex,
                iterations,
            };
        }

        let (c1, phi1, psi1) = internal(dg);
        // s = s_tr (1 − 2μΔγ/‖s_tr‖), p′ = p′_tr − K B(ψ) Δγ (Eq. 65).
        let shrink = T::one() - two_mu * dg / s_norm;
        let p1 = p_tr - k * b_psi * dg;
        state.stress = *s_tr * shrink;
        state.stress[(0, 0)] += p1;
        state.stress[(1, 1)] += p1;
        state.stress[(2, 2)] += p1;
        state.cohesion = c1;
        state.friction = phi1;
        state.dilation = psi1;
        state.plastic_multiplier += dg;
        // Δεᵖ = Δγ (n̂ + B(ψ)/3 I) with n̂ a unit deviator: ‖Δεᵖ‖ = Δγ √(1 + B(ψ)²/3) and
        // σ : Δεᵖ = Δγ (‖s‖ + B(ψ) p′).
        state.plastic_strain +=
            T::c((2.0f64 / 3.0).sqrt()) * dg * (T::one() + b_psi * b_psi / T::c(3.0)).sqrt();
        Return {
            state,
            delta_gamma: dg,
            plastic_work: dg * (s_norm * shrink + b_psi * p1),
            branch: Branch::Plastic,
            iterations,
        }
    }
}

impl<T: Real, const D: usize> ConstitutiveModel<T, D> for DruckerPrager<T>
where
    Dim<D>: DimOps<D>,
{
    type State = DruckerPragerState<T>;

    fn name(&self) -> &'static str {
        "drucker-prager"
    }
    fn initial_state(&self) -> Self::State {
        self.prestressed(&Matrix3::zeros())
    }
    fn prestressed(&self, sigma: &Matrix3<T>) -> Self::State {
        self.state_with_stress(sigma)
    }
    #[inline(always)]
    fn stress3(&self, state: &Self::State) -> Matrix3<T> {
        state.stress
    }
    #[inline]
    fn update_increment(
        &self,
        committed: &Self::State,
        inc: &Increment<T>,
    ) -> Update<T, Self::State> {
        if let Some(curve) = &self.compaction {
            return self.compaction_update(curve, committed, inc);
        }
        let rotated = inc.rotate(&committed.stress);
        let trial = rotated + self.elasticity.apply(&inc.strain);
        let ret = self.return_map(committed, &trial);
        let dissipation = inc.j_mid * ret.plastic_work;
        Update {
            work: midpoint_work(inc, &rotated, &ret.state.stress),
            state: ret.state,
            plastic_dissipation: dissipation,
            branch: ret.branch,
        }
    }
    fn elasticity(&self) -> &Elasticity<T> {
        &self.elasticity
    }
    fn plastic_strain(&self, state: &Self::State) -> T {
        state.plastic_strain
    }
    fn wave_modulus(&self, state: &Self::State) -> T {
        match &self.compaction {
            // K(x_max) + 4μ/3: the unloading modulus of the densest state reached.
            Some(curve) => {
                curve.unloading_modulus(state.compaction)
                    + T::c(4.0 / 3.0) * self.elasticity.shear()
            }
            None => self.elasticity.p_wave_modulus(),
        }
    }
    fn varying_wave_modulus(&self) -> bool {
        self.compaction.is_some()
    }
    fn strain_energy(&self, state: &Self::State) -> T {
        match &self.compaction {
            // P²/(2K(x_max)) + ‖s‖²/(4μ).
            Some(curve) => self.elasticity.complementary_energy_with_bulk(
                &state.stress,
                curve.unloading_modulus(state.compaction),
            ),
            None => self.elasticity.complementary_energy(&state.stress),
        }
    }
    fn symmetric_tangent(&self) -> bool {
        if self.compaction.is_some() {
            return false;
        }
        // Associative flow with no hardening of the angles gives a symmetric consistent tangent.
        self.params.friction_angle == self.params.dilation_angle
            && self.params.hardening_friction == 0.0
            && self.params.hardening_dilation == 0.0
    }
    fn is_elastic(&self) -> bool {
        false
    }
}
