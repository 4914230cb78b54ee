//! The console's operator commands: the JSON a `POST /api/command` carries,
//! parsed into the coordinator's [`OperatorCommand`] with an error that says
//! what is wrong, and the [`ConsoleCommand`] the driver receives (the
//! command, who sent it, and where to answer).
//!
//! ```json
//! {"command": "stop"}            // also "resume", "abort"
//! {"command": "report", "edge": "A-B", "state": "blocked"}   // or "open"
//! {"command": "report", "edge": 3, "state": "open"}          // edge index
//! ```

use std::net::SocketAddr;

use base_core::coordinator::OperatorCommand;
use base_core::graph::Graph;
use serde::Deserialize;
use tokio::sync::oneshot;

/// One command from the console, for the driver. The driver passes
/// `command` on (the daemon through the same gate as its control socket)
/// and answers with [`ConsoleCommand::answer`]: `Ok` or why not. A command
/// that is never answered is reported to the browser as unanswered after
/// [`crate::COMMAND_TIMEOUT`].
#[derive(Debug)]
pub struct ConsoleCommand {
    pub command: OperatorCommand,
    /// The browser's address.
    pub peer: SocketAddr,
    pub reply: oneshot::Sender<Result<(), String>>,
}

impl ConsoleCommand {
    /// Answers the browser (ignored if it has gone).
    pub fn answer(self, result: Result<(), String>) {
        let _ = self.reply.send(result);
    }

    /// The command as the log shows it, e.g. `stop`, `report A-B blocked`.
    pub fn describe(&self, graph: &Graph) -> String {
        describe_command(&self.command, graph)
    }
}

/// An operator command in words (console log, daemon log).
pub fn describe_command(command: &OperatorCommand, graph: &Graph) -> String {
    match command {
        OperatorCommand::Stop => "stop".into(),
        OperatorCommand::Resume => "resume".into(),
        OperatorCommand::Abort => "abort".into(),
        OperatorCommand::Observe { edge, traversable } => format!(
            "report {} (e{edge}) {}",
            graph.edge_label(*edge),
            if *traversable { "open" } else { "blocked" }
        ),
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Request {
    command: String,
    /// `"A-B"`, `"A B"`, `"e3"` or `3`.
    #[serde(default)]
    edge: Option<serde_json::Value>,
    #[serde(default)]
    state: Option<String>,
}

/// The commands the console takes, for error messages.
const COMMANDS: &str = "stop, resume, abort or report";

/// Parses a command body (see the module documentation).
pub fn parse_command(body: &[u8], graph: &Graph) -> Result<OperatorCommand, String> {
    // serde would also take a struct from an array (`["stop"]`): only an object is a command.
    if body.trim_ascii_start().first() != Some(&b'{') {
        return Err(format!(
            "bad JSON: a command is a JSON object, e.g. {{\"command\":\"stop\"}}{}",
            if body.trim_ascii().is_empty() {
                " (the body is empty)"
            } else {
                ""
            }
        ));
    }
    let req: Request = serde_json::from_slice(body).map_err(|e| {
        format!(
            "bad JSON: {e} (expected {{\"command\":\"stop\"}} or \
             {{\"command\":\"report\",\"edge\":\"A-B\",\"state\":\"blocked\"}})"
        )
    })?;
    let simple = |c| {
        if req.edge.is_some() || req.state.is_some() {
            Err(format!(
                "`{}` takes no `edge` or `state` (only `report` does)",
                req.command
            ))
        } else {
            Ok(c)
        }
    };
    match req.command.as_str() {
        "stop" => simple(OperatorCommand::Stop),
        "resume" => simple(OperatorCommand::Resume),
        "abort" => simple(OperatorCommand::Abort),
        "report" => {
            let edge = match &req.edge {
                None => {
                    return Err(
                        "`report` needs an `edge`: \"A-B\" (its two nodes) or its index".into(),
                    );
                }
                Some(serde_json::Value::String(name)) => {
                    graph.find_edge(&name.split_whitespace().collect::<Vec<_>>())
                }
                Some(v) => match v.as_u64() {
                    Some(n) => graph.edge_by_index(&format!("e{n}"), n),
                    None => Err(format!(
                        "must be the edge's two nodes as a string (\"A-B\") or its index                          (a whole number from 0), not {v}"
                    )),
                },
            }
            .map_err(|e| format!("`edge`: {e}"))?;
            let traversable = match req.state.as_deref() {
                Some("blocked") => false,
                Some("open") => true,
                Some(other) => {
                    return Err(format!(
                        "`state` must be \"blocked\" or \"open\", not \"{other}\""
                    ));
                }
                None => return Err("`report` needs a `state`: \"blocked\" or \"open\"".into()),
            };
            Ok(OperatorCommand::Observe { edge, traversable })
        }
        other => Err(format!("unknown command `{other}`: expected {COMMANDS}")),
    }
}
