//! Programmed burn: a detonation front lit at a point or a plane runs through the explosive at
//! a prescribed velocity D, and each particle's pressure is scaled by its burn fraction F:
//! p = F p_EOS(ρ, e).
//!
//! This is the classic hydrocode programmed burn (Wilkins; LS-DYNA's high-explosive burn),
//! which we follow in its usual form: F = max(F₁, F₂), clamped to [0, 1] and never decreasing,
//! with the lighting-time fraction F₁ = (t − t_l) D / w (t_l = distance from the initiation /
//! D, w the width over which the front ramps, a particle spacing or two) and the compression
//! ("beta") fraction F₂ = (1 − V)/(1 − V_CJ), V = ρ₀/ρ. The chemical energy is in e from the
//! start (e = e₀ = E₀/ρ₀), so the total energy is constant and the pressure rises from zero to
//! the products' value as the front passes.

use crate::SphError;
use nalgebra::SVector;
use neighbors::Real;

/// Where the detonation starts.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Initiation {
    /// At a point: t_l = |x − point| / D.
    Point(Vec<f64>),
    /// On a plane through `point` with unit `normal`: t_l = max(0, (x − point)·n) / D.
    Plane {
        /// A point of the plane.
        point: Vec<f64>,
        /// Its normal (normalised here), pointing into the explosive.
        normal: Vec<f64>,
    },
}

/// A programmed burn.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ProgrammedBurn {
    /// Where the front starts.
    pub initiation: Initiation,
    /// Detonation velocity D, m/s.
    pub velocity: f64,
    /// Relative volume V_CJ = ρ₀/ρ_CJ of the CJ state (for the compression fraction).
    pub cj_relative_volume: f64,
    /// Width over which the front ramps F₁ from 0 to 1, m.
    pub ramp_width: f64,
}

/// Per-particle burn state.
#[derive(Clone, Debug)]
pub(crate) struct BurnState<T> {
    pub burn: ProgrammedBurn,
    pub lighting_time: Vec<f64>,
    pub rho0: Vec<T>,
    pub fraction: Vec<T>,
}

impl<T: Real> BurnState<T> {
    pub fn new<const D: usize>(
        burn: ProgrammedBurn,
        x: &[SVector<T, D>],
        rho: &[T],
    ) -> Result<Self, SphError> {
        let bad = |name, value, expected| {
            Err(SphError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if !(burn.velocity.is_finite() && burn.velocity > 0.0) {
            return bad(
                "burn.velocity",
                burn.velocity,
                "a finite detonation velocity > 0",
            );
        }
        if !(burn.cj_relative_volume > 0.0 && burn.cj_relative_volume < 1.0) {
            return bad(
                "burn.cj_relative_volume",
                burn.cj_relative_volume,
                "a relative volume in (0, 1)",
            );
        }
        if !(burn.ramp_width.is_finite() && burn.ramp_width > 0.0) {
            return bad("burn.ramp_width", burn.ramp_width, "a finite width > 0");
        }
        let dims = |v: &Vec<f64>, name| {
            if v.len() == D && v.iter().all(|c| c.is_finite()) {
                Ok(())
            } else {
                Err(SphError::InvalidConfig {
                    what: name,
                    detail: format!("{v:?}; expected {D} finite coordinates"),
                })
            }
        };
        let lighting_time = match &burn.initiation {
            Initiation::Point(p) => {
                dims(p, "burn.initiation.point")?;
                x.iter()
                    .map(|xi| {
                        let d2: f64 = (0..D).map(|k| (xi[k].to_f64() - p[k]).powi(2)).sum();
                        d2.sqrt() / burn.velocity
                    })
                    .collect()
            }
            Initiation::Plane { point, normal } => {
                dims(point, "burn.initiation.point")?;
                dims(normal, "burn.initiation.normal")?;
                let len = normal.iter().map(|c| c * c).sum::<f64>().sqrt();
                if len == 0.0 {
                    return Err(SphError::InvalidConfig {
                        what: "burn.initiation.normal",
                        detail: "zero vector; expected a plane normal".into(),
                    });
                }
                x.iter()
                    .map(|xi| {
                        let d: f64 = (0..D)
                            .map(|k| (xi[k].to_f64() - point[k]) * normal[k] / len)
                            .sum();
                        d.max(0.0) / burn.velocity
                    })
                    .collect()
            }
        };
        Ok(Self {
            burn,
            lighting_time,
            rho0: rho.to_vec(),
            fraction: vec![T::zero(); x.len()],
        })
    }

    /// Updates F at time `t` for densities `rho` (F never decreases).
    pub fn update(&mut self, t: f64, rho: &[T]) {
        let d_over_w = self.burn.velocity / self.burn.ramp_width;
        let inv = T::c(1.0 / (1.0 - self.burn.cj_relative_volume));
        for i in 0..rho.len() {
            let f1 = T::c(((t - self.lighting_time[i]) * d_over_w).clamp(0.0, 1.0));
            let v = self.rho0[i] / rho[i];
            let f2 = ((T::one() - v) * inv).max(T::zero()).min(T::one());
            self.fraction[i] = self.fraction[i].max(f1).max(f2);
        }
    }
}
