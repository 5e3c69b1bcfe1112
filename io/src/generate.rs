//! Particle generation (phase 2 of validation): a cell-centred lattice inside each body's shape,
//! generic over the scalar `T` (f32, f64) and the dimension `D` (1, 2, 3).
//!
//! **Lattice.** A body of spacing Δ and lattice origin o owns the points o + (i + ½) Δ, i ∈ ℤ^D,
//! that lie in its shape (closed with tolerance 10⁻⁹ Δ, see [`crate::geometry`]) minus the shapes
//! of the bodies it `exclude`s. Each point stands for the cell of side Δ around it, as in
//! `neighbors::lattice::cell_centred`; bodies that share Δ and o share one lattice, so a
//! gas ball and the shell around it, or a charge and the soil it is carved from, meet without
//! gap or overlap. Coordinates are computed in f64 and rounded once to `T`.
//!
//! **Volume.** Each particle starts with V = Δ^D, so the discrete volume is N Δ^D. With
//! `volume = "exact"` (the default) every volume of the body is scaled by V_exact / (N Δ^D),
//! making the total equal the shape's exact volume; the ratio N Δ^D / V_exact is reported
//! either way ([`BodyReport`]). Scaling all volumes of a body by one factor leaves the
//! deformation gradient F = N K⁻¹ unchanged (K and N scale alike) and sets the mass to ρ V_exact.
//! What remains is the shape error of a staircase surface, which falls as Δ shrinks (measured in
//! this module's tests and in `docs/scene-format.md`).
//!
//! The checks that need particles run here, before any solver state exists: an empty body, a
//! boundary or load set that selects nothing, conflicting boundary conditions, overlapping
//! bodies, a gas touching a solid without coupling, particles outside a wall or the domain.

use crate::csv::{ParticleCsvError, read_particle_csv};
use crate::geometry::{P3, Resolve, Shape, Use};
use crate::scene::diagnostic::{Finding, Findings, SceneError};
use crate::scene::model::*;
use crate::scene::validate::{DEFAULT_HORIZON_RATIO, DEFAULT_SMOOTHING_LENGTH_RATIO};
use crate::scene::{Case, Diagnostic, Location, Scene, Severity};
use nalgebra::SVector;
use neighbors::Real;
use std::collections::HashMap;
use std::ops::Range;

/// Particle kind codes (the VTK `kind` array).
pub const KIND_PD: u8 = 0;
/// SPH particle.
pub const KIND_SPH: u8 = 1;

/// What the generator made of one body.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyReport {
    /// Body name.
    pub name: String,
    /// True for gas (SPH) bodies.
    pub gas: bool,
    /// Lattice spacing Δ (m).
    pub spacing: f64,
    /// Horizon δ (PD) or smoothing length h (SPH) of the lattice (m).
    pub length: f64,
    /// Index range of its particles.
    pub range: Range<usize>,
    /// N Δ^D (m^D), or the CSV's volume sum.
    pub lattice_volume: f64,
    /// Exact volume of the shape (m^D), if known.
    pub exact_volume: Option<f64>,
    /// Factor applied to every volume of the body (1 if unscaled).
    pub volume_scale: f64,
}

impl BodyReport {
    /// N Δ^D / V_exact − 1, if the exact volume is known.
    pub fn volume_error(&self) -> Option<f64> {
        self.exact_volume.map(|v| self.lattice_volume / v - 1.0)
    }
}

/// A named set of particle indices (a boundary condition's or a load's).
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSelection {
    /// `boundaries.NAME` or `loads.NAME`.
    pub key: String,
    /// Selected particle indices, ascending.
    pub indices: Vec<u32>,
}

/// The generated particles of a scene case.
#[derive(Clone, Debug)]
pub struct Particles<T: Real, const D: usize> {
    /// Reference positions (m).
    pub position: Vec<SVector<T, D>>,
    /// Volumes (m^D).
    pub volume: Vec<T>,
    /// Body index of each particle.
    pub body: Vec<u32>,
    /// [`KIND_PD`] or [`KIND_SPH`].
    pub kind: Vec<u8>,
    /// Horizon δ (PD) or smoothing length h (SPH) (m).
    pub length: Vec<T>,
    /// Per body, in body order.
    pub bodies: Vec<BodyReport>,
    /// Boundary and load sets.
    pub selections: Vec<ParticleSelection>,
    /// Warnings of phase 2.
    pub warnings: Vec<Diagnostic>,
}

impl<T: Real, const D: usize> Particles<T, D> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }
    /// True if there is no particle.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
    /// The selection of key `key`.
    pub fn selection(&self, key: &str) -> Option<&ParticleSelection> {
        self.selections.iter().find(|s| s.key == key)
    }
}

/// The lattice points of spacing `spacing` and origin `origin` inside `shape`, in f64,
/// last axis fastest. Unbounded shapes give no point.
pub fn lattice_points(shape: &Shape, d: usize, spacing: f64, origin: &P3) -> Vec<P3> {
    let Some((lo, hi)) = shape.bounding_box(d) else {
        return Vec::new();
    };
    let eps = 1e-9 * spacing;
    let mut first = [0i64; 3];
    let mut count = [1usize; 3];
    for k in 0..d {
        let a = ((lo[k] - eps - origin[k]) / spacing - 0.5).ceil() as i64;
        let b = ((hi[k] + eps - origin[k]) / spacing - 0.5).floor() as i64;
        if b < a {
            return Vec::new();
        }
        first[k] = a;
        count[k] = (b - a + 1) as usize;
    }
    let total: usize = count[..d].iter().product();
    let mut out = Vec::new();
    let mut idx = [0usize; 3];
    for _ in 0..total {
        let mut x = [0.0; 3];
        for k in 0..d {
            x[k] = origin[k] + ((first[k] + idx[k] as i64) as f64 + 0.5) * spacing;
        }
        if shape.contains(&x, d, eps) {
            out.push(x);
        }
        for k in (0..d).rev() {
            idx[k] += 1;
            if idx[k] < count[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

struct Made {
    points: Vec<P3>,
    volumes: Vec<f64>,
    lengths: Vec<f64>,
    shape: Option<Shape>,
    report: BodyReport,
}

/// Generates the particles of `case` of `scene` in precision `T` and dimension `D`.
///
/// `D` must equal the scene's dimension. All phase-2 errors are returned together as
/// [`SceneError::Invalid`], placed in the scene file.
pub fn generate<T: Real, const D: usize>(
    scene: &Scene,
    case: &Case,
) -> Result<Particles<T, D>, SceneError> {
    let s = &case.scene;
    let mut f = Findings::default();
    let mut csv_errors: Vec<Diagnostic> = Vec::new();
    if s.dimension != D {
        f.expected(
            "dimension",
            format!(
                "the scene is {}D but particles were asked for in {D}D",
                s.dimension
            ),
            format!("dimension = {D}"),
        );
        return Err(fail(scene, case, f, csv_errors));
    }
    let d = D;
    let origin_default = pad(s.lattice.origin.as_deref().unwrap_or(&[]));

    // Resolve every body's own shape once (phase 1 checked them).
    let mut own: Vec<Option<Shape>> = Vec::new();
    for (name, b) in s.bodies.iter() {
        let density = s
            .materials
            .get(&b.material)
            .and_then(Material::reference_density);
        let mut r = Resolve {
            d,
            usage: Use::Body,
            density,
            findings: &mut Findings::default(),
        };
        own.push(r.shape(&format!("bodies.{name}.geometry"), &b.geometry));
    }

    let mut made: Vec<Made> = Vec::new();
    for (bi, (name, b)) in s.bodies.iter().enumerate() {
        let p = format!("bodies.{name}");
        let m = s.materials.get(&b.material).expect("validated");
        let gas = m.is_gas();
        let spacing = b.spacing.or(s.lattice.spacing).expect("validated");
        let ratio = if gas {
            b.smoothing_length_ratio
                .unwrap_or(DEFAULT_SMOOTHING_LENGTH_RATIO)
        } else {
            b.horizon_ratio.unwrap_or(DEFAULT_HORIZON_RATIO)
        };
        let length = ratio * spacing;
        let origin = b
            .lattice_origin
            .as_deref()
            .map(pad)
            .unwrap_or(origin_default);
        if let Geometry::Particles(pf) = &b.geometry {
            let path = scene.source.base_dir().join(&pf.file);
            match read_particle_csv(&path, d) {
                Err(e) => {
                    csv_errors.push(csv_diagnostic(
                        scene,
                        case,
                        &format!("{p}.geometry.particles.file"),
                        &path,
                        e,
                    ));
                    made.push(empty_made(name, gas, spacing, length));
                }
                Ok(csv) => {
                    let n = csv.positions.len();
                    let sum: f64 = csv.volumes.iter().sum();
                    let scale = match (b.volume, pf.reference_volume) {
                        (VolumeRule::Exact, Some(v)) if sum > 0.0 => v / sum,
                        _ => 1.0,
                    };
                    let lengths = match &csv.lengths {
                        Some(l) => l.clone(),
                        None => vec![length; n],
                    };
                    made.push(Made {
                        volumes: csv.volumes.iter().map(|v| v * scale).collect(),
                        points: csv.positions,
                        lengths,
                        shape: None,
                        report: BodyReport {
                            name: name.to_string(),
                            gas,
                            spacing,
                            length,
                            range: 0..n,
                            lattice_volume: sum,
                            exact_volume: pf.reference_volume,
                            volume_scale: scale,
                        },
                    });
                }
            }
            continue;
        }
        let Some(base) = own[bi].clone() else {
            made.push(empty_made(name, gas, spacing, length));
            continue;
        };
        let cut: Vec<Shape> = b
            .exclude
            .iter()
            .filter_map(|e| s.bodies.position(e).and_then(|j| own[j].clone()))
            .collect();
        let shape = if cut.is_empty() {
            base
        } else {
            Shape::Difference(Box::new(base), cut)
        };
        let points = lattice_points(&shape, d, spacing, &origin);
        let n = points.len();
        let cell = spacing.powi(d as i32);
        let lattice_volume = n as f64 * cell;
        let exact = shape.exact_volume(d);
        // Fewer particles than a cube 4 on a side holds in D dimensions (4ᴰ: 64 in 3D, 16 in
        // 2D, 4 in 1D): no particle of such a body has a full horizon of 3 spacings.
        let across = 4usize.pow(d as u32);
        if n > 0 && n < across {
            f.warn(
                format!("{p}.geometry"),
                format!("body {name:?} has only {n} particles at spacing {spacing} m (fewer than {across} = 4^{d}): too coarse for a converged answer"),
            );
        }
        if n == 0 {
            f.expected(
                format!("{p}.geometry"),
                format!(
                    "empty body: no lattice point of spacing {spacing} m lies inside its geometry"
                ),
                "a geometry at least one spacing across, or a finer spacing",
            );
        }
        let scale = match (b.volume, exact) {
            (VolumeRule::Exact, Some(v)) if n > 0 => v / lattice_volume,
            (VolumeRule::Exact, None) => {
                f.expected(
                    format!("{p}.volume"),
                    "the exact volume of this body (geometry minus excluded bodies) has no closed form here",
                    "volume = \"lattice\"",
                );
                1.0
            }
            _ => 1.0,
        };
        made.push(Made {
            volumes: vec![cell * scale; n],
            lengths: vec![length; n],
            points,
            shape: Some(shape),
            report: BodyReport {
                name: name.to_string(),
                gas,
                spacing,
                length,
                range: 0..n,
                lattice_volume,
                exact_volume: exact,
                volume_scale: scale,
            },
        });
    }

    // Overlaps: particles of one body inside another body's (effective) shape, reported once
    // per pair of bodies.
    let inside = |a: &Made, b: &Made| -> usize {
        match &b.shape {
            Some(shape) => {
                let eps = 1e-9 * b.report.spacing;
                a.points
                    .iter()
                    .filter(|x| shape.contains(x, d, eps))
                    .count()
            }
            None => 0,
        }
    };
    for i in 0..made.len() {
        for j in i + 1..made.len() {
            let (a, b) = (&made[i], &made[j]);
            let (ab, ba) = (inside(a, b), inside(b, a));
            if ab + ba > 0 {
                let (x, y, n) = if ab > 0 { (a, b, ab) } else { (b, a, ba) };
                f.expected(
                    format!("bodies.{}.exclude", a.report.name),
                    format!(
                        "bodies {:?} and {:?} overlap: {n} particles of {:?} lie inside {:?}",
                        a.report.name, b.report.name, x.report.name, y.report.name
                    ),
                    format!(
                        "exclude = [{:?}] in body {:?}, or disjoint geometries",
                        b.report.name, a.report.name
                    ),
                );
            }
        }
    }

    // Gas touching a solid while coupling is off.
    if s.effects.coupling.is_none() {
        for g in made.iter().filter(|m| m.report.gas) {
            for so in made.iter().filter(|m| !m.report.gas) {
                let kernel = s
                    .bodies
                    .get(&g.report.name)
                    .and_then(|b| b.kernel)
                    .unwrap_or(KernelKind::CubicSpline);
                let r = (g.report.length * kernel.support_factor()).max(so.report.length);
                let n = touching(&g.points, &so.points, d, r);
                if n > 0 {
                    f.expected(
                        "effects",
                        format!(
                            "gas body {:?} touches solid body {:?} ({n} gas particles within the interaction radius {r:.4e} m of a solid particle) but coupling is off",
                            g.report.name, so.report.name
                        ),
                        "[effects.coupling], or bodies apart by more than the interaction radius",
                    );
                }
            }
        }
    }

    // Assemble.
    let mut out = Particles::<T, D> {
        position: Vec::new(),
        volume: Vec::new(),
        body: Vec::new(),
        kind: Vec::new(),
        length: Vec::new(),
        bodies: Vec::new(),
        selections: Vec::new(),
        warnings: Vec::new(),
    };
    let total: usize = made.iter().map(|m| m.points.len()).sum();
    out.position.reserve(total);
    for (bi, m) in made.into_iter().enumerate() {
        let start = out.position.len();
        for (k, x) in m.points.iter().enumerate() {
            out.position
                .push(SVector::<T, D>::from_fn(|c, _| T::c(x[c])));
            out.volume.push(T::c(m.volumes[k]));
            out.length.push(T::c(m.lengths[k]));
        }
        let n = m.points.len();
        out.body.extend(std::iter::repeat_n(bi as u32, n));
        out.kind.extend(std::iter::repeat_n(
            if m.report.gas { KIND_SPH } else { KIND_PD },
            n,
        ));
        let mut rep = m.report;
        rep.range = start..start + n;
        out.bodies.push(rep);
    }

    selections(s, &mut out, &mut f);
    walls_and_domain(s, &out, &mut f);
    probes(s, &out, &mut f);

    if f.has_errors() || !csv_errors.is_empty() {
        return Err(fail(scene, case, f, csv_errors));
    }
    out.warnings = scene.place(case, f.items);
    Ok(out)
}

fn empty_made(name: &str, gas: bool, spacing: f64, length: f64) -> Made {
    Made {
        points: Vec::new(),
        volumes: Vec::new(),
        lengths: Vec::new(),
        shape: None,
        report: BodyReport {
            name: name.to_string(),
            gas,
            spacing,
            length,
            range: 0..0,
            lattice_volume: 0.0,
            exact_volume: None,
            volume_scale: 1.0,
        },
    }
}

fn fail(scene: &Scene, case: &Case, f: Findings, mut extra: Vec<Diagnostic>) -> SceneError {
    let mut d = scene.place(case, f.items);
    d.append(&mut extra);
    SceneError::Invalid { diagnostics: d }
}

fn csv_diagnostic(
    scene: &Scene,
    case: &Case,
    key: &str,
    file: &std::path::Path,
    e: ParticleCsvError,
) -> Diagnostic {
    let here = scene.place(
        case,
        vec![Finding {
            severity: Severity::Error,
            path: key.into(),
            message: String::new(),
            expected: None,
        }],
    );
    let at_scene = here.first().and_then(|d| d.location);
    let (location, message) = match e {
        ParticleCsvError::Unreadable { message, .. } => {
            (None, format!("cannot read the particle file: {message}"))
        }
        ParticleCsvError::At {
            line,
            column,
            message,
            ..
        } => (Some(Location { line, column }), message),
    };
    Diagnostic {
        severity: Severity::Error,
        file: file.to_path_buf(),
        case: case.label.clone(),
        path: key.into(),
        location,
        message: match at_scene {
            Some(l) => format!(
                "{message} (named at {}:{}:{})",
                scene.source.file.display(),
                l.line,
                l.column
            ),
            None => message,
        },
        expected: None,
    }
}

fn pad(v: &[f64]) -> P3 {
    let mut p = [0.0; 3];
    for (k, x) in v.iter().take(3).enumerate() {
        p[k] = *x;
    }
    p
}

/// Number of points of `a` within distance `r` of a point of `b` (hash grid of cell `r`).
fn touching(a: &[P3], b: &[P3], d: usize, r: f64) -> usize {
    if a.is_empty() || b.is_empty() || !(r > 0.0) {
        return 0;
    }
    let key = |x: &P3| -> [i64; 3] {
        let mut k = [0i64; 3];
        for c in 0..d {
            k[c] = (x[c] / r).floor() as i64;
        }
        k
    };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, x) in b.iter().enumerate() {
        grid.entry(key(x)).or_default().push(i as u32);
    }
    let r2 = r * r;
    let mut n = 0;
    for x in a {
        let k = key(x);
        let mut hit = false;
        let range = |c: usize| if c < d { -1..=1 } else { 0..=0 };
        'outer: for i in range(0) {
            for j in range(1) {
                for l in range(2) {
                    if let Some(list) = grid.get(&[k[0] + i, k[1] + j, k[2] + l]) {
                        for &q in list {
                            let y = &b[q as usize];
                            let d2: f64 = (0..d).map(|c| (x[c] - y[c]) * (x[c] - y[c])).sum();
                            if d2 < r2 {
                                hit = true;
                                break 'outer;
                            }
                        }
                    }
                }
            }
        }
        n += hit as usize;
    }
    n
}

fn in_bodies(list: &Option<Vec<String>>, body: &str) -> bool {
    list.as_ref().is_none_or(|l| l.iter().any(|b| b == body))
}

fn to_p3<T: Real, const D: usize>(x: &SVector<T, D>) -> P3 {
    let mut p = [0.0; 3];
    for k in 0..D {
        p[k] = x[k].to_f64();
    }
    p
}

fn select<T: Real, const D: usize>(
    s: &SceneFile,
    out: &Particles<T, D>,
    bodies: &Option<Vec<String>>,
    region: Option<&Shape>,
) -> Vec<u32> {
    let mut idx = Vec::new();
    for b in &out.bodies {
        if !in_bodies(bodies, &b.name) {
            continue;
        }
        let eps = 1e-9 * b.spacing;
        for i in b.range.clone() {
            if region.is_none_or(|r| r.contains(&to_p3(&out.position[i]), s.dimension, eps)) {
                idx.push(i as u32);
            }
        }
    }
    idx
}

fn region_shape(s: &SceneFile, path: &str, g: &Geometry) -> Option<Shape> {
    let mut r = Resolve {
        d: s.dimension,
        usage: Use::Region,
        density: None,
        findings: &mut Findings::default(),
    };
    r.shape(path, g)
}

fn selections<T: Real, const D: usize>(s: &SceneFile, out: &mut Particles<T, D>, f: &mut Findings) {
    // The components each particle's earlier sets prescribe: (set, mask, is a velocity). A
    // prescribed velocity may share a particle with another set only on other components
    // (a platen pushing along z over a roller face along x); validation has named a bad
    // component list already, so such a set claims nothing here.
    let mut claims: HashMap<u32, Vec<(usize, [bool; 3], bool)>> = HashMap::new();
    for (bi, (name, bc)) in s.boundaries.iter().enumerate() {
        let key = format!("boundaries.{name}");
        let Some(region) = region_shape(s, &format!("{key}.region"), &bc.region) else {
            continue;
        };
        let idx = select(s, out, &bc.bodies, Some(&region));
        if idx.is_empty() {
            f.expected(
                format!("{key}.region"),
                format!("boundary set {name:?} selects no particle"),
                "a region that contains particles of the named bodies",
            );
        }
        let is_velocity = matches!(bc.condition, Condition::Velocity { .. });
        let mask = bc.condition.components(s.dimension).unwrap_or([false; 3]);
        'particles: for &i in &idx {
            for &(other, other_mask, other_vel) in claims.get(&i).into_iter().flatten() {
                let shared = (0..3).any(|k| mask[k] && other_mask[k]);
                if shared && (is_velocity || other_vel) {
                    let (on, _) = &s.boundaries.0[other];
                    f.expected(
                        format!("{key}.region"),
                        format!(
                            "conflicting boundary sets: particle {i} is in {name:?} and {on:?}, and a prescribed velocity cannot be combined with another condition on the same component"
                        ),
                        "disjoint regions, or disjoint `components`, for prescribed velocities",
                    );
                    break 'particles;
                }
            }
        }
        for &i in &idx {
            claims.entry(i).or_default().push((bi, mask, is_velocity));
        }
        out.selections.push(ParticleSelection { key, indices: idx });
    }
    for (name, l) in s.loads.iter() {
        let key = format!("loads.{name}");
        let region = match &l.region {
            Some(g) => match region_shape(s, &format!("{key}.region"), g) {
                Some(r) => Some(r),
                None => continue,
            },
            None => None,
        };
        let idx = select(s, out, &l.bodies, region.as_ref());
        if idx.is_empty() {
            f.expected(
                if l.region.is_some() {
                    format!("{key}.region")
                } else {
                    key.clone()
                },
                format!("load {name:?} selects no particle"),
                "a region that contains particles of the named bodies",
            );
        }
        out.selections.push(ParticleSelection { key, indices: idx });
    }
}

fn walls_and_domain<T: Real, const D: usize>(
    s: &SceneFile,
    out: &Particles<T, D>,
    f: &mut Findings,
) {
    let d = s.dimension;
    for (name, w) in s.walls.iter() {
        let mut bad = 0usize;
        for b in &out.bodies {
            if !in_bodies(&w.bodies, &b.name) {
                continue;
            }
            let eps = 1e-9 * b.spacing;
            for i in b.range.clone() {
                let x = to_p3(&out.position[i]);
                let ok = match &w.shape {
                    WallShape::Plane { point, normal } => {
                        let n = pad(normal);
                        let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                        let p = pad(point);
                        (0..d).map(|k| (x[k] - p[k]) * n[k]).sum::<f64>() / nn >= -eps
                    }
                    WallShape::Cylinder {
                        base,
                        axis,
                        radius,
                        length,
                    } => {
                        let a = pad(axis);
                        let an = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                        let v = {
                            let b0 = pad(base);
                            [x[0] - b0[0], x[1] - b0[1], x[2] - b0[2]]
                        };
                        let s_ = (v[0] * a[0] + v[1] * a[1] + v[2] * a[2]) / an;
                        let r2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] - s_ * s_;
                        // Beyond a finite wall's extent a particle is free.
                        let beyond = length.is_some_and(|l| s_ < 0.0 || s_ > l);
                        beyond || r2.max(0.0).sqrt() <= radius + eps
                    }
                };
                bad += (!ok) as usize;
            }
        }
        if bad > 0 {
            f.expected(
                format!("walls.{name}.shape"),
                format!("{bad} particles start on the wrong side of wall {name:?}"),
                "every particle of the wall's bodies on its allowed side at t = 0",
            );
        }
    }
    if let Some(dom) = &s.domain {
        let lo = pad(&dom.min);
        let hi = pad(&dom.max);
        let outside = out
            .position
            .iter()
            .filter(|x| {
                let p = to_p3(*x);
                (0..d).any(|k| p[k] < lo[k] || p[k] > hi[k])
            })
            .count();
        if outside > 0 {
            f.expected(
                "domain",
                format!("{outside} particles lie outside the domain"),
                "a domain containing every body",
            );
        }
    }
}

fn probes<T: Real, const D: usize>(s: &SceneFile, out: &Particles<T, D>, f: &mut Findings) {
    for (name, pr) in s.output.probes.iter() {
        let x = pad(&pr.position);
        let mut best = f64::INFINITY;
        let mut spacing = 0.0;
        for b in &out.bodies {
            if pr.body.as_ref().is_some_and(|n| n != &b.name) {
                continue;
            }
            for i in b.range.clone() {
                let p = to_p3(&out.position[i]);
                let d2: f64 = (0..D).map(|k| (p[k] - x[k]) * (p[k] - x[k])).sum();
                if d2 < best {
                    best = d2;
                    spacing = b.spacing;
                }
            }
        }
        if best.sqrt() > spacing * (D as f64).sqrt() {
            f.warn(
                format!("output.probes.{name}.position"),
                format!(
                    "the nearest particle is {:.4e} m away (more than a lattice diagonal)",
                    best.sqrt()
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The discrete volume N Δ³ of a sphere of radius R against 4/3 π R³ as Δ shrinks.
    ///
    /// Lattice-point counting in a ball has an error that oscillates with R/Δ and decays on
    /// average like (Δ/R)^(3/2) or faster (the sphere problem of number theory), well below the
    /// first-order surface bound 3 Δ/R·(1/2) of a staircase. The test asserts the first-order
    /// bound |N Δ³/V − 1| ≤ 1.5 Δ/R at every resolution and that the error of the finest
    /// resolution is at least 5× below the coarsest; the measured values are printed
    /// (`cargo test -p pdsph-io --release sphere_volume -- --nocapture`) and recorded in
    /// docs/scene-format.md.
    #[test]
    fn sphere_volume_converges() {
        let r = 0.5;
        let exact = 4.0 / 3.0 * PI * r * r * r;
        for centre in [[0.0; 3], [0.0123, 0.0371, 0.0257]] {
            let mut errors = Vec::new();
            println!("centre {centre:?}");
            for n_across in [5usize, 10, 20, 40, 80] {
                let dx = 2.0 * r / n_across as f64;
                let ball = Shape::Ball { centre, radius: r };
                let pts = lattice_points(&ball, 3, dx, &[0.0; 3]);
                let v = pts.len() as f64 * dx.powi(3);
                let err = v / exact - 1.0;
                println!(
                    "sphere R/Δ = {:>4}: N = {:>7}, N Δ³/V − 1 = {err:+.3e}",
                    n_across as f64 / 2.0,
                    pts.len()
                );
                assert!(err.abs() <= 1.5 * dx / r, "Δ = {dx}: {err}");
                errors.push(err.abs());
            }
            assert!(errors[errors.len() - 1] * 5.0 < errors[0], "{errors:?}");
        }
    }

    #[test]
    fn lattice_in_box_is_exact_and_matches_neighbors() {
        let b = Shape::Box {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 10.0],
        };
        let pts = lattice_points(&b, 3, 0.1, &[0.0; 3]);
        assert_eq!(pts.len(), 10 * 10 * 100);
        let reference = neighbors::lattice::cell_centred::<f64, 3>([10, 10, 100], 0.1, [0.0; 3]);
        for (a, r) in pts.iter().zip(&reference) {
            for k in 0..3 {
                assert!((a[k] - r[k]).abs() < 1e-12);
            }
        }
        // 1D and 2D.
        let seg = Shape::Ball {
            centre: [0.0; 3],
            radius: 0.5,
        };
        assert_eq!(lattice_points(&seg, 1, 0.1, &[0.0; 3]).len(), 10);
        let disk = lattice_points(&seg, 2, 0.01, &[0.0; 3]);
        let err = disk.len() as f64 * 1e-4 / (PI * 0.25) - 1.0;
        assert!(err.abs() < 2e-3, "{err}");
    }
}
