//! What the station task shows the operator besides its log: one
//! [`Feed`] of the mission's monitor with every sink the run has (the web
//! console's, and any the caller adds, e.g. a recorder), and the console's
//! commands, which take the same path as the control socket's
//! ([`OperatorGate::submit`]), so the journal records them and the same
//! busy policy applies.
//!
//! The feed sees every station output in order and, every
//! [`VIEW_PERIOD_MS`], the team view and the belief; a sink that fails is
//! logged once and dropped ([`Feed::handle_view`]) and the mission goes on.
//! Without a console or sinks there is no feed and nothing here costs anything.

use std::time::Duration;

use base_console::{Console, ConsoleCommand, ConsoleConfig, describe_command};
use base_core::graph::Mission;
use base_core::monitor::{Feed, Level, MonitorSink, VIEW_PERIOD_MS};
use base_core::station::{Output, Station};
use tokio::sync::mpsc;

use super::operator::OperatorGate;
use super::{NOTE_QUEUE, RunError};

/// Something for the station task to do.
pub(super) enum FeedEvent {
    /// A view is due.
    View,
    /// An operator's command from the console.
    Command(ConsoleCommand),
    /// A line for the console's log (an accepted console command).
    Note(String),
}

/// The feed, the console and its commands. See the module documentation.
pub(super) struct Viewers {
    feed: Option<Feed>,
    console: Option<Console>,
    gate: Option<OperatorGate>,
    notes_tx: mpsc::Sender<String>,
    notes_rx: mpsc::Receiver<String>,
    tick: Option<tokio::time::Interval>,
}

impl Viewers {
    /// Starts the console (if configured) and the feed (if anything consumes it).
    pub(super) fn start(
        mission: &Mission,
        console: Option<ConsoleConfig>,
        sinks: Vec<Box<dyn MonitorSink + Send>>,
    ) -> Result<Viewers, RunError> {
        let console = match console {
            Some(c) => {
                let (console, sink) = Console::start(c, mission)?;
                tracing::info!(url = %console.url(), "console open");
                Some((console, sink))
            }
            None => None,
        };
        let wanted = console.is_some() || !sinks.is_empty();
        let feed = wanted.then(|| {
            let mut feed = Feed::new(mission, VIEW_PERIOD_MS);
            for s in sinks {
                feed.add(s);
            }
            feed
        });
        let (console, feed) = match (console, feed) {
            (Some((console, sink)), Some(mut feed)) => {
                feed.add(Box::new(sink));
                (Some(console), Some(feed))
            }
            (_, feed) => (None, feed),
        };
        let tick = feed.as_ref().map(|f| {
            let mut t = tokio::time::interval(Duration::from_millis(f.period_ms()));
            t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            t
        });
        let (notes_tx, notes_rx) = mpsc::channel(NOTE_QUEUE);
        Ok(Viewers {
            feed,
            console,
            gate: None,
            notes_tx,
            notes_rx,
            tick,
        })
    }

    /// Whether the console needs the operator gate.
    pub(super) fn has_console(&self) -> bool {
        self.console.is_some()
    }

    /// The gate console commands are submitted through.
    pub(super) fn set_gate(&mut self, gate: OperatorGate) {
        self.gate = Some(gate);
    }

    /// One station output, in order.
    pub(super) fn output(&mut self, now: u64, out: &Output) {
        if let Some(f) = &mut self.feed {
            f.handle_output(now, out);
        }
    }

    /// A plan answer came back after `ms` of wall time.
    pub(super) fn decision(&mut self, now: u64, ms: f64) {
        if let Some(f) = &mut self.feed {
            f.monitor_mut().handle_decision(now, ms);
        }
    }

    /// The next thing to do (cancel-safe: every branch is).
    pub(super) async fn next(&mut self) -> FeedEvent {
        let Viewers {
            tick,
            console,
            notes_rx,
            ..
        } = self;
        let tick = async {
            match tick.as_mut() {
                Some(t) => t.tick().await,
                None => std::future::pending().await,
            }
        };
        let command = async {
            match console.as_mut() {
                Some(c) => match c.commands().recv().await {
                    Some(c) => c,
                    None => std::future::pending().await,
                },
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = tick => FeedEvent::View,
            c = command => FeedEvent::Command(c),
            Some(n) = notes_rx.recv() => FeedEvent::Note(n),
        }
    }

    pub(super) fn handle(&mut self, now: u64, event: FeedEvent, station: &Station) {
        match event {
            FeedEvent::View => self.view(now, station),
            FeedEvent::Note(text) => {
                tracing::info!("{text}");
                if let Some(f) = &mut self.feed {
                    f.monitor_mut().handle_note(now, Level::Info, text);
                }
            }
            FeedEvent::Command(c) => {
                let Some(gate) = self.gate.clone() else {
                    c.answer(Err("the daemon takes no operator commands".into()));
                    return;
                };
                let what = describe_command(&c.command, &station.coordinator().mission().graph);
                let notes = self.notes_tx.clone();
                // Submitting may wait (an abort waits for room): never in the station task.
                tokio::spawn(async move {
                    let r = gate.submit(c.command).await.map_err(|e| e.to_string());
                    if r.is_ok() {
                        let _ = notes
                            .send(format!(
                                "operator command from the console ({}): {what}",
                                c.peer
                            ))
                            .await;
                    }
                    c.answer(r);
                });
            }
        }
    }

    fn view(&mut self, now: u64, station: &Station) {
        if let Some(f) = &mut self.feed
            && let Err(e) = f.handle_view(now, station.view(now), station.coordinator().belief())
        {
            tracing::error!("{e}; the mission goes on");
        }
    }

    /// The mission is over: the last view, every sink closed.
    pub(super) fn finish(&mut self, now: u64, station: &Station) {
        if let Some(f) = &mut self.feed
            && let Err(e) = f.finish(now, station.view(now), station.coordinator().belief())
        {
            tracing::error!("{e}");
        }
    }
}
