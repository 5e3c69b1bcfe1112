//! What the example drivers share: the choices of precision, kernel and equation of state
//! (dispatched once, at the top, to monomorphised runs), and CSV output.

use neighbors::Real;
use serde::{Deserialize, Serialize};
use sph_core::{
    CubicSpline, EquationOfState, Gaussian, IdealGas, Jwl, JwlParams, Kernel, SphError, WendlandC2,
};
use std::io::Write;
use std::path::Path;

/// Floating-point precision of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// f32.
    F32,
    /// f64 (the default).
    #[default]
    F64,
}

/// Smoothing kernel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelChoice {
    /// Cubic B-spline (the default).
    #[default]
    CubicSpline,
    /// Wendland C2.
    WendlandC2,
    /// Gaussian cut off at 3h (Eq. 50).
    Gaussian,
}

impl std::str::FromStr for KernelChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cubic-spline" => Ok(Self::CubicSpline),
            "wendland-c2" => Ok(Self::WendlandC2),
            "gaussian" => Ok(Self::Gaussian),
            _ => Err(format!(
                "kernel {s:?}; expected cubic-spline, wendland-c2 or gaussian"
            )),
        }
    }
}

/// Equation of state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EosChoice {
    /// p = (γ − 1) ρ e.
    IdealGas {
        /// γ.
        gamma: f64,
    },
    /// JWL with the given constants.
    Jwl(JwlParams),
}

impl EosChoice {
    /// The specific internal energy that gives pressure `p` at density `rho`.
    pub fn energy(&self, rho: f64, p: f64) -> f64 {
        match *self {
            EosChoice::IdealGas { gamma } => p / ((gamma - 1.0) * rho),
            EosChoice::Jwl(j) => (p - j.cold(j.rho0 / rho)) / (j.omega * rho),
        }
    }

    /// Pressure at (ρ, e).
    pub fn pressure(&self, rho: f64, e: f64) -> f64 {
        match *self {
            EosChoice::IdealGas { gamma } => (gamma - 1.0) * rho * e,
            EosChoice::Jwl(j) => j.cold(j.rho0 / rho) + j.omega * rho * e,
        }
    }
}

/// A run generic over scalar, kernel and EOS, called once per run with the concrete types.
pub trait GasRun {
    /// What the run returns.
    type Output;
    /// Runs with scalar `T`, kernel `k` and EOS `eos`.
    fn run<T: Real, K, E: EquationOfState<T>>(self, kernel: K, eos: E) -> Self::Output
    where
        K: Kernel<T, 1> + Kernel<T, 2> + Kernel<T, 3>;
}

/// Builds the kernel and EOS of the choices and calls `run` with them (the one dispatch of a
/// run: everything below it is monomorphised).
pub fn dispatch<R: GasRun>(
    precision: Precision,
    kernel: KernelChoice,
    eos: EosChoice,
    run: R,
) -> Result<R::Output, SphError> {
    fn with_eos<T: Real, K, R: GasRun>(k: K, eos: EosChoice, run: R) -> Result<R::Output, SphError>
    where
        K: Kernel<T, 1> + Kernel<T, 2> + Kernel<T, 3>,
    {
        Ok(match eos {
            EosChoice::IdealGas { gamma } => run.run::<T, K, _>(k, IdealGas::<T>::new(gamma)?),
            EosChoice::Jwl(p) => run.run::<T, K, _>(k, Jwl::<T>::new(p)?),
        })
    }
    fn with_kernel<T: Real, R: GasRun>(
        kernel: KernelChoice,
        eos: EosChoice,
        run: R,
    ) -> Result<R::Output, SphError> {
        match kernel {
            KernelChoice::CubicSpline => with_eos::<T, _, R>(CubicSpline, eos, run),
            KernelChoice::WendlandC2 => with_eos::<T, _, R>(WendlandC2, eos, run),
            KernelChoice::Gaussian => with_eos::<T, _, R>(Gaussian::default(), eos, run),
        }
    }
    match precision {
        Precision::F32 => with_kernel::<f32, R>(kernel, eos, run),
        Precision::F64 => with_kernel::<f64, R>(kernel, eos, run),
    }
}

/// Writes a CSV file with a header line and rows of numbers (shortest round-trip form).
pub fn write_csv(path: &Path, header: &str, rows: &[Vec<f64>]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "{header}")?;
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        writeln!(f, "{}", line.join(","))?;
    }
    f.flush()
}

/// An error of an example run: bad configuration, a solver error, or output failure.
#[derive(Debug)]
pub enum RunError {
    /// The solver or a parameter.
    Sph(SphError),
    /// Writing output.
    Io(std::io::Error),
    /// A configuration problem found by the driver.
    Config(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Sph(e) => write!(f, "{e}"),
            RunError::Io(e) => write!(f, "output: {e}"),
            RunError::Config(e) => write!(f, "configuration: {e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<SphError> for RunError {
    fn from(e: SphError) -> Self {
        RunError::Sph(e)
    }
}

impl From<std::io::Error> for RunError {
    fn from(e: std::io::Error) -> Self {
        RunError::Io(e)
    }
}
