//! Phase-1 validation: everything that can be checked from the scene's values alone, before any
//! particle exists. Phase 2 (what needs the particles: empty bodies, empty sets, overlaps, gas
//! touching a solid) is [`crate::generate`].

use super::diagnostic::Findings;
use super::eos;
use super::load::SceneSource;
use super::model::*;
use crate::geometry::{Resolve, Use};
use std::f64::consts::FRAC_PI_2;

/// Default peridynamic horizon ratio δ/Δ (3 Δ nominal; docs/kernels.md).
pub const DEFAULT_HORIZON_RATIO: f64 = 3.015;
/// Default SPH smoothing-length ratio h/Δ.
pub const DEFAULT_SMOOTHING_LENGTH_RATIO: f64 = 1.5;

fn is_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// One list of a crush curve's points and its rules (see `V::compaction`).
struct PointList<'a> {
    key: &'a str,
    points: &'a [f64],
    /// The rule of the first point.
    first_ok: fn(f64) -> bool,
    /// Strictly increasing (else non-decreasing).
    strict: bool,
    expected: &'a str,
}

struct V<'a> {
    f: &'a mut Findings,
}

impl V<'_> {
    fn positive(&mut self, path: &str, x: f64, what: &str, unit: &str) -> bool {
        if !(x > 0.0) || !x.is_finite() {
            self.f.expected(
                path,
                format!("{what} = {x} is impossible"),
                format!("{what} > 0 ({unit})"),
            );
            return false;
        }
        true
    }
    fn non_negative(&mut self, path: &str, x: f64, what: &str, unit: &str) -> bool {
        if !(x >= 0.0) || !x.is_finite() {
            self.f.expected(
                path,
                format!("{what} = {x} is impossible"),
                format!("{what} ≥ 0 ({unit})"),
            );
            return false;
        }
        true
    }
    fn finite(&mut self, path: &str, x: f64, what: &str) -> bool {
        if !x.is_finite() {
            self.f
                .expected(path, format!("{what} = {x}"), "a finite number");
            return false;
        }
        true
    }
    fn vector(&mut self, path: &str, v: &[f64], d: usize, what: &str) -> bool {
        if v.len() != d {
            self.f.expected(
                path,
                format!("{what} has {} components", v.len()),
                format!("{d} (one per dimension of the scene)"),
            );
            return false;
        }
        for (k, x) in v.iter().enumerate() {
            if !self.finite(&format!("{path}[{k}]"), *x, what) {
                return false;
            }
        }
        true
    }
    fn direction(&mut self, path: &str, v: &[f64], d: usize, what: &str) -> bool {
        if !self.vector(path, v, d, what) {
            return false;
        }
        if v.iter().all(|x| *x == 0.0) {
            self.f.expected(
                path,
                format!("{what} is the zero vector"),
                "a non-zero direction",
            );
            return false;
        }
        true
    }
    /// The fields an axis probe (`ejecta_height`, `surface_rise`) shares: its body, a point on
    /// the axis, the axis and the radius about it.
    fn axis_probe(
        &mut self,
        q: &str,
        scene: &SceneFile,
        (body, surface_point, axis, axis_radius): (&String, &[f64], &[f64], f64),
        d: usize,
    ) {
        match scene.bodies.get(body) {
            None => self.f.expected(
                format!("{q}.body"),
                format!("no body {body:?}"),
                format!("one of {}", names(&scene.bodies)),
            ),
            Some(b) if scene.is_gas_body(b) => self.f.expected(
                format!("{q}.body"),
                format!("{body:?}, a gas (SPH) body"),
                "a peridynamic body: the probe follows a solid's surface",
            ),
            Some(_) => {}
        }
        let point = format!("{q}.surface_point");
        self.vector(&point, surface_point, d, "surface point");
        self.direction(&format!("{q}.axis"), axis, d, "axis");
        let radius = format!("{q}.axis_radius");
        self.positive(&radius, axis_radius, "axis radius", "m");
    }
    /// The crush curve (`compaction`) of the Drucker–Prager material `dp` at `p`, if it has
    /// one: the rules of `constitutive::CompactionCurve::new`, named by the scene's keys (the
    /// points are 2 to 24), and a cone that does not harden.
    fn compaction(&mut self, p: &str, dp: &DruckerPragerMaterial) {
        let Some(c) = &dp.compaction else { return };
        let q = format!("{p}.compaction");
        let n = c.density_ratio.len();
        if !(2..=24).contains(&n) {
            self.f.expected(
                format!("{q}.density_ratio"),
                format!("{n} points"),
                "2 to 24 points",
            );
            return;
        }
        for (key, len) in [
            ("pressure", c.pressure.len()),
            ("unloading_bulk_modulus", c.unloading_bulk_modulus.len()),
        ] {
            if len != n {
                self.f.expected(
                    format!("{q}.{key}"),
                    format!("{len} points"),
                    format!("{n}, as many as {q}.density_ratio"),
                );
                return;
            }
        }
        let lists = [
            PointList {
                key: "density_ratio",
                points: &c.density_ratio,
                first_ok: |x| x == 1.0,
                strict: true,
                expected: "ratios ρ/ρ₀ from 1 (the reference density), strictly increasing",
            },
            PointList {
                key: "pressure",
                points: &c.pressure,
                first_ok: |x| x == 0.0,
                strict: false,
                expected: "pressures (Pa) from 0 (the stress-free reference), non-decreasing",
            },
            PointList {
                key: "unloading_bulk_modulus",
                points: &c.unloading_bulk_modulus,
                first_ok: |x| x > 0.0,
                strict: false,
                expected: "moduli > 0 (Pa), non-decreasing",
            },
        ];
        for l in lists {
            let xs = l.points;
            let ordered = |i: usize, x: f64| match i {
                0 => (l.first_ok)(x),
                _ if l.strict => x > xs[i - 1],
                _ => x >= xs[i - 1],
            };
            if let Some((i, &x)) = xs
                .iter()
                .enumerate()
                .find(|&(i, &x)| !(x.is_finite() && ordered(i, x)))
            {
                self.f
                    .expected(format!("{q}.{}[{i}]", l.key), format!("{x}"), l.expected);
            }
        }
        if c.pressure.get(1).is_some_and(|&p1| p1 == 0.0) {
            self.f.expected(
                format!("{q}.pressure[1]"),
                "0 Pa",
                "a second point above 0 Pa (the curve must resist the first compaction)",
            );
        }
        for (key, h) in [
            ("cohesion_hardening", dp.cohesion_hardening),
            ("friction_hardening", dp.friction_hardening),
            ("dilation_hardening", dp.dilation_hardening),
        ] {
            if h != 0.0 {
                self.f.expected(
                    format!("{p}.{key}"),
                    format!("{h} with a crush curve"),
                    "0: a compacting cone does not harden",
                );
            }
        }
    }
    fn angle(&mut self, path: &str, x: f64, what: &str) {
        if !(0.0..FRAC_PI_2).contains(&x) {
            let hint = if (FRAC_PI_2..90.0).contains(&x) {
                format!(" ({x} looks like degrees: {:.6} rad)", x.to_radians())
            } else {
                String::new()
            };
            self.f.expected(
                path,
                format!("{what} {x} rad is outside [0, π/2){hint}"),
                "an angle in radians, 0 ≤ angle < π/2 = 1.5708",
            );
        }
    }
    fn time_function(&mut self, path: &str, t: &TimeFunction) {
        match t {
            TimeFunction::Step => {}
            TimeFunction::Ramp { duration, .. } => {
                self.positive(
                    &format!("{path}.ramp.duration"),
                    *duration,
                    "ramp duration",
                    "s",
                );
            }
            TimeFunction::Harmonic {
                frequency,
                amplitude,
                phase,
                mean,
            } => {
                let p = format!("{path}.harmonic");
                self.positive(&format!("{p}.frequency"), *frequency, "frequency", "Hz");
                self.finite(&format!("{p}.amplitude"), *amplitude, "amplitude");
                self.finite(&format!("{p}.phase"), *phase, "phase");
                self.finite(&format!("{p}.mean"), *mean, "mean");
            }
            TimeFunction::Table { times, values } => {
                let p = format!("{path}.table");
                if times.is_empty() || times.len() != values.len() {
                    self.f.expected(
                        format!("{p}.values"),
                        format!("{} times and {} values", times.len(), values.len()),
                        "as many values as times, at least one",
                    );
                    return;
                }
                for (k, w) in times.windows(2).enumerate() {
                    if !(w[1] > w[0]) {
                        self.f.expected(
                            format!("{p}.times[{}]", k + 1),
                            format!("time {} does not follow {}", w[1], w[0]),
                            "strictly increasing times (s)",
                        );
                        return;
                    }
                }
                for (k, x) in times.iter().chain(values.iter()).enumerate() {
                    if !x.is_finite() {
                        self.f.expected(
                            p.to_string(),
                            format!("entry {k} is {x}"),
                            "finite numbers",
                        );
                        return;
                    }
                }
            }
        }
    }
}

/// The body list of an effect or set: each name must be a body of the right kind.
fn check_bodies(
    f: &mut Findings,
    scene: &SceneFile,
    path: &str,
    bodies: &Option<Vec<String>>,
    want: Option<bool>,
    what: &str,
) {
    let Some(list) = bodies else {
        return;
    };
    if list.is_empty() {
        f.expected(
            path,
            "an empty body list",
            "at least one body name, or omit the key for all",
        );
    }
    for (i, b) in list.iter().enumerate() {
        match scene.bodies.get(b) {
            None => f.expected(
                format!("{path}[{i}]"),
                format!("no body {b:?}"),
                format!("one of {}", names(&scene.bodies)),
            ),
            Some(body) => {
                if let (Some(gas), Some(m)) = (want, scene.materials.get(&body.material))
                    && m.is_gas() != gas
                {
                    f.expected(
                        format!("{path}[{i}]"),
                        format!("{what} does not apply to body {b:?}"),
                        if gas {
                            "an SPH (gas) body"
                        } else {
                            "a peridynamic (solid) body"
                        },
                    );
                }
            }
        }
    }
}

fn names<V>(n: &Named<V>) -> String {
    let v: Vec<String> = n.iter().map(|(k, _)| format!("{k:?}")).collect();
    if v.is_empty() {
        "(none defined)".into()
    } else {
        v.join(", ")
    }
}

/// Whether body `name` is affected by an effect with body list `list` applying to `gas`/solid.
pub fn applies(
    scene: &SceneFile,
    list: &Option<Vec<String>>,
    name: &str,
    kinds: Option<bool>,
) -> bool {
    let is_gas = scene
        .bodies
        .get(name)
        .and_then(|b| scene.materials.get(&b.material))
        .map(Material::is_gas);
    match list {
        Some(l) => l.iter().any(|b| b == name),
        None => match kinds {
            None => true,
            Some(g) => is_gas == Some(g),
        },
    }
}

/// Validates a typed scene (phase 1).
pub fn validate(scene: &SceneFile, source: &SceneSource) -> Findings {
    let mut f = Findings::default();
    let mut v = V { f: &mut f };
    let d = scene.dimension;

    if scene.schema != SCHEMA_VERSION {
        v.f.expected(
            "schema",
            format!("schema {} is not supported by this program", scene.schema),
            format!("schema = {SCHEMA_VERSION}"),
        );
    }
    if !is_name(&scene.name) {
        v.f.expected(
            "name",
            format!("{:?} cannot name a scene", scene.name),
            "letters, digits, - and _",
        );
    }
    if !(1..=3).contains(&d) {
        v.f.expected("dimension", format!("dimension {d}"), "1, 2 or 3");
        return f;
    }

    // Lattice defaults.
    if let Some(s) = scene.lattice.spacing {
        v.positive("lattice.spacing", s, "spacing", "m");
    }
    if let Some(o) = &scene.lattice.origin {
        v.vector("lattice.origin", o, d, "lattice origin");
    }

    // Materials.
    for (name, m) in scene.materials.iter() {
        if !is_name(name) {
            v.f.expected(
                format!("materials.{name}"),
                "not a valid material name",
                "letters, digits, - and _",
            );
        }
        let p = format!("materials.{name}.{}", m.model_name());
        match m {
            Material::Elastic(e) => {
                solid(&mut v, &p, e.density, e.youngs_modulus, e.poisson_ratio);
            }
            Material::DruckerPrager(dp) => {
                solid(&mut v, &p, dp.density, dp.youngs_modulus, dp.poisson_ratio);
                v.angle(
                    &format!("{p}.friction_angle"),
                    dp.friction_angle,
                    "friction angle φ",
                );
                v.angle(
                    &format!("{p}.dilation_angle"),
                    dp.dilation_angle,
                    "dilation angle ψ",
                );
                v.non_negative(&format!("{p}.cohesion"), dp.cohesion, "cohesion c", "Pa");
                if !(-1.0..=1.0).contains(&dp.beta) {
                    v.f.expected(
                        format!("{p}.beta"),
                        format!("β = {}", dp.beta),
                        "−1 ≤ β ≤ 1 (Eq. 52)",
                    );
                }
                if dp.dilation_angle > dp.friction_angle {
                    v.f.warn(
                        format!("{p}.dilation_angle"),
                        "dilation angle ψ exceeds the friction angle φ (unusual for soils)",
                    );
                }
                v.finite(
                    &format!("{p}.cohesion_hardening"),
                    dp.cohesion_hardening,
                    "H^c",
                );
                v.finite(
                    &format!("{p}.friction_hardening"),
                    dp.friction_hardening,
                    "H^φ",
                );
                v.finite(
                    &format!("{p}.dilation_hardening"),
                    dp.dilation_hardening,
                    "H^ψ",
                );
                v.compaction(&p, dp);
                if let Some(t) = dp.tension_cutoff
                    && v.non_negative(&format!("{p}.tension_cutoff"), t, "tension cut-off", "Pa")
                    && (-1.0..=1.0).contains(&dp.beta)
                    && dp.friction_angle > 0.0
                    && dp.friction_angle < FRAC_PI_2
                {
                    // Apex of the cone: f = 0 at s = 0, p′ = A c / B = c / tan φ.
                    let apex = dp.cohesion / dp.friction_angle.tan();
                    if t > apex * (1.0 + 1e-12) {
                        v.f.expected(
                            format!("{p}.tension_cutoff"),
                            format!("cut-off {t} Pa lies beyond the cone's apex {apex:.6e} Pa"),
                            "0 ≤ tension_cutoff ≤ c/tan φ",
                        );
                    }
                }
            }
            Material::IdealGas(g) => {
                if !(g.gamma > 1.0) || !g.gamma.is_finite() {
                    v.f.expected(
                        format!("{p}.gamma"),
                        format!("γ = {} is impossible for an ideal gas", g.gamma),
                        "γ > 1",
                    );
                }
            }
            Material::Jwl(j) => {
                v.positive(
                    &format!("{p}.reference_density"),
                    j.reference_density,
                    "ρ₀",
                    "kg/m³",
                );
                v.non_negative(&format!("{p}.a"), j.a, "A", "Pa");
                v.non_negative(&format!("{p}.b"), j.b, "B", "Pa");
                v.positive(&format!("{p}.r1"), j.r1, "R₁", "-");
                v.positive(&format!("{p}.r2"), j.r2, "R₂", "-");
                v.positive(&format!("{p}.omega"), j.omega, "ω", "-");
                v.non_negative(
                    &format!("{p}.detonation_energy"),
                    j.detonation_energy,
                    "E₀",
                    "J/m³",
                );
                if j.r1 > 0.0 && j.r2 > 0.0 && j.r1 <= j.r2 {
                    v.f.warn(
                        format!("{p}.r1"),
                        "R₁ ≤ R₂: the JWL terms are usually ordered R₁ > R₂",
                    );
                }
            }
        }
    }

    // Bodies.
    if scene.bodies.is_empty() {
        v.f.expected(
            "bodies",
            "the scene has no body",
            "at least one [bodies.NAME] table",
        );
    }
    let mut any_solid = false;
    let mut any_gas = false;
    for (name, b) in scene.bodies.iter() {
        let p = format!("bodies.{name}");
        if !is_name(name) {
            v.f.expected(&p, "not a valid body name", "letters, digits, - and _");
        }
        let Some(m) = scene.materials.get(&b.material) else {
            v.f.expected(
                format!("{p}.material"),
                format!("no material {:?}", b.material),
                format!("one of {}", names(&scene.materials)),
            );
            continue;
        };
        let gas = m.is_gas();
        any_gas |= gas;
        any_solid |= !gas;
        if !gas && d == 1 {
            v.f.expected(
                format!("{p}.material"),
                "peridynamic (solid) bodies need dimension 2 or 3",
                "a gas material in 1D, or dimension = 2 or 3",
            );
        }
        match (b.spacing, scene.lattice.spacing) {
            (Some(s), _) => {
                v.positive(&format!("{p}.spacing"), s, "spacing Δ", "m");
            }
            (None, Some(_)) => {}
            (None, None) => v.f.expected(
                format!("{p}.spacing"),
                "no lattice spacing",
                "bodies.NAME.spacing or lattice.spacing (m)",
            ),
        }
        if let Some(o) = &b.lattice_origin {
            v.vector(&format!("{p}.lattice_origin"), o, d, "lattice origin");
        }
        if gas {
            if b.horizon_ratio.is_some() {
                v.f.expected(
                    format!("{p}.horizon_ratio"),
                    format!("body {name:?} is a gas (SPH): it has no horizon"),
                    "smoothing_length_ratio",
                );
            }
            if b.influence.is_some() {
                v.f.expected(
                    format!("{p}.influence"),
                    "an influence function on a gas body",
                    "kernel",
                );
            }
            let h = b
                .smoothing_length_ratio
                .unwrap_or(DEFAULT_SMOOTHING_LENGTH_RATIO);
            if v.positive(&format!("{p}.smoothing_length_ratio"), h, "h/Δ", "-") && h < 1.0 {
                v.f.warn(
                    format!("{p}.smoothing_length_ratio"),
                    format!("h = {h} Δ gives very few neighbours (docs/kernels.md: h ≥ 1.1 Δ)"),
                );
            }
            let f = b.sph.density_floor;
            if v.non_negative(&format!("{p}.sph.density_floor"), f, "density floor", "-")
                && f >= 1.0
            {
                v.f.expected(
                    format!("{p}.sph.density_floor"),
                    format!("density floor = {f} would keep continuity density above the summation density"),
                    "0 ≤ density_floor < 1",
                );
            }
        } else {
            if b.smoothing_length_ratio.is_some() {
                v.f.expected(
                    format!("{p}.smoothing_length_ratio"),
                    format!("body {name:?} is a solid (peridynamic): it has a horizon, not a smoothing length"),
                    "horizon_ratio",
                );
            }
            if b.sph.density != DensityUpdate::Continuity
                || !b.sph.kernel_correction
                || b.sph.variable_smoothing_length
                || b.sph.density_floor != DEFAULT_DENSITY_FLOOR
            {
                v.f.expected(
                    format!("{p}.sph"),
                    "SPH options on a solid body",
                    "no [sph] table on peridynamic bodies",
                );
            }
            let m_ratio = b.horizon_ratio.unwrap_or(DEFAULT_HORIZON_RATIO);
            if !(m_ratio >= 1.0) || !m_ratio.is_finite() {
                v.f.expected(
                    format!("{p}.horizon_ratio"),
                    format!("horizon δ = {m_ratio} Δ is below the spacing: particles would have no bonds"),
                    "horizon_ratio ≥ 1 (3.015 is the usual choice)",
                );
            } else {
                if m_ratio < 2.0 {
                    v.f.warn(
                        format!("{p}.horizon_ratio"),
                        format!("δ = {m_ratio} Δ: too few bonds for a well-conditioned shape tensor (δ ≈ 3 Δ usual)"),
                    );
                }
                let sq = m_ratio * m_ratio;
                if (sq - sq.round()).abs() < 1e-9 * sq {
                    v.f.warn(
                        format!("{p}.horizon_ratio"),
                        format!(
                            "δ = {m_ratio} Δ passes exactly through lattice points, which join the family or not by round-off; use e.g. {:.3} (docs/kernels.md)",
                            m_ratio * 1.005
                        ),
                    );
                }
            }
            if b.initial.density.is_some()
                || b.initial.pressure.is_some()
                || b.initial.specific_internal_energy.is_some()
            {
                v.f.expected(
                    format!("{p}.initial"),
                    "density, pressure or internal energy given for a solid",
                    "the solid's density comes from its material; initial.velocity and initial.stress only",
                );
            }
            if b.detonation.is_some() {
                v.f.expected(
                    format!("{p}.detonation"),
                    "detonation of a solid",
                    "a JWL gas body",
                );
            }
            if b.pressure_control.is_some() {
                v.f.expected(
                    format!("{p}.pressure_control"),
                    "pressure control of a solid",
                    "a gas body",
                );
            }
        }
        if let Some(u) = &b.initial.velocity {
            v.vector(&format!("{p}.initial.velocity"), u, d, "initial velocity");
        }
        if let Some(s) = &b.initial.stress {
            let ok = s.len() == d && s.iter().all(|r| r.len() == d);
            if !ok {
                v.f.expected(
                    format!("{p}.initial.stress"),
                    "wrong shape",
                    format!("{d} rows of {d} numbers (Pa)"),
                );
            } else {
                for i in 0..d {
                    for j in 0..d {
                        if !s[i][j].is_finite() {
                            v.f.expected(
                                format!("{p}.initial.stress[{i}][{j}]"),
                                "not finite",
                                "finite stress (Pa)",
                            );
                        } else if j > i
                            && (s[i][j] - s[j][i]).abs() > 1e-12 * (s[i][j].abs() + s[j][i].abs())
                        {
                            v.f.expected(
                                format!("{p}.initial.stress[{i}][{j}]"),
                                format!("σ[{i}][{j}] = {} ≠ σ[{j}][{i}] = {}", s[i][j], s[j][i]),
                                "a symmetric Cauchy stress",
                            );
                        }
                    }
                }
            }
            if gas {
                v.f.expected(
                    format!("{p}.initial.stress"),
                    "a stress on a gas body",
                    "initial.pressure",
                );
            }
        }
        if gas {
            gas_state(&mut v, &p, name, b, m, d);
        }
        // Exclusions.
        for (i, e) in b.exclude.iter().enumerate() {
            if e == name {
                v.f.expected(
                    format!("{p}.exclude[{i}]"),
                    "a body excludes itself",
                    "another body's name",
                );
            } else if scene.bodies.get(e).is_none() {
                v.f.expected(
                    format!("{p}.exclude[{i}]"),
                    format!("no body {e:?}"),
                    format!("one of {}", names(&scene.bodies)),
                );
            }
        }
        // Geometry.
        let density = m.reference_density();
        let mut r = Resolve {
            d,
            usage: Use::Body,
            density,
            findings: v.f,
        };
        let shape = r.shape(&format!("{p}.geometry"), &b.geometry);
        if let Geometry::Particles(pf) = &b.geometry {
            let path = source.base_dir().join(&pf.file);
            if !path.is_file() {
                v.f.expected(
                    format!("{p}.geometry.particles.file"),
                    format!("cannot read particle file {}", path.display()),
                    "a CSV file, relative to the scene file",
                );
            }
            // Without a reference volume the CSV's volumes are used as given.
            if let Some(rv) = pf.reference_volume {
                v.positive(
                    &format!("{p}.geometry.particles.reference_volume"),
                    rv,
                    "reference volume",
                    "m^D",
                );
            }
        } else if let Some(s) = &shape
            && b.volume == VolumeRule::Exact
            && s.exact_volume(d).is_none()
            && b.exclude.is_empty()
        {
            v.f.expected(
                format!("{p}.volume"),
                "the exact volume of this geometry has no closed form here (overlapping parts)",
                "volume = \"lattice\"",
            );
        }
    }

    effects(&mut v, scene, any_gas, any_solid, d);

    // Boundaries.
    for (name, bc) in scene.boundaries.iter() {
        let p = format!("boundaries.{name}");
        check_bodies(
            v.f,
            scene,
            &format!("{p}.bodies"),
            &bc.bodies,
            None,
            "a boundary condition",
        );
        let mut r = Resolve {
            d,
            usage: Use::Region,
            density: None,
            findings: v.f,
        };
        r.shape(&format!("{p}.region"), &bc.region);
        match &bc.condition {
            Condition::Fixed => {}
            Condition::Roller { normal } => {
                v.direction(
                    &format!("{p}.condition.roller.normal"),
                    normal,
                    d,
                    "roller normal",
                );
            }
            Condition::Symmetry { normal } => {
                let key = format!("{p}.condition.symmetry.normal");
                v.direction(&key, normal, d, "symmetry-plane normal");
                let nonzero = normal.iter().filter(|x| **x != 0.0).count();
                if nonzero != 1 {
                    v.f.expected(
                        key,
                        format!("symmetry-plane normal {normal:?} is not along a coordinate axis"),
                        "a normal such as [0, 0, 1] or [-1, 0, 0]",
                    );
                }
            }
            Condition::Velocity {
                velocity,
                time_function,
                ..
            } => {
                match bc.condition.components(d) {
                    Err(what) => v.f.expected(
                        format!("{p}.condition.velocity.components"),
                        what,
                        "a non-empty list of distinct axis names such as [\"z\"] or [\"x\", \"y\"]",
                    ),
                    Ok(mask) => {
                        // A velocity on a component left free would be dropped without a word.
                        let dropped: Vec<usize> = (0..d.min(velocity.len()).min(3))
                            .filter(|&k| !mask[k] && velocity[k] != 0.0)
                            .collect();
                        if let Some(&k) = dropped.first() {
                            v.f.expected(
                                format!("{p}.condition.velocity.velocity"),
                                format!(
                                    "component {:?} of the velocity is {} but not in `components`",
                                    ["x", "y", "z"][k],
                                    velocity[k]
                                ),
                                "zero on the components left free, or the component listed",
                            );
                        }
                    }
                }
                v.vector(
                    &format!("{p}.condition.velocity.velocity"),
                    velocity,
                    d,
                    "velocity",
                );
                v.time_function(
                    &format!("{p}.condition.velocity.time_function"),
                    time_function,
                );
            }
        }
    }
    // Walls.
    for (name, w) in scene.walls.iter() {
        let p = format!("walls.{name}");
        check_bodies(
            v.f,
            scene,
            &format!("{p}.bodies"),
            &w.bodies,
            None,
            "a wall",
        );
        v.non_negative(
            &format!("{p}.friction"),
            w.friction,
            "friction coefficient",
            "-",
        );
        match &w.shape {
            WallShape::Plane { point, normal } => {
                v.vector(&format!("{p}.shape.plane.point"), point, d, "wall point");
                v.direction(&format!("{p}.shape.plane.normal"), normal, d, "wall normal");
            }
            WallShape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                if let Some(l) = length {
                    v.positive(
                        &format!("{p}.shape.cylinder.length"),
                        *l,
                        "wall length",
                        "m",
                    );
                }
                if d != 3 {
                    v.f.expected(
                        format!("{p}.shape.cylinder"),
                        "a cylindrical wall needs 3D",
                        "a plane wall",
                    );
                }
                v.vector(
                    &format!("{p}.shape.cylinder.base"),
                    base,
                    d,
                    "wall axis point",
                );
                v.direction(&format!("{p}.shape.cylinder.axis"), axis, d, "wall axis");
                v.positive(
                    &format!("{p}.shape.cylinder.radius"),
                    *radius,
                    "wall radius",
                    "m",
                );
            }
        }
    }
    // Loads.
    for (name, l) in scene.loads.iter() {
        let p = format!("loads.{name}");
        check_bodies(
            v.f,
            scene,
            &format!("{p}.bodies"),
            &l.bodies,
            None,
            "a load",
        );
        if let Some(g) = &l.region {
            let mut r = Resolve {
                d,
                usage: Use::Region,
                density: None,
                findings: v.f,
            };
            r.shape(&format!("{p}.region"), g);
        }
        match &l.kind {
            LoadKind::Pressure {
                magnitude,
                direction,
                area,
                distribution: _,
            } => {
                v.finite(
                    &format!("{p}.kind.pressure.magnitude"),
                    *magnitude,
                    "pressure",
                );
                v.direction(
                    &format!("{p}.kind.pressure.direction"),
                    direction,
                    d,
                    "load direction",
                );
                if let Some(a) = area {
                    v.positive(&format!("{p}.kind.pressure.area"), *a, "area", "m^(D−1)");
                }
                if l.region.is_none() {
                    v.f.expected(
                        format!("{p}.region"),
                        "a surface load without a region",
                        "region = the loaded surface layer",
                    );
                }
            }
            LoadKind::Traction { traction, area } => {
                v.vector(
                    &format!("{p}.kind.traction.traction"),
                    traction,
                    d,
                    "traction",
                );
                if let Some(a) = area {
                    v.positive(&format!("{p}.kind.traction.area"), *a, "area", "m^(D−1)");
                }
                if l.region.is_none() {
                    v.f.expected(
                        format!("{p}.region"),
                        "a surface load without a region",
                        "region = the loaded surface layer",
                    );
                }
            }
            LoadKind::BodyForce { acceleration } => {
                v.vector(
                    &format!("{p}.kind.body_force.acceleration"),
                    acceleration,
                    d,
                    "acceleration",
                );
            }
        }
        v.time_function(&format!("{p}.time_function"), &l.time_function);
    }
    // Domain.
    if let Some(dom) = &scene.domain {
        if v.vector("domain.min", &dom.min, d, "domain corner")
            && v.vector("domain.max", &dom.max, d, "domain corner")
        {
            for k in 0..d {
                if !(dom.max[k] > dom.min[k]) {
                    v.f.expected(
                        format!("domain.max[{k}]"),
                        "max ≤ min",
                        "max > min on every axis (m)",
                    );
                }
            }
        }
        if let Some(per) = &dom.periodic
            && per.len() != d
        {
            v.f.expected(
                "domain.periodic",
                format!("{} flags", per.len()),
                format!("{d} flags, one per axis"),
            );
        }
    }

    solver_and_time(&mut v, scene, any_solid);
    output(&mut v, scene, any_gas, any_solid, d);
    f
}

fn solid(v: &mut V<'_>, p: &str, rho: f64, e: f64, nu: f64) {
    v.positive(&format!("{p}.density"), rho, "density ρ", "kg/m³");
    v.positive(&format!("{p}.youngs_modulus"), e, "Young's modulus E", "Pa");
    if !(nu > -1.0 && nu < 0.5) {
        v.f.expected(
            format!("{p}.poisson_ratio"),
            format!("Poisson's ratio ν = {nu} is impossible for a stable isotropic solid"),
            "−1 < ν < 0.5",
        );
    } else if nu > 0.49 {
        v.f.warn(
            format!("{p}.poisson_ratio"),
            format!("ν = {nu} is nearly incompressible: the p-wave speed and the stable Δt are set by K ≫ μ"),
        );
    }
}

fn gas_state(v: &mut V<'_>, p: &str, name: &str, b: &Body, m: &Material, d: usize) {
    let ip = format!("{p}.initial");
    let rho = match (m, b.initial.density) {
        (_, Some(r)) => {
            if !v.positive(&format!("{ip}.density"), r, "density ρ", "kg/m³") {
                return;
            }
            r
        }
        (Material::Jwl(j), None) => j.reference_density,
        (_, None) => {
            v.f.expected(
                format!("{ip}.density"),
                format!("no initial density for gas body {name:?}"),
                "initial.density (kg/m³)",
            );
            return;
        }
    };
    if b.initial.pressure.is_some() && b.initial.specific_internal_energy.is_some() {
        v.f.expected(
            &ip,
            "both pressure and specific_internal_energy given",
            "exactly one of them",
        );
        return;
    }
    let e = match m {
        Material::IdealGas(g) => {
            if !(g.gamma > 1.0) {
                return;
            }
            match (b.initial.pressure, b.initial.specific_internal_energy) {
                (Some(pr), _) => {
                    if !v.non_negative(&format!("{ip}.pressure"), pr, "pressure", "Pa") {
                        return;
                    }
                    eos::ideal_gas_energy(g, rho, pr)
                }
                (None, Some(e)) => e,
                (None, None) => {
                    v.f.expected(
                        &ip,
                        "no initial pressure or energy",
                        "initial.pressure (Pa) or initial.specific_internal_energy (J/kg)",
                    );
                    return;
                }
            }
        }
        Material::Jwl(j) => match (b.initial.pressure, b.initial.specific_internal_energy) {
            (Some(pr), _) => {
                if !v.finite(&format!("{ip}.pressure"), pr, "pressure") {
                    return;
                }
                let e = eos::jwl_energy(j, rho, pr);
                if !(e >= 0.0) {
                    v.f.expected(
                        format!("{ip}.pressure"),
                        format!("pressure {pr} Pa at ρ = {rho} needs a negative internal energy e = {e:.4e} J/kg"),
                        "a pressure at or above the JWL cold curve at this density",
                    );
                    return;
                }
                e
            }
            (None, Some(e)) => e,
            (None, None) => j.detonation_energy / j.reference_density,
        },
        _ => return,
    };
    if !(e >= 0.0) || !e.is_finite() {
        let key = if b.initial.pressure.is_some() {
            "pressure"
        } else {
            "specific_internal_energy"
        };
        v.f.expected(
            format!("{ip}.{key}"),
            format!("initial specific internal energy e = {e} J/kg is negative"),
            "e ≥ 0",
        );
        return;
    }
    let c2 = match m {
        Material::IdealGas(g) => eos::ideal_gas_sound_speed2(g, rho, e),
        Material::Jwl(j) => {
            if !(j.reference_density > 0.0 && j.r1 > 0.0 && j.r2 > 0.0 && j.omega > 0.0) {
                return;
            }
            eos::jwl_sound_speed2(j, rho, e)
        }
        _ => return,
    };
    if let Material::Jwl(_) = m
        && !(c2 > 0.0)
    {
        v.f.expected(
                format!("{p}.material"),
                format!("the JWL constants give c² = {c2:.4e} m²/s² ≤ 0 at the initial state (ρ = {rho}, e = {e:.4e})"),
                "JWL constants with c² > 0 at the initial state",
            );
    }
    if let Some(det) = &b.detonation {
        if !matches!(m, Material::Jwl(_)) {
            v.f.expected(
                format!("{p}.detonation"),
                "detonation of a non-JWL gas",
                "a JWL material",
            );
        }
        if let Detonation::ProgrammedBurn(pb) = det {
            let q = format!("{p}.detonation.programmed_burn");
            v.positive(
                &format!("{q}.velocity"),
                pb.velocity,
                "detonation velocity D",
                "m/s",
            );
            v.positive(
                &format!("{q}.front_width_ratio"),
                pb.front_width_ratio,
                "front width",
                "spacings",
            );
            match &pb.initiation {
                Initiation::Point { position } => {
                    v.vector(
                        &format!("{q}.initiation.point.position"),
                        position,
                        d,
                        "initiation point",
                    );
                }
                Initiation::Plane { point, normal } => {
                    v.vector(
                        &format!("{q}.initiation.plane.point"),
                        point,
                        d,
                        "initiation plane point",
                    );
                    v.direction(
                        &format!("{q}.initiation.plane.normal"),
                        normal,
                        d,
                        "initiation plane normal",
                    );
                }
            }
        }
    }
    if let Some(pc) = &b.pressure_control {
        let q = format!("{p}.pressure_control");
        v.non_negative(
            &format!("{q}.mean_pressure"),
            pc.mean_pressure,
            "target mean pressure",
            "Pa",
        );
        v.time_function(&format!("{q}.time_function"), &pc.time_function);
    }
}

fn effects(v: &mut V<'_>, scene: &SceneFile, any_gas: bool, any_solid: bool, d: usize) {
    let e = &scene.effects;
    if let Some(p) = &e.plasticity {
        check_bodies(
            v.f,
            scene,
            "effects.plasticity.bodies",
            &p.bodies,
            Some(false),
            "plasticity",
        );
        let plastic: Vec<&str> = scene
            .bodies
            .iter()
            .filter(|(n, b)| {
                applies(scene, &p.bodies, n, Some(false))
                    && matches!(
                        scene.materials.get(&b.material),
                        Some(Material::DruckerPrager(_))
                    )
            })
            .map(|(n, _)| n)
            .collect();
        if plastic.is_empty() {
            v.f.warn(
                "effects.plasticity",
                "plasticity is on but no body has a Drucker–Prager material",
            );
        }
        if let Some(list) = &p.bodies {
            for (i, n) in list.iter().enumerate() {
                if let Some(b) = scene.bodies.get(n)
                    && matches!(scene.materials.get(&b.material), Some(Material::Elastic(_)))
                {
                    v.f.expected(
                        format!("effects.plasticity.bodies[{i}]"),
                        format!("body {n:?} is elastic"),
                        "bodies with a drucker_prager material",
                    );
                }
            }
        }
    } else {
        for (n, b) in scene.bodies.iter() {
            if let Some(Material::DruckerPrager(dp)) = scene.materials.get(&b.material) {
                // Its crush curve, if it has one, is not used either.
                let curve = match dp.compaction {
                    Some(_) => ", and its crush curve (compaction) is not used",
                    None => "",
                };
                v.f.warn(
                    format!("bodies.{n}.material"),
                    format!("body {n:?} has a Drucker–Prager material but [effects.plasticity] is absent: it stays elastic{curve}"),
                );
            }
        }
    }
    if let Some(a) = &e.artificial_viscosity {
        v.non_negative("effects.artificial_viscosity.alpha", a.alpha, "α", "-");
        v.non_negative("effects.artificial_viscosity.beta", a.beta, "β", "-");
        v.positive(
            "effects.artificial_viscosity.epsilon",
            a.epsilon,
            "ε",
            "fraction of δ̄ or h̄",
        );
        check_bodies(
            v.f,
            scene,
            "effects.artificial_viscosity.bodies",
            &a.bodies,
            None,
            "viscosity",
        );
    }
    if let Some(z) = &e.zero_energy_control {
        v.positive(
            "effects.zero_energy_control.coefficient",
            z.coefficient,
            "coefficient",
            "-",
        );
        check_bodies(
            v.f,
            scene,
            "effects.zero_energy_control.bodies",
            &z.bodies,
            Some(false),
            "zero-energy-mode control",
        );
        if !any_solid {
            v.f.warn(
                "effects.zero_energy_control",
                "no peridynamic body to stabilise",
            );
        }
    }
    if let Some(b) = &e.bond_damage {
        if b.critical_stretch.is_none()
            && b.critical_plastic_strain.is_none()
            && b.critical_jacobian.is_none()
        {
            v.f.expected(
                "effects.bond_damage",
                "no breaking criterion",
                "critical_stretch, critical_plastic_strain and/or critical_jacobian",
            );
        }
        if let Some(j) = b.critical_jacobian
            && !(j > 0.0 && j < 1.0)
        {
            v.f.expected(
                "effects.bond_damage.critical_jacobian",
                format!("critical volume ratio = {j}"),
                "a volume ratio in (0, 1), e.g. 0.2",
            );
        }
        if let Some(s) = b.critical_stretch {
            v.positive(
                "effects.bond_damage.critical_stretch",
                s,
                "critical stretch",
                "-",
            );
        }
        if let Some(s) = b.critical_plastic_strain {
            v.positive(
                "effects.bond_damage.critical_plastic_strain",
                s,
                "critical plastic strain",
                "-",
            );
            if e.plasticity.is_none() {
                v.f.expected(
                    "effects.bond_damage.critical_plastic_strain",
                    "a plastic-strain criterion without plasticity",
                    "[effects.plasticity] on, or critical_stretch only",
                );
            }
        }
        check_bodies(
            v.f,
            scene,
            "effects.bond_damage.bodies",
            &b.bodies,
            Some(false),
            "bond damage",
        );
    }
    if let Some(c) = &e.contact {
        if !(c.distance_ratio > 0.0 && c.distance_ratio <= 1.0) {
            v.f.expected(
                "effects.contact.distance_ratio",
                format!("contact distance {} Δ", c.distance_ratio),
                "0 < distance_ratio ≤ 1",
            );
        }
        v.positive(
            "effects.contact.stiffness_ratio",
            c.stiffness_ratio,
            "stiffness ratio",
            "-",
        );
        v.non_negative(
            "effects.contact.friction",
            c.friction,
            "friction coefficient",
            "-",
        );
    }
    if let Some(g) = &e.gravity {
        v.vector(
            "effects.gravity.acceleration",
            &g.acceleration,
            d,
            "gravity",
        );
    }
    if e.coupling.is_some() && !(any_gas && any_solid) {
        v.f.warn(
            "effects.coupling",
            "coupling is on but the scene lacks a gas or a solid body",
        );
    }
    if let Some(c) = &e.coupling {
        for (n, b) in scene.bodies.iter() {
            let Some(m) = scene.materials.get(&b.material) else {
                continue;
            };
            let kernel = b.kernel.unwrap_or(KernelKind::CubicSpline);
            if kernel != c.kernel {
                v.f.warn(
                    format!("bodies.{n}.kernel"),
                    format!("body {n:?} uses {kernel:?} but the coupling uses {:?}: K ≠ M in the interphase zone", c.kernel),
                );
            }
            if !m.is_gas() && b.influence.unwrap_or(InfluenceKind::Kernel) != InfluenceKind::Kernel
            {
                v.f.warn(
                    format!("bodies.{n}.influence"),
                    "a coupled solid should use influence = \"kernel\" so that K = M (Eq. 47)",
                );
            }
        }
    }
    if let Some(dm) = &e.damping {
        v.non_negative(
            "effects.damping.coefficient",
            dm.coefficient,
            "damping coefficient",
            "1/s",
        );
        check_bodies(
            v.f,
            scene,
            "effects.damping.bodies",
            &dm.bodies,
            None,
            "damping",
        );
    }
}

/// The stopping limits of a dynamic relaxation, as a solver or as the quasi-static fallback:
/// a positive residual tolerance and at least one iteration.
fn relaxation_limits(v: &mut V<'_>, p: &str, tolerance: f64, max_iterations: u64) {
    v.positive(&format!("{p}.tolerance"), tolerance, "tolerance", "-");
    if max_iterations == 0 {
        v.f.expected(
            format!("{p}.max_iterations"),
            "zero iterations",
            "max_iterations ≥ 1",
        );
    }
}

fn solver_and_time(v: &mut V<'_>, scene: &SceneFile, any_solid: bool) {
    match &scene.solver {
        Solver::Explicit(_) => {}
        Solver::DynamicRelaxation(dr) => {
            let p = "solver.dynamic_relaxation";
            relaxation_limits(v, p, dr.tolerance, dr.max_iterations);
            if dr.load_steps == 0 {
                v.f.expected(
                    format!("{p}.load_steps"),
                    "zero load steps",
                    "load_steps ≥ 1",
                );
            }
            if dr.fictitious_density == FictitiousDensity::Physical {
                // Accepted and silently ignored before: the relaxation takes unit pseudo-steps,
                // which the physical mass would make unstable by orders of magnitude.
                v.f.expected(
                    format!("{p}.fictitious_density"),
                    "\"physical\" (dynamic relaxation with unit pseudo-steps needs the \
                     stiffness-bound mass; the physical one is not supported)",
                    "\"stiffness_bound\"",
                );
            }
        }
        Solver::QuasiStatic(q) => {
            let p = "solver.quasi_static";
            if q.load_steps == 0 {
                v.f.expected(
                    format!("{p}.load_steps"),
                    "zero load steps",
                    "load_steps ≥ 1",
                );
            }
            v.positive(
                &format!("{p}.newton_tolerance"),
                q.newton_tolerance,
                "Newton tolerance",
                "-",
            );
            v.positive(
                &format!("{p}.krylov_tolerance"),
                q.krylov_tolerance,
                "Krylov tolerance",
                "-",
            );
            if let Some(h) = q.jvp_step {
                v.positive(&format!("{p}.jvp_step"), h, "JVP step", "-");
            }
            if let Some(f) = &q.relaxation_fallback {
                relaxation_limits(
                    v,
                    &format!("{p}.relaxation_fallback"),
                    f.tolerance,
                    f.max_iterations,
                );
            }
            if q.max_newton_iterations == 0 {
                v.f.expected(
                    format!("{p}.max_newton_iterations"),
                    "zero iterations",
                    "≥ 1",
                );
            }
            if q.max_krylov_iterations == 0 {
                v.f.expected(
                    format!("{p}.max_krylov_iterations"),
                    "zero iterations",
                    "≥ 1",
                );
            }
            // Found in issue 5 (docs/peridynamics.md, "the static energy budget"): a bare
            // column pushed at one end converged to an hourglass mode, u_z alternating between
            // layers, silently. The first increment moves the prescribed layer alone, and the
            // bare correspondence tangent is singular in the zero-energy modes.
            let pushed = |name: &str| {
                scene.boundaries.iter().any(|(_, b)| {
                    matches!(b.condition, Condition::Velocity { .. })
                        && b.bodies
                            .as_ref()
                            .is_none_or(|l| l.iter().any(|x| x == name))
                })
            };
            let controlled = |name: &str| {
                scene.effects.zero_energy_control.as_ref().is_some_and(|z| {
                    z.bodies
                        .as_ref()
                        .is_none_or(|l| l.iter().any(|x| x == name))
                })
            };
            for (name, body) in scene.bodies.iter() {
                if !scene.is_gas_body(body) && pushed(name) && !controlled(name) {
                    v.f.warn(
                        "effects.zero_energy_control",
                        format!(
                            "bodies.{name}: a quasi-static solve with a prescribed velocity that \
                             may act on this body (a velocity boundary naming it or naming no \
                             body), which has no zero-energy-mode control: the bare tangent is \
                             singular in the hourglass modes, and the solve can converge to \
                             one (docs/peridynamics.md); [effects.zero_energy_control] on it \
                             removes them"
                        ),
                    );
                }
            }
            if scene.bodies.iter().any(|(_, b)| scene.is_gas_body(b)) {
                v.f.expected(
                    "solver",
                    "a quasi-static solve of a scene with a gas",
                    "solver.explicit for gas dynamics",
                );
            }
        }
    }
    let t = &scene.time;
    if let Solver::Explicit(e) = &scene.solver
        && let Some(k) = e.stable_step
    {
        let name = k.name();
        if t.dt.is_some() {
            v.f.expected(
                "solver.explicit.stable_step",
                format!(
                    "stable_step = {name:?} with a fixed time.dt (it chooses what time.cfl scales)"
                ),
                "no stable_step, or time.cfl instead of time.dt",
            );
        } else if !any_solid {
            v.f.expected(
                "solver.explicit.stable_step",
                format!("stable_step = {name:?} in a scene without a solid body (it chooses a solid's step)"),
                "no stable_step",
            );
        }
    }
    match (t.dt, t.cfl) {
        (Some(dt), None) => {
            if !(dt > 0.0) || !dt.is_finite() {
                v.f.expected("time.dt", format!("Δt = {dt} s"), "Δt > 0 (s)");
            }
        }
        (None, Some(c)) => {
            if !(c > 0.0 && c <= 1.0) {
                v.f.expected("time.cfl", format!("CFL factor {c}"), "0 < cfl ≤ 1");
            }
        }
        (Some(_), Some(_)) => v.f.expected(
            "time",
            "both dt and cfl given",
            "exactly one of dt (s) and cfl (-)",
        ),
        (None, None) => v.f.expected(
            "time",
            "neither dt nor cfl given",
            "exactly one of dt (s) and cfl (-)",
        ),
    }
    match (t.end_time, t.steps) {
        (Some(te), None) => {
            if !(te > 0.0) || !te.is_finite() {
                v.f.expected(
                    "time.end_time",
                    format!("end time {te} s"),
                    "end_time > 0 (s)",
                );
            } else if let Some(dt) = t.dt
                && dt > te
            {
                v.f.expected(
                    "time.dt",
                    format!("Δt = {dt} s exceeds the end time {te} s"),
                    "Δt ≤ end_time",
                );
            }
        }
        (None, Some(n)) => {
            if n == 0 {
                v.f.expected("time.steps", "zero steps", "steps ≥ 1");
            }
        }
        (Some(_), Some(_)) => v.f.expected(
            "time",
            "both end_time and steps given",
            "exactly one of end_time (s) and steps",
        ),
        (None, None) => v.f.expected(
            "time",
            "neither end_time nor steps given",
            "exactly one of end_time (s) and steps",
        ),
    }
}

/// Whether a field can exist in this scene, and if not, why.
pub fn field_unavailable(
    scene: &SceneFile,
    field: Field,
    any_gas: bool,
    any_solid: bool,
) -> Option<&'static str> {
    let e = &scene.effects;
    match field {
        Field::Damage if e.bond_damage.is_none() => Some("damage needs [effects.bond_damage]"),
        Field::PlasticStrain if e.plasticity.is_none() => {
            Some("plastic_strain needs [effects.plasticity]")
        }
        Field::InternalEnergy if !any_gas => {
            Some("internal_energy exists for gas (SPH) bodies only")
        }
        Field::Stress if !any_solid => Some("stress is a solid field; gases write pressure"),
        Field::BurnFraction
            if !scene
                .bodies
                .iter()
                .any(|(_, b)| matches!(b.detonation, Some(Detonation::ProgrammedBurn(_)))) =>
        {
            Some("burn_fraction needs a programmed-burn detonation")
        }
        _ => None,
    }
}

fn interval(v: &mut V<'_>, p: &str, i: Option<f64>, e: Option<u64>) {
    match (i, e) {
        (Some(x), None) => {
            v.positive(&format!("{p}.interval"), x, "interval", "s");
        }
        (None, Some(n)) => {
            if n == 0 {
                v.f.expected(format!("{p}.every"), "every 0 steps", "every ≥ 1");
            }
        }
        (Some(_), Some(_)) => v.f.expected(
            p,
            "both interval and every given",
            "exactly one of interval (s) and every (steps)",
        ),
        (None, None) => v.f.expected(
            p,
            "neither interval nor every given",
            "exactly one of interval (s) and every (steps)",
        ),
    }
}

fn output(v: &mut V<'_>, scene: &SceneFile, any_gas: bool, any_solid: bool, d: usize) {
    let o = &scene.output;
    let mut columns: Vec<String> = vec!["time".into(), "step".into()];
    if let Some(vt) = &o.vtk {
        interval(v, "output.vtk", vt.interval, vt.every);
        for (i, fld) in vt.fields.iter().enumerate() {
            if let Some(why) = field_unavailable(scene, *fld, any_gas, any_solid) {
                v.f.expected(
                    format!("output.vtk.fields[{i}]"),
                    format!("field {:?} is not computed in this scene", fld.name()),
                    why,
                );
            }
        }
    }
    if let Some(s) = &o.series {
        interval(v, "output.series", s.interval, s.every);
        for (i, q) in s.quantities.iter().enumerate() {
            let p = format!("output.series.quantities[{i}]");
            match q {
                Quantity::InternalEnergy
                | Quantity::GasMeanPressure
                | Quantity::FlooredParticles
                    if !any_gas =>
                {
                    v.f.expected(
                        &p,
                        format!("{} needs a gas body", q.name()),
                        "a quantity this scene computes",
                    );
                }
                Quantity::StrainEnergy
                | Quantity::SolidMeanStress
                | Quantity::WallDissipation
                | Quantity::ContactEnergy
                    if !any_solid =>
                {
                    v.f.expected(
                        &p,
                        format!("{} needs a solid body", q.name()),
                        "a quantity this scene computes",
                    );
                }
                Quantity::PlasticDissipation if scene.effects.plasticity.is_none() => {
                    v.f.expected(
                        &p,
                        "plastic_dissipation needs [effects.plasticity]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::ViscousDissipation if scene.effects.artificial_viscosity.is_none() => {
                    v.f.expected(
                        &p,
                        "viscous_dissipation needs [effects.artificial_viscosity]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::StabilisationEnergy if scene.effects.zero_energy_control.is_none() => {
                    v.f.expected(
                        &p,
                        "stabilisation_energy needs [effects.zero_energy_control]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::DampingDissipation if scene.effects.damping.is_none() => {
                    v.f.expected(
                        &p,
                        "damping_dissipation needs [effects.damping]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::ContactEnergy if scene.effects.contact.is_none() => {
                    v.f.expected(
                        &p,
                        "contact_energy needs [effects.contact]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::MinPairDistance if scene.effects.contact.is_none() => {
                    v.f.expected(
                        &p,
                        "min_pair_distance needs [effects.contact]",
                        "a quantity this scene computes",
                    );
                }
                Quantity::MaxDamage | Quantity::FragmentCount | Quantity::FragmentSizes
                    if scene.effects.bond_damage.is_none() =>
                {
                    v.f.expected(
                        &p,
                        format!("{} needs [effects.bond_damage]", q.name()),
                        "a quantity this scene computes",
                    );
                }
                Quantity::EjectaHeight(eh) => {
                    let q = format!("{p}.ejecta_height");
                    let axis = (
                        &eh.body,
                        &eh.surface_point[..],
                        &eh.axis[..],
                        eh.axis_radius,
                    );
                    v.axis_probe(&q, scene, axis, d);
                    if let Some(depth) = eh.surface_depth {
                        v.positive(&format!("{q}.surface_depth"), depth, "surface depth", "m");
                    }
                }
                Quantity::SurfaceRise(sr) => {
                    let q = format!("{p}.surface_rise");
                    let axis = (
                        &sr.body,
                        &sr.surface_point[..],
                        &sr.axis[..],
                        sr.axis_radius,
                    );
                    v.axis_probe(&q, scene, axis, d);
                    let depth = sr.surface_depth;
                    v.positive(&format!("{q}.surface_depth"), depth, "surface depth", "m");
                }
                Quantity::ReactionForce(rf) if scene.boundaries.get(&rf.boundary).is_none() => {
                    v.f.expected(
                        format!("{p}.reaction_force.boundary"),
                        format!("no boundary set {:?}", rf.boundary),
                        format!("one of {}", names(&scene.boundaries)),
                    );
                }
                Quantity::MeanDisplacement(md) => {
                    let known = match md.set.split_once('.') {
                        Some(("boundaries", name)) => scene.boundaries.get(name).is_some(),
                        Some(("loads", name)) => scene.loads.get(name).is_some(),
                        _ => false,
                    };
                    if !any_solid {
                        v.f.expected(
                            &p,
                            "mean_displacement needs a solid body",
                            "a quantity this scene computes",
                        );
                    } else if !known {
                        let mut sets: Vec<String> = scene
                            .boundaries
                            .iter()
                            .map(|(k, _)| format!("\"boundaries.{k}\""))
                            .chain(scene.loads.iter().map(|(k, _)| format!("\"loads.{k}\"")))
                            .collect();
                        sets.sort();
                        v.f.expected(
                            format!("{p}.mean_displacement.set"),
                            format!("no particle set {:?}", md.set),
                            if sets.is_empty() {
                                "a boundaries.NAME or loads.NAME set (the scene has none)".into()
                            } else {
                                format!("one of {}", sets.join(", "))
                            },
                        );
                    }
                }
                Quantity::FrontRadius(fr) => {
                    let q = format!("{p}.front_radius");
                    if scene.bodies.get(&fr.body).is_none() {
                        v.f.expected(
                            format!("{q}.body"),
                            format!("no body {:?}", fr.body),
                            format!("one of {}", names(&scene.bodies)),
                        );
                    }
                    v.vector(&format!("{q}.centre"), &fr.centre, d, "centre");
                }
                _ => {}
            }
            columns.extend(q.columns(d));
        }
    }
    for (name, pr) in o.probes.iter() {
        let p = format!("output.probes.{name}");
        v.vector(&format!("{p}.position"), &pr.position, d, "probe position");
        if let Some(b) = &pr.body
            && scene.bodies.get(b).is_none()
        {
            v.f.expected(
                format!("{p}.body"),
                format!("no body {b:?}"),
                format!("one of {}", names(&scene.bodies)),
            );
        }
        if pr.fields.is_empty() {
            v.f.expected(format!("{p}.fields"), "no fields", "at least one field");
        }
        for (i, fld) in pr.fields.iter().enumerate() {
            if let Some(why) = field_unavailable(scene, *fld, any_gas, any_solid) {
                v.f.expected(
                    format!("{p}.fields[{i}]"),
                    format!("field {:?} is not computed in this scene", fld.name()),
                    why,
                );
            }
            columns.extend(fld.columns(&format!("probe.{name}."), d));
        }
    }
    let mut profile_columns: Vec<(String, Vec<String>)> = Vec::new();
    for (name, pf) in o.profiles.iter() {
        let p = format!("output.profiles.{name}");
        let x = match &pf.path {
            ProfilePath::Line { start, end } => {
                v.vector(&format!("{p}.path.line.start"), start, d, "line start");
                v.vector(&format!("{p}.path.line.end"), end, d, "line end");
                if start == end {
                    v.f.expected(
                        format!("{p}.path.line.end"),
                        "a line of zero length",
                        "end ≠ start",
                    );
                }
                "s"
            }
            ProfilePath::Radial { centre } => {
                v.vector(&format!("{p}.path.radial.centre"), centre, d, "centre");
                "r"
            }
        };
        let mut cols = vec![x.to_string()];
        for (i, fld) in pf.fields.iter().enumerate() {
            let radial = matches!(pf.path, ProfilePath::Radial { .. });
            if matches!(fld, ProfileField::HoopStress | ProfileField::RadialStress) && !radial {
                v.f.expected(
                    format!("{p}.fields[{i}]"),
                    "hoop and radial stress need a radial profile",
                    "path = { radial = { centre = [...] } }",
                );
            }
            if matches!(
                fld,
                ProfileField::HoopStress | ProfileField::RadialStress | ProfileField::MeanStress
            ) && !any_solid
            {
                v.f.expected(
                    format!("{p}.fields[{i}]"),
                    "stresses need a solid body",
                    "pressure for gases",
                );
            }
            if *fld == ProfileField::InternalEnergy && !any_gas {
                v.f.expected(
                    format!("{p}.fields[{i}]"),
                    "internal energy needs a gas body",
                    "a field this scene computes",
                );
            }
            cols.push(fld.name().to_string());
        }
        if let Some(ts) = &pf.times {
            for (i, t) in ts.iter().enumerate() {
                v.non_negative(&format!("{p}.times[{i}]"), *t, "profile time", "s");
            }
        }
        if let Some(t) = pf.tolerance {
            v.positive(&format!("{p}.tolerance"), t, "tolerance", "m");
        }
        check_bodies(
            v.f,
            scene,
            &format!("{p}.bodies"),
            &pf.bodies,
            None,
            "a profile",
        );
        profile_columns.push((name.to_string(), cols));
    }
    for (name, pl) in o.plots.iter() {
        let p = format!("output.plots.{name}");
        if pl.y.is_empty() {
            v.f.expected(format!("{p}.y"), "nothing to plot", "at least one column");
        }
        let (known, what): (Vec<String>, String) = if pl.x == "time" {
            (columns.clone(), "series or probe columns".into())
        } else if let Some((prof, cols)) = profile_columns.iter().find(|(_, c)| c[0] == pl.x) {
            (cols.clone(), format!("columns of profile {prof:?}"))
        } else {
            v.f.expected(
                format!("{p}.x"),
                format!("x = {:?} names no column", pl.x),
                "\"time\", or \"s\"/\"r\" of a profile",
            );
            continue;
        };
        for (i, y) in pl.y.iter().enumerate() {
            let ok = known.contains(y)
                || profile_columns.iter().any(|(prof, cols)| {
                    // `PROFILE.COLUMN` of a profile whose abscissa is the plot's x.
                    cols[0] == pl.x
                        && y.strip_prefix(&format!("{prof}."))
                            .is_some_and(|c| cols.contains(&c.to_string()))
                });
            if !ok {
                v.f.expected(
                    format!("{p}.y[{i}]"),
                    format!("column {y:?} is not written by this scene"),
                    format!("one of the {what}: {}", known[1..].join(", ")),
                );
            }
        }
    }
    if let Some(c) = &o.checkpoint
        && c.every == 0
    {
        v.f.expected("output.checkpoint.every", "every 0 steps", "every ≥ 1");
    }
}
