//! The monitor's feed: a sink that fails is dropped with an error naming
//! it, and the other sinks go on being fed.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use base_core::coordinator::{Coordinator, CoordinatorConfig};
use base_core::monitor::{Feed, Monitor, MonitorEvent, MonitorSink};
use base_core::station::Station;

use crate::support::files::pty_mission;

struct Counting {
    updates: Arc<AtomicUsize>,
    finished: Arc<AtomicUsize>,
    fail: bool,
}

impl MonitorSink for Counting {
    fn update(&mut self, _: u64, _: &Monitor, _: &[MonitorEvent]) -> std::io::Result<()> {
        self.updates.fetch_add(1, Ordering::Relaxed);
        if self.fail {
            return Err(std::io::Error::other("disk full"));
        }
        Ok(())
    }
    fn finish(&mut self, _: u64, _: &Monitor) -> std::io::Result<()> {
        self.finished.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }
    fn name(&self) -> String {
        if self.fail { "broken" } else { "good" }.to_string()
    }
}

#[test]
fn a_failing_sink_is_dropped_and_the_others_go_on() {
    let m = pty_mission();
    let station: Station = Station::new(
        Coordinator::new(m.clone(), "baseline", CoordinatorConfig::default(), 0),
        Vec::new(),
    );
    let mut feed = Feed::new(&m, 200);
    let counters: Vec<_> = (0..2)
        .map(|_| (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0))))
        .collect();
    for (i, (u, f)) in counters.iter().enumerate() {
        feed.add(Box::new(Counting {
            updates: u.clone(),
            finished: f.clone(),
            fail: i == 0,
        }));
    }
    let belief = station.coordinator().belief().clone();
    let err = feed
        .handle_view(0, station.view(0), &belief)
        .expect_err("the broken sink fails");
    assert!(
        err.to_string()
            .contains("broken failed and was dropped: disk full"),
        "{err}"
    );
    assert!(feed.view_due(200) && !feed.view_due(199));
    feed.handle_view(200, station.view(200), &belief)
        .expect("only the good sink is left");
    feed.finish(400, station.view(400), &belief).unwrap();
    let counts = |i: usize| {
        (
            counters[i].0.load(Ordering::Relaxed),
            counters[i].1.load(Ordering::Relaxed),
        )
    };
    assert_eq!(counts(0), (1, 0), "the broken sink was called once");
    assert_eq!(
        counts(1),
        (3, 1),
        "the good sink saw every view and the end"
    );
}
