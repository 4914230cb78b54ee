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
    /// Signs the existing `bin` (in the fixture dir) into `out` for another
    /// target triple; returns the image's path.
    fn build_for_target(&self, bin: &str, out: &str, target: &str, version: &str) -> String {
        let out = self.s(out);
        ok(&run(
            FWIMAGE,
            &[
                "build",
                "--bin",
                &self.s(bin),
                "--config",
                &self.s("agent.toml"),
                "--key",
                &self.s("signing.key"),
                "--out",
                &out,
                "--target",
                target,
                "--version",
                version,
            ],
            &[],
        ));
        out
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

/// One entry of a recursive listing: path, kind, permission bits, and the
/// contents (files) or link target (symlinks).
type Entry = (PathBuf, &'static str, u32, Vec<u8>);

/// A full recursive listing of `dir` (directories, files, symlinks; modes and
/// contents), sorted; empty if `dir` does not exist.
fn snapshot(dir: &Path) -> Vec<Entry> {
    use std::os::unix::fs::PermissionsExt;
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            let meta = fs::symlink_metadata(&p).unwrap();
            let mode = meta.permissions().mode() & 0o7777;
            if meta.file_type().is_symlink() {
                let to = fs::read_link(&p).unwrap();
                out.push((p, "symlink", mode, to.into_os_string().into_encoded_bytes()));
            } else if meta.is_dir() {
                out.push((p.clone(), "dir", mode, Vec::new()));
                stack.push(p);
            } else {
                let bytes = fs::read(&p).unwrap();
                out.push((p, "file", mode, bytes));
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

/// What a tampered image is refused for, by the check that catches it first.
const REASONS: &[&str] = &[
    "not a firmware image (bad magic)",
    "image format version ",
    "image is truncated: ",
    "image header is unreadable: ",
    "payload hash mismatch: ",
    SIGNATURE_REFUSED,
];
const SIGNATURE_REFUSED: &str =
    "signature does not verify with the trusted public key (tampered, or signed by another key)";

/// The line `tools deploy` refuses an image with.
fn refused(f: &Fixture, reason: &str) -> String {
    format!("tools: {}: image refused: {reason}", f.s("robot"))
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
        assert_eq!(
            v.status.code(),
            Some(1),
            "verify accepted a flip at byte {i}"
        );
        let d = f.deploy(&path, &[]);
        assert_eq!(
            d.status.code(),
            Some(1),
            "deploy accepted a flip at byte {i}"
        );
        // Both tools give the same reason, and it is one of the image checks.
        let verify_err = String::from_utf8_lossy(&v.stderr);
        let reason = verify_err
            .trim_end()
            .strip_prefix(&format!("fwimage: {path}: "))
            .unwrap_or_else(|| panic!("byte {i}: {verify_err}"));
        assert!(
            REASONS.iter().any(|r| reason.starts_with(r)),
            "byte {i}: {reason}"
        );
        assert_eq!(
            String::from_utf8_lossy(&d.stderr).trim_end(),
            refused(&f, reason),
            "byte {i}"
        );
    }
    // Truncated, signed by another key, wrong target, older version.
    fs::write(f.p("short.img"), &bytes[..bytes.len() / 2]).unwrap();
    let d = f.deploy(&f.s("short.img"), &[]);
    assert_eq!(d.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&d.stderr).trim_end(),
        refused(&f, "image is truncated: header")
    );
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
    assert_eq!(d.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&d.stderr).trim_end(),
        refused(&f, SIGNATURE_REFUSED)
    );
    let wrong = f.build_for_target("v2.sh", "wrong.img", "aarch64-unknown-linux-gnu", "0.2.0");
    assert_eq!(
        String::from_utf8_lossy(&f.deploy(&wrong, &[]).stderr).trim_end(),
        refused(
            &f,
            &format!("image is for target `aarch64-unknown-linux-gnu`, this robot is `{TRIPLE}`")
        )
    );
    let old = f.image("v0", "0.0.9", HEALTHY);
    assert_eq!(
        String::from_utf8_lossy(&f.deploy(&old, &[]).stderr).trim_end(),
        refused(
            &f,
            "image security counter 9 is older than the allowed minimum 1000 (anti-rollback)"
        )
    );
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

fn fails(o: &Output) -> String {
    assert!(
        !o.status.success(),
        "should have failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn mode_of(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    fs::metadata(p).unwrap().permissions().mode() & 0o7777
}

fn chmod(p: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(p, fs::Permissions::from_mode(mode)).unwrap();
}

#[test]
fn launch_boots_the_signed_configuration_not_an_edited_copy() {
    let f = Fixture::new();
    // The firmware prints the configuration it was given (`--config FILE`).
    let img = f.image("v1", "0.1.0", &format!("cat \"$2\"\n{HEALTHY}"));
    ok(&f.deploy(&img, &[]));
    let on_disk = f.p("robot/a/config.toml");
    fs::write(&on_disk, "agent = 7\n[limits]\nmax_v = 9.0\n").unwrap();
    let out = f.launch("3");
    let stdout = ok(&out);
    assert!(
        stdout.contains("id = \"jackal\""),
        "the signed configuration was not booted: {stdout}"
    );
    assert!(
        !stdout.contains("agent = 7") && !stdout.contains("max_v = 9.0"),
        "an edited configuration was booted: {stdout}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("config.toml"),
        "the launcher should say it ignored the edited file: {stderr}"
    );
    // A confirmed image boots the signed configuration too.
    fs::write(&on_disk, "agent = 7\n").unwrap();
    let stdout = ok(&f.launch("3"));
    assert!(stdout.contains("id = \"jackal\"") && !stdout.contains("agent = 7"));
}

/// Every window of `len` characters of `secret`.
fn windows(secret: &str, len: usize) -> Vec<&str> {
    (0..=secret.len() - len)
        .map(|i| &secret[i..i + len])
        .collect()
}

fn assert_no_part_of(secret: &str, output: &str) {
    for w in windows(secret, 6) {
        assert!(
            !output.contains(w),
            "key material `{w}` printed in: {output}"
        );
    }
}

#[test]
fn malformed_key_files_never_print_key_material() {
    let f = Fixture::new();
    let img = f.image("v1", "0.1.0", HEALTHY);
    let secrets = [
        // Hex that is one byte short of a key, and text that is not hex at all.
        "9c4e1b7a2f6d83e05a1c9b4f7e2d6a3c8b5f0e1d4a7c2b9e6f3d0a5c8e1b",
        "Zq9xW7vBkP3mT8rJyL2hNc5dQs6wEg4uXf1aRo",
        // A whole key followed by a stray character.
        "4f2a9d7c1e8b3a6f5d0c9e2b7a4f1d8c3e6b9a2f5d8c1e4b7a0f3d6c9e2b5a8fX",
    ];
    for secret in secrets {
        let key = f.p("bad.key");
        let _ = fs::remove_file(&key);
        fs::write(&key, format!("{secret}\n")).unwrap();
        chmod(&key, 0o600);
        let build = fails(&run(
            FWIMAGE,
            &[
                "build",
                "--bin",
                &f.s("v1.sh"),
                "--config",
                &f.s("agent.toml"),
                "--key",
                &f.s("bad.key"),
                "--out",
                &f.s("x.img"),
            ],
            &[],
        ));
        assert!(build.contains("bad.key"), "{build}");
        assert_no_part_of(secret, &build);
        let verify = fails(&run(
            FWIMAGE,
            &["verify", "--pubkey", &f.s("bad.key"), &img],
            &[],
        ));
        assert!(verify.contains("bad.key"), "{verify}");
        assert_no_part_of(secret, &verify);
        let deploy = fails(&run(
            TOOLS,
            &[
                "deploy",
                "--image",
                &img,
                "--target",
                &f.target(),
                "--pubkey",
                &f.s("bad.key"),
            ],
            &[],
        ));
        assert_no_part_of(secret, &deploy);
    }
}

#[test]
fn keygen_writes_a_private_key_only_its_owner_may_read() {
    let f = Fixture::new();
    assert_eq!(mode_of(&f.p("signing.key")), 0o600);
    assert_eq!(mode_of(&f.p("signing.pub")) & 0o044, 0o044, "public key");
}

#[test]
fn signing_keys_accessible_by_group_or_others_are_refused() {
    let f = Fixture::new();
    fs::write(f.p("fw.sh"), "#!/bin/sh\n").unwrap();
    for mode in [0o644, 0o640, 0o604, 0o660] {
        chmod(&f.p("signing.key"), mode);
        let out = f.s("open.img");
        let err = fails(&run(
            FWIMAGE,
            &[
                "build",
                "--bin",
                &f.s("fw.sh"),
                "--config",
                &f.s("agent.toml"),
                "--key",
                &f.s("signing.key"),
                "--out",
                &out,
            ],
            &[],
        ));
        assert!(
            err.contains("signing.key") && err.contains(&format!("{mode:04o}")),
            "mode {mode:o}: {err}"
        );
        assert!(!Path::new(&out).exists(), "an image was written");
    }
    // Public keys may stay world-readable.
    chmod(&f.p("signing.key"), 0o600);
    chmod(&f.p("signing.pub"), 0o644);
    let img = f.image("v1", "0.1.0", HEALTHY);
    ok(&run(
        FWIMAGE,
        &["verify", "--pubkey", &f.s("signing.pub"), &img],
        &[],
    ));
    ok(&f.deploy(&img, &[]));
}

/// An image with one byte of its payload flipped (refused by its hash).
fn corrupt(f: &Fixture, img: &str, name: &str) -> String {
    let mut bytes = fs::read(img).unwrap();
    let i = bytes.len() - 70;
    bytes[i] ^= 0x01;
    let path = f.s(name);
    fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_refused_first_deploy_leaves_the_target_exactly_as_it_was() {
    let f = Fixture::new();
    let img = f.image("v1", "0.1.0", HEALTHY);
    let bad = corrupt(&f, &img, "bad.img");
    // No directory yet: none is created.
    let err = fails(&f.deploy(&bad, &[]));
    assert!(err.contains("refused"), "{err}");
    assert!(
        !f.p("robot").exists(),
        "a refused deploy created the target"
    );
    // An empty directory (made by the operator) stays empty; so does one
    // refused for its target triple or for a foreign signer.
    fs::create_dir(f.p("robot")).unwrap();
    chmod(&f.p("robot"), 0o750);
    let before = snapshot(&f.p("robot"));
    fails(&f.deploy(&bad, &[]));
    let wrong = f.build_for_target("v1.sh", "wrong.img", "aarch64-unknown-linux-gnu", "0.1.0");
    assert!(fails(&f.deploy(&wrong, &[])).contains("aarch64"));
    assert_eq!(before, snapshot(&f.p("robot")), "a refused first deploy");
    assert_eq!(mode_of(&f.p("robot")), 0o750);
    // The same image, whole, initialises it.
    ok(&f.deploy(&img, &[]));
    assert!(f.p("robot/trusted.pub").exists());
}

#[test]
fn a_refused_later_deploy_leaves_the_target_exactly_as_it_was() {
    let f = Fixture::new();
    ok(&f.deploy(&f.image("v1", "0.1.0", HEALTHY), &[]));
    ok(&f.launch("3"));
    let v2 = f.image("v2", "0.2.0", HEALTHY);
    let bad = corrupt(&f, &v2, "bad.img");
    let before = snapshot(&f.p("robot"));
    assert!(before.iter().any(|e| e.1 == "symlink"), "{before:?}");
    fails(&f.deploy(&bad, &[]));
    fs::write(f.p("short.img"), b"OUTRFW\r\n").unwrap();
    fails(&f.deploy(&f.s("short.img"), &[]));
    assert_eq!(before, snapshot(&f.p("robot")), "a refused later deploy");
}

#[test]
fn build_writes_an_image_named_without_a_directory() {
    let f = Fixture::new();
    fs::write(f.p("fw.sh"), "#!/bin/sh\n").unwrap();
    let o = Command::new(FWIMAGE)
        .current_dir(f.dir.path())
        .args([
            "build",
            "--bin",
            "fw.sh",
            "--config",
            "agent.toml",
            "--key",
            "signing.key",
            "--out",
            "jackal.img",
        ])
        .output()
        .unwrap();
    ok(&o);
    ok(&run(
        FWIMAGE,
        &[
            "verify",
            "--pubkey",
            &f.s("signing.pub"),
            &f.s("jackal.img"),
        ],
        &[],
    ));
    let leftovers: Vec<_> = fs::read_dir(f.dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn oversized_inputs_are_refused_with_an_error_naming_the_file() {
    let f = Fixture::new();
    fs::write(f.p("fw.sh"), "#!/bin/sh\n").unwrap();
    // A valid configuration padded with a comment past the 1 MiB limit.
    let mut big = fs::read_to_string(f.p("agent.toml")).unwrap();
    big.push('#');
    big.push_str(&"x".repeat(1 << 20));
    big.push('\n');
    fs::write(f.p("big.toml"), big).unwrap();
    let build = |config: &str, key: &str| {
        run(
            FWIMAGE,
            &[
                "build",
                "--bin",
                &f.s("fw.sh"),
                "--config",
                &f.s(config),
                "--key",
                &f.s(key),
                "--out",
                &f.s("x.img"),
            ],
            &[],
        )
    };
    let err = fails(&build("big.toml", "signing.key"));
    assert!(err.contains("big.toml") && err.contains("limit"), "{err}");
    // A valid key padded with whitespace past the 4 KiB limit.
    let key = fs::read_to_string(f.p("signing.key")).unwrap();
    fs::write(f.p("padded.key"), format!("{}{key}", " ".repeat(5000))).unwrap();
    chmod(&f.p("padded.key"), 0o600);
    let err = fails(&build("agent.toml", "padded.key"));
    assert!(err.contains("padded.key") && err.contains("limit"), "{err}");
    let public = fs::read_to_string(f.p("signing.pub")).unwrap();
    fs::write(f.p("padded.pub"), format!("{}{public}", " ".repeat(5000))).unwrap();
    let img = f.image("v1", "0.1.0", HEALTHY);
    let err = fails(&run(
        FWIMAGE,
        &["verify", "--pubkey", &f.s("padded.pub"), &img],
        &[],
    ));
    assert!(err.contains("padded.pub") && err.contains("limit"), "{err}");
}

#[test]
fn an_ssh_deploy_passes_a_hostile_directory_as_one_word() {
    use std::os::unix::fs::PermissionsExt;
    let f = Fixture::new();
    let img = f.image("v1", "0.1.0", HEALTHY);
    // A stand-in for ssh that runs the remote command as sshd does (`sh -c`),
    // with `tools` logging its arguments instead of deploying.
    let bin = f.p("bin");
    fs::create_dir(&bin).unwrap();
    fs::write(
        bin.join("ssh"),
        "#!/bin/sh\nwhile [ \"$1\" != \"--\" ]; do shift; done\nshift\n\
         echo \"host $1\" >> \"$FAKE_SSH_LOG\"\n\
         exec sh -c 'tools() { printf \"%s\\n\" \"$@\" >> \"$FAKE_SSH_LOG\"; }; '\"$2\"\n",
    )
    .unwrap();
    fs::set_permissions(bin.join("ssh"), fs::Permissions::from_mode(0o755)).unwrap();
    let dir = f.p("robot it's; touch pwned; $(touch pwned2)");
    fs::create_dir(&dir).unwrap();
    let log = f.p("ssh.log");
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let out = Command::new(TOOLS)
        .current_dir(f.dir.path())
        .env("PATH", path)
        .env("FAKE_SSH_LOG", &log)
        .args([
            "deploy",
            "--image",
            &img,
            "--target",
            &format!("ssh://robot@husky{}", dir.display()),
        ])
        .output()
        .unwrap();
    ok(&out);
    let uploaded = dir.join(".incoming.img");
    assert_eq!(fs::read(&uploaded).unwrap(), fs::read(&img).unwrap());
    let logged = fs::read_to_string(&log).unwrap();
    let expected = format!(
        "host robot@husky\nhost robot@husky\ndeploy\n--image\n{}\n--target\n{}\n",
        uploaded.display(),
        dir.display()
    );
    assert_eq!(logged, expected);
    assert!(!f.p("pwned").exists() && !f.p("pwned2").exists());
}

/// The shipped `deploy/systemd/outrider-agent.service` runs `tools launch`
/// with flags it has, the firmware's arguments after `--`, and an install
/// directory the unit may write.
#[test]
fn the_agent_unit_runs_a_launch_command_line_tools_accepts() {
    use outrider_cli::units;
    let unit = units::read("outrider-agent.service");
    let argv = units::exec_start(&unit, &units::read("agent.env.example"));
    assert_eq!(argv[..2], ["/usr/local/bin/tools", "launch"], "{argv:?}");
    let sep = argv
        .iter()
        .position(|a| a == "--")
        .expect("firmware args after --");
    assert!(argv.len() > sep + 1, "no firmware arguments: {argv:?}");
    let help = String::from_utf8_lossy(&run(TOOLS, &["launch", "--help"], &[]).stdout).into_owned();
    for flag in argv[2..sep].iter().filter(|a| a.starts_with("--")) {
        assert!(
            help.contains(flag.as_str()),
            "`tools launch` has no {flag}:\n{help}"
        );
    }
    let target = argv
        .iter()
        .position(|a| a == "--target")
        .and_then(|i| argv.get(i + 1))
        .expect("--target DIR");
    assert_eq!(units::value(&unit, "ReadWritePaths"), Some(target.as_str()));
    assert_eq!(units::value(&unit, "KillMode"), Some("control-group"));
}
