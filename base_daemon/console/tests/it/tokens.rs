//! A console with tokens, live (on loopback, where they are optional but
//! enforced once given): refusals are 401/403 with a JSON error and never
//! reach the driver.

use base_console::Tokens;
use base_core::coordinator::OperatorCommand;
use hyper::StatusCode;
use tokio::sync::mpsc::error::TryRecvError;

use crate::support::*;

fn with_tokens() -> Live {
    let t = Tokens::new(
        Some("watcher-1".into()),
        Some("operator-1".into()),
        std::path::Path::new("test"),
    )
    .unwrap();
    let mut live = Live::start(Some(t));
    live.step();
    live
}

#[tokio::test]
async fn without_the_right_token_nothing_is_shown() {
    let live = with_tokens();
    for path in ["/", "/api/map", "/api/state", "/api/events"] {
        let a = get(&live.url(path)).await;
        assert_eq!(a.status, StatusCode::UNAUTHORIZED, "{path}");
        assert!(a.error().contains("needs a token"), "{path}: {}", a.body);
        assert!(a.headers.contains_key("www-authenticate"));
        let a = get(&live.url(&format!("{path}?token=nope"))).await;
        assert_eq!(a.status, StatusCode::UNAUTHORIZED, "{path}");
        assert!(a.error().contains("not valid"), "{}", a.body);
        let a = get_with(&live.url(path), &[("authorization", "Bearer watcher-2")]).await;
        assert_eq!(a.status, StatusCode::UNAUTHORIZED, "{path}");
    }
}

#[tokio::test]
async fn the_read_token_watches_in_the_url_or_the_header() {
    let live = with_tokens();
    let a = get(&live.url("/?token=watcher-1")).await;
    assert_eq!(a.status, StatusCode::OK);
    let a = get_with(
        &live.url("/api/state"),
        &[("authorization", "Bearer watcher-1")],
    )
    .await;
    assert_eq!(a.status, StatusCode::OK);
    assert_eq!(a.json()["robots"].as_array().unwrap().len(), 2);
    // The live stream takes the token in the URL (an EventSource cannot set headers).
    let mut s = Sse::open(&live.url("/api/events?token=watcher-1")).await;
    assert!(s.state().await.is_some());
    // The command token watches too.
    let a = get(&live.url("/api/map?token=operator-1")).await;
    assert_eq!(a.status, StatusCode::OK);
}

#[tokio::test]
async fn only_the_command_token_commands() {
    let mut live = with_tokens();
    let url = live.url("/api/command");
    let body = r#"{"command":"stop"}"#;
    let a = post(&url, body, &[]).await;
    assert_eq!(a.status, StatusCode::UNAUTHORIZED);
    let a = post(&url, body, &[("authorization", "Bearer watcher-1")]).await;
    assert_eq!(a.status, StatusCode::FORBIDDEN);
    assert!(a.error().contains("may only watch"), "{}", a.body);
    let a = post(&format!("{url}?token=watcher-1"), body, &[]).await;
    assert_eq!(a.status, StatusCode::FORBIDDEN);
    // A refused malformed command is refused for its token first: nothing parsed.
    let a = post(&url, "{", &[("authorization", "Bearer nope")]).await;
    assert_eq!(a.status, StatusCode::UNAUTHORIZED);
    assert!(matches!(
        live.console.commands().try_recv(),
        Err(TryRecvError::Empty)
    ));

    let req =
        tokio::spawn(
            async move { post(&url, body, &[("authorization", "Bearer operator-1")]).await },
        );
    let c = live.console.commands().recv().await.unwrap();
    assert_eq!(c.command, OperatorCommand::Stop);
    c.answer(Ok(()));
    assert_eq!(req.await.unwrap().status, StatusCode::OK);
}
