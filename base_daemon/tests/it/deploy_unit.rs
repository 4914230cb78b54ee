//! The shipped `deploy/systemd/outrider-base.service` runs a command line that
//! `base_daemon run` accepts, keeps its journal in the unit's state directory
//! and its control socket in its runtime directory (so a restart resumes the
//! mission), and does not restart the exits that end a mission.

use base_daemon::cli::run::Args;
use clap::{Args as _, Command, FromArgMatches as _};
use outrider_cli::units;

#[test]
fn the_base_unit_runs_a_command_line_base_daemon_accepts() {
    let unit = units::read("outrider-base.service");
    let env = units::read("base.env.example");
    let argv = units::exec_start(&unit, &env);
    assert_eq!(argv[..2], ["/usr/local/bin/base_daemon", "run"], "{argv:?}");
    let cmd = Args::augment_args(Command::new("run").no_binary_name(true));
    let m = cmd
        .try_get_matches_from(&argv[2..])
        .unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    let args = Args::from_arg_matches(&m).unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    let journal = args.journal.expect("a journal");
    assert!(journal.starts_with("/var/lib/outrider"), "{journal:?}");
    assert_eq!(units::value(&unit, "StateDirectory"), Some("outrider"));
    let control = args.control.expect("a control socket");
    assert!(control.starts_with("/run/outrider"), "{control:?}");
    assert_eq!(units::value(&unit, "RuntimeDirectory"), Some("outrider"));
    assert!(args.no_stdin, "a service has no terminal");
    let agents: Vec<&str> = args.links.iter().map(|l| l.agent.as_str()).collect();
    assert_eq!(agents, ["jackal", "husky"]);
}

#[test]
fn the_base_unit_does_not_restart_a_finished_or_refused_mission() {
    let unit = units::read("outrider-base.service");
    let keep: Vec<&str> = units::value(&unit, "RestartPreventExitStatus")
        .unwrap_or_default()
        .split_whitespace()
        .collect();
    // run's documented statuses: 1 setup error, 2 usage, 3 aborted, 4 planner failed.
    assert_eq!(keep, ["1", "2", "3", "4"]);
    let help = Args::augment_args(Command::new("run"))
        .render_long_help()
        .to_string();
    assert!(help.contains("3 aborted, 4 planner failed"), "{help}");
    assert_eq!(units::value(&unit, "Restart"), Some("on-failure"));
}
