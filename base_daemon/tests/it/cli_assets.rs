//! `base_daemon --generate KIND`: the shell completions and man pages made
//! from its clap definition (`outrider_cli`), as a packager runs it.

use std::process::{Command, Output};

const SUBCOMMANDS: [&str; 5] = ["run", "validate", "eval", "journal", "gen"];

fn generate(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .arg("--generate")
        .args(args)
        .output()
        .expect("run base_daemon")
}

fn stdout_of(args: &[&str]) -> String {
    let out = generate(args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn bash_completion_knows_the_subcommands_and_their_flags() {
    let bash = stdout_of(&["complete-bash"]);
    assert!(
        bash.contains("complete -F _base_daemon -o nosort -o bashdefault -o default base_daemon"),
        "{bash}"
    );
    for sub in SUBCOMMANDS {
        assert!(
            bash.contains(&format!("base_daemon,{sub})")),
            "no `{sub}` in\n{bash}"
        );
    }
    // validate's flags, --strict among them.
    let validate = bash
        .split("base_daemon__subcmd__validate)")
        .nth(1)
        .expect("a validate section");
    assert!(validate.contains("--strict"), "{validate}");
}

/// The man(7) macros and roff requests a page may use.
const MACROS: [&str; 16] = [
    "TH", "SH", "SS", "TP", "PP", "LP", "IP", "RS", "RE", "B", "I", "br", "sp", "ie", "el", "nf",
];

#[test]
fn the_man_page_is_roff_with_a_title_naming_the_program() {
    let man = stdout_of(&["man"]);
    let requests: Vec<&str> = man.lines().filter(|l| l.starts_with('.')).collect();
    for r in &requests {
        let name = r[1..].split_whitespace().next().unwrap_or("");
        assert!(MACROS.contains(&name), "unknown request `{r}`");
    }
    // Font escapes are \fB, \fI, \fR or \fP only.
    for (i, _) in man.match_indices("\\f") {
        let font = man[i + 2..].chars().next();
        assert!(matches!(font, Some('B' | 'I' | 'R' | 'P')), "at {i}");
    }
    let th: Vec<&str> = requests
        .iter()
        .copied()
        .filter(|r| r.starts_with(".TH "))
        .collect();
    assert_eq!(th.len(), 1, "{man}");
    assert!(th[0].starts_with(".TH base_daemon 1 "), "{}", th[0]);
    let lines: Vec<&str> = man.lines().collect();
    let name = lines.iter().position(|l| *l == ".SH NAME").expect("NAME");
    assert!(
        lines[name + 1].starts_with("base_daemon \\- Outrider base station"),
        "{}",
        lines[name + 1]
    );
    for sub in SUBCOMMANDS {
        assert!(
            man.contains(&format!("base_daemon\\-{sub}(1)")),
            "no `{sub}` in\n{man}"
        );
    }
}

#[test]
fn all_writes_every_asset_into_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let out = stdout_of(&["all", "--out-dir", dir.path().to_str().unwrap()]);
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "_base_daemon",
            "_base_daemon.ps1",
            "base_daemon-eval.1",
            "base_daemon-gen.1",
            "base_daemon-journal-export.1",
            "base_daemon-journal.1",
            "base_daemon-run.1",
            "base_daemon-validate.1",
            "base_daemon.1",
            "base_daemon.bash",
            "base_daemon.elv",
            "base_daemon.fish",
        ]
    );
    assert_eq!(out.lines().count(), names.len(), "{out}");
    let page = std::fs::read_to_string(dir.path().join("base_daemon-validate.1")).unwrap();
    assert!(page.contains("\\-\\-strict"), "{page}");
}

#[test]
fn generate_usage_errors_exit_2() {
    let out = generate(&["all"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "base_daemon: `all` writes several files: give --out-dir DIR\n"
    );
    let out = generate(&["complete-tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .starts_with("base_daemon: error: invalid value 'complete-tcsh' for '<KIND>'"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
}
