//! The pressurised shell of Sec. 5.2 as the driver runs it: what the `spherical-shell` binary
//! and `pdsph sweep` read from a finished case — the shell's volume-averaged mean stress against
//! Lamé's p a³/(b³ − a³) (tensile, PAPER-NOTES) and the hoop stress of the mid-wall particles
//! against Lamé's σ_θθ(r) = p a³/(b³ − a³) (1 + b³/(2 r³)), p the gas's final mean pressure.

use crate::driver::RunError;
use crate::driver::cases::{CaseRun, series_column};
use pdsph_io::csv::SeriesWriter;
use pdsph_io::plot::{LinePlot, Series, Style, write_png};
use pdsph_io::scene::Case;
use pdsph_io::scene::model::{self as sm, Field};

/// A finished shell case against Lamé.
pub struct Verdict {
    /// Lattice spacing of the shell (m).
    pub spacing: f64,
    /// The gas's final mean pressure p (Pa).
    pub pressure: f64,
    /// The shell's final volume-averaged mean stress tr σ / 3 (Pa).
    pub mean_stress: f64,
    /// Lamé's mean stress p a³/(b³ − a³) (Pa).
    pub lame_mean: f64,
    /// Mean hoop stress of the mid-wall particles (Pa).
    pub hoop_mid: f64,
    /// Lamé's hoop stress at the same particles' radii, averaged (Pa).
    pub lame_hoop_mid: f64,
    /// Particles within Δ/2 of mid-wall (reference radius).
    pub mid_particles: usize,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

impl Verdict {
    /// Relative error of the mean stress against Lamé.
    pub fn mean_error(&self) -> f64 {
        self.mean_stress / self.lame_mean - 1.0
    }
    /// Relative error of the mid-wall hoop stress against Lamé.
    pub fn hoop_error(&self) -> f64 {
        self.hoop_mid / self.lame_hoop_mid - 1.0
    }
}

/// Centre, inner and outer radius of the scene's spherical shell, and its lattice spacing.
pub fn shell_of(case: &Case) -> Result<([f64; 3], f64, f64, f64), RunError> {
    let s = &case.scene;
    for (_, b) in s.bodies.iter() {
        if let sm::Geometry::SphericalShell {
            centre,
            inner_radius,
            outer_radius,
        } = &b.geometry
        {
            let c = std::array::from_fn(|k| centre.get(k).copied().unwrap_or(0.0));
            let spacing = b
                .spacing
                .or(s.lattice.spacing)
                .ok_or_else(|| RunError::Output("the shell has no lattice spacing".into()))?;
            return Ok((c, *inner_radius, *outer_radius, spacing));
        }
    }
    Err(RunError::Output(
        "the scene has no spherical_shell body".into(),
    ))
}

/// Lamé's hoop stress of a thick sphere under inner pressure p.
pub fn lame_hoop(p: f64, a: f64, b: f64, r: f64) -> f64 {
    p * a.powi(3) / (b.powi(3) - a.powi(3)) * (1.0 + b.powi(3) / (2.0 * r.powi(3)))
}

/// Reads a finished case: writes `stress_history.csv` (Fig. 5), `hoop.csv` and
/// `hoop_lame.png` (Fig. 6) into the case's folder and returns the comparison with Lamé.
pub fn verify(r: &CaseRun<'_>) -> Result<Verdict, RunError> {
    let (centre, a, b, spacing) = shell_of(r.case)?;
    let prov = r.provenance("spherical-shell");
    let out = |e: pdsph_io::csv::CsvError| RunError::Output(e.to_string());

    // Fig. 5: the histories.
    let t = series_column(&r.dir, "time")?;
    let sigma = series_column(&r.dir, "solid_mean_stress")?;
    let p_gas = series_column(&r.dir, "gas_mean_pressure")?;
    let mut hist = SeriesWriter::create(
        r.dir.join("stress_history.csv"),
        &["time_s", "pd_mean_stress_pa", "sph_mean_pressure_pa"],
        &prov,
    )
    .map_err(out)?;
    for i in 0..t.len() {
        hist.row(&[t[i], sigma[i], p_gas[i]]).map_err(out)?;
    }
    let (Some(&mean_stress), Some(&pressure)) = (sigma.last(), p_gas.last()) else {
        return Err(RunError::Output("series.csv has no rows".into()));
    };

    // Fig. 6: hoop stress of every shell particle at the end.
    let sim = r.sim;
    let d = sim.dimension();
    if d != 3 {
        return Err(RunError::Output("the spherical shell is a 3D scene".into()));
    }
    let kind = sim.field(Field::Kind)?;
    let reference = sim.reference();
    let u = sim.field(Field::Displacement)?;
    let stress = sim.field(Field::Stress)?;
    let mut rows = Vec::new();
    let (mut hoop_sum, mut lame_sum, mut mid) = (0.0, 0.0, 0usize);
    for i in (0..kind.len()).filter(|&i| kind[i] == 0.0) {
        let x: [f64; 3] = std::array::from_fn(|k| reference[i][k] + u[i * 3 + k] - centre[k]);
        let rad = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        let n = x.map(|c| c / rad);
        let s = |j: usize, k: usize| stress[i * 9 + j + 3 * k];
        let trace = s(0, 0) + s(1, 1) + s(2, 2);
        let srr: f64 = (0..3)
            .flat_map(|j| (0..3).map(move |k| (j, k)))
            .map(|(j, k)| n[j] * s(j, k) * n[k])
            .sum();
        let hoop = 0.5 * (trace - srr);
        let lame = lame_hoop(pressure, a, b, rad);
        rows.push((rad, hoop, lame));
        let r0 = (0..3)
            .map(|k| (reference[i][k] - centre[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        if (r0 - 0.5 * (a + b)).abs() <= 0.5 * spacing {
            hoop_sum += hoop;
            lame_sum += lame;
            mid += 1;
        }
    }
    rows.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut hoop = SeriesWriter::create(
        r.dir.join("hoop.csv"),
        &["r_m", "hoop_pa", "lame_pa"],
        &prov,
    )
    .map_err(out)?;
    for (rad, h, l) in &rows {
        hoop.row(&[*rad, *h, *l]).map_err(out)?;
    }
    write_png(
        r.dir.join("hoop_lame.png"),
        &LinePlot {
            title: format!("Hoop stress across the wall, spacing {spacing} m (Fig. 6)"),
            x_label: "r (m)".into(),
            y_label: "σ_θθ (Pa)".into(),
            series: vec![
                Series {
                    label: "peridynamics (particles)".into(),
                    points: rows.iter().map(|x| (x.0, x.1)).collect(),
                    style: Style::Markers,
                },
                Series {
                    label: "Lamé".into(),
                    points: (0..=50)
                        .map(|k| {
                            let rad = a + (b - a) * k as f64 / 50.0;
                            (rad, lame_hoop(pressure, a, b, rad))
                        })
                        .collect(),
                    style: Style::Line,
                },
            ],
        },
        &prov,
        (900, 600),
    )
    .map_err(|e| RunError::Output(e.to_string()))?;
    if mid == 0 {
        return Err(RunError::Output(
            "no shell particle within Δ/2 of mid-wall".into(),
        ));
    }
    Ok(Verdict {
        spacing,
        pressure,
        mean_stress,
        lame_mean: pressure * a.powi(3) / (b.powi(3) - a.powi(3)),
        hoop_mid: hoop_sum / mid as f64,
        lame_hoop_mid: lame_sum / mid as f64,
        mid_particles: mid,
        wall_s: r.summary.wall_s,
    })
}
