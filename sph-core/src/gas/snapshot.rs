//! Checkpoint and restart of the gas solver. Saved exactly: the particles, the rates and the
//! half-step values of the kick–drift–kick scheme, pressures and sound speeds, the correction
//! inverses and fallback flags, the burn fractions, the step controller's memory (time, step,
//! last and first Δt) and the positions and smoothing lengths at the last list build. The
//! neighbour list and ghosts are not saved: they are rebuilt from the saved build positions,
//! which gives the same rows, so a restored solver continues bitwise identically.

use super::{GasSolver, Rate};
use crate::{EquationOfState, Kernel, SphError};
use neighbors::snapshot::{Snapshot, SnapshotError, expect_len, expect_tag, tag};
use neighbors::{Dim, DimOps, Real};

impl<T: Real, const D: usize> Snapshot for Rate<T, D> {
    fn save(&self, out: &mut Vec<u8>) {
        self.drho.save(out);
        self.acc.save(out);
        self.de.save(out);
        self.mu.save(out);
        self.rho_floor.save(out);
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        Ok(Self {
            drho: T::load(input)?,
            acc: Snapshot::load(input)?,
            de: T::load(input)?,
            mu: T::load(input)?,
            rho_floor: T::load(input)?,
        })
    }
}

fn same<S: Snapshot>(input: &mut &[u8], what: &str, len: usize) -> Result<Vec<S>, SnapshotError> {
    let v = Vec::<S>::load(input)?;
    if v.len() != len {
        return Err(SnapshotError::Mismatch {
            expected: format!("{len} values of {what}"),
            found: v.len().to_string(),
        });
    }
    Ok(v)
}

impl<T: Real, const D: usize, K: Kernel<T, D>, E: EquationOfState<T>> GasSolver<T, D, K, E>
where
    Dim<D>: DimOps<D>,
{
    fn section(&self) -> String {
        // v2: the rates carry the density floor.
        format!("sph-gas v2 {} {D}D", T::NAME)
    }

    /// Appends the evolving state to `out` (see the module documentation).
    pub fn save_state(&self, out: &mut Vec<u8>) {
        tag(out, &self.section());
        let s = &self.state;
        s.len().save(out);
        (self.time, self.step).save(out);
        (self.dt, self.dt_first).save(out);
        self.rebuilds.save(out);
        s.x.save(out);
        s.v.save(out);
        s.m.save(out);
        s.rho.save(out);
        s.e.save(out);
        s.h.save(out);
        self.p.save(out);
        self.c.save(out);
        self.rates.save(out);
        self.v_half.save(out);
        self.rho_half.save(out);
        self.e_half.save(out);
        self.m_inv.save(out);
        self.fallback.save(out);
        self.x_built.save(out);
        self.h_built.save(out);
        self.burn.as_ref().map(|b| b.fraction.clone()).save(out);
    }

    /// Restores a state written by [`GasSolver::save_state`] for the same scene, advancing
    /// `input` past it, and rebuilds the neighbour list as it was.
    pub fn restore_state(&mut self, input: &mut &[u8]) -> Result<(), SphError> {
        let err = |e: SnapshotError| SphError::Snapshot(e);
        let n = self.state.len();
        expect_tag(input, &self.section()).map_err(err)?;
        expect_len(input, "gas particles", n).map_err(err)?;
        let (time, step) = <(f64, u64)>::load(input).map_err(err)?;
        let (dt, dt_first) = <(f64, f64)>::load(input).map_err(err)?;
        let rebuilds = u64::load(input).map_err(err)?;
        let x = same(input, "positions", n).map_err(err)?;
        let v = same(input, "velocities", n).map_err(err)?;
        let m = same(input, "masses", n).map_err(err)?;
        let rho = same(input, "densities", n).map_err(err)?;
        let e = same(input, "energies", n).map_err(err)?;
        let h = same(input, "smoothing lengths", n).map_err(err)?;
        let p = same(input, "pressures", n).map_err(err)?;
        let c = same(input, "sound speeds", n).map_err(err)?;
        let rates = same(input, "rates", n).map_err(err)?;
        let v_half = same(input, "half-step velocities", n).map_err(err)?;
        let rho_half = same(input, "half-step densities", n).map_err(err)?;
        let e_half = same(input, "half-step energies", n).map_err(err)?;
        let m_inv = same(input, "correction inverses", n).map_err(err)?;
        let fallback = same(input, "fallback flags", n).map_err(err)?;
        let x_built = same(input, "build positions", n).map_err(err)?;
        let h_built = same(input, "build smoothing lengths", n).map_err(err)?;
        let fraction = Option::<Vec<T>>::load(input).map_err(err)?;
        if fraction.is_some() != self.burn.is_some() {
            return Err(err(SnapshotError::Mismatch {
                expected: format!(
                    "a gas {} a programmed burn",
                    if self.burn.is_some() {
                        "with"
                    } else {
                        "without"
                    }
                ),
                found: "the other".into(),
            }));
        }
        // Rebuild the list from the build positions, then put the current state back.
        self.state.x = x_built;
        self.state.h = h_built;
        self.needs_rebuild = true;
        self.rebuild()?;
        self.state.x = x;
        self.state.h = h;
        (self.state.v, self.state.m, self.state.rho, self.state.e) = (v, m, rho, e);
        (self.p, self.c, self.rates) = (p, c, rates);
        (self.v_half, self.rho_half, self.e_half) = (v_half, rho_half, e_half);
        (self.m_inv, self.fallback) = (m_inv, fallback);
        if let (Some(b), Some(f)) = (&mut self.burn, fraction) {
            if f.len() != n {
                return Err(err(SnapshotError::Mismatch {
                    expected: format!("{n} burn fractions"),
                    found: f.len().to_string(),
                }));
            }
            b.fraction = f;
        }
        (self.time, self.step, self.dt, self.dt_first, self.rebuilds) =
            (time, step, dt, dt_first, rebuilds);
        Ok(())
    }
}
