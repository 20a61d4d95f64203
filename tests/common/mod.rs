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

/// Wait for `child` to exit, at most `limit`; the test fails naming `what` if it does not.
pub fn wait_exit(child: &mut Child, limit: std::time::Duration, what: &str) -> std::process::ExitStatus {
    let end = std::time::Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            return s;
        }
        assert!(std::time::Instant::now() < end, "{what} did not exit within {limit:?}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The first line of a hub process (`ikt world`, `ikt router`): `READY` and the
/// endpoints it listens on. Returns the first, the one to connect to.
pub fn ready(line: Option<std::io::Result<String>>, what: &str) -> String {
    let line = line.and_then(Result::ok).unwrap_or_default();
    let mut words = line.split_whitespace();
    assert_eq!(words.next(), Some("READY"), "{what} came up: {line:?}");
    words.next().unwrap_or_else(|| panic!("{what} names no endpoint: {line:?}")).to_string()
}
