//! The console's HTTP server (axum): the page, the fixed map, the latest
//! snapshot, the live stream and the command endpoint, each behind the
//! token check of [`crate::auth`]. It owns no mission state: snapshots come
//! in through the [`ConsoleSink`] and commands go out through a bounded
//! channel to the driver, which answers each one.
//!
//! Bounds: a command body is at most [`MAX_BODY`] bytes, at most
//! [`MAX_VIEWERS`] live streams are open at once (another is refused with
//! 503), at most [`COMMAND_QUEUE`] commands wait for the driver (then `stop`,
//! `resume` and `report` are refused as busy; `abort` waits up to
//! [`COMMAND_TIMEOUT`]), and a command the driver does not answer within
//! [`COMMAND_TIMEOUT`] is reported as unanswered. A slow viewer never holds
//! anything up: the stream is a `watch`, so it skips to the latest snapshot.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{ConnectInfo, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use base_core::coordinator::OperatorCommand;
use base_core::graph::{Graph, Mission};
use base_core::monitor::MissionMap;
use tokio::sync::{Semaphore, mpsc, oneshot, watch};

use crate::auth::{Denied, Role, Tokens, presented_token, requires_token};
use crate::command::{ConsoleCommand, parse_command};
use crate::sink::{ConsoleSink, Latest, frame_json};
use crate::{ConsoleError, PAGE_CSS, PAGE_HTML, PAGE_JS};

/// Largest command body accepted, bytes.
pub const MAX_BODY: usize = 4096;
/// Live streams open at once.
pub const MAX_VIEWERS: usize = 32;
/// Commands waiting for the driver.
pub const COMMAND_QUEUE: usize = 16;
/// How long a command waits for room in the queue (abort) and for the driver's answer.
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(10);
/// A comment line on an idle stream this often, so proxies and browsers keep it open.
pub const KEEP_ALIVE: Duration = Duration::from_secs(15);
/// The reconnection delay a stream asks the browser for, ms.
pub const RETRY_MS: u64 = 2000;
/// After the console is dropped, how long open connections get to finish.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(1);

/// Where the console listens and who may use it.
#[derive(Clone, Debug)]
pub struct ConsoleConfig {
    pub addr: SocketAddr,
    /// Required unless `addr` is loopback ([`requires_token`]); when given,
    /// enforced on loopback too.
    pub tokens: Option<Tokens>,
}

impl ConsoleConfig {
    /// A console on `addr`, with the tokens of `token_file` if given.
    pub fn new(addr: SocketAddr, token_file: Option<&Path>) -> Result<Self, ConsoleError> {
        let tokens = token_file.map(Tokens::load).transpose()?;
        let config = ConsoleConfig { addr, tokens };
        config.check()?;
        Ok(config)
    }

    /// Refuses a non-loopback address without tokens.
    pub fn check(&self) -> Result<(), ConsoleError> {
        if requires_token(&self.addr) && self.tokens.is_none() {
            return Err(ConsoleError::TokenRequired { addr: self.addr });
        }
        Ok(())
    }
}

/// A running console. Dropping it stops the server (open streams end; the
/// browsers show the connection lost and retry).
pub struct Console {
    addr: SocketAddr,
    commands: mpsc::Receiver<ConsoleCommand>,
    _shutdown: watch::Sender<()>,
}

impl std::fmt::Debug for Console {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Console").field("addr", &self.addr).finish()
    }
}

/// What one server holds.
struct Shared {
    map: Bytes,
    page: Bytes,
    graph: Graph,
    latest: Latest,
    commands: mpsc::Sender<ConsoleCommand>,
    tokens: Option<Tokens>,
    viewers: Arc<Semaphore>,
    shutdown: watch::Receiver<()>,
}

type App = Arc<Shared>;

/// Everything [`Console::start`] and [`Console::spawn`] share: the checked
/// config, the bound socket, the router, the console and its sink.
struct Prepared {
    listener: std::net::TcpListener,
    router: Router,
    shutdown: watch::Receiver<()>,
    console: Console,
    sink: ConsoleSink,
}

fn prepare(config: ConsoleConfig, mission: &Mission) -> Result<Prepared, ConsoleError> {
    config.check()?;
    let bind_err = |source| ConsoleError::Bind {
        addr: config.addr,
        source,
    };
    let listener = std::net::TcpListener::bind(config.addr).map_err(bind_err)?;
    listener.set_nonblocking(true).map_err(bind_err)?;
    let addr = listener.local_addr().map_err(bind_err)?;
    let map = serde_json::to_vec(&MissionMap::new(mission)).map_err(ConsoleError::Map)?;
    let (snap_tx, snap_rx) = watch::channel(None);
    let (cmd_tx, cmd_rx) = mpsc::channel(COMMAND_QUEUE);
    let (shut_tx, shut_rx) = watch::channel(());
    let page = PAGE_HTML
        .replace("/*CSS*/", PAGE_CSS)
        .replace("/*JS*/", PAGE_JS);
    let app = Arc::new(Shared {
        map: Bytes::from(map),
        page: Bytes::from(page),
        graph: mission.graph.clone(),
        latest: snap_rx,
        commands: cmd_tx,
        tokens: config.tokens,
        viewers: Arc::new(Semaphore::new(MAX_VIEWERS)),
        shutdown: shut_rx.clone(),
    });
    Ok(Prepared {
        listener,
        router: router(app),
        shutdown: shut_rx,
        console: Console {
            addr,
            commands: cmd_rx,
            _shutdown: shut_tx,
        },
        sink: ConsoleSink::new(snap_tx),
    })
}

impl Console {
    /// Binds `config.addr` and serves on the current tokio runtime. The
    /// sink goes to the driver's [`base_core::monitor::Feed`]; the driver
    /// takes commands from [`Console::commands`].
    pub fn start(
        config: ConsoleConfig,
        mission: &Mission,
    ) -> Result<(Console, ConsoleSink), ConsoleError> {
        let handle = tokio::runtime::Handle::try_current().map_err(|_| ConsoleError::NoRuntime)?;
        let p = prepare(config, mission)?;
        let addr = p.console.addr;
        let listener = {
            let _in_runtime = handle.enter();
            tokio::net::TcpListener::from_std(p.listener)
                .map_err(|source| ConsoleError::Bind { addr, source })?
        };
        handle.spawn(serve(listener, p.router, p.shutdown));
        Ok((p.console, p.sink))
    }

    /// [`Console::start`] for synchronous drivers (the simulator's lockstep
    /// loop): the server runs on a runtime of its own on a new thread, and
    /// the driver polls [`Console::commands`] with `try_recv`.
    pub fn spawn(
        config: ConsoleConfig,
        mission: &Mission,
    ) -> Result<(Console, ConsoleSink), ConsoleError> {
        let p = prepare(config, mission)?;
        let addr = p.console.addr;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(ConsoleError::Runtime)?;
        let listener = {
            let _in_runtime = rt.enter();
            tokio::net::TcpListener::from_std(p.listener)
                .map_err(|source| ConsoleError::Bind { addr, source })?
        };
        let (router, shutdown) = (p.router, p.shutdown);
        std::thread::Builder::new()
            .name("console".into())
            .spawn(move || rt.block_on(serve(listener, router, shutdown)))
            .map_err(ConsoleError::Runtime)?;
        Ok((p.console, p.sink))
    }

    /// The address the server is bound to (the real port when asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// `http://ADDR/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The operators' commands, in arrival order: `recv().await` in an async
    /// driver, `try_recv()` once per tick in a synchronous one. Answer each.
    pub fn commands(&mut self) -> &mut mpsc::Receiver<ConsoleCommand> {
        &mut self.commands
    }
}

async fn serve(listener: tokio::net::TcpListener, router: Router, shutdown: watch::Receiver<()>) {
    let mut stop = shutdown.clone();
    let mut graceful = shutdown;
    let server = axum::serve(
        listener,
        router.into_make_service_with_connect_info::<SocketAddr>(),
    )
    .with_graceful_shutdown(async move {
        let _ = graceful.changed().await;
    });
    let mut server = std::pin::pin!(server.into_future());
    tokio::select! {
        r = &mut server => {
            if let Err(e) = r {
                tracing::error!(error = %e, "console server stopped");
            }
            return;
        }
        _ = stop.changed() => {}
    }
    // Streams end on the same signal; idle connections are closed.
    let _ = tokio::time::timeout(SHUTDOWN_GRACE, server).await;
}

fn router(app: App) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/api/map", get(map))
        .route("/api/state", get(state))
        .route("/api/events", get(events))
        .route("/api/command", post(command))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::map_response(common_headers))
        .with_state(app)
}

async fn common_headers(mut r: Response) -> Response {
    let h = r.headers_mut();
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    // The page's URL may carry the token: never send it anywhere else.
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.entry(header::CACHE_CONTROL)
        .or_insert(HeaderValue::from_static("no-store"));
    r
}

/// A JSON error body `{"error": message}`.
pub(crate) fn error(status: StatusCode, message: &str) -> Response {
    let body = serde_json::json!({ "error": message }).to_string();
    (
        status,
        [(header::CONTENT_TYPE, "application/json")],
        Body::from(body),
    )
        .into_response()
}

fn json(body: Bytes) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

fn denied(d: Denied) -> Response {
    match d {
        Denied::Unauthorized(m) => {
            let mut r = error(StatusCode::UNAUTHORIZED, &m);
            r.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"outrider console\""),
            );
            r
        }
        Denied::Forbidden(m) => error(StatusCode::FORBIDDEN, &m),
    }
}

/// The host name of a `Host` header value, without its port.
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match host.rsplit_once(':') {
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) => name,
        _ => host,
    }
}

/// Whether a `Host` names this machine: `localhost` or a loopback address.
/// A console without tokens answers only those, so a web page on another
/// site cannot reach it through a DNS name it points at 127.0.0.1.
pub fn is_local_host(host: &str) -> bool {
    let name = host_name(host);
    name.eq_ignore_ascii_case("localhost")
        || name.to_ascii_lowercase().ends_with(".localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.to_canonical().is_loopback())
}

/// The token check (or, without tokens, the local-host check) for a request needing `need`.
fn guard(app: &Shared, headers: &HeaderMap, uri: &Uri, need: Role) -> Result<(), Response> {
    match &app.tokens {
        None => {
            let host = headers
                .get(header::HOST)
                .and_then(|h| h.to_str().ok())
                .unwrap_or("localhost");
            if is_local_host(host) {
                Ok(())
            } else {
                Err(error(
                    StatusCode::FORBIDDEN,
                    &format!(
                        "this console has no tokens and answers only requests for localhost or a \
                         loopback address, not for `{host}`"
                    ),
                ))
            }
        }
        Some(tokens) => {
            let auth = headers.get(header::AUTHORIZATION).map(|v| v.as_bytes());
            let presented = presented_token(auth, uri.query()).map_err(denied)?;
            tokens
                .authorize(presented.as_deref(), need)
                .map(|_| ())
                .map_err(denied)
        }
    }
}

async fn page(State(app): State<App>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = guard(&app, &headers, &uri, Role::Read) {
        return r;
    }
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            // Nothing from anywhere else: the page works offline and leaks nothing.
            (
                header::CONTENT_SECURITY_POLICY,
                "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; \
                 connect-src 'self'; img-src 'self' data:; base-uri 'none'; form-action 'none'; \
                 frame-ancestors 'none'",
            ),
        ],
        app.page.clone(),
    )
        .into_response()
}

async fn map(State(app): State<App>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = guard(&app, &headers, &uri, Role::Read) {
        return r;
    }
    json(app.map.clone())
}

async fn state(State(app): State<App>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = guard(&app, &headers, &uri, Role::Read) {
        return r;
    }
    let latest = app.latest.borrow().clone();
    match latest {
        Some(frame) => json(frame_json(&frame)),
        None => error(
            StatusCode::SERVICE_UNAVAILABLE,
            "no snapshot yet: the mission has not been shown to the console",
        ),
    }
}

/// One viewer's live stream.
struct Viewer {
    latest: Latest,
    shutdown: watch::Receiver<()>,
    keep_alive: tokio::time::Interval,
    started: bool,
    _slot: tokio::sync::OwnedSemaphorePermit,
}

async fn next_frame(mut v: Viewer) -> Option<(Result<Bytes, Infallible>, Viewer)> {
    if !v.started {
        v.started = true;
        return Some((Ok(Bytes::from(format!("retry: {RETRY_MS}\n\n"))), v));
    }
    loop {
        tokio::select! {
            r = v.latest.changed() => {
                r.ok()?;
                let frame = v.latest.borrow_and_update().clone();
                if let Some(f) = frame {
                    v.keep_alive.reset();
                    return Some((Ok(f), v));
                }
            }
            _ = v.shutdown.changed() => return None,
            _ = v.keep_alive.tick() => {
                return Some((Ok(Bytes::from_static(b": keep-alive\n\n")), v));
            }
        }
    }
}

async fn events(State(app): State<App>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = guard(&app, &headers, &uri, Role::Read) {
        return r;
    }
    let Ok(slot) = app.viewers.clone().try_acquire_owned() else {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            &format!("too many viewers (limit {MAX_VIEWERS}): close one and try again"),
        );
    };
    let mut latest = app.latest.clone();
    // The current snapshot first, then every new one.
    latest.mark_changed();
    let start = tokio::time::Instant::now() + KEEP_ALIVE;
    let viewer = Viewer {
        latest,
        shutdown: app.shutdown.clone(),
        keep_alive: tokio::time::interval_at(start, KEEP_ALIVE),
        started: false,
        _slot: slot,
    };
    let stream = futures_util::stream::unfold(viewer, next_frame);
    (
        [
            (header::CONTENT_TYPE, "text/event-stream"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        Body::from_stream(stream),
    )
        .into_response()
}

/// Refuses a command from a page of another origin (a browser names it).
fn same_origin(headers: &HeaderMap) -> Result<(), Response> {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return Ok(());
    };
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
    let origin = origin.to_str().unwrap_or("");
    let ok = host.is_some_and(|h| {
        origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"))
            == Some(h)
    });
    if ok {
        Ok(())
    } else {
        Err(error(
            StatusCode::FORBIDDEN,
            &format!("a command from a page of another origin (`{origin}`) is refused"),
        ))
    }
}

async fn command(
    State(app): State<App>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    req: Request,
) -> Response {
    let (parts, body) = req.into_parts();
    if let Err(r) = guard(&app, &parts.headers, &parts.uri, Role::Command) {
        return r;
    }
    if let Err(r) = same_origin(&parts.headers) {
        return r;
    }
    let json_body = parts
        .headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.split(';')
                .next()
                .is_some_and(|t| t.trim().eq_ignore_ascii_case("application/json"))
        });
    if !json_body {
        return error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "a command is JSON: send it with `Content-Type: application/json`",
        );
    }
    let too_large = || {
        error(
            StatusCode::PAYLOAD_TOO_LARGE,
            &format!("the command body is larger than {MAX_BODY} bytes"),
        )
    };
    let declared = parts
        .headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if declared.is_some_and(|n| n > MAX_BODY as u64) {
        return too_large();
    }
    let Ok(bytes) = axum::body::to_bytes(body, MAX_BODY).await else {
        return too_large();
    };
    let command = match parse_command(&bytes, &app.graph) {
        Ok(c) => c,
        Err(m) => return error(StatusCode::BAD_REQUEST, &m),
    };
    let (reply, answer) = oneshot::channel();
    let c = ConsoleCommand {
        command,
        peer,
        reply,
    };
    let gone = || {
        error(
            StatusCode::SERVICE_UNAVAILABLE,
            "the mission is over: it takes no more commands",
        )
    };
    if command == OperatorCommand::Abort {
        match tokio::time::timeout(COMMAND_TIMEOUT, app.commands.send(c)).await {
            Ok(Ok(())) => {}
            Ok(Err(_)) => return gone(),
            Err(_) => return unanswered(),
        }
    } else if let Err(e) = app.commands.try_send(c) {
        return match e {
            mpsc::error::TrySendError::Full(_) => error(
                StatusCode::SERVICE_UNAVAILABLE,
                &format!("busy: {COMMAND_QUEUE} console commands are already waiting; try again"),
            ),
            mpsc::error::TrySendError::Closed(_) => gone(),
        };
    }
    match tokio::time::timeout(COMMAND_TIMEOUT, answer).await {
        Ok(Ok(Ok(()))) => json(Bytes::from_static(b"{\"ok\":true}")),
        Ok(Ok(Err(why))) => error(StatusCode::CONFLICT, &why),
        Ok(Err(_)) => gone(),
        Err(_) => unanswered(),
    }
}

fn unanswered() -> Response {
    error(
        StatusCode::GATEWAY_TIMEOUT,
        &format!(
            "the mission did not take the command within {} s",
            COMMAND_TIMEOUT.as_secs()
        ),
    )
}

async fn not_found(uri: Uri) -> Response {
    error(
        StatusCode::NOT_FOUND,
        &format!(
            "no such page: {} (the console has /, /api/map, /api/state, /api/events, /api/command)",
            uri.path()
        ),
    )
}

async fn method_not_allowed(req: Request) -> Response {
    error(
        StatusCode::METHOD_NOT_ALLOWED,
        &format!(
            "{} is not served for {} (POST only /api/command; GET the rest)",
            req.method(),
            req.uri().path()
        ),
    )
}
