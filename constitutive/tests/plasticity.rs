//! Drucker–Prager against independent formulas: triaxial compression strength, hardening and
//! softening along monotonic plastic paths, and the J2 limit against a classical radial
//! return.

mod common;

use common::{Rng, to, to64};
use constitutive::driver::{AxisControl, drive, drive_mixed};
use constitutive::tensor::{deviator, mean, norm};
use constitutive::{Branch, ConstitutiveModel, DruckerPrager, DruckerPragerParameters, Increment};
use nalgebra::Matrix3;
use neighbors::Real;

/// Triaxial compression at confining stress σ₃ (compression positive): with β = −1 the cone
/// passes through the Mohr–Coulomb compression meridian, so the deviator at failure is
/// q = 2 (c cos φ + σ₃ sin φ) / (1 − sin φ) (PAPER-NOTES; q_u ≈ 945 kPa unconfined with
/// Table 1). The point is brought to −σ₃ I, then compressed axially (strain controlled) with
/// the lateral stresses held at −σ₃ by the driver's Newton iteration. On the cone f = 0 to
/// round-off and the confinement is met to `rel_tol`, so the plateau deviator matches the
/// formula to a small multiple of ε (f64: 1e-9, f32: 1e-4 with the lateral tolerance 1e-6).
fn triaxial<T: Real>(sigma3: f64) -> (f64, f64) {
    let p = DruckerPragerParameters::table1();
    let dp = DruckerPrager::<T>::new(p).unwrap();
    let start = dp.state_with_stress(&to(&(Matrix3::identity() * -sigma3)));
    let (c, phi) = (p.cohesion, p.friction_angle);
    let exact = 2.0 * (c * phi.cos() + sigma3 * phi.sin()) / (1.0 - phi.sin());
    // Axial strain up to about twice the elastic strain at failure, in 600 steps.
    let steps = 600;
    let de = 2.0 * exact / p.youngs_modulus / steps as f64;
    let rel_tol = T::c(if T::NAME == "f32" { 1e-6 } else { 1e-12 });
    let h = drive_mixed::<T, 3, _>(&dp, start, steps, rel_tol, |k| {
        [
            AxisControl::Stress(T::c(-sigma3)),
            AxisControl::Stress(T::c(-sigma3)),
            AxisControl::Strain(T::c(-de * k as f64)),
        ]
    })
    .unwrap();
    assert!(
        h.branches.contains(&Branch::Plastic),
        "σ₃ = {sigma3}: never yielded"
    );
    let q_max = h
        .stress
        .iter()
        .map(|s| (s[(0, 0)] - s[(2, 2)]).to_f64())
        .fold(0.0, f64::max);
    (q_max, exact)
}

#[test]
fn triaxial_compression_strength() {
    for sigma3 in [0.0, 50e3, 200e3, 1e6] {
        let (q64, exact) = triaxial::<f64>(sigma3);
        let (q32, _) = triaxial::<f32>(sigma3);
        println!("σ₃ = {sigma3:8.0} Pa: q = {q64:.1} (f64), {q32:.1} (f32), exact {exact:.1}");
        assert!(
            (q64 - exact).abs() <= 1e-9 * exact,
            "f64 σ₃ = {sigma3}: {q64} vs {exact}"
        );
        assert!(
            (q32 - exact).abs() <= 1e-4 * exact,
            "f32 σ₃ = {sigma3}: {q32} vs {exact}"
        );
        if sigma3 == 0.0 {
            assert!((exact - 945e3).abs() < 1e3, "q_u = {exact}");
        }
    }
}

/// Simple shear from a hydrostatic pre-stress p₀: the path is isochoric (tr γ = 0 exactly for
/// simple shear) and with ψ = 0 the plastic flow is too, so p′ stays p₀ and the hardening laws
/// of Eq. (66) become ordinary differential equations in the plastic multiplier γ alone.
fn shear_path<T: Real>(
    p: DruckerPragerParameters,
    steps: usize,
    total: f64,
) -> (
    DruckerPrager<T>,
    constitutive::driver::PointHistory<T, 3, constitutive::DruckerPragerState<T>>,
) {
    let dp = DruckerPrager::<T>::new(p).unwrap();
    let start = dp.state_with_stress(&to(&(Matrix3::identity() * -150e3)));
    let h = drive(&dp, start, steps, |k| {
        let mut g = Matrix3::<T>::zeros();
        g[(0, 1)] = T::c(total * k as f64 / steps as f64);
        g
    })
    .unwrap();
    (dp, h)
}

fn assert_on_cone<T: Real>(
    dp: &DruckerPrager<T>,
    h: &constitutive::driver::PointHistory<T, 3, constitutive::DruckerPragerState<T>>,
) {
    let mut plastic = 0;
    for (s, b) in h.states.iter().zip(&h.branches) {
        if *b == Branch::Plastic {
            plastic += 1;
            let scale = norm(&to64(&s.stress)) + 1.0;
            let f = dp.yield_function(s).to_f64();
            assert!(
                f.abs() <= 256.0 * T::EPSILON.to_f64() * scale,
                "{}: f = {f:e} on a plastic step",
                T::NAME
            );
        }
    }
    assert!(plastic > 100, "only {plastic} plastic steps");
}

/// Hᶜ alone: the cohesion follows c = c₀ + Hᶜ A(φ) Σ Δγ exactly (φ fixed, Eq. 66).
fn cohesion_hardening<T: Real>() {
    let base = DruckerPragerParameters {
        dilation_angle: 0.0,
        ..DruckerPragerParameters::table1()
    };
    for hc in [2e7, -2e6] {
        let p = DruckerPragerParameters {
            hardening_cohesion: hc,
            ..base
        };
        let (dp, h) = shear_path::<T>(p, 2000, 0.05);
        assert_on_cone(&dp, &h);
        let s = h.last();
        let expected =
            p.cohesion + hc * dp.a(T::c(p.friction_angle)).to_f64() * s.plastic_multiplier.to_f64();
        let expected = expected.max(0.0);
        assert!(
            (s.cohesion.to_f64() - expected).abs()
                <= 1e-9 * p.cohesion + 1e3 * T::EPSILON.to_f64() * expected,
            "{} Hc = {hc}: c = {} vs {expected}",
            T::NAME,
            s.cohesion
        );
        assert!(
            (s.cohesion.to_f64() - p.cohesion).abs() > 1e3,
            "cohesion did not change"
        );
    }
}

#[test]
fn cohesion_hardening_and_softening() {
    cohesion_hardening::<f64>();
    cohesion_hardening::<f32>();
}

/// Hᵠ alone, at constant p′ = p₀: dφ/dγ = Hᵠ (A′(φ) c − B′(φ) p₀). The model integrates it
/// explicitly (forward Euler in Δγ, Eq. 66); the reference is RK4 with 10⁴ steps over the
/// model's own accumulated γ. Euler is first order, so halving the load steps halves the
/// error; the finer run must be within 1 % of the change of φ.
#[test]
fn friction_hardening_follows_eq_66() {
    let base = DruckerPragerParameters {
        dilation_angle: 0.0,
        ..DruckerPragerParameters::table1()
    };
    let p = DruckerPragerParameters {
        hardening_friction: 2e-5,
        ..base
    };
    let rhs = |dp: &DruckerPrager<f64>, phi: f64| {
        p.hardening_friction * (dp.a_prime(phi) * p.cohesion - dp.b_prime(phi) * -150e3)
    };
    let mut errors = Vec::new();
    for steps in [1000, 2000] {
        let (dp, h) = shear_path::<f64>(p, steps, 0.05);
        assert_on_cone(&dp, &h);
        let s = h.last();
        assert!(
            (mean(&s.stress) + 150e3).abs() < 1e-6,
            "p′ drifted: {}",
            mean(&s.stress)
        );
        let gamma = s.plastic_multiplier;
        let n = 10_000;
        let dg = gamma / n as f64;
        let mut phi = p.friction_angle;
        for _ in 0..n {
            let k1 = rhs(&dp, phi);
            let k2 = rhs(&dp, phi + 0.5 * dg * k1);
            let k3 = rhs(&dp, phi + 0.5 * dg * k2);
            let k4 = rhs(&dp, phi + dg * k3);
            phi += dg / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        let change = phi - p.friction_angle;
        assert!(change.abs() > 1e-2, "φ hardly changed ({change})");
        errors.push(((s.friction - phi) / change).abs());
    }
    println!(
        "relative error in Δφ: {:.2e} (1000 steps), {:.2e} (2000 steps)",
        errors[0], errors[1]
    );
    assert!(errors[1] < 0.01, "Δφ off by {:.2e}", errors[1]);
    assert!(
        errors[1] < 0.7 * errors[0],
        "not converging at first order: {errors:?}"
    );
}

/// Hψ alone: ψ does not enter f, so the return stays on the cone while the flow direction
/// changes; ψ must follow Eq. (66) step by step, ψₖ₊₁ = ψₖ + Δγₖ Hψ (A′(ψₖ) c − B′(ψₖ) p′_tr),
/// with p′_tr = p′ₖ₊₁ + K B(ψₖ) Δγₖ recovered from the recorded states.
fn dilation_hardening<T: Real>() {
    let p = DruckerPragerParameters {
        dilation_angle: 0.1,
        hardening_dilation: 1e-7,
        ..DruckerPragerParameters::table1()
    };
    let (dp, h) = shear_path::<T>(p, 2000, 0.05);
    assert_on_cone(&dp, &h);
    let k = dp.elasticity().bulk().to_f64();
    let mut checked = 0;
    for w in 0..h.steps() {
        let (a, b) = (&h.states[w], &h.states[w + 1]);
        let dg = (b.plastic_multiplier - a.plastic_multiplier).to_f64();
        if h.branches[w + 1] != Branch::Plastic || dg == 0.0 {
            continue;
        }
        let psi = a.dilation;
        let p_tr = mean(&b.stress).to_f64() + k * dp.b(psi).to_f64() * dg;
        let rate = p.hardening_dilation
            * (dp.a_prime(psi).to_f64() * a.cohesion.to_f64() - dp.b_prime(psi).to_f64() * p_tr);
        let expected = psi.to_f64() + dg * rate;
        let tol = 1e3 * T::EPSILON.to_f64() * (1.0 + expected.abs());
        assert!(
            (b.dilation.to_f64() - expected).abs() <= tol,
            "{} step {w}: ψ = {} vs {expected}",
            T::NAME,
            b.dilation
        );
        checked += 1;
    }
    assert!(checked > 100);
    assert!(
        (h.last().dilation.to_f64() - p.dilation_angle).abs() > 1e-3,
        "ψ hardly changed"
    );
}

#[test]
fn dilation_hardening_follows_eq_66() {
    dilation_hardening::<f64>();
    dilation_hardening::<f32>();
}

/// φ = ψ = 0 is J2: compare with a classical small-strain radial return with linear isotropic
/// hardening, written here independently, fed the same strain increments (no rotation).
fn j2_limit<T: Real>() {
    let (e, nu, sy, hh) = (200e9, 0.3, 250e6, 2e9);
    let dp = DruckerPrager::<T>::von_mises(e, nu, sy, hh).unwrap();
    let (k, mu) = (e / (3.0 * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)));
    let mut rng = Rng(42);
    let mut state = ConstitutiveModel::<T, 3>::initial_state(&dp);
    let (mut sigma, mut ep) = (Matrix3::<f64>::zeros(), 0.0);
    let mut plastic = 0;
    for step in 0..2000 {
        // A loading direction that wanders slowly, so yielding, unloading and reloading occur.
        let de = (rng.symmetric() * 0.3
            + Matrix3::new(1.0, 0.2, 0.0, 0.2, -0.5, 0.1, 0.0, 0.1, -0.5)
                * (step as f64 * 0.01).cos())
            * 2e-5;
        let inc = Increment {
            strain: to::<T>(&de),
            ..Increment::none()
        };
        let up = ConstitutiveModel::<T, 3>::update_increment(&dp, &state, &inc);
        state = up.state;
        // Reference radial return.
        let tr = sigma
            + Matrix3::identity() * (k * de.trace() - 2.0 * mu / 3.0 * de.trace())
            + de * (2.0 * mu);
        let s_tr = deviator(&tr);
        let f = norm(&s_tr) - (2.0f64 / 3.0).sqrt() * (sy + hh * ep);
        if f > 0.0 {
            let dg = f / (2.0 * mu + 2.0 / 3.0 * hh);
            sigma = tr - s_tr / norm(&s_tr) * (2.0 * mu * dg);
            ep += (2.0f64 / 3.0).sqrt() * dg;
            plastic += 1;
        } else {
            sigma = tr;
        }
        let err = (to64(&state.stress) - sigma).norm();
        let tol = 1e3 * T::EPSILON.to_f64() * sy;
        assert!(err <= tol, "{} step {step}: |σ − σ_J2| = {err:e}", T::NAME);
        assert!(
            (state.plastic_strain.to_f64() - ep).abs() <= 1e3 * T::EPSILON.to_f64() * (ep + 1e-3)
        );
    }
    assert!(plastic > 200, "only {plastic} plastic steps");
}

#[test]
fn j2_limit_matches_radial_return() {
    j2_limit::<f64>();
    j2_limit::<f32>();
}
