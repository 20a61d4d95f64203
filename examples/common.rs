//! What the examples share: where the repository's scenarios are.

use std::path::PathBuf;

/// The repository root (the examples are run from anywhere).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A scenario of the repository, read and overridden like `ikt run --set`.
pub fn scenario(name: &str, sets: &[&str]) -> ikt_world::scenario::Scenario {
    let path = root().join("scenarios").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    ikt_world::scenario::Scenario::from_toml(&text, &sets).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
