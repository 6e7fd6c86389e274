//! The operator's console: a web page the process serves itself (`mca serve --ui`, and
//! `mca view` over recorded runs), every asset inside the binary.
//!
//! # What it serves
//!
//! - `GET /`: the page (`assets/console.html`: its script and style inline, no library);
//! - `GET /api/info`: the run's description ([`frame::Info`]);
//! - `GET /api/stream`: a WebSocket of JSON frames, the recent history first, then live at
//!   `ui.rate_hz` (serve);
//! - `GET /api/recording`: every frame of the recorded runs at once (`mca view`);
//! - `POST /api/control/NAME` (`engage`, `washout`, `park`, `stop`, `reset`): an operator's
//!   request, accepted only with the token in the `X-MCA-Token` header (a header, never a
//!   cookie, so that no other site's page can send it with the browser's credentials).
//!
//! # Never in the loop's way
//!
//! The frames are made on the logging side of the loop, from the records it already receives,
//! and handed to each client's queue without waiting ([`Hub::publish`]): a client whose queue
//! is full (a stalled or slow browser) is dropped, its connection closed by its own thread. The
//! HTTP server and each client run on threads of their own; the loop only tries a lock to take
//! a request ([`crate::serve::operator::Requests::take`]).

pub mod frame;

use std::collections::VecDeque;
use std::io::Read as _;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tiny_http::{Header, Method, Request, Response, Server, StatusCode};

use crate::serve::operator::{Control, Operator, Requests};
use frame::{Frame, Info};

/// The page, its script and style inline.
const PAGE: &str = include_str!("../../assets/console.html");

/// The header a control's token travels in.
pub const TOKEN_HEADER: &str = "X-MCA-Token";

/// A client's queue, in frames: two seconds at 30 Hz, then the client counts as stalled.
const CLIENT_QUEUE: usize = 64;

/// Why the console could not start.
#[derive(Debug, thiserror::Error)]
#[error("cannot open the operator's console on {addr}: {err}")]
pub struct ConsoleError {
    /// Its address.
    pub addr: SocketAddr,
    /// Why.
    pub err: String,
}

/// The frames on their way to the clients.
#[derive(Debug)]
pub struct Hub {
    inner: Mutex<HubInner>,
    history: usize,
    dropped: AtomicUsize,
}

#[derive(Debug, Default)]
struct HubInner {
    clients: Vec<SyncSender<Arc<str>>>,
    recent: VecDeque<Arc<str>>,
}

impl Hub {
    /// A hub that keeps the last `history` frames for a client that connects.
    pub fn new(history: usize) -> Self {
        Self {
            inner: Mutex::new(HubInner::default()),
            history: history.max(1),
            dropped: AtomicUsize::new(0),
        }
    }

    /// Sends `frame` to every client without waiting: a client whose queue is full (it does
    /// not read) or that went away is dropped.
    pub fn publish(&self, frame: &Frame) {
        let Ok(json) = serde_json::to_string(frame) else {
            return;
        };
        let json: Arc<str> = json.into();
        let Ok(mut h) = self.inner.lock() else {
            return;
        };
        if h.recent.len() >= self.history {
            h.recent.pop_front();
        }
        h.recent.push_back(Arc::clone(&json));
        let before = h.clients.len();
        h.clients.retain(|c| match c.try_send(Arc::clone(&json)) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        });
        self.dropped
            .fetch_add(before - h.clients.len(), Ordering::Relaxed);
    }

    /// A new client: its queue, the recent frames in it first as one JSON array (so that a
    /// client is dropped after the same `CLIENT_QUEUE` frames whatever the history's length).
    fn subscribe(&self) -> Option<Receiver<Arc<str>>> {
        let (tx, rx) = sync_channel(CLIENT_QUEUE + 1);
        let mut h = self.inner.lock().ok()?;
        let mut history = String::from("[");
        for (i, f) in h.recent.iter().enumerate() {
            if i > 0 {
                history.push(',');
            }
            history.push_str(f);
        }
        history.push(']');
        tx.try_send(history.into()).ok()?;
        h.clients.push(tx);
        Some(rx)
    }

    /// Clients dropped so far (gone, or fallen behind).
    pub fn dropped(&self) -> usize {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.inner.lock().map_or(0, |h| h.clients.len())
    }
}

/// What the console serves.
pub enum Source {
    /// A live loop: its frames through the hub, its controls into the loop's queue.
    Live {
        /// The frames.
        hub: Arc<Hub>,
        /// The loop's requests.
        requests: Arc<Requests>,
        /// The token a control must carry.
        token: String,
    },
    /// Recorded runs: every frame at once.
    Recording {
        /// The frames of each run, as one JSON array.
        frames: String,
    },
}

/// The console's server, on a thread of its own until dropped.
pub struct Console {
    addr: SocketAddr,
    server: Arc<Server>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Console {
    /// Binds `addr` and serves `info` and `source` on a thread of its own, at most
    /// `max_clients` streams at once.
    pub fn start(
        addr: SocketAddr,
        info: &Info,
        source: Source,
        max_clients: usize,
    ) -> Result<Self, ConsoleError> {
        let fail = |e: &dyn std::fmt::Display| ConsoleError {
            addr,
            err: e.to_string(),
        };
        let listener = std::net::TcpListener::bind(addr).map_err(|e| fail(&e))?;
        bound_send_buffer(&listener);
        let server = Server::from_listener(listener, None).map_err(|e| fail(&e))?;
        let addr = server.server_addr().to_ip().ok_or_else(|| ConsoleError {
            addr,
            err: "not an IP address".into(),
        })?;
        let server = Arc::new(server);
        let stop = Arc::new(AtomicBool::new(false));
        let info = serde_json::to_string(info).unwrap_or_else(|_| "{}".into());
        let (srv, stop2) = (Arc::clone(&server), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("mca-console".into())
            .spawn(move || {
                let streams = Arc::new(AtomicUsize::new(0));
                while !stop2.load(Ordering::Relaxed) {
                    match srv.recv_timeout(Duration::from_millis(200)) {
                        Ok(Some(rq)) => handle(rq, &info, &source, &streams, max_clients),
                        Ok(None) => {}
                        Err(_) => break,
                    }
                }
            })
            .map_err(|e| ConsoleError {
                addr,
                err: e.to_string(),
            })?;
        Ok(Self {
            addr,
            server,
            stop,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port chosen where port 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.server.unblock();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The send buffer of each connection (the accepted sockets inherit it from the listener):
/// small and fixed, where the kernel would grow it to megabytes, so that a page that stops
/// reading fills it within seconds and is dropped, rather than minutes later.
const SEND_BUFFER_BYTES: i32 = 64 * 1024;

#[cfg(unix)]
fn bound_send_buffer(l: &std::net::TcpListener) {
    use std::os::fd::AsRawFd;
    let v: libc::c_int = SEND_BUFFER_BYTES;
    // SAFETY: setsockopt on an open socket with a pointer to a c_int and its size. Where it
    // fails the kernel's own sizing stays: a stalled page is then dropped later, never
    // sooner, and the loop is not concerned either way.
    unsafe {
        libc::setsockopt(
            l.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            std::ptr::addr_of!(v).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

#[cfg(not(unix))]
fn bound_send_buffer(_: &std::net::TcpListener) {}

/// A random token (128 bits, hex) for a run whose configuration sets none.
pub fn random_token() -> String {
    let b: [u8; 16] = rand::random();
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Equal without an early exit on the first difference (a token's prefix cannot be found by
/// timing the replies).
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

/// `r` with the header `name: value` (names and values here are ASCII constants of this
/// file or hex, which always make a header).
fn with<R: std::io::Read>(r: Response<R>, name: &str, value: &str) -> Response<R> {
    match Header::from_bytes(name.as_bytes(), value.as_bytes()) {
        Ok(h) => r.with_header(h),
        Err(()) => r,
    }
}

fn json(status: u16, body: String) -> Response<std::io::Cursor<Vec<u8>>> {
    let r = Response::from_string(body).with_status_code(StatusCode(status));
    with(
        with(r, "Content-Type", "application/json"),
        "Cache-Control",
        "no-store",
    )
}

fn message(status: u16, accepted: bool, text: &str) -> Response<std::io::Cursor<Vec<u8>>> {
    json(
        status,
        serde_json::json!({ "accepted": accepted, "message": text }).to_string(),
    )
}

fn handle(
    rq: Request,
    info: &str,
    source: &Source,
    streams: &Arc<AtomicUsize>,
    max_clients: usize,
) {
    let url = rq.url().split('?').next().unwrap_or("").to_owned();
    let method = rq.method().clone();
    let _ = match (method, url.as_str()) {
        (Method::Get, "/" | "/index.html") => {
            let page = with(
                Response::from_string(PAGE),
                "Content-Type",
                "text/html; charset=utf-8",
            );
            rq.respond(with(page, "Cache-Control", "no-store"))
        }
        (Method::Get, "/api/info") => rq.respond(json(200, info.to_owned())),
        (Method::Get, "/api/recording") => match source {
            Source::Recording { frames } => rq.respond(json(200, frames.clone())),
            Source::Live { .. } => rq.respond(message(404, false, "a live run has no recording")),
        },
        (Method::Get, "/api/stream") => match source {
            Source::Live { hub, .. } => {
                stream(rq, hub, streams, max_clients);
                Ok(())
            }
            Source::Recording { .. } => {
                rq.respond(message(404, false, "a recording has no live stream"))
            }
        },
        (Method::Post, p) if p.starts_with("/api/control/") => control(rq, &url, source),
        (Method::Get | Method::Head, _) => rq.respond(message(404, false, "no such page")),
        _ => rq.respond(message(405, false, "method not allowed")),
    };
}

/// An operator's request: refused without the token (logged by the loop all the same).
fn control(mut rq: Request, url: &str, source: &Source) -> std::io::Result<()> {
    let Source::Live {
        requests, token, ..
    } = source
    else {
        return rq.respond(message(403, false, "a recording takes no controls"));
    };
    let name = &url["/api/control/".len()..];
    let Some(request) = Operator::parse(name) else {
        return rq.respond(message(
            404,
            false,
            &format!("no control {name:?}: engage, washout, park, stop or reset"),
        ));
    };
    // the body is not read, but a client may send one: drained, bounded
    let mut sink = Vec::new();
    let _ = rq.as_reader().take(4096).read_to_end(&mut sink);
    let given = rq
        .headers()
        .iter()
        .find(|h| h.field.equiv(TOKEN_HEADER))
        .map(|h| h.value.as_str().to_owned());
    let refused = match &given {
        None => Some("refused: no token"),
        Some(t) if !same(t, token) => Some("refused: wrong token"),
        Some(_) => None,
    };
    let c = Control {
        request,
        source: rq.remote_addr().copied(),
        refused,
    };
    let queued = requests.push(c);
    match (refused, queued) {
        (Some(why), _) => rq.respond(message(
            403,
            false,
            &format!("{name}: {why} (send the token serve printed in the {TOKEN_HEADER} header)"),
        )),
        (None, false) => rq.respond(message(
            503,
            false,
            &format!("{name}: too many requests waiting"),
        )),
        (None, true) => rq.respond(message(
            202,
            true,
            &format!("{name}: passed to the loop (its events say what it did)"),
        )),
    }
}

/// Whether a request's `Origin` (where a browser sends one) is the console's own host.
fn same_origin(rq: &Request) -> bool {
    let get = |name: &'static str| {
        rq.headers()
            .iter()
            .find(|h| h.field.equiv(name))
            .map(|h| h.value.as_str().to_owned())
    };
    match (get("Origin"), get("Host")) {
        (None, _) => true,
        (Some(o), Some(h)) => o
            .split_once("://")
            .is_some_and(|(scheme, authority)| scheme == "http" && authority == h),
        (Some(_), None) => false,
    }
}

/// A WebSocket of the live frames, on a thread of its own.
fn stream(rq: Request, hub: &Arc<Hub>, streams: &Arc<AtomicUsize>, max_clients: usize) {
    let key = rq
        .headers()
        .iter()
        .find(|h| h.field.equiv("Sec-WebSocket-Key"))
        .map(|h| h.value.as_str().to_owned());
    let Some(key) = key else {
        let _ = rq.respond(message(400, false, "a WebSocket request is expected here"));
        return;
    };
    if !same_origin(&rq) {
        // another site's page, open in a browser of the control room, may not read the stream
        let _ = rq.respond(message(
            403,
            false,
            "a page of another origin may not read the stream",
        ));
        return;
    }
    if streams.load(Ordering::Relaxed) >= max_clients {
        let _ = rq.respond(message(
            503,
            false,
            &format!("{max_clients} pages are connected already (ui.max_clients)"),
        ));
        return;
    }
    let Some(rx) = hub.subscribe() else {
        let _ = rq.respond(message(503, false, "the stream is not available"));
        return;
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let resp = with(
        with(Response::empty(StatusCode(101)), "Upgrade", "websocket"),
        "Connection",
        "Upgrade",
    );
    let resp = with(resp, "Sec-WebSocket-Accept", &accept);
    streams.fetch_add(1, Ordering::Relaxed);
    let counter = Arc::clone(streams);
    let spawned = std::thread::Builder::new()
        .name("mca-console-client".into())
        .spawn(move || {
            let socket = rq.upgrade("websocket", resp);
            let mut ws = tungstenite::WebSocket::from_raw_socket(
                socket,
                tungstenite::protocol::Role::Server,
                None,
            );
            // the hub drops this queue when the client falls behind: then recv ends
            while let Ok(f) = rx.recv() {
                if ws.send(tungstenite::Message::text(f.as_ref())).is_err() {
                    break;
                }
            }
            let _ = ws.close(None);
            let _ = ws.flush();
            counter.fetch_sub(1, Ordering::Relaxed);
        });
    if spawned.is_err() {
        // no thread, no stream: its slot is free again
        streams.fetch_sub(1, Ordering::Relaxed);
    }
}
