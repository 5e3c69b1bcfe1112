//! The soil column of Sec. 5.1 as the driver runs it: what the `soil-column` binary and
//! `pdsph sweep` read from a finished case — the top set's reference height, its displacement
//! history, the p-wave modulus M = E(1 − ν)/((1 + ν)(1 − 2ν)) and the top pressure — and the
//! static error against the confined compression u = p z / M (PAPER-NOTES), and the undamped
//! step response against its exact overshoot 2 p H / M and period 4 H / c_p.

use crate::driver::RunError;
use crate::driver::cases::{CaseRun, series_column};
use pdsph_io::generate::generate;
use pdsph_io::scene::model as sm;

fn output(e: impl std::fmt::Display) -> RunError {
    RunError::Output(e.to_string())
}

/// The reference particles of a case: the mean height of set `key` and the column's top
/// surface (the highest particle plus half a spacing).
pub fn heights(r: &CaseRun<'_>, key: &str) -> Result<(f64, f64), RunError> {
    let p = generate::<f64, 3>(r.scene, r.case).map_err(output)?;
    let set = p
        .selection(key)
        .ok_or_else(|| output(format!("no particle set {key}")))?;
    let z = set
        .indices
        .iter()
        .map(|&i| p.position[i as usize][2])
        .sum::<f64>()
        / set.indices.len() as f64;
    let spacing = p.bodies.first().map_or(0.0, |b| b.spacing);
    let top = p
        .position
        .iter()
        .map(|x| x[2])
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.5 * spacing;
    Ok((z, top))
}

/// (step, time, downward mean displacement of set `key`) of every row of a case's series.
pub fn sinking(r: &CaseRun<'_>, key: &str) -> Result<Vec<(u64, f64, f64)>, RunError> {
    let u = series_column(&r.dir, &format!("mean_displacement.{key}_z"))?;
    let t = series_column(&r.dir, "time")?;
    let k = series_column(&r.dir, "step")?;
    Ok(k.iter()
        .zip(&t)
        .zip(&u)
        .map(|((&k, &t), &u)| (k as u64, t, -u))
        .collect())
}

/// M = E(1 − ν)/((1 + ν)(1 − 2ν)) of the scene's first material (the column's), which must be
/// a solid.
pub fn p_wave_modulus(s: &sm::SceneFile) -> Result<f64, RunError> {
    let (e, nu) = match s.materials.iter().next() {
        Some((_, sm::Material::Elastic(m))) => (m.youngs_modulus, m.poisson_ratio),
        Some((_, sm::Material::DruckerPrager(m))) => (m.youngs_modulus, m.poisson_ratio),
        _ => {
            return Err(output(
                "materials: the soil column's first material must be elastic or drucker_prager",
            ));
        }
    };
    Ok(e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)))
}

/// The magnitude of the scene's `loads.top` pressure (Pa).
pub fn top_pressure(s: &sm::SceneFile) -> Result<f64, RunError> {
    match s.loads.get("top").map(|l| &l.kind) {
        Some(sm::LoadKind::Pressure { magnitude, .. }) => Ok(*magnitude),
        _ => Err(output(
            "loads.top: the soil column needs a top load of kind pressure",
        )),
    }
}

/// The static answer of a finished column case: (reference height z of the top set, its final
/// downward displacement u_top, the relative error u_top / (p z / M) − 1).
pub fn static_error(r: &CaseRun<'_>) -> Result<(f64, f64, f64), RunError> {
    let rows = sinking(r, "loads.top")?;
    let (z, _) = heights(r, "loads.top")?;
    let u_top = rows.last().map_or(f64::NAN, |x| x.2);
    let exact = top_pressure(&r.case.scene)? * z / p_wave_modulus(&r.case.scene)?;
    Ok((z, u_top, u_top / exact - 1.0))
}

/// The undamped step response of the confined column: the top between 0 and 2 p H / M with
/// period 4 H / c_p, c_p = √(M/ρ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResponse {
    /// The largest downward displacement of the top set.
    pub u_max: f64,
    /// 2 p H / M.
    pub u_max_exact: f64,
    /// The measured period (NaN if the record holds fewer than two upward crossings of the
    /// static value).
    pub period: f64,
    /// 4 H / c_p.
    pub period_exact: f64,
}

impl StepResponse {
    /// u_max / (2 p H / M) − 1.
    pub fn amplitude_error(&self) -> f64 {
        self.u_max / self.u_max_exact - 1.0
    }

    /// period / (4 H / c_p) − 1.
    pub fn period_error(&self) -> f64 {
        self.period / self.period_exact - 1.0
    }
}

/// The step response of a column scene from its top set's (time, downward displacement)
/// `history` and the column's height H. The period is measured between the first and the last
/// upward crossings of the static value p H / M (linear interpolation), each counted once the
/// top has been below half that value since the previous one. (A cycle whose minimum stays
/// above half the static value — strong damping — is then not counted: the undamped column
/// swings between 0 and 2 p H / M, and a damped one's period is not what this measures.)
pub fn step_response(
    s: &sm::SceneFile,
    history: &[(f64, f64)],
    height: f64,
) -> Result<StepResponse, RunError> {
    let load = top_pressure(s)?;
    let m = p_wave_modulus(s)?;
    let rho = s
        .materials
        .iter()
        .next()
        .and_then(|(_, m)| m.reference_density())
        .ok_or_else(|| output("materials: the column's material has no density"))?;
    let c = (m / rho).sqrt();
    let u_max = history
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let mid = load * height / m;
    // A crossing counts only after the top has come back below half the static value, so
    // that high-frequency ripple (zero-energy modes of an unstabilised body) riding on the
    // wave near p H / M does not add crossings and shorten the period.
    let mut ups = Vec::new();
    let mut armed = true;
    for w in history.windows(2) {
        if armed && w[0].1 < mid && w[1].1 >= mid {
            ups.push(w[0].0 + (mid - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0));
            armed = false;
        }
        if w[1].1 < 0.5 * mid {
            armed = true;
        }
    }
    let period = if ups.len() >= 2 {
        (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
    } else {
        f64::NAN
    };
    Ok(StepResponse {
        u_max,
        u_max_exact: 2.0 * load * height / m,
        period,
        period_exact: 4.0 * height / c,
    })
}

/// The step response of a finished dynamic column case.
pub fn dynamic_response(r: &CaseRun<'_>) -> Result<StepResponse, RunError> {
    let history: Vec<(f64, f64)> = sinking(r, "loads.top")?
        .into_iter()
        .map(|(_, t, u)| (t, u))
        .collect();
    step_response(&r.case.scene, &history, heights(r, "loads.top")?.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ripple_near_the_static_value_does_not_shorten_the_period() {
        // u = (1 − cos ωt) u_s plus a fast ripple of 5 % of u_s: the ripple crosses u_s
        // several times per period, the slow wave once.
        let text = "schema = 1\nname = \"c\"\nprecision = \"f64\"\ndimension = 3\n[lattice]\nspacing = 0.5\n\
            [materials.soil.elastic]\ndensity = 1800.0\nyoungs_modulus = 1e8\npoisson_ratio = 0.25\n\
            [bodies.b]\nmaterial = \"soil\"\ngeometry = { box = { min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 10.0] } }\nhorizon_ratio = 2.015\n\
            [loads.top]\nregion = { box = { min = [-inf, -inf, 9.5], max = [inf, inf, inf] } }\n\
            kind = { pressure = { magnitude = 1000.0, direction = [0.0, 0.0, -1.0], area = 1.0 } }\n\
            [solver.explicit]\n[time]\ndt = 1e-4\nend_time = 1.0\n";
        let scene = pdsph_io::scene::Scene::from_source(pdsph_io::scene::SceneSource::from_text(
            "c.toml", text,
        ))
        .unwrap();
        let s = &scene.cases[0].scene;
        let (h, m) = (10.0, p_wave_modulus(s).unwrap());
        let u_s = 1000.0 * h / m;
        let period = 4.0 * h / (m / 1800.0f64).sqrt();
        let w = 2.0 * std::f64::consts::PI / period;
        let history: Vec<(f64, f64)> = (0..=20_000)
            .map(|k| {
                let t = k as f64 * 5e-5;
                (t, u_s * (1.0 - (w * t).cos() + 0.05 * (37.0 * w * t).sin()))
            })
            .collect();
        let r = step_response(s, &history, h).unwrap();
        // At a crossing the slow wave rises at u_s ω, so a ripple of 0.05 u_s moves it by at
        // most 0.05/ω = 0.8 % of a period; the period is measured over the six periods
        // between the first and the last crossing, so within 2 × 0.8 % / 6 < 1 %.
        assert!(
            r.period_error().abs() < 1e-2,
            "period error {}",
            r.period_error()
        );
        assert!((r.u_max / (2.0 * u_s) - 1.0).abs() < 0.05);
    }
}
