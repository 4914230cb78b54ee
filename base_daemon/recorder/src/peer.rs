//! Test support for real peers. Recordings are checked by the official Python MCAP reader
//! (`pip install mcap`), a client nobody here wrote, through the script
//! `tests/peers/mcap_check.py`. The tests of `hil_sim` and `base_daemon` both
//! use [`python_mcap`], the one place that decides whether the peer is there:
//! without it a test fails when `OUTRIDER_REQUIRE_PEERS=1` (CI) and otherwise
//! says loudly that it was skipped. [`gate`] is that decision, also for
//! the console's browser tests (Debian's chromium).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The environment variable that makes a missing peer a failure.
pub const REQUIRE_PEERS: &str = "OUTRIDER_REQUIRE_PEERS";

/// The checked-in script that reads a recording and prints a JSON summary.
pub fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/peers/mcap_check.py")
}

/// The Python reader, found.
#[derive(Clone, Debug)]
pub struct PythonMcap {
    python: String,
}

/// The Python reader if it is installed. If not: panics when
/// [`REQUIRE_PEERS`] is `1`, else prints a loud skip notice and returns
/// `None` (the caller returns).
pub fn python_mcap() -> Option<PythonMcap> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", "import mcap"])
        .output()
        .is_ok_and(|o| o.status.success());
    gate(if ok {
        Ok(PythonMcap { python })
    } else {
        Err(format!(
            "python mcap reader not installed (`{python} -c \"import mcap\"` fails; pip install mcap)"
        ))
    })
}

/// The one decision for every real peer (this reader, Debian's chromium):
/// `found`, or, when it is missing, a panic if [`REQUIRE_PEERS`] is `1` and
/// else a loud skip notice and `None` (the caller returns).
pub fn gate<T>(found: Result<T, String>) -> Option<T> {
    match found {
        Ok(t) => Some(t),
        Err(why) if std::env::var(REQUIRE_PEERS).is_ok_and(|v| v == "1") => {
            panic!("{REQUIRE_PEERS}=1 but a required peer is missing: {why}")
        }
        Err(why) => {
            eprintln!("\n*** skipped: {why} (set {REQUIRE_PEERS}=1 to make this a failure) ***\n");
            None
        }
    }
}

impl PythonMcap {
    /// The script's JSON summary of `file` (see the script for its fields).
    /// Panics with the script's stderr if it fails.
    pub fn summarize(&self, file: &Path) -> serde_json::Value {
        let out = Command::new(&self.python)
            .arg(script())
            .arg(file)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", script().display()));
        assert!(
            out.status.success(),
            "{} {} failed ({}):\n{}",
            script().display(),
            file.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
            panic!(
                "the script's output is not JSON ({e}):\n{}",
                String::from_utf8_lossy(&out.stdout)
            )
        })
    }
}

/// The channels (topic, schema name) a recording of a mission with these
/// robots must have, sorted: what the tests expect the reader to list,
/// written out independently of the recorder's own tables.
pub fn expected_channels<S: AsRef<str>>(robots: &[S]) -> Vec<(String, String)> {
    let mut v = Vec::new();
    for n in robots {
        let n = n.as_ref();
        v.push((
            format!("/robots/{n}/fix"),
            "foxglove.LocationFix".to_string(),
        ));
        v.push((
            format!("/robots/{n}/pose"),
            "foxglove.PoseInFrame".to_string(),
        ));
        v.push((format!("/links/{n}"), "outrider.LinkStats".to_string()));
    }
    for (t, s) in [
        ("/map/graph", "foxglove.GeoJSON"),
        ("/map/belief", "foxglove.GeoJSON"),
        ("/plan", "outrider.Plan"),
        ("/sense", "outrider.Sense"),
        ("/log", "foxglove.Log"),
        ("/planner", "outrider.Planner"),
    ] {
        v.push((t.to_string(), s.to_string()));
    }
    v.sort();
    v
}
