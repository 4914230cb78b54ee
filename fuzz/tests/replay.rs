//! CI replay of the fuzz corpora without cargo-fuzz or libFuzzer: every file
//! of `corpus/TARGET/` and `regressions/TARGET/` goes through the same harness
//! function the fuzz target calls.
//!
//! - `corpus/` files must pass with the known-bug checks off (as fuzzing runs).
//! - `regressions/TARGET/known-*` reproduce a reported, unfixed bug: with the
//!   known-bug checks on they must still fail. When one passes, its bug is
//!   fixed: drop the `known-` prefix so it guards against the bug's return.
//! - every other `regressions/` file must pass with the checks on.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Instant;

use outrider_fuzz::{TARGETS, set_strict};

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = entries
        .map(|e| e.expect("readable directory entry").path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

fn passes(run: fn(&[u8]), data: &[u8]) -> Result<(), String> {
    catch_unwind(AssertUnwindSafe(|| run(data))).map_err(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "panic".into())
    })
}

#[test]
fn every_corpus_and_regression_file_replays() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let started = Instant::now();
    let mut failures = Vec::new();
    let mut count = 0;
    // Known-bug reproducers panic on purpose: keep their messages out of the log.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    for (name, run) in TARGETS {
        let corpus = files(&root.join("corpus").join(name));
        assert!(!corpus.is_empty(), "target {name} has no corpus");
        let t = Instant::now();
        set_strict(false);
        for f in &corpus {
            count += 1;
            let data = std::fs::read(f).expect("readable corpus file");
            if let Err(e) = passes(*run, &data) {
                failures.push(format!("{}: {e}", f.display()));
            }
        }
        set_strict(true);
        for f in files(&root.join("regressions").join(name)) {
            count += 1;
            let data = std::fs::read(&f).expect("readable regression file");
            let known = f
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("known-"));
            match (passes(*run, &data), known) {
                (Ok(()), false) | (Err(_), true) => {}
                (Ok(()), true) => failures.push(format!(
                    "{}: passes now; its bug is fixed: drop the `known-` prefix",
                    f.display()
                )),
                (Err(e), false) => failures.push(format!("{}: {e}", f.display())),
            }
        }
        set_strict(false);
        eprintln!("{name}: {} corpus files in {:?}", corpus.len(), t.elapsed());
    }
    std::panic::set_hook(default_hook);
    eprintln!("replayed {count} files in {:?}", started.elapsed());
    assert!(
        failures.is_empty(),
        "replay failures:\n{}",
        failures.join("\n")
    );
}
