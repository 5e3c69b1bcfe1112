//! The interphase zone (Sec. 3.1–3.2): where a peridynamic particle has SPH particles in its
//! horizon and an SPH particle has peridynamic particles in its support.
//!
//! **Pair forces** (docs/coupling.md gives the derivation and our choices). Within one species
//! each solver keeps its own forces. A pair of particles of different species interacts in the
//! current configuration through the corrected SPH form of Eq. (43), which with ω = −W′/r and
//! the horizon equal to the support is the peridynamic force of Eq. (35) (Eq. 49):
//!
//! f_A ← Σ_{B of the other species} [σ_A M_A⁻¹ ∇_A W_AB(h_A) − σ_B M_B⁻¹ ∇_B W_BA(h_B)] V_B,
//!
//! a force per unit volume of A, with σ the Cauchy stress (tension positive): for a gas particle
//! σ = −p I (Eq. 36), for a peridynamic particle σ = P Fᵀ / J (Eq. 39) — [`InterphaseZone::forces`],
//! with [`InterphaseZone::stress_power`] the work each end's own term does, w_A = σ_A : L_A.
//! The coupled solver uses the form with the gas's pressure at both ends,
//! [`InterphaseZone::pressure_pairs`] (an inviscid gas carries no shear). Every form is
//! antisymmetric pair by pair, so linear momentum is conserved exactly.
//!
//! The correction tensors M are those of the **mixed** neighbourhood (both species): a particle
//! of the zone sees a full support, not a truncated one. That is what makes a uniform pressure
//! carried across the interface exert no force ([`mixed_corrections`]; the patch test).
//!
//! The conversions between the two descriptions are [`gas_as_solid`] (Eqs. 36–37) and
//! [`solid_as_gas`] (Eqs. 38–39).

use nalgebra::{SMatrix, SVector};
use neighbors::{
    Dim, DimOps, NeighborError, NeighborList, NeighborSearch, Radius, Real, SearchMode,
};
use sph_core::{Kernel, SphError, correction_matrices};

/// What a pair term needs of a particle besides its position and velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairState<T> {
    /// Pressure (Pa; read for gas particles).
    pub pressure: T,
    /// Current density (kg/m³; ρ₀/J for a solid particle).
    pub density: T,
    /// Sound speed (m/s; the P-wave speed for a solid particle).
    pub sound_speed: T,
    /// Mass (kg).
    pub mass: T,
}

/// Which method a particle belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Species {
    /// A peridynamic (solid) particle.
    Solid,
    /// An SPH (gas) particle.
    Gas,
}

/// Why the interphase zone could not be built or evaluated.
#[derive(Debug)]
pub enum CouplingError {
    /// A per-particle array is empty, of the wrong length, or holds a bad value.
    Sph(SphError),
    /// The neighbour search failed.
    Neighbors(NeighborError),
    /// The peridynamic solver failed (a material update, a non-finite state).
    Pd(pd_core::PdError),
    /// Two arrays that describe the same particles differ in length.
    Length {
        /// The array.
        what: &'static str,
        /// Its length.
        len: usize,
        /// The particle count.
        expected: usize,
    },
    /// The zone holds the cross-species pairs only ([`InterphaseZone::build_cross`]) and the
    /// computation needs every pair.
    CrossOnly(&'static str),
    /// A checkpoint does not hold this coupled solver's state.
    Snapshot(neighbors::snapshot::SnapshotError),
}

impl std::fmt::Display for CouplingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CouplingError::Sph(e) => write!(f, "{e}"),
            CouplingError::Neighbors(e) => write!(f, "neighbour search: {e}"),
            CouplingError::Pd(e) => write!(f, "{e}"),
            CouplingError::Length {
                what,
                len,
                expected,
            } => write!(
                f,
                "{what}: {len} entries; expected one per particle ({expected})"
            ),
            CouplingError::CrossOnly(what) => write!(
                f,
                "{what} needs every pair of the zone; it was built with the cross-species \
                 pairs only (expected InterphaseZone::build)"
            ),
            CouplingError::Snapshot(e) => write!(f, "coupled checkpoint: {e}"),
        }
    }
}

impl std::error::Error for CouplingError {}

impl From<SphError> for CouplingError {
    fn from(e: SphError) -> Self {
        CouplingError::Sph(e)
    }
}

impl From<pd_core::PdError> for CouplingError {
    fn from(e: pd_core::PdError) -> Self {
        CouplingError::Pd(e)
    }
}

impl From<NeighborError> for CouplingError {
    fn from(e: NeighborError) -> Self {
        CouplingError::Neighbors(e)
    }
}

/// The kernel supports κ h of a zone's particles, after checking its inputs agree in length
/// and the smoothing lengths are positive.
fn supports<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    x: &[SVector<T, D>],
    h: &[T],
    species: &[Species],
) -> Result<Vec<T>, CouplingError> {
    check("smoothing lengths", h.len(), x.len())?;
    check("species", species.len(), x.len())?;
    neighbors::check_positive("smoothing length", h).map_err(SphError::from)?;
    Ok(h.iter().map(|&h| kernel.support_radius(h)).collect())
}

fn check(what: &'static str, len: usize, expected: usize) -> Result<(), CouplingError> {
    if len == expected {
        Ok(())
    } else {
        Err(CouplingError::Length {
            what,
            len,
            expected,
        })
    }
}

/// The mixed neighbourhoods of a set of particles of both species, and its cross-species part.
#[derive(Clone, Debug)]
pub struct InterphaseZone {
    /// Every neighbour within either particle's support, both species (symmetric); `None` for
    /// a zone built with [`InterphaseZone::build_cross`].
    all: Option<NeighborList>,
    /// The neighbours of the other species only.
    cross: NeighborList,
    /// Particles with at least one neighbour of the other species, ascending.
    members: Vec<u32>,
}

impl InterphaseZone {
    /// Finds the neighbours of every particle at the current positions `x`, within the larger
    /// of the two supports κ h_A, κ h_B (the symmetric search, so every pair is seen from both
    /// ends), and separates the pairs that cross species.
    pub fn build<T: Real, const D: usize, K: Kernel<T, D>, S: NeighborSearch<T, D>>(
        kernel: &K,
        search: &mut S,
        x: &[SVector<T, D>],
        h: &[T],
        species: &[Species],
    ) -> Result<Self, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        let support = supports(kernel, x, h, species)?;
        let all = search.find(x, Radius::PerParticle(&support), SearchMode::Symmetric)?;
        let nested: Vec<Vec<u32>> = (0..x.len())
            .map(|a| {
                all.neighbors(a)
                    .iter()
                    .copied()
                    .filter(|&b| species[b as usize] != species[a])
                    .collect()
            })
            .collect();
        let members = (0..x.len() as u32)
            .filter(|&a| !nested[a as usize].is_empty())
            .collect();
        Ok(Self {
            all: Some(all),
            cross: NeighborList::from_nested(&nested),
            members,
        })
    }

    /// The cross-species part of [`InterphaseZone::build`] alone — the same pairs, under the
    /// same rule (|x_A − x_B|² ≤ max(κ h_A, κ h_B)², evaluated in `T`), the same sorted rows
    /// and members — without the same-species pairs, which is all the coupled step needs.
    ///
    /// The symmetric search of `build` covers, for every particle, the largest support of the
    /// whole set, and a gas that has expanded (h grown to many lattice spacings) makes that a
    /// sphere holding thousands of solid particles for every solid particle. Here the larger
    /// species is binned once into cells of its own largest support, and each particle of the
    /// smaller species looks up only the cells within max(its support, that largest support):
    /// the work scales with the cross pairs, not with the largest support of all.
    pub fn build_cross<T: Real, const D: usize, K: Kernel<T, D>>(
        kernel: &K,
        x: &[SVector<T, D>],
        h: &[T],
        species: &[Species],
    ) -> Result<Self, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        use rayon::prelude::*;
        use std::collections::HashMap;
        let support = supports(kernel, x, h, species)?;
        neighbors::check_positions(x).map_err(NeighborError::from)?;
        let (solids, gases): (Vec<u32>, Vec<u32>) =
            (0..x.len() as u32).partition(|&a| species[a as usize] == Species::Solid);
        let (bulk, query) = if solids.len() >= gases.len() {
            (solids, gases)
        } else {
            (gases, solids)
        };
        let mut nested: Vec<Vec<u32>> = vec![Vec::new(); x.len()];
        if bulk.is_empty() || query.is_empty() {
            return Ok(Self {
                all: None,
                cross: NeighborList::from_nested(&nested),
                members: Vec::new(),
            });
        }
        let reach = bulk
            .iter()
            .map(|&b| support[b as usize].to_f64())
            .fold(0.0, f64::max);
        let cell = reach.max(f64::MIN_POSITIVE);
        let key = |p: &SVector<T, D>| -> [i64; D] {
            std::array::from_fn(|k| (p[k].to_f64() / cell).floor() as i64)
        };
        let mut grid: HashMap<[i64; D], Vec<u32>> = HashMap::new();
        for &b in &bulk {
            grid.entry(key(&x[b as usize])).or_default().push(b);
        }
        let hits: Vec<Vec<u32>> = query
            .par_iter()
            .map(|&q| {
                let (xq, sq) = (&x[q as usize], support[q as usize]);
                let r = sq.to_f64().max(reach);
                let lo: [i64; D] =
                    std::array::from_fn(|k| ((xq[k].to_f64() - r) / cell).floor() as i64);
                let hi: [i64; D] =
                    std::array::from_fn(|k| ((xq[k].to_f64() + r) / cell).floor() as i64);
                let mut found = Vec::new();
                let mut c = lo;
                'cells: loop {
                    if let Some(list) = grid.get(&c) {
                        for &b in list {
                            let xb = &x[b as usize];
                            let mut d2 = T::zero();
                            for k in 0..D {
                                let d = xb[k] - xq[k];
                                d2 += d * d;
                            }
                            let rr = sq.max(support[b as usize]);
                            if d2 <= rr * rr {
                                found.push(b);
                            }
                        }
                    }
                    // Next cell of the box lo..=hi (odometer order).
                    for k in 0..D {
                        if c[k] < hi[k] {
                            c[k] += 1;
                            continue 'cells;
                        }
                        c[k] = lo[k];
                    }
                    break;
                }
                found
            })
            .collect();
        for (&q, found) in query.iter().zip(&hits) {
            for &b in found {
                nested[q as usize].push(b);
                nested[b as usize].push(q);
            }
        }
        for row in &mut nested {
            row.sort_unstable();
        }
        let members = (0..x.len() as u32)
            .filter(|&a| !nested[a as usize].is_empty())
            .collect();
        Ok(Self {
            all: None,
            cross: NeighborList::from_nested(&nested),
            members,
        })
    }

    /// A zone without particles.
    pub fn empty() -> Self {
        Self {
            all: Some(NeighborList::new()),
            cross: NeighborList::new(),
            members: Vec::new(),
        }
    }

    /// The zone of a subset, re-indexed to the whole set: particle k of the subset is
    /// `index[k]` of `n` (the others get no neighbours).
    pub fn lift(&self, index: &[u32], n: usize) -> Self {
        let lift = |list: &NeighborList| {
            let mut nested = vec![Vec::new(); n];
            for (k, row) in list.iter() {
                nested[index[k] as usize] = row.iter().map(|&b| index[b as usize]).collect();
            }
            NeighborList::from_nested(&nested)
        };
        let mut members: Vec<u32> = self.members.iter().map(|&k| index[k as usize]).collect();
        members.sort_unstable();
        Self {
            all: self.all.as_ref().map(lift),
            cross: lift(&self.cross),
            members,
        }
    }

    /// Every neighbour, both species; `None` for a zone built with
    /// [`InterphaseZone::build_cross`].
    pub fn all(&self) -> Option<&NeighborList> {
        self.all.as_ref()
    }

    /// The neighbours of the other species.
    pub fn cross(&self) -> &NeighborList {
        &self.cross
    }

    /// The particles of the zone (with a neighbour of the other species).
    pub fn members(&self) -> &[u32] {
        &self.members
    }

    /// The cross-species force per unit volume of every particle (zero outside the zone), in
    /// the corrected form above; `stress` is the Cauchy stress and `m_inv` the inverse mixed
    /// correction of each particle.
    pub fn forces<T: Real, const D: usize, K: Kernel<T, D>>(
        &self,
        kernel: &K,
        x: &[SVector<T, D>],
        volume: &[T],
        h: &[T],
        stress: &[SMatrix<T, D, D>],
        m_inv: &[SMatrix<T, D, D>],
    ) -> Result<Vec<SVector<T, D>>, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        Ok(sph_core::stress_divergence(
            kernel,
            x,
            volume,
            h,
            &self.cross,
            stress,
            m_inv,
        )?)
    }

    /// Cross-species pressure pairs (N): a solid particle A and a gas particle B interact
    /// through the gas's pressure p_B alone (an inviscid gas carries no shear),
    /// F_A = −V_A V_B p_B (M_A⁻¹ ∇_A W_AB(h_A) − M_B⁻¹ ∇_B W_BA(h_B)) = −F_B, with M⁻¹ the
    /// inverse mixed tensors, plus, with `viscosity`, Monaghan's term across species
    /// (Eqs. 11–17 and the gas's own form): for an approaching pair
    /// F_A −= m_A m_B Π_AB ∇̄W, Π = (−α c̄ μ + β μ²)/ρ̄, μ = h̄ v_AB·x_AB/(r² + ε² h̄²),
    /// ∇̄W = ½ (∇_A W_AB(h_A) − ∇_B W_BA(h_B)). Returns the forces and, per gas particle, the
    /// power the pairs feed into its internal energy, −Σ_A F_A · (v_A − v_B) (the viscous part
    /// is never negative), so that the pairs conserve kinetic + internal energy exactly.
    /// `state` holds per particle (pressure, density, sound speed, mass); the pressure is read
    /// for gas particles only.
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    pub fn pressure_pairs<T: Real, const D: usize, K: Kernel<T, D>>(
        &self,
        kernel: &K,
        species: &[Species],
        x: &[SVector<T, D>],
        v: &[SVector<T, D>],
        volume: &[T],
        h: &[T],
        state: &[PairState<T>],
        m_inv: &[SMatrix<T, D, D>],
        viscosity: Option<(T, T, T)>,
    ) -> Result<(Vec<SVector<T, D>>, Vec<T>), CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        let n = x.len();
        check("species", species.len(), n)?;
        check("velocities", v.len(), n)?;
        check("volumes", volume.len(), n)?;
        check("smoothing lengths", h.len(), n)?;
        check("pair states", state.len(), n)?;
        check("inverse tensors", m_inv.len(), n)?;
        check("neighbour list", self.cross.len(), n)?;
        let mut force = vec![SVector::<T, D>::zeros(); n];
        let mut heat = vec![T::zero(); n];
        let half = T::c(0.5);
        // Each pair once, from its solid end; the gas end takes the reaction and the heat
        // (a fixed order: deterministic).
        for a in 0..n {
            if species[a] != Species::Solid {
                continue;
            }
            for &b in self.cross.neighbors(a) {
                let b = b as usize;
                let x_ab = x[a] - x[b];
                let w_a = kernel.grad_w(&x_ab, h[a]);
                let w_b = kernel.grad_w(&(-x_ab), h[b]);
                let mut f = (m_inv[a] * w_a - m_inv[b] * w_b)
                    * (-volume[a] * volume[b] * state[b].pressure);
                let v_ab = v[a] - v[b];
                if let Some((alpha, beta, eps)) = viscosity {
                    let vx = v_ab.dot(&x_ab);
                    if vx < T::zero() {
                        let hbar = half * (h[a] + h[b]);
                        let mu = hbar * vx / (x_ab.norm_squared() + eps * eps * hbar * hbar);
                        let cbar = half * (state[a].sound_speed + state[b].sound_speed);
                        let rhobar = half * (state[a].density + state[b].density);
                        let pi = (-alpha * cbar * mu + beta * mu * mu) / rhobar;
                        f -= (w_a - w_b) * (half * state[a].mass * state[b].mass * pi);
                    }
                }
                force[a] += f;
                force[b] -= f;
                heat[b] -= f.dot(&v_ab);
            }
        }
        Ok((force, heat))
    }

    /// Σ_B V_B (Q_A ∇_A W_AB) · (v_B − v_A) for a per-particle tensor Q: with Q = V σ M⁻¹ the
    /// power (W) of each particle's own term of the cross forces, which
    /// [`stress_power`](Self::stress_power) gives per unit volume; with Q = M⁻¹ the cross part
    /// of the corrected velocity divergence.
    pub fn pair_power<T: Real, const D: usize, K: Kernel<T, D>>(
        &self,
        kernel: &K,
        x: &[SVector<T, D>],
        v: &[SVector<T, D>],
        volume: &[T],
        h: &[T],
        q: &[SMatrix<T, D, D>],
    ) -> Result<Vec<T>, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        let n = x.len();
        check("velocities", v.len(), n)?;
        check("volumes", volume.len(), n)?;
        check("smoothing lengths", h.len(), n)?;
        check("tensors", q.len(), n)?;
        check("neighbour list", self.cross.len(), n)?;
        Ok((0..n)
            .map(|a| {
                let mut w = T::zero();
                for &b in self.cross.neighbors(a) {
                    let b = b as usize;
                    let g = kernel.grad_w(&(x[a] - x[b]), h[a]);
                    w += (q[a] * g).dot(&(v[b] - v[a])) * volume[b];
                }
                w
            })
            .collect())
    }

    /// Per particle, the terms of its mixed tensor from its cross neighbours,
    /// ΔM_A = Σ_B (x_B − x_A) ⊗ ∇_A W_AB V_B (added to a gas particle's M, and to a solid
    /// particle's K).
    pub fn cross_corrections<T: Real, const D: usize, K: Kernel<T, D>>(
        &self,
        kernel: &K,
        x: &[SVector<T, D>],
        volume: &[T],
        h: &[T],
    ) -> Result<Vec<SMatrix<T, D, D>>, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        let n = x.len();
        check("volumes", volume.len(), n)?;
        check("smoothing lengths", h.len(), n)?;
        check("neighbour list", self.cross.len(), n)?;
        Ok((0..n)
            .map(|a| {
                let mut m = SMatrix::<T, D, D>::zeros();
                for &b in self.cross.neighbors(a) {
                    let b = b as usize;
                    let x_ab = x[a] - x[b];
                    let g = kernel.grad_w(&x_ab, h[a]) * volume[b];
                    m -= x_ab * g.transpose();
                }
                m
            })
            .collect())
    }

    /// The stress power per unit volume w_A = σ_A : L_A of each particle's own term over its
    /// cross pairs, L_A = Σ_B (v_B − v_A) ⊗ M_A⁻¹ ∇_A W_AB V_B: the rate at which the cross
    /// forces feed the particle's internal or strain energy. Σ_A V_A (f_A · v_A + w_A) = 0.
    /// (It is [`pair_power`](Self::pair_power) with Q = σ M⁻¹.)
    #[allow(clippy::too_many_arguments)]
    pub fn stress_power<T: Real, const D: usize, K: Kernel<T, D>>(
        &self,
        kernel: &K,
        x: &[SVector<T, D>],
        v: &[SVector<T, D>],
        volume: &[T],
        h: &[T],
        stress: &[SMatrix<T, D, D>],
        m_inv: &[SMatrix<T, D, D>],
    ) -> Result<Vec<T>, CouplingError>
    where
        Dim<D>: DimOps<D>,
    {
        check("stresses", stress.len(), x.len())?;
        check("inverse corrections", m_inv.len(), x.len())?;
        let q: Vec<SMatrix<T, D, D>> = stress.iter().zip(m_inv).map(|(s, m)| s * m).collect();
        self.pair_power(kernel, x, v, volume, h, &q)
    }
}

/// The correction matrices M_A = Σ_B (x_B − x_A) ⊗ ∇_A W_AB V_B of the mixed neighbourhoods
/// (both species; Eq. 44, equal to the peridynamic shape tensor of Eq. 48 in the current
/// configuration).
pub fn mixed_corrections<T: Real, const D: usize, K: Kernel<T, D>>(
    kernel: &K,
    zone: &InterphaseZone,
    x: &[SVector<T, D>],
    volume: &[T],
    h: &[T],
) -> Result<Vec<SMatrix<T, D, D>>, CouplingError>
where
    Dim<D>: DimOps<D>,
{
    let all = zone
        .all
        .as_ref()
        .ok_or(CouplingError::CrossOnly("mixed_corrections"))?;
    Ok(correction_matrices(kernel, x, volume, h, all)?)
}

/// An SPH particle seen by a peridynamic one (Eqs. 36–37): the Cauchy stress σ = −p I and the
/// first Piola–Kirchhoff stress P = J σ F⁻ᵀ for a deformation gradient F of the particle;
/// `None` if F cannot be inverted.
pub fn gas_as_solid<T: Real, const D: usize>(
    pressure: T,
    f: &SMatrix<T, D, D>,
) -> Option<(SMatrix<T, D, D>, SMatrix<T, D, D>)>
where
    Dim<D>: DimOps<D>,
{
    let sigma = SMatrix::<T, D, D>::identity() * (-pressure);
    let j = Dim::<D>::det(f);
    let f_inv = Dim::<D>::inverse(f)?;
    Some((sigma, sigma * f_inv.transpose() * j))
}

/// A peridynamic particle seen by an SPH one (Eqs. 38–39): density ρ = ρ₀ / J and pressure
/// p = −tr σ / D with σ = P Fᵀ / J (compression positive; the printed Eq. 39 drops the sign and
/// the 1/3, PAPER-NOTES); `None` if J ≤ 0.
pub fn solid_as_gas<T: Real, const D: usize>(
    reference_density: T,
    f: &SMatrix<T, D, D>,
    p: &SMatrix<T, D, D>,
) -> Option<(T, T)>
where
    Dim<D>: DimOps<D>,
{
    let j = Dim::<D>::det(f);
    if !(j > T::zero()) {
        return None;
    }
    let sigma = p * f.transpose() / j;
    Some((reference_density / j, -sigma.trace() / T::count(D)))
}
