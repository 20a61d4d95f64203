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
        ("ikt-launch", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent"][..]),
        ("ikt-fuzz", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent"][..]),
        ("ikt-examples", &["ikt-wire", "ikt-bt", "ikt-net", "ikt-world", "ikt-agent", "ikt-launch"][..]),
        ("ikt-python", &["ikt-net", "ikt-world", "ikt-launch"][..]),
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
