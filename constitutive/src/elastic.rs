//! Isotropic linear (hypo-)elasticity made objective by the Hughes–Winget rotation.

use crate::tensor::{ddot, deviator, mean, norm};
use crate::{Branch, ConstitutiveModel, Increment, MaterialError, Update};
use nalgebra::Matrix3;
use neighbors::{Dim, DimOps, Real};

/// Isotropic elastic constants, validated at construction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elasticity<T: Real> {
    youngs: T,
    poisson: T,
    bulk: T,
    shear: T,
    lame: T,
}

impl<T: Real> Elasticity<T> {
    /// From Young's modulus E > 0 and Poisson's ratio −1 < ν < ½.
    pub fn new(youngs: f64, poisson: f64) -> Result<Self, MaterialError> {
        if !(youngs.is_finite() && youngs > 0.0) {
            return Err(MaterialError::InvalidParameter {
                name: "youngs_modulus",
                value: youngs,
                expected: "a finite value > 0 (Pa)",
            });
        }
        if !(poisson.is_finite() && poisson > -1.0 && poisson < 0.5) {
            return Err(MaterialError::InvalidParameter {
                name: "poisson_ratio",
                value: poisson,
                expected: "-1 < nu < 0.5 (nu = 0.5 is incompressible, which an explicit code cannot represent)",
            });
        }
        let (e, nu) = (youngs, poisson);
        Ok(Self {
            youngs: T::c(e),
            poisson: T::c(nu),
            bulk: T::c(e / (3.0 * (1.0 - 2.0 * nu))),
            shear: T::c(e / (2.0 * (1.0 + nu))),
            lame: T::c(e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))),
        })
    }

    /// From the bulk modulus K > 0 and the shear modulus μ > 0 (E = 9Kμ/(3K + μ), ν = (3K −
    /// 2μ)/(2 (3K + μ))).
    pub fn from_bulk_shear(bulk: f64, shear: f64) -> Result<Self, MaterialError> {
        if !(bulk.is_finite() && bulk > 0.0) {
            return Err(MaterialError::InvalidParameter {
                name: "bulk_modulus",
                value: bulk,
                expected: "a finite value > 0 (Pa)",
            });
        }
        if !(shear.is_finite() && shear > 0.0) {
            return Err(MaterialError::InvalidParameter {
                name: "shear_modulus",
                value: shear,
                expected: "a finite value > 0 (Pa)",
            });
        }
        let (k, mu) = (bulk, shear);
        Self::new(
            9.0 * k * mu / (3.0 * k + mu),
            (3.0 * k - 2.0 * mu) / (2.0 * (3.0 * k + mu)),
        )
    }

    /// Young's modulus E.
    pub fn youngs(&self) -> T {
        self.youngs
    }
    /// Poisson's ratio ν.
    pub fn poisson(&self) -> T {
        self.poisson
    }
    /// Bulk modulus K = E / (3 (1 − 2ν)).
    pub fn bulk(&self) -> T {
        self.bulk
    }
    /// Shear modulus μ = E / (2 (1 + ν)).
    pub fn shear(&self) -> T {
        self.shear
    }
    /// Lamé's λ.
    pub fn lame(&self) -> T {
        self.lame
    }
    /// The P-wave (constrained, oedometric) modulus M = K + 4μ/3 = λ + 2μ.
    pub fn p_wave_modulus(&self) -> T {
        self.bulk + T::c(4.0 / 3.0) * self.shear
    }
    /// Longitudinal wave speed √(M/ρ) for a density ρ.
    pub fn p_wave_speed(&self, density: T) -> T {
        (self.p_wave_modulus() / density).sqrt()
    }

    /// Dᵉ : ε = λ tr(ε) I + 2μ ε.
    #[inline(always)]
    pub fn apply(&self, eps: &Matrix3<T>) -> Matrix3<T> {
        let tr = eps.trace();
        let mut s = eps * (T::c(2.0) * self.shear);
        let l = self.lame * tr;
        s[(0, 0)] += l;
        s[(1, 1)] += l;
        s[(2, 2)] += l;
        s
    }

    /// ½ σ : Dᵉ⁻¹ : σ = p²/(2K) + ‖s‖²/(4μ).
    #[inline]
    pub fn complementary_energy(&self, sigma: &Matrix3<T>) -> T {
        self.complementary_energy_with_bulk(sigma, self.bulk)
    }

    /// p²/(2K) + ‖s‖²/(4μ) with another bulk modulus K than this one's (a compacting
    /// material's unloading modulus of its state).
    #[inline]
    pub fn complementary_energy_with_bulk(&self, sigma: &Matrix3<T>, bulk: T) -> T {
        let p = mean(sigma);
        let s = norm(&deviator(sigma));
        p * p / (T::c(2.0) * bulk) + s * s / (T::c(4.0) * self.shear)
    }
}

/// σⁿ⁺¹ = Q σⁿ Qᵀ + Dᵉ : γ (Eqs. 73–75): isotropic hypo-elasticity with the Hughes–Winget
/// objective update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearElastic<T: Real> {
    elasticity: Elasticity<T>,
}

impl<T: Real> LinearElastic<T> {
    /// From Young's modulus and Poisson's ratio.
    pub fn new(youngs: f64, poisson: f64) -> Result<Self, MaterialError> {
        Ok(Self {
            elasticity: Elasticity::new(youngs, poisson)?,
        })
    }

    /// The elastic constants.
    pub fn elasticity(&self) -> &Elasticity<T> {
        &self.elasticity
    }
}

/// The stress of an elastic material point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ElasticState<T: Real> {
    /// Cauchy stress (3D, tension positive).
    pub stress: Matrix3<T>,
}

impl<T: Real> neighbors::snapshot::Snapshot for ElasticState<T> {
    fn save(&self, out: &mut Vec<u8>) {
        neighbors::snapshot::Snapshot::save(&self.stress, out);
    }
    fn load(input: &mut &[u8]) -> Result<Self, neighbors::snapshot::SnapshotError> {
        Ok(Self {
            stress: neighbors::snapshot::Snapshot::load(input)?,
        })
    }
}

/// J ½(σ̌ + σ) : γ, the midpoint stress work of a step per unit reference volume.
#[inline(always)]
pub(crate) fn midpoint_work<T: Real>(
    inc: &Increment<T>,
    rotated: &Matrix3<T>,
    new: &Matrix3<T>,
) -> T {
    inc.j_mid * T::c(0.5) * (ddot(rotated, &inc.strain) + ddot(new, &inc.strain))
}

impl<T: Real, const D: usize> ConstitutiveModel<T, D> for LinearElastic<T>
where
    Dim<D>: DimOps<D>,
{
    type State = ElasticState<T>;

    fn name(&self) -> &'static str {
        "elastic"
    }
    fn initial_state(&self) -> Self::State {
        ElasticState::default()
    }
    fn prestressed(&self, sigma: &Matrix3<T>) -> Self::State {
        ElasticState { stress: *sigma }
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
        let rotated = inc.rotate(&committed.stress);
        let stress = rotated + self.elasticity.apply(&inc.strain);
        Update {
            state: ElasticState { stress },
            work: midpoint_work(inc, &rotated, &stress),
            plastic_dissipation: T::zero(),
            branch: Branch::Elastic,
        }
    }
    fn elasticity(&self) -> &Elasticity<T> {
        &self.elasticity
    }
    fn symmetric_tangent(&self) -> bool {
        true
    }
    fn is_elastic(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_and_bad_parameters() {
        let e = Elasticity::<f64>::new(98_454_200.0, 0.25).unwrap();
        // PAPER-NOTES: M = E(1 − ν)/((1 + ν)(1 − 2ν)) = 118.145 MPa for Table 1.
        assert!((e.p_wave_modulus() - 118.145e6).abs() < 1e3);
        assert!((e.lame() + 2.0 * e.shear() - e.p_wave_modulus()).abs() < 1e-6);
        for (ee, nu, name) in [
            (0.0, 0.3, "youngs_modulus"),
            (-1.0, 0.3, "youngs_modulus"),
            (f64::NAN, 0.3, "youngs_modulus"),
            (1.0, 0.5, "poisson_ratio"),
            (1.0, 0.7, "poisson_ratio"),
            (1.0, -1.0, "poisson_ratio"),
            (1.0, f64::NAN, "poisson_ratio"),
        ] {
            match Elasticity::<f32>::new(ee, nu) {
                Err(MaterialError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("E = {ee}, nu = {nu}: {other:?}"),
            }
        }
        let msg = Elasticity::<f64>::new(1.0, 0.5).unwrap_err().to_string();
        assert!(
            msg.starts_with("poisson_ratio = 0.5; expected -1 < nu < 0.5"),
            "{msg}"
        );
    }
}
