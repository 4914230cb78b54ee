//! Operator input: one command per line on stdin or on a local Unix control
//! socket (`--control PATH`; e.g. `echo stop | socat - UNIX-CONNECT:PATH`).
//!
//! Commands: `stop` (every agent finishes its primitive and holds; no
//! replanning), `resume`, `abort` (end the mission), `status` (print the
//! status lines), `help`. The socket answers each line with `ok`, the status,
//! the help or `error: ...`, then an empty line.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixListener;
use tokio::sync::mpsc;

use crate::coordinator::OperatorCommand;

/// The help text of the operator commands (also in `--help`).
pub const OPERATOR_HELP: &str = "\
Operator commands (one per line, on stdin or the --control socket):
  stop     every agent finishes its current primitive and holds; no replanning
  resume   continue after a stop
  abort    end the mission now (agents stop; the summary is printed)
  status   print the status lines
  help     this text";

/// One parsed line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorInput {
    Command(OperatorCommand),
    Status,
    Help,
}

/// Parses one line (case-insensitive, surrounding whitespace ignored).
pub fn parse_operator(line: &str) -> Result<OperatorInput, String> {
    match line.trim().to_ascii_lowercase().as_str() {
        "stop" | "hold" => Ok(OperatorInput::Command(OperatorCommand::Stop)),
        "resume" | "continue" => Ok(OperatorInput::Command(OperatorCommand::Resume)),
        "abort" => Ok(OperatorInput::Command(OperatorCommand::Abort)),
        "status" => Ok(OperatorInput::Status),
        "help" | "?" => Ok(OperatorInput::Help),
        other => Err(format!(
            "unknown operator command `{other}` (stop, resume, abort, status, help)"
        )),
    }
}

/// Reads stdin lines into `tx` until EOF (EOF is not an abort).
pub async fn stdin_task(tx: mpsc::Sender<OperatorCommand>, status: Arc<Mutex<String>>) {
    let mut lines = BufReader::new(tokio::io::stdin()).lines();
    while let Ok(Some(line)) = lines.next_line().await {
        if line.trim().is_empty() {
            continue;
        }
        match parse_operator(&line) {
            Ok(OperatorInput::Command(c)) => {
                if tx.send(c).await.is_err() {
                    return;
                }
            }
            Ok(OperatorInput::Status) => eprintln!("{}", read_status(&status)),
            Ok(OperatorInput::Help) => eprintln!("{OPERATOR_HELP}"),
            Err(e) => eprintln!("{e}"),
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

/// Serves the control socket: each connection sends lines, gets answers.
pub async fn control_task(
    listener: UnixListener,
    tx: mpsc::Sender<OperatorCommand>,
    status: Arc<Mutex<String>>,
) {
    while let Ok((stream, _)) = listener.accept().await {
        let tx = tx.clone();
        let status = status.clone();
        tokio::spawn(async move {
            let (r, mut w) = stream.into_split();
            let mut lines = BufReader::new(r).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                let answer = match parse_operator(&line) {
                    Ok(OperatorInput::Command(c)) => match tx.send(c).await {
                        Ok(()) => "ok".to_string(),
                        Err(_) => "error: the mission is over".to_string(),
                    },
                    Ok(OperatorInput::Status) => read_status(&status),
                    Ok(OperatorInput::Help) => OPERATOR_HELP.to_string(),
                    Err(e) => format!("error: {e}"),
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
