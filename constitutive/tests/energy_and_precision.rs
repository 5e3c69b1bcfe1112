//! Energy: a closed elastic strain cycle returns its strain energy; plastic dissipation is
//! never negative. Precision: f32 and f64 agree on a long path. Bad parameters are typed
//! errors naming the parameter.

mod common;

use common::{Rng, to, to64};
use constitutive::driver::drive;
use constitutive::{
    Branch, ConstitutiveModel, DruckerPrager, DruckerPragerParameters, LinearElastic, MaterialError,
};
use nalgebra::Matrix3;
use neighbors::Real;
use proptest::prelude::*;

/// A closed cycle H(t) = A sin(π t) with a general A of size 1e-3 (stretch, shear and spin),
/// 2,000 steps out and back. Hypo-elasticity with the Hughes–Winget rate is not exactly
/// hyperelastic, but on a path that retraces itself the path dependence of the objective
/// rate enters only at second order in |A| (≈ 1e-6 relative to the peaks); round-off adds
/// ~√steps ε. We require the strain energy left at the end below 1e-6 of its peak, the net
/// work and the final stress below 1e-5 of theirs (measured: 1e-12, 2e-7 and 1e-6).
fn closed_cycle<T: Real, M: ConstitutiveModel<T, 3>>(model: &M) {
    let a = Matrix3::new(1.0, 0.4, -0.3, -0.2, -0.5, 0.6, 0.5, -0.1, 0.3) * 1e-3;
    let steps = 2000;
    let h = drive(model, model.initial_state(), steps, |k| {
        to::<T>(&(a * (std::f64::consts::PI * k as f64 / steps as f64).sin()))
    })
    .unwrap();
    assert!(h.branches.iter().all(|&b| b == Branch::Elastic));
    let energy: Vec<f64> = h
        .states
        .iter()
        .map(|s| model.strain_energy(s).to_f64())
        .collect();
    let peak_energy = energy.iter().cloned().fold(0.0, f64::max);
    let peak_work = h.work.iter().map(|w| w.to_f64()).fold(0.0, f64::max);
    let peak_stress = h.stress.iter().map(|s| to64(s).norm()).fold(0.0, f64::max);
    let (e_end, w_end) = (energy[steps], h.work[steps].to_f64());
    let s_end = to64(&h.stress[steps]).norm();
    println!(
        "{} {}: energy end/peak {:.1e}, work end/peak {:.1e}, stress end/peak {:.1e}",
        model.name(),
        T::NAME,
        e_end / peak_energy,
        w_end / peak_work,
        s_end / peak_stress
    );
    assert!(e_end <= 1e-6 * peak_energy);
    assert!(w_end.abs() <= 1e-5 * peak_work);
    assert!(s_end <= 1e-5 * peak_stress);
    // Along the way, the work done equals the stored energy to first order in |A| (J ≠ 1).
    let mid = steps / 2;
    assert!((h.work[mid].to_f64() - energy[mid]).abs() <= 1e-2 * peak_energy);
}

#[test]
fn closed_elastic_cycle_returns_its_energy() {
    closed_cycle::<f64, _>(&LinearElastic::new(98_454_200.0, 0.25).unwrap());
    closed_cycle::<f32, _>(&LinearElastic::new(98_454_200.0, 0.25).unwrap());
    // Drucker–Prager inside its yield surface under a confining pre-stress is elastic too.
    let dp = DruckerPrager::<f64>::new(DruckerPragerParameters::table1()).unwrap();
    let start = dp.state_with_stress(&(Matrix3::identity() * -2e5));
    let a = Matrix3::new(1.0, 0.4, -0.3, -0.2, -0.5, 0.6, 0.5, -0.1, 0.3) * 1e-3;
    let h = drive(&dp, start, 2000, |k| {
        a * (std::f64::consts::PI * k as f64 / 2000.0).sin()
    })
    .unwrap();
    assert!(h.branches.iter().all(|&b| b == Branch::Elastic));
    assert!((h.stress[2000] - h.stress[0]).norm() <= 1e-2 * (h.stress[1000] - h.stress[0]).norm());
}

/// Every step's dissipation J σⁿ⁺¹ : Δεᵖ is ≥ 0 along random plastic paths (compression,
/// shear, tension to the apex, unloading), for associative and non-associative soil, with
/// softening. A product of rounded factors may come out a few ε below zero where it is
/// exactly zero in exact arithmetic, hence the round-off allowance 64 ε ‖σ‖ ‖Δεᵖ‖ (bounded
/// here by the step's stress scale times its strain increment).
fn dissipation_nonnegative<T: Real>(seed: u64, psi: f64, hc: f64) -> Result<usize, TestCaseError> {
    let p = DruckerPragerParameters {
        dilation_angle: psi,
        hardening_cohesion: hc,
        ..DruckerPragerParameters::table1()
    };
    let dp = DruckerPrager::<T>::new(p).unwrap();
    let mut rng = Rng(seed);
    let mut grad = Matrix3::<f64>::zeros();
    // Mostly deviatoric (a compressive volumetric part strengthens the cone and would keep the
    // point elastic), with some dilation or compaction.
    let dev = constitutive::tensor::deviator(&rng.symmetric());
    let dir = dev / dev.norm() + Matrix3::identity() * rng.range(-0.1, 0.05);
    let mut state = ConstitutiveModel::<T, 3>::initial_state(&dp);
    let mut plastic = 0;
    for step in 0..600 {
        let wobble = constitutive::tensor::deviator(&rng.symmetric()) * 0.3;
        let sign = if (step / 150) % 2 == 0 { 1.0 } else { -0.5 };
        let dgrad = (dir + wobble) * (1e-4 * sign);
        let up = ConstitutiveModel::<T, 3>::update(
            &dp,
            &state,
            &constitutive::StepKinematics::new(to(&grad), to(&dgrad)),
        )
        .unwrap();
        grad += dgrad;
        let scale = to64(&up.state.stress).norm().max(p.cohesion) * dgrad.norm();
        prop_assert!(
            up.plastic_dissipation.to_f64() >= -64.0 * T::EPSILON.to_f64() * scale,
            "{} step {step}: dissipation {:e}",
            T::NAME,
            up.plastic_dissipation
        );
        if up.branch != Branch::Elastic {
            plastic += 1;
        }
        state = up.state;
    }
    Ok(plastic)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn plastic_dissipation_is_never_negative(seed in any::<u64>(), psi in 0.0f64..0.738663, hc in -5e6f64..5e6) {
        let n64 = dissipation_nonnegative::<f64>(seed, psi, hc)?;
        let n32 = dissipation_nonnegative::<f32>(seed, psi, hc)?;
        prop_assert!(n64 + n32 > 0, "no plastic step on this path");
    }
}

/// f32 and f64 on the same 1,000-step elastic-plastic path (compression and shear through
/// yield, with rotation). Each step rounds the stress update to f32 (ε = 1.2e-7) and the
/// errors can accumulate over the steps; on the yield surface the return mapping removes
/// the error normal to it, so the drift stays near the √steps ε level. We require the final
/// stresses to agree within 1e-4 of the stress scale (≈ 1,000 ε_f32, the linear-accumulation
/// bound) and the plastic strains within 1e-4 of their value.
#[test]
fn f32_agrees_with_f64_over_1000_steps() {
    let p = DruckerPragerParameters::table1();
    let d64 = DruckerPrager::<f64>::new(p).unwrap();
    let d32 = DruckerPrager::<f32>::new(p).unwrap();
    let path = |k: usize| {
        let t = k as f64 / 1000.0;
        let spin = 0.4 * t;
        Matrix3::new(
            -4e-2 * t,
            6e-2 * t - spin,
            0.0,
            spin,
            1e-2 * t,
            1e-3 * t,
            0.0,
            -1e-3 * t,
            8e-3 * t,
        )
    };
    let h64 = drive(
        &d64,
        d64.state_with_stress(&(Matrix3::identity() * -1e5)),
        1000,
        path,
    )
    .unwrap();
    let h32 = drive(
        &d32,
        d32.state_with_stress(&(Matrix3::identity() * -1e5)),
        1000,
        |k| to::<f32>(&path(k)),
    )
    .unwrap();
    assert!(
        h64.branches
            .iter()
            .filter(|&&b| b == Branch::Plastic)
            .count()
            > 300
    );
    let (s64, s32) = (h64.stress[1000], to64(&h32.stress[1000]));
    let scale = h64.stress.iter().map(|s| s.norm()).fold(0.0, f64::max);
    let err = (s64 - s32).norm() / scale;
    let ep = ((h64.last().plastic_strain - h32.last().plastic_strain as f64)
        / h64.last().plastic_strain)
        .abs();
    println!("f32 vs f64 after 1000 steps: stress {err:.2e} of the scale, plastic strain {ep:.2e}");
    assert!(err <= 1e-4, "stress differs by {err:e} of its scale");
    assert!(ep <= 1e-4, "plastic strain differs by {ep:e}");
}

#[test]
fn bad_parameters_are_typed_errors() {
    let t1 = DruckerPragerParameters::table1();
    let half_pi = std::f64::consts::FRAC_PI_2;
    let cases = [
        (
            DruckerPragerParameters {
                youngs_modulus: 0.0,
                ..t1
            },
            "youngs_modulus",
        ),
        (
            DruckerPragerParameters {
                youngs_modulus: -5.0,
                ..t1
            },
            "youngs_modulus",
        ),
        (
            DruckerPragerParameters {
                poisson_ratio: 0.5,
                ..t1
            },
            "poisson_ratio",
        ),
        (
            DruckerPragerParameters {
                poisson_ratio: -1.0,
                ..t1
            },
            "poisson_ratio",
        ),
        (
            DruckerPragerParameters {
                friction_angle: -0.1,
                ..t1
            },
            "friction_angle",
        ),
        (
            DruckerPragerParameters {
                friction_angle: half_pi,
                ..t1
            },
            "friction_angle",
        ),
        (
            DruckerPragerParameters {
                dilation_angle: 2.0,
                ..t1
            },
            "dilation_angle",
        ),
        (
            DruckerPragerParameters {
                dilation_angle: f64::NAN,
                ..t1
            },
            "dilation_angle",
        ),
        (
            DruckerPragerParameters {
                cohesion: -1.0,
                ..t1
            },
            "cohesion",
        ),
        (DruckerPragerParameters { beta: 1.5, ..t1 }, "beta"),
        (DruckerPragerParameters { beta: -1.01, ..t1 }, "beta"),
        (
            DruckerPragerParameters {
                hardening_cohesion: f64::INFINITY,
                ..t1
            },
            "hardening_cohesion",
        ),
    ];
    for (p, name) in cases {
        match DruckerPrager::<f64>::new(p) {
            Err(e @ MaterialError::InvalidParameter { name: n, .. }) => {
                assert_eq!(n, name);
                let msg = e.to_string();
                assert!(msg.starts_with(name) && msg.contains("expected"), "{msg}");
            }
            other => panic!("{name}: {other:?}"),
        }
        assert!(DruckerPrager::<f32>::new(p).is_err());
    }
    assert!(matches!(
        DruckerPrager::<f64>::von_mises(1e9, 0.3, -1.0, 0.0),
        Err(MaterialError::InvalidParameter {
            name: "yield_stress",
            ..
        })
    ));
    assert!(LinearElastic::<f32>::new(1e9, 0.5).is_err());
    let msg = DruckerPrager::<f64>::new(DruckerPragerParameters {
        friction_angle: 1.6,
        ..t1
    })
    .unwrap_err()
    .to_string();
    assert_eq!(
        msg,
        "friction_angle = 1.6; expected an angle in [0, pi/2) rad"
    );
}
