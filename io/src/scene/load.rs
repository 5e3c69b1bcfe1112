//! Reading a scene: bytes → UTF-8 → TOML with spans → sweep cases → typed model → validation.
//!
//! Sweep overrides are spliced into the *spanned* document (the override value keeps the span
//! it has in the `[[sweep]]` table), so an error caused by a swept value points at that value.

use super::diagnostic::{Diagnostic, Finding, Location, SceneError, Severity};
use super::model::SceneFile;
use super::validate;
use serde::de::IntoDeserializer;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The text of a scene file and its hash.
#[derive(Clone, Debug)]
pub struct SceneSource {
    /// The file as given.
    pub file: PathBuf,
    /// Its text.
    pub text: String,
    /// SHA-256 of its bytes, lowercase hex (as `sha256sum` prints it).
    pub sha256: String,
}

impl SceneSource {
    /// Reads a scene file. Unreadable files and non-UTF-8 bytes are errors.
    pub fn read(file: impl AsRef<Path>) -> Result<SceneSource, SceneError> {
        let file = file.as_ref().to_path_buf();
        let bytes = std::fs::read(&file).map_err(|source| SceneError::Unreadable {
            file: file.clone(),
            source,
        })?;
        Self::from_bytes(file, bytes)
    }

    /// A scene from bytes (the file name is used in messages and to resolve relative paths).
    pub fn from_bytes(file: PathBuf, bytes: Vec<u8>) -> Result<SceneSource, SceneError> {
        let sha256 = hex(&Sha256::digest(&bytes));
        match String::from_utf8(bytes) {
            Ok(text) => Ok(SceneSource { file, text, sha256 }),
            Err(e) => {
                let good = e.utf8_error().valid_up_to();
                let text = std::str::from_utf8(&e.as_bytes()[..good]).unwrap_or("");
                Err(SceneError::NotUtf8 {
                    location: Location::of_offset(text, good),
                    file,
                })
            }
        }
    }

    /// A scene from text.
    pub fn from_text(file: impl Into<PathBuf>, text: &str) -> SceneSource {
        SceneSource {
            file: file.into(),
            text: text.to_string(),
            sha256: hex(&Sha256::digest(text.as_bytes())),
        }
    }

    /// The folder relative paths in the scene are resolved against.
    pub fn base_dir(&self) -> PathBuf {
        self.file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
    }
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// One key override of a sweep case.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Dotted key path.
    pub key: String,
    /// Index of the sweep axis.
    pub axis: usize,
    /// Index of the value on that axis.
    pub value: usize,
}

/// One case of a scene: the scene as written (no overrides) or one point of the sweep.
#[derive(Clone, Debug)]
pub struct Case {
    /// `None` for the scene as written; otherwise the labels of the axis values joined by `-`.
    pub label: Option<String>,
    /// The overrides of this case.
    pub overrides: Vec<Override>,
    /// The typed, validated scene of this case.
    pub scene: SceneFile,
}

/// A scene file read, parsed and validated in every case (phase 1: no particle created).
#[derive(Clone, Debug)]
pub struct Scene {
    /// Its source.
    pub source: SceneSource,
    /// The scene as written, then each sweep case.
    pub cases: Vec<Case>,
    /// Warnings found (errors make loading fail).
    pub warnings: Vec<Diagnostic>,
}

impl Scene {
    /// Reads, parses and validates `file` (every sweep case).
    pub fn load(file: impl AsRef<Path>) -> Result<Scene, SceneError> {
        Self::from_source(SceneSource::read(file)?)
    }

    /// Parses and validates a source.
    pub fn from_source(source: SceneSource) -> Result<Scene, SceneError> {
        let mut diags = Vec::new();
        let root = match DeTable::parse(&source.text) {
            Ok(t) => t,
            Err(e) => {
                diags.push(Diagnostic {
                    severity: Severity::Error,
                    file: source.file.clone(),
                    case: None,
                    path: String::new(),
                    location: e.span().map(|s| Location::of_offset(&source.text, s.start)),
                    message: format!("TOML syntax: {}", e.message().trim()),
                    expected: None,
                });
                return Err(SceneError::Invalid { diagnostics: diags });
            }
        };
        let axes = match sweep_axes(&root, &source, &mut diags) {
            Some(a) => a,
            None => return Err(SceneError::Invalid { diagnostics: diags }),
        };
        let mut cases = Vec::new();
        let mut plans: Vec<(Option<String>, Vec<Override>)> = vec![(None, Vec::new())];
        plans.extend(case_plans(&axes));
        for (label, overrides) in plans {
            let mut doc = root.clone();
            let mut ok = true;
            for o in &overrides {
                if let Err(msg) = axes[o.axis].apply(doc.get_mut(), o.value) {
                    diags.push(Diagnostic {
                        severity: Severity::Error,
                        file: source.file.clone(),
                        case: label.clone(),
                        path: format!("sweep[{}].key", o.axis),
                        location: Some(Location::of_offset(
                            &source.text,
                            axes[o.axis].key_span.start,
                        )),
                        message: msg,
                        expected: Some(
                            "the dotted path of a key of the scene (with merge = true, of a table)"
                                .into(),
                        ),
                    });
                    ok = false;
                }
            }
            if !ok {
                continue;
            }
            let spanned = doc.clone();
            let parsed: Result<SceneFile, _> =
                serde_path_to_error::deserialize(doc.into_deserializer());
            match parsed {
                Err(e) => {
                    let path = e.path().to_string();
                    let inner = e.into_inner();
                    let path = if path == "." { String::new() } else { path };
                    let span = inner
                        .span()
                        .or_else(|| lookup_span(spanned.get_ref(), &path, spanned.span()));
                    diags.push(Diagnostic {
                        severity: Severity::Error,
                        file: source.file.clone(),
                        case: label.clone(),
                        location: span.map(|s| Location::of_offset(&source.text, s.start)),
                        path,
                        message: inner.message().trim().to_string(),
                        expected: None,
                    });
                }
                Ok(scene) => {
                    let found = validate::validate(&scene, &source);
                    for f in found.items {
                        diags.push(place(&source, &spanned, label.clone(), f));
                    }
                    cases.push(Case {
                        label: label.clone(),
                        overrides: overrides.clone(),
                        scene,
                    });
                }
            }
        }
        dedup_across_cases(&mut diags);
        if diags.iter().any(Diagnostic::is_error) {
            return Err(SceneError::Invalid { diagnostics: diags });
        }
        Ok(Scene {
            source,
            cases,
            warnings: diags,
        })
    }

    /// The case labelled `label` (`None`: the scene as written).
    pub fn case(&self, label: Option<&str>) -> Option<&Case> {
        self.cases.iter().find(|c| c.label.as_deref() == label)
    }

    /// Sweep cases only (without the scene as written), or the scene as written if there is no
    /// sweep.
    pub fn runs(&self) -> Vec<&Case> {
        if self.cases.len() > 1 {
            self.cases[1..].iter().collect()
        } else {
            self.cases.iter().collect()
        }
    }

    /// Places findings of a later phase (particle generation) in the file of `case`.
    pub fn place(&self, case: &Case, findings: Vec<Finding>) -> Vec<Diagnostic> {
        let Ok(mut root) = DeTable::parse(&self.source.text) else {
            return Vec::new();
        };
        let axes = sweep_axes(&root, &self.source, &mut Vec::new()).unwrap_or_default();
        for o in &case.overrides {
            if let Some(a) = axes.get(o.axis) {
                let _ = a.apply(root.get_mut(), o.value);
            }
        }
        findings
            .into_iter()
            .map(|f| place(&self.source, &root, case.label.clone(), f))
            .collect()
    }
}

/// Keeps one copy of a finding that every case repeats (same path, message and location).
fn dedup_across_cases(diags: &mut Vec<Diagnostic>) {
    let mut seen: Vec<(String, String, Option<Location>, Severity)> = Vec::new();
    diags.retain(|d| {
        let key = (d.path.clone(), d.message.clone(), d.location, d.severity);
        if seen.contains(&key) {
            false
        } else {
            seen.push(key);
            true
        }
    });
}

fn place(
    source: &SceneSource,
    doc: &Spanned<DeTable<'_>>,
    case: Option<String>,
    f: Finding,
) -> Diagnostic {
    let span = lookup_span(doc.get_ref(), &f.path, doc.span());
    Diagnostic {
        severity: f.severity,
        file: source.file.clone(),
        case,
        path: f.path,
        location: span.map(|s| Location::of_offset(&source.text, s.start)),
        message: f.message,
        expected: f.expected,
    }
}

struct Axis<'i> {
    key: String,
    key_span: std::ops::Range<usize>,
    values: Vec<Spanned<DeValue<'i>>>,
    labels: Vec<String>,
    /// `merge = true`: each value is a table of keys set in the table at `key` (nested tables
    /// merged in turn), the rest of that table as written.
    merge: bool,
}

impl Default for Axis<'_> {
    fn default() -> Self {
        Axis {
            key: String::new(),
            key_span: 0..0,
            values: Vec::new(),
            labels: Vec::new(),
            merge: false,
        }
    }
}

impl<'i> Axis<'i> {
    /// Sets this axis's value `j` in `doc`: in place of the value at its key, or merged into
    /// the table there.
    fn apply(&self, doc: &mut DeTable<'i>, j: usize) -> Result<(), String> {
        let value = self.values[j].clone();
        if !self.merge {
            return set_path(doc, &self.key, value);
        }
        let key = &self.key;
        let last = key.rsplit('.').next().unwrap_or(key);
        let Some(DeValue::Table(table)) =
            parent_table(doc, key)?.get_mut(last).map(|v| v.get_mut())
        else {
            return Err(format!(
                "sweep key {key:?} with merge = true: the scene has no table {key:?} to merge into"
            ));
        };
        match value.into_inner() {
            DeValue::Table(entries) => {
                merge_into(table, entries);
                Ok(())
            }
            _ => Err(format!(
                "sweep key {key:?} with merge = true: value {j} is not a table"
            )),
        }
    }
}

/// Sets each entry of `entries` in `table`; where both hold a table under the same key, the
/// entry's keys are merged into it instead.
fn merge_into<'i>(table: &mut DeTable<'i>, entries: DeTable<'i>) {
    for (k, v) in entries {
        match table.get_mut(k.get_ref().as_ref()) {
            Some(old) if old.get_ref().is_table() && v.get_ref().is_table() => {
                if let (DeValue::Table(old), DeValue::Table(new)) = (old.get_mut(), v.into_inner())
                {
                    merge_into(old, new);
                }
            }
            Some(old) => *old = v,
            None => {
                table.insert(k, v);
            }
        }
    }
}

/// Reads the `[[sweep]]` axes from the spanned document (their typed check is the model's).
fn sweep_axes<'i>(
    root: &Spanned<DeTable<'i>>,
    source: &SceneSource,
    diags: &mut Vec<Diagnostic>,
) -> Option<Vec<Axis<'i>>> {
    let Some(sweep) = root.get_ref().get("sweep") else {
        return Some(Vec::new());
    };
    let mut err = |span: std::ops::Range<usize>, path: String, msg: &str, exp: &str| {
        diags.push(Diagnostic {
            severity: Severity::Error,
            file: source.file.clone(),
            case: None,
            path,
            location: Some(Location::of_offset(&source.text, span.start)),
            message: msg.into(),
            expected: Some(exp.into()),
        });
    };
    let Some(arr) = sweep.get_ref().as_array() else {
        err(
            sweep.span(),
            "sweep".into(),
            "not an array of tables",
            "[[sweep]] tables",
        );
        return None;
    };
    let mut axes = Vec::new();
    for (i, item) in arr.iter().enumerate() {
        let Some(t) = item.get_ref().as_table() else {
            err(
                item.span(),
                format!("sweep[{i}]"),
                "not a table",
                "a [[sweep]] table",
            );
            return None;
        };
        let key = t
            .get("key")
            .and_then(|k| k.get_ref().as_str().map(|s| (s, k.span())));
        let Some((key, key_span)) = key else {
            err(
                item.span(),
                format!("sweep[{i}].key"),
                "missing or not a string",
                "key = \"a.b.c\"",
            );
            return None;
        };
        let values = t.get("values").and_then(|v| v.get_ref().as_array());
        let Some(values) = values else {
            err(
                item.span(),
                format!("sweep[{i}].values"),
                "missing or not an array",
                "values = [...]",
            );
            return None;
        };
        if values.is_empty() {
            err(
                item.span(),
                format!("sweep[{i}].values"),
                "no values",
                "at least one value",
            );
            return None;
        }
        let last = key.rsplit('.').next().unwrap_or(key).to_string();
        let labels: Vec<String> = match t.get("labels").and_then(|l| l.get_ref().as_array()) {
            Some(l) => {
                let mut out = Vec::new();
                for (j, x) in l.iter().enumerate() {
                    match x.get_ref().as_str() {
                        Some(s) => out.push(s.to_string()),
                        None => {
                            err(
                                x.span(),
                                format!("sweep[{i}].labels[{j}]"),
                                "not a string",
                                "a label string",
                            );
                            return None;
                        }
                    }
                }
                if out.len() != values.len() {
                    err(
                        item.span(),
                        format!("sweep[{i}].labels"),
                        &format!("{} labels for {} values", out.len(), values.len()),
                        "one label per value",
                    );
                    return None;
                }
                out
            }
            None => values
                .iter()
                .enumerate()
                .map(|(j, v)| match v.get_ref() {
                    DeValue::String(s) => format!("{last}={s}"),
                    DeValue::Integer(x) => format!("{last}={}", x.as_str()),
                    DeValue::Float(x) => format!("{last}={}", x.as_str()),
                    DeValue::Boolean(b) => format!("{last}={b}"),
                    _ => format!("{last}#{j}"),
                })
                .collect(),
        };
        for (j, l) in labels.iter().enumerate() {
            if l.is_empty()
                || !l
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_=.#+".contains(c))
            {
                err(
                    item.span(),
                    format!("sweep[{i}].labels[{j}]"),
                    &format!("label {l:?} cannot name a case"),
                    "letters, digits and - _ = . # +",
                );
                return None;
            }
            if labels[..j].contains(l) {
                err(
                    item.span(),
                    format!("sweep[{i}].labels[{j}]"),
                    &format!("label {l:?} repeats"),
                    "distinct labels",
                );
                return None;
            }
        }
        let merge = match t.get("merge") {
            None => false,
            Some(m) => match m.get_ref() {
                DeValue::Boolean(b) => *b,
                _ => {
                    err(
                        m.span(),
                        format!("sweep[{i}].merge"),
                        "not a boolean",
                        "merge = true (each value a table of keys set in the table at `key`) \
                         or false",
                    );
                    return None;
                }
            },
        };
        let not_a_table = values
            .iter()
            .enumerate()
            .find(|(_, v)| !v.get_ref().is_table());
        if let (true, Some((j, v))) = (merge, not_a_table) {
            err(
                v.span(),
                format!("sweep[{i}].values[{j}]"),
                "not a table, with merge = true",
                &format!("a table of keys to set in {key}"),
            );
            return None;
        }
        axes.push(Axis {
            key: key.to_string(),
            key_span,
            values: values.iter().cloned().collect(),
            labels,
            merge,
        });
    }
    Some(axes)
}

/// The product of the axes, first axis slowest.
fn case_plans(axes: &[Axis<'_>]) -> Vec<(Option<String>, Vec<Override>)> {
    if axes.is_empty() {
        return Vec::new();
    }
    let mut out: Vec<(Vec<String>, Vec<Override>)> = vec![(Vec::new(), Vec::new())];
    for (i, a) in axes.iter().enumerate() {
        let mut next = Vec::new();
        for (labels, ov) in &out {
            for j in 0..a.values.len() {
                let mut l = labels.clone();
                l.push(a.labels[j].clone());
                let mut o = ov.clone();
                o.push(Override {
                    key: a.key.clone(),
                    axis: i,
                    value: j,
                });
                next.push((l, o));
            }
        }
        out = next;
    }
    out.into_iter()
        .map(|(l, o)| (Some(l.join("-")), o))
        .collect()
}

/// Sets the dotted `key` of `doc` to `value`; the parent table must exist.
fn set_path<'i>(
    doc: &mut DeTable<'i>,
    key: &str,
    value: Spanned<DeValue<'i>>,
) -> Result<(), String> {
    let table = parent_table(doc, key)?;
    let last = key.rsplit('.').next().unwrap_or(key);
    let span = value.span();
    match table.get_mut(last) {
        Some(v) => *v = value,
        None => {
            table.insert(
                Spanned::new(span, std::borrow::Cow::Owned(last.to_string())),
                value,
            );
        }
    }
    Ok(())
}

/// The table that holds the last part of the dotted `key`.
fn parent_table<'d, 'i>(
    doc: &'d mut DeTable<'i>,
    key: &str,
) -> Result<&'d mut DeTable<'i>, String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) || parts[0] == "sweep" {
        return Err(format!("sweep key {key:?} is not a key path of the scene"));
    }
    let mut table = doc;
    for (k, p) in parts[..parts.len() - 1].iter().enumerate() {
        let next = table.get_mut(*p).map(|v| v.get_mut());
        table = match next {
            Some(DeValue::Table(t)) => t,
            _ => {
                return Err(format!(
                    "sweep key {key:?}: the scene has no table {:?}",
                    parts[..=k].join(".")
                ));
            }
        };
    }
    Ok(table)
}

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(path: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        if part.is_empty() {
            continue;
        }
        let (head, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !head.is_empty() {
            out.push(Seg::Key(head));
        }
        while let Some(end) = rest.find(']') {
            if let Ok(i) = rest[1..end].parse() {
                out.push(Seg::Index(i));
            }
            rest = &rest[end + 1..];
        }
    }
    out
}

/// The span of the deepest node on `path` that exists (the value of a key; the key itself
/// when the path ends at a key whose value is a table, so the message points at its header).
fn lookup_span(
    root: &DeTable<'_>,
    path: &str,
    root_span: std::ops::Range<usize>,
) -> Option<std::ops::Range<usize>> {
    let segs = segments(path);
    let mut span = root_span;
    let mut cur: Option<&DeValue<'_>> = None;
    let mut table: Option<&DeTable<'_>> = Some(root);
    for s in segs {
        match s {
            Seg::Key(k) => {
                let t = match (table, cur) {
                    (Some(t), None) => t,
                    (_, Some(DeValue::Table(t))) => t,
                    _ => break,
                };
                let Some((key, v)) = t.get_key_value(k) else {
                    break;
                };
                span = if v.get_ref().is_table() && key.span().start < v.span().start {
                    key.span()
                } else {
                    v.span()
                };
                cur = Some(v.get_ref());
                table = None;
            }
            Seg::Index(i) => {
                let Some(DeValue::Array(a)) = cur else {
                    break;
                };
                let Some(v) = a.get(i) else {
                    break;
                };
                span = v.span();
                cur = Some(v.get_ref());
            }
        }
    }
    if span.start >= span.end && span.start == 0 {
        return None;
    }
    Some(span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_split_into_keys_and_indices() {
        let s = segments("a.b[2].c[0][1]");
        let txt: Vec<String> = s
            .iter()
            .map(|x| match x {
                Seg::Key(k) => k.to_string(),
                Seg::Index(i) => format!("[{i}]"),
            })
            .collect();
        assert_eq!(txt, ["a", "b", "[2]", "c", "[0]", "[1]"]);
    }

    #[test]
    fn spans_of_nested_values() {
        let text = "x = 1\n[a]\nb = [1, 2, { c = 7 }]\n";
        let doc = DeTable::parse(text).unwrap();
        let s = lookup_span(doc.get_ref(), "a.b[2].c", doc.span()).unwrap();
        assert_eq!(&text[s.clone()], "7");
        assert_eq!(
            Location::of_offset(text, s.start),
            Location {
                line: 3,
                column: 18
            }
        );
        // A missing key falls back to its parent.
        let s = lookup_span(doc.get_ref(), "a.zz", doc.span()).unwrap();
        assert_eq!(Location::of_offset(text, s.start).line, 2);
    }
}
