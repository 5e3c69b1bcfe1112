//! Boundary conditions and loads (Sec. 5 examples): constraints on velocity components,
//! tractions and body forces with time functions, rigid walls.

use crate::PdError;
use nalgebra::SVector;
use neighbors::Real;

/// A scalar multiplier of time.
#[derive(Clone, Debug, PartialEq)]
pub enum TimeFunction {
    /// 1 for all t.
    Constant,
    /// 0 before `start`, 1 from it on (a step load).
    Step {
        /// Time at which the load is switched on (s).
        start: f64,
    },
    /// A ramp from 0 at t = 0 to 1 at `duration`, then held: with `cosine`,
    /// ½ (1 − cos(π t / duration)) (the smooth, "harmonic" loading of Fig. 2 as PAPER-NOTES
    /// reads it); otherwise linear.
    Ramp {
        /// Rise time (s).
        duration: f64,
        /// Cosine (smooth) rather than linear.
        cosine: bool,
    },
    /// mean + amplitude · sin(2π frequency t + phase).
    Harmonic {
        /// Frequency (Hz).
        frequency: f64,
        /// Amplitude.
        amplitude: f64,
        /// Phase (rad).
        phase: f64,
        /// Mean value.
        mean: f64,
    },
    /// Piecewise-linear interpolation of (time, value) pairs, held constant outside.
    Table {
        /// Strictly increasing times (s).
        times: Vec<f64>,
        /// Values at those times.
        values: Vec<f64>,
    },
}

impl TimeFunction {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), PdError> {
        let bad = |what: &'static str, value: f64, expected: &'static str| {
            Err(PdError::InvalidParameter {
                name: what,
                value,
                expected,
            })
        };
        match self {
            TimeFunction::Constant => Ok(()),
            TimeFunction::Step { start } if !start.is_finite() => {
                bad("step start", *start, "a finite time")
            }
            TimeFunction::Ramp { duration, .. } if !(duration.is_finite() && *duration > 0.0) => {
                bad("ramp duration", *duration, "a finite time > 0")
            }
            TimeFunction::Harmonic {
                frequency,
                amplitude,
                phase,
                mean,
            } if ![frequency, amplitude, phase, mean]
                .iter()
                .all(|v| v.is_finite()) =>
            {
                bad(
                    "harmonic parameters",
                    f64::NAN,
                    "finite frequency, amplitude, phase and mean",
                )
            }
            TimeFunction::Table { times, values } => {
                if times.is_empty() || times.len() != values.len() {
                    return bad(
                        "table length",
                        times.len() as f64,
                        "as many values as times, at least one",
                    );
                }
                if times.windows(2).any(|w| !(w[1] > w[0]))
                    || times.iter().chain(values).any(|v| !v.is_finite())
                {
                    return bad(
                        "table times",
                        f64::NAN,
                        "finite, strictly increasing times and finite values",
                    );
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The multiplier at time t.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            TimeFunction::Constant => 1.0,
            TimeFunction::Step { start } => {
                if t >= *start {
                    1.0
                } else {
                    0.0
                }
            }
            TimeFunction::Ramp { duration, cosine } => {
                let s = (t / duration).clamp(0.0, 1.0);
                if *cosine {
                    0.5 * (1.0 - (core::f64::consts::PI * s).cos())
                } else {
                    s
                }
            }
            TimeFunction::Harmonic {
                frequency,
                amplitude,
                phase,
                mean,
            } => mean + amplitude * (2.0 * core::f64::consts::PI * frequency * t + phase).sin(),
            TimeFunction::Table { times, values } => {
                let k = times.partition_point(|&x| x <= t);
                if k == 0 {
                    values[0]
                } else if k == times.len() {
                    values[k - 1]
                } else {
                    let (t0, t1) = (times[k - 1], times[k]);
                    values[k - 1] + (values[k] - values[k - 1]) * (t - t0) / (t1 - t0)
                }
            }
        }
    }
}

/// Velocity constraints: for each constrained particle, which components are prescribed and
/// to what. A fixed particle has every component at zero velocity; a roller one component;
/// a prescribed velocity any set of components with a time function.
#[derive(Clone, Debug)]
pub struct Constraint<T: Real, const D: usize> {
    /// The particles constrained.
    pub particles: Vec<u32>,
    /// The components constrained (true = prescribed).
    pub components: [bool; D],
    /// The prescribed velocity (for the constrained components) at unit amplitude.
    pub velocity: SVector<T, D>,
    /// Its time function.
    pub time: TimeFunction,
}

impl<T: Real, const D: usize> Constraint<T, D> {
    /// All components held at rest.
    pub fn fixed(particles: Vec<u32>) -> Self {
        Self {
            particles,
            components: [true; D],
            velocity: SVector::zeros(),
            time: TimeFunction::Constant,
        }
    }

    /// A roller: zero velocity normal to a plane whose normal is axis `axis`.
    pub fn roller(particles: Vec<u32>, axis: usize) -> Self {
        let mut components = [false; D];
        components[axis] = true;
        Self {
            particles,
            components,
            velocity: SVector::zeros(),
            time: TimeFunction::Constant,
        }
    }

    /// Every component prescribed to `velocity × time(t)`.
    pub fn velocity(particles: Vec<u32>, velocity: SVector<T, D>, time: TimeFunction) -> Self {
        Self {
            particles,
            components: [true; D],
            velocity,
            time,
        }
    }
}

/// An external load.
#[derive(Clone, Debug)]
pub enum Load<T: Real, const D: usize> {
    /// Forces on particles (e.g. a pressure times each loaded particle's surface area along the
    /// reference outward normal, with the sign of the load): particle `particles[k]` receives
    /// `amplitude × time(t) × force[k]` (N).
    Traction {
        /// Loaded particles.
        particles: Vec<u32>,
        /// Force per particle at unit amplitude (N per unit of `amplitude`).
        force: Vec<SVector<T, D>>,
        /// Amplitude (e.g. the pressure in Pa when `force` holds areas times normals).
        amplitude: T,
        /// Time function.
        time: TimeFunction,
    },
    /// A body force per unit mass (e.g. gravity) on every particle.
    BodyForce {
        /// Acceleration (m/s²) at unit amplitude.
        acceleration: SVector<T, D>,
        /// Time function.
        time: TimeFunction,
    },
}

/// A rigid plane wall the particles cannot cross: {x : (x − point)·normal ≥ 0} is free space.
/// A particle found behind it is put back on it and loses its normal velocity (a perfectly
/// plastic impact; the kinetic energy removed is recorded as wall dissipation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidWall<T: Real, const D: usize> {
    /// A point on the wall.
    pub point: SVector<T, D>,
    /// Unit normal pointing into the free side.
    pub normal: SVector<T, D>,
}

/// A rigid cylindrical wall the particles inside cannot cross (a barrel): free space is
/// {x : |x_⊥| ≤ radius}, x_⊥ the part of x − centre normal to the unit `axis` (3D), or
/// x − centre itself with a zero axis (a circle in 2D). A particle found outside is put back on
/// it and loses its outward normal velocity, as at a [`RigidWall`]. With a `length`, the wall
/// spans 0 ≤ (x − centre)·axis ≤ length only (a barrel's rim: what flies out over it is free).
/// A particle that flew out over the rim and falls back below it outside the radius is put
/// back inside like any other (the wall has no outer face); a blast's first milliseconds do
/// not meet this, a run long enough for ejecta to fall back would.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidCylinder<T: Real, const D: usize> {
    /// A point on the axis.
    pub centre: SVector<T, D>,
    /// Unit axis, or zero for a circle.
    pub axis: SVector<T, D>,
    /// Radius (m).
    pub radius: T,
    /// Axial extent from `centre` along `axis` (m); `None`: infinite.
    pub length: Option<T>,
}

impl<T: Real, const D: usize> RigidCylinder<T, D> {
    /// The gap to the wall (negative outside) and the unit normal into the free side at `x`;
    /// `None` on the axis itself (no direction, and never outside) and beyond the wall's
    /// axial extent.
    pub(crate) fn gap(&self, x: &SVector<T, D>) -> Option<(T, SVector<T, D>)> {
        let d = x - self.centre;
        let along = d.dot(&self.axis);
        if let Some(l) = self.length
            && (along < T::zero() || along > l)
        {
            return None;
        }
        let radial = d - self.axis * along;
        let r = radial.norm();
        (r > T::zero()).then(|| (self.radius - r, -radial / r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_barrel_of_finite_length_holds_only_within_its_rim() {
        use nalgebra::Vector3;
        let barrel = RigidCylinder::<f64, 3> {
            centre: SVector::zeros(),
            axis: Vector3::new(0.0, 0.0, 1.0),
            radius: 1.0,
            length: Some(2.0),
        };
        let (gap, n) = barrel.gap(&Vector3::new(1.5, 0.0, 1.0)).unwrap();
        assert_eq!(gap, -0.5);
        assert_eq!(n, Vector3::new(-1.0, 0.0, 0.0));
        assert!(barrel.gap(&Vector3::new(1.5, 0.0, 2.5)).is_none());
        assert!(barrel.gap(&Vector3::new(1.5, 0.0, -0.5)).is_none());
        let infinite = RigidCylinder {
            length: None,
            ..barrel
        };
        assert_eq!(infinite.gap(&Vector3::new(1.5, 0.0, 2.5)).unwrap().0, -0.5);
    }

    #[test]
    fn time_functions() {
        assert_eq!(TimeFunction::Step { start: 1.0 }.at(0.5), 0.0);
        assert_eq!(TimeFunction::Step { start: 1.0 }.at(1.0), 1.0);
        let r = TimeFunction::Ramp {
            duration: 2.0,
            cosine: true,
        };
        assert_eq!(r.at(-1.0), 0.0);
        assert!((r.at(1.0) - 0.5).abs() < 1e-15);
        assert_eq!(r.at(3.0), 1.0);
        let t = TimeFunction::Table {
            times: vec![0.0, 1.0, 3.0],
            values: vec![0.0, 2.0, 0.0],
        };
        assert!(t.validate().is_ok());
        assert_eq!(t.at(0.5), 1.0);
        assert_eq!(t.at(2.0), 1.0);
        assert_eq!(t.at(9.0), 0.0);
        assert!(
            TimeFunction::Table {
                times: vec![1.0, 1.0],
                values: vec![0.0, 0.0]
            }
            .validate()
            .is_err()
        );
        let bad = TimeFunction::Ramp {
            duration: 0.0,
            cosine: false,
        };
        assert!(bad.validate().is_err());
        assert_eq!(
            TimeFunction::Ramp {
                duration: 2.0,
                cosine: false
            }
            .at(0.5),
            0.25
        );
    }
}
