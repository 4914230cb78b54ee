//! The console's end of the monitor: a [`MonitorSink`] that serialises the
//! monitor's snapshot once per update and publishes it to every viewer. The
//! published value is the whole Server-Sent-Events frame (`event: state`,
//! the JSON, the blank line) in one reference-counted buffer; `/api/state`
//! answers with a slice of the same buffer, so neither a viewer nor a poll
//! costs another serialisation or copy.

use axum::body::Bytes;
use base_core::monitor::{Monitor, MonitorEvent, MonitorSink, Snapshot};
use tokio::sync::watch;

/// What goes before the JSON in a frame.
pub(crate) const FRAME_HEAD: &[u8] = b"event: state\ndata: ";
/// What goes after it.
pub(crate) const FRAME_TAIL: &[u8] = b"\n\n";

/// The latest published frame, `None` before the first update.
pub(crate) type Latest = watch::Receiver<Option<Bytes>>;

/// The JSON of a published frame.
pub(crate) fn frame_json(frame: &Bytes) -> Bytes {
    frame.slice(FRAME_HEAD.len()..frame.len().saturating_sub(FRAME_TAIL.len()))
}

/// Feeds the console from a [`base_core::monitor::Feed`] (or by
/// [`ConsoleSink::publish`] directly). Its updates fail once the console's
/// server is gone, so a feed drops it.
#[derive(Debug)]
pub struct ConsoleSink {
    tx: watch::Sender<Option<Bytes>>,
    /// The size of the last frame: the next one's buffer is allocated once.
    last_len: usize,
}

impl ConsoleSink {
    pub(crate) fn new(tx: watch::Sender<Option<Bytes>>) -> Self {
        ConsoleSink { tx, last_len: 4096 }
    }

    /// Serialises `snapshot` and makes it the latest for every viewer.
    pub fn publish(&mut self, snapshot: &Snapshot) -> std::io::Result<()> {
        let mut buf = Vec::with_capacity(self.last_len + 256);
        buf.extend_from_slice(FRAME_HEAD);
        // serde_json's compact form has no newline (strings escape theirs),
        // so the JSON is one SSE `data:` line.
        serde_json::to_writer(&mut buf, snapshot)?;
        buf.extend_from_slice(FRAME_TAIL);
        self.last_len = buf.len();
        self.tx.send(Some(Bytes::from(buf))).map_err(|_| {
            std::io::Error::new(
                std::io::ErrorKind::BrokenPipe,
                "the console's server has stopped",
            )
        })
    }

    /// Viewers connected to the live stream now.
    pub fn viewers(&self) -> usize {
        // The server keeps one receiver for `/api/state`.
        self.tx.receiver_count().saturating_sub(1)
    }
}

impl MonitorSink for ConsoleSink {
    fn update(
        &mut self,
        _now: u64,
        monitor: &Monitor,
        _events: &[MonitorEvent],
    ) -> std::io::Result<()> {
        self.publish(&monitor.snapshot())
    }

    fn finish(&mut self, _now: u64, monitor: &Monitor) -> std::io::Result<()> {
        self.publish(&monitor.snapshot())
    }

    fn name(&self) -> String {
        "console".to_string()
    }
}
