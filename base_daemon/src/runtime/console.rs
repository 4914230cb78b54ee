//! The operator's status lines: one for the team (epoch, phase, elapsed,
//! expected remaining makespan) and one per agent (link, macro-action, node,
//! progress along its path).

use std::fmt::Write as _;

use base_core::coordinator::{LinkStatus, Phase, TeamStatus};

/// `h:mm:ss` of a duration in milliseconds.
pub fn hms(ms: u64) -> String {
    let s = ms / 1000;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// The status block (several lines, no trailing newline).
pub fn status_lines(s: &TeamStatus) -> String {
    let mut out = String::new();
    let phase = match s.phase {
        Phase::Starting => "waiting for agents",
        Phase::Executing => "executing",
        Phase::Gathering => "interrupting, gathering results",
        Phase::Complete => "complete",
    };
    let _ = write!(
        out,
        "epoch {} | {}{} | elapsed {}",
        s.epoch,
        phase,
        if s.stopped { " (STOPPED)" } else { "" },
        hms(s.elapsed_ms)
    );
    if let Some(r) = s.expected_remaining_ms {
        let _ = write!(out, " | expected remaining {}", hms(r));
    }
    for a in &s.agents {
        let link = match (a.link, a.absent) {
            (_, true) => "LOST (absent)",
            (LinkStatus::Unknown, _) => "not heard",
            (LinkStatus::Up, _) => "ok",
            (LinkStatus::Degraded, _) => "degraded",
            (LinkStatus::Lost, _) => "LOST",
        };
        let _ = write!(
            out,
            "\n  {:<10} link {:<13} at {:<8}",
            a.name, link, a.node_name
        );
        match (a.finished, a.command) {
            (Some(f), _) => {
                let _ = write!(out, " finished: {f}");
            }
            (None, Some((cmd, kind, len))) => {
                let _ = write!(out, " {kind:?} #{cmd}");
                if let Some(t) = a.telemetry {
                    let _ = write!(out, " node {}/{}", t.path_index, len.saturating_sub(1));
                    let _ = write!(out, " ({:?})", t.primitive);
                }
            }
            (None, None) => {
                let _ = write!(out, " idle");
            }
        }
    }
    out
}
