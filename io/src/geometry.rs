//! Resolved shapes: point membership, bounding boxes and exact volumes.
//!
//! A [`Shape`] is a checked [`Geometry`](crate::scene::Geometry) in `f64`, with coordinates
//! padded to three components (components beyond the scene's dimension are zero and ignored).
//!
//! **Membership is closed with a tolerance**: a point within `eps` (absolute, the generator uses
//! 10⁻⁹ Δ) of a shape's surface belongs to it. A difference `A − B` keeps the points of `A` that
//! are *not* in the closed `B`, so a ball of radius a and a shell `a < r ≤ b` on one lattice
//! never share a point and never leave a gap.

use crate::scene::diagnostic::Findings;
use crate::scene::model::{ChargeGeometry, Geometry};
use std::f64::consts::PI;

/// Padded coordinates.
pub type P3 = [f64; 3];

/// A checked shape.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box (infinite bounds allowed for regions).
    Box {
        /// Lower corner.
        min: P3,
        /// Upper corner.
        max: P3,
    },
    /// Ball |x − c| ≤ r.
    Ball {
        /// Centre.
        centre: P3,
        /// Radius.
        radius: f64,
    },
    /// Shell a < |x − c| ≤ b.
    Shell {
        /// Centre.
        centre: P3,
        /// Inner radius a.
        inner: f64,
        /// Outer radius b.
        outer: f64,
    },
    /// Cylinder from `base` along the unit `axis` over `length`, radius `radius`.
    Cylinder {
        /// Centre of the bottom face.
        base: P3,
        /// Unit axis.
        axis: P3,
        /// Radius.
        radius: f64,
        /// Length.
        length: f64,
    },
    /// Half-space (x − point)·normal ≥ 0, normal of unit length.
    HalfSpace {
        /// Point of the plane.
        point: P3,
        /// Unit normal.
        normal: P3,
    },
    /// Union.
    Union(Vec<Shape>),
    /// Base minus subtrahends.
    Difference(Box<Shape>, Vec<Shape>),
}

fn dot(a: &P3, b: &P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: &P3, b: &P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Volume of the unit ball in `d` dimensions.
pub fn unit_ball(d: usize) -> f64 {
    match d {
        1 => 2.0,
        2 => PI,
        _ => 4.0 / 3.0 * PI,
    }
}

impl Shape {
    /// True if `x` is in the closed shape enlarged by `eps`.
    pub fn contains(&self, x: &P3, d: usize, eps: f64) -> bool {
        match self {
            Shape::Box { min, max } => (0..d).all(|k| x[k] >= min[k] - eps && x[k] <= max[k] + eps),
            Shape::Ball { centre, radius } => {
                let r = dist(x, centre, d);
                r <= radius + eps
            }
            Shape::Shell {
                centre,
                inner,
                outer,
            } => {
                let r = dist(x, centre, d);
                r > inner + eps && r <= outer + eps
            }
            Shape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let v = sub(x, base);
                let s = dot(&v, axis);
                if s < -eps || s > length + eps {
                    return false;
                }
                let r2 = dot(&v, &v) - s * s;
                r2.max(0.0).sqrt() <= radius + eps
            }
            Shape::HalfSpace { point, normal } => dot(&sub(x, point), normal) >= -eps,
            Shape::Union(parts) => parts.iter().any(|p| p.contains(x, d, eps)),
            Shape::Difference(base, cut) => {
                base.contains(x, d, eps) && !cut.iter().any(|c| c.contains(x, d, eps))
            }
        }
    }

    /// Bounding box, `None` if unbounded.
    pub fn bounding_box(&self, d: usize) -> Option<(P3, P3)> {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        match self {
            Shape::Box { min, max } => {
                for k in 0..d {
                    if !min[k].is_finite() || !max[k].is_finite() {
                        return None;
                    }
                    lo[k] = min[k];
                    hi[k] = max[k];
                }
            }
            Shape::Ball { centre, radius: r }
            | Shape::Shell {
                centre, outer: r, ..
            } => {
                for k in 0..d {
                    lo[k] = centre[k] - r;
                    hi[k] = centre[k] + r;
                }
            }
            Shape::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                for k in 0..d {
                    // Extent of a disk of the given radius normal to the axis, along axis k.
                    let e = radius * (1.0 - axis[k] * axis[k]).max(0.0).sqrt();
                    let a = base[k];
                    let b = base[k] + length * axis[k];
                    lo[k] = a.min(b) - e;
                    hi[k] = a.max(b) + e;
                }
            }
            Shape::HalfSpace { .. } => return None,
            Shape::Union(parts) => {
                let mut first = true;
                for p in parts {
                    let (l, h) = p.bounding_box(d)?;
                    for k in 0..d {
                        if first {
                            lo[k] = l[k];
                            hi[k] = h[k];
                        } else {
                            lo[k] = lo[k].min(l[k]);
                            hi[k] = hi[k].max(h[k]);
                        }
                    }
                    first = false;
                }
            }
            Shape::Difference(base, _) => return base.bounding_box(d),
        }
        Some((lo, hi))
    }

    /// True for convex shapes.
    pub fn is_convex(&self) -> bool {
        matches!(
            self,
            Shape::Box { .. }
                | Shape::Ball { .. }
                | Shape::Cylinder { .. }
                | Shape::HalfSpace { .. }
        )
    }

    /// The exact volume (m^D), where it can be computed in closed form: primitives; unions of
    /// parts whose bounding boxes do not overlap; differences of a convex base and subtrahends
    /// that lie inside it (all corners of their bounding boxes inside) and whose bounding boxes
    /// do not overlap. `None` otherwise.
    pub fn exact_volume(&self, d: usize) -> Option<f64> {
        match self {
            Shape::Box { min, max } => {
                let mut v = 1.0;
                for k in 0..d {
                    v *= max[k] - min[k];
                }
                v.is_finite().then_some(v)
            }
            Shape::Ball { radius, .. } => Some(unit_ball(d) * radius.powi(d as i32)),
            Shape::Shell { inner, outer, .. } => {
                Some(unit_ball(d) * (outer.powi(d as i32) - inner.powi(d as i32)))
            }
            Shape::Cylinder { radius, length, .. } => Some(PI * radius * radius * length),
            Shape::HalfSpace { .. } => None,
            Shape::Union(parts) => {
                if !pairwise_disjoint(parts, d) {
                    return None;
                }
                parts.iter().map(|p| p.exact_volume(d)).sum()
            }
            Shape::Difference(base, cut) => {
                let vb = base.exact_volume(d)?;
                if !base.is_convex() || !pairwise_disjoint(cut, d) {
                    return None;
                }
                let mut v = vb;
                for c in cut {
                    let (lo, hi) = c.bounding_box(d)?;
                    if !corners(&lo, &hi, d)
                        .iter()
                        .all(|p| base.contains(p, d, 0.0))
                    {
                        return None;
                    }
                    v -= c.exact_volume(d)?;
                }
                Some(v)
            }
        }
    }
}

fn dist(x: &P3, c: &P3, d: usize) -> f64 {
    (0..d)
        .map(|k| (x[k] - c[k]) * (x[k] - c[k]))
        .sum::<f64>()
        .sqrt()
}

fn corners(lo: &P3, hi: &P3, d: usize) -> Vec<P3> {
    let mut out = Vec::new();
    for m in 0..(1usize << d) {
        let mut p = [0.0; 3];
        for k in 0..d {
            p[k] = if m >> k & 1 == 1 { hi[k] } else { lo[k] };
        }
        out.push(p);
    }
    out
}

fn pairwise_disjoint(parts: &[Shape], d: usize) -> bool {
    let boxes: Option<Vec<(P3, P3)>> = parts.iter().map(|p| p.bounding_box(d)).collect();
    let Some(b) = boxes else {
        return false;
    };
    for i in 0..b.len() {
        for j in i + 1..b.len() {
            if (0..d).all(|k| b[i].0[k] < b[j].1[k] && b[j].0[k] < b[i].1[k]) {
                return false;
            }
        }
    }
    true
}

/// Whether a geometry is for a body (bounded, may be a particle file) or a selection region
/// (may be unbounded).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Use {
    /// Particles are generated inside it.
    Body,
    /// Particles are selected by it.
    Region,
}

/// Context of resolving a geometry.
pub struct Resolve<'a> {
    /// Spatial dimension.
    pub d: usize,
    /// Body or region.
    pub usage: Use,
    /// Reference density of the body's material, for charges given by mass.
    pub density: Option<f64>,
    /// Where findings go.
    pub findings: &'a mut Findings,
}

impl Resolve<'_> {
    fn point(&mut self, path: &str, v: &[f64]) -> Option<P3> {
        if v.len() != self.d {
            self.findings.expected(
                path,
                format!("{} numbers given", v.len()),
                format!("{} numbers (one per dimension of the scene)", self.d),
            );
            return None;
        }
        let mut p = [0.0; 3];
        for (k, x) in v.iter().enumerate() {
            if !(x.is_finite() || (self.usage == Use::Region && x.is_infinite())) {
                self.findings.expected(
                    format!("{path}[{k}]"),
                    format!("{x} is not finite"),
                    "a finite coordinate in m",
                );
                return None;
            }
            p[k] = *x;
        }
        Some(p)
    }

    fn direction(&mut self, path: &str, v: &[f64]) -> Option<P3> {
        let p = self.point(path, v)?;
        let n = dot(&p, &p).sqrt();
        if !(n > 0.0) || !n.is_finite() {
            self.findings.expected(
                path,
                "a zero or non-finite direction",
                "a non-zero direction vector",
            );
            return None;
        }
        Some([p[0] / n, p[1] / n, p[2] / n])
    }

    fn length(&mut self, path: &str, x: f64, what: &str) -> Option<f64> {
        if !(x > 0.0) || !x.is_finite() {
            self.findings.expected(
                path,
                format!("{what} {x} gives a zero-volume geometry"),
                format!("{what} > 0 (m)"),
            );
            return None;
        }
        Some(x)
    }

    fn need_3d(&mut self, path: &str, what: &str) -> bool {
        if self.d != 3 {
            self.findings.expected(
                path,
                format!("a {what} needs a 3D scene (this one is {}D)", self.d),
                "dimension = 3, or a box or sphere",
            );
            return false;
        }
        true
    }

    /// Resolves `g` (at key path `path`). Particle files resolve to `None` without a finding:
    /// the generator reads them.
    pub fn shape(&mut self, path: &str, g: &Geometry) -> Option<Shape> {
        match g {
            Geometry::Box { min, max } => {
                let lo = self.point(&format!("{path}.box.min"), min);
                let hi = self.point(&format!("{path}.box.max"), max);
                let (lo, hi) = (lo?, hi?);
                for k in 0..self.d {
                    if !(hi[k] > lo[k]) {
                        self.findings.expected(
                            format!("{path}.box.max[{k}]"),
                            format!(
                                "max {} ≤ min {} along axis {k}: zero-volume geometry",
                                hi[k], lo[k]
                            ),
                            "max > min on every axis",
                        );
                        return None;
                    }
                }
                if self.usage == Use::Body
                    && (0..self.d).any(|k| !lo[k].is_finite() || !hi[k].is_finite())
                {
                    self.findings.expected(
                        format!("{path}.box"),
                        "an unbounded box",
                        "finite corners for a body",
                    );
                    return None;
                }
                Some(Shape::Box { min: lo, max: hi })
            }
            Geometry::Sphere { centre, radius } => {
                let c = self.point(&format!("{path}.sphere.centre"), centre);
                let r = self.length(&format!("{path}.sphere.radius"), *radius, "radius");
                Some(Shape::Ball {
                    centre: c?,
                    radius: r?,
                })
            }
            Geometry::SphericalShell {
                centre,
                inner_radius,
                outer_radius,
            } => {
                let p = format!("{path}.spherical_shell");
                let c = self.point(&format!("{p}.centre"), centre);
                let b = self.length(&format!("{p}.outer_radius"), *outer_radius, "outer radius");
                if !(*inner_radius >= 0.0) || !inner_radius.is_finite() {
                    self.findings.expected(
                        format!("{p}.inner_radius"),
                        format!("inner radius {inner_radius}"),
                        "0 ≤ inner_radius < outer_radius (m)",
                    );
                    return None;
                }
                let b = b?;
                if *inner_radius >= b {
                    self.findings.expected(
                        format!("{p}.inner_radius"),
                        format!(
                            "inner radius {inner_radius} ≥ outer radius {b}: zero-volume geometry"
                        ),
                        "inner_radius < outer_radius",
                    );
                    return None;
                }
                Some(Shape::Shell {
                    centre: c?,
                    inner: *inner_radius,
                    outer: b,
                })
            }
            Geometry::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let p = format!("{path}.cylinder");
                if !self.need_3d(&p, "cylinder") {
                    return None;
                }
                let b = self.point(&format!("{p}.base"), base);
                let a = self.direction(&format!("{p}.axis"), axis);
                let r = self.length(&format!("{p}.radius"), *radius, "radius");
                let l = self.length(&format!("{p}.length"), *length, "length");
                Some(Shape::Cylinder {
                    base: b?,
                    axis: a?,
                    radius: r?,
                    length: l?,
                })
            }
            Geometry::Charge(c) => self.charge(&format!("{path}.charge"), c),
            Geometry::HalfSpace { point, normal } => {
                let p = format!("{path}.half_space");
                if self.usage == Use::Body {
                    self.findings.expected(
                        &p,
                        "a half-space has infinite volume",
                        "a bounded shape for a body",
                    );
                    return None;
                }
                let pt = self.point(&format!("{p}.point"), point);
                let n = self.direction(&format!("{p}.normal"), normal);
                Some(Shape::HalfSpace {
                    point: pt?,
                    normal: n?,
                })
            }
            Geometry::Union(parts) => {
                if parts.is_empty() {
                    self.findings.expected(
                        format!("{path}.union"),
                        "an empty union",
                        "at least one part",
                    );
                    return None;
                }
                let mut out = Vec::new();
                let mut ok = true;
                for (i, g) in parts.iter().enumerate() {
                    match self.part(&format!("{path}.union[{i}]"), g) {
                        Some(s) => out.push(s),
                        None => ok = false,
                    }
                }
                ok.then_some(Shape::Union(out))
            }
            Geometry::Difference { base, subtract } => {
                let p = format!("{path}.difference");
                let b = self.part(&format!("{p}.base"), base);
                let saved = self.usage;
                // Subtrahends may be unbounded (a half-space cut).
                self.usage = Use::Region;
                let mut cut = Vec::new();
                let mut ok = true;
                for (i, g) in subtract.iter().enumerate() {
                    match self.part(&format!("{p}.subtract[{i}]"), g) {
                        Some(s) => cut.push(s),
                        None => ok = false,
                    }
                }
                self.usage = saved;
                let b = b?;
                ok.then_some(Shape::Difference(Box::new(b), cut))
            }
            Geometry::Particles(_) => {
                if self.usage == Use::Region {
                    self.findings.expected(
                        format!("{path}.particles"),
                        "a particle file cannot select particles",
                        "a shape (box, sphere, cylinder, half_space, …)",
                    );
                }
                None
            }
        }
    }

    fn part(&mut self, path: &str, g: &Geometry) -> Option<Shape> {
        if let Geometry::Particles(_) = g {
            self.findings.expected(
                format!("{path}.particles"),
                "a particle file inside a union or difference",
                "a shape; a particle file is a whole body's geometry",
            );
            return None;
        }
        self.shape(path, g)
    }

    fn charge(&mut self, p: &str, c: &ChargeGeometry) -> Option<Shape> {
        if !self.need_3d(p, "charge") {
            return None;
        }
        let top = self.point(&format!("{p}.top"), &c.top);
        let axis = self.direction(&format!("{p}.axis"), &c.axis);
        let mass = self.length(&format!("{p}.mass"), c.mass, "mass");
        let Some(rho) = self.density else {
            self.findings.expected(
                format!("{p}.mass"),
                "a charge given by mass needs the reference density of its material",
                "a JWL or solid material (an ideal gas has no reference density: use a cylinder)",
            );
            return None;
        };
        let given = [c.diameter, c.length, c.length_to_diameter];
        if given.iter().filter(|x| x.is_some()).count() != 1 {
            self.findings.expected(
                p,
                "the charge's shape is not fixed",
                "exactly one of diameter, length, length_to_diameter",
            );
            return None;
        }
        let mass = mass?;
        let volume = mass / rho;
        let (radius, length) = if let Some(dia) = c.diameter {
            let d = self.length(&format!("{p}.diameter"), dia, "diameter")?;
            let r = d / 2.0;
            (r, volume / (PI * r * r))
        } else if let Some(len) = c.length {
            let l = self.length(&format!("{p}.length"), len, "length")?;
            ((volume / (PI * l)).sqrt(), l)
        } else {
            let k = self.length(
                &format!("{p}.length_to_diameter"),
                c.length_to_diameter.unwrap_or(0.0),
                "length_to_diameter",
            )?;
            // V = π r² · 2 r k.
            let r = (volume / (2.0 * PI * k)).cbrt();
            (r, 2.0 * r * k)
        };
        let (top, axis) = (top?, axis?);
        let base = [
            top[0] - length * axis[0],
            top[1] - length * axis[1],
            top[2] - length * axis[2],
        ];
        Some(Shape::Cylinder {
            base,
            axis,
            radius,
            length,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(c: P3, r: f64) -> Shape {
        Shape::Ball {
            centre: c,
            radius: r,
        }
    }

    #[test]
    fn ball_and_shell_partition_space() {
        let inner = ball([0.0; 3], 0.4);
        let shell = Shape::Shell {
            centre: [0.0; 3],
            inner: 0.4,
            outer: 0.5,
        };
        // A point on r = 0.4 belongs to the ball only; one on 0.5 to the shell.
        for p in [[0.4, 0.0, 0.0], [0.0, 0.4 + 1e-14, 0.0], [0.3, 0.3, 0.1]] {
            assert_ne!(
                inner.contains(&p, 3, 1e-10),
                shell.contains(&p, 3, 1e-10),
                "{p:?}"
            );
        }
        assert!(shell.contains(&[0.5, 0.0, 0.0], 3, 1e-10));
    }

    #[test]
    fn exact_volumes() {
        let d = 3;
        let cyl = Shape::Cylinder {
            base: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            radius: 0.03,
            length: 0.02,
        };
        let v = cyl.exact_volume(d).unwrap();
        assert!((v - PI * 0.03f64.powi(2) * 0.02).abs() < 1e-18);
        let hole = ball([0.0, 0.0, 0.01], 0.00375);
        let diff = Shape::Difference(Box::new(cyl.clone()), vec![hole.clone()]);
        let vd = diff.exact_volume(d).unwrap();
        assert!((vd - (v - 4.0 / 3.0 * PI * 0.00375f64.powi(3))).abs() < 1e-18);
        // A hole sticking out of the base has no closed form here.
        let out = Shape::Difference(Box::new(cyl), vec![ball([0.0, 0.0, 0.02], 0.005)]);
        assert_eq!(out.exact_volume(d), None);
        // Disjoint union adds; overlapping union has no closed form.
        let u = Shape::Union(vec![ball([0.0; 3], 1.0), ball([3.0, 0.0, 0.0], 1.0)]);
        assert!((u.exact_volume(d).unwrap() - 8.0 / 3.0 * PI).abs() < 1e-12);
        let o = Shape::Union(vec![ball([0.0; 3], 1.0), ball([1.0, 0.0, 0.0], 1.0)]);
        assert_eq!(o.exact_volume(d), None);
        assert!((ball([0.0; 3], 2.0).exact_volume(2).unwrap() - 4.0 * PI).abs() < 1e-12);
        assert_eq!(ball([0.0; 3], 2.0).exact_volume(1), Some(4.0));
    }

    #[test]
    fn tilted_cylinder_box_contains_it() {
        let a = [1.0 / 3f64.sqrt(); 3];
        let c = Shape::Cylinder {
            base: [0.1, 0.2, 0.3],
            axis: a,
            radius: 0.2,
            length: 1.0,
        };
        let (lo, hi) = c.bounding_box(3).unwrap();
        // Sample the surface; every sample lies in the box.
        let u = [1.0 / 2f64.sqrt(), -1.0 / 2f64.sqrt(), 0.0];
        let w = [
            a[1] * u[2] - a[2] * u[1],
            a[2] * u[0] - a[0] * u[2],
            a[0] * u[1] - a[1] * u[0],
        ];
        for i in 0..=10 {
            for j in 0..64 {
                let t = i as f64 / 10.0;
                let th = j as f64 / 64.0 * 2.0 * PI;
                let p: Vec<f64> = (0..3)
                    .map(|k| {
                        0.1 * (k + 1) as f64 + t * a[k] + 0.2 * (th.cos() * u[k] + th.sin() * w[k])
                    })
                    .collect();
                assert!(c.contains(&[p[0], p[1], p[2]], 3, 1e-12));
                for k in 0..3 {
                    assert!(p[k] >= lo[k] - 1e-12 && p[k] <= hi[k] + 1e-12);
                }
            }
        }
    }
}
