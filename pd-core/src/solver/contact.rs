//! Short-range contact (after Peridigm's short-range force): particles closer than a contact
//! radius r_c that are not joined by an intact bond — fragments after bonds broke, separate
//! bodies — repel with the force density
//!
//! f_A = Σ_B c (r_c − |x_A − x_B|)/δ_A · (x_A − x_B)/|x_A − x_B| · V_B,
//!
//! c the bond-based micromodulus 18 K/(π δ⁴) times a factor. It derives from the pair potential
//! ½ (c/δ) (r_c − r)² V_A V_B (δ the pair's mean horizon), so it conserves energy, which the
//! budget tracks ([`Energies::contact`](super::Energies)); the pair forces are antisymmetric, so
//! linear momentum is conserved. Candidates come from a cell list over the current positions
//! within r_c plus a skin of r_c/2, rebuilt when a particle has moved a quarter of r_c since the
//! last build. The stable-step estimate does not include the contact springs (with the default
//! factor they are about as stiff as one bond of the body).

use super::PdSolver;
use constitutive::ConstitutiveModel;
use nalgebra::SVector;
use neighbors::snapshot::{Snapshot, SnapshotError};
use neighbors::{CellList, Dim, DimOps, NeighborList, NeighborSearch, Radius, Real, SearchMode};
use rayon::prelude::*;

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
    pub(crate) builds: u64,
    /// Smallest distance of a non-bonded pair within the search radius at the last force
    /// evaluation (m); +∞ if there is none.
    pub(crate) min_distance: f64,
    /// The contact potential at the last force evaluation (J).
    pub(crate) energy: f64,
}

impl<T: Real, const D: usize> ContactState<T, D>
where
    Dim<D>: DimOps<D>,
{
    /// The candidate list of the positions `x_built` (radius plus half of it as a skin), the
    /// same list for the same positions: a restored checkpoint rebuilds it from `x_built`.
    pub(crate) fn rebuild_list(&mut self) {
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
    }

    /// Appends what evolves (the positions of the last candidate search, the search count,
    /// the last evaluation's smallest distance and potential).
    pub(crate) fn save(&self, out: &mut Vec<u8>) {
        self.x_built.save(out);
        (self.builds, (self.min_distance, self.energy)).save(out);
    }

    /// Reads what [`ContactState::save`] wrote (no model, no list: see
    /// [`ContactState::restore`]).
    pub(crate) fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        let x_built = Vec::<SVector<T, D>>::load(input)?;
        let (builds, (min_distance, energy)) = <(u64, (f64, f64))>::load(input)?;
        Ok(Self {
            model: None,
            list: NeighborList::default(),
            x_built,
            builds,
            min_distance,
            energy,
        })
    }

    /// Takes the evolving part of `saved` (from [`ContactState::load`]), keeps the model the
    /// scene set, and rebuilds the candidate list from the saved positions.
    pub(crate) fn restore(&mut self, saved: Self) {
        (self.x_built, self.builds) = (saved.x_built, saved.builds);
        (self.min_distance, self.energy) = (saved.min_distance, saved.energy);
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

    /// Neighbour searches the contact stage has made.
    pub fn contact_searches(&self) -> u64 {
        self.contact.builds
    }

    /// Adds the contact force densities to the internal force (after the bond forces).
    pub(crate) fn contact_forces(&mut self) {
        let Some(c) = self.contact.model else {
            self.contact.min_distance = f64::INFINITY;
            self.contact.energy = 0.0;
            return;
        };
        let n = self.n;
        let x: Vec<SVector<T, D>> = self.body.reference[..n]
            .iter()
            .zip(&self.u[..n])
            .map(|(x, u)| x + u)
            .collect();
        let skin = c.radius * T::c(0.5);
        let stale = self.contact.x_built.len() != n
            || x.par_iter()
                .zip(self.contact.x_built.par_iter())
                .any(|(a, b)| (a - b).norm() > skin * T::c(0.5));
        if stale {
            self.contact.x_built = x.clone();
            self.contact.rebuild_list();
            self.contact.builds += 1;
        }
        let k = self.model.elasticity().bulk();
        let pi = T::c(std::f64::consts::PI);
        let bonds = &self.bonds;
        let list = &self.contact.list;
        let (vol, horizon) = (&self.body.volume, &self.body.horizon);
        // A family row is sorted ascending (the neighbour search's contract), so whether a
        // and b share an intact bond is a binary search, not a scan of a's ~100 bonds for
        // each of its contact candidates.
        let bonded = |a: usize, b: usize| {
            let start = bonds.list.offsets()[a];
            let row = &bonds.list.indices()[start..bonds.list.offsets()[a + 1]];
            debug_assert!(row.windows(2).all(|w| w[0] < w[1]));
            row.binary_search(&(b as u32))
                .is_ok_and(|k| bonds.w_own[start + k] > T::zero())
        };
        let (forces, stats): (Vec<SVector<T, D>>, Vec<(f64, f64)>) = (0..n)
            .into_par_iter()
            .map(|a| {
                let mut f = SVector::<T, D>::zeros();
                let (mut r_min, mut energy) = (f64::INFINITY, 0.0);
                for &b in list.neighbors(a) {
                    let b = b as usize;
                    if bonded(a, b) {
                        continue;
                    }
                    let d = x[a] - x[b];
                    let r = d.norm();
                    r_min = r_min.min(r.to_f64());
                    if r >= c.radius || r <= T::zero() {
                        continue;
                    }
                    let delta = T::c(0.5) * (horizon[a] + horizon[b]);
                    let micro = c.stiffness_factor * T::c(18.0) * k / (pi * delta.powi(4));
                    let gap = c.radius - r;
                    f += d * (micro * gap / (delta * r) * vol[b]);
                    // Half the pair's potential, ½ (c/δ) gap² V_A V_B, on each end.
                    energy += 0.25 * (micro * gap * gap / delta * vol[a] * vol[b]).to_f64();
                }
                (f, (r_min, energy))
            })
            .unzip();
        for (fa, f) in self.force[..n].iter_mut().zip(&forces) {
            *fa += f;
        }
        self.contact.min_distance = stats.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
        self.contact.energy = stats.iter().map(|s| s.1).sum();
    }
}
