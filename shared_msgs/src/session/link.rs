//! Link liveness: Ok → Degraded → Lost by the time since the last authenticated
//! frame from the peer, with configurable thresholds.
//!
//! Only frames that authenticated and passed the replay check count, so an
//! attacker (or line noise) cannot keep a dead link looking alive.

/// How the link looks from this side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LinkState {
    /// An authenticated frame arrived within `degraded_after_ms`.
    Ok,
    /// Silent for at least `degraded_after_ms`.
    Degraded,
    /// Silent for at least `lost_after_ms`, or never heard.
    Lost,
}

impl LinkState {
    pub const fn name(self) -> &'static str {
        match self {
            LinkState::Ok => "ok",
            LinkState::Degraded => "degraded",
            LinkState::Lost => "lost",
        }
    }
}

impl core::fmt::Display for LinkState {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Tracks the last authenticated frame and the resulting [`LinkState`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkMonitor {
    degraded_after_ms: u32,
    lost_after_ms: u32,
    last_heard: Option<u64>,
    state: LinkState,
}

impl LinkMonitor {
    /// Starts `Lost` (nothing heard yet). `lost_after_ms` is raised to at least
    /// `degraded_after_ms`.
    pub fn new(degraded_after_ms: u32, lost_after_ms: u32) -> Self {
        LinkMonitor {
            degraded_after_ms,
            lost_after_ms: lost_after_ms.max(degraded_after_ms),
            last_heard: None,
            state: LinkState::Lost,
        }
    }

    pub fn state(&self) -> LinkState {
        self.state
    }

    pub fn last_heard(&self) -> Option<u64> {
        self.last_heard
    }

    /// An authenticated frame arrived; returns the new state if it changed.
    pub fn heard(&mut self, now: u64) -> Option<LinkState> {
        self.last_heard = Some(self.last_heard.map_or(now, |t| t.max(now)));
        self.update(now)
    }

    /// Re-evaluates at `now`; returns the new state if it changed.
    pub fn update(&mut self, now: u64) -> Option<LinkState> {
        let state = match self.last_heard {
            None => LinkState::Lost,
            Some(t) => {
                let silent = now.saturating_sub(t);
                if silent >= u64::from(self.lost_after_ms) {
                    LinkState::Lost
                } else if silent >= u64::from(self.degraded_after_ms) {
                    LinkState::Degraded
                } else {
                    LinkState::Ok
                }
            }
        };
        (state != self.state).then(|| {
            self.state = state;
            state
        })
    }

    /// The next instant at which the state would change without new frames.
    pub fn next_change(&self) -> Option<u64> {
        let t = self.last_heard?;
        match self.state {
            LinkState::Ok => Some(t.saturating_add(self.degraded_after_ms.into())),
            LinkState::Degraded => Some(t.saturating_add(self.lost_after_ms.into())),
            LinkState::Lost => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ok_degraded_lost_and_back() {
        let mut m = LinkMonitor::new(3_000, 10_000);
        assert_eq!(m.state(), LinkState::Lost);
        assert_eq!(m.next_change(), None);
        assert_eq!(m.heard(100), Some(LinkState::Ok));
        assert_eq!(m.heard(200), None);
        assert_eq!(m.next_change(), Some(3_200));
        assert_eq!(m.update(3_199), None);
        assert_eq!(m.update(3_200), Some(LinkState::Degraded));
        assert_eq!(m.next_change(), Some(10_200));
        assert_eq!(m.update(10_200), Some(LinkState::Lost));
        assert_eq!(m.next_change(), None);
        assert_eq!(m.heard(40_000), Some(LinkState::Ok));
    }

    #[test]
    fn states_have_stable_names_that_display_prints() {
        let states = [LinkState::Ok, LinkState::Degraded, LinkState::Lost];
        let names = states.map(|s| s.to_string());
        assert_eq!(names, ["ok", "degraded", "lost"]);
        for (s, n) in states.iter().zip(&names) {
            assert_eq!(s.name(), n);
        }
    }

    #[test]
    fn late_timestamps_do_not_move_last_heard_back() {
        let mut m = LinkMonitor::new(10, 20);
        m.heard(100);
        m.heard(50);
        assert_eq!(m.last_heard(), Some(100));
    }
}
