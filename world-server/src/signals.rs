//! Ctrl-C and SIGTERM as a flag, so a process can end its run with what it
//! measured instead of dying mid-write. One place for every binary of the project.

use std::sync::atomic::{AtomicBool, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Catch SIGINT and SIGTERM from now on (they set the flag instead of killing).
pub fn install() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Has SIGINT or SIGTERM arrived since `install`?
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Ask the run to stop as Ctrl-C does (a library caller's own interrupt,
/// e.g. Python's KeyboardInterrupt): it ends with what it measured.
pub fn request_stop() {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Forget an earlier interrupt, so that the next run in this process runs.
pub fn clear() {
    INTERRUPTED.store(false, Ordering::SeqCst);
}
