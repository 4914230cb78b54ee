//! A console over a real (scripted-free) station, and a small HTTP client.

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use base_console::{Console, ConsoleConfig, ConsoleSink, Tokens};
use base_core::coordinator::{Coordinator, CoordinatorConfig};
use base_core::graph::Mission;
use base_core::monitor::Feed;
use base_core::station::Station;
use http_body_util::{BodyExt, Full};
use hyper::body::{Bytes, Incoming};
use hyper::{Request, Response, StatusCode};
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;

/// Long enough for a loaded CI machine, short enough to fail a hang.
pub const WAIT: Duration = Duration::from_secs(20);

pub fn mission() -> Mission {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fig1/fig1.toml");
    base_core::load::load_any(&p).expect("fig1 loads")
}

pub fn loopback() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// The station a driver would own, with the console's sink in its feed.
pub struct Live {
    pub console: Console,
    pub feed: Feed,
    pub station: Station,
    pub now: u64,
    pub base: String,
}

impl Live {
    pub fn start(tokens: Option<Tokens>) -> Live {
        let m = mission();
        let config = ConsoleConfig {
            addr: loopback(),
            tokens,
        };
        let (console, sink) = Console::start(config, &m).expect("console starts");
        Live::around(console, sink, m)
    }

    pub fn around(console: Console, sink: ConsoleSink, m: Mission) -> Live {
        let mut feed = Feed::new(&m, 200);
        feed.add(Box::new(sink));
        let coord = Coordinator::new(m, "baseline", CoordinatorConfig::default(), 0);
        let base = format!("http://{}", console.local_addr());
        Live {
            console,
            feed,
            station: Station::new(coord, Vec::new()),
            now: 0,
            base,
        }
    }

    /// Time passes by one view period and the feed publishes a snapshot; its `t_ms`.
    pub fn step(&mut self) -> u64 {
        self.now += 200;
        self.station.poll(self.now);
        while self.station.poll_output().is_some() {}
        let view = self.station.view(self.now);
        self.feed
            .handle_view(self.now, view, self.station.coordinator().belief())
            .expect("the console takes the view");
        self.now
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }
}

pub type HttpClient = Client<HttpConnector, Full<Bytes>>;

pub fn client() -> HttpClient {
    Client::builder(TokioExecutor::new()).build_http()
}

/// A whole answer.
#[derive(Debug)]
pub struct Answer {
    pub status: StatusCode,
    pub headers: hyper::HeaderMap,
    pub body: String,
}

impl Answer {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }

    /// The `error` of a JSON error body.
    pub fn error(&self) -> String {
        self.json()["error"]
            .as_str()
            .unwrap_or_else(|| panic!("no error in {}", self.body))
            .to_string()
    }
}

pub async fn send(req: Request<Full<Bytes>>) -> Answer {
    let r = tokio::time::timeout(WAIT, client().request(req))
        .await
        .expect("answer in time")
        .expect("request goes through");
    collect(r).await
}

pub async fn collect(r: Response<Incoming>) -> Answer {
    let status = r.status();
    let headers = r.headers().clone();
    let body = tokio::time::timeout(WAIT, r.into_body().collect())
        .await
        .expect("body in time")
        .expect("body")
        .to_bytes();
    Answer {
        status,
        headers,
        body: String::from_utf8_lossy(&body).into_owned(),
    }
}

pub async fn get(url: &str) -> Answer {
    get_with(url, &[]).await
}

pub async fn get_with(url: &str, headers: &[(&str, &str)]) -> Answer {
    let mut b = Request::get(url);
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    send(b.body(Full::new(Bytes::new())).unwrap()).await
}

/// A JSON POST.
pub async fn post(url: &str, body: &str, headers: &[(&str, &str)]) -> Answer {
    let mut b = Request::post(url).header("content-type", "application/json");
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    send(b.body(Full::new(Bytes::from(body.to_string()))).unwrap()).await
}

/// A Server-Sent-Events reader.
pub struct Sse {
    body: Incoming,
    buf: String,
}

impl Sse {
    pub async fn open(url: &str) -> Sse {
        let req = Request::get(url)
            .header("accept", "text/event-stream")
            .body(Full::new(Bytes::new()))
            .unwrap();
        let r = tokio::time::timeout(WAIT, client().request(req))
            .await
            .expect("stream opens in time")
            .expect("stream request");
        assert_eq!(r.status(), StatusCode::OK, "stream refused");
        assert_eq!(
            r.headers()["content-type"],
            "text/event-stream",
            "{:?}",
            r.headers()
        );
        Sse {
            body: r.into_body(),
            buf: String::new(),
        }
    }

    /// The next block (up to a blank line), `None` at the end of the stream.
    pub async fn block(&mut self) -> Option<String> {
        loop {
            if let Some(i) = self.buf.find("\n\n") {
                let block = self.buf[..i].to_string();
                self.buf.drain(..i + 2);
                return Some(block);
            }
            let frame = tokio::time::timeout(WAIT, self.body.frame())
                .await
                .expect("a stream frame in time")?
                .expect("stream frame");
            if let Ok(data) = frame.into_data() {
                self.buf
                    .push_str(std::str::from_utf8(&data).expect("UTF-8"));
            }
        }
    }

    /// The next `state` event's snapshot (retry and comment blocks skipped).
    pub async fn state(&mut self) -> Option<serde_json::Value> {
        loop {
            let block = self.block().await?;
            if let Some(rest) = block.strip_prefix("event: state\ndata: ") {
                assert!(!rest.contains('\n'), "one data line: {block}");
                return Some(serde_json::from_str(rest).expect("snapshot JSON"));
            }
            assert!(
                block.starts_with("retry: ") || block.starts_with(':'),
                "unexpected block {block:?}"
            );
        }
    }
}

/// A token file with `text`, mode 0600, in a fresh directory.
pub fn token_file(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("console-tokens.toml");
    std::fs::write(&p, text).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    (dir, p)
}
