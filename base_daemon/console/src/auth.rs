//! Who may use the console. A console on a loopback address is the
//! operator's own machine and needs no token; on any other address anyone on
//! the network could reach it, so it refuses to start without a token file
//! ([`requires_token`]). Tokens come in two roles: `read` may watch (every
//! GET), `command` may also act (POST). The decision for one request is the
//! pure function [`Tokens::authorize`], so it is tested without a socket.
//!
//! Token file (TOML, readable by its owner only, like the link keys):
//!
//! ```toml
//! read = "a-long-random-string"     # optional: watch only
//! command = "another-random-string" # optional: watch and command
//! ```
//!
//! Tokens are compared in constant time (`subtle`), never logged, and
//! [`Tokens`]' `Debug` does not print them.

use std::fmt;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_msgs::files::{FileError, MAX_KEY_FILE, read_secret_capped};
use subtle::ConstantTimeEq;

/// Whether a console bound to `addr` must have tokens: everything but
/// loopback (127.0.0.0/8, `::1`, and `::ffff:127.x.y.z`). The unspecified
/// address (`0.0.0.0`, `::`) listens on every interface, so it needs them.
pub fn requires_token(addr: &SocketAddr) -> bool {
    !addr.ip().to_canonical().is_loopback()
}

/// What a request may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// The GET endpoints: the page, the map, the state, the live stream.
    Read,
    /// Also `POST /api/command`.
    Command,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Read => "read",
            Role::Command => "command",
        }
    }
}

/// Why a request was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Denied {
    /// No token, or one that is neither configured token (HTTP 401).
    Unauthorized(String),
    /// A valid token whose role does not allow this (HTTP 403).
    Forbidden(String),
}

impl Denied {
    pub fn message(&self) -> &str {
        match self {
            Denied::Unauthorized(m) | Denied::Forbidden(m) => m,
        }
    }
}

/// A token kept out of `Debug` output.
#[derive(Clone)]
struct Secret(String);

impl Secret {
    fn matches(&self, presented: &str) -> bool {
        bool::from(self.0.as_bytes().ct_eq(presented.as_bytes()))
    }
}

/// The configured tokens (at least one). See the module documentation.
#[derive(Clone)]
pub struct Tokens {
    read: Option<Secret>,
    command: Option<Secret>,
}

impl fmt::Debug for Tokens {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tokens")
            .field("read", &self.read.as_ref().map(|_| "<redacted>"))
            .field("command", &self.command.as_ref().map(|_| "<redacted>"))
            .finish()
    }
}

/// Why a token file cannot be used. Always names the file.
#[derive(Debug, thiserror::Error)]
pub enum TokenFileError {
    /// Missing, unreadable, too large, or readable by group or others.
    #[error("console token file {0}")]
    File(#[from] FileError),
    #[error("console token file {}: not UTF-8 text", path.display())]
    NotText { path: PathBuf },
    #[error(
        "console token file {}: {message}(expected `read = \"TOKEN\"` and/or `command = \"TOKEN\"`)",
        path.display()
    )]
    Toml { path: PathBuf, message: String },
    #[error(
        "console token file {}: holds no token; give `read = \"TOKEN\"` (watch only) and/or \
         `command = \"TOKEN\"` (watch and command)",
        path.display()
    )]
    NoTokens { path: PathBuf },
    #[error("console token file {}: the {role} token is empty", path.display())]
    Empty { path: PathBuf, role: &'static str },
    #[error(
        "console token file {}: the {role} token must be printable ASCII without spaces \
         (it travels in an HTTP header and a URL)",
        path.display()
    )]
    BadCharacters { path: PathBuf, role: &'static str },
    #[error(
        "console token file {}: the read and command tokens are the same, so a watcher could command",
        path.display()
    )]
    SameTokens { path: PathBuf },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TokenFile {
    read: Option<String>,
    command: Option<String>,
}

impl Tokens {
    /// Tokens from their values; `path` only names the source in errors.
    pub fn new(
        read: Option<String>,
        command: Option<String>,
        path: &Path,
    ) -> Result<Tokens, TokenFileError> {
        let path = || path.to_path_buf();
        let check = |t: Option<String>, role: &'static str| match t {
            None => Ok(None),
            Some(t) if t.is_empty() => Err(TokenFileError::Empty { path: path(), role }),
            Some(t) if !t.bytes().all(|b| b.is_ascii_graphic()) => {
                Err(TokenFileError::BadCharacters { path: path(), role })
            }
            Some(t) => Ok(Some(Secret(t))),
        };
        let read = check(read, "read")?;
        let command = check(command, "command")?;
        match (&read, &command) {
            (None, None) => return Err(TokenFileError::NoTokens { path: path() }),
            (Some(r), Some(c)) if c.matches(&r.0) => {
                return Err(TokenFileError::SameTokens { path: path() });
            }
            _ => {}
        }
        Ok(Tokens { read, command })
    }

    /// Loads a token file (see the module documentation).
    pub fn load(path: &Path) -> Result<Tokens, TokenFileError> {
        let bytes = read_secret_capped(path, MAX_KEY_FILE)?;
        let text = String::from_utf8(bytes).map_err(|_| TokenFileError::NotText {
            path: path.to_path_buf(),
        })?;
        let file: TokenFile = toml::from_str(&text).map_err(|e| TokenFileError::Toml {
            path: path.to_path_buf(),
            // Only the parser's message: never the file's text, which holds the tokens.
            message: format!("{}, ", e.message().trim_end_matches('\n')),
        })?;
        Tokens::new(file.read, file.command, path)
    }

    /// Whether a command token is configured.
    pub fn has_command(&self) -> bool {
        self.command.is_some()
    }

    /// The decision for one request that needs `need` and presented
    /// `presented` (`None`: no token given). The command token also reads.
    pub fn authorize(&self, presented: Option<&str>, need: Role) -> Result<Role, Denied> {
        let Some(t) = presented else {
            return Err(Denied::Unauthorized(
                "this console needs a token: send `Authorization: Bearer TOKEN` or add \
                 `?token=TOKEN` to the URL"
                    .into(),
            ));
        };
        // Both comparisons always run, so the time does not tell which one matched.
        let is_command = self.command.as_ref().is_some_and(|s| s.matches(t));
        let is_read = self.read.as_ref().is_some_and(|s| s.matches(t));
        let role = match (is_command, is_read) {
            (true, _) => Role::Command,
            (false, true) => Role::Read,
            (false, false) => {
                return Err(Denied::Unauthorized(
                    "the token is not valid for this console".into(),
                ));
            }
        };
        if role < need {
            return Err(Denied::Forbidden(if self.has_command() {
                "this token may only watch: commands need the command token".into()
            } else {
                "this token may only watch, and this console has no command token: it takes no commands"
                    .into()
            }));
        }
        Ok(role)
    }
}

/// The token a request presents: `Authorization: Bearer T` first, else the
/// `token` query parameter. `Err` for an `Authorization` header that is not
/// a bearer token.
pub fn presented_token<'a>(
    authorization: Option<&'a [u8]>,
    query: Option<&'a str>,
) -> Result<Option<String>, Denied> {
    if let Some(h) = authorization {
        let h = std::str::from_utf8(h).unwrap_or("");
        let Some(t) = h
            .strip_prefix("Bearer ")
            .or_else(|| h.strip_prefix("bearer "))
        else {
            return Err(Denied::Unauthorized(
                "the Authorization header must be `Bearer TOKEN`".into(),
            ));
        };
        return Ok(Some(t.trim().to_string()));
    }
    Ok(query.and_then(|q| query_param(q, "token")))
}

/// The first value of `name` in a URL query (`a=1&b=2`), percent-decoded
/// (`+` is a space).
pub fn query_param(query: &str, name: &str) -> Option<String> {
    query.split('&').find_map(|pair| {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        (percent_decode(k)? == name).then(|| percent_decode(v))?
    })
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while let Some(&c) = b.get(i) {
        match c {
            b'%' => {
                let hex = b.get(i + 1..i + 3)?;
                let v = u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?;
                out.push(v);
                i += 3;
            }
            b'+' => {
                out.push(b' ');
                i += 1;
            }
            _ => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8(out).ok()
}
