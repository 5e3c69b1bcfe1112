//! A small argument parser shared by the example binaries (`--out DIR` and a few flags).

use std::path::PathBuf;

/// Parsed arguments: the output directory and the remaining `--flag value` pairs.
#[derive(Clone, Debug, Default)]
pub struct Args {
    /// `--out DIR` (default `out/<name>`).
    pub out: PathBuf,
    flags: Vec<(String, Option<String>)>,
}

impl Args {
    /// Parses `std::env::args()`. `known` lists the flags taking a value, `switches` those that
    /// do not; `--help` prints `usage` and exits.
    pub fn parse(
        name: &str,
        usage: &str,
        known: &[&str],
        switches: &[&str],
    ) -> Result<Self, String> {
        Self::parse_from(name, usage, known, switches, std::env::args().skip(1))
    }

    /// Parses the given arguments.
    pub fn parse_from(
        name: &str,
        usage: &str,
        known: &[&str],
        switches: &[&str],
        args: impl IntoIterator<Item = String>,
    ) -> Result<Self, String> {
        let mut out = PathBuf::from("out").join(name);
        let mut flags = Vec::new();
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            if a == "-h" || a == "--help" {
                println!("{usage}");
                std::process::exit(0);
            }
            if a == "--out" {
                out = it.next().ok_or("--out needs a directory")?.into();
            } else if known.contains(&a.as_str()) {
                let v = it.next().ok_or_else(|| format!("{a} needs a value"))?;
                flags.push((a, Some(v)));
            } else if switches.contains(&a.as_str()) {
                flags.push((a, None));
            } else {
                return Err(format!("unknown argument {a:?} (try --help)"));
            }
        }
        Ok(Self { out, flags })
    }

    /// Whether a switch was given.
    pub fn has(&self, flag: &str) -> bool {
        self.flags.iter().any(|(f, _)| f == flag)
    }

    /// The value of a flag, parsed.
    pub fn get<V: std::str::FromStr>(&self, flag: &str) -> Result<Option<V>, String> {
        match self.flags.iter().rev().find(|(f, _)| f == flag) {
            Some((_, Some(v))) => v
                .parse()
                .map(Some)
                .map_err(|_| format!("{flag}: cannot read {v:?}")),
            _ => Ok(None),
        }
    }

    /// A comma-separated list.
    pub fn list<V: std::str::FromStr>(&self, flag: &str) -> Result<Option<Vec<V>>, String> {
        match self.flags.iter().rev().find(|(f, _)| f == flag) {
            Some((_, Some(v))) => v
                .split(',')
                .map(|s| {
                    s.trim()
                        .parse()
                        .map_err(|_| format!("{flag}: cannot read {s:?}"))
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
            _ => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_out_flags_and_lists() {
        let a = Args::parse_from(
            "x",
            "",
            &["--n"],
            &["--f32"],
            ["--out", "d", "--n", "1,2", "--f32"].map(String::from),
        )
        .unwrap();
        assert_eq!(a.out, PathBuf::from("d"));
        assert!(a.has("--f32"));
        assert_eq!(a.list::<usize>("--n").unwrap(), Some(vec![1, 2]));
        assert!(Args::parse_from("x", "", &[], &[], ["--bogus".to_string()]).is_err());
        let a = Args::parse_from("x", "", &["--n"], &[], ["--n", "q"].map(String::from)).unwrap();
        assert!(a.get::<usize>("--n").is_err());
    }
}
