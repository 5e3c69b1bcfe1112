//! CSV: time series with a header (provenance in leading `#` lines) and particle files.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so reading a file back gives
//! the same `f64` bit for bit. Readers skip lines starting with `#` (in pandas:
//! `pd.read_csv(path, comment="#")`).

use crate::provenance::Provenance;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Errors of CSV output.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A row of the wrong width.
    #[error("{}: row has {got} values, the header has {expected} columns", path.display())]
    Width {
        /// The file.
        path: PathBuf,
        /// Header width.
        expected: usize,
        /// Row width.
        got: usize,
    },
    /// Malformed content while reading.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Writes a CSV time series row by row (each row flushed, so a crashed run keeps its rows).
#[derive(Debug)]
pub struct SeriesWriter {
    path: PathBuf,
    out: BufWriter<File>,
    width: usize,
}

impl SeriesWriter {
    /// Creates `path` (and its folder) with provenance lines and the header `columns`.
    pub fn create(
        path: impl AsRef<Path>,
        columns: &[&str],
        provenance: &Provenance,
    ) -> Result<Self, CsvError> {
        let path = path.as_ref().to_path_buf();
        let io = |source| CsvError::Io {
            path: path.clone(),
            source,
        };
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut out = BufWriter::new(File::create(&path).map_err(io)?);
        for (k, v) in provenance.pairs() {
            writeln!(out, "# {k}: {v}").map_err(io)?;
        }
        writeln!(out, "{}", columns.join(",")).map_err(io)?;
        out.flush().map_err(io)?;
        Ok(SeriesWriter {
            path,
            out,
            width: columns.len(),
        })
    }

    /// Continues a series after a restart at `until`: `path` is written anew (provenance and
    /// `columns`) with the rows of the existing file whose first value is at most `until`.
    pub fn resume(
        path: impl AsRef<Path>,
        columns: &[&str],
        provenance: &Provenance,
        until: f64,
    ) -> Result<Self, CsvError> {
        let path = path.as_ref().to_path_buf();
        let old = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(source) => return Err(CsvError::Io { path, source }),
        };
        let header = columns.join(",");
        let mut seen_header = false;
        let kept: Vec<String> = old
            .lines()
            .filter(|l| !l.starts_with('#'))
            .filter(|l| {
                if !seen_header {
                    seen_header = true;
                    return false;
                }
                l.split(',')
                    .next()
                    .and_then(|v| v.parse::<f64>().ok())
                    .is_some_and(|t| t <= until)
            })
            .map(str::to_string)
            .collect();
        if !old.is_empty() && !old.lines().any(|l| l == header) {
            return Err(CsvError::Parse {
                path,
                line: 0,
                message: format!("the header is not {header:?}: written by another scene?"),
            });
        }
        let mut w = Self::create(&path, columns, provenance)?;
        let io = |source| CsvError::Io {
            path: path.clone(),
            source,
        };
        for l in kept {
            writeln!(w.out, "{l}").map_err(io)?;
        }
        w.out.flush().map_err(io)?;
        Ok(w)
    }

    /// Appends a row.
    pub fn row(&mut self, values: &[f64]) -> Result<(), CsvError> {
        if values.len() != self.width {
            return Err(CsvError::Width {
                path: self.path.clone(),
                expected: self.width,
                got: values.len(),
            });
        }
        let line: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
        let io = |source| CsvError::Io {
            path: self.path.clone(),
            source,
        };
        writeln!(self.out, "{}", line.join(",")).map_err(io)?;
        self.out.flush().map_err(io)
    }

    /// Appends a row with a text label in the first columns (e.g. `loading,method`).
    pub fn row_labelled(&mut self, labels: &[&str], values: &[f64]) -> Result<(), CsvError> {
        if labels.len() + values.len() != self.width {
            return Err(CsvError::Width {
                path: self.path.clone(),
                expected: self.width,
                got: labels.len() + values.len(),
            });
        }
        let mut line: Vec<String> = labels.iter().map(|s| s.to_string()).collect();
        line.extend(values.iter().map(|v| format!("{v:?}")));
        let io = |source| CsvError::Io {
            path: self.path.clone(),
            source,
        };
        writeln!(self.out, "{}", line.join(",")).map_err(io)?;
        self.out.flush().map_err(io)
    }
}

/// A numeric CSV table read back.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The `# key: value` lines before the header.
    pub comments: Vec<(String, String)>,
    /// Header.
    pub columns: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Reads a numeric CSV written by [`SeriesWriter`].
pub fn read_table(path: impl AsRef<Path>) -> Result<Table, CsvError> {
    let path = path.as_ref().to_path_buf();
    let file = File::open(&path).map_err(|source| CsvError::Io {
        path: path.clone(),
        source,
    })?;
    let mut comments = Vec::new();
    let mut columns: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for (n, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| CsvError::Io {
            path: path.clone(),
            source,
        })?;
        if let Some(c) = line.strip_prefix('#') {
            if let Some((k, v)) = c.trim().split_once(": ") {
                comments.push((k.to_string(), v.to_string()));
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        match &columns {
            None => columns = Some(line.split(',').map(|s| s.trim().to_string()).collect()),
            Some(cols) => {
                let vals: Result<Vec<f64>, _> =
                    line.split(',').map(|s| s.trim().parse::<f64>()).collect();
                let vals = vals.map_err(|e| CsvError::Parse {
                    path: path.clone(),
                    line: n + 1,
                    message: format!("not a number: {e}"),
                })?;
                if vals.len() != cols.len() {
                    return Err(CsvError::Parse {
                        path: path.clone(),
                        line: n + 1,
                        message: format!("{} values for {} columns", vals.len(), cols.len()),
                    });
                }
                rows.push(vals);
            }
        }
    }
    Ok(Table {
        comments,
        columns: columns.unwrap_or_default(),
        rows,
    })
}

/// Errors of reading a particle CSV.
#[derive(Debug, thiserror::Error)]
pub enum ParticleCsvError {
    /// The file could not be read (or is not UTF-8).
    #[error("{}: cannot read the particle file: {message}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Bad content at a line and column.
    #[error("{}:{line}:{column}: {message}", path.display())]
    At {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based, characters).
        column: usize,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// Particles read from a CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleCsv {
    /// Positions (m), padded to three components.
    pub positions: Vec<[f64; 3]>,
    /// Volumes (m^D).
    pub volumes: Vec<f64>,
    /// Per-particle horizon or smoothing length (m), if the file has a `horizon` or
    /// `smoothing_length` column.
    pub lengths: Option<Vec<f64>>,
}

/// Reads a particle CSV with the header `x[,y[,z]],volume[,horizon|smoothing_length]` (any
/// column order, extra columns ignored; `#` lines skipped). Missing columns, non-numbers, NaN or
/// infinite values, and non-positive volumes are errors with line and column.
pub fn read_particle_csv(path: &Path, d: usize) -> Result<ParticleCsv, ParticleCsvError> {
    let bytes = std::fs::read(path).map_err(|e| ParticleCsvError::Unreadable {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let text = String::from_utf8(bytes).map_err(|e| ParticleCsvError::Unreadable {
        path: path.to_path_buf(),
        message: format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ),
    })?;
    let at = |line: usize, column: usize, message: String| ParticleCsvError::At {
        path: path.to_path_buf(),
        line,
        column,
        message,
    };
    let mut header: Option<(usize, Vec<String>)> = None;
    let mut idx = [usize::MAX; 3];
    let mut ivol = usize::MAX;
    let mut ilen: Option<usize> = None;
    let mut out = ParticleCsv {
        positions: Vec::new(),
        volumes: Vec::new(),
        lengths: None,
    };
    let axes = ["x", "y", "z"];
    for (n, line) in text.lines().enumerate() {
        let ln = n + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let Some((_, cols)) = &header else {
            let cols: Vec<String> = t.split(',').map(|s| s.trim().to_lowercase()).collect();
            let mut missing = Vec::new();
            for k in 0..d {
                match cols.iter().position(|c| c == axes[k]) {
                    Some(i) => idx[k] = i,
                    None => missing.push(axes[k]),
                }
            }
            match cols.iter().position(|c| c == "volume") {
                Some(i) => ivol = i,
                None => missing.push("volume"),
            }
            if !missing.is_empty() {
                return Err(at(
                    ln,
                    1,
                    format!(
                        "missing column(s) {} in the header {:?} (expected {}volume[,horizon|smoothing_length])",
                        missing.join(", "),
                        t,
                        axes[..d]
                            .iter()
                            .map(|a| format!("{a},"))
                            .collect::<String>()
                    ),
                ));
            }
            ilen = cols
                .iter()
                .position(|c| c == "horizon" || c == "smoothing_length");
            if ilen.is_some() {
                out.lengths = Some(Vec::new());
            }
            header = Some((ln, cols));
            continue;
        };
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != cols.len() {
            return Err(at(
                ln,
                1,
                format!("{} values for {} columns", cells.len(), cols.len()),
            ));
        }
        let col_of = |i: usize| -> usize {
            cells[..i]
                .iter()
                .map(|c| c.chars().count() + 1)
                .sum::<usize>()
                + 1
        };
        let num = |i: usize| -> Result<f64, ParticleCsvError> {
            let s = cells[i].trim();
            let v: f64 = s.parse().map_err(|_| {
                at(
                    ln,
                    col_of(i),
                    format!("{:?} in column {:?} is not a number", s, cols[i]),
                )
            })?;
            if !v.is_finite() {
                return Err(at(
                    ln,
                    col_of(i),
                    format!("{} in column {:?} (expected a finite number)", s, cols[i]),
                ));
            }
            Ok(v)
        };
        let mut p = [0.0; 3];
        for k in 0..d {
            p[k] = num(idx[k])?;
        }
        let v = num(ivol)?;
        if !(v > 0.0) {
            return Err(at(
                ln,
                col_of(ivol),
                format!("volume {v} (expected > 0, m^{d})"),
            ));
        }
        if let (Some(i), Some(l)) = (ilen, out.lengths.as_mut()) {
            let h = num(i)?;
            if !(h > 0.0) {
                return Err(at(
                    ln,
                    col_of(i),
                    format!("{} {h} (expected > 0, m)", cols[i]),
                ));
            }
            l.push(h);
        }
        out.positions.push(p);
        out.volumes.push(v);
    }
    if header.is_none() {
        return Err(at(1, 1, "no header line (expected x,y,z,volume)".into()));
    }
    if out.positions.is_empty() {
        return Err(at(
            header.map_or(1, |h| h.0),
            1,
            "no particle rows after the header".into(),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pdsph-io-csv-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn series_round_trip_bit_for_bit() {
        let p = tmp("series.csv");
        let prov = Provenance::for_test();
        let mut w = SeriesWriter::create(&p, &["time", "kinetic_energy"], &prov).unwrap();
        let rows = [
            [0.0, 1.0 / 3.0],
            [1e-7, f64::MIN_POSITIVE],
            [0.1 + 0.2, -2.5e300],
        ];
        for r in &rows {
            w.row(r).unwrap();
        }
        assert!(w.row(&[1.0]).is_err());
        drop(w);
        let t = read_table(&p).unwrap();
        assert_eq!(t.columns, ["time", "kinetic_energy"]);
        for (a, b) in t.rows.iter().zip(rows.iter()) {
            for k in 0..2 {
                assert_eq!(a[k].to_bits(), b[k].to_bits());
            }
        }
        assert!(t.comments.iter().any(|(k, _)| k == "scene_sha256"));
    }

    #[test]
    fn particle_csv_errors_name_line_and_column() {
        let p = tmp("p.csv");
        std::fs::write(&p, "x,y,volume\n0,0,1\n").unwrap();
        let e = read_particle_csv(&p, 3).unwrap_err().to_string();
        assert!(
            e.contains(":1:1:") && e.contains("missing column(s) z"),
            "{e}"
        );
        std::fs::write(&p, "# c\nx,y,z,volume\n0,0,0,1e-3\n0,NaN,0,1e-3\n").unwrap();
        let e = read_particle_csv(&p, 3).unwrap_err().to_string();
        assert!(e.contains(":4:3:") && e.contains("finite"), "{e}");
        std::fs::write(&p, "x,y,z,volume\n0,0,0,-1\n").unwrap();
        assert!(
            read_particle_csv(&p, 3)
                .unwrap_err()
                .to_string()
                .contains("expected > 0")
        );
        std::fs::write(&p, "x,y,z,volume,horizon\n0,0,0,1,0.3\n1,2,3,1,0.3\n").unwrap();
        let ok = read_particle_csv(&p, 3).unwrap();
        assert_eq!(ok.positions[1], [1.0, 2.0, 3.0]);
        assert_eq!(ok.lengths.unwrap(), [0.3, 0.3]);
        std::fs::write(&p, [0xffu8, 0xfe, 0x00]).unwrap();
        assert!(
            read_particle_csv(&p, 3)
                .unwrap_err()
                .to_string()
                .contains("UTF-8")
        );
    }
}
