//! Provenance: what every output file records about how it was made.
//!
//! Program and version, the git commit of the build (`unknown` without git), the SHA-256 of
//! the scene file (check it with `sha256sum scene.toml`), the sweep case, precision,
//! dimension, thread count and the active pipeline. No time stamp: the same inputs give
//! byte-identical files.

/// The provenance of one run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Provenance {
    /// Program name, e.g. `pdsph`.
    pub program: String,
    /// Program version (the workspace version).
    pub version: String,
    /// Git commit at build time, or `unknown`.
    pub git_commit: String,
    /// Scene file as given.
    pub scene_file: String,
    /// SHA-256 of the scene file's bytes.
    pub scene_sha256: String,
    /// Sweep case label, if any.
    pub case: Option<String>,
    /// `f32` or `f64`.
    pub precision: String,
    /// 1, 2 or 3.
    pub dimension: usize,
    /// Worker threads.
    pub threads: usize,
    /// Active pipeline stages.
    pub pipeline: Vec<String>,
}

/// The workspace version this crate was built as.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git commit this crate was built from, or `unknown`.
pub const GIT_COMMIT: &str = env!("PDSPH_GIT_COMMIT");

impl Provenance {
    /// Provenance of a run of `program` on a scene.
    pub fn new(
        program: &str,
        source: &crate::scene::SceneSource,
        case: Option<&str>,
        precision: &str,
        dimension: usize,
        threads: usize,
        pipeline: Vec<String>,
    ) -> Provenance {
        Provenance {
            program: program.to_string(),
            version: VERSION.to_string(),
            git_commit: GIT_COMMIT.to_string(),
            scene_file: source.file.display().to_string(),
            scene_sha256: source.sha256.clone(),
            case: case.map(str::to_string),
            precision: precision.to_string(),
            dimension,
            threads,
            pipeline,
        }
    }

    /// A fixed provenance for tests.
    pub fn for_test() -> Provenance {
        Provenance {
            program: "test".into(),
            version: VERSION.into(),
            git_commit: GIT_COMMIT.into(),
            scene_file: "test.toml".into(),
            scene_sha256: "0".repeat(64),
            case: None,
            precision: "f64".into(),
            dimension: 3,
            threads: 1,
            pipeline: vec!["explicit".into()],
        }
    }

    /// Key–value pairs in a fixed order (values free of newlines).
    pub fn pairs(&self) -> Vec<(&'static str, String)> {
        let clean = |s: &str| s.replace(['\n', '\r'], " ");
        vec![
            ("program", clean(&self.program)),
            ("version", clean(&self.version)),
            ("git_commit", clean(&self.git_commit)),
            ("scene_file", clean(&self.scene_file)),
            ("scene_sha256", clean(&self.scene_sha256)),
            ("case", clean(self.case.as_deref().unwrap_or("-"))),
            ("precision", clean(&self.precision)),
            ("dimension", self.dimension.to_string()),
            ("threads", self.threads.to_string()),
            ("pipeline", clean(&self.pipeline.join(" "))),
        ]
    }

    /// Parses [`Provenance::pairs`] back (as read from a file).
    pub fn from_pairs(pairs: &[(String, String)]) -> Option<Provenance> {
        let get = |k: &str| pairs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        Some(Provenance {
            program: get("program")?,
            version: get("version")?,
            git_commit: get("git_commit")?,
            scene_file: get("scene_file")?,
            scene_sha256: get("scene_sha256")?,
            case: get("case").filter(|c| c != "-"),
            precision: get("precision")?,
            dimension: get("dimension")?.parse().ok()?,
            threads: get("threads")?.parse().ok()?,
            pipeline: get("pipeline")?
                .split(' ')
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect(),
        })
    }
}
