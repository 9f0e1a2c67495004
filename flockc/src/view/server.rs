//! The HTTP and WebSocket server: the embedded page, and one WebSocket per browser.
//!
//! axum on the process's own tokio runtime (one worker thread): the flight never runs on it,
//! it only reads the [`Hub`]. Every request is checked before it is served:
//!
//! - on loopback (the default) the `Host` header must name the loopback address, so that a web
//!   page elsewhere cannot reach the view through a DNS name rebound to 127.0.0.1;
//! - on any other address a random token is needed, in the query (`?token=...`, the URL
//!   printed) or in the cookie the page's response sets;
//! - a WebSocket whose `Origin` is not this server's is refused;
//! - only the page's own assets exist; any other path is 404.
//!
//! The socket is read-only: what a browser sends is read and dropped, and a message larger
//! than [`MAX_INCOMING_BYTES`] closes it.

use super::hub::{Hub, MAX_FRAME_RATE_HZ, Watchers};
use axum::Router;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{RawQuery, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;

/// The largest message a browser may send; the page sends none, so anything bigger is not
/// the page, and the socket is closed.
pub const MAX_INCOMING_BYTES: usize = 1024;

/// The cookie that carries the token after the first request.
const TOKEN_COOKIE: &str = "flock_view_token";

/// The page's files, embedded in the binary: path, content type, content.
const ASSETS: &[(&str, &str, &str)] = &[
    (
        "/",
        "text/html; charset=utf-8",
        include_str!("page/index.html"),
    ),
    (
        "/view.js",
        "text/javascript; charset=utf-8",
        include_str!("page/view.js"),
    ),
];

/// Why the view server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The async runtime could not be built.
    #[error("cannot start the view server's runtime: {0}")]
    Runtime(std::io::Error),
    /// The operating system gave no random bytes for the token.
    #[error("cannot make a random token: {0}")]
    Token(getrandom::Error),
}

/// Where and how to serve.
#[derive(Clone, Copy, Debug)]
pub struct ServeOptions {
    /// The address to bind; port 0 picks a free one.
    pub addr: SocketAddr,
}

struct AppState {
    hub: Arc<Hub>,
    /// The token a request must carry; `None` on loopback.
    token: Option<String>,
    /// The port, to check `Host` and `Origin`.
    port: u16,
}

/// A running view server; dropping it stops it.
pub struct ViewServer {
    runtime: tokio::runtime::Runtime,
    url: String,
}

impl std::fmt::Debug for ViewServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewServer")
            .field("url", &self.url)
            .finish()
    }
}

fn random_token() -> Result<String, ServeError> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes).map_err(ServeError::Token)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

impl ViewServer {
    /// Binds `options.addr` and serves the page and the WebSocket for `hub` on a background
    /// thread until dropped.
    pub fn start(hub: Arc<Hub>, options: ServeOptions) -> Result<ViewServer, ServeError> {
        let token = if options.addr.ip().is_loopback() {
            None
        } else {
            Some(random_token()?)
        };
        let listener =
            std::net::TcpListener::bind(options.addr).map_err(|source| ServeError::Bind {
                addr: options.addr,
                source,
            })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| ServeError::Bind {
                addr: options.addr,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| ServeError::Bind {
            addr: options.addr,
            source,
        })?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("flock-view")
            .enable_all()
            .build()
            .map_err(ServeError::Runtime)?;
        let host = match addr.ip() {
            ip if ip.is_unspecified() => "localhost".to_string(),
            IpAddr::V6(ip) => format!("[{ip}]"),
            IpAddr::V4(ip) => ip.to_string(),
        };
        let url = match &token {
            Some(t) => format!("http://{host}:{}/?token={t}", addr.port()),
            None => format!("http://{host}:{}/", addr.port()),
        };
        let state = Arc::new(AppState {
            hub,
            token,
            port: addr.port(),
        });
        let app = router(state);
        let listener = {
            let _guard = runtime.enter();
            tokio::net::TcpListener::from_std(listener)
                .map_err(|source| ServeError::Bind { addr, source })?
        };
        runtime.spawn(async move {
            // Serving ends only with an I/O error on the listener itself; the page goes
            // away then, the flight does not notice.
            if let Err(e) = axum::serve(listener, app).await {
                eprintln!("warning: the view server stopped: {e}");
            }
        });
        Ok(ViewServer { runtime, url })
    }

    /// The page's URL (with its token when there is one).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Stops serving, waiting at most a moment for open connections.
    pub fn stop(self) {
        self.runtime.shutdown_timeout(Duration::from_millis(200));
    }
}

fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/ws", get(socket))
        .route("/", get(asset))
        .route("/view.js", get(asset))
        .fallback(not_found)
        .with_state(state)
}

async fn not_found() -> Response {
    (StatusCode::NOT_FOUND, "not found\n").into_response()
}

/// The token in `?token=` of the query, if any.
fn query_token(query: Option<&str>) -> Option<&str> {
    query?.split('&').find_map(|kv| kv.strip_prefix("token="))
}

/// The token in the cookie, if any.
fn cookie_token(headers: &HeaderMap) -> Option<&str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .find_map(|kv| kv.trim().strip_prefix(TOKEN_COOKIE)?.strip_prefix('='))
}

/// Compares without stopping at the first difference, so the time taken says nothing of how
/// much of a guess was right.
fn same_secret(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// Whether `host` (a `Host` header, or an `Origin` without its scheme) names this server on
/// loopback.
fn is_loopback_host(host: &str, port: u16) -> bool {
    let Some((name, p)) = host.rsplit_once(':') else {
        return false;
    };
    p.parse::<u16>() == Ok(port) && matches!(name, "127.0.0.1" | "localhost" | "[::1]")
}

/// Why a request was refused.
#[derive(Debug, PartialEq, Eq)]
enum Refusal {
    /// The token is missing or wrong.
    Token,
    /// The `Host` or `Origin` is not this server.
    Host,
}

impl IntoResponse for Refusal {
    fn into_response(self) -> Response {
        match self {
            Refusal::Token => (
                StatusCode::FORBIDDEN,
                "forbidden: open the URL flockc printed, with its token\n",
            )
                .into_response(),
            Refusal::Host => (StatusCode::FORBIDDEN, "forbidden: wrong host\n").into_response(),
        }
    }
}

fn authorize(state: &AppState, headers: &HeaderMap, query: Option<&str>) -> Result<(), Refusal> {
    match &state.token {
        Some(token) => {
            let given = query_token(query).or_else(|| cookie_token(headers));
            if !given.is_some_and(|g| same_secret(g, token)) {
                return Err(Refusal::Token);
            }
        }
        None => {
            let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
            if !host.is_some_and(|h| is_loopback_host(h, state.port)) {
                return Err(Refusal::Host);
            }
        }
    }
    Ok(())
}

async fn asset(
    State(state): State<Arc<AppState>>,
    uri: axum::http::Uri,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
) -> Response {
    if let Err(refusal) = authorize(&state, &headers, query.as_deref()) {
        return refusal.into_response();
    }
    let Some(&(_, mime, body)) = ASSETS.iter().find(|(path, ..)| *path == uri.path()) else {
        return not_found().await;
    };
    let mut response = ([(header::CONTENT_TYPE, mime)], body).into_response();
    let h = response.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if let Some(token) = &state.token
        && let Ok(cookie) = HeaderValue::from_str(&format!(
            "{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"
        ))
    {
        h.insert(header::SET_COOKIE, cookie);
    }
    response
}

async fn socket(
    State(state): State<Arc<AppState>>,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    if let Err(refusal) = authorize(&state, &headers, query.as_deref()) {
        return refusal.into_response();
    }
    // A page on another site may open a WebSocket here (browsers allow it); the Origin
    // header says whose page it is.
    if let Some(origin) = headers.get(header::ORIGIN) {
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
        let origin_host = origin.to_str().ok().and_then(|o| {
            o.strip_prefix("http://")
                .or_else(|| o.strip_prefix("https://"))
        });
        if host.is_none() || origin_host != host {
            return Refusal::Host.into_response();
        }
    }
    let watchers = state.hub.watch();
    upgrade
        .max_message_size(MAX_INCOMING_BYTES)
        .max_frame_size(MAX_INCOMING_BYTES)
        .on_upgrade(move |ws| stream(ws, watchers))
}

/// Sends what changes in the hub until the browser goes away or breaks the rules.
async fn stream(mut ws: WebSocket, mut w: Watchers) {
    let min_interval = Duration::from_secs_f64(1.0 / MAX_FRAME_RATE_HZ);
    loop {
        let mut out: Vec<Message> = Vec::new();
        for text in [&mut w.shape, &mut w.phase, &mut w.hud] {
            if text.has_changed().unwrap_or(false)
                && let Some(t) = text.borrow_and_update().clone()
            {
                out.push(Message::Text(t.as_ref().into()));
            }
        }
        for bin in [&mut w.frame, &mut w.timeline] {
            if bin.has_changed().unwrap_or(false)
                && let Some(b) = bin.borrow_and_update().clone()
            {
                out.push(Message::Binary(b));
            }
        }
        for m in out {
            // A slow browser makes this wait, on this connection alone; meanwhile the hub
            // keeps only the newest frame, which is what it gets next.
            if ws.send(m).await.is_err() {
                return;
            }
        }
        let pause = tokio::time::sleep(min_interval);
        tokio::pin!(pause);
        let mut paused = false;
        // Wait for the pause (at most MAX_FRAME_RATE_HZ rounds a second) and for a change,
        // reading the socket all the while: the page sends nothing, so what comes is
        // dropped, and an error (a message over the limit among them) or a close ends the
        // connection. `changed()` marks a value seen, so it is marked again to be sent.
        loop {
            tokio::select! {
                m = ws.recv() => match m {
                    Some(Ok(Message::Close(_)) | Err(_)) | None => return,
                    Some(Ok(_)) => {}
                },
                () = &mut pause, if !paused => paused = true,
                r = w.frame.changed(), if paused => {
                    if r.is_err() { return }
                    w.frame.mark_changed();
                    break;
                }
                r = w.hud.changed(), if paused => {
                    if r.is_err() { return }
                    w.hud.mark_changed();
                    break;
                }
                r = w.phase.changed(), if paused => {
                    if r.is_err() { return }
                    w.phase.mark_changed();
                    break;
                }
                r = w.shape.changed(), if paused => {
                    if r.is_err() { return }
                    w.shape.mark_changed();
                    break;
                }
                r = w.timeline.changed(), if paused => {
                    if r.is_err() { return }
                    w.timeline.mark_changed();
                    break;
                }
            }
        }
    }
}
