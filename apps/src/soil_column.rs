//! The soil column of Sec. 5.1 as the driver runs it: what the `soil-column` binary and
//! `pdsph sweep` read from a finished case — the top set's reference height, its displacement
//! history, the p-wave modulus M = E(1 − ν)/((1 + ν)(1 − 2ν)) and the top pressure — and the
//! static error against the confined compression u = p z / M (PAPER-NOTES).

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
