//! The Drucker–Prager return mapping on random trial states: on the smooth part of the cone the
//! returned stress satisfies f = 0, keeps ‖s‖ > 0 and satisfies the flow rule
//! σ_tr − σ ∥ Dᵉ : ∂g/∂σ = 2μ n̂ + K B(ψ) I; beyond the apex it is the apex. Both branches are
//! exercised and counted, for several parameter sets (associative and not, β = −1, 0, 1).
//!
//! Tolerances: the return evaluates a handful of sums and one square root per component, so
//! |f| is a few ε times the stress scale ‖s_tr‖ + |A c| + |B p_tr|; we allow 64 ε. The flow
//! direction is compared after normalisation; σ_tr − σ is a difference of stresses of that
//! scale, so its direction is good to ε · scale / ‖σ_tr − σ‖, and we allow 64 times that.

mod common;

use common::{Rng, to, to64};
use constitutive::tensor::{deviator, mean, norm};
use constitutive::{Branch, DruckerPrager, DruckerPragerParameters};
use nalgebra::Matrix3;
use neighbors::Real;
use proptest::prelude::*;

fn variants() -> Vec<DruckerPragerParameters> {
    let t1 = DruckerPragerParameters::table1();
    vec![
        t1,
        // Non-associative: ψ = 0.2 rad < φ.
        DruckerPragerParameters {
            dilation_angle: 0.2,
            ..t1
        },
        // Non-associative and no dilation at all.
        DruckerPragerParameters {
            dilation_angle: 0.0,
            ..t1
        },
        // The extension meridian and the middle cone.
        DruckerPragerParameters { beta: 1.0, ..t1 },
        DruckerPragerParameters {
            beta: 0.0,
            dilation_angle: 0.4,
            ..t1
        },
    ]
}

/// A trial stress with mean stress p (in units of c) and deviator norm q (in units of c).
fn trial(rng: &mut Rng, c: f64, p: f64, q: f64) -> Matrix3<f64> {
    let s = deviator(&rng.symmetric());
    let s = s * (q * c / norm(&s).max(1e-300));
    s + Matrix3::identity() * (p * c)
}

/// Checks one trial; returns the branch.
fn check_one<T: Real>(
    dp: &DruckerPrager<T>,
    p: &DruckerPragerParameters,
    tr64: &Matrix3<f64>,
) -> Result<Branch, String> {
    let committed = dp.state_with_stress(&Matrix3::zeros());
    let tr = to::<T>(tr64);
    let ret = dp.return_map(&committed, &tr);
    let eps = T::EPSILON.to_f64();
    let (k, mu) = (
        dp.elasticity().bulk().to_f64(),
        dp.elasticity().shear().to_f64(),
    );
    let (phi, psi) = (p.friction_angle, p.dilation_angle);
    let (a_phi, b_phi, b_psi) = (
        dp.a(T::c(phi)).to_f64(),
        dp.b(T::c(phi)).to_f64(),
        dp.b(T::c(psi)).to_f64(),
    );
    let c = p.cohesion;
    let (p_tr, s_tr) = (mean(tr64), norm(&deviator(tr64)));
    let scale = s_tr + (a_phi * c).abs() + (b_phi * p_tr).abs();
    let f_tr = s_tr - (a_phi * c - b_phi * p_tr);
    // Beyond the apex, computed independently of the return: the smooth return (exact for
    // perfect plasticity) would need Δγ = f_tr / (2μ + K B(φ) B(ψ)) ≥ ‖s_tr‖ / (2μ).
    let dg_smooth = f_tr / (2.0 * mu + k * b_phi * b_psi);
    let beyond_apex = f_tr > 0.0 && 2.0 * mu * dg_smooth >= s_tr;
    let sigma = to64(&ret.state.stress);
    let f = dp.yield_function(&ret.state).to_f64();
    match ret.branch {
        Branch::Elastic => {
            if f_tr > 64.0 * eps * scale {
                return Err(format!("elastic branch with f_tr = {f_tr:e}"));
            }
            if ret.state.stress != tr {
                return Err("elastic branch changed the stress".into());
            }
        }
        Branch::Plastic => {
            if beyond_apex && f_tr > 64.0 * eps * scale {
                return Err(format!(
                    "smooth return for a trial beyond the apex (f_tr = {f_tr:e})"
                ));
            }
            if f.abs() > 64.0 * eps * scale {
                return Err(format!("|f| = {:e} > {:e}", f.abs(), 64.0 * eps * scale));
            }
            let s = norm(&deviator(&sigma));
            if !(s > 0.0) {
                return Err("‖s‖ = 0 after a smooth return".into());
            }
            // Flow rule: σ_tr − σ ∥ 2μ n̂ + K B(ψ) I.
            let d = tr64 - sigma;
            let n_hat = deviator(tr64) / s_tr;
            let g = n_hat * (2.0 * mu) + Matrix3::identity() * (k * b_psi);
            let (dn, gn) = (d / norm(&d), g / norm(&g));
            let err = norm(&(dn - gn));
            // d is a difference of stresses of size `scale`: its direction carries a relative
            // error of ε · scale / ‖d‖.
            if err > 64.0 * eps * (1.0 + scale / norm(&d).max(1e-300)) {
                return Err(format!("flow direction off by {err:e}"));
            }
        }
        Branch::Apex => {
            if !beyond_apex && f_tr > 0.0 && (2.0 * mu * dg_smooth - s_tr) < -1e3 * eps * s_tr {
                return Err(format!(
                    "apex return for a trial not beyond it (2μΔγ − ‖s‖ = {:e})",
                    2.0 * mu * dg_smooth - s_tr
                ));
            }
            let apex = a_phi * c / b_phi;
            let want = Matrix3::identity() * apex.min(p_tr);
            if norm(&(sigma - want)) > 64.0 * eps * scale {
                return Err(format!("apex stress {sigma} instead of {apex} I"));
            }
        }
    }
    Ok(ret.branch)
}

fn sweep<T: Real>() {
    for p in variants() {
        let dp = DruckerPrager::<T>::new(p).unwrap();
        let mut rng = Rng(0x5eed ^ (p.dilation_angle.to_bits() >> 3) ^ (p.beta.to_bits() >> 7));
        let (mut elastic, mut plastic, mut apex) = (0, 0, 0);
        for i in 0..20_000 {
            // Mean stress from strong compression (−30 c) to tension (+8 c), deviator up to 30 c;
            // every third trial in tension with a small deviator, where the apex is.
            let (pm, q) = if i % 3 == 0 {
                (rng.range(0.0, 8.0), rng.range(0.0, 5.0))
            } else {
                (rng.range(-30.0, 8.0), rng.range(0.0, 30.0))
            };
            let t = trial(&mut rng, p.cohesion, pm, q);
            match check_one(&dp, &p, &t) {
                Ok(Branch::Elastic) => elastic += 1,
                Ok(Branch::Plastic) => plastic += 1,
                Ok(Branch::Apex) => apex += 1,
                Err(e) => panic!(
                    "{} ψ = {} β = {}: trial {t}: {e}",
                    T::NAME,
                    p.dilation_angle,
                    p.beta
                ),
            }
        }
        println!(
            "{} ψ = {:.3} β = {:+}: elastic {elastic}, smooth return {plastic}, apex {apex}",
            T::NAME,
            p.dilation_angle,
            p.beta
        );
        assert!(
            plastic > 2_000 && apex > 1_000 && elastic > 1_000,
            "branches not all exercised"
        );
    }
}

#[test]
fn both_branches_satisfy_their_conditions_f64() {
    sweep::<f64>();
}

#[test]
fn both_branches_satisfy_their_conditions_f32() {
    sweep::<f32>();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn random_trials(seed in any::<u64>(), p in -40.0f64..10.0, q in 0.0f64..40.0, which in 0usize..5) {
        let params = variants()[which];
        let mut rng = Rng(seed);
        let t = trial(&mut rng, params.cohesion, p, q);
        let r64 = check_one(&DruckerPrager::<f64>::new(params).unwrap(), &params, &t);
        prop_assert!(r64.is_ok(), "f64: {:?}", r64);
        let r32 = check_one(&DruckerPrager::<f32>::new(params).unwrap(), &params, &t);
        prop_assert!(r32.is_ok(), "f32: {:?}", r32);
    }
}
