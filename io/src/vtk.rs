//! VTK XML output for ParaView: one UnstructuredGrid (`.vtu`) per output step, with every array
//! in raw appended binary (little endian, UInt64 block headers), plus a `.pvd` collection that
//! lists the frames with their times. Each particle is a `VTK_VERTEX` cell, so ParaView shows
//! the points with any representation (*Point Gaussian* suits particles).
//!
//! Vectors are written with three components and tensors with nine (zero-padded in 1D and 2D),
//! as ParaView expects. The provenance is an XML comment at the top of every file, and the
//! simulated time is the `TimeValue` field ParaView reads.
//!
//! [`read_vtu`] reads back what [`write_vtu`] writes (and any UnstructuredGrid of raw appended
//! arrays with UInt64 headers), bit for bit.

use crate::generate::Particles;
use crate::provenance::Provenance;
use nalgebra::{SMatrix, SVector};
use neighbors::Real;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors of VTK input and output.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An array whose length does not match the number of points.
    #[error(
        "array {name:?} has {got} values, expected {expected} ({points} points × {components} components)"
    )]
    Length {
        /// Array name.
        name: String,
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
        /// Number of points.
        points: usize,
        /// Components.
        components: usize,
    },
    /// A file this reader does not understand.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Values of one array.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// `Float32`.
    F32(Vec<f32>),
    /// `Float64`.
    F64(Vec<f64>),
    /// `UInt8`.
    U8(Vec<u8>),
    /// `Int32`.
    I32(Vec<i32>),
    /// `UInt32`.
    U32(Vec<u32>),
    /// `Int64`.
    I64(Vec<i64>),
}

impl Values {
    fn type_name(&self) -> &'static str {
        match self {
            Values::F32(_) => "Float32",
            Values::F64(_) => "Float64",
            Values::U8(_) => "UInt8",
            Values::I32(_) => "Int32",
            Values::U32(_) => "UInt32",
            Values::I64(_) => "Int64",
        }
    }
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Values::F32(v) => v.len(),
            Values::F64(v) => v.len(),
            Values::U8(v) => v.len(),
            Values::I32(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::I64(v) => v.len(),
        }
    }
    /// True if empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn bytes(&self) -> Vec<u8> {
        match self {
            Values::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U8(v) => v.clone(),
            Values::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    fn from_bytes(ty: &str, b: &[u8]) -> Option<Values> {
        fn chunks<const N: usize, X>(b: &[u8], f: fn([u8; N]) -> X) -> Option<Vec<X>> {
            if !b.len().is_multiple_of(N) {
                return None;
            }
            Some(
                b.chunks_exact(N)
                    .map(|c| f(c.try_into().unwrap()))
                    .collect(),
            )
        }
        Some(match ty {
            "Float32" => Values::F32(chunks(b, f32::from_le_bytes)?),
            "Float64" => Values::F64(chunks(b, f64::from_le_bytes)?),
            "UInt8" => Values::U8(b.to_vec()),
            "Int32" => Values::I32(chunks(b, i32::from_le_bytes)?),
            "UInt32" => Values::U32(chunks(b, u32::from_le_bytes)?),
            "Int64" => Values::I64(chunks(b, i64::from_le_bytes)?),
            _ => return None,
        })
    }
    /// The values of a `T` slice in `T`'s own VTK type (exact).
    pub fn real<T: Real>(v: impl Iterator<Item = T>) -> Values {
        if T::NAME == "f32" {
            Values::F32(v.map(|x| x.to_f64() as f32).collect())
        } else {
            Values::F64(v.map(|x| x.to_f64()).collect())
        }
    }
    /// True if both hold the same type and bit patterns (NaN-safe comparison).
    pub fn bitwise_eq(&self, other: &Values) -> bool {
        match (self, other) {
            (Values::F32(a), Values::F32(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            (Values::F64(a), Values::F64(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => self == other,
        }
    }
}

/// A named array.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// Name shown in ParaView.
    pub name: String,
    /// Components per point.
    pub components: usize,
    /// Values, point-major.
    pub values: Values,
}

/// One output step.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Simulated time (s).
    pub time: f64,
    /// Step number.
    pub step: u64,
    /// Point coordinates, three components.
    pub points: Array,
    /// Point arrays.
    pub point_data: Vec<Array>,
}

impl Frame {
    /// A frame of the given positions (padded to three components).
    pub fn new<T: Real, const D: usize>(
        time: f64,
        step: u64,
        positions: &[SVector<T, D>],
    ) -> Frame {
        Frame {
            time,
            step,
            points: Array {
                name: "Points".into(),
                components: 3,
                values: Values::real::<T>(
                    positions
                        .iter()
                        .flat_map(|x| (0..3).map(move |k| if k < D { x[k] } else { T::zero() })),
                ),
            },
            point_data: Vec::new(),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.values.len() / 3
    }

    /// True if the frame has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn push(&mut self, a: Array) -> Result<&mut Self, VtkError> {
        let n = self.len();
        if a.values.len() != n * a.components {
            return Err(VtkError::Length {
                name: a.name,
                got: a.values.len(),
                expected: n * a.components,
                points: n,
                components: a.components,
            });
        }
        self.point_data.push(a);
        Ok(self)
    }

    /// Adds a scalar field.
    pub fn scalar<T: Real>(&mut self, name: &str, v: &[T]) -> Result<&mut Self, VtkError> {
        self.push(Array {
            name: name.into(),
            components: 1,
            values: Values::real::<T>(v.iter().copied()),
        })
    }

    /// Adds a vector field (padded to three components).
    pub fn vector<T: Real, const D: usize>(
        &mut self,
        name: &str,
        v: &[SVector<T, D>],
    ) -> Result<&mut Self, VtkError> {
        self.push(Array {
            name: name.into(),
            components: 3,
            values: Values::real::<T>(
                v.iter()
                    .flat_map(|x| (0..3).map(move |k| if k < D { x[k] } else { T::zero() })),
            ),
        })
    }

    /// Adds a tensor field (3 × 3, row-major, zero-padded).
    pub fn tensor<T: Real, const D: usize>(
        &mut self,
        name: &str,
        v: &[SMatrix<T, D, D>],
    ) -> Result<&mut Self, VtkError> {
        self.push(Array {
            name: name.into(),
            components: 9,
            values: Values::real::<T>(v.iter().flat_map(|m| {
                (0..9).map(move |c| {
                    let (i, j) = (c / 3, c % 3);
                    if i < D && j < D { m[(i, j)] } else { T::zero() }
                })
            })),
        })
    }

    /// Adds an integer field of any type.
    pub fn values(
        &mut self,
        name: &str,
        components: usize,
        values: Values,
    ) -> Result<&mut Self, VtkError> {
        self.push(Array {
            name: name.into(),
            components,
            values,
        })
    }

    /// The array called `name`.
    pub fn get(&self, name: &str) -> Option<&Array> {
        self.point_data.iter().find(|a| a.name == name)
    }

    /// The frame of freshly generated particles: positions, `volume`, `kind`, `body`, and
    /// `radius` (horizon or smoothing length).
    pub fn of_particles<T: Real, const D: usize>(p: &Particles<T, D>) -> Frame {
        let mut f = Frame::new(0.0, 0, &p.position);
        f.scalar("volume", &p.volume).expect("lengths match");
        f.values("kind", 1, Values::U8(p.kind.clone()))
            .expect("lengths match");
        f.values("body", 1, Values::U32(p.body.clone()))
            .expect("lengths match");
        f.scalar("radius", &p.length).expect("lengths match");
        f
    }
}

fn provenance_comment(p: &Provenance) -> String {
    let mut s = String::from("<!-- pdsph provenance\n");
    for (k, v) in p.pairs() {
        // "--" may not appear inside an XML comment.
        s.push_str(&format!("{k}: {}\n", v.replace("--", "- -")));
    }
    s.push_str("-->\n");
    s
}

/// Writes `frame` to `path` as a `.vtu` file.
pub fn write_vtu(
    path: impl AsRef<Path>,
    frame: &Frame,
    provenance: &Provenance,
) -> Result<(), VtkError> {
    let path = path.as_ref();
    let n = frame.len();
    let mut blocks: Vec<Vec<u8>> = Vec::new();
    let mut offset = 0usize;
    let mut tag = |blocks: &mut Vec<Vec<u8>>,
                   name: &str,
                   comps: usize,
                   values: &Values,
                   tuples: Option<usize>|
     -> String {
        let bytes = values.bytes();
        let off = offset;
        offset += 8 + bytes.len();
        let mut b = (bytes.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(&bytes);
        blocks.push(b);
        let extra = match tuples {
            Some(t) => format!(" NumberOfTuples=\"{t}\""),
            None => String::new(),
        };
        format!(
            "<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{comps}\"{extra} format=\"appended\" offset=\"{off}\"/>",
            values.type_name(),
            xml_escape(name)
        )
    };
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\"?>\n");
    x.push_str(&provenance_comment(provenance));
    x.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    x.push_str("  <UnstructuredGrid>\n    <FieldData>\n");
    x.push_str(&format!(
        "      {}\n",
        tag(
            &mut blocks,
            "TimeValue",
            1,
            &Values::F64(vec![frame.time]),
            Some(1)
        )
    ));
    x.push_str(&format!(
        "      {}\n",
        tag(
            &mut blocks,
            "Step",
            1,
            &Values::I64(vec![frame.step as i64]),
            Some(1)
        )
    ));
    x.push_str("    </FieldData>\n");
    x.push_str(&format!(
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n      <PointData>\n"
    ));
    for a in &frame.point_data {
        x.push_str(&format!(
            "        {}\n",
            tag(&mut blocks, &a.name, a.components, &a.values, None)
        ));
    }
    x.push_str("      </PointData>\n      <Points>\n");
    x.push_str(&format!(
        "        {}\n",
        tag(
            &mut blocks,
            &frame.points.name,
            3,
            &frame.points.values,
            None
        )
    ));
    x.push_str("      </Points>\n      <Cells>\n");
    let (conn, offs) = if n < i32::MAX as usize {
        (
            Values::I32((0..n as i32).collect()),
            Values::I32((1..=n as i32).collect()),
        )
    } else {
        (
            Values::I64((0..n as i64).collect()),
            Values::I64((1..=n as i64).collect()),
        )
    };
    x.push_str(&format!(
        "        {}\n",
        tag(&mut blocks, "connectivity", 1, &conn, None)
    ));
    x.push_str(&format!(
        "        {}\n",
        tag(&mut blocks, "offsets", 1, &offs, None)
    ));
    // VTK_VERTEX = 1.
    x.push_str(&format!(
        "        {}\n",
        tag(&mut blocks, "types", 1, &Values::U8(vec![1; n]), None)
    ));
    x.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n");
    x.push_str("  <AppendedData encoding=\"raw\">\n   _");
    let io = |source| VtkError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        fs::create_dir_all(dir).map_err(io)?;
    }
    let mut out = std::io::BufWriter::new(fs::File::create(path).map_err(io)?);
    out.write_all(x.as_bytes()).map_err(io)?;
    for b in &blocks {
        out.write_all(b).map_err(io)?;
    }
    out.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
        .map_err(io)?;
    out.flush().map_err(io)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')?;
    Some(&tag[i..i + j])
}

/// A `.vtu` file read back.
#[derive(Clone, Debug, PartialEq)]
pub struct VtuFile {
    /// The frame.
    pub frame: Frame,
    /// The provenance comment, if present.
    pub provenance: Option<Provenance>,
}

/// Reads a `.vtu` file with raw appended data and UInt64 headers.
pub fn read_vtu(path: impl AsRef<Path>) -> Result<VtuFile, VtkError> {
    let path = path.as_ref();
    let bad = |m: &str| VtkError::Format {
        path: path.to_path_buf(),
        message: m.to_string(),
    };
    let bytes = fs::read(path).map_err(|source| VtkError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let marker = b"<AppendedData encoding=\"raw\">";
    let app = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or_else(|| bad("no raw <AppendedData> section"))?;
    let head = std::str::from_utf8(&bytes[..app]).map_err(|_| bad("header is not UTF-8"))?;
    if !head.contains("header_type=\"UInt64\"") {
        return Err(bad("only header_type=\"UInt64\" is supported"));
    }
    if !head.contains("byte_order=\"LittleEndian\"") {
        return Err(bad("only little-endian files are supported"));
    }
    let underscore = bytes[app..]
        .iter()
        .position(|&b| b == b'_')
        .ok_or_else(|| bad("no '_' starting the appended data"))?;
    let data = &bytes[app + underscore + 1..];
    let provenance = head.find("<!-- pdsph provenance").and_then(|i| {
        let body = &head[i..];
        let end = body.find("-->")?;
        let pairs: Vec<(String, String)> = body[..end]
            .lines()
            .skip(1)
            .filter_map(|l| {
                l.split_once(": ")
                    .map(|(k, v)| (k.to_string(), v.to_string()))
            })
            .collect();
        Provenance::from_pairs(&pairs)
    });
    let section_of = |pos: usize| -> &'static str {
        let last = |t: &str| head[..pos].rfind(t);
        let cands = [
            ("field", last("<FieldData>"), last("</FieldData>")),
            ("point", last("<PointData>"), last("</PointData>")),
            ("points", last("<Points>"), last("</Points>")),
            ("cells", last("<Cells>"), last("</Cells>")),
        ];
        for (name, open, close) in cands {
            if let Some(o) = open
                && close.is_none_or(|c| c < o)
            {
                return name;
            }
        }
        "other"
    };
    let mut time = 0.0;
    let mut step = 0u64;
    let mut points: Option<Array> = None;
    let mut point_data = Vec::new();
    let mut pos = 0;
    while let Some(i) = head[pos..].find("<DataArray") {
        let start = pos + i;
        let end = start
            + head[start..]
                .find('>')
                .ok_or_else(|| bad("unterminated <DataArray"))?;
        let tag = &head[start..end];
        pos = end;
        let ty = attr(tag, "type").ok_or_else(|| bad("DataArray without type"))?;
        let name = attr(tag, "Name")
            .unwrap_or("")
            .replace("&quot;", "\"")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&");
        if attr(tag, "format") != Some("appended") {
            return Err(bad(&format!("array {name:?} is not in appended format")));
        }
        let off: usize = attr(tag, "offset")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("DataArray without offset"))?;
        let comps: usize = attr(tag, "NumberOfComponents")
            .and_then(|s| s.parse().ok())
            .unwrap_or(1);
        if off + 8 > data.len() {
            return Err(bad(&format!("array {name:?}: offset beyond the file")));
        }
        let len = u64::from_le_bytes(data[off..off + 8].try_into().unwrap()) as usize;
        if off + 8 + len > data.len() {
            return Err(bad(&format!("array {name:?}: data beyond the file")));
        }
        let values = Values::from_bytes(ty, &data[off + 8..off + 8 + len])
            .ok_or_else(|| bad(&format!("array {name:?}: type {ty} or length")))?;
        let array = Array {
            name: name.clone(),
            components: comps,
            values,
        };
        match section_of(start) {
            "field" => match (&name[..], &array.values) {
                ("TimeValue", Values::F64(v)) if !v.is_empty() => time = v[0],
                ("Step", Values::I64(v)) if !v.is_empty() => step = v[0] as u64,
                _ => {}
            },
            "point" => point_data.push(array),
            "points" => points = Some(array),
            _ => {}
        }
    }
    let points = points.ok_or_else(|| bad("no <Points>"))?;
    Ok(VtuFile {
        frame: Frame {
            time,
            step,
            points,
            point_data,
        },
        provenance,
    })
}

/// A time series of `.vtu` frames and their `.pvd` collection, rewritten after every frame so
/// an interrupted run can still be opened.
#[derive(Debug)]
pub struct FrameSeries {
    dir: PathBuf,
    stem: String,
    provenance: Provenance,
    entries: Vec<(f64, String)>,
}

impl FrameSeries {
    /// Frames `DIR/STEM_000000.vtu`, … and the collection `DIR/STEM.pvd`.
    pub fn new(dir: impl AsRef<Path>, stem: &str, provenance: Provenance) -> FrameSeries {
        FrameSeries {
            dir: dir.as_ref().to_path_buf(),
            stem: stem.to_string(),
            provenance,
            entries: Vec::new(),
        }
    }

    /// Continues a series after a restart at time `until`: the frames of an existing
    /// collection up to `until` are kept (their files are not touched), later ones dropped.
    pub fn resume(
        dir: impl AsRef<Path>,
        stem: &str,
        provenance: Provenance,
        until: f64,
    ) -> Result<FrameSeries, VtkError> {
        let mut s = FrameSeries::new(dir, stem, provenance);
        let pvd = s.pvd_path();
        if pvd.exists() {
            s.entries = read_pvd(&pvd)?
                .into_iter()
                .filter(|(t, _)| *t <= until)
                .collect();
        }
        Ok(s)
    }

    /// Frames written so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether none has been written.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The time of the last frame written.
    pub fn last_time(&self) -> Option<f64> {
        self.entries.last().map(|e| e.0)
    }

    /// The collection's path.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.stem))
    }

    /// Writes a frame and updates the collection; returns the frame's path.
    pub fn write(&mut self, frame: &Frame) -> Result<PathBuf, VtkError> {
        let name = format!("{}_{:06}.vtu", self.stem, self.entries.len());
        let path = self.dir.join(&name);
        write_vtu(&path, frame, &self.provenance)?;
        self.entries.push((frame.time, name));
        self.write_pvd()?;
        Ok(path)
    }

    fn write_pvd(&self) -> Result<(), VtkError> {
        let mut x = String::from("<?xml version=\"1.0\"?>\n");
        x.push_str(&provenance_comment(&self.provenance));
        x.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (t, f) in &self.entries {
            x.push_str(&format!(
                "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                xml_escape(f)
            ));
        }
        x.push_str("  </Collection>\n</VTKFile>\n");
        let p = self.pvd_path();
        fs::write(&p, x).map_err(|source| VtkError::Io { path: p, source })
    }
}

/// Reads the (time, file) entries of a `.pvd` collection.
pub fn read_pvd(path: impl AsRef<Path>) -> Result<Vec<(f64, String)>, VtkError> {
    let path = path.as_ref();
    let text = fs::read_to_string(path).map_err(|source| VtkError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for l in text.lines().filter(|l| l.contains("<DataSet")) {
        let t = attr(l, "timestep").and_then(|s| s.parse().ok());
        let f = attr(l, "file");
        match (t, f) {
            (Some(t), Some(f)) => out.push((t, f.to_string())),
            _ => {
                return Err(VtkError::Format {
                    path: path.to_path_buf(),
                    message: format!("bad DataSet line {l:?}"),
                });
            }
        }
    }
    Ok(out)
}
