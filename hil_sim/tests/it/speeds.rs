//! Learned speeds in the loop: priors from a speed profile price the first
//! decision, and `--speed-profile` learns from one run for the next.

use std::path::Path;
use std::process::Command;

use hil_sim::lockstep::{self, RunSettings};
use hil_sim::setup::Setup;

fn demo_scenario() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml")
}

/// A short run (the scout's first result arrives at about 36 s).
fn short_run(priors: Vec<Option<base_core::speeds::SpeedPrior>>) -> lockstep::RunReport {
    let setup = Setup::load(Some(&demo_scenario()), None, None).expect("the demo scenario loads");
    lockstep::run(
        &setup,
        RunSettings {
            max_sim_s: 5.0,
            speed_priors: priors,
            ..RunSettings::default()
        },
    )
    .expect("the run")
    .0
}

#[test]
fn speed_priors_change_the_first_decisions_expectation() {
    use base_core::speeds::SpeedPrior;
    let nominal = short_run(Vec::new());
    let slow_husky = short_run(vec![
        None,
        Some(SpeedPrior {
            speed_mps: 0.2,
            weight_m: 500.0,
        }),
    ]);
    let (n, s) = (
        nominal.expected_makespan_s.expect("collab gives one"),
        slow_husky.expected_makespan_s.expect("collab gives one"),
    );
    // The husky's drive dominates the makespan: about 0.25/0.2 = 1.25x longer.
    assert!(s > n * 1.15 && s < n * 1.35, "nominal {n}, slow husky {s}");
    let husky = &slow_husky.agents[1];
    assert_eq!(husky.effective_speed_mps, 0.2, "the prior until it drives");
}

#[test]
fn the_binary_learns_a_speed_profile_and_starts_the_next_run_from_it() {
    let out = tempfile::tempdir().unwrap();
    let profile = out.path().join("speeds.toml");
    let run = || {
        Command::new(env!("CARGO_BIN_EXE_hil_sim"))
            .args(["run", "--max-sim-s", "40", "--scenario"])
            .arg(demo_scenario())
            .arg("--out")
            .arg(out.path())
            .arg("--speed-profile")
            .arg(&profile)
            .output()
            .expect("hil_sim runs")
    };
    let first = run();
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(stdout.contains("speed profile updated"), "{stdout}");
    let learned = base_core::speeds::profile::SpeedProfile::load(&profile).unwrap();
    let jackal = learned.agent.get("jackal").expect("the scout drove to N2");
    assert_eq!(jackal.nominal_mps, 2.0);
    assert!(
        jackal.effective_mps < 2.0 && jackal.missions == 1,
        "{jackal:?}"
    );
    let second = run();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains("`jackal` starts from a learned"),
        "{stderr}"
    );
    let again = base_core::speeds::profile::SpeedProfile::load(&profile).unwrap();
    assert_eq!(again.agent["jackal"].missions, 2);
    // A profile that is not one is refused, naming the file.
    std::fs::write(&profile, "speed = 1\n").unwrap();
    let bad = run();
    assert_eq!(bad.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("speeds.toml") && stderr.contains("unknown field"),
        "{stderr}"
    );
}
