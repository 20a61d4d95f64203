//! The one place a zenoh `Config` is built. Every session of the project comes
//! from here: multicast scouting off, endpoints explicit, loopback by default.

use crate::tls::{Guard, Identity, TlsDir};
use std::fmt;

/// The loopback endpoint used when the caller names none.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
const DEFAULT_HOST_PORT: &str = "127.0.0.1:7447";

/// The largest zenoh message a session accepts (bytes): a little over the
/// largest payload the protocol has (a hub's batch chunk), so an oversized one
/// never gets buffered whole.
pub const MAX_MESSAGE_SIZE: usize = ikt_wire::hub::MAX_BATCH + 4096;

/// The zenoh runtime every process of the project uses unless the user sets
/// `ZENOH_RUNTIME`: all of zenoh's work on one thread. It measured fastest
/// here (one lockstep message per robot per tick), and it keeps zenoh 1.10.2's
/// TLS link from reading and writing one stream from two threads at once,
/// which can corrupt memory (upstream issue eclipse-zenoh/zenoh#2557; seen
/// here as a TLS hub aborting under a flood on the multi-thread runtime).
pub const ZENOH_RUNTIME: &str =
    "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), net: (handover: app))";

/// Use [`ZENOH_RUNTIME`] in this process unless the user set their own. Call
/// it first thing in `main` (zenoh reads the variable when its runtime starts;
/// child processes inherit it).
pub fn default_zenoh_runtime() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", ZENOH_RUNTIME);
    }
}

/// How a session takes part in the zenoh network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The hub of a run (the world-server by default): routes between the robots,
    /// so every robot needs only one link and declarations arrive in order.
    Router,
    /// A robot, or a world behind an external zenohd: one link to a router.
    Client,
    /// A plain zenoh peer (gossip off), for tests and tools.
    Peer,
}

/// Endpoints of one session. `listen` and `connect` are zenoh locators such as
/// `tcp/127.0.0.1:7447`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Endpoints {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`, `tls/...`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
}

#[derive(Debug)]
/// A configuration that cannot be built, with the reason.
pub struct ConfigError(pub String);

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "zenoh config: {}", self.0)
    }
}

impl std::error::Error for ConfigError {}

/// Plain TCP, or TLS with mutual authentication and the hub's access control.
#[derive(Clone, Debug, Default)]
pub enum Security {
    /// `tcp/` links, every peer trusted (loopback, a network you own).
    #[default]
    Plain,
    /// `tls/` links; both ends show a certificate of the folder's CA.
    Tls(Tls),
}

/// A TLS identity, and for a hub the run it authorises.
#[derive(Clone, Debug)]
pub struct Tls {
    /// Where the certificates are.
    pub dir: TlsDir,
    /// Whose certificate this session shows.
    pub me: Identity,
    /// For a router: the run whose access rules it enforces (required).
    pub guard: Option<Guard>,
}

impl Security {
    /// What a `--tls DIR` option means for `me`: TLS if a folder is given.
    pub fn from_option(dir: Option<&std::path::Path>, me: Identity, guard: Option<Guard>) -> Security {
        match dir {
            None => Security::Plain,
            Some(d) => Security::Tls(Tls { dir: TlsDir::new(d), me, guard }),
        }
    }

    /// The link scheme endpoints must use.
    pub fn scheme(&self) -> &'static str {
        match self {
            Security::Plain => "tcp/",
            Security::Tls(_) => "tls/",
        }
    }

    /// An endpoint of this scheme for `host:port`.
    pub fn endpoint(&self, host_port: &str) -> String {
        format!("{}{host_port}", self.scheme())
    }
}

fn check_endpoint(e: &str, security: &Security) -> Result<(), ConfigError> {
    let scheme = security.scheme();
    let rest = e.strip_prefix(scheme).ok_or_else(|| {
        ConfigError(match security {
            Security::Plain if e.starts_with("tls/") => format!("endpoint {e:?} is TLS: give --tls DIR"),
            Security::Plain => format!("endpoint {e:?} must start with tcp/ (or tls/ with --tls DIR)"),
            Security::Tls(_) => format!("endpoint {e:?}: with --tls every endpoint is tls/HOST:PORT"),
        })
    })?;
    if !rest.contains(':') {
        return Err(ConfigError(format!("endpoint {e:?} needs host:port")));
    }
    Ok(())
}

/// zenoh's own limits on sessions (`transport/unicast/max_sessions`) and on
/// handshakes under way (`accept_pending`): a session that serves more
/// clients than these raises them (see [`zenoh_config_serving`]).
pub const ZENOH_MAX_SESSIONS: usize = 1000;
/// zenoh's default `transport/unicast/accept_pending`.
pub const ZENOH_ACCEPT_PENDING: usize = 100;

/// How long a link may go without a word from the other side before it is
/// given up (`transport/link/tx/lease`; zenoh's default is 10 s, with a
/// keep-alive every quarter of it). A world busy with 1 500 processes
/// joining on 2 cores sent no keep-alive for longer than 10 s: in `ikt bench
/// --hubs` 560, 619 and 1 413 of 1 500 directly linked robots lost the world
/// at the start with zenoh's lease, none in two runs with this one,
/// alternated. A process that dies closes its TCP link at once, so the
/// longer lease only delays noticing a peer the network has cut off.
pub const LEASE_MS: u64 = 60_000;

/// Build the project's zenoh configuration.
pub fn zenoh_config(role: Role, endpoints: &Endpoints, security: &Security) -> Result<zenoh::Config, ConfigError> {
    zenoh_config_serving(role, endpoints, security, 0)
}

/// [`zenoh_config`] for a session that `clients` sessions connect to (the
/// world, a host hub): its session and pending-handshake limits are sized so
/// that all of them may connect at once, with room for viewers and tools,
/// and a handshake may take as long as a loaded machine needs.
pub fn zenoh_config_serving(
    role: Role,
    endpoints: &Endpoints,
    security: &Security,
    clients: usize,
) -> Result<zenoh::Config, ConfigError> {
    for e in endpoints.listen.iter().chain(&endpoints.connect) {
        check_endpoint(e, security)?;
    }
    let (mode, listen, connect) = match role {
        Role::Router => {
            let listen = if endpoints.listen.is_empty() {
                vec![security.endpoint(DEFAULT_HOST_PORT)]
            } else {
                endpoints.listen.clone()
            };
            ("router", listen, endpoints.connect.clone())
        }
        Role::Client => {
            let connect = if endpoints.connect.is_empty() {
                vec![security.endpoint(DEFAULT_HOST_PORT)]
            } else {
                endpoints.connect.clone()
            };
            ("client", vec![], connect)
        }
        Role::Peer => ("peer", endpoints.listen.clone(), endpoints.connect.clone()),
    };
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialize");
    let set =
        |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| ConfigError(format!("{k}: {e}")));
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    set(&mut c, "listen/endpoints", &json(&listen))?;
    set(&mut c, "connect/endpoints", &json(&connect))?;
    // Never scout out of the machine, never wait for scouting.
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/delay", "0")?;
    // Routing goes through the hub; gossip would only add links and traffic.
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // Bound what one message may cost a receiver (zenoh's default is 1 GiB);
    // our largest payload is `codec::MAX_PAYLOAD`.
    set(&mut c, "transport/link/rx/max_message_size", &MAX_MESSAGE_SIZE.to_string())?;
    // Keep retrying a connect for a while, so robots may start before the hub is up.
    if role == Role::Client {
        // A minute: with a thousand robots starting at once on two cores a
        // handshake can wait that long for the hub's CPU.
        set(&mut c, "connect/timeout_ms", "60000")?;
        set(&mut c, "transport/unicast/open_timeout", "60000")?;
        set(&mut c, "connect/exit_on_failure", "true")?;
    }
    if clients + 64 > ZENOH_MAX_SESSIONS {
        set(&mut c, "transport/unicast/max_sessions", &(clients + 64).to_string())?;
    }
    if clients + 16 > ZENOH_ACCEPT_PENDING {
        set(&mut c, "transport/unicast/accept_pending", &(clients + 16).to_string())?;
        // Hundreds of processes starting together on a few cores: a handshake
        // waits for CPU, not for the network.
        set(&mut c, "transport/unicast/accept_timeout", "60000")?;
    }
    set(&mut c, "transport/link/tx/lease", &LEASE_MS.to_string())?;
    if let Security::Tls(tls) = security {
        secure(&mut c, role, tls)?;
    }
    Ok(c)
}

/// Mutual TLS on every link, and for a hub the run's access control.
fn secure(c: &mut zenoh::Config, role: Role, tls: &Tls) -> Result<(), ConfigError> {
    let [ca, cert, key] = tls.dir.files(tls.me).map_err(ConfigError)?;
    let path = |p: &std::path::Path| serde_json::to_string(&p.display().to_string()).expect("strings serialize");
    let set =
        |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| ConfigError(format!("{k}: {e}")));
    set(c, "transport/link/tls/root_ca_certificate", &path(&ca))?;
    // The same identity whichever side of a link this session is on.
    set(c, "transport/link/tls/listen_certificate", &path(&cert))?;
    set(c, "transport/link/tls/listen_private_key", &path(&key))?;
    set(c, "transport/link/tls/connect_certificate", &path(&cert))?;
    set(c, "transport/link/tls/connect_private_key", &path(&key))?;
    set(c, "transport/link/tls/enable_mtls", "true")?;
    // The hub's certificate must name the host a session dials.
    set(c, "transport/link/tls/verify_name_on_connect", "true")?;
    if role == Role::Router {
        let guard = tls
            .guard
            .as_ref()
            .ok_or_else(|| ConfigError("a TLS hub needs the run it authorises (its name and robot count)".into()))?;
        if !tls.me.serves() {
            return Err(ConfigError(format!("{} cannot be a hub: only the world or a router serves", tls.me)));
        }
        set(c, "access_control", &guard.access_control().to_string())?;
    }
    Ok(())
}

/// An endpoint of `security`'s scheme on 127.0.0.1 with port 0: the OS picks
/// a free port as the listener binds, so nothing can take it in between. The
/// session that listens says which port it got (`ZenohTransport::listening`).
pub fn loopback_any(security: &Security) -> String {
    security.endpoint("127.0.0.1:0")
}

/// The endpoints a session actually listens on (port 0 resolved), as the
/// strings a peer passes to `connect`.
pub fn listening(session: &zenoh::Session) -> Vec<String> {
    use zenoh::Wait;
    session.info().locators().wait().iter().map(|l| l.to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_is_loopback_and_silent() {
        let c = zenoh_config(Role::Router, &Endpoints::default(), &Security::Plain).unwrap();
        let get = |c: &zenoh::Config, k: &str| c.get_json(k).unwrap();
        assert_eq!(get(&c, "listen/endpoints"), r#"["tcp/127.0.0.1:7447"]"#);
        assert_eq!(get(&c, "scouting/multicast/enabled"), "false");
        assert_eq!(get(&c, "scouting/gossip/enabled"), "false");
        assert_eq!(get(&c, "scouting/delay"), "0");
        assert_eq!(get(&c, "mode"), r#""router""#);
        assert_eq!(get(&c, "transport/link/rx/max_message_size"), MAX_MESSAGE_SIZE.to_string());
        let c = zenoh_config(
            Role::Client,
            &Endpoints { listen: vec![], connect: vec!["tcp/10.1.2.3:9000".into()] },
            &Security::Plain,
        )
        .unwrap();
        assert_eq!(get(&c, "mode"), r#""client""#);
        assert_eq!(get(&c, "connect/endpoints"), r#"["tcp/10.1.2.3:9000"]"#);
        assert_eq!(get(&c, "transport/unicast/open_timeout"), "60000");
        assert_eq!(get(&c, "transport/link/tx/lease"), LEASE_MS.to_string());
        // Sized for its clients only when they pass zenoh's defaults.
        let small = zenoh_config_serving(Role::Router, &Endpoints::default(), &Security::Plain, 40).unwrap();
        assert_eq!(get(&small, "transport/unicast/max_sessions"), ZENOH_MAX_SESSIONS.to_string());
        let big = zenoh_config_serving(Role::Router, &Endpoints::default(), &Security::Plain, 1500).unwrap();
        assert_eq!(get(&big, "transport/unicast/max_sessions"), "1564");
        assert_eq!(get(&big, "transport/unicast/accept_pending"), "1516");
        assert!(zenoh_config(
            Role::Peer,
            &Endpoints { listen: vec!["udp/1.2.3.4:5".into()], connect: vec![] },
            &Security::Plain
        )
        .is_err());
    }
}
