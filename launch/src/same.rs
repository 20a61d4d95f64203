//! `ikt same A B`: do two runs of one scenario and seed have the same results?
//!
//! The determinism check a user runs after moving a run to other machines, a
//! transport or a thread count: `timeseries.csv` and `trees.json` byte for
//! byte, `summary.json` less the fields that depend on the layout
//! ([`ikt_world::metrics::layout_dependent_fields`]).

use std::path::{Path, PathBuf};

use serde_json::Value;

/// Arguments of `ikt same`.
#[derive(clap::Args)]
pub struct SameArgs {
    /// One run's output folder (`ikt run --out`)
    pub a: PathBuf,
    /// The other's
    pub b: PathBuf,
}

/// What the first difference between two runs is.
#[derive(Debug, PartialEq)]
pub enum Difference {
    /// A result file is missing or unreadable in one folder.
    Unreadable {
        /// The file's name.
        file: &'static str,
        /// Why it could not be read, with its path.
        reason: String,
    },
    /// `timeseries.csv` or `trees.json` differ; the first differing line (1-based).
    Lines {
        /// The file's name.
        file: &'static str,
        /// The first line that differs.
        line: usize,
    },
    /// `summary.json` differs at this JSON pointer.
    Summary {
        /// Where, as a JSON pointer.
        pointer: String,
        /// The value in the first run (shortened).
        a: String,
        /// The value in the second.
        b: String,
    },
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Difference::Unreadable { file, reason } => write!(f, "{file}: {reason}"),
            Difference::Lines { file, line } => write!(f, "{file} differs from line {line}"),
            Difference::Summary { pointer, a, b } => write!(f, "summary.json differs at {pointer}: {a} against {b}"),
        }
    }
}

/// The first difference between the runs in `a` and `b`, or `None` if their
/// results are the same.
pub fn compare(a: &Path, b: &Path) -> Option<Difference> {
    for file in ["timeseries.csv", "trees.json"] {
        let (x, y) = match (read(a, file), read(b, file)) {
            (Ok(x), Ok(y)) => (x, y),
            (Err(d), _) | (_, Err(d)) => return Some(d),
        };
        if x != y {
            let line = first_differing_line(&x, &y);
            return Some(Difference::Lines { file, line });
        }
    }
    let summary = |dir: &Path| -> Result<Value, Difference> {
        let bytes = read(dir, "summary.json")?;
        serde_json::from_slice(&bytes).map_err(|e| Difference::Unreadable {
            file: "summary.json",
            reason: format!("{}: {e}", dir.join("summary.json").display()),
        })
    };
    let (x, y) = match (summary(a), summary(b)) {
        (Ok(x), Ok(y)) => (x, y),
        (Err(d), _) | (_, Err(d)) => return Some(d),
    };
    let (x, y) = (ikt_world::metrics::comparable(x), ikt_world::metrics::comparable(y));
    first_differing_value("", &x, &y)
}

fn read(dir: &Path, file: &'static str) -> Result<Vec<u8>, Difference> {
    let p = dir.join(file);
    std::fs::read(&p).map_err(|e| Difference::Unreadable { file, reason: format!("{}: {e}", p.display()) })
}

fn first_differing_line(x: &[u8], y: &[u8]) -> usize {
    let common = x.iter().zip(y).take_while(|(p, q)| p == q).count();
    1 + x[..common].iter().filter(|&&c| c == b'\n').count()
}

/// Depth first, keys in order, so the answer is the same every time.
fn first_differing_value(at: &str, x: &Value, y: &Value) -> Option<Difference> {
    match (x, y) {
        (Value::Object(p), Value::Object(q)) => {
            let mut keys: Vec<&String> = p.keys().chain(q.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let here = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                match (p.get(k), q.get(k)) {
                    (Some(v), Some(w)) => first_differing_value(&here, v, w),
                    (v, w) => Some(Difference::Summary {
                        pointer: here,
                        a: v.map_or("(absent)".into(), short),
                        b: w.map_or("(absent)".into(), short),
                    }),
                }
            })
        }
        (Value::Array(p), Value::Array(q)) if p.len() == q.len() => {
            p.iter().zip(q).enumerate().find_map(|(i, (v, w))| first_differing_value(&format!("{at}/{i}"), v, w))
        }
        _ if x == y => None,
        _ => Some(Difference::Summary { pointer: at.to_string(), a: short(x), b: short(y) }),
    }
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// `ikt same`: exit code 0 if the results are the same, 1 naming the first difference.
pub fn main(a: &SameArgs) -> i32 {
    match compare(&a.a, &a.b) {
        None => {
            println!("same results: {} and {}", a.a.display(), a.b.display());
            0
        }
        Some(d) => {
            eprintln!("ikt same: {d}");
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn run_dir(ts: &str, trees: &str, summary: Value) -> tempfile::TempDir {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("timeseries.csv"), ts).unwrap();
        std::fs::write(d.path().join("trees.json"), trees).unwrap();
        std::fs::write(d.path().join("summary.json"), summary.to_string()).unwrap();
        d
    }

    #[test]
    fn layout_dependent_fields_may_differ_and_nothing_else() {
        let s = |wall: f64, collected: u64, world: Value| json!({"wall_seconds": wall, "collected": collected, "world": world});
        let a = run_dir("t\n1\n2\n", "[]", s(1.0, 5, json!({"cpu_seconds": 1.0})));
        let b = run_dir("t\n1\n2\n", "[]", s(9.0, 5, json!({"cpu_seconds": 3.0, "steady_ticks_per_second": 7.0})));
        assert_eq!(compare(a.path(), b.path()), None);

        let c = run_dir("t\n1\n2\n", "[]", s(1.0, 6, json!({})));
        let d = compare(a.path(), c.path()).unwrap();
        assert_eq!(d, Difference::Summary { pointer: "/collected".into(), a: "5".into(), b: "6".into() });

        let e = run_dir("t\n1\n3\n", "[]", s(1.0, 5, json!({})));
        assert_eq!(compare(a.path(), e.path()), Some(Difference::Lines { file: "timeseries.csv", line: 3 }));

        let f = run_dir("t\n1\n2\n", "[1]", s(1.0, 5, json!({})));
        assert_eq!(compare(a.path(), f.path()), Some(Difference::Lines { file: "trees.json", line: 1 }));
    }

    #[test]
    fn a_missing_file_or_a_bad_summary_is_named() {
        let a = run_dir("t\n", "[]", json!({}));
        let b = tempfile::tempdir().unwrap();
        let d = compare(a.path(), b.path()).unwrap();
        assert!(matches!(d, Difference::Unreadable { file: "timeseries.csv", .. }), "{d}");
        let c = run_dir("t\n", "[]", json!({}));
        std::fs::write(c.path().join("summary.json"), "{not json").unwrap();
        let d = compare(a.path(), c.path()).unwrap();
        assert!(matches!(d, Difference::Unreadable { file: "summary.json", .. }), "{d}");
    }

    #[test]
    fn nested_and_absent_fields_are_named_by_pointer() {
        let a = run_dir("", "", json!({"x": {"y": [1, 2]}, "only_a": true}));
        let b = run_dir("", "", json!({"x": {"y": [1, 3]}}));
        let d = compare(a.path(), b.path()).unwrap();
        assert_eq!(d, Difference::Summary { pointer: "/only_a".into(), a: "true".into(), b: "(absent)".into() });
        let c = run_dir("", "", json!({"x": {"y": [1, 3]}, "only_a": true}));
        let d = compare(a.path(), c.path()).unwrap();
        assert_eq!(d, Difference::Summary { pointer: "/x/y/1".into(), a: "2".into(), b: "3".into() });
    }
}
