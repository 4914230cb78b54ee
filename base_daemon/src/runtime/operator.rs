//! Operator input: one command per line on stdin or on a local Unix control
//! socket (`--control PATH`; e.g. `echo stop | socat - UNIX-CONNECT:PATH`).
//!
//! Commands: `stop` (every agent finishes its primitive and holds; no
//! replanning), `resume`, `abort` (end the mission), `report A B
//! blocked|open` (the operator's observation of an edge, named by its two
//! nodes or as `e<N>`), `status` (print the status lines), `help`. The socket
//! answers each line with `ok`, the status, the help or `error: ...`, then an
//! empty line.
//!
//! Everything here is bounded, because the socket is an input the daemon does
//! not control: a line is at most [`MAX_OPERATOR_LINE`] bytes (a longer one is
//! answered with an error as soon as it passes the limit and discarded up to
//! its newline, never buffered), at most [`MAX_CONTROL_CONNECTIONS`]
//! connections are served at once (another is told so in one line and
//! closed), and commands reach the coordinator through an [`OperatorGate`]
//! that refuses `stop`, `resume` and `report` as busy rather than queue
//! without limit (see its documentation for the policy).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixListener;
use tokio::sync::{Semaphore, mpsc};

use base_core::coordinator::OperatorCommand;
use base_core::graph::Graph;
use shared_msgs::EdgeId;

/// Longest operator line accepted, in bytes (without its newline; a `\r`
/// before the newline counts).
pub const MAX_OPERATOR_LINE: usize = 4096;
/// Control-socket connections served at once.
pub const MAX_CONTROL_CONNECTIONS: usize = 8;
/// Operator commands queued toward the coordinator task.
pub const OPERATOR_QUEUE: usize = 16;
/// Messages queued toward one agent (not yet acknowledged) at or beyond which
/// `stop`, `resume` and `report` are refused as busy.
pub const LINK_SEND_QUEUE: usize = 32;
/// Pause after a failed `accept` (e.g. out of file descriptors) before the next.
pub const ACCEPT_RETRY: Duration = Duration::from_millis(100);

/// The help text of the operator commands (also in `--help`).
pub const OPERATOR_HELP: &str = "\
Operator commands (one per line, on stdin or the --control socket):
  stop     every agent finishes its current primitive and holds; no replanning
  resume   continue after a stop
  abort    end the mission now (agents stop; the summary is printed)
  report A B blocked|open
           the edge between nodes A and B (names as in the mission graph, either
           order; also A-B, or e<N> for the edge of index N, which `validate`
           prints beside each unknown edge) is blocked or open. The report
           overrides what the team knows; if it is news, executing agents are
           interrupted and the team replans
  status   print the status lines
  help     this text";

/// How `report` is written (in its errors).
const REPORT_USAGE: &str =
    "report A B blocked|open, report A-B blocked|open or report e<N> blocked|open";

/// One parsed line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorInput {
    Command(OperatorCommand),
    Status,
    Help,
}

/// Parses one line (case-insensitive, surrounding whitespace ignored). A
/// `report` names its edge in `graph`: by two node names (exactly as in the
/// graph, or in any ASCII case if that names one node), as `A B` or `A-B`,
/// either order, or as `e<N>`, the edge with index N.
pub fn parse_operator(line: &str, graph: &Graph) -> Result<OperatorInput, String> {
    let mut words = line.split_whitespace();
    if words
        .next()
        .is_some_and(|w| w.eq_ignore_ascii_case("report"))
    {
        return parse_report(&words.collect::<Vec<_>>(), graph)
            .map(|(edge, traversable)| {
                OperatorInput::Command(OperatorCommand::Observe { edge, traversable })
            })
            .map_err(|e| format!("report: {e}"));
    }
    match line.trim().to_ascii_lowercase().as_str() {
        "stop" | "hold" => Ok(OperatorInput::Command(OperatorCommand::Stop)),
        "resume" | "continue" => Ok(OperatorInput::Command(OperatorCommand::Resume)),
        "abort" => Ok(OperatorInput::Command(OperatorCommand::Abort)),
        "status" => Ok(OperatorInput::Status),
        "help" | "?" => Ok(OperatorInput::Help),
        other => Err(format!(
            "unknown operator command `{other}` (stop, resume, abort, report, status, help)"
        )),
    }
}

/// The words after `report`: the edge, then its state.
fn parse_report(words: &[&str], graph: &Graph) -> Result<(EdgeId, bool), String> {
    let Some((state, edge_words)) = words.split_last() else {
        return Err(format!("name an edge and its state: {REPORT_USAGE}"));
    };
    let traversable = if state.eq_ignore_ascii_case("blocked") {
        false
    } else if state.eq_ignore_ascii_case("open") {
        true
    } else {
        return Err(format!(
            "the line must end with the edge's state, `blocked` or `open`, not `{state}` ({REPORT_USAGE})"
        ));
    };
    let edge = match edge_words {
        [] => return Err(format!("name the edge before `{state}`: {REPORT_USAGE}")),
        [_, _, _, ..] => {
            return Err(format!(
                "too many words: {REPORT_USAGE} (a node name with spaces in it: use e<N>)"
            ));
        }
        words => graph.find_edge(words)?,
    };
    Ok((edge, traversable))
}

/// One line read by [`LineReader`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    /// A line of at most [`MAX_OPERATOR_LINE`] bytes (newline and a trailing
    /// `\r` removed; invalid UTF-8 replaced).
    Text(String),
    /// A line that passed the limit; the reader discards it up to its newline.
    TooLong,
}

impl Line {
    /// The error an over-long line is answered with.
    pub fn too_long_message() -> String {
        format!("operator line longer than {MAX_OPERATOR_LINE} bytes: discarded up to its newline")
    }
}

/// Splits a byte stream into lines of at most `limit` bytes without ever
/// holding more than `limit` bytes of a line.
pub struct LineReader<R> {
    inner: R,
    limit: usize,
    line: Vec<u8>,
    /// Inside an over-long line already reported: skip to its newline.
    discarding: bool,
}

impl<R: AsyncBufRead + Unpin> LineReader<R> {
    pub fn new(inner: R, limit: usize) -> Self {
        LineReader {
            inner,
            limit,
            line: Vec::new(),
            discarding: false,
        }
    }

    /// The next line, `Ok(None)` at the end of the stream. An over-long line
    /// is reported once, as soon as it passes the limit. Not cancel-safe.
    pub async fn next_line(&mut self) -> std::io::Result<Option<Line>> {
        loop {
            let chunk = self.inner.fill_buf().await?;
            if chunk.is_empty() {
                let was_discarding = std::mem::replace(&mut self.discarding, false);
                if was_discarding || self.line.is_empty() {
                    return Ok(None);
                }
                return Ok(Some(self.take()));
            }
            let newline = chunk.iter().position(|b| *b == b'\n');
            let part = newline.unwrap_or(chunk.len());
            let used = newline.map_or(part, |i| i + 1);
            let over = !self.discarding && self.line.len() + part > self.limit;
            if !self.discarding && !over {
                self.line.extend_from_slice(&chunk[..part]);
            }
            self.inner.consume(used);
            if over {
                self.line.clear();
                // Still inside the line: skip the rest of it later.
                self.discarding = newline.is_none();
                return Ok(Some(Line::TooLong));
            }
            if newline.is_some() {
                if std::mem::replace(&mut self.discarding, false) {
                    continue;
                }
                return Ok(Some(self.take()));
            }
        }
    }

    fn take(&mut self) -> Line {
        let mut bytes = std::mem::take(&mut self.line);
        if bytes.last() == Some(&b'\r') {
            bytes.pop();
        }
        Line::Text(String::from_utf8_lossy(&bytes).into_owned())
    }
}

/// Why an operator command was not passed on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SubmitError {
    #[error(
        "busy: {queued} messages are waiting to reach agent link {link} (limit {LINK_SEND_QUEUE}); \
         try again once it catches up"
    )]
    LinkBacklog { link: usize, queued: usize },
    #[error("busy: {OPERATOR_QUEUE} operator commands are already queued; try again")]
    QueueFull,
    #[error("the mission is over")]
    MissionOver,
}

/// The one way operator commands reach the coordinator task, with the
/// policy for when it or the links cannot keep up:
///
/// - `stop` and `resume` are refused with [`SubmitError`] "busy" when the
///   command queue ([`OPERATOR_QUEUE`]) is full, or when any link has
///   [`LINK_SEND_QUEUE`] or more messages not yet acknowledged by its agent
///   (each of these commands sends one message to every agent, so they would
///   otherwise pile up for an agent that is out of reach);
/// - `report` (an edge blocked or open) is treated as `stop` and `resume`
///   are: refused as busy on the same two conditions. It sends nothing
///   itself, but news makes the coordinator interrupt every executing agent
///   and send each a new command, so it too would pile up for an agent out of
///   reach; it is information, not a safety command, and can be repeated
///   once the link catches up (a report of what is already known is a no-op);
/// - `abort` is never refused: it waits for room in the queue (it ends the
///   mission, so it is sent at most once that matters).
#[derive(Clone)]
pub struct OperatorGate {
    tx: mpsc::Sender<OperatorCommand>,
    link_pending: Arc<[Arc<AtomicUsize>]>,
    /// The mission graph, which `report` lines name edges in.
    graph: Arc<Graph>,
}

impl OperatorGate {
    /// `link_pending`: each link's count of messages not yet acknowledged;
    /// `graph`: the mission's, for `report` lines.
    pub fn new(
        tx: mpsc::Sender<OperatorCommand>,
        link_pending: Vec<Arc<AtomicUsize>>,
        graph: Arc<Graph>,
    ) -> Self {
        OperatorGate {
            tx,
            link_pending: link_pending.into(),
            graph,
        }
    }

    /// Passes `c` on to the coordinator, or says why not.
    pub async fn submit(&self, c: OperatorCommand) -> Result<(), SubmitError> {
        if c == OperatorCommand::Abort {
            return self.tx.send(c).await.map_err(|_| SubmitError::MissionOver);
        }
        if let Some((link, queued)) = self
            .link_pending
            .iter()
            .map(|p| p.load(Ordering::Relaxed))
            .enumerate()
            .find(|(_, n)| *n >= LINK_SEND_QUEUE)
        {
            return Err(SubmitError::LinkBacklog {
                link: link + 1,
                queued,
            });
        }
        self.tx.try_send(c).map_err(|e| match e {
            mpsc::error::TrySendError::Full(_) => SubmitError::QueueFull,
            mpsc::error::TrySendError::Closed(_) => SubmitError::MissionOver,
        })
    }

    /// The answer to one line of operator input.
    async fn answer(&self, line: &Line, status: &Mutex<String>) -> Answer {
        let text = match line {
            Line::TooLong => return Answer::Error(Line::too_long_message()),
            Line::Text(t) => t,
        };
        match parse_operator(text, &self.graph) {
            Ok(OperatorInput::Command(c)) => match self.submit(c).await {
                Ok(()) => Answer::Ok,
                Err(e) => Answer::Error(e.to_string()),
            },
            Ok(OperatorInput::Status) => Answer::Text(read_status(status)),
            Ok(OperatorInput::Help) => Answer::Text(OPERATOR_HELP.to_string()),
            Err(e) => Answer::Error(e),
        }
    }
}

enum Answer {
    Ok,
    Text(String),
    Error(String),
}

/// Reads stdin lines into the gate until EOF (EOF is not an abort); answers on stderr.
pub async fn stdin_task(gate: OperatorGate, status: Arc<Mutex<String>>) {
    let mut lines = LineReader::new(BufReader::new(tokio::io::stdin()), MAX_OPERATOR_LINE);
    loop {
        let line = match lines.next_line().await {
            Ok(Some(l)) => l,
            Ok(None) => return,
            Err(e) => {
                tracing::warn!(error = %e, "stdin cannot be read: no more operator input from it");
                return;
            }
        };
        if matches!(&line, Line::Text(t) if t.trim().is_empty()) {
            continue;
        }
        match gate.answer(&line, &status).await {
            Answer::Ok => {}
            Answer::Text(t) => eprintln!("{t}"),
            Answer::Error(e) => eprintln!("error: {e}"),
        }
    }
}

fn read_status(status: &Mutex<String>) -> String {
    status.lock().map(|s| s.clone()).unwrap_or_default()
}

#[derive(Debug, thiserror::Error)]
#[error("control socket {path}: {source}")]
pub struct ControlSocketError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// Binds the control socket (replacing a stale socket file, never another file).
pub fn bind_control(path: &Path) -> Result<UnixListener, ControlSocketError> {
    use std::os::unix::fs::FileTypeExt;
    let err = |source| ControlSocketError {
        path: path.to_path_buf(),
        source,
    };
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if meta.file_type().is_socket() {
            std::fs::remove_file(path).map_err(err)?;
        } else {
            return Err(err(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists and is not a socket",
            )));
        }
    }
    UnixListener::bind(path).map_err(err)
}

/// The line a connection beyond [`MAX_CONTROL_CONNECTIONS`] gets before it is closed.
pub fn too_many_connections_message() -> String {
    format!(
        "error: too many control connections (limit {MAX_CONTROL_CONNECTIONS}); close one and try again\n"
    )
}

/// Serves the control socket: each connection sends lines, gets answers.
pub async fn control_task(listener: UnixListener, gate: OperatorGate, status: Arc<Mutex<String>>) {
    let slots = Arc::new(Semaphore::new(MAX_CONTROL_CONNECTIONS));
    loop {
        let stream = match listener.accept().await {
            Ok((s, _)) => s,
            Err(e) => {
                tracing::warn!(error = %e, "control socket: accept failed");
                tokio::time::sleep(ACCEPT_RETRY).await;
                continue;
            }
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            // A fresh socket's send buffer holds one short line: never blocks.
            let _ = stream.try_write(too_many_connections_message().as_bytes());
            tracing::warn!(
                limit = MAX_CONTROL_CONNECTIONS,
                "control socket: connection refused, too many open"
            );
            continue;
        };
        let gate = gate.clone();
        let status = status.clone();
        tokio::spawn(async move {
            let _slot = slot;
            let (r, mut w) = stream.into_split();
            let mut lines = LineReader::new(BufReader::new(r), MAX_OPERATOR_LINE);
            while let Ok(Some(line)) = lines.next_line().await {
                let answer = match gate.answer(&line, &status).await {
                    Answer::Ok => "ok".to_string(),
                    Answer::Text(t) => t,
                    Answer::Error(e) => format!("error: {e}"),
                };
                let answer = match answer.trim_end() {
                    "" => "(no status yet)",
                    a => a,
                };
                if w.write_all(format!("{answer}\n\n").as_bytes())
                    .await
                    .is_err()
                {
                    return;
                }
            }
        });
    }
}
