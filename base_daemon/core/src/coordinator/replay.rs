//! A journal replayed one record at a time, for what shows a mission after
//! the fact (`base_daemon journal export`): each record goes through the
//! coordinator's own `apply`, the one function that changes its durable
//! state live and on resume, so the belief, the agents' nodes, commands and
//! finishes seen between two records are the coordinator's, not a copy of its
//! rules. Nothing is planned, sent or journaled.

use super::{Coordinator, CoordinatorConfig, Record, ResumeError};
use crate::graph::Mission;

/// A coordinator rebuilt record by record. See the module documentation.
pub struct Replay {
    coord: Coordinator,
    applied: usize,
}

impl Replay {
    /// A replay of a journal of `mission`, before its first record.
    pub fn new(mission: Mission) -> Self {
        Replay {
            coord: Coordinator::blank(mission, "replay", CoordinatorConfig::default(), 0),
            applied: 0,
        }
    }

    /// Applies the next record. The first must be this mission's `Started`
    /// record (same fingerprint: [`ResumeError::OtherMission`] otherwise), and
    /// a record naming an agent not in the mission is refused (with its
    /// index); a refused record changes nothing.
    pub fn apply(&mut self, rec: &Record) -> Result<(), ResumeError> {
        self.coord.check_record(self.applied, rec)?;
        self.coord.apply(rec);
        self.applied += 1;
        Ok(())
    }

    /// Records applied so far.
    pub fn applied(&self) -> usize {
        self.applied
    }

    /// The coordinator as the records so far leave it (belief, status,
    /// outstanding commands, finishes, summary).
    pub fn coordinator(&self) -> &Coordinator {
        &self.coord
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coordinator::OperatorCommand;

    fn mission() -> Mission {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fig1/fig1.toml");
        crate::load::load_any(&p).expect("the shipped mission")
    }

    #[test]
    fn records_apply_one_at_a_time_and_a_foreign_journal_is_refused() {
        let m = mission();
        let c = Coordinator::new(m.clone(), "collab", CoordinatorConfig::default(), 5_000);
        let mut r = Replay::new(m.clone());
        let started = Record::Started {
            mission: m.name.clone(),
            fingerprint: crate::coordinator::mission_fingerprint(&m),
            now_ms: 5_000,
            first_command: 5,
        };
        assert!(matches!(
            r.apply(&Record::Completed { now_ms: 1 }),
            Err(ResumeError::NoStart)
        ));
        let foreign = Record::Started {
            mission: m.name.clone(),
            fingerprint: 1,
            now_ms: 5_000,
            first_command: 5,
        };
        assert!(matches!(
            r.apply(&foreign),
            Err(ResumeError::OtherMission { .. })
        ));
        assert_eq!(r.applied(), 0);
        r.apply(&started).unwrap();
        r.apply(&Record::Operator {
            command: OperatorCommand::Stop,
            now_ms: 6_000,
        })
        .unwrap();
        assert!(r.coordinator().status(6_000).stopped);
        let bad = Record::AgentAbsent {
            agent: shared_msgs::AgentId(9),
            now_ms: 7_000,
        };
        assert!(matches!(
            r.apply(&bad),
            Err(ResumeError::UnknownAgent { index: 2, .. })
        ));
        assert_eq!(r.applied(), 2);
        assert_eq!(r.coordinator().belief(), c.belief());
    }
}
