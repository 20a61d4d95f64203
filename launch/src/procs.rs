//! Child processes: spawned so they die with the launcher (PR_SET_PDEATHSIG),
//! killed and reaped when the launcher is done or interrupted. No orphans.

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub use ikt_world::signals::{install as install_signal_handlers, interrupted};

pub use ikt_net::config::ZENOH_RUNTIME;

/// This executable as a child: zenoh on one thread (unless `ZENOH_RUNTIME` is set), killed with the launcher, in its own process group.
pub fn command(exe: &std::path::Path) -> Command {
    let mut c = Command::new(exe);
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        c.env("ZENOH_RUNTIME", ZENOH_RUNTIME);
    }
    // SAFETY: prctl and setpgid are async-signal-safe. The child dies with us,
    // and sits in its own process group, so a Ctrl-C at the terminal reaches
    // only the launcher, which then stops the world first (it writes what it
    // measured) and the robots after it.
    unsafe {
        c.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            libc::setpgid(0, 0);
            Ok(())
        });
    }
    c
}

/// Profiling one process of a lockstep: with `IKT_PROFILE_ROBOT0` set to a
/// command prefix (`valgrind --tool=callgrind --callgrind-out-file=/tmp/%p.out`),
/// robot 0 of a run and echo 0 of `ikt bench`'s bare lockstep run under it,
/// the other processes as usual (`scripts/profile-robot.sh`).
pub const PROFILE_ROBOT0: &str = "IKT_PROFILE_ROBOT0";

/// The command of robot process `id` (an agent or a bench echo): [`command`],
/// or for robot 0 the program of [`PROFILE_ROBOT0`] with this executable as its argument.
pub fn robot_command(exe: &std::path::Path, id: u16) -> Command {
    let prefix = std::env::var(PROFILE_ROBOT0).ok().filter(|_| id == 0);
    let mut words = prefix.as_deref().unwrap_or("").split_whitespace();
    match words.next() {
        Some(program) => {
            let mut c = command(std::path::Path::new(program));
            c.args(words).arg(exe);
            c
        }
        None => command(exe),
    }
}

/// The pid of a process whose arguments hold `words` in a row (found in
/// /proc): how a benchmark or a test finds one process of a run to kill.
pub fn pid_of(words: &[&str]) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let args: Vec<String> = cmd.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        if args.windows(words.len()).any(|w| w.iter().zip(words).all(|(a, b)| a == b)) {
            return Some(pid);
        }
    }
    None
}

/// A supervised child.
pub struct Proc {
    /// What it is, for messages.
    pub label: String,
    /// The process.
    pub child: Child,
    /// Its exit status, once reaped.
    pub status: Option<ExitStatus>,
}

impl Proc {
    /// Start `cmd` (stdin closed; stdout piped if `stdout`, else discarded).
    pub fn spawn(label: String, mut cmd: Command, stdout: bool) -> std::io::Result<Proc> {
        cmd.stdin(Stdio::null());
        if stdout {
            cmd.stdout(Stdio::piped());
        } else {
            cmd.stdout(Stdio::null());
        }
        let child = cmd.spawn()?;
        Ok(Proc { label, child, status: None })
    }

    /// Ask it to end (SIGTERM).
    pub fn terminate(&self) {
        // SAFETY: kill with a pid we spawned and have not reaped.
        if self.status.is_none() {
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Has it exited? (Reaps it if so.)
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// Kill it (SIGKILL) and reap it.
    pub fn kill(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Its piped stdout, once.
    pub fn take_stdout(&mut self) -> Option<ChildStdout> {
        self.child.stdout.take()
    }
}

/// A group of children that are all killed and reaped on drop.
#[derive(Default)]
pub struct Group {
    /// The children.
    pub procs: Vec<Proc>,
}

impl Group {
    /// Kill and reap every child.
    pub fn kill_all(&mut self) {
        for p in &mut self.procs {
            p.kill();
        }
    }

    /// Wait until every child exited or `limit` passed; then kill the rest.
    pub fn wait_all(&mut self, limit: Duration) {
        let end = Instant::now() + limit;
        while Instant::now() < end && self.procs.iter_mut().any(|p| p.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.kill_all();
    }
}

impl Drop for Group {
    fn drop(&mut self) {
        self.kill_all();
    }
}

/// Read lines from a child's stdout until one starts with the word `want` (or
/// EOF / timeout). Returns the reader for the rest of the stream and the
/// line's other words.
pub fn wait_for_line(
    out: ChildStdout,
    want: &str,
    limit: Duration,
    who: &str,
) -> Result<(BufReader<ChildStdout>, Vec<String>), String> {
    let (tx, rx) = std::sync::mpsc::channel();
    let wanted = want.to_string();
    let whom = who.to_string();
    std::thread::spawn(move || {
        let want = wanted;
        let who = whom;
        let mut r = BufReader::new(out);
        let mut line = String::new();
        loop {
            line.clear();
            match r.read_line(&mut line) {
                Ok(0) | Err(_) => {
                    let _ = tx.send(Err(format!("{who} exited before it was ready")));
                    return;
                }
                Ok(_) => {
                    let mut words = line.split_whitespace();
                    if words.next() == Some(want.as_str()) {
                        let rest = words.map(str::to_string).collect();
                        let _ = tx.send(Ok((r, rest)));
                        return;
                    }
                }
            }
        }
    });
    rx.recv_timeout(limit).map_err(|_| format!("no {want:?} from {who} within {limit:?}"))?
}
