//! The live web console of the base station (`base_daemon run --console
//! ADDR`; the simulator can serve it too). It exists so an operator sees
//! the mission as it unfolds (map, robots, links, planner, events) and can
//! stop, resume, abort or report an edge from a browser, without anything
//! but this binary: the page, its script and its style are embedded, and it
//! loads nothing from elsewhere (no CDN, no fonts), so it works offline.
//!
//! The console is a view of [`base_core::monitor`], whose types are the
//! contract: the driver feeds a [`base_core::monitor::Feed`], one of whose
//! sinks is the [`ConsoleSink`]; the console owns no mission state.
//!
//! # Endpoints
//!
//! | | |
//! | --- | --- |
//! | `GET /` | the page |
//! | `GET /api/map` | [`base_core::monitor::MissionMap`] as JSON (serialised once) |
//! | `GET /api/state` | the latest [`base_core::monitor::Snapshot`] as JSON (503 before the first) |
//! | `GET /api/events` | Server-Sent Events: `event: state` with the snapshot JSON on every update, serialised once for all viewers; a keep-alive comment every [`KEEP_ALIVE`] |
//! | `POST /api/command` | `{"command":"stop"\|"resume"\|"abort"}` or `{"command":"report","edge":"A-B" or N,"state":"blocked"\|"open"}`: 200 `{"ok":true}`, else 4xx/5xx `{"error":"..."}` |
//!
//! Every error is JSON `{"error": "..."}` naming what is wrong: 400 bad
//! JSON, unknown command or edge; 401 no or wrong token; 403 a read token
//! on a command, or a page of another origin; 409 the mission refused the
//! command (e.g. busy); 413 a body over [`MAX_BODY`]; 415 not JSON; 503
//! too many viewers, the queue full, or the mission over; 504 no answer.
//!
//! # Who may use it ([`auth`])
//!
//! On a loopback address no token is needed (and only requests for
//! `localhost` or a loopback address are answered). On any other address
//! [`Console::start`] refuses to start without tokens
//! ([`ConsoleConfig::new`] with a token file: `read = "..."` and/or
//! `command = "..."`). A token goes in `Authorization: Bearer T` or in
//! `?token=T` (an `EventSource` cannot set headers: the page takes the token
//! from its own URL, `http://HOST:PORT/?token=T`, and uses it for every
//! request). The read token may GET; the command token may also POST.
//!
//! # Driving it
//!
//! ```ignore
//! let (mut console, sink) = Console::start(ConsoleConfig::new(addr, None)?, &mission)?;
//! feed.add(Box::new(sink));
//! // in the driver's loop:
//! while let Ok(c) = console.commands().try_recv() { /* submit c.command, then */ c.answer(Ok(())) }
//! ```
//!
//! [`Console::start`] serves on the current tokio runtime; [`Console::spawn`]
//! runs a runtime of its own on a thread for synchronous drivers.
//!
//! # The page's elements (stable: browser tests read them)
//!
//! | selector | what |
//! | --- | --- |
//! | `#conn` | connection state text: `connecting`, `live`, `reconnecting`, `refused` (a 401/403; `data-state` the same) |
//! | `#status` | `STOPPED` while stopped, else the team phase upper-cased (`STARTING`, `EXECUTING`, `GATHERING`, `COMPLETE`); `data-stopped="true"\|"false"` |
//! | `#mission` | the mission name |
//! | `#clock` | mission time `m:ss` (the team's elapsed time) |
//! | `#map svg` | the map; y up is north |
//! | `#map svg g.edge[data-edge=ID]` | an edge (`data-name="A-B"`, `data-state="unknown"\|"open"\|"blocked"`, `data-source="prior"\|"robot"\|"operator"`, `data-p-blocked`); its `<title>` says who settled it and when |
//! | `#map svg text.p-blocked[data-edge=ID]` | the `p_blocked` label of an uncertain edge |
//! | `#map svg circle.node[data-node=NAME]` | a node |
//! | `#map svg g.robot[data-name=NAME]` | a robot: `data-x`, `data-y` (ENU metres of the latest pose, empty before one), `data-heading` (rad, from East counter-clockwise), `data-phase`; an arrow for its heading |
//! | `#map svg polyline.track[data-robot=NAME]` | its track |
//! | `#map svg polyline.route[data-robot=NAME]` | its current command's route (`data-command` the id; no points when idle) |
//! | `#team tr[data-robot=NAME]` | a team row; cells `td.name`, `td.phase`, `td.command`, `td.eta`, `td.link` (the link state: `ok`, `degraded`, `lost`, `none`), `td.rtt`, `td.loss`, `td.retx`, `td.ekf`, `td.heard` |
//! | `#fig-makespan`, `#fig-decision`, `#fig-mean-decision`, `#fig-decisions`, `#fig-epoch`, `#fig-phase`, `#fig-remaining` | the planner's figures (expected makespan s, last and mean decision ms, decisions, epoch, team phase, expected remaining) |
//! | `#sensed li[data-edge=ID]` | a sense result (`data-robot`, `data-traversable`), newest first |
//! | `#log li[data-seq=N]` | a log line (`data-level`), merged by `seq`, newest first |
//! | `#btn-stop`, `#btn-resume`, `#btn-abort` | the commands (abort asks `confirm()` first) |
//! | `#report-edge` (select, values are edge ids), `#report-state` (`blocked`/`open`), `#btn-report` | the edge report |
//! | `#cmd-result` | the last command's answer (`data-ok="true"\|"false"`) |

pub mod auth;
pub mod command;
mod server;
mod sink;

use std::net::SocketAddr;

pub use auth::{Denied, Role, TokenFileError, Tokens, presented_token, requires_token};
pub use command::{ConsoleCommand, describe_command, parse_command};
pub use server::{
    COMMAND_QUEUE, COMMAND_TIMEOUT, Console, ConsoleConfig, KEEP_ALIVE, MAX_BODY, MAX_VIEWERS,
    RETRY_MS, SHUTDOWN_GRACE, is_local_host,
};
pub use sink::ConsoleSink;

/// The page; `/*CSS*/` and `/*JS*/` are replaced by the two below once per console.
const PAGE_HTML: &str = include_str!("assets/index.html");
const PAGE_CSS: &str = include_str!("assets/console.css");
const PAGE_JS: &str = include_str!("assets/console.js");

/// Why a console did not start.
#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    #[error(
        "console address {addr} is not a loopback address: anyone who can reach it could watch \
         and command the mission, so it needs a token file (--console-token FILE, TOML with \
         `read = \"...\"` and/or `command = \"...\"`), or listen on 127.0.0.1"
    )]
    TokenRequired { addr: SocketAddr },
    #[error(transparent)]
    Tokens(#[from] TokenFileError),
    #[error("console: cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error(
        "console: Console::start needs a tokio runtime (synchronous drivers use Console::spawn)"
    )]
    NoRuntime,
    #[error("console: cannot start its server thread: {0}")]
    Runtime(std::io::Error),
    #[error("console: cannot serialise the mission map: {0}")]
    Map(serde_json::Error),
}
