//! Tests that must not be able to send a packet off the machine (DDS
//! discovery multicasts on every interface it finds, whatever it is told) run
//! in a private network namespace: the test re-runs itself, alone, under
//! `unshare -n`, where loopback is the only interface.

use std::process::{Command, Stdio};

use hil_sim::processes::children::{die_with_parent, find_or_build_children};

/// Set (to 1) in the re-run of a test inside its network namespace.
const INSIDE: &str = "OUTRIDER_NETNS";

/// Whether `cmd` runs and succeeds (its output discarded).
pub fn succeeds(cmd: &mut Command) -> bool {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether this machine can make a private network namespace (and has
/// iproute2's `ip` to bring its loopback up), or why not.
pub fn available() -> Result<(), String> {
    let ip = succeeds(Command::new("ip").arg("-V"));
    let netns = succeeds(Command::new("unshare").args(["-n", "--", "true"]));
    match (ip, netns) {
        (true, true) => Ok(()),
        _ => Err(format!(
            "iproute2's ip ({}) and a private network namespace (unshare -n, as root or with \
             user namespaces: {})",
            if ip { "found" } else { "missing" },
            if netns {
                "permitted"
            } else {
                "not permitted here"
            },
        )),
    }
}

/// Runs `body` in a private network namespace: outside, once `peers` says
/// the test can run (`None`: skipped), re-runs the test `name` (its path in
/// this test binary) alone under `unshare -n` with `env` added, and checks
/// that it ran and passed; inside, checks that loopback is the only
/// interface, brings it up with a multicast route, and runs `body`.
pub fn in_private_network(
    name: &str,
    env: &[(&str, &str)],
    peers: impl FnOnce() -> Option<()>,
    body: impl FnOnce(),
) {
    if std::env::var(INSIDE).is_ok_and(|v| v == "1") {
        loopback_only_network();
        body();
        return;
    }
    if peers().is_none() {
        return;
    }
    // Built outside, so that nothing inside needs more than loopback.
    find_or_build_children().expect("the binaries");
    let exe = std::env::current_exe().expect("the test binary");
    let mut cmd = Command::new("unshare");
    cmd.args(["-n", "--"])
        .arg(&exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .envs(env.iter().copied())
        .stdin(Stdio::null());
    die_with_parent(&mut cmd);
    // The re-run's own waits carry the hang guard.
    let child = cmd.output().expect("unshare -n runs the test");
    let out = String::from_utf8_lossy(&child.stdout);
    let err = String::from_utf8_lossy(&child.stderr);
    assert!(
        child.status.success(),
        "{name} in its network namespace: {}\n--- stdout\n{out}\n--- stderr\n{err}",
        child.status
    );
    // What the re-run printed (seen with --nocapture).
    print!("{out}");
    // A name that matched nothing would pass too: it must have run.
    assert!(
        out.contains("test result: ok. 1 passed"),
        "{name} did not run in its network namespace\n--- stdout\n{out}\n--- stderr\n{err}"
    );
}

/// Inside the namespace: nothing but `lo` (checked first, so that a run
/// marked inside by mistake changes no real network), brought up with a
/// multicast route.
fn loopback_only_network() {
    let links = Command::new("ip")
        .args(["-o", "link", "show"])
        .output()
        .expect("ip link");
    let links = String::from_utf8_lossy(&links.stdout);
    let names: Vec<&str> = links
        .lines()
        .filter_map(|l| l.split(':').nth(1).map(str::trim))
        .collect();
    assert_eq!(names, ["lo"], "not a private network namespace: {links}");
    for args in [
        &["link", "set", "lo", "up"][..],
        &["route", "add", "224.0.0.0/4", "dev", "lo"][..],
    ] {
        let s = Command::new("ip").args(args).status().expect("ip");
        assert!(s.success(), "ip {args:?}: {s}");
    }
}
