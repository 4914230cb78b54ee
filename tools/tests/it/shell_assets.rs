//! `tools shell-assets`: every program's completions and man pages in one
//! directory, made by running the programs' own `--generate all`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A directory holding (links to) this build's `tools`, `fwimage` and
/// `linkdump`, and nothing else.
fn bin_dir_with_tools_programs(dir: &Path) -> PathBuf {
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).unwrap();
    for (name, exe) in [
        ("tools", env!("CARGO_BIN_EXE_tools")),
        ("fwimage", env!("CARGO_BIN_EXE_fwimage")),
        ("linkdump", env!("CARGO_BIN_EXE_linkdump")),
    ] {
        std::os::unix::fs::symlink(exe, bins.join(name)).unwrap();
    }
    bins
}

#[test]
fn each_program_writes_its_completions_and_man_pages() {
    let dir = tempfile::tempdir().unwrap();
    let bins = bin_dir_with_tools_programs(dir.path());
    let out = dir.path().join("assets");
    let dirs =
        outrider_cli::assets::shell_assets(&bins, &["tools", "fwimage", "linkdump"], &out).unwrap();
    assert_eq!(
        dirs,
        [out.join("tools"), out.join("fwimage"), out.join("linkdump")]
    );
    let bash = std::fs::read_to_string(out.join("tools/tools.bash")).unwrap();
    for sub in ["deploy", "launch", "status", "shell-assets"] {
        assert!(
            bash.contains(&format!("tools,{sub})")),
            "no `{sub}` in\n{bash}"
        );
    }
    let man = std::fs::read_to_string(out.join("fwimage/fwimage.1")).unwrap();
    assert!(
        man.lines().any(|l| l.starts_with(".TH fwimage 1 ")),
        "{man}"
    );
    for file in [
        "linkdump.1",
        "linkdump.fish",
        "_linkdump",
        "_linkdump.ps1",
        "linkdump.elv",
    ] {
        assert!(out.join("linkdump").join(file).is_file(), "{file}");
    }
}

#[test]
fn the_command_names_a_missing_program() {
    let dir = tempfile::tempdir().unwrap();
    let bins = bin_dir_with_tools_programs(dir.path());
    let out = Command::new(env!("CARGO_BIN_EXE_tools"))
        .args(["shell-assets", "--out"])
        .arg(dir.path().join("assets"))
        .arg("--bin-dir")
        .arg(&bins)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        format!(
            "tools: no `base_daemon` program at {} (build the workspace first: cargo build)\n",
            bins.join("base_daemon").display()
        )
    );
}
