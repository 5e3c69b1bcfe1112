//! Bit-exact binary snapshots of solver state, for checkpoint and restart.
//!
//! A restarted run must be bitwise identical to an uninterrupted one, so every value is stored
//! exactly (floats by their bit patterns, little-endian) and read back the same. The format is
//! a plain concatenation in the order the solver writes it; [`tag`] and [`expect_tag`] put
//! named markers between sections, so that a file from another solver, precision or version
//! is refused with the section named instead of being misread.
//!
//! ```
//! use neighbors::snapshot::{Snapshot, expect_tag, tag};
//! let mut out = Vec::new();
//! tag(&mut out, "particles");
//! vec![1.5f64, -0.0, f64::MIN_POSITIVE].save(&mut out);
//! let mut input = out.as_slice();
//! expect_tag(&mut input, "particles").unwrap();
//! let back = Vec::<f64>::load(&mut input).unwrap();
//! assert_eq!(back[1].to_bits(), (-0.0f64).to_bits());
//! ```

use nalgebra::{SMatrix, Scalar};

/// Why a snapshot could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SnapshotError {
    /// The data ended inside a value.
    #[error("snapshot truncated while reading {what}")]
    Truncated {
        /// What was being read.
        what: &'static str,
    },
    /// A section marker or a length did not match what the solver expected.
    #[error("snapshot does not match this run: expected {expected}, found {found}")]
    Mismatch {
        /// What the reader expected.
        expected: String,
        /// What the data held.
        found: String,
    },
}

/// A value that can be written to and read back from a snapshot exactly.
pub trait Snapshot: Sized {
    /// Appends the value to `out`.
    fn save(&self, out: &mut Vec<u8>);
    /// Reads a value from the front of `input`, advancing it.
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError>;
}

fn take<'a>(input: &mut &'a [u8], n: usize, what: &'static str) -> Result<&'a [u8], SnapshotError> {
    if input.len() < n {
        return Err(SnapshotError::Truncated { what });
    }
    let (head, rest) = input.split_at(n);
    *input = rest;
    Ok(head)
}

macro_rules! bytes_snapshot {
    ($t:ty, $n:expr) => {
        impl Snapshot for $t {
            fn save(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
                let b = take(input, $n, stringify!($t))?;
                Ok(<$t>::from_le_bytes(b.try_into().expect("length checked")))
            }
        }
    };
}

bytes_snapshot!(u8, 1);
bytes_snapshot!(u32, 4);
bytes_snapshot!(u64, 8);
bytes_snapshot!(f32, 4);
bytes_snapshot!(f64, 8);

impl Snapshot for usize {
    fn save(&self, out: &mut Vec<u8>) {
        (*self as u64).save(out);
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        let v = u64::load(input)?;
        usize::try_from(v).map_err(|_| SnapshotError::Mismatch {
            expected: "a length that fits this machine".into(),
            found: v.to_string(),
        })
    }
}

impl Snapshot for bool {
    fn save(&self, out: &mut Vec<u8>) {
        out.push(u8::from(*self));
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        match u8::load(input)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(SnapshotError::Mismatch {
                expected: "a boolean (0 or 1)".into(),
                found: b.to_string(),
            }),
        }
    }
}

impl<S: Snapshot> Snapshot for Vec<S> {
    fn save(&self, out: &mut Vec<u8>) {
        self.len().save(out);
        for v in self {
            v.save(out);
        }
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        let n = usize::load(input)?;
        // Every element takes at least one byte: a corrupt length cannot allocate wildly.
        if n > input.len() {
            return Err(SnapshotError::Truncated { what: "a vector" });
        }
        (0..n).map(|_| S::load(input)).collect()
    }
}

impl<S: Snapshot> Snapshot for Option<S> {
    fn save(&self, out: &mut Vec<u8>) {
        self.is_some().save(out);
        if let Some(v) = self {
            v.save(out);
        }
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        Ok(if bool::load(input)? {
            Some(S::load(input)?)
        } else {
            None
        })
    }
}

impl<A: Snapshot, B: Snapshot> Snapshot for (A, B) {
    fn save(&self, out: &mut Vec<u8>) {
        self.0.save(out);
        self.1.save(out);
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        Ok((A::load(input)?, B::load(input)?))
    }
}

impl<S: Snapshot + Scalar, const R: usize, const C: usize> Snapshot for SMatrix<S, R, C> {
    fn save(&self, out: &mut Vec<u8>) {
        for v in self.iter() {
            v.save(out);
        }
    }
    fn load(input: &mut &[u8]) -> Result<Self, SnapshotError> {
        let mut vals = Vec::with_capacity(R * C);
        for _ in 0..R * C {
            vals.push(S::load(input)?);
        }
        Ok(SMatrix::from_iterator(vals))
    }
}

/// Writes a section marker.
pub fn tag(out: &mut Vec<u8>, name: &str) {
    name.len().save(out);
    out.extend_from_slice(name.as_bytes());
}

/// Reads a section marker and checks it is `name`.
pub fn expect_tag(input: &mut &[u8], name: &str) -> Result<(), SnapshotError> {
    let n = usize::load(input)?;
    let found = take(input, n.min(input.len()), "a section marker")?;
    if found != name.as_bytes() {
        return Err(SnapshotError::Mismatch {
            expected: format!("section {name:?}"),
            found: format!("{:?}", String::from_utf8_lossy(found)),
        });
    }
    Ok(())
}

/// Reads a length and checks it is `expected` (e.g. a particle count).
pub fn expect_len(input: &mut &[u8], what: &str, expected: usize) -> Result<(), SnapshotError> {
    let n = usize::load(input)?;
    if n != expected {
        return Err(SnapshotError::Mismatch {
            expected: format!("{expected} {what}"),
            found: n.to_string(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector2};

    #[test]
    fn values_come_back_bit_for_bit() {
        let mut out = Vec::new();
        let m = Matrix3::new(
            1.0f64,
            -0.0,
            3.0,
            f64::NAN,
            5.0,
            6.0,
            7.0,
            f64::INFINITY,
            9.0,
        );
        m.save(&mut out);
        vec![Vector2::new(0.1f32, -7.5)].save(&mut out);
        Some((3u32, true)).save(&mut out);
        None::<u64>.save(&mut out);
        let mut input = out.as_slice();
        let m2 = Matrix3::<f64>::load(&mut input).unwrap();
        assert!(
            m.iter()
                .zip(m2.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        assert_eq!(
            Vec::<Vector2<f32>>::load(&mut input).unwrap(),
            vec![Vector2::new(0.1f32, -7.5)]
        );
        assert_eq!(
            Option::<(u32, bool)>::load(&mut input).unwrap(),
            Some((3, true))
        );
        assert_eq!(Option::<u64>::load(&mut input).unwrap(), None);
        assert!(input.is_empty());
    }

    #[test]
    fn truncated_and_foreign_data_are_refused() {
        let mut out = Vec::new();
        tag(&mut out, "pd");
        vec![1.0f64; 4].save(&mut out);
        let mut input = &out[..out.len() - 3];
        expect_tag(&mut input, "pd").unwrap();
        assert!(matches!(
            Vec::<f64>::load(&mut input),
            Err(SnapshotError::Truncated { .. })
        ));
        let mut input = out.as_slice();
        let e = expect_tag(&mut input, "sph").unwrap_err();
        assert!(e.to_string().contains("section \"sph\""), "{e}");
    }
}
