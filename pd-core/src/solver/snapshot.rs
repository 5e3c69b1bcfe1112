//! Checkpoint and restart of the explicit solver: everything that evolves (kinematics, material
//! states, forces, loads at the last step, energies, bond weights and shape tensors, which
//! change as bonds break) is saved exactly; what a scene fixes (reference body, model, options,
//! constraints, loads, walls) is rebuilt from the scene and not saved. A restored solver
//! continues bitwise identically to one that never stopped.

use super::contact::ContactState;
use super::{Energies, PdSolver};
use crate::PdError;
use constitutive::ConstitutiveModel;
use nalgebra::SVector;
use neighbors::snapshot::{Snapshot, SnapshotError, expect_len, expect_tag, tag};
use neighbors::{Dim, DimOps, Real};

impl Snapshot for Energies {
    fn save(&self, out: &mut Vec<u8>) {
        for v in self.fields() {
            v.save(out);
        }
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        let mut v = [0.0; 11];
        for x in &mut v {
            *x = f64::load(input)?;
        }
        Ok(Self {
            kinetic: v[0],
            internal_work: v[1],
            plastic_dissipation: v[2],
            stabilization: v[3],
            viscous_dissipation: v[4],
            wall_dissipation: v[5],
            damping_dissipation: v[6],
            external_work: v[7],
            constraint_work: v[8],
            coupling_work: v[9],
            contact: v[10],
        })
    }
}

impl Energies {
    fn fields(&self) -> [f64; 11] {
        [
            self.kinetic,
            self.internal_work,
            self.plastic_dissipation,
            self.stabilization,
            self.viscous_dissipation,
            self.wall_dissipation,
            self.damping_dissipation,
            self.external_work,
            self.constraint_work,
            self.coupling_work,
            self.contact,
        ]
    }
}

impl<T: Real, const D: usize, M: ConstitutiveModel<T, D>> PdSolver<T, D, M>
where
    Dim<D>: DimOps<D>,
{
    fn section(&self) -> String {
        // v2: the coupling forces and the contact stage's state are part of it; v3: the
        // hourglass forces of Littlewood's stabilisation; v4: the contact's eigenvalue bound;
        // v5: the contact distances of pairs whose bond broke inside it; v6: Drucker–Prager
        // states carry their volumetric strain and compaction.
        format!("pd-solver v6 {} {D}D {}", T::NAME, self.model.name())
    }

    /// Appends the evolving state to `out` (see the module documentation).
    pub fn save_state(&self, out: &mut Vec<u8>) {
        tag(out, &self.section());
        self.n.save(out);
        self.bonds.extended_len().save(out);
        self.bonds.list.indices().len().save(out);
        self.time.save(out);
        self.steps.save(out);
        self.u.save(out);
        self.v.save(out);
        self.a.save(out);
        self.grad_u.save(out);
        self.states.save(out);
        self.pk.save(out);
        self.rho.save(out);
        self.force.save(out);
        self.body_force.save(out);
        self.reaction.save(out);
        self.body_force_old.save(out);
        self.reaction_old.save(out);
        self.energies.save(out);
        self.bonds.w_own.save(out);
        self.bonds.w_other.save(out);
        self.bonds.alive.save(out);
        self.shape.k_inv.save(out);
        self.shape.trace.save(out);
        self.shape.inv_trace.save(out);
        self.shape.moment.save(out);
        self.shape.supported.save(out);
        self.coupling_force.save(out);
        self.coupling_force_old.save(out);
        self.contact.save(out);
        // (The previous step's hourglass force is copied from it when a step begins.)
        self.hourglass_force.save(out);
    }

    /// Restores a state written by [`PdSolver::save_state`] for the same scene (same particles,
    /// bonds, precision, dimension and model), advancing `input` past it.
    pub fn restore_state(&mut self, input: &mut &[u8]) -> Result<(), PdError> {
        let section = self.section();
        let err = |e: SnapshotError| PdError::Snapshot(e);
        expect_tag(input, &section).map_err(err)?;
        expect_len(input, "particles", self.n).map_err(err)?;
        expect_len(input, "particles and images", self.bonds.extended_len()).map_err(err)?;
        expect_len(input, "bond entries", self.bonds.list.indices().len()).map_err(err)?;
        fn same<S: Snapshot>(
            input: &mut &[u8],
            what: &str,
            len: usize,
        ) -> Result<Vec<S>, SnapshotError> {
            let v = Vec::<S>::load(input)?;
            if v.len() != len {
                return Err(SnapshotError::Mismatch {
                    expected: format!("{len} values of {what}"),
                    found: v.len().to_string(),
                });
            }
            Ok(v)
        }
        let time = f64::load(input).map_err(err)?;
        let steps = u64::load(input).map_err(err)?;
        let u = same(input, "u", self.u.len()).map_err(err)?;
        let v = same(input, "v", self.v.len()).map_err(err)?;
        let a = same(input, "a", self.a.len()).map_err(err)?;
        let grad_u = same(input, "∇u", self.grad_u.len()).map_err(err)?;
        let states = same(input, "material states", self.states.len()).map_err(err)?;
        let pk = same(input, "P K⁻¹", self.pk.len()).map_err(err)?;
        let rho = same(input, "ρ", self.rho.len()).map_err(err)?;
        let force = same(input, "forces", self.force.len()).map_err(err)?;
        let body_force = same(input, "b", self.body_force.len()).map_err(err)?;
        let reaction = same(input, "reactions", self.reaction.len()).map_err(err)?;
        let body_force_old = same(input, "b (old)", self.body_force_old.len()).map_err(err)?;
        let reaction_old = same(input, "reactions (old)", self.reaction_old.len()).map_err(err)?;
        let energies = Energies::load(input).map_err(err)?;
        let w_own = same(input, "bond weights", self.bonds.w_own.len()).map_err(err)?;
        let w_other = Option::<Vec<T>>::load(input).map_err(err)?;
        if w_other.as_ref().map(Vec::len) != self.bonds.w_other.as_ref().map(Vec::len) {
            return Err(err(SnapshotError::Mismatch {
                expected: "the same variable-horizon weights".into(),
                found: "another layout".into(),
            }));
        }
        let alive = same(input, "bond states", self.bonds.alive.len()).map_err(err)?;
        let k_inv = same(input, "K⁻¹", self.shape.k_inv.len()).map_err(err)?;
        let trace = same(input, "tr K", self.shape.trace.len()).map_err(err)?;
        let inv_trace = same(input, "1/tr K", self.shape.inv_trace.len()).map_err(err)?;
        let moment = same(input, "moments", self.shape.moment.len()).map_err(err)?;
        let supported = same(input, "support flags", self.shape.supported.len()).map_err(err)?;
        // Empty when uncoupled, one per particle once a coupled solver has added forces.
        let coupling_force = Vec::<SVector<T, D>>::load(input).map_err(err)?;
        let coupling_force_old = Vec::<SVector<T, D>>::load(input).map_err(err)?;
        for (v, what) in [
            (&coupling_force, "coupling forces"),
            (&coupling_force_old, "coupling forces (old)"),
        ] {
            if !v.is_empty() && v.len() != self.n {
                return Err(err(SnapshotError::Mismatch {
                    expected: format!("0 or {} values of {what}", self.n),
                    found: v.len().to_string(),
                }));
            }
        }
        let contact = ContactState::load(input, self.n).map_err(err)?;
        let hourglass_force = same(input, "hourglass forces", self.hourglass_force.len());
        let hourglass_force = hourglass_force.map_err(err)?;
        // Everything read: commit.
        (self.time, self.steps) = (time, steps);
        (self.u, self.v, self.a, self.grad_u, self.states) = (u, v, a, grad_u, states);
        (self.pk, self.rho, self.force) = (pk, rho, force);
        (self.body_force, self.reaction) = (body_force, reaction);
        (self.body_force_old, self.reaction_old) = (body_force_old, reaction_old);
        self.energies = energies;
        (self.bonds.w_own, self.bonds.w_other, self.bonds.alive) = (w_own, w_other, alive);
        self.shape.k_inv = k_inv;
        self.shape.trace = trace;
        self.shape.inv_trace = inv_trace;
        self.shape.moment = moment;
        self.shape.supported = supported;
        (self.coupling_force, self.coupling_force_old) = (coupling_force, coupling_force_old);
        self.contact.restore(contact);
        self.hourglass_force = hourglass_force;
        // Sound speeds are not saved: they follow from the states.
        self.update_sound_speeds();
        Ok(())
    }
}
