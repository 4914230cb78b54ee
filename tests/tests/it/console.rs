//! The live web console of a simulated mission, in a real browser nobody
//! here wrote (Debian's headless Chromium over the DevTools protocol): the
//! map shows both robots moving, the team table each link's state, Stop makes
//! the robots hold, Resume lets them go on, and Abort ends the mission. A
//! screenshot taken mid-mission goes to the test's output directory.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use hil_sim::console::LiveConsole;
use hil_sim::lockstep::{self, RunSettings};
use serde_json::Value;

use crate::browser::{Browser, Page, chromium_path};
use crate::support::{MAX_SIM_S, scenario, setup_of};

/// Simulated seconds per wall second: fast enough to be short, slow enough
/// that the page sees motion between two looks.
const TIME_SCALE: f64 = 25.0;
const ROBOTS: [&str; 2] = ["jackal", "husky"];

/// Where the robot `name` is drawn (ENU metres), once it has a pose.
fn drawn_at(b: &mut Browser, p: &Page, name: &str) -> Option<(f64, f64)> {
    let v = b
        .eval(
            p,
            &format!(
                "(() => {{ const g = document.querySelector('#map svg g.robot[data-name=\"{name}\"]'); \
                 return g ? [g.dataset.x, g.dataset.y] : null; }})()"
            ),
        )
        .expect("reading a robot");
    let xy: Vec<f64> = v
        .as_array()?
        .iter()
        .filter_map(|s| s.as_str()?.parse().ok())
        .collect();
    match xy[..] {
        [x, y] => Some((x, y)),
        _ => None,
    }
}

fn text(b: &mut Browser, p: &Page, selector: &str) -> String {
    let sel = serde_json::to_string(selector).unwrap();
    match b
        .eval(
            p,
            &format!("(() => {{ const e = document.querySelector({sel}); return e ? e.textContent.trim() : null; }})()"),
        )
        .expect("reading text")
    {
        Value::String(s) => s,
        other => panic!("no element {selector} ({other})"),
    }
}

/// Polls until `ok` holds of the robots' drawn positions.
fn until_positions(
    b: &mut Browser,
    p: &Page,
    within: Duration,
    what: &str,
    mut ok: impl FnMut(&[Option<(f64, f64)>]) -> bool,
) -> Vec<Option<(f64, f64)>> {
    let deadline = Instant::now() + within;
    loop {
        let now: Vec<_> = ROBOTS.iter().map(|n| drawn_at(b, p, n)).collect();
        if ok(&now) {
            return now;
        }
        assert!(
            Instant::now() < deadline,
            "{what}: still not after {within:?} ({now:?})"
        );
        std::thread::sleep(Duration::from_millis(150));
    }
}

fn moved(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) => (a.0 - b.0).hypot(a.1 - b.1),
        _ => 0.0,
    }
}

#[test]
fn the_console_shows_and_commands_a_live_mission_in_chromium() {
    let Some(chromium) = base_recorder::peer::gate(chromium_path().ok_or_else(|| {
        "Debian's chromium is not installed (apt-get install chromium)".to_string()
    })) else {
        return;
    };
    let setup = setup_of(scenario("examples/fig1/demo.toml"));
    let mut settings = RunSettings {
        planner: "collab".into(),
        max_sim_s: MAX_SIM_S,
        time_scale: Some(TIME_SCALE),
        ..RunSettings::default()
    };
    let console = LiveConsole::attach(
        "127.0.0.1:0".parse().unwrap(),
        None,
        &setup.loaded.mission,
        &mut settings,
    )
    .expect("the console starts on loopback");
    let url = console.url();
    let run = std::thread::spawn(move || lockstep::run(&setup, settings));

    let mut b = Browser::launch(&chromium).expect("chromium starts");
    let p = b.open(&url).expect("the console page opens");
    b.wait_for(
        &p,
        "document.querySelector('#conn').textContent.trim() === 'live'",
        Duration::from_secs(20),
    )
    .expect("the page goes live");

    // Both robots appear and move.
    let first = until_positions(
        &mut b,
        &p,
        Duration::from_secs(30),
        "both robots drawn",
        |v| v.iter().all(Option::is_some),
    );
    until_positions(
        &mut b,
        &p,
        Duration::from_secs(30),
        "both robots moving",
        |v| {
            v.iter()
                .zip(&first)
                .all(|(now, then)| moved(*now, *then) > 1.0)
        },
    );

    // Each link's state in the team table.
    for name in ROBOTS {
        let link = text(
            &mut b,
            &p,
            &format!("#team tr[data-robot=\"{name}\"] td.link"),
        );
        assert_eq!(link, "ok", "{name}'s link");
    }
    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("console")
        .join("console-mid-mission.png");
    b.screenshot(&p, &shot).expect("a screenshot");
    eprintln!("console screenshot: {}", shot.display());
    assert!(
        std::fs::metadata(&shot).unwrap().len() > 10_000,
        "a real picture"
    );

    // Stop: the status says so and the robots hold (each finishes its
    // primitive first, so give it a while).
    b.click(&p, "#btn-stop").unwrap();
    b.wait_for(
        &p,
        "document.querySelector('#status').textContent.trim() === 'STOPPED'",
        Duration::from_secs(10),
    )
    .expect("the page shows STOPPED");
    let mut last = until_positions(&mut b, &p, Duration::from_secs(1), "positions", |_| true);
    let mut still_since = Instant::now();
    let deadline = Instant::now() + Duration::from_secs(90);
    while still_since.elapsed() < Duration::from_secs(2) {
        assert!(
            Instant::now() < deadline,
            "the robots never held after Stop: {last:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
        let now = until_positions(&mut b, &p, Duration::from_secs(1), "positions", |_| true);
        if now.iter().zip(&last).any(|(a, b)| moved(*a, *b) > 0.2) {
            still_since = Instant::now();
        }
        last = now;
    }
    // Two wall seconds are 50 simulated seconds: no one moved.
    let held = last.clone();

    // Resume: someone moves again.
    b.click(&p, "#btn-resume").unwrap();
    b.wait_for(
        &p,
        "document.querySelector('#status').textContent.trim() !== 'STOPPED'",
        Duration::from_secs(10),
    )
    .expect("the page leaves STOPPED");
    until_positions(
        &mut b,
        &p,
        Duration::from_secs(60),
        "a robot moving after Resume",
        |v| {
            v.iter()
                .zip(&held)
                .any(|(now, then)| moved(*now, *then) > 1.0)
        },
    );
    let log = text(&mut b, &p, "#log");
    assert!(
        log.contains("stop") && log.contains("resume"),
        "the log tells of the commands: {log}"
    );

    // Abort ends the mission (the page asks first; the test says yes).
    b.eval(&p, "window.confirm = () => true").unwrap();
    b.click(&p, "#btn-abort").unwrap();
    let (report, _) = run.join().expect("the run thread").expect("the run");
    assert_eq!(report.outcome, "Aborted");
    assert!(!report.complete);
}
