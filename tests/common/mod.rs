//! What the integration tests that spawn `ikt` share.

use std::path::{Path, PathBuf};
use std::process::Child;

/// The `ikt` binary of this build.
pub const IKT: &str = env!("CARGO_BIN_EXE_ikt");

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A scenario of the repository.
pub fn scenario(name: &str) -> PathBuf {
    root().join("scenarios").join(name)
}

/// Kills its children when dropped, so a failing test leaves no process behind.
pub struct Kids(pub Vec<Child>);

impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
