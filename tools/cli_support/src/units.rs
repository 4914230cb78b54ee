//! The shipped systemd units (`deploy/systemd/`), read the way systemd reads
//! their `ExecStart=`: so that the tests of each program can check that the
//! command line a unit runs is one that program accepts, and a renamed flag
//! cannot leave a unit behind.

use std::path::{Path, PathBuf};

/// `deploy/systemd/` of this workspace.
pub fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/systemd")
}

/// The value of `KEY=` in a unit or an environment file (the last one wins,
/// as in systemd), `None` if absent.
pub fn value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix(key)?.strip_prefix('='))
}

/// The argv of the unit's `ExecStart=`, `$VAR`s expanded from `env` (an
/// `EnvironmentFile`'s text) and split at whitespace as systemd splits an
/// unquoted `$VAR`.
pub fn exec_start(unit: &str, env: &str) -> Vec<String> {
    value(unit, "ExecStart")
        .unwrap_or_default()
        .split_whitespace()
        .flat_map(|word| match word.strip_prefix('$') {
            Some(var) => value(env, var)
                .unwrap_or_default()
                .split_whitespace()
                .map(String::from)
                .collect(),
            None => vec![word.to_string()],
        })
        .collect()
}

/// Reads `deploy/systemd/NAME`.
pub fn read(name: &str) -> String {
    let path = dir().join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exec_start_expands_environment_variables_into_words() {
        let unit = "[Service]\nExecStart=/bin/x run --a 1 $ARGS\n";
        let env = "# c\nARGS=--b 2 --c\n";
        assert_eq!(
            exec_start(unit, env),
            ["/bin/x", "run", "--a", "1", "--b", "2", "--c"]
        );
        assert_eq!(exec_start(unit, ""), ["/bin/x", "run", "--a", "1"]);
        assert_eq!(value("A=1\nA=2\n", "A"), Some("2"));
    }
}
