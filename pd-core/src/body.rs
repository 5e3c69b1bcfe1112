//! A peridynamic body: reference particles and their bond families (Eqs. 1–2, 6).

use crate::{InfluenceFunction, PdError};
use nalgebra::{SMatrix, SVector};
use neighbors::{
    Dim, DimOps, NeighborList, NeighborSearch, Radius, Real, SearchMode, check_len,
    check_positions, check_positive, rcond,
};
use rayon::prelude::*;

/// The reference description of a body: positions X, volumes V, reference densities ρ₀ and
/// horizons δ, one per particle.
#[derive(Clone, Debug)]
pub struct Body<T: Real, const D: usize> {
    /// Reference positions X.
    pub reference: Vec<SVector<T, D>>,
    /// Particle volumes V (reference).
    pub volume: Vec<T>,
    /// Reference mass densities ρ₀.
    pub density: Vec<T>,
    /// Horizons δ.
    pub horizon: Vec<T>,
}

impl<T: Real, const D: usize> Body<T, D> {
    /// A body; every array must have one finite, positive entry per particle.
    pub fn new(
        reference: Vec<SVector<T, D>>,
        volume: Vec<T>,
        density: Vec<T>,
        horizon: Vec<T>,
    ) -> Result<Self, PdError> {
        check_positions(&reference)?;
        let n = reference.len();
        check_len("volumes", n, volume.len())?;
        check_len("densities", n, density.len())?;
        check_len("horizons", n, horizon.len())?;
        check_positive("volume", &volume)?;
        check_positive("density", &density)?;
        check_positive("horizon", &horizon)?;
        Ok(Self {
            reference,
            volume,
            density,
            horizon,
        })
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.reference.len()
    }

    /// True for a body without particles (never, once constructed).
    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }

    /// Total mass Σ ρ₀ V.
    pub fn mass(&self) -> T {
        self.volume
            .iter()
            .zip(&self.density)
            .fold(T::zero(), |m, (&v, &r)| m + v * r)
    }
}

/// A symmetry plane x_axis = position bounding the body: a roller boundary that behaves as a
/// plane of mirror symmetry. The body lies on the side given by `body_above` (x_axis ≥
/// position when true).
///
/// A nonlocal body has no exact local boundary condition: constraining only the particles
/// nearest a face leaves those within a horizon of it with truncated families, whose "surface
/// effect" distorts even a uniform strain field. A symmetry plane instead adds mirror images of
/// the particles within a horizon of the plane, whose displacements, stresses and velocities
/// are the reflections of their sources' at every step. The families near the plane are then
/// complete and the discrete problem is exactly the symmetric half of a larger one: a uniform
/// confined compression is reproduced exactly up to the face (see the soil-column test).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymmetryPlane<T> {
    /// The axis normal to the plane.
    pub axis: usize,
    /// Its coordinate.
    pub position: T,
    /// True when the body lies at coordinates ≥ position.
    pub body_above: bool,
}

/// Mirror images of particles across symmetry planes (see [`SymmetryPlane`]).
#[derive(Clone, Debug, Default)]
pub struct Images<T: Real, const D: usize> {
    /// The real particle each image reflects.
    pub source: Vec<u32>,
    /// The axes across which it is reflected (one, two or three planes).
    pub flip: Vec<[bool; D]>,
    /// Reference positions of the images.
    pub reference: Vec<SVector<T, D>>,
}

impl<T: Real, const D: usize> Images<T, D> {
    /// Number of images.
    pub fn len(&self) -> usize {
        self.source.len()
    }
    /// True without images.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }
    /// A vector reflected like image `i`.
    #[inline(always)]
    pub fn vector(&self, i: usize, v: &SVector<T, D>) -> SVector<T, D> {
        let f = &self.flip[i];
        SVector::<T, D>::from_fn(|k, _| if f[k] { -v[k] } else { v[k] })
    }
    /// A tensor reflected like image `i`: R m R with R = diag(±1).
    #[inline(always)]
    pub fn tensor(&self, i: usize, m: &SMatrix<T, D, D>) -> SMatrix<T, D, D> {
        let f = &self.flip[i];
        SMatrix::<T, D, D>::from_fn(|r, c| if f[r] != f[c] { -m[(r, c)] } else { m[(r, c)] })
    }
    /// Refreshes the image entries `[n..]` of a per-particle vector field from their sources.
    pub fn sync_vectors(&self, field: &mut [SVector<T, D>], n: usize) {
        let (real, images) = field.split_at_mut(n);
        for (i, out) in images.iter_mut().enumerate() {
            *out = self.vector(i, &real[self.source[i] as usize]);
        }
    }
    /// Refreshes the image entries of a per-particle tensor field.
    pub fn sync_tensors(&self, field: &mut [SMatrix<T, D, D>], n: usize) {
        let (real, images) = field.split_at_mut(n);
        for (i, out) in images.iter_mut().enumerate() {
            *out = self.tensor(i, &real[self.source[i] as usize]);
        }
    }
    /// Refreshes the image entries of a per-particle scalar field.
    pub fn sync_scalars(&self, field: &mut [T], n: usize) {
        let (real, images) = field.split_at_mut(n);
        for (i, out) in images.iter_mut().enumerate() {
            *out = real[self.source[i] as usize];
        }
    }

    /// The images of `body` across `planes`: every particle within its horizon of a plane is
    /// reflected across it, and within its horizon of two or three planes of different axes
    /// also across their combinations (edges and corners).
    pub fn build(body: &Body<T, D>, planes: &[SymmetryPlane<T>]) -> Result<Self, PdError> {
        for (k, p) in planes.iter().enumerate() {
            if p.axis >= D || !p.position.is_finite() {
                return Err(PdError::BadBoundary {
                    what: format!(
                        "symmetry plane {k}: axis {} at {} (expected an axis < {D} and a finite position)",
                        p.axis, p.position
                    ),
                });
            }
            if let Some(a) = body.reference.iter().position(|x| {
                let d = x[p.axis] - p.position;
                if p.body_above {
                    d < T::zero()
                } else {
                    d > T::zero()
                }
            }) {
                return Err(PdError::BadBoundary {
                    what: format!(
                        "symmetry plane {k} (axis {}, at {}) cuts the body: particle {a} lies on the wrong side",
                        p.axis, p.position
                    ),
                });
            }
        }
        let mut out = Self::default();
        for subset in 1u32..(1u32 << planes.len()) {
            let chosen: Vec<&SymmetryPlane<T>> = (0..planes.len())
                .filter(|&k| subset & (1 << k) != 0)
                .map(|k| &planes[k])
                .collect();
            let mut axes = [false; D];
            if chosen
                .iter()
                .any(|p| core::mem::replace(&mut axes[p.axis], true))
            {
                continue; // two planes of the same axis: a translation, not a mirror
            }
            for (a, x) in body.reference.iter().enumerate() {
                if chosen
                    .iter()
                    .all(|p| (x[p.axis] - p.position).abs() <= body.horizon[a])
                {
                    let mut y = *x;
                    for p in &chosen {
                        y[p.axis] = p.position * T::c(2.0) - x[p.axis];
                    }
                    out.source.push(a as u32);
                    out.flip.push(axes);
                    out.reference.push(y);
                }
            }
        }
        Ok(out)
    }
}

/// The bond families of a body, built once in the reference configuration.
///
/// Row A of [`Bonds::list`] holds every B with |ξ| ≤ max(δ_A, δ_B) (a symmetric list, so that
/// variable horizons need no special case): B belongs to A's family when |ξ| ≤ δ_A, and A to
/// B's when |ξ| ≤ δ_B; the influence functions are zero outside each family. Per bond entry
/// (A, B) the weight ω_A(|ξ|) V_B is stored (and ω_B(|ξ|) V_B when the horizons differ), so a
/// step never evaluates an influence function. The reference bond ξ = X_B − X_A is recomputed
/// from [`Bonds::points`] where it is needed: the positions are in cache as neighbours are
/// visited, while a stored ξ per bond would be streamed from memory on every pass, which
/// profiling showed to dominate the step.
///
/// A broken bond has its weights set to zero, so every sum over bonds ignores it without a
/// test; [`Bonds::alive`] records which bonds broke.
#[derive(Clone, Debug)]
pub struct Bonds<T: Real, const D: usize> {
    /// Neighbour list: the bonds of each particle, ascending.
    pub list: NeighborList,
    /// Reference positions of the real particles, then of the images.
    pub points: Vec<SVector<T, D>>,
    /// ω_A(|ξ|) V_B: A's influence on the bond, times B's volume (zero once broken).
    pub w_own: Vec<T>,
    /// ω_B(|ξ|) V_B when horizons differ; `None` when they are all equal (then it is `w_own`).
    pub w_other: Option<Vec<T>>,
    /// False once a bond has broken (both entries (A, B) and (B, A) break together).
    pub alive: Vec<bool>,
    /// Number of bonds each particle started with (where ω_A > 0).
    pub initial_count: Vec<u32>,
    /// Mirror images across symmetry planes; a bond to index n + i is a bond to image i.
    pub images: Images<T, D>,
}

impl<T: Real, const D: usize> Bonds<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// Builds the families of `body` with `search` and weights them with `influence`.
    pub fn build<W: InfluenceFunction<T, D>, S: NeighborSearch<T, D>>(
        body: &Body<T, D>,
        influence: &W,
        search: &mut S,
    ) -> Result<Self, PdError> {
        Self::build_with_symmetry(body, influence, search, &[])
    }

    /// Builds the families with mirror images across symmetry planes.
    pub fn build_with_symmetry<W: InfluenceFunction<T, D>, S: NeighborSearch<T, D>>(
        body: &Body<T, D>,
        influence: &W,
        search: &mut S,
        planes: &[SymmetryPlane<T>],
    ) -> Result<Self, PdError> {
        let images = Images::build(body, planes)?;
        let n = body.len();
        let mut points = body.reference.clone();
        points.extend_from_slice(&images.reference);
        let mut horizons = body.horizon.clone();
        horizons.extend(images.source.iter().map(|&s| body.horizon[s as usize]));
        // Rows for the particles only: the images take part in bonds but have none of their own.
        let mut list = NeighborList::new();
        search.find_rows_into(
            &points,
            Radius::PerParticle(&horizons),
            SearchMode::Symmetric,
            n,
            &mut list,
        )?;
        let volume = |b: usize| {
            if b < n {
                body.volume[b]
            } else {
                body.volume[images.source[b - n] as usize]
            }
        };
        let uniform = horizons.iter().all(|&h| h == horizons[0]);
        let total = list.total_pairs();
        let mut w_own = Vec::with_capacity(total);
        let mut w_other = Vec::with_capacity(if uniform { 0 } else { total });
        let mut initial_count = vec![0u32; n];
        for (a, row) in list.iter() {
            for &b in row {
                let b = b as usize;
                let r = (points[b] - points[a]).norm();
                let wa = influence.omega(r, horizons[a]) * volume(b);
                w_own.push(wa);
                if !uniform {
                    w_other.push(influence.omega(r, horizons[b]) * volume(b));
                }
                if wa > T::zero() {
                    initial_count[a] += 1;
                }
            }
        }
        Ok(Self {
            alive: vec![true; total],
            list,
            points,
            w_own,
            w_other: (!uniform).then_some(w_other),
            initial_count,
            images,
        })
    }

    /// Fraction of a particle's initial bonds that have broken (0 intact … 1 detached).
    pub fn damage(&self, a: usize) -> T {
        let n0 = self.initial_count[a];
        if n0 == 0 {
            return T::one();
        }
        let range = self.list.offsets()[a]..self.list.offsets()[a + 1];
        let alive = range.filter(|&e| self.w_own[e] > T::zero()).count();
        T::one() - T::count(alive) / T::count(n0 as usize)
    }
}

impl<T: Real, const D: usize> Bonds<T, D> {
    /// ξ = X_B − X_A of bond entry `e` of particle `a`.
    #[inline(always)]
    pub fn xi(&self, a: usize, e: usize) -> SVector<T, D> {
        self.points[self.list.indices()[e] as usize] - self.points[a]
    }

    /// ω_B(|ξ|) V_B of bond entry `e`.
    #[inline(always)]
    pub fn w_other(&self, e: usize) -> T {
        match &self.w_other {
            Some(w) => w[e],
            None => self.w_own[e],
        }
    }

    /// Breaks bond entry `e` (the caller breaks the reverse entry too).
    pub fn break_entry(&mut self, e: usize) {
        self.alive[e] = false;
        self.w_own[e] = T::zero();
        if let Some(w) = &mut self.w_other {
            w[e] = T::zero();
        }
    }

    /// The fragments of the body: sets of particles connected through intact bonds (a bond to
    /// a symmetry image connects to the image's source). A particle with no intact bond is a
    /// fragment of one. Returns a fragment label per real particle (0, 1, … in the order of
    /// each fragment's first particle) and the size of each fragment; O(bonds), by union–find.
    pub fn fragments(&self) -> Fragments {
        let n = self.particles();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut a: u32) -> u32 {
            while parent[a as usize] != a {
                let up = parent[parent[a as usize] as usize];
                parent[a as usize] = up;
                a = up;
            }
            a
        }
        let (offsets, indices) = (self.list.offsets(), self.list.indices());
        // With one horizon everywhere the families are symmetric (B is in A's family if and
        // only if A is in B's, and the two entries break together), so each pair of real
        // particles is joined once, from its lower index.
        let symmetric = self.w_other.is_none();
        for a in 0..n {
            for e in offsets[a]..offsets[a + 1] {
                let mut b = indices[e] as usize;
                if symmetric && b < a {
                    continue;
                }
                if !self.alive[e] || self.w_own[e] <= T::zero() {
                    continue;
                }
                if b >= n {
                    b = self.images.source[b - n] as usize;
                }
                let (ra, rb) = (root(&mut parent, a as u32), root(&mut parent, b as u32));
                if ra != rb {
                    // The smaller index becomes the root, so labels do not depend on the
                    // order the bonds are visited in.
                    let (lo, hi) = (ra.min(rb), ra.max(rb));
                    parent[hi as usize] = lo;
                }
            }
        }
        let mut label = vec![u32::MAX; n];
        let mut sizes: Vec<u32> = Vec::new();
        for a in 0..n {
            let r = root(&mut parent, a as u32) as usize;
            if label[r] == u32::MAX {
                label[r] = sizes.len() as u32;
                sizes.push(0);
            }
            label[a] = label[r];
            sizes[label[a] as usize] += 1;
        }
        Fragments { label, sizes }
    }

    /// Bond-visits of one pass over all bonds.
    pub fn len(&self) -> usize {
        self.w_own.len()
    }

    /// True when no particle has a bond.
    pub fn is_empty(&self) -> bool {
        self.w_own.is_empty()
    }

    /// Number of real particles (rows).
    pub fn particles(&self) -> usize {
        self.list.len()
    }

    /// Number of real particles plus images: the length of per-particle arrays that bonds
    /// index into.
    pub fn extended_len(&self) -> usize {
        self.list.len() + self.images.len()
    }
}

/// The fragments of a body ([`Bonds::fragments`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fragments {
    /// The fragment of each real particle.
    pub label: Vec<u32>,
    /// The number of particles of each fragment.
    pub sizes: Vec<u32>,
}

impl Fragments {
    /// The number of fragments.
    pub fn count(&self) -> usize {
        self.sizes.len()
    }
}

/// How particles whose shape tensor cannot be trusted are treated.
///
/// A particle with fewer than `min_bonds` intact bonds, or whose shape tensor K has a
/// reciprocal condition number (Frobenius, ≤ 1/D; see [`neighbors::rcond`]) below
/// `rcond_min` — a corner of a free surface, a fragment of one to three particles, a particle
/// whose bonds lie in a plane — is **unsupported**: it has no deformation gradient (F = I is
/// reported) and carries no stress, so it exerts and receives no correspondence force. It still
/// moves under external forces, artificial viscosity and contact, and its damage field shows it.
/// This is the rule of most correspondence codes (Peridigm skips such points); inverting a
/// nearly singular K instead would turn round-off into arbitrarily large forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeRule<T> {
    /// Smallest Frobenius reciprocal condition number accepted (default 1e-3; 1/D is perfect).
    pub rcond_min: T,
    /// Fewest intact bonds accepted (default D + 1).
    pub min_bonds: usize,
}

impl<T: Real> ShapeRule<T> {
    /// The default rule in `d` dimensions.
    pub fn new(d: usize) -> Self {
        Self {
            rcond_min: T::c(1e-3),
            min_bonds: d + 1,
        }
    }
}

/// Inverse shape tensors and what the solver derives from them.
#[derive(Clone, Debug)]
pub struct ShapeTensors<T: Real, const D: usize> {
    /// K_A⁻¹ (zero for unsupported particles).
    pub k_inv: Vec<SMatrix<T, D, D>>,
    /// m_A = tr K_A = Σ ω |ξ|² V (the weighted volume times D).
    pub trace: Vec<T>,
    /// 1 / m_A (zero where m_A = 0).
    pub inv_trace: Vec<T>,
    /// s_A = Σ_B ω_A V_B ξ, the first moment of the family (zero in the bulk of a regular
    /// lattice), through which sums of the form Σ_B ω_A V_B c_A ⊗ ξ factor out of bond loops.
    pub moment: Vec<SVector<T, D>>,
    /// Whether the particle passes the [`ShapeRule`].
    pub supported: Vec<bool>,
    /// Entries appended for mirror images (after the real particles).
    images_len: usize,
}

impl<T: Real, const D: usize> ShapeTensors<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// K_A (Eq. 6) over the intact bonds, its inverse, and the rule applied.
    pub fn compute(bonds: &Bonds<T, D>, rule: &ShapeRule<T>) -> Self {
        let n = bonds.particles();
        let mut out = Self {
            k_inv: vec![SMatrix::zeros(); n],
            trace: vec![T::zero(); n],
            inv_trace: Vec::new(),
            moment: vec![SVector::zeros(); n],
            supported: vec![false; n],
            images_len: 0,
        };
        out.k_inv
            .par_iter_mut()
            .zip(out.trace.par_iter_mut())
            .zip(out.moment.par_iter_mut())
            .zip(out.supported.par_iter_mut())
            .enumerate()
            .for_each(|(a, (((k_inv, tr), s), ok))| {
                (*k_inv, *tr, *s, *ok) = Self::one(bonds, rule, a);
            });
        out.refresh_inverse_traces();
        out
    }

    /// Recomputes the particles listed (after bonds broke).
    pub fn recompute(&mut self, bonds: &Bonds<T, D>, rule: &ShapeRule<T>, particles: &[u32]) {
        for &a in particles {
            let a = a as usize;
            (
                self.k_inv[a],
                self.trace[a],
                self.moment[a],
                self.supported[a],
            ) = Self::one(bonds, rule, a);
        }
        self.refresh_inverse_traces();
    }

    fn one(
        bonds: &Bonds<T, D>,
        rule: &ShapeRule<T>,
        a: usize,
    ) -> (SMatrix<T, D, D>, T, SVector<T, D>, bool) {
        let mut k = SMatrix::<T, D, D>::zeros();
        let mut s = SVector::<T, D>::zeros();
        let mut count = 0;
        for e in bonds.list.offsets()[a]..bonds.list.offsets()[a + 1] {
            let w = bonds.w_own[e];
            if w > T::zero() {
                let xi = bonds.xi(a, e);
                k += (xi * w) * xi.transpose();
                s += xi * w;
                count += 1;
            }
        }
        let tr = k.trace();
        if count < rule.min_bonds || rcond(&k) < rule.rcond_min {
            return (SMatrix::zeros(), tr, s, false);
        }
        match Dim::<D>::inverse(&k) {
            Some(inv) => (inv, tr, s, true),
            None => (SMatrix::zeros(), tr, s, false),
        }
    }

    fn refresh_inverse_traces(&mut self) {
        self.inv_trace.clear();
        self.inv_trace.extend(self.trace.iter().map(|&m| {
            if m > T::zero() {
                T::one() / m
            } else {
                T::zero()
            }
        }));
    }

    /// Number of unsupported particles (images not counted).
    pub fn unsupported(&self) -> usize {
        let n = self.supported.len() - self.images_len;
        self.supported[..n].iter().filter(|&&s| !s).count()
    }

    /// Appends (or refreshes) the entries of the images, reflected from their sources.
    pub fn extend_images(&mut self, images: &Images<T, D>) {
        let n = self.k_inv.len() - self.images_len;
        self.k_inv.truncate(n);
        self.trace.truncate(n);
        self.moment.truncate(n);
        self.supported.truncate(n);
        for i in 0..images.len() {
            let s = images.source[i] as usize;
            self.k_inv.push(images.tensor(i, &self.k_inv[s]));
            self.trace.push(self.trace[s]);
            self.moment.push(images.vector(i, &self.moment[s]));
            self.supported.push(self.supported[s]);
        }
        self.images_len = images.len();
        self.refresh_inverse_traces();
    }
}

/// The peridynamic gradient of a field f (Eqs. 7–10, 68–69):
/// ∇f_A = (Σ_B ω_A V_B (f_B − f_A) ⊗ ξ) K_A⁻¹ over the intact bonds; zero for unsupported
/// particles.
///
/// `field` covers the real particles and then the images (length [`Bonds::extended_len`]);
/// `out` the real particles.
pub fn gradient<T: Real, const D: usize>(
    bonds: &Bonds<T, D>,
    shape: &ShapeTensors<T, D>,
    field: &[SVector<T, D>],
    out: &mut [SMatrix<T, D, D>],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::available()
        && let (Some(bonds), Some(shape), Some(field), Some(out)) = (
            crate::simd::same::<_, Bonds<f64, 3>>(bonds),
            crate::simd::same::<_, ShapeTensors<f64, 3>>(shape),
            crate::simd::same_slice::<_, nalgebra::Vector3<f64>>(field),
            crate::simd::same_slice_mut::<_, nalgebra::Matrix3<f64>>(out),
        )
    {
        // SAFETY: `available` found AVX2.
        return unsafe { gradient_avx2::run(bonds, shape, field, out) };
    }
    gradient_portable(bonds, shape, field, out);
}

/// The portable build of [`gradient`].
fn gradient_portable<T: Real, const D: usize>(
    bonds: &Bonds<T, D>,
    shape: &ShapeTensors<T, D>,
    field: &[SVector<T, D>],
    out: &mut [SMatrix<T, D, D>],
) {
    let offsets = bonds.list.offsets();
    let indices = bonds.list.indices();
    out[..bonds.particles()]
        .par_iter_mut()
        .enumerate()
        .for_each(|(a, g)| {
            *g = if shape.supported[a] {
                // The differences f_B − f_A are formed first, not factored through the family's
                // first moment: for a nearly rigid motion they are small against f itself, and in
                // f32 factoring would turn the rounding of f into spurious strain (PAPER-NOTES,
                // Precision).
                let (xa, fa) = (bonds.points[a], field[a]);
                let mut n = SMatrix::<T, D, D>::zeros();
                for e in offsets[a]..offsets[a + 1] {
                    let b = indices[e] as usize;
                    n += ((field[b] - fa) * bonds.w_own[e]) * (bonds.points[b] - xa).transpose();
                }
                n * shape.k_inv[a]
            } else {
                SMatrix::zeros()
            };
        });
}

/// The AVX2 build of [`gradient`] for f64 in 3D (see `crate::simd`): the columns of N =
/// Σ_B (f_B − f_A) ω V ⊗ ξ as four-lane vectors, each entry the same product and sum as the
/// portable build's, so the result is bitwise the same (test
/// `the_avx2_gradient_equals_the_portable_one`).
#[cfg(target_arch = "x86_64")]
mod gradient_avx2 {
    use super::{Bonds, ShapeTensors};
    use crate::simd::avx2::{lanes3, load3};
    use nalgebra::{Matrix3, Vector3};
    use rayon::prelude::*;
    use std::arch::x86_64::*;

    /// # Safety
    /// The CPU must have AVX2.
    pub(super) unsafe fn run(
        bonds: &Bonds<f64, 3>,
        shape: &ShapeTensors<f64, 3>,
        field: &[Vector3<f64>],
        out: &mut [Matrix3<f64>],
    ) {
        out[..bonds.particles()]
            .par_iter_mut()
            .enumerate()
            .for_each(|(a, g)| {
                *g = if shape.supported[a] {
                    // SAFETY: the caller guarantees AVX2 (this function's contract).
                    unsafe { first_moment(bonds, field, a) * shape.k_inv[a] }
                } else {
                    Matrix3::zeros()
                };
            });
    }

    /// N_A = Σ_B ((f_B − f_A) ω V) ⊗ ξ, column j += (f_B − f_A) ω V ξ_j.
    #[target_feature(enable = "avx2")]
    fn first_moment(bonds: &Bonds<f64, 3>, field: &[Vector3<f64>], a: usize) -> Matrix3<f64> {
        let (offsets, indices) = (bonds.list.offsets(), bonds.list.indices());
        let fa = load3(&field[a]);
        let pa = &bonds.points[a];
        let xa = [0, 1, 2].map(|j| _mm256_set1_pd(pa[j]));
        let mut n = [_mm256_setzero_pd(); 3];
        let bonds_of_a = offsets[a]..offsets[a + 1];
        for (&b, &w) in indices[bonds_of_a.clone()]
            .iter()
            .zip(&bonds.w_own[bonds_of_a])
        {
            let b = b as usize;
            let df = _mm256_mul_pd(_mm256_sub_pd(load3(&field[b]), fa), _mm256_set1_pd(w));
            // ξ_j in every lane, formed lane-wise from broadcasts (no shuffle).
            let xb = &bonds.points[b];
            for j in 0..3 {
                let xi_j = _mm256_sub_pd(_mm256_set1_pd(xb[j]), xa[j]);
                n[j] = _mm256_add_pd(n[j], _mm256_mul_pd(df, xi_j));
            }
        }
        let c = [lanes3(n[0]), lanes3(n[1]), lanes3(n[2])];
        Matrix3::from_fn(|i, j| c[j][i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Constant;
    use nalgebra::{Matrix3, Vector3};
    use neighbors::{CellList, lattice};

    fn block(n: usize) -> Body<f64, 3> {
        let x = lattice::cell_centred::<f64, 3>([n, n, n], 0.1, [0.0; 3]);
        let m = x.len();
        Body::new(x, vec![1e-3; m], vec![2000.0; m], vec![0.3015; m]).unwrap()
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_gradient_equals_the_portable_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this machine: only the portable build runs");
            return;
        }
        // A block and a rough field: both builds, bit for bit.
        let body = block(7);
        let bonds = Bonds::build(&body, &Constant, &mut CellList::new()).unwrap();
        let shape = ShapeTensors::compute(&bonds, &ShapeRule::new(3));
        let rough = |i: usize, k: usize| ((i * 7919 + k * 104_729) % 1000) as f64 * 1e-3 - 0.5;
        let u: Vec<Vector3<f64>> = (0..body.len())
            .map(|i| Vector3::from_fn(|k, _| rough(i, k) * 1e-3))
            .collect();
        let mut portable = vec![Matrix3::zeros(); body.len()];
        let mut fast = portable.clone();
        gradient_portable(&bonds, &shape, &u, &mut portable);
        // SAFETY: AVX2 detected above.
        unsafe { gradient_avx2::run(&bonds, &shape, &u, &mut fast) };
        for (a, (p, f)) in portable.iter().zip(&fast).enumerate() {
            assert!(
                p.iter()
                    .zip(f.iter())
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{a}: {p} {f}"
            );
        }
        assert!(portable.iter().any(|g| g.norm() > 0.0));
    }

    #[test]
    fn gradient_of_an_affine_field_is_exact_everywhere() {
        // The least-squares gradient reproduces any affine field exactly, surface included.
        let body = block(7);
        let bonds = Bonds::build(&body, &Constant, &mut CellList::new()).unwrap();
        let shape = ShapeTensors::compute(&bonds, &ShapeRule::new(3));
        assert_eq!(shape.unsupported(), 0);
        let g = Matrix3::new(0.01, -0.02, 0.003, 0.005, 0.0, -0.01, 0.02, 0.001, -0.004);
        let u: Vec<Vector3<f64>> = body.reference.iter().map(|x| g * x).collect();
        let mut out = vec![Matrix3::zeros(); body.len()];
        gradient(&bonds, &shape, &u, &mut out);
        for o in &out {
            assert!((o - g).norm() < 1e-13, "{o}");
        }
    }

    #[test]
    fn fragments_are_the_bond_connected_sets() {
        // Two 4³ blocks a gap wider than the horizon apart, then one particle cut loose.
        let mut x = lattice::cell_centred::<f64, 3>([4, 4, 4], 0.1, [0.0; 3]);
        x.extend(lattice::cell_centred::<f64, 3>(
            [4, 4, 4],
            0.1,
            [1.0, 0.0, 0.0],
        ));
        let m = x.len();
        let body = Body::new(x, vec![1e-3; m], vec![2000.0; m], vec![0.3015; m]).unwrap();
        let mut bonds = Bonds::build(&body, &Constant, &mut CellList::new()).unwrap();
        let f = bonds.fragments();
        assert_eq!(f.sizes, vec![64, 64]);
        assert!(f.label[..64].iter().all(|&l| l == 0) && f.label[64..].iter().all(|&l| l == 1));
        // Break every bond of particle 70, at both ends.
        let (offsets, indices) = (bonds.list.offsets().to_vec(), bonds.list.indices().to_vec());
        for a in 0..m {
            for e in offsets[a]..offsets[a + 1] {
                if a == 70 || indices[e] == 70 {
                    bonds.break_entry(e);
                }
            }
        }
        let f = bonds.fragments();
        assert_eq!(f.count(), 3);
        assert_eq!(f.sizes, vec![64, 63, 1]);
        assert_eq!(f.sizes[f.label[70] as usize], 1);
    }

    #[test]
    fn symmetry_planes_complete_the_families() {
        // A block against three symmetry planes: its corner particle sees a full family.
        let body = block(6);
        let planes: Vec<SymmetryPlane<f64>> = (0..3)
            .map(|axis| SymmetryPlane {
                axis,
                position: 0.0,
                body_above: true,
            })
            .collect();
        let with =
            Bonds::build_with_symmetry(&body, &Constant, &mut CellList::new(), &planes).unwrap();
        let without = Bonds::build(&body, &Constant, &mut CellList::new()).unwrap();
        assert_eq!(with.list.count(0), 122, "corner particle with images");
        assert!(without.list.count(0) < 40);
        // Images of the corner: across each face, each edge and the corner itself.
        assert_eq!(with.images.source.iter().filter(|&&s| s == 0).count(), 7);
        let k = ShapeTensors::compute(&with, &ShapeRule::new(3));
        let interior = 2 * 36 + 2 * 6 + 2;
        assert!((k.k_inv[0] - k.k_inv[interior]).norm() < 1e-9 * k.k_inv[interior].norm());
        // A plane through the body is an error.
        let bad = [SymmetryPlane {
            axis: 0,
            position: 0.3,
            body_above: true,
        }];
        assert!(Bonds::build_with_symmetry(&body, &Constant, &mut CellList::new(), &bad).is_err());
    }

    #[test]
    fn fragments_are_unsupported_without_nan() {
        // Three isolated fragments: one particle, two, and three in a row.
        let pts = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(5.0, 0.0, 0.0),
            Vector3::new(5.1, 0.0, 0.0),
            Vector3::new(9.0, 0.0, 0.0),
            Vector3::new(9.1, 0.0, 0.0),
            Vector3::new(9.2, 0.0, 0.0),
        ];
        let n = pts.len();
        let body = Body::new(pts, vec![1e-3; n], vec![1.0; n], vec![0.3; n]).unwrap();
        let bonds = Bonds::build(&body, &Constant, &mut CellList::new()).unwrap();
        let shape = ShapeTensors::compute(&bonds, &ShapeRule::new(3));
        assert_eq!(shape.unsupported(), n);
        assert!(
            shape
                .k_inv
                .iter()
                .all(|k| k.iter().all(|x: &f64| x.is_finite()))
        );
        assert_eq!(
            bonds.damage(0),
            1.0,
            "an isolated particle has no bond at all"
        );
        assert_eq!(bonds.damage(1), 0.0);
    }

    #[test]
    fn bad_bodies_are_typed_errors() {
        let x = vec![Vector3::new(0.0, 0.0, 0.0_f64); 2];
        let e = Body::new(x.clone(), vec![1.0; 2], vec![1.0, -1.0], vec![1.0; 2]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "density of particle 1 is -1; expected a finite value > 0"
        );
        let e = Body::new(x, vec![1.0; 2], vec![1.0; 2], vec![1.0]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("horizons has 1 entries for 2 particles")
        );
        let e = Body::<f64, 3>::new(vec![], vec![], vec![], vec![]).unwrap_err();
        assert!(e.to_string().contains("empty"));
    }
}
