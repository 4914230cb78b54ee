//! Build → verify → deploy → launch → confirm, corruption refusal, power cuts at
//! every deploy step, and rollback of a trial image that never becomes healthy.
//! Drives the real `fwimage` and `tools` binaries on temporary target directories.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FWIMAGE: &str = env!("CARGO_BIN_EXE_fwimage");
const TOOLS: &str = env!("CARGO_BIN_EXE_tools");
const TRIPLE: &str = "x86_64-unknown-linux-gnu";

fn run(bin: &str, args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut c = Command::new(bin);
    c.args(args);
    for (k, v) in envs {
        c.env(k, v);
    }
    c.output().expect("spawn")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Fixture {
        let f = Fixture {
            dir: tempfile::tempdir().unwrap(),
        };
        ok(&run(
            FWIMAGE,
            &[
                "keygen",
                "--key",
                f.p("signing.key").to_str().unwrap(),
                "--pubkey",
                f.p("signing.pub").to_str().unwrap(),
            ],
            &[],
        ));
        fs::write(
            f.p("agent.toml"),
            "id = \"jackal\"\nkey_file = \"/etc/outrider/jackal.key\"\n",
        )
        .unwrap();
        f
    }
    fn p(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn s(&self, name: &str) -> String {
        self.p(name).to_string_lossy().into_owned()
    }
    /// An image whose "firmware" is a shell script.
    fn image(&self, name: &str, version: &str, script: &str) -> String {
        let bin = self.p(&format!("{name}.sh"));
        fs::write(&bin, format!("#!/bin/sh\n{script}\n")).unwrap();
        let out = self.s(&format!("{name}.img"));
        ok(&run(
            FWIMAGE,
            &[
                "build",
                "--bin",
                bin.to_str().unwrap(),
                "--config",
                &self.s("agent.toml"),
                "--key",
                &self.s("signing.key"),
                "--out",
                &out,
                "--target",
                TRIPLE,
                "--version",
                version,
                "--build-id",
                "test",
            ],
            &[],
        ));
        out
    }
    fn target(&self) -> String {
        self.s("robot")
    }
    fn deploy(&self, image: &str, envs: &[(&str, &str)]) -> Output {
        run(
            TOOLS,
            &[
                "deploy",
                "--image",
                image,
                "--target",
                &self.target(),
                "--pubkey",
                &self.s("signing.pub"),
                "--triple",
                TRIPLE,
            ],
            envs,
        )
    }
    fn launch(&self, tries: &str) -> Output {
        run(
            TOOLS,
            &[
                "launch",
                "--target",
                &self.target(),
                "--health-timeout-s",
                "5",
                "--max-tries",
                tries,
            ],
            &[],
        )
    }
    fn state(&self) -> serde_json::Value {
        serde_json::from_slice(&fs::read(self.p("robot/state.json")).unwrap()).unwrap()
    }
}

const HEALTHY: &str = "touch \"$OUTRIDER_HEALTH_FILE\"; exit 0";
const CRASHES: &str = "exit 3";

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), fs::read(&p).unwrap_or_default()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn build_verify_deploy_launch_confirm() {
    let f = Fixture::new();
    let img = f.image("v1", "0.1.0", HEALTHY);
    assert!(
        ok(&run(
            FWIMAGE,
            &["verify", "--pubkey", &f.s("signing.pub"), &img],
            &[]
        ))
        .contains("OK")
    );
    assert!(ok(&run(FWIMAGE, &["inspect", &img], &[])).contains("firmware version  0.1.0"));
    ok(&f.deploy(&img, &[]));
    assert_eq!(f.state()["trial"], true);
    ok(&f.launch("3"));
    let st = f.state();
    assert_eq!(st["trial"], false, "{st}");
    assert_eq!(st["current"], "a");
    assert_eq!(st["min_security_counter"], 1000);
    assert_eq!(
        st["history"].as_array().unwrap().last().unwrap()["event"],
        "confirmed"
    );
}

#[test]
fn corrupted_images_are_refused_and_the_target_is_unchanged() {
    let f = Fixture::new();
    ok(&f.deploy(&f.image("v1", "0.1.0", HEALTHY), &[]));
    ok(&f.launch("3"));
    let img = f.image("v2", "0.2.0", HEALTHY);
    let bytes = fs::read(&img).unwrap();
    let before = snapshot(&f.p("robot"));
    // Sample bytes across the prefix, header (incl. config), payload and signature.
    let step = (bytes.len() / 40).max(1);
    for i in (0..bytes.len())
        .step_by(step)
        .chain([0, 9, 12, bytes.len() - 1])
    {
        let mut bad = bytes.clone();
        bad[i] ^= 0x20;
        let path = f.s("bad.img");
        fs::write(&path, &bad).unwrap();
        let v = run(
            FWIMAGE,
            &["verify", "--pubkey", &f.s("signing.pub"), &path],
            &[],
        );
        assert!(!v.status.success(), "verify accepted a flip at byte {i}");
        let d = f.deploy(&path, &[]);
        assert!(!d.status.success(), "deploy accepted a flip at byte {i}");
        assert!(
            String::from_utf8_lossy(&d.stderr).contains("refused")
                || String::from_utf8_lossy(&d.stderr).contains("image")
        );
    }
    // Truncated, signed by another key, wrong target, older version.
    fs::write(f.p("short.img"), &bytes[..bytes.len() / 2]).unwrap();
    assert!(!f.deploy(&f.s("short.img"), &[]).status.success());
    let other = tempfile::tempdir().unwrap();
    let (ok_key, ok_pub) = (other.path().join("k"), other.path().join("p"));
    ok(&run(
        FWIMAGE,
        &[
            "keygen",
            "--key",
            ok_key.to_str().unwrap(),
            "--pubkey",
            ok_pub.to_str().unwrap(),
        ],
        &[],
    ));
    let foreign = f.s("foreign.img");
    ok(&run(
        FWIMAGE,
        &[
            "build",
            "--bin",
            &f.s("v2.sh"),
            "--config",
            &f.s("agent.toml"),
            "--key",
            ok_key.to_str().unwrap(),
            "--out",
            &foreign,
            "--target",
            TRIPLE,
            "--version",
            "0.2.0",
        ],
        &[],
    ));
    let d = f.deploy(&foreign, &[]);
    assert!(!d.status.success());
    let wrong = f.s("wrong.img");
    ok(&run(
        FWIMAGE,
        &[
            "build",
            "--bin",
            &f.s("v2.sh"),
            "--config",
            &f.s("agent.toml"),
            "--key",
            &f.s("signing.key"),
            "--out",
            &wrong,
            "--target",
            "aarch64-unknown-linux-gnu",
            "--version",
            "0.2.0",
        ],
        &[],
    ));
    assert!(String::from_utf8_lossy(&f.deploy(&wrong, &[]).stderr).contains("aarch64"));
    let old = f.image("v0", "0.0.9", HEALTHY);
    assert!(String::from_utf8_lossy(&f.deploy(&old, &[]).stderr).contains("anti-rollback"));
    assert_eq!(
        before,
        snapshot(&f.p("robot")),
        "a refused deploy changed the target"
    );
}

#[test]
fn a_power_cut_at_any_deploy_step_leaves_a_bootable_target() {
    for step in ["verified", "written", "reverified", "flipped"] {
        let f = Fixture::new();
        ok(&f.deploy(&f.image("v1", "0.1.0", HEALTHY), &[]));
        ok(&f.launch("3"));
        let v2 = f.image("v2", "0.2.0", HEALTHY);
        let cut = f.deploy(&v2, &[("OUTRIDER_DEPLOY_CRASH_AFTER", step)]);
        assert!(
            !cut.status.success(),
            "the deploy was meant to die after {step}"
        );
        let st = f.state();
        let current = st["current"].as_str().unwrap().to_string();
        let expected = if step == "flipped" { "b" } else { "a" };
        assert_eq!(current, expected, "after a cut at {step}: {st}");
        // Whatever it points at boots and confirms.
        ok(&f.launch("3"));
        assert_eq!(f.state()["trial"], false, "after a cut at {step}");
        // And a fresh deploy still works.
        if step != "flipped" {
            ok(&f.deploy(&v2, &[]));
        }
    }
}

#[test]
fn a_trial_image_that_exits_is_rolled_back_with_the_reason() {
    let f = Fixture::new();
    ok(&f.deploy(&f.image("v1", "0.1.0", HEALTHY), &[]));
    ok(&f.launch("3"));
    ok(&f.deploy(&f.image("v2", "0.2.0", CRASHES), &[]));
    let out = f.launch("2");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let st = f.state();
    assert_eq!(st["current"], "a", "{st}");
    let hist = st["history"].as_array().unwrap();
    let fails = hist.iter().filter(|h| h["event"] == "trial-failed").count();
    assert_eq!(fails, 2, "exactly max-tries boots: {st}");
    let rb = hist
        .iter()
        .find(|h| h["event"] == "rolled-back")
        .expect("rollback recorded");
    assert_eq!(rb["version"], "0.2.0");
    assert!(
        rb["reason"].as_str().unwrap().contains("failed 2 boot"),
        "{rb}"
    );
    assert!(
        hist.iter().any(|h| h["reason"]
            .as_str()
            .is_some_and(|r| r.contains("exit status: 3"))),
        "{st}"
    );
}

#[test]
fn missing_and_bad_key_files_give_clear_errors() {
    let f = Fixture::new();
    let o = run(
        FWIMAGE,
        &["verify", "--pubkey", &f.s("nope.pub"), &f.s("x.img")],
        &[],
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.pub"));
    fs::write(f.p("short.pub"), "abcd").unwrap();
    let o = run(
        FWIMAGE,
        &["verify", "--pubkey", &f.s("short.pub"), &f.s("x.img")],
        &[],
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("64 hex characters"));
    let o = run(TOOLS, &["launch", "--target", &f.s("empty")], &[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an Outrider target"));
}
