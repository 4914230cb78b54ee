//! One [`Monitor`] feeding every consumer a driver has (the console, a
//! recorder): the driver hands it each station output and, at
//! [`Feed::period_ms`], the team view; each [`MonitorSink`] then sees the
//! same events in the same order and the same snapshot source. A sink that
//! fails is dropped and the others go on: a broken console or a full disk
//! never stops the mission (the driver logs the error it is handed).

use super::{Monitor, MonitorEvent};
use crate::belief::Belief;
use crate::graph::Mission;
use crate::station::{Output, TeamView};

/// A consumer of the monitor: a console feed, a recorder.
pub trait MonitorSink {
    /// The monitor was brought up to `now`; `events` happened since the last call, in order.
    fn update(
        &mut self,
        now: u64,
        monitor: &Monitor,
        events: &[MonitorEvent],
    ) -> std::io::Result<()>;

    /// The driver is done (the mission ended, or the driver stops): flush and close.
    fn finish(&mut self, now: u64, monitor: &Monitor) -> std::io::Result<()>;

    /// What the sink is, for the error that drops it (e.g. `console`, `recorder mission.mcap`).
    fn name(&self) -> String {
        "monitor sink".to_string()
    }
}

/// The view period drivers use unless told otherwise, ms.
pub const VIEW_PERIOD_MS: u64 = 200;

/// A monitor and its sinks. See the module documentation.
pub struct Feed {
    monitor: Monitor,
    sinks: Vec<Box<dyn MonitorSink + Send>>,
    period_ms: u64,
    next_view: u64,
    events: Vec<MonitorEvent>,
}

impl Feed {
    pub fn new(mission: &Mission, period_ms: u64) -> Self {
        let mut monitor = Monitor::new(mission);
        monitor.enable_events();
        Feed {
            monitor,
            sinks: Vec::new(),
            period_ms: period_ms.max(1),
            next_view: 0,
            events: Vec::new(),
        }
    }

    pub fn add(&mut self, sink: Box<dyn MonitorSink + Send>) {
        self.sinks.push(sink);
    }

    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    pub fn period_ms(&self) -> u64 {
        self.period_ms
    }

    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    pub fn monitor_mut(&mut self) -> &mut Monitor {
        &mut self.monitor
    }

    pub fn handle_output(&mut self, now: u64, out: &Output) {
        self.monitor.handle_output(now, out);
    }

    /// Whether a view is due at `now`.
    pub fn view_due(&self, now: u64) -> bool {
        now >= self.next_view
    }

    /// The view at `now`; every sink is updated. A sink whose update fails
    /// is dropped (the others are still updated); the error, naming each
    /// sink dropped, is returned for the driver to log.
    pub fn handle_view(
        &mut self,
        now: u64,
        view: TeamView,
        belief: &Belief,
    ) -> std::io::Result<()> {
        self.next_view = now.saturating_add(self.period_ms);
        self.monitor.handle_view(now, view, belief);
        self.events.clear();
        while let Some(e) = self.monitor.poll_event() {
            self.events.push(e);
        }
        let (monitor, events) = (&self.monitor, &self.events);
        drop_failed(&mut self.sinks, |s| s.update(now, monitor, events))
    }

    /// The last view and every sink closed (each sink still here is
    /// finished, even when another fails).
    pub fn finish(&mut self, now: u64, view: TeamView, belief: &Belief) -> std::io::Result<()> {
        let updated = self.handle_view(now, view, belief);
        let monitor = &self.monitor;
        let finished = drop_failed(&mut self.sinks, |s| s.finish(now, monitor));
        updated.and(finished)
    }
}

/// Runs `f` on every sink, drops those it fails on; one error naming them all.
fn drop_failed(
    sinks: &mut Vec<Box<dyn MonitorSink + Send>>,
    mut f: impl FnMut(&mut dyn MonitorSink) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut failed: Vec<(String, std::io::Error)> = Vec::new();
    sinks.retain_mut(|s| match f(s.as_mut()) {
        Ok(()) => true,
        Err(e) => {
            failed.push((s.name(), e));
            false
        }
    });
    let Some(kind) = failed.first().map(|(_, e)| e.kind()) else {
        return Ok(());
    };
    let text: Vec<String> = failed
        .iter()
        .map(|(name, e)| format!("{name} failed and was dropped: {e}"))
        .collect();
    Err(std::io::Error::new(kind, text.join("; ")))
}
