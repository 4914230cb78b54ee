//! Static RAM of the whole agent (`size_of`, with the grid size):
//! printed with `--nocapture`, bounded here so a change that balloons it fails.

use agent_fw::agent::{AgentSession, FlightAgent, LightAgent};
use agent_fw::nav::navigator::DefaultNavStack;

#[test]
fn agent_sizes_stay_within_budget() {
    let flight = size_of::<FlightAgent>();
    let light = size_of::<LightAgent>();
    let nav = size_of::<DefaultNavStack>();
    let session = size_of::<AgentSession>();
    println!(
        "FlightAgent {flight} B (NavStack {nav} B, 200x200 grid, MPPI 2000x56), LightAgent {light} B, session {session} B"
    );
    assert!(flight >= nav + session, "the agent holds both");
    // MPPI samples are rolled out one at a time: the batch costs time, not RAM.
    assert!(light <= flight);
    assert!(flight < 1 << 20, "FlightAgent {flight} B exceeds 1 MiB");
    // The deployed window of 16 (`LINK_WINDOW`, sized to the recovery at
    // 30 % loss: ARCHITECTURE.md, goodput) costs 448 B a slot: 9 376 B.
    assert!(session <= 10 * 1024, "agent link session {session} B");
}
