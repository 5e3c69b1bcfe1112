//! Elastic range, objectivity under rigid rotation, and plane strain.

mod common;

use common::{Rng, rotation, to, to64};
use constitutive::{
    Branch, ConstitutiveModel, DruckerPrager, DruckerPragerParameters, LinearElastic,
    StepKinematics, driver,
};
use nalgebra::{Matrix2, Matrix3};
use neighbors::Real;

fn soil<T: Real>() -> DruckerPrager<T> {
    DruckerPrager::new(DruckerPragerParameters::table1()).unwrap()
}

/// Below yield the Drucker–Prager update is Hooke's law: bit for bit the elastic model's
/// update, and from a stress-free state σ = λ tr ε I + 2μ ε up to the O(|ε|) difference
/// between the Hughes–Winget strain increment γ = sym(ε (I + ε/2)⁻¹) and ε, plus round-off.
fn elastic_range<T: Real>() {
    let dp = soil::<T>();
    let el = LinearElastic::<T>::new(98_454_200.0, 0.25).unwrap();
    let mut rng = Rng(11);
    let mut compared = 0;
    for _ in 0..2000 {
        // Strains of 1e-4 to 1e-3: large enough for f32 to represent them to ~1e-3
        // relative, small enough to stay elastic under the pre-stress.
        let size = 1e-3 * rng.range(0.1, 1.0);
        let eps = rng.symmetric() * size;
        let pre = rng.symmetric() * 2e4 + Matrix3::identity() * -1e5;
        let step = StepKinematics::new(Matrix3::<T>::zeros(), to::<T>(&eps));
        let up_dp = ConstitutiveModel::<T, 3>::update(&dp, &dp.state_with_stress(&to(&pre)), &step)
            .unwrap();
        if up_dp.branch != Branch::Elastic {
            continue;
        }
        compared += 1;
        let up_el = ConstitutiveModel::<T, 3>::update(
            &el,
            &ConstitutiveModel::<T, 3>::prestressed(&el, &to(&pre)),
            &step,
        )
        .unwrap();
        assert_eq!(
            up_dp.state.stress, up_el.state.stress,
            "elastic branch differs from the elastic model"
        );
        // Hooke from zero stress.
        let up = ConstitutiveModel::<T, 3>::update(
            &el,
            &ConstitutiveModel::<T, 3>::initial_state(&el),
            &step,
        )
        .unwrap();
        let e = el.elasticity();
        let (lam, mu) = (e.lame().to_f64(), e.shear().to_f64());
        let hooke = Matrix3::identity() * (lam * eps.trace()) + eps * (2.0 * mu);
        let err = (to64(&up.state.stress) - hooke).norm() / hooke.norm();
        let tol = 2.0 * size + 200.0 * T::EPSILON.to_f64();
        assert!(err <= tol, "{}: Hooke error {err:e} > {tol:e}", T::NAME);
    }
    assert!(compared > 1500, "only {compared} elastic cases");
}

#[test]
fn elastic_range_is_hookes_law_f64() {
    elastic_range::<f64>();
}
#[test]
fn elastic_range_is_hookes_law_f32() {
    elastic_range::<f32>();
}

/// A pre-stressed point with a general stress, rotated rigidly by `angle` about a general
/// axis over 1,000 steps, must end at R σ Rᵀ with unchanged invariants. Hughes–Winget is exact
/// for rigid rotations (Q = ΔR, γ = 0), so only round-off remains: it grows at most linearly
/// with the steps, and we allow 4 ε per step of the stress norm. The rotated stress under the
/// transposed convention (Qᵀ σ Q, the paper's printed Eq. 75) is far away, so the test can
/// tell the two apart.
fn objectivity<T: Real, M: ConstitutiveModel<T, 3>>(model: &M, angle: f64)
where
    M::State: Copy,
{
    let sigma0 = Matrix3::new(3.0, 1.0, -0.5, 1.0, -2.0, 0.7, -0.5, 0.7, 1.5) * 1e4
        + Matrix3::identity() * -4e4;
    let steps = 1000;
    let h = driver::drive(model, model.prestressed(&to(&sigma0)), steps, |k| {
        to::<T>(&(rotation(angle * k as f64 / steps as f64) - Matrix3::identity()))
    })
    .unwrap();
    assert!(
        h.branches.iter().all(|&b| b == Branch::Elastic),
        "rigid rotation yielded"
    );
    let r = rotation(angle);
    let expected = r * sigma0 * r.transpose();
    let end = to64(&model.stress3(h.last()));
    let tol = 4.0 * steps as f64 * T::EPSILON.to_f64() * sigma0.norm();
    let err = (end - expected).norm();
    println!(
        "{} {} rotated {:.0}°: |σ − RσRᵀ| / |σ| = {:.1e} (bound {:.1e})",
        model.name(),
        T::NAME,
        angle.to_degrees(),
        err / sigma0.norm(),
        tol / sigma0.norm()
    );
    assert!(
        err <= tol,
        "{} {} at {angle} rad: |σ − RσRᵀ| = {err:e} > {tol:e}",
        model.name(),
        T::NAME
    );
    let wrong = r.transpose() * sigma0 * r;
    assert!(
        (wrong - expected).norm() > 1e3 * tol,
        "this angle cannot tell Q from Qᵀ"
    );
    // Invariants.
    let inv = |m: &Matrix3<f64>| (m.trace(), (m * m).trace(), m.determinant());
    let (a, b) = (inv(&sigma0), inv(&end));
    let s = sigma0.norm();
    assert!(
        (a.0 - b.0).abs() <= tol
            && (a.1 - b.1).abs() <= 2.0 * tol * s
            && (a.2 - b.2).abs() <= 3.0 * tol * s * s
    );
}

#[test]
fn rigid_rotation_is_objective() {
    for angle in [30f64.to_radians(), 123f64.to_radians()] {
        objectivity::<f64, _>(&LinearElastic::new(98_454_200.0, 0.25).unwrap(), angle);
        objectivity::<f32, _>(&LinearElastic::new(98_454_200.0, 0.25).unwrap(), angle);
        objectivity::<f64, _>(&soil::<f64>(), angle);
        objectivity::<f32, _>(&soil::<f32>(), angle);
    }
}

/// Plane strain: a 2D update equals the 3D update of the embedded step (F_zz = 1), keeps the
/// out-of-plane stress σ_zz = ν(σ_xx + σ_yy) in the elastic range, and yields the same way.
#[test]
fn plane_strain_is_the_embedded_3d_update() {
    let dp = soil::<f64>();
    let steps = 400;
    let path2 = |k: usize| {
        let t = k as f64 / steps as f64;
        Matrix2::new(-2e-3 * t, 1e-2 * t, 0.0, 1e-3 * t)
    };
    let path3 = |k: usize| constitutive::tensor::embed(&path2(k));
    let h2 = driver::drive::<f64, 2, _>(
        &dp,
        ConstitutiveModel::<f64, 2>::initial_state(&dp),
        steps,
        path2,
    )
    .unwrap();
    let h3 = driver::drive::<f64, 3, _>(
        &dp,
        ConstitutiveModel::<f64, 3>::initial_state(&dp),
        steps,
        path3,
    )
    .unwrap();
    assert_eq!(h2.stress, h3.stress);
    assert!(h2.branches.contains(&Branch::Plastic));
    let first_plastic = h2
        .branches
        .iter()
        .position(|&b| b != Branch::Elastic)
        .unwrap();
    let s = h2.stress[first_plastic - 1];
    assert!((s[(2, 2)] - 0.25 * (s[(0, 0)] + s[(1, 1)])).abs() < 1e-6 * s.norm());
}
