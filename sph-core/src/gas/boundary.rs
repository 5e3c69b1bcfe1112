//! Boundaries of the gas: free surfaces, reflecting (mirror) walls and periodic axes, all
//! realised by *ghost particles* that copy a real particle's state through an isometry.
//!
//! A ghost of real particle `src` sits at `s ⊙ x_src + t`, moves with `s ⊙ v_src`, and carries
//! the correction tensor `S M_src S` (S = diag(s)), with `s ∈ {±1}^D`: the identity and a shift
//! `t` for a periodic image, a sign flip of the wall's axis for a mirror image across a wall
//! (free slip: the normal velocity is reversed, the tangential kept). Ghosts are generated at
//! each neighbour rebuild for every particle (or earlier ghost, so that corners of two periodic
//! axes are covered) within the ghost band — the largest neighbour-list radius — of a
//! boundary, and they keep their source and transform until the next rebuild.

use crate::SphError;
use nalgebra::{SMatrix, SVector};
use neighbors::Real;

/// The boundary of one axis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Boundary {
    /// No boundary: the gas expands freely (into vacuum).
    #[default]
    Free,
    /// Reflecting (mirror, free-slip) walls at `lo` and/or `hi`.
    Wall {
        /// Lower wall position, if any.
        lo: Option<f64>,
        /// Upper wall position, if any.
        hi: Option<f64>,
    },
    /// Periodic in `[lo, hi)`.
    Periodic {
        /// Lower end of the period.
        lo: f64,
        /// Upper end of the period.
        hi: f64,
    },
}

impl Boundary {
    /// Walls at both ends.
    pub fn walls(lo: f64, hi: f64) -> Self {
        Boundary::Wall {
            lo: Some(lo),
            hi: Some(hi),
        }
    }

    pub(crate) fn validate(&self, axis: usize) -> Result<(), SphError> {
        let bad = |detail: String| {
            Err(SphError::InvalidConfig {
                what: "boundaries",
                detail,
            })
        };
        match *self {
            Boundary::Free => Ok(()),
            Boundary::Wall { lo, hi } => {
                for w in [lo, hi].into_iter().flatten() {
                    if !w.is_finite() {
                        return bad(format!(
                            "wall of axis {axis} at {w}; expected a finite position"
                        ));
                    }
                }
                if let (Some(a), Some(b)) = (lo, hi)
                    && a >= b
                {
                    return bad(format!(
                        "walls of axis {axis} at {a} and {b}; expected lo < hi"
                    ));
                }
                Ok(())
            }
            Boundary::Periodic { lo, hi } => {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return bad(format!(
                        "periodic axis {axis} from {lo} to {hi}; expected finite lo < hi"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// The ghost particles of the current neighbour list.
#[derive(Clone, Debug, Default)]
pub(crate) struct Ghosts<T: Real, const D: usize> {
    /// The real particle each ghost copies.
    pub src: Vec<u32>,
    /// Sign of each component (±1).
    pub sign: Vec<SVector<T, D>>,
    /// Offset.
    pub shift: Vec<SVector<T, D>>,
}

impl<T: Real, const D: usize> Ghosts<T, D> {
    pub fn len(&self) -> usize {
        self.src.len()
    }

    /// Position of ghost `g` given the real positions.
    #[inline(always)]
    pub fn position(&self, g: usize, x: &[SVector<T, D>]) -> SVector<T, D> {
        x[self.src[g] as usize].component_mul(&self.sign[g]) + self.shift[g]
    }

    /// A vector (velocity) seen through ghost `g`'s transform.
    #[inline(always)]
    pub fn vector(&self, g: usize, v: &SVector<T, D>) -> SVector<T, D> {
        v.component_mul(&self.sign[g])
    }

    /// A tensor (M⁻¹, p M⁻¹) seen through ghost `g`'s transform: S A S.
    #[inline(always)]
    pub fn tensor(&self, g: usize, a: &SMatrix<T, D, D>) -> SMatrix<T, D, D> {
        let s = &self.sign[g];
        SMatrix::<T, D, D>::from_fn(|i, j| a[(i, j)] * s[i] * s[j])
    }

    /// Rebuilds the ghosts of `x` for a ghost band of width `band`.
    pub fn build(
        &mut self,
        x: &[SVector<T, D>],
        boundaries: &[Boundary],
        band: f64,
    ) -> Result<(), SphError> {
        self.src.clear();
        self.sign.clear();
        self.shift.clear();
        let n = x.len();
        for (k, b) in boundaries.iter().enumerate() {
            let existing = self.len();
            // Candidates: every real particle, then every ghost made for earlier axes.
            for c in 0..n + existing {
                let (src, sign, shift) = if c < n {
                    (
                        c as u32,
                        SVector::<T, D>::repeat(T::one()),
                        SVector::<T, D>::zeros(),
                    )
                } else {
                    let g = c - n;
                    (self.src[g], self.sign[g], self.shift[g])
                };
                let pos = x[src as usize].component_mul(&sign) + shift;
                let pk = pos[k].to_f64();
                match *b {
                    Boundary::Free => {}
                    Boundary::Periodic { lo, hi } => {
                        let l = hi - lo;
                        if 2.0 * band >= l {
                            return Err(SphError::InvalidConfig {
                                what: "boundaries",
                                detail: format!(
                                    "periodic axis {k} is {l} long but the neighbour band is \
                                     {band}; expected a period longer than two neighbour radii"
                                ),
                            });
                        }
                        if pk < lo + band {
                            let mut t = shift;
                            t[k] += T::c(l);
                            self.push(src, sign, t);
                        }
                        if pk >= hi - band {
                            let mut t = shift;
                            t[k] -= T::c(l);
                            self.push(src, sign, t);
                        }
                    }
                    Boundary::Wall { lo, hi } => {
                        // Mirror across the plane x_k = w: x'_k = 2w − x_k.
                        for w in [lo.filter(|&w| pk < w + band), hi.filter(|&w| pk > w - band)]
                            .into_iter()
                            .flatten()
                        {
                            let mut s = sign;
                            let mut t = shift;
                            s[k] = -s[k];
                            t[k] = T::c(2.0 * w) - t[k];
                            self.push(src, s, t);
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn push(&mut self, src: u32, sign: SVector<T, D>, shift: SVector<T, D>) {
        self.src.push(src);
        self.sign.push(sign);
        self.shift.push(shift);
    }
}

/// Wraps positions of periodic axes into `[lo, hi)` and reflects particles that crossed a wall
/// (position mirrored, normal velocity reversed). Returns whether a periodic wrap happened.
pub(crate) fn enforce<T: Real, const D: usize>(
    x: &mut [SVector<T, D>],
    v: &mut [SVector<T, D>],
    v_half: &mut [SVector<T, D>],
    boundaries: &[Boundary],
    wrap: bool,
) -> bool {
    let mut wrapped = false;
    for (k, b) in boundaries.iter().enumerate() {
        match *b {
            Boundary::Free => {}
            Boundary::Periodic { lo, hi } => {
                if wrap {
                    let (lo_t, hi_t, l) = (T::c(lo), T::c(hi), T::c(hi - lo));
                    for p in x.iter_mut() {
                        if p[k] < lo_t {
                            p[k] += l;
                            wrapped = true;
                        } else if p[k] >= hi_t {
                            p[k] -= l;
                            wrapped = true;
                        }
                    }
                }
            }
            Boundary::Wall { lo, hi } => {
                for ((p, u), uh) in x.iter_mut().zip(v.iter_mut()).zip(v_half.iter_mut()) {
                    if let Some(w) = lo
                        && p[k] < T::c(w)
                    {
                        p[k] = T::c(2.0 * w) - p[k];
                        u[k] = u[k].abs();
                        uh[k] = uh[k].abs();
                    }
                    if let Some(w) = hi
                        && p[k] > T::c(w)
                    {
                        p[k] = T::c(2.0 * w) - p[k];
                        u[k] = -u[k].abs();
                        uh[k] = -uh[k].abs();
                    }
                }
            }
        }
    }
    wrapped
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn periodic_corner_images_and_mirrors() {
        // One particle near the corner of a doubly periodic unit square: images across x, y and
        // the diagonal.
        let x = vec![Vector2::new(0.05_f64, 0.05)];
        let b = [
            Boundary::Periodic { lo: 0.0, hi: 1.0 },
            Boundary::Periodic { lo: 0.0, hi: 1.0 },
        ];
        let mut g = Ghosts::<f64, 2>::default();
        g.build(&x, &b, 0.1).unwrap();
        let mut pos: Vec<_> = (0..g.len()).map(|i| g.position(i, &x)).collect();
        pos.sort_by(|a, b| {
            a.x.partial_cmp(&b.x)
                .unwrap()
                .then(a.y.partial_cmp(&b.y).unwrap())
        });
        assert_eq!(
            pos,
            vec![
                Vector2::new(0.05, 1.05),
                Vector2::new(1.05, 0.05),
                Vector2::new(1.05, 1.05)
            ]
        );
        // A wall on x and a free y: one mirror image, velocity normal component reversed.
        let b = [Boundary::walls(0.0, 1.0), Boundary::Free];
        g.build(&x, &b, 0.1).unwrap();
        assert_eq!(g.len(), 1);
        assert_eq!(g.position(0, &x), Vector2::new(-0.05, 0.05));
        assert_eq!(
            g.vector(0, &Vector2::new(1.0, 2.0)),
            Vector2::new(-1.0, 2.0)
        );
        let m = nalgebra::Matrix2::new(1.0, 0.3, 0.3, 2.0);
        assert_eq!(
            g.tensor(0, &m),
            nalgebra::Matrix2::new(1.0, -0.3, -0.3, 2.0)
        );
        // A period shorter than two bands is an error.
        let b = [Boundary::Periodic { lo: 0.0, hi: 0.15 }, Boundary::Free];
        assert!(matches!(
            g.build(&x, &b, 0.1),
            Err(SphError::InvalidConfig { .. })
        ));
    }

    #[test]
    fn crossing_a_wall_reflects() {
        let mut x = vec![Vector2::new(-0.01_f64, 0.5), Vector2::new(1.2, 0.5)];
        let mut v = vec![Vector2::new(-1.0, 0.0), Vector2::new(1.0, 1.0)];
        let b = [
            Boundary::Wall {
                lo: Some(0.0),
                hi: None,
            },
            Boundary::Free,
        ];
        let mut vh = v.clone();
        enforce(&mut x, &mut v, &mut vh, &b, true);
        assert_eq!(vh[0], Vector2::new(1.0, 0.0));
        assert_eq!(x[0], Vector2::new(0.01, 0.5));
        assert_eq!(v[0], Vector2::new(1.0, 0.0));
        assert_eq!(x[1], Vector2::new(1.2, 0.5));
        let b = [Boundary::Periodic { lo: 0.0, hi: 1.0 }, Boundary::Free];
        assert!(enforce(&mut x, &mut v, &mut vh, &b, true));
        assert!((x[1].x - 0.2).abs() < 1e-15);
    }
}
