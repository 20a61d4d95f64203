//! `ikt view`: a web viewer on 127.0.0.1. It subscribes over zenoh to a run's
//! `world/telemetry` (or plays back a recording) and streams every frame to
//! the page over a WebSocket. Every file the page needs is inside this binary.

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::response::{Html, IntoResponse};
use axum::routing::get;
use axum::Router;
use futures_util::{SinkExt, StreamExt};
use ikt_net::config::{Endpoints, Role, Security};
use ikt_net::tls::Identity;
use ikt_net::transport::{Subscription, Transport};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Key, Keys, Pattern, RunName};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::broadcast;

const PAGE: &str = include_str!("view/index.html");

#[derive(clap::Args, Debug, Clone)]
/// `ikt view`: watch a run in a browser, or replay a recording.
pub struct ViewArgs {
    /// Run name to watch live
    #[arg(long)]
    pub run: Option<String>,
    /// Endpoint of the run's hub (world-server or router)
    #[arg(long)]
    pub connect: Option<String>,
    /// Play back a recorded run (a folder with telemetry.jsonl) instead
    #[arg(long)]
    pub replay: Option<PathBuf>,
    #[arg(long, default_value_t = 8000)]
    /// Port of the page on 127.0.0.1
    pub port: u16,
    /// Certificate folder of a secured run (the viewer shows the observer certificate)
    #[arg(long)]
    pub tls: Option<PathBuf>,
}

/// Replay controls sent by the page.
#[derive(Default)]
struct Replay {
    frames: Vec<(u64, Arc<str>)>,
    pos: usize,
    playing: bool,
    speed: f64,
}

/// The most chart points kept for a page that joins a live run late: when
/// full, every other point is dropped, so the whole run stays in view.
const HISTORY: usize = 2000;

struct Hub {
    /// The latest stringBT tree of every robot seen (live), for pages that join late.
    trees: Mutex<std::collections::BTreeMap<u64, serde_json::Value>>,
    /// The run so far as chart points (tick, collected, counters), live only.
    history: Mutex<Vec<serde_json::Value>>,
    tx: broadcast::Sender<Arc<str>>,
    last: Mutex<Option<Arc<str>>>,
    produced: AtomicU64,
    live: bool,
    replay: Mutex<Replay>,
}

impl Hub {
    fn push(&self, frame: Arc<str>) {
        self.produced.fetch_add(1, Ordering::Relaxed);
        if self.live {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&frame) {
                self.remember(&v);
            }
        }
        *self.last.lock().unwrap_or_else(|e| e.into_inner()) = Some(frame.clone());
        let _ = self.tx.send(frame);
    }

    /// Keep what a late page needs from a live frame: the trees, a chart point.
    fn remember(&self, v: &serde_json::Value) {
        let mut trees = self.trees.lock().unwrap_or_else(|e| e.into_inner());
        for t in v["trees"].as_array().into_iter().flatten() {
            // Robot ids are u16: the map holds at most one tree each.
            if let Some(id) = t["id"].as_u64().filter(|id| *id <= u16::MAX as u64) {
                trees.insert(id, t.clone());
            }
        }
        drop(trees);
        let (Some(tick), n) = (v["tick"].as_u64(), &v["counters"]) else { return };
        let point = serde_json::json!({
            "tick": tick, "c": v["collected"], "q": n["queries"],
            "u": [n["updates_query"], n["updates_eavesdrop"], n["updates_buffer"]],
        });
        let mut h = self.history.lock().unwrap_or_else(|e| e.into_inner());
        if h.len() >= HISTORY {
            // The first point stays: the charts start where the run did.
            let mut i = 0;
            h.retain(|_| {
                i += 1;
                i % 2 == 1
            });
        }
        h.push(point);
    }

    fn hello(&self) -> String {
        let r = self.replay.lock().unwrap_or_else(|e| e.into_inner());
        let (first, last) = (r.frames.first().map_or(0, |f| f.0), r.frames.last().map_or(0, |f| f.0));
        serde_json::json!({
            "type": "hello", "mode": if self.live { "live" } else { "replay" },
            "frames": r.frames.len(), "first": first, "last": last,
        })
        .to_string()
    }
}

/// A running viewer. Dropping it stops the server.
pub struct Viewer {
    rt: Option<tokio::runtime::Runtime>,
    _sub: Option<Subscription>,
    _transport: Option<Arc<ZenohTransport>>,
    /// The page's address.
    pub url: String,
}

impl Drop for Viewer {
    fn drop(&mut self) {
        if let Some(rt) = self.rt.take() {
            rt.shutdown_timeout(Duration::from_millis(200));
        }
        if let Some(t) = &self._transport {
            t.close();
        }
    }
}

fn load_recording(dir: &std::path::Path) -> Result<Vec<(u64, Arc<str>)>, String> {
    let file = if dir.is_dir() { dir.join("telemetry.jsonl") } else { dir.to_path_buf() };
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut v = vec![];
    for line in text.lines() {
        // Frames that do not parse are still sent: the page shows the error.
        let tick = serde_json::from_str::<serde_json::Value>(line).ok().and_then(|j| j["tick"].as_u64()).unwrap_or(0);
        v.push((tick, Arc::from(line)));
    }
    Ok(v)
}

/// Start a viewer: live from `run`@`connect`, or replaying `replay`.
pub fn start(
    run: Option<&str>,
    connect: Option<&str>,
    replay: Option<&std::path::Path>,
    port: u16,
    security: &Security,
) -> Result<Viewer, String> {
    let (tx, _) = broadcast::channel(256);
    // A replay waits for a page: each new page starts it from the beginning.
    let mut rp = Replay { speed: 1.0, playing: false, ..Replay::default() };
    if let Some(dir) = replay {
        rp.frames = load_recording(dir)?;
    }
    let hub = Arc::new(Hub {
        trees: Mutex::new(Default::default()),
        history: Mutex::new(Vec::new()),
        tx,
        last: Mutex::new(None),
        produced: AtomicU64::new(0),
        live: replay.is_none(),
        replay: Mutex::new(rp),
    });
    let mut sub = None;
    let mut transport = None;
    if replay.is_none() {
        let run = run.ok_or("--run is needed to watch a live run (or --replay DIR)")?;
        let connect = connect.map(|e| vec![e.to_string()]).unwrap_or_default();
        let keys = Keys::new(RunName::new(run)?);
        let t = Arc::new(
            ZenohTransport::open(keys, Role::Client, &Endpoints { listen: vec![], connect }, security)
                .map_err(|e| e.to_string())?,
        );
        let h = hub.clone();
        sub = Some(
            t.subscribe(
                Pattern::Exact(Key::Telemetry),
                Box::new(move |_, p| h.push(Arc::from(String::from_utf8_lossy(p).as_ref()))),
            )
            .map_err(|e| e.to_string())?,
        );
        transport = Some(t);
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    let listener = rt
        .block_on(tokio::net::TcpListener::bind(("127.0.0.1", port)))
        .map_err(|e| format!("cannot listen on 127.0.0.1:{port}: {e}"))?;
    let local = listener.local_addr().map_err(|e| e.to_string())?;
    let url = format!("http://{local}/");
    let own = Arc::new(OwnAddress::new(local.port()));
    let app = Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/ws", get(ws_handler))
        .route("/stats", get(stats))
        .layer(axum::middleware::from_fn_with_state(own, same_origin))
        .with_state(hub.clone());
    rt.spawn(async move {
        let _ = axum::serve(listener, app).await;
    });
    if replay.is_some() {
        let h = hub.clone();
        rt.spawn(async move { replay_loop(h).await });
    }
    Ok(Viewer { rt: Some(rt), _sub: sub, _transport: transport, url })
}

/// The names the viewer is reached by: its own address only.
struct OwnAddress {
    hosts: [String; 2],
    origins: [String; 2],
}

impl OwnAddress {
    fn new(port: u16) -> OwnAddress {
        let hosts = [format!("127.0.0.1:{port}"), format!("localhost:{port}")];
        let origins = [format!("http://{}", hosts[0]), format!("http://{}", hosts[1])];
        OwnAddress { hosts, origins }
    }
}

/// Refuse a request whose `Host` is not the viewer's own address (DNS
/// rebinding: a foreign name resolved to 127.0.0.1) or whose `Origin`, when
/// a browser sends one, is not the viewer's own page (any other page open in
/// the operator's browser could otherwise read the run's frames and drive
/// the replay over `/ws`).
async fn same_origin(
    State(own): State<Arc<OwnAddress>>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    let h = req.headers();
    let header = |name: axum::http::header::HeaderName| h.get(name).map(|v| v.to_str().unwrap_or("\u{fffd}"));
    let host_ok = header(axum::http::header::HOST).is_some_and(|v| own.hosts.iter().any(|o| o == v));
    let origin_ok = header(axum::http::header::ORIGIN).is_none_or(|v| own.origins.iter().any(|o| o == v));
    if host_ok && origin_ok {
        next.run(req).await
    } else {
        (axum::http::StatusCode::FORBIDDEN, "the viewer answers its own page only\n").into_response()
    }
}

async fn replay_loop(hub: Arc<Hub>) {
    loop {
        let (frame, speed) = {
            let mut r = hub.replay.lock().unwrap_or_else(|e| e.into_inner());
            if r.playing && r.pos < r.frames.len() {
                let f = r.frames[r.pos].1.clone();
                r.pos += 1;
                (Some(f), r.speed)
            } else {
                (None, r.speed)
            }
        };
        if let Some(f) = frame {
            hub.push(f);
        }
        // 30 frames per second at speed 1.
        tokio::time::sleep(Duration::from_secs_f64(1.0 / (30.0 * speed.clamp(0.05, 100.0)))).await;
    }
}

async fn stats(State(hub): State<Arc<Hub>>) -> impl IntoResponse {
    let body = serde_json::json!({ "produced": hub.produced.load(Ordering::Relaxed) }).to_string();
    ([(axum::http::header::CONTENT_TYPE, "application/json")], body)
}

async fn ws_handler(ws: WebSocketUpgrade, State(hub): State<Arc<Hub>>) -> impl IntoResponse {
    ws.on_upgrade(move |s| client(s, hub))
}

async fn client(socket: WebSocket, hub: Arc<Hub>) {
    let (mut tx, mut rx) = socket.split();
    let mut frames = hub.tx.subscribe();
    if tx.send(Message::Text(hub.hello().into())).await.is_err() {
        return;
    }
    if hub.live {
        let trees: Vec<serde_json::Value> =
            hub.trees.lock().unwrap_or_else(|e| e.into_inner()).values().cloned().collect();
        let msg = serde_json::json!({"type": "trees", "trees": trees}).to_string();
        let _ = tx.send(Message::Text(msg.into())).await;
        // The run so far, for the charts of a page opened late.
        let points = hub.history.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let msg = serde_json::json!({"type": "history", "points": points}).to_string();
        let _ = tx.send(Message::Text(msg.into())).await;
        let last = hub.last.lock().unwrap_or_else(|e| e.into_inner()).clone();
        if let Some(f) = last {
            let _ = tx.send(Message::Text(f.to_string().into())).await;
        }
    } else {
        let mut r = hub.replay.lock().unwrap_or_else(|e| e.into_inner());
        r.pos = 0;
        r.playing = true;
    }
    let h2 = hub.clone();
    let commands = tokio::spawn(async move {
        while let Some(Ok(Message::Text(t))) = rx.next().await {
            let Ok(c) = serde_json::from_str::<serde_json::Value>(&t) else { continue };
            let mut r = h2.replay.lock().unwrap_or_else(|e| e.into_inner());
            match c["cmd"].as_str() {
                Some("pause") => r.playing = false,
                Some("play") => r.playing = true,
                Some("speed") => r.speed = c["value"].as_f64().unwrap_or(1.0),
                Some("seek") => {
                    let tick = c["tick"].as_u64().unwrap_or(0);
                    r.pos = r.frames.partition_point(|f| f.0 < tick);
                }
                _ => {}
            }
        }
    });
    loop {
        match frames.recv().await {
            Ok(f) => {
                if tx.send(Message::Text(f.to_string().into())).await.is_err() {
                    break;
                }
            }
            // A slow page skips frames rather than falling behind.
            Err(broadcast::error::RecvError::Lagged(n)) => {
                let msg = serde_json::json!({"type": "lagged", "skipped": n}).to_string();
                if tx.send(Message::Text(msg.into())).await.is_err() {
                    break;
                }
            }
            Err(broadcast::error::RecvError::Closed) => break,
        }
    }
    commands.abort();
}

/// `ikt view`.
pub fn main(a: &ViewArgs) -> i32 {
    let security = Security::from_option(a.tls.as_deref(), Identity::Observer, None);
    match start(a.run.as_deref(), a.connect.as_deref(), a.replay.as_deref(), a.port, &security) {
        Ok(v) => {
            println!("viewer at {} (Ctrl-C to quit)", v.url);
            crate::procs::install_signal_handlers();
            while !crate::procs::interrupted() {
                std::thread::sleep(Duration::from_millis(100));
            }
            0
        }
        Err(e) => {
            eprintln!("ikt view: {e}");
            2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpStream;

    fn addr(v: &Viewer) -> String {
        v.url.trim_start_matches("http://").trim_end_matches('/').to_string()
    }

    fn get(v: &Viewer, path: &str) -> (String, String) {
        get_with(v, path, &format!("Host: {}\r\n", addr(v)))
    }

    /// A GET with exactly these headers (each ending in CRLF).
    fn get_with(v: &Viewer, path: &str, headers: &str) -> (String, String) {
        let mut s = TcpStream::connect(addr(v)).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        write!(s, "GET {path} HTTP/1.1\r\n{headers}Connection: close\r\n\r\n").unwrap();
        let mut text = String::new();
        s.read_to_string(&mut text).unwrap();
        let (head, body) = text.split_once("\r\n\r\n").unwrap();
        (head.lines().next().unwrap_or_default().to_string(), body.to_string())
    }

    /// A WebSocket client by hand (RFC 6455: a masked text frame out, unmasked frames in).
    struct Ws(BufReader<TcpStream>);

    impl Ws {
        fn open(v: &Viewer) -> Ws {
            let origin = format!("Origin: http://{}\r\n", addr(v));
            Ws::open_with(v, &format!("Host: {}\r\n", addr(v)), &origin).expect("the viewer's own page is let in")
        }

        /// The upgrade with these Host and Origin lines; the status line when refused.
        fn open_with(v: &Viewer, host: &str, origin: &str) -> Result<Ws, String> {
            let mut s = TcpStream::connect(addr(v)).unwrap();
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            write!(
                s,
                "GET /ws HTTP/1.1\r\n{host}{origin}Upgrade: websocket\r\nConnection: Upgrade\r\n\
                 Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
            )
            .unwrap();
            let mut r = BufReader::new(s);
            let mut status = String::new();
            r.read_line(&mut status).unwrap();
            if !status.starts_with("HTTP/1.1 101") {
                return Err(status);
            }
            loop {
                let mut l = String::new();
                r.read_line(&mut l).unwrap();
                if l == "\r\n" {
                    break;
                }
            }
            Ok(Ws(r))
        }

        fn recv(&mut self) -> String {
            let mut h = [0u8; 2];
            self.0.read_exact(&mut h).unwrap();
            assert_eq!(h[0] & 0x0f, 1, "a text frame");
            let len = match h[1] & 0x7f {
                126 => {
                    let mut b = [0u8; 2];
                    self.0.read_exact(&mut b).unwrap();
                    u16::from_be_bytes(b) as usize
                }
                127 => {
                    let mut b = [0u8; 8];
                    self.0.read_exact(&mut b).unwrap();
                    u64::from_be_bytes(b) as usize
                }
                n => n as usize,
            };
            let mut p = vec![0u8; len];
            self.0.read_exact(&mut p).unwrap();
            String::from_utf8(p).unwrap()
        }

        fn send(&mut self, text: &str) {
            let mask = [7u8, 1, 2, 3];
            let mut f = vec![0x81, 0x80 | text.len() as u8];
            f.extend(mask);
            f.extend(text.bytes().enumerate().map(|(i, b)| b ^ mask[i % 4]));
            self.0.get_mut().write_all(&f).unwrap();
        }
    }

    /// A replay over the real server: the page, /stats, and the WebSocket's
    /// hello, every frame in order (a broken one as it is, for the page's
    /// banner), and a seek.
    /// Another web page open in the operator's browser (a foreign Origin),
    /// or a foreign name resolved to 127.0.0.1 (DNS rebinding: a foreign
    /// Host), gets neither the page nor the run's frames.
    #[test]
    fn a_foreign_origin_or_host_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("telemetry.jsonl"), r#"{"tick":0,"robots":[]}"#).unwrap();
        let v = start(None, None, Some(dir.path()), 0, &Security::Plain).unwrap();
        let host = format!("Host: {}\r\n", addr(&v));
        let port = addr(&v).rsplit(':').next().unwrap().to_string();
        let evil = "Origin: http://evil.example\r\n";
        let status = Ws::open_with(&v, &host, evil).err().expect("a foreign Origin is refused");
        assert!(status.contains("403"), "{status}");
        let status = Ws::open_with(&v, "Host: evil.example\r\n", "").err().expect("a foreign Host is refused");
        assert!(status.contains("403"), "{status}");
        assert!(get_with(&v, "/", &format!("{host}{evil}")).0.contains("403"));
        assert!(get_with(&v, "/", "Host: rebound.example:80\r\n").0.contains("403"));
        let none = get_with(&v, "/stats", "").0;
        assert!(!none.contains("200"), "no Host at all: {none}");
        // Its own names, with or without an Origin, are let in.
        assert!(get_with(&v, "/", &format!("Host: localhost:{port}\r\n")).0.contains("200"));
        let own = format!("Origin: http://localhost:{port}\r\n");
        assert!(Ws::open_with(&v, &format!("Host: localhost:{port}\r\n"), &own).is_ok());
        assert!(Ws::open_with(&v, &host, "").is_ok(), "a client that sends no Origin (not a browser)");
    }

    #[test]
    fn a_replay_serves_the_page_stats_and_every_frame_over_the_websocket() {
        let dir = tempfile::tempdir().unwrap();
        let lines = [r#"{"tick":0,"robots":[]}"#, r#"{"tick": "this is not a frame""#, r#"{"tick":10,"robots":[]}"#];
        std::fs::write(dir.path().join("telemetry.jsonl"), lines.join("\n")).unwrap();
        let v = start(None, None, Some(dir.path()), 0, &Security::Plain).unwrap();
        let (status, body) = get(&v, "/");
        assert!(status.contains("200") && body.contains("<html"), "{status}");
        let (_, stats) = get(&v, "/stats");
        assert_eq!(stats, r#"{"produced":0}"#, "a replay waits for a page");
        let (status, _) = get(&v, "/nothing-here");
        assert!(status.contains("404"), "{status}");
        let mut ws = Ws::open(&v);
        let hello: serde_json::Value = serde_json::from_str(&ws.recv()).unwrap();
        assert_eq!(
            (hello["type"].as_str(), hello["mode"].as_str(), hello["frames"].as_u64(), hello["last"].as_u64()),
            (Some("hello"), Some("replay"), Some(3), Some(10))
        );
        for want in lines {
            assert_eq!(ws.recv(), want);
        }
        assert_eq!(get(&v, "/stats").1, r#"{"produced":3}"#);
        ws.send(r#"{"cmd":"seek","tick":10}"#);
        assert_eq!(ws.recv(), lines[2], "seek to tick 10 replays from its frame");
    }

    /// A page that joins a live run late gets its chart points from the
    /// start, bounded: thinning keeps the first point and the order.
    #[test]
    fn a_late_page_gets_the_run_so_far_bounded_from_its_start() {
        let (tx, _) = broadcast::channel(4);
        let hub = Hub {
            trees: Mutex::default(),
            history: Mutex::default(),
            tx,
            last: Mutex::new(None),
            produced: AtomicU64::new(0),
            live: true,
            replay: Mutex::default(),
        };
        let n = HISTORY as u64 * 3;
        for t in 0..n {
            let f = format!(r#"{{"tick":{},"robots":[],"collected":[1,0,0,0],"counters":{{"queries":{t}}}}}"#, t * 10);
            hub.push(Arc::from(f.as_str()));
        }
        hub.push(Arc::from("not json"));
        let h = hub.history.lock().unwrap();
        assert!(h.len() <= HISTORY && h.len() > HISTORY / 4, "{}", h.len());
        assert_eq!(h[0]["tick"], 0, "the charts start where the run did");
        assert_eq!(h[h.len() - 1]["tick"], (n - 1) * 10, "and end at the latest frame");
        assert!(h.windows(2).all(|w| w[0]["tick"].as_u64() < w[1]["tick"].as_u64()));
        assert_eq!(h[5]["q"], h[5]["tick"].as_u64().unwrap() / 10, "each point is its frame's");
    }
}
