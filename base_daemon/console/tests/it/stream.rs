//! The live stream: every viewer gets every snapshot, in order; a viewer
//! that joins late gets the current one at once; the stream ends with the
//! console; the number of viewers is bounded.

use base_console::MAX_VIEWERS;
use hyper::StatusCode;

use crate::support::*;

#[tokio::test]
async fn three_viewers_each_get_every_snapshot_in_order() {
    let mut live = Live::start(None);
    let url = live.url("/api/events");
    let mut viewers = Vec::new();
    for _ in 0..3 {
        let mut v = Sse::open(&url).await;
        // The stream opens with its reconnection delay.
        assert!(v.block().await.unwrap().starts_with("retry: "));
        viewers.push(v);
    }
    let mut published = Vec::new();
    let mut seen = vec![Vec::new(); viewers.len()];
    for _ in 0..4 {
        let t = live.step();
        published.push(t);
        for (v, seen) in viewers.iter_mut().zip(&mut seen) {
            let s = v.state().await.expect("a snapshot");
            assert_eq!(s["robots"].as_array().unwrap().len(), 2);
            seen.push(s["t_ms"].as_u64().unwrap());
        }
    }
    for s in &seen {
        assert_eq!(s, &published);
    }

    // A late viewer starts with the current snapshot.
    let mut late = Sse::open(&url).await;
    let first = late.state().await.unwrap();
    assert_eq!(first["t_ms"].as_u64(), published.last().copied());
}

#[tokio::test]
async fn the_stream_ends_when_the_console_stops() {
    let mut live = Live::start(None);
    let mut v = Sse::open(&live.url("/api/events")).await;
    live.step();
    assert!(v.state().await.is_some());
    let Live { console, feed, .. } = live;
    drop(console);
    drop(feed);
    while v.block().await.is_some() {}
}

#[tokio::test]
async fn viewers_beyond_the_limit_are_refused() {
    let live = Live::start(None);
    let url = live.url("/api/events");
    let mut open = Vec::new();
    for _ in 0..MAX_VIEWERS {
        open.push(Sse::open(&url).await);
    }
    let a = get(&url).await;
    assert_eq!(a.status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(a.error().contains("too many viewers"), "{}", a.body);
    // Closing one makes room.
    open.pop();
    let until = std::time::Instant::now() + WAIT;
    loop {
        let req = hyper::Request::get(&url)
            .body(http_body_util::Full::new(hyper::body::Bytes::new()))
            .unwrap();
        let r = client().request(req).await.unwrap();
        if r.status() == StatusCode::OK {
            break;
        }
        assert!(std::time::Instant::now() < until, "no room after a close");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
}
