//! Who may use the console: the pure decisions and the token file.

use std::net::SocketAddr;

use base_console::{
    ConsoleConfig, ConsoleError, Denied, Role, TokenFileError, Tokens, is_local_host,
    presented_token, requires_token,
};

use crate::support::token_file;

fn addr(s: &str) -> SocketAddr {
    s.parse().unwrap()
}

#[test]
fn only_loopback_addresses_go_without_a_token() {
    for a in [
        "127.0.0.1:8080",
        "127.1.2.3:0",
        "[::1]:8080",
        "[::ffff:127.0.0.1]:80",
    ] {
        assert!(!requires_token(&addr(a)), "{a}");
    }
    for a in [
        "0.0.0.0:8080",
        "[::]:8080",
        "192.168.1.10:8080",
        "10.0.0.1:80",
        "[fe80::1]:80",
        "[::ffff:10.0.0.1]:80",
    ] {
        assert!(requires_token(&addr(a)), "{a}");
    }
}

#[test]
fn a_non_loopback_console_without_tokens_does_not_start() {
    let err = ConsoleConfig::new(addr("0.0.0.0:0"), None).unwrap_err();
    assert!(matches!(err, ConsoleError::TokenRequired { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("0.0.0.0:0") && text.contains("--console-token"),
        "{text}"
    );
    // Nor through start with a config built by hand (checked before binding).
    let config = ConsoleConfig {
        addr: addr("0.0.0.0:0"),
        tokens: None,
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let _in = rt.enter();
    let err = base_console::Console::start(config, &crate::support::mission()).unwrap_err();
    assert!(matches!(err, ConsoleError::TokenRequired { .. }), "{err}");
}

fn tokens(read: Option<&str>, command: Option<&str>) -> Tokens {
    Tokens::new(
        read.map(str::to_string),
        command.map(str::to_string),
        std::path::Path::new("t.toml"),
    )
    .unwrap()
}

#[test]
fn the_token_decides_the_role() {
    let t = tokens(Some("watcher-1"), Some("operator-1"));
    assert_eq!(t.authorize(Some("watcher-1"), Role::Read), Ok(Role::Read));
    assert_eq!(
        t.authorize(Some("operator-1"), Role::Read),
        Ok(Role::Command)
    );
    assert_eq!(
        t.authorize(Some("operator-1"), Role::Command),
        Ok(Role::Command)
    );
    assert!(matches!(
        t.authorize(Some("watcher-1"), Role::Command),
        Err(Denied::Forbidden(m)) if m.contains("command token")
    ));
    assert!(matches!(
        t.authorize(None, Role::Read),
        Err(Denied::Unauthorized(m)) if m.contains("Bearer") && m.contains("?token=")
    ));
    for wrong in ["", "watcher-", "watcher-12", "operator-2", "WATCHER-1"] {
        assert!(
            matches!(
                t.authorize(Some(wrong), Role::Read),
                Err(Denied::Unauthorized(_))
            ),
            "{wrong:?}"
        );
    }
    // A console with a read token only takes no commands at all.
    let r = tokens(Some("watcher-1"), None);
    assert!(matches!(
        r.authorize(Some("watcher-1"), Role::Command),
        Err(Denied::Forbidden(m)) if m.contains("no command token")
    ));
    // One with a command token only: that token reads too.
    let c = tokens(None, Some("operator-1"));
    assert_eq!(
        c.authorize(Some("operator-1"), Role::Read),
        Ok(Role::Command)
    );
    // The tokens are never printed.
    let debug = format!("{t:?}");
    assert!(
        !debug.contains("watcher-1") && !debug.contains("operator-1"),
        "{debug}"
    );
}

#[test]
fn the_token_comes_from_the_header_or_the_query() {
    assert_eq!(
        presented_token(Some(b"Bearer abc"), Some("token=xyz")),
        Ok(Some("abc".into()))
    );
    assert_eq!(
        presented_token(None, Some("a=1&token=x%2By%3D&b")),
        Ok(Some("x+y=".into()))
    );
    assert_eq!(presented_token(None, Some("a=1")), Ok(None));
    assert_eq!(presented_token(None, None), Ok(None));
    assert!(matches!(
        presented_token(Some(b"Basic dXNlcjpwYXNz"), None),
        Err(Denied::Unauthorized(m)) if m.contains("Bearer")
    ));
}

#[test]
fn without_tokens_only_local_host_names_are_answered() {
    for h in [
        "localhost",
        "localhost:8080",
        "127.0.0.1:8080",
        "[::1]:8080",
        "console.localhost:1",
        "LOCALHOST",
    ] {
        assert!(is_local_host(h), "{h}");
    }
    for h in [
        "evil.example",
        "evil.example:8080",
        "10.0.0.1:8080",
        "localhost.evil.example",
        "[fe80::1]:80",
    ] {
        assert!(!is_local_host(h), "{h}");
    }
}

#[test]
fn a_token_file_is_checked_with_errors_naming_it() {
    let (_d, ok) = token_file("read = \"watcher-1\"\ncommand = \"operator-1\"\n");
    let t = Tokens::load(&ok).unwrap();
    assert!(t.has_command());
    let config = ConsoleConfig::new(addr("0.0.0.0:0"), Some(&ok)).unwrap();
    assert!(config.tokens.is_some());

    let cases: &[(&str, &str)] = &[
        ("", "holds no token"),
        ("read = \"\"", "read token is empty"),
        ("command = \"\"", "command token is empty"),
        ("read = \"has space\"", "printable ASCII"),
        ("read = \"same\"\ncommand = \"same\"", "are the same"),
        ("read = \"a\"\nwrite = \"b\"", "unknown field `write`"),
        ("read = 5", "expected"),
        ("read = \"unterminated", "expected `read"),
    ];
    for (text, msg) in cases {
        let (_d, p) = token_file(text);
        let err = Tokens::load(&p).unwrap_err().to_string();
        assert!(err.contains(msg), "{text:?}: {err}");
        assert!(
            err.contains(&p.display().to_string()),
            "names the file: {err}"
        );
    }
    // A token never appears in an error about its file.
    let (_d, p) = token_file("read = \"secret-token-value\"\nbogus");
    let err = Tokens::load(&p).unwrap_err().to_string();
    assert!(!err.contains("secret-token-value"), "{err}");

    let missing = ok.with_file_name("absent.toml");
    let err = Tokens::load(&missing).unwrap_err();
    assert!(matches!(err, TokenFileError::File(_)), "{err}");
    assert!(err.to_string().contains("absent.toml"), "{err}");

    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ok, std::fs::Permissions::from_mode(0o644)).unwrap();
    let err = Tokens::load(&ok).unwrap_err().to_string();
    assert!(err.contains("0644") && err.contains("chmod 600"), "{err}");
    let err = ConsoleConfig::new(addr("0.0.0.0:0"), Some(&ok)).unwrap_err();
    assert!(matches!(err, ConsoleError::Tokens(_)), "{err}");
}
