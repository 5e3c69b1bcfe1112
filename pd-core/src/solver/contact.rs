//! Short-range contact (after Peridigm's short-range force): particles closer than a contact
//! radius r_c that are not joined by an intact bond — fragments after bonds broke, separate
//! bodies — repel with the force density
//!
//! f_A = Σ_B c (r_c − |x_A − x_B|)/δ_A · (x_A − x_B)/|x_A − x_B| · V_B,
//!
//! c the bond-based micromodulus 18 K/(π δ⁴) times a factor. It derives from the pair potential
//! ½ (c/δ) (r_c − r)² V_A V_B (δ the pair's mean horizon), so it conserves energy, which the
//! budget tracks ([`Energies::contact`](super::Energies)); the pair forces are antisymmetric, so
//! linear momentum is conserved. Candidates come from a cell list over the positions of the last
//! search within r_c plus a skin of r_c/2: a pair of particles that have both moved less than
//! half the skin since then and are now closer than r_c is in it. Particles that have moved
//! further ("fast": in a blast, the few ejecta that outrun the skin every step) find their
//! partners anew each step in a grid of the searched positions (slow partners) and in one of the
//! fast particles' current positions; the list is searched again only when more than 1/32 of the
//! particles are fast. The pairs closer than r_c are the same as a new search of every step
//! would find; the fast particles' pair forces are added after the list's, in ascending order of
//! (fast particle, partner), so the sums do not depend on the thread count.
//!
//! The springs' own stable step ([`PdSolver::contact_critical_step`]): a pair's stiffness is
//! (c/δ) V_A V_B along the pair and −(c/δ) (r_c − r)/r V_A V_B across it, a negative
//! stiffness that sets no step limit, so the largest eigenvalue of M⁻¹K is at most
//! λ_c = max_A 2 Σ_B (c/δ) V_B / ρ_A (Gershgorin over the positive semi-definite part), the
//! sum over the pairs in contact. It is taken over every unbonded candidate pair at the last
//! force evaluation (the list's pairs, within r_c plus the skin when found, and the fast
//! particles' partners found in the grids), so most pairs that come into contact in the next
//! step are already counted, as long as no pair closes by more than the skin in one step (the
//! drivers' travel vote, r_c/4 per particle, which they cast only when the step exceeds the
//! stiffest single pair's critical step, [`PdSolver::contact_pair_critical_step`]: below it a
//! lone uncounted pair is stable by itself). Not counted, each for the one step in which it
//! comes into contact: pairs whose bond breaks in that step (erosion; they were bonded at the
//! last evaluation); two slow particles outside each other's list entries that both drifted a
//! quarter r_c towards each other since the last search; a fast particle's slow partners
//! between about 1.25 r_c and the list's reach (the grid's query is exact only within r_c).
//! Where such a pair adds to pairs already counted, the step can be above the combined
//! limit for that step. A stiff contact (a large factor, as for
//! compacted material thrown at blast speeds) thereby shortens the step instead of blowing up;
//! the drivers add λ_c to the body's own eigenvalue bound (Weyl: λ_max(K + K_c) ≤ λ_max(K) +
//! λ_c).

use super::PdSolver;
use constitutive::ConstitutiveModel;
use nalgebra::SVector;
use neighbors::snapshot::{Snapshot, SnapshotError};
use neighbors::{CellList, Dim, DimOps, NeighborList, NeighborSearch, Radius, Real, SearchMode};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU8, Ordering};

/// The contact model's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact<T> {
    /// Contact radius r_c (m); Peridigm's default is 0.9 of the lattice spacing.
    pub radius: T,
    /// c as a multiple of the bond-based micromodulus 18 K/(π δ⁴) (1 is Peridigm's choice).
    pub stiffness_factor: T,
}

/// The contact stage's state: candidate pairs and where the particles were when they were
/// found.
#[derive(Clone, Debug, Default)]
pub(crate) struct ContactState<T: Real, const D: usize> {
    pub(crate) model: Option<Contact<T>>,
    list: NeighborList,
    x_built: Vec<SVector<T, D>>,
    /// The positions of the last search binned for point queries (cells of r_c plus the
    /// skin), made when a fast particle first needs it after a search.
    built_grid: Option<PointGrid<D>>,
    pub(crate) builds: u64,
    /// Whether the pair of each list entry is joined by an intact bond, as last looked up
    /// (see [`PairFlags`]).
    bonded: PairFlags,
    /// Particles that have lost bonds since the last force evaluation: the flags of their
    /// pairs that say "bonded" are looked up again.
    lost_bonds: Vec<bool>,
    /// Smallest distance of a non-bonded pair within the search radius at the last force
    /// evaluation (m); +∞ if there is none.
    pub(crate) min_distance: f64,
    /// The contact potential at the last force evaluation (J).
    pub(crate) energy: f64,
    /// λ_c of the module doc at the last force evaluation (1/s²): 0 without candidates.
    pub(crate) eigenvalue_bound: f64,
    /// The contact distance of each pair whose bond broke while its ends were closer than
    /// r_c: their distance then (key `min << 32 | max`), so that its spring starts unloaded;
    /// until the pair is r_c or more apart at a force evaluation.
    rest: BTreeMap<u64, T>,
    /// [`PdSolver::contact_pair_critical_step`] of the model, found when it was set (it
    /// depends on the body's constants only).
    pair_critical_step: f64,
    /// Buffers of the force pass (current positions, per-particle forces and (distance,
    /// energy)), kept so that a step allocates nothing once the first has run; not state.
    scratch: Scratch<T, D>,
}

/// Current positions, per-particle contact forces, per-particle (distance, energy) and
/// per-particle Σ_B (c/δ) V_B over the unbonded candidates.
type Scratch<T, const D: usize> = (
    Vec<SVector<T, D>>,
    Vec<SVector<T, D>>,
    Vec<(f64, f64)>,
    Vec<f64>,
);

impl<T: Real, const D: usize> ContactState<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// The candidate list of the positions `x_built` (radius plus half of it as a skin), the
    /// same list for the same positions: a restored checkpoint rebuilds it from `x_built`.
    pub(crate) fn rebuild_list(&mut self) {
        self.built_grid = None;
        self.bonded = PairFlags::default();
        let Some(c) = self.model else { return };
        if self.x_built.is_empty() {
            return;
        }
        let skin = c.radius * T::c(0.5);
        self.list = CellList::new()
            .find(
                &self.x_built,
                Radius::Uniform(c.radius + skin),
                SearchMode::Symmetric,
            )
            .expect("finite positions (the guard checks them every step)");
        self.bonded = PairFlags::unknown(self.list.indices().len());
    }

    /// Notes that the particles `touched` lost bonds (their cached "bonded" flags are stale).
    pub(crate) fn lost_bonds(&mut self, touched: &[u32], n: usize) {
        if self.model.is_none() {
            return;
        }
        if self.lost_bonds.len() != n {
            self.lost_bonds = vec![false; n];
        }
        for &a in touched {
            self.lost_bonds[a as usize] = true;
        }
    }

    /// Appends what evolves (the positions of the last candidate search, the search count,
    /// the last evaluation's smallest distance, potential and eigenvalue bound).
    pub(crate) fn save(&self, out: &mut Vec<u8>) {
        self.x_built.save(out);
        let last = ((self.min_distance, self.energy), self.eigenvalue_bound);
        (self.builds, last).save(out);
        let rest: Vec<(u64, T)> = self.rest.iter().map(|(&k, &d)| (k, d)).collect();
        rest.save(out);
    }

    /// The key of the pair (a, b) in `rest`.
    fn key(a: usize, b: usize) -> u64 {
        ((a.min(b) as u64) << 32) | a.max(b) as u64
    }

    /// The pair (smaller, larger) of a key of `rest`, the inverse of [`ContactState::key`].
    fn pair(key: u64) -> (usize, usize) {
        ((key >> 32) as usize, (key & 0xffff_ffff) as usize)
    }

    /// Notes that the bond of `a` and `b` broke with its ends `r` apart: closer than r_c, the
    /// pair's contact distance becomes r (the smaller, if it broke before), so that bond
    /// loss under compression (erosion) creates no contact potential.
    pub(crate) fn bond_broke(&mut self, a: usize, b: usize, r: T) {
        let Some(c) = self.model else { return };
        if r < c.radius {
            let d = self.rest.entry(Self::key(a, b)).or_insert(r);
            *d = d.min(r);
        }
    }

    /// Reads what [`ContactState::save`] wrote for `n` particles (no model, no list: see
    /// [`ContactState::restore`]). Positions of another count, or a pair of `rest` naming a
    /// particle ≥ n, are a mismatch, not a later out-of-range index.
    pub(crate) fn load(input: &mut &[u8], n: usize) -> Result<Self, SnapshotError> {
        let x_built = Vec::<SVector<T, D>>::load(input)?;
        if !x_built.is_empty() && x_built.len() != n {
            return Err(SnapshotError::Mismatch {
                expected: format!("0 or {n} positions of the contact list"),
                found: x_built.len().to_string(),
            });
        }
        let (builds, ((min_distance, energy), eigenvalue_bound)) =
            <(u64, ((f64, f64), f64))>::load(input)?;
        let rest: BTreeMap<u64, T> = Vec::<(u64, T)>::load(input)?.into_iter().collect();
        if let Some((a, b)) = rest
            .keys()
            .map(|&k| Self::pair(k))
            .find(|&(a, b)| a.max(b) >= n)
        {
            return Err(SnapshotError::Mismatch {
                expected: format!("contact pairs of particles below {n}"),
                found: format!("the pair ({a}, {b})"),
            });
        }
        Ok(Self {
            model: None,
            list: NeighborList::default(),
            x_built,
            built_grid: None,
            builds,
            bonded: PairFlags::default(),
            lost_bonds: Vec::new(),
            min_distance,
            energy,
            eigenvalue_bound,
            rest,
            pair_critical_step: f64::INFINITY,
            scratch: Default::default(),
        })
    }

    /// Takes the evolving part of `saved` (from [`ContactState::load`]), keeps the model the
    /// scene set, and rebuilds the candidate list from the saved positions.
    pub(crate) fn restore(&mut self, saved: Self) {
        (self.x_built, self.builds) = (saved.x_built, saved.builds);
        (self.min_distance, self.energy) = (saved.min_distance, saved.energy);
        self.eigenvalue_bound = saved.eigenvalue_bound;
        self.rest = saved.rest;
        self.rebuild_list();
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSolver<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    /// Switches short-range contact on (or off with `None`).
    pub fn set_contact(&mut self, contact: Option<Contact<T>>) {
        self.contact.model = contact;
        self.contact.pair_critical_step = self.pair_critical_step();
        self.contact.x_built.clear();
        self.refresh_forces();
    }

    /// The contact model, if contact is on.
    pub fn contact(&self) -> Option<Contact<T>> {
        self.contact.model
    }

    /// Smallest distance between two particles not joined by an intact bond, among those within
    /// the contact search radius (m; +∞ if none, or without contact).
    pub fn min_contact_distance(&self) -> f64 {
        self.contact.min_distance
    }

    /// The contact springs' critical step 2/√λ_c (s), λ_c the bound of the module doc over the
    /// unbonded candidate pairs at the last force evaluation; +∞ without such pairs or without
    /// contact. It holds for the next step if no particle moves more than r_c/4 in it
    /// ([`PdSolver::contact_travel_step`]). A driver adds λ_c to the body's own eigenvalue (see
    /// [`combined_critical_step`](crate::combined_critical_step)).
    pub fn contact_critical_step(&self) -> f64 {
        let lam = self.contact.eigenvalue_bound;
        if self.contact.model.is_some() && lam > 0.0 {
            2.0 / lam.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// The longest step in which no particle at its current speed moves more than r_c/4, so
    /// that no pair closes by more than r_c/2, the candidate list's skin (s); +∞ without
    /// contact or at rest.
    pub fn contact_travel_step(&self) -> f64 {
        let Some(c) = self.contact.model else {
            return f64::INFINITY;
        };
        let v2 = self.v[..self.n]
            .par_iter()
            .map(|v| v.norm_squared().to_f64())
            .reduce(|| 0.0, f64::max);
        if v2 > 0.0 {
            0.25 * c.radius.to_f64() / v2.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// The critical step of the stiffest single contact pair, 2/√(2 (c/δ) V/ρ) at the
    /// smallest horizon and density and the largest volume (s; +∞ without contact): a step
    /// within it is stable for a pair that comes into contact without having been counted in
    /// [`PdSolver::contact_critical_step`], so the travel vote is needed only above it.
    pub fn contact_pair_critical_step(&self) -> f64 {
        match self.contact.model {
            Some(_) => self.contact.pair_critical_step,
            None => f64::INFINITY,
        }
    }

    /// [`PdSolver::contact_pair_critical_step`] from the body and the model.
    fn pair_critical_step(&self) -> f64 {
        let Some(c) = self.contact.model else {
            return f64::INFINITY;
        };
        let n = self.n;
        let lo = |v: &[T]| {
            v[..n]
                .iter()
                .map(|x| x.to_f64())
                .fold(f64::INFINITY, f64::min)
        };
        let hi = |v: &[T]| v[..n].iter().map(|x| x.to_f64()).fold(0.0, f64::max);
        let (delta, rho, vol) = (
            lo(&self.body.horizon),
            lo(&self.body.density),
            hi(&self.body.volume),
        );
        let k = self.model.elasticity().bulk().to_f64();
        let c_delta =
            c.stiffness_factor.to_f64() * 18.0 * k / (std::f64::consts::PI * delta.powi(5));
        let lam = 2.0 * c_delta * vol / rho;
        if lam > 0.0 {
            2.0 / lam.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// Neighbour searches the contact stage has made.
    pub fn contact_searches(&self) -> u64 {
        self.contact.builds
    }

    /// Adds the contact force densities to the internal force (after the bond forces).
    pub(crate) fn contact_forces(&mut self) {
        let Some(c) = self.contact.model else {
            self.contact.min_distance = f64::INFINITY;
            self.contact.energy = 0.0;
            self.contact.eigenvalue_bound = 0.0;
            return;
        };
        let n = self.n;
        let (mut x, mut forces, mut stats, mut stiffness) =
            std::mem::take(&mut self.contact.scratch);
        x.clear();
        x.extend(
            self.body.reference[..n]
                .iter()
                .zip(&self.u[..n])
                .map(|(x, u)| x + u),
        );
        let skin = c.radius * T::c(0.5);
        let half_skin = skin * T::c(0.5);
        let mut fast: Vec<u32> = if self.contact.x_built.len() == n {
            (0..n as u32)
                .into_par_iter()
                .filter(|&i| (x[i as usize] - self.contact.x_built[i as usize]).norm() > half_skin)
                .collect()
        } else {
            Vec::new()
        };
        if self.contact.x_built.len() != n || fast.len() * FULL_SEARCH_FRACTION > n {
            self.contact.x_built.clone_from(&x);
            self.contact.rebuild_list();
            self.contact.builds += 1;
            fast.clear();
        }
        let reach = (c.radius + skin).to_f64();
        if !fast.is_empty() && self.contact.built_grid.is_none() {
            let built = &self.contact.x_built;
            self.contact.built_grid = Some(PointGrid::build(
                reach,
                (0..n as u32).map(|i| (i, built[i as usize])),
            ));
        }
        // Marks (made only when there are fast particles).
        let mut is_fast = Vec::new();
        if !fast.is_empty() {
            is_fast = vec![false; n];
            for &i in &fast {
                is_fast[i as usize] = true;
            }
        }
        let fast_at = |i: usize| is_fast.get(i).copied().unwrap_or(false);
        let k = self.model.elasticity().bulk();
        let pi = T::c(std::f64::consts::PI);
        let bonds = &self.bonds;
        let list = &self.contact.list;
        let (vol, horizon) = (&self.body.volume, &self.body.horizon);
        // A family row is sorted ascending (the neighbour search's contract), so whether a
        // and b share an intact bond is a binary search, not a scan of a's ~100 bonds for
        // each of its contact candidates.
        let bond_of = |a: usize, b: usize| {
            let start = bonds.list.offsets()[a];
            let row = &bonds.list.indices()[start..bonds.list.offsets()[a + 1]];
            debug_assert!(row.windows(2).all(|w| w[0] < w[1]));
            row.binary_search(&(b as u32))
                .is_ok_and(|k| bonds.w_own[start + k] > T::zero())
        };
        // A pair is bonded when either end holds the other by an intact bond (the two differ
        // only where horizons differ): one test for both ends, so the pair's contact forces are
        // equal and opposite in both paths below. The second look is made only for pairs the
        // first finds unbonded, which are few.
        let bonded = |a: usize, b: usize| bond_of(a, b) || bond_of(b, a);
        // The list pass looks the pairs up once: bonds only break, so a pair found unbonded
        // stays so, and one found bonded stays so until either end loses a bond.
        let flags = &self.contact.bonded;
        let lost = &self.contact.lost_bonds;
        let lost_any = |a: usize, b: usize| !lost.is_empty() && (lost[a] || lost[b]);
        let offsets = list.offsets();
        // The pair's c/δ: its stiffness along the pair is (c/δ) V_A V_B.
        let spring = |a: usize, b: usize| {
            let delta = T::c(0.5) * (horizon[a] + horizon[b]);
            c.stiffness_factor * T::c(18.0) * k / (pi * delta.powi(5))
        };
        // The pair's force density on a is d s V_b with s = (c/δ) gap / r, gap = r_AB − r and
        // r_AB = r_c unless its bond broke closer (`rest`); its potential is
        // ½ (c/δ) gap² V_A V_B. None beyond r_AB.
        let rest = &self.contact.rest;
        let pair = |a: usize, b: usize, r: T| {
            if r >= c.radius || r <= T::zero() {
                return None;
            }
            let radius = if rest.is_empty() {
                c.radius
            } else {
                rest.get(&ContactState::<T, D>::key(a, b))
                    .copied()
                    .unwrap_or(c.radius)
            };
            if r >= radius {
                return None;
            }
            let c_delta = spring(a, b);
            let gap = radius - r;
            let potential = 0.5 * (c_delta * gap * gap * vol[a] * vol[b]).to_f64();
            Some((c_delta * gap / r, potential))
        };
        // The list's pairs of particles that are not fast.
        forces.resize(n, SVector::zeros());
        stats.clear();
        stats.resize(n, (f64::INFINITY, 0.0));
        stiffness.clear();
        stiffness.resize(n, 0.0);
        forces
            .par_iter_mut()
            .zip(stats.par_iter_mut())
            .zip(stiffness.par_iter_mut())
            .enumerate()
            .for_each(|(a, ((force, stat), stiff))| {
                let mut f = SVector::<T, D>::zeros();
                let (mut r_min, mut energy, mut k_sum) = (f64::INFINITY, 0.0, 0.0);
                for (e, &b) in (offsets[a]..).zip(list.neighbors(a)) {
                    let b = b as usize;
                    if fast_at(a) || fast_at(b) {
                        // Not used now: a flag that may have gone stale is forgotten, as the
                        // marks of lost bonds are cleared after this pass.
                        if lost_any(a, b) {
                            flags.forget(e);
                        }
                        continue;
                    }
                    let joined = match flags.get(e) {
                        PairFlags::UNBONDED => false,
                        PairFlags::BONDED if !lost_any(a, b) => true,
                        _ => {
                            let joined = bonded(a, b);
                            flags.set(e, joined);
                            joined
                        }
                    };
                    if joined {
                        continue;
                    }
                    let d = x[a] - x[b];
                    let r = d.norm();
                    r_min = r_min.min(r.to_f64());
                    // Every unbonded candidate counts for the step: it may be in contact at
                    // the next evaluation.
                    k_sum += (spring(a, b) * vol[b]).to_f64();
                    if let Some((s, potential)) = pair(a, b, r) {
                        f += d * (s * vol[b]);
                        // Half the pair's potential on each end.
                        energy += 0.5 * potential;
                    }
                }
                (*force, *stat, *stiff) = (f, (r_min, energy), k_sum);
            });
        for (fa, f) in self.force[..n].iter_mut().zip(&forces) {
            *fa += f;
        }
        // Every flag that could be stale has been looked up again or forgotten.
        if self.contact.lost_bonds.contains(&true) {
            self.contact.lost_bonds.iter_mut().for_each(|l| *l = false);
        }
        if !fast.is_empty() {
            // Each fast particle's partners: slow ones from the searched positions (they have
            // moved less than half the skin since), fast ones (of higher index, so that each
            // pair comes once) from their current positions.
            let fast_grid = PointGrid::build(reach, fast.iter().map(|&i| (i, x[i as usize])));
            let built_grid = self.contact.built_grid.as_ref().expect("made above");
            let partners: Vec<Vec<(u32, SVector<T, D>, f64)>> = fast
                .par_iter()
                .map(|&f| {
                    let a = f as usize;
                    let mut found = Vec::new();
                    let mut take = |b: u32| {
                        let bu = b as usize;
                        let d = x[a] - x[bu];
                        let r = d.norm();
                        if r.to_f64() < reach && !bonded(a, bu) {
                            found.push((b, d, r.to_f64()));
                        }
                    };
                    built_grid.around(&x[a], |b| {
                        if !fast_at(b as usize) {
                            take(b)
                        }
                    });
                    fast_grid.around(&x[a], |b| {
                        if b > f {
                            take(b)
                        }
                    });
                    found.sort_unstable_by_key(|p| p.0);
                    found
                })
                .collect();
            let mut r_min = f64::INFINITY;
            let mut energy = 0.0;
            for (&f, row) in fast.iter().zip(&partners) {
                let a = f as usize;
                for &(b, d, r) in row {
                    let b = b as usize;
                    r_min = r_min.min(r);
                    let k_pair = spring(a, b);
                    stiffness[a] += (k_pair * vol[b]).to_f64();
                    stiffness[b] += (k_pair * vol[a]).to_f64();
                    if let Some((s, potential)) = pair(a, b, T::c(r)) {
                        self.force[a] += d * (s * vol[b]);
                        self.force[b] -= d * (s * vol[a]);
                        energy += potential;
                    }
                }
            }
            stats.push((r_min, energy));
        }
        self.contact.min_distance = stats.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
        self.contact.energy = stats.iter().map(|s| s.1).sum();
        // λ_c: the Gershgorin row sum 2 Σ_B (c/δ) V_B / ρ_A, largest over the particles.
        let density = &self.body.density;
        self.contact.eigenvalue_bound = stiffness
            .par_iter()
            .zip(&density[..n])
            .map(|(&k, &rho)| 2.0 * k / rho.to_f64())
            .reduce(|| 0.0, f64::max);
        // A pair whose bond broke inside r_c and that has since moved r_c or more apart meets
        // the full r_c from now on, like any pair that never shared a bond: its entry goes.
        // No jump in the potential, which is zero at r ≥ r_c by either contact distance.
        self.contact.rest.retain(|&key, _| {
            let (a, b) = ContactState::<T, D>::pair(key);
            (x[a] - x[b]).norm() < c.radius
        });
        self.contact.scratch = (x, forces, stats, stiffness);
    }
}

/// Per entry of the candidate list: whether its pair shares an intact bond, as last looked
/// up, or unknown. Each entry is written only by the pass over its own row, so relaxed atomics
/// suffice (they make the shared writes safe, not ordered).
#[derive(Debug, Default)]
struct PairFlags(Vec<AtomicU8>);

impl PairFlags {
    const UNKNOWN: u8 = 0;
    const BONDED: u8 = 1;
    const UNBONDED: u8 = 2;

    fn unknown(len: usize) -> Self {
        Self((0..len).map(|_| AtomicU8::new(Self::UNKNOWN)).collect())
    }

    fn get(&self, e: usize) -> u8 {
        self.0
            .get(e)
            .map_or(Self::UNKNOWN, |f| f.load(Ordering::Relaxed))
    }

    fn forget(&self, e: usize) {
        self.store(e, Self::UNKNOWN);
    }

    fn set(&self, e: usize, bonded: bool) {
        self.store(e, if bonded { Self::BONDED } else { Self::UNBONDED });
    }

    fn store(&self, e: usize, flag: u8) {
        if let Some(f) = self.0.get(e) {
            f.store(flag, Ordering::Relaxed);
        }
    }
}

impl Clone for PairFlags {
    fn clone(&self) -> Self {
        Self(
            self.0
                .iter()
                .map(|f| AtomicU8::new(f.load(Ordering::Relaxed)))
                .collect(),
        )
    }
}

/// The list is searched again when more than 1/`FULL_SEARCH_FRACTION` of the particles have
/// moved past half the skin: below it the fast particles' point queries are cheaper than a new
/// search of every particle.
const FULL_SEARCH_FRACTION: usize = 32;

/// Points binned in cubic cells, sorted by (cell, index), for the query "every point in the 3^D
/// cells around p": with cells at least as large as the query radius, a superset of the points
/// within it. Deterministic: the order of a cell's points is their index order.
#[derive(Clone, Debug)]
struct PointGrid<const D: usize> {
    cell: f64,
    entries: Vec<([i64; D], u32)>,
}

impl<const D: usize> PointGrid<D> {
    fn build<T: Real>(cell: f64, points: impl Iterator<Item = (u32, SVector<T, D>)>) -> Self {
        let mut entries: Vec<([i64; D], u32)> =
            points.map(|(i, p)| (Self::key(cell, &p), i)).collect();
        entries.par_sort_unstable();
        Self { cell, entries }
    }

    fn key<T: Real>(cell: f64, p: &SVector<T, D>) -> [i64; D] {
        // Saturating casts: a non-finite position lands in an extreme cell (the guard stops
        // such a run anyway).
        std::array::from_fn(|k| (p[k].to_f64() / cell).floor() as i64)
    }

    /// Calls `visit` for every point in the 3^D cells around `p`; the three cells along the
    /// last axis are one sorted run.
    fn around<T: Real>(&self, p: &SVector<T, D>, mut visit: impl FnMut(u32)) {
        let centre = Self::key(self.cell, p);
        for m in 0..3usize.pow(D as u32 - 1) {
            let mut lo = centre;
            let mut r = m;
            for k in lo.iter_mut().take(D - 1) {
                *k = k.saturating_add((r % 3) as i64 - 1);
                r /= 3;
            }
            let mut hi = lo;
            lo[D - 1] = centre[D - 1].saturating_sub(1);
            hi[D - 1] = centre[D - 1].saturating_add(1);
            let start = self.entries.partition_point(|e| e.0 < lo);
            for e in &self.entries[start..] {
                if e.0 > hi {
                    break;
                }
                visit(e.1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Body, Bonds, Conical, Options};
    use constitutive::LinearElastic;

    type Solver2 = PdSolver<f64, 2, LinearElastic<f64>>;

    /// Particles at `pts`, each a square of side `dx`, ρ 1,800 kg/m³, δ = 3.015 Δ, bonded
    /// where closer than δ, E = 1e8 Pa, ν = 0.25 (K = 6.67e7 Pa), contact at 0.9 Δ with the
    /// given factor.
    fn solver(pts: Vec<SVector<f64, 2>>, dx: f64, stiffness_factor: f64) -> Solver2 {
        let n = pts.len();
        let body = Body::new(pts, vec![dx * dx; n], vec![1800.0; n], vec![3.015 * dx; n]).unwrap();
        let bonds = Bonds::build(&body, &Conical, &mut CellList::new()).unwrap();
        let model = LinearElastic::new(1e8, 0.25).unwrap();
        let mut s = PdSolver::new(body, bonds, model, Options::bare(2)).unwrap();
        s.set_contact(Some(Contact {
            radius: 0.9 * dx,
            stiffness_factor,
        }));
        s
    }

    /// A 4 × 4 block compressed to 0.8 Δ erodes (all its bonds break, J = 0.64 < 0.7): its
    /// neighbours are then inside r_c = 0.9 Δ, and their springs start unloaded at 0.8 Δ
    /// instead of holding ½ (c/δ) (0.1 Δ)² V² each, energy no work supplied. Compressed on to
    /// 0.76 Δ, each of the 24 nearest pairs holds ½ (c/δ) (0.04 Δ)² V². Once apart by more
    /// than r_c (at 0.95 Δ) the pairs meet the full r_c again: back at 0.85 Δ each holds
    /// ½ (c/δ) (0.05 Δ)² V² (with the distance of 0.8 Δ kept, none).
    #[test]
    fn a_pair_that_loses_its_bond_inside_the_contact_distance_starts_unloaded() {
        let dx = 0.01;
        let pts: Vec<SVector<f64, 2>> = (0..16)
            .map(|k| SVector::<f64, 2>::new((k / 4) as f64 * dx, (k % 4) as f64 * dx))
            .collect();
        let mut s = solver(pts, dx, 1.0);
        s.options.damage = Some(crate::Damage {
            critical_stretch: None,
            critical_plastic_strain: None,
            critical_jacobian: Some(0.7),
        });
        let squeeze = |s: &mut Solver2, ratio: f64| {
            for a in 0..16 {
                s.u[a] = s.body.reference[a] * (ratio - 1.0);
                s.grad_u[a] = nalgebra::SMatrix::<f64, 2, 2>::identity() * (ratio - 1.0);
            }
        };
        squeeze(&mut s, 0.8);
        s.break_bonds();
        assert!(!s.bonds.alive.contains(&true), "the block eroded");
        let energy = |s: &mut Solver2| {
            for f in &mut s.force {
                *f = SVector::zeros();
            }
            s.contact_forces();
            let largest = s.force.iter().map(|f| f.norm()).fold(0.0, f64::max);
            (s.contact.energy, largest)
        };
        assert_eq!(
            energy(&mut s),
            (0.0, 0.0),
            "unloaded at the distance the bonds broke"
        );
        squeeze(&mut s, 0.76);
        let k = s.model.elasticity().bulk();
        let c_delta = 18.0 * k / (std::f64::consts::PI * (3.015 * dx).powi(5));
        let expected = 24.0 * 0.5 * c_delta * (0.04 * dx).powi(2) * dx.powi(4);
        let (got, _) = energy(&mut s);
        assert!(
            (got / expected - 1.0).abs() < 1e-9,
            "{got} against {expected}"
        );
        assert_eq!(
            s.contact.rest.len(),
            24,
            "the 24 nearest pairs broke inside r_c"
        );
        squeeze(&mut s, 0.95);
        assert_eq!(energy(&mut s), (0.0, 0.0), "all pairs beyond r_c");
        assert!(s.contact.rest.is_empty(), "{:?}", s.contact.rest);
        squeeze(&mut s, 0.85);
        let expected = 24.0 * 0.5 * c_delta * (0.05 * dx).powi(2) * dx.powi(4);
        let (got, _) = energy(&mut s);
        assert!(
            (got / expected - 1.0).abs() < 1e-9,
            "{got} against {expected}"
        );
    }

    /// A checkpoint's contact state is read for the solver's particle count: a pair of `rest`
    /// naming a particle beyond it (a corrupt file, or another scene's) is a mismatch naming
    /// the pair, not a panic at the next force evaluation.
    #[test]
    fn a_saved_contact_pair_beyond_the_particles_does_not_load() {
        let mut saved = ContactState::<f64, 2>::default();
        saved.rest.insert(ContactState::<f64, 2>::key(5, 1), 0.5);
        let mut bytes = Vec::new();
        saved.save(&mut bytes);
        assert!(ContactState::<f64, 2>::load(&mut bytes.as_slice(), 6).is_ok());
        let err = ContactState::<f64, 2>::load(&mut bytes.as_slice(), 5).unwrap_err();
        assert!(err.to_string().contains("the pair (1, 5)"), "{err}");
    }

    /// Two lone particles in contact are one spring between equal masses: ω² = 2 k/m exactly,
    /// k/m = (c/δ) V/ρ, which is what the Gershgorin bound gives for them.
    #[test]
    fn the_contact_step_of_a_lone_pair_is_its_exact_critical_step() {
        let dx = 0.01;
        // Far apart (beyond δ: no bond), then moved to 0.7 Δ.
        let pts = vec![
            SVector::<f64, 2>::zeros(),
            SVector::<f64, 2>::new(10.0 * dx, 0.0),
        ];
        let mut s = solver(pts, dx, 40.0);
        s.u[1].x = -9.3 * dx;
        assert_eq!(
            s.contact_critical_step(),
            f64::INFINITY,
            "no force pass yet"
        );
        s.refresh_forces();
        let k = s.model.elasticity().bulk();
        let delta = 3.015 * dx;
        let c = 40.0 * 18.0 * k / (std::f64::consts::PI * delta.powi(4));
        let omega2 = 2.0 * c / delta * dx * dx / 1800.0;
        let exact = 2.0 / omega2.sqrt();
        let got = s.contact_critical_step();
        assert!((got / exact - 1.0).abs() < 1e-12, "{got} against {exact}");
        // Out of contact again: no limit.
        s.u[1].x = 0.0;
        s.refresh_forces();
        assert_eq!(s.contact_critical_step(), f64::INFINITY);
        assert_eq!(crate::combined_critical_step(3.0, f64::INFINITY), 3.0);
        assert_eq!(crate::combined_critical_step(3.0, 4.0), 2.4);
    }

    /// Two unbonded blocks pressed into each other with a scatter: the largest eigenvalue of
    /// M⁻¹K_c, K_c the contact forces' Jacobian by central differences, is below the bound the
    /// contact step is made from (the springs' negative stiffness across a pair included).
    #[test]
    fn the_contact_bound_exceeds_the_largest_eigenvalue_of_the_springs() {
        let dx = 0.01;
        let mut pts = Vec::new();
        for x0 in [0.0, 16.0 * dx] {
            for i in 0..6 {
                for j in 0..6 {
                    pts.push(SVector::<f64, 2>::new(
                        x0 + (i as f64 + 0.5) * dx,
                        (j as f64 + 0.5) * dx,
                    ));
                }
            }
        }
        let n = pts.len();
        let mut s = solver(pts, dx, 1.0);
        let jitter = |a: usize, k: usize| {
            let h = (a as u64 * 2654435761 + k as u64 * 40503) % 1000;
            (h as f64 / 1000.0 - 0.5) * 0.2 * dx
        };
        for a in 0..n {
            let shift = if a >= 36 { -10.5 * dx } else { 0.0 };
            s.u[a] = SVector::<f64, 2>::new(shift + jitter(a, 0), jitter(a, 1));
        }
        let forces = |s: &mut Solver2| {
            for f in &mut s.force {
                *f = SVector::zeros();
            }
            s.contact_forces();
            s.force.clone()
        };
        forces(&mut s);
        let bound = s.contact.eigenvalue_bound;
        assert!(bound > 0.0, "the blocks are in contact");
        // K_ij = −∂F_i/∂x_j with F = V f (N), scaled by (m_i m_j)^(−1/2): symmetric, with the
        // eigenvalues of M⁻¹K.
        let h = 1e-7 * dx;
        let m = 1800.0 * dx * dx;
        let mut k = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
        for j in 0..2 * n {
            s.u[j / 2][j % 2] += h;
            let plus = forces(&mut s);
            s.u[j / 2][j % 2] -= 2.0 * h;
            let minus = forces(&mut s);
            s.u[j / 2][j % 2] += h;
            for i in 0..2 * n {
                let df = (plus[i / 2][i % 2] - minus[i / 2][i % 2]) * dx * dx;
                k[(i, j)] = -df / (2.0 * h) / m;
            }
        }
        let asymmetry = (&k - k.transpose()).abs().max();
        assert!(asymmetry <= 1e-5 * k.abs().max(), "{asymmetry}");
        let sym = (&k + k.transpose()) * 0.5;
        let eig = sym.symmetric_eigenvalues();
        let largest = eig.max();
        println!(
            "contact springs: largest eigenvalue {largest:e}, bound {bound:e} (ratio {:.3}), \
             smallest {:e}",
            largest / bound,
            eig.min()
        );
        assert!(
            largest > 0.0 && largest <= bound * (1.0 + 1e-6),
            "{largest} > {bound}"
        );
    }

    /// A lone particle thrown at 60 m/s into a resting bonded block (P-wave speed 258 m/s).
    /// A head-on pair stops a particle only if its potential at r = 0, ½ (c/δ) r_c² V², exceeds
    /// the pair's relative kinetic energy: a barrier of about 370 m/s × √factor here (with
    /// factor 1, about 1.4 P-wave speeds for this 2D lattice at Δ = 1 cm; the 3D lattice's
    /// is 0.152 √f c_p at any Δ, docs/coupling.md). With factor 0.01 (a barrier
    /// of 37 m/s, as Peridigm's factor is for eroded sand at 1,400 m/s in the blast scenes) it
    /// passes the block's first column; with factor 10⁴ and steps within the combined bound
    /// and a travel of at most r_c/4 per step, it is stopped at the face and bounces, the
    /// energy balance held; with the same stiff contact and the body's step alone, the steps are
    /// above the springs' critical step and the balance is lost.
    #[test]
    fn a_stiff_contact_at_its_own_step_stops_a_fast_particle() {
        let dx = 0.01;
        let mut pts = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                pts.push(SVector::<f64, 2>::new(
                    (i as f64 + 0.5) * dx,
                    (j as f64 + 0.5) * dx,
                ));
            }
        }
        // The projectile, 4 Δ from the block's last column (beyond δ: unbonded), level with a
        // row of the block.
        pts.push(SVector::<f64, 2>::new(11.5 * dx, 3.5 * dx));
        let p = pts.len() - 1;
        let run = |factor: f64, with_contact_step: bool| {
            let mut s = solver(pts.clone(), dx, factor);
            let speed = 60.0;
            s.v[p] = SVector::<f64, 2>::new(-speed, 0.0);
            s.refresh_forces();
            let kinetic0 = 0.5 * 1800.0 * dx * dx * speed * speed;
            let (mut x_min, mut r_min) = (f64::INFINITY, f64::INFINITY);
            let (mut e0, mut e_err) = (None, 0.0_f64);
            // Contact from about 0.5 ms on.
            while s.time() < 2e-3 {
                let body = 0.5 * s.conservative_critical_step();
                // As the drivers vote, with a CFL number of 0.5.
                let dt = if with_contact_step {
                    let springs = 0.5
                        * crate::combined_critical_step(
                            s.conservative_critical_step(),
                            s.contact_critical_step(),
                        );
                    if springs > 0.5 * s.contact_pair_critical_step() {
                        springs.min(s.contact_travel_step())
                    } else {
                        springs
                    }
                } else {
                    body
                };
                if s.step(dt).is_err() {
                    // A particle of the block turned inside out: blown up.
                    e_err = f64::INFINITY;
                    break;
                }
                let x = s.body.reference[p].x + s.u[p].x;
                x_min = x_min.min(x);
                r_min = r_min.min(s.min_contact_distance());
                // The balance after the bounce: within contact it swings with the
                // integrator's O((ω Δt)²) shadow-energy error.
                let e = s.energies().balance();
                e_err = (e - *e0.get_or_insert(e)).abs();
                if !x.is_finite() {
                    break;
                }
            }
            (x_min, r_min, e_err / kinetic0, s.v[p].x)
        };
        let (soft_x, soft_r, soft_e, _) = run(0.01, true);
        println!("factor 0.01: deepest x {soft_x:e} m, closest {soft_r:e} m, balance {soft_e:e}");
        assert!(
            soft_x < 7.0 * dx,
            "the soft contact lets it into the block: {soft_x}"
        );
        let (stiff_x, stiff_r, stiff_e, v_end) = run(1e4, true);
        println!(
            "factor 1e4, combined step: deepest x {stiff_x:e} m, closest {stiff_r:e} m, \
             balance {stiff_e:e}, final v {v_end:e} m/s"
        );
        assert!(stiff_x > 8.0 * dx, "stopped at the face: {stiff_x}");
        assert!(stiff_r > 0.45 * dx, "{stiff_r}");
        assert!(v_end > 0.0, "it bounces: {v_end}");
        // The soft run, whose contact is far from its step limit, closes its balance to 1.5 %
        // (the block rings at half its conservative step): the stiff run is held to twice that.
        assert!(
            stiff_e < 2.0 * soft_e.max(1e-3),
            "{stiff_e} against {soft_e}"
        );
        let (_, _, unstable_e, _) = run(1e4, false);
        println!("factor 1e4, the body's step alone: balance {unstable_e:e}");
        assert!(unstable_e.is_nan() || unstable_e > 0.1, "{unstable_e}");
    }

    /// Two unbonded 12 × 12 blocks pressed into each other, a few particles of one thrown far
    /// into the other: the contact forces of the fast-particle path (no new search) equal the
    /// brute-force sum over every unbonded pair closer than r_c, to round-off.
    #[test]
    fn the_fast_particles_path_finds_every_pair_a_full_search_would() {
        let dx = 0.01;
        let mut pts = Vec::new();
        for x0 in [0.0, 16.0 * dx] {
            for i in 0..12 {
                for j in 0..12 {
                    pts.push(SVector::<f64, 2>::new(
                        x0 + (i as f64 + 0.5) * dx,
                        (j as f64 + 0.5) * dx,
                    ));
                }
            }
        }
        let n = pts.len();
        let body = Body::new(pts, vec![dx * dx; n], vec![1800.0; n], vec![3.015 * dx; n]).unwrap();
        let bonds = Bonds::build(&body, &Conical, &mut CellList::new()).unwrap();
        let model = LinearElastic::new(1e8, 0.25).unwrap();
        let mut s = PdSolver::new(body, bonds, model, Options::bare(2)).unwrap();
        let radius = 0.9 * dx;
        s.set_contact(Some(Contact {
            radius,
            stiffness_factor: 1.0,
        }));
        // A deterministic scatter of a fraction of Δ, the second block shifted into the first.
        let jitter = |a: usize, k: usize| {
            let h = (a as u64 * 2654435761 + k as u64 * 40503) % 1000;
            (h as f64 / 1000.0 - 0.5) * 0.06 * dx
        };
        let place = |s: &mut PdSolver<f64, 2, LinearElastic<f64>>, thrown: f64| {
            for a in 0..n {
                let shift = if a >= 144 { -4.35 * dx } else { 0.0 };
                s.u[a] = SVector::<f64, 2>::new(shift + jitter(a, 0), jitter(a, 1));
            }
            // Three particles of the second block thrown 5 Δ into the first (fast).
            for (a, dy) in [(150usize, 0.0), (151, 0.3), (200, -0.2)] {
                s.u[a] += SVector::<f64, 2>::new(-thrown * dx, dy * dx);
            }
        };
        place(&mut s, 0.0);
        for f in &mut s.force {
            *f = SVector::zeros();
        }
        s.contact_forces();
        let searches = s.contact.builds;
        place(&mut s, 5.0);
        for f in &mut s.force {
            *f = SVector::zeros();
        }
        s.contact_forces();
        assert_eq!(
            s.contact.builds, searches,
            "the fast path, not a new search"
        );

        let x: Vec<SVector<f64, 2>> = (0..n).map(|a| s.body.reference[a] + s.u[a]).collect();
        let bonded = |a: usize, b: usize| {
            let (lo, hi) = (s.bonds.list.offsets()[a], s.bonds.list.offsets()[a + 1]);
            s.bonds.list.indices()[lo..hi].contains(&(b as u32))
        };
        let k = s.model.elasticity().bulk();
        let delta = 3.015 * dx;
        let micro = 18.0 * k / (std::f64::consts::PI * delta.powi(4));
        let mut reference = vec![SVector::<f64, 2>::zeros(); n];
        let (mut energy, mut pairs_of_fast) = (0.0, 0);
        for a in 0..n {
            for b in 0..n {
                let d = x[a] - x[b];
                let r = d.norm();
                if a == b || r >= radius || bonded(a, b) {
                    continue;
                }
                let gap = radius - r;
                reference[a] += d * (micro * gap / (delta * r) * dx * dx);
                energy += 0.25 * micro * gap * gap / delta * dx.powi(4);
                pairs_of_fast += [150, 151, 200].contains(&a) as usize;
            }
        }
        assert!(pairs_of_fast >= 3, "the thrown particles are in contact");
        let scale = reference.iter().map(|f| f.norm()).fold(0.0, f64::max);
        for a in 0..n {
            let err = (s.force[a] - reference[a]).norm();
            assert!(
                err <= 1e-12 * scale,
                "particle {a}: {:?} against {:?}",
                s.force[a],
                reference[a]
            );
        }
        assert!(
            (s.contact.energy - energy).abs() <= 1e-12 * energy,
            "{} against {energy}",
            s.contact.energy
        );
    }
}
