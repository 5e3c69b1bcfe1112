//! The kinematics of one step and the Hughes–Winget increment (Sec. 4.1, Eqs. 67–76).
//!
//! A solver hands a material point the displacement gradient at the start of the step,
//! ∇_X uⁿ = Fⁿ − I, and the gradient of the step's displacement increment, ∇_X Δu (Eq. 69).
//! Because the correspondence deformation gradient of Eqs. (68)–(69) is linear in the particle
//! positions, that is equivalent to the paper's F^{n+α} and ∇_X Δu:
//!
//! - F^{n+α} = I + ∇_X uⁿ + α ∇_X Δu      (Eqs. 67–68; α = ½ throughout, as the paper uses)
//! - G = ∇_X Δu · (F^{n+α})⁻¹             (Eq. 70, the increment gradient on x^{n+α})
//! - γ = (G + Gᵀ)/2, ω = (G − Gᵀ)/2       (Eqs. 71–72)
//! - Q = (I − ½ω)⁻¹ (I + ½ω)              (Eq. 76 as PAPER-NOTES reads it)
//!
//! and the objective stress update rotates the old stress as σ̌ = Q σⁿ Qᵀ (Eq. 75 with the
//! convention of PAPER-NOTES: the paper's Ωᵀ σ Ω is the transpose).
//!
//! Gradients of displacements rather than deformation gradients are the input on purpose
//! (PAPER-NOTES, "Precision"): in f32 a strain increment of 1e-7 is lost entirely in
//! F = I + 1e-7, but ∇_X Δu computed from displacement increments keeps its full relative
//! precision. [`StepKinematics::from_deformation_gradients`] exists for convenience and says
//! what it costs.

use crate::MaterialError;
use crate::tensor::{
    cayley_rotation, embed, embed_gradient, inverse_and_det, mul, rotate_symmetric, sym,
};
use nalgebra::{Matrix3, SMatrix};
use neighbors::{Dim, DimOps, Real};

/// The kinematics of one step: ∇_X uⁿ and ∇_X Δu (D × D; 2D is plane strain, 1D uniaxial
/// strain).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepKinematics<T: Real, const D: usize> {
    /// Displacement gradient at the start of the step, Fⁿ − I.
    pub grad_u: SMatrix<T, D, D>,
    /// Gradient of the displacement increment of the step, ∇_X Δu = Fⁿ⁺¹ − Fⁿ (Eq. 69).
    pub grad_du: SMatrix<T, D, D>,
}

/// The Hughes–Winget increment of a step, in 3D: what a [`crate::ConstitutiveModel`] needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Increment<T: Real> {
    /// γ = sym(G), the strain increment on the midpoint configuration (Eq. 71).
    pub strain: Matrix3<T>,
    /// Q, the incremental rotation (Eq. 76).
    pub rotation: Matrix3<T>,
    /// det F^{n+α}, to turn Cauchy stress power into work per unit reference volume.
    pub j_mid: T,
    /// det F^{n+1}.
    pub j_new: T,
}

impl<T: Real, const D: usize> StepKinematics<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// A step from ∇_X uⁿ by ∇_X Δu.
    pub fn new(grad_u: SMatrix<T, D, D>, grad_du: SMatrix<T, D, D>) -> Self {
        Self { grad_u, grad_du }
    }

    /// A step from Fⁿ to Fⁿ⁺¹. The difference Fⁿ⁺¹ − Fⁿ is rounded once more than a solver's
    /// ∇_X Δu would be: in f32 it carries an absolute error of ~1e-7 per step.
    pub fn from_deformation_gradients(f_old: SMatrix<T, D, D>, f_new: SMatrix<T, D, D>) -> Self {
        Self {
            grad_u: f_old - SMatrix::<T, D, D>::identity(),
            grad_du: f_new - f_old,
        }
    }

    /// Fⁿ.
    #[inline(always)]
    pub fn f_old(&self) -> SMatrix<T, D, D> {
        SMatrix::<T, D, D>::identity() + self.grad_u
    }

    /// Fⁿ⁺¹.
    #[inline(always)]
    pub fn f_new(&self) -> SMatrix<T, D, D> {
        SMatrix::<T, D, D>::identity() + self.grad_u + self.grad_du
    }

    /// F^{n+½}.
    #[inline(always)]
    pub fn f_mid(&self) -> SMatrix<T, D, D> {
        SMatrix::<T, D, D>::identity() + self.grad_u + self.grad_du * T::c(0.5)
    }

    /// The Hughes–Winget increment: G, γ, Q and the Jacobians.
    #[inline]
    pub fn increment(&self) -> Result<Increment<T>, MaterialError> {
        let f_mid = embed_gradient(&self.f_mid());
        let f_new = embed_gradient(&self.f_new());
        let (f_mid_inv, j_mid) = inverse_and_det(&f_mid);
        let j_new = Dim::<3>::det(&f_new);
        // Every entry of F enters its determinant with a cofactor, so a NaN or infinite input
        // makes det F NaN or infinite: checking the two determinants catches it.
        for (j, at) in [(j_mid, "middle"), (j_new, "end")] {
            if !j.is_finite() {
                return Err(MaterialError::NonFiniteKinematics);
            }
            if !(j > T::zero()) {
                return Err(MaterialError::InvertedDeformation {
                    det: j.to_f64(),
                    at,
                });
            }
        }
        let g = mul(&embed(&self.grad_du), &f_mid_inv);
        Ok(Increment {
            strain: sym(&g),
            rotation: cayley_rotation(&g),
            j_mid,
            j_new,
        })
    }
}

impl<T: Real> Increment<T> {
    /// The increment of a step with no deformation.
    pub fn none() -> Self {
        Self {
            strain: Matrix3::zeros(),
            rotation: Matrix3::identity(),
            j_mid: T::one(),
            j_new: T::one(),
        }
    }

    /// σ̌ = Q σ Qᵀ (Eq. 75 as corrected), for a symmetric σ.
    #[inline(always)]
    pub fn rotate(&self, sigma: &Matrix3<T>) -> Matrix3<T> {
        rotate_symmetric(&self.rotation, sigma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn rigid_rotation_gives_exact_rotation_and_no_strain() {
        // Hughes–Winget is exact for a rigid rotation increment: Q = ΔR, γ = 0.
        let rot = |t: f64| Matrix2::new(t.cos(), -t.sin(), t.sin(), t.cos());
        let step = StepKinematics::from_deformation_gradients(rot(0.2), rot(0.5));
        let inc = step.increment().unwrap();
        let dr = embed_gradient(&(rot(0.5) * rot(0.2).transpose()));
        assert!((inc.rotation - dr).norm() < 1e-15);
        assert!(inc.strain.norm() < 1e-15);
    }

    #[test]
    fn tiny_increments_survive_in_f32() {
        // A strain increment of 1e-9 on top of a strain of 1e-3: lost in F, kept in ∇Δu.
        let grad_u = Matrix2::new(1e-3_f32, 0.0, 0.0, 0.0);
        let grad_du = Matrix2::new(1e-9_f32, 0.0, 0.0, 0.0);
        let inc = StepKinematics::new(grad_u, grad_du).increment().unwrap();
        assert!((inc.strain[(0, 0)] / (1e-9 / (1.0 + 1e-3)) - 1.0).abs() < 1e-6);
        let lossy = StepKinematics::from_deformation_gradients(
            Matrix2::identity() + grad_u,
            Matrix2::identity() + grad_u + grad_du,
        );
        assert_eq!(lossy.increment().unwrap().strain[(0, 0)], 0.0);
    }

    #[test]
    fn inverted_and_non_finite_steps_are_errors() {
        let step = StepKinematics::new(Matrix2::zeros(), Matrix2::new(-2.0, 0.0, 0.0, 0.0_f64));
        assert!(matches!(
            step.increment(),
            Err(MaterialError::InvertedDeformation { at: "middle", .. })
        ));
        let nan = StepKinematics::new(Matrix2::zeros(), Matrix2::new(f64::NAN, 0.0, 0.0, 0.0));
        assert_eq!(nan.increment(), Err(MaterialError::NonFiniteKinematics));
    }
}
