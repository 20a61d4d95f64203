//! The dependency rule of ARCHITECTURE.md, checked on the workspace as
//! `cargo metadata` resolves it: which crate of the workspace may use which,
//! and that the wire and the behavior-tree engine build without a network.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

fn metadata() -> serde_json::Value {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    // This platform's graph: what a build here compiles (and no download of
    // crates only other platforms use).
    let rustc = Command::new("rustc").arg("-vV").output().expect("rustc -vV");
    let host = String::from_utf8_lossy(&rustc.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .expect("rustc names its host");
    let o = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--offline", "--filter-platform", &host])
        .current_dir(&root)
        .output()
        .expect("cargo metadata runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("metadata is JSON")
}

#[test]
fn crates_depend_only_as_the_dependency_rule_says() {
    let m = metadata();
    let name_of: BTreeMap<String, String> = m["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap().to_string(), p["name"].as_str().unwrap().to_string()))
        .collect();
    let members: BTreeSet<String> =
        m["workspace_members"].as_array().unwrap().iter().map(|id| name_of[id.as_str().unwrap()].clone()).collect();
    // Normal (non-dev) dependencies by package, from the resolve graph.
    let mut deps: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for n in m["resolve"]["nodes"].as_array().unwrap() {
        let me = name_of[n["id"].as_str().unwrap()].clone();
        let normal =
            n["deps"].as_array().unwrap().iter().filter(|d| {
                d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null() || k["kind"] == "build")
            });
        deps.entry(me).or_default().extend(normal.map(|d| name_of[d["pkg"].as_str().unwrap()].clone()));
    }
    let allowed: BTreeMap<&str, &[&str]> = BTreeMap::from([
        ("ikt-wire", &[][..]),
        ("ikt-bt", &["ikt-wire"][..]),
        ("ikt-net", &["ikt-wire"][..]),
        ("ikt-world", &["ikt-wire", "ikt-bt", "ikt-net"][..]),
        ("ikt-agent", &["ikt-wire", "ikt-bt", "ikt-net"][..]),
        ("ikt-study", &["ikt-wire", "ikt-net", "ikt-world"][..]),
        ("ikt-launch", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent", "ikt-study"][..]),
        ("ikt-fuzz", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent"][..]),
        ("ikt-examples", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent", "ikt-study", "ikt-launch"][..]),
        ("ikt-python", &["ikt-net", "ikt-world", "ikt-study", "ikt-launch"][..]),
    ]);
    for member in &members {
        let rule = allowed.get(member.as_str()).unwrap_or_else(|| panic!("{member} is not in the dependency rule"));
        let inner: BTreeSet<&str> = deps[member].iter().map(String::as_str).filter(|d| members.contains(*d)).collect();
        for d in &inner {
            assert!(rule.contains(d), "{member} depends on {d}, which the dependency rule does not allow");
        }
    }
    // No network below the network crate: nothing zenoh or tokio in the
    // wire's or the engine's dependency closure.
    for base in ["ikt-wire", "ikt-bt"] {
        let mut seen = BTreeSet::new();
        let mut todo = vec![base.to_string()];
        while let Some(p) = todo.pop() {
            if seen.insert(p.clone()) {
                todo.extend(deps.get(&p).into_iter().flatten().cloned());
            }
        }
        let net: Vec<&String> = seen.iter().filter(|p| p.starts_with("zenoh") || p.starts_with("tokio")).collect();
        assert!(net.is_empty(), "{base} pulls in {net:?}");
        assert!(!seen.contains("ikt-net"), "{base} depends on the network crate");
    }
}

/// The top-level modules of a crate's `src/` (a file, or a folder with its
/// `mod.rs`) and which others each names through `crate::`.
fn module_uses(src: &std::path::Path) -> BTreeMap<String, BTreeSet<String>> {
    fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()) {
            if e.is_dir() {
                files(&e, out);
            } else if e.extension().is_some_and(|x| x == "rs") {
                out.push(e);
            }
        }
    }
    let mut all = vec![];
    files(src, &mut all);
    let top = |f: &std::path::Path| {
        let rel = f.strip_prefix(src).unwrap();
        let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
        first.trim_end_matches(".rs").to_string()
    };
    let modules: BTreeSet<String> = all.iter().map(|f| top(f)).collect();
    let mut uses: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &all {
        let me = top(f);
        let text = std::fs::read_to_string(f).unwrap();
        let entry = uses.entry(me.clone()).or_default();
        for (i, _) in text.match_indices("crate::") {
            let name: String = text[i + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if name != me && modules.contains(&name) {
                entry.insert(name);
            }
        }
    }
    uses
}

/// No two modules of the launcher or the study crate import each other,
/// directly or round a longer circle: each concept has one home and the
/// modules can be read bottom-up.
#[test]
fn no_module_of_the_launcher_or_the_study_crate_is_in_an_import_circle() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for krate in ["launch/src", "study/src"] {
        let uses = module_uses(&root.join(krate));
        assert!(uses.len() > 5, "{krate}: the modules were not found");
        // Depth-first search for a back edge, naming the circle found.
        fn visit<'a>(
            m: &'a str,
            uses: &'a BTreeMap<String, BTreeSet<String>>,
            path: &mut Vec<&'a str>,
            done: &mut BTreeSet<&'a str>,
        ) -> Option<String> {
            if let Some(at) = path.iter().position(|p| *p == m) {
                return Some(format!("{} -> {m}", path[at..].join(" -> ")));
            }
            if done.contains(m) {
                return None;
            }
            path.push(m);
            for n in uses.get(m).into_iter().flatten() {
                if let Some(circle) = visit(n, uses, path, done) {
                    return Some(circle);
                }
            }
            path.pop();
            done.insert(m);
            None
        }
        let mut done = BTreeSet::new();
        for m in uses.keys() {
            if let Some(circle) = visit(m, &uses, &mut vec![], &mut done) {
                panic!("{krate}: an import circle: {circle}");
            }
        }
    }
}
