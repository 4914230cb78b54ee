//! Paths the loader tests share: the CTP benchmark directory and the example.

use std::path::{Path, PathBuf};

#[allow(dead_code)]
/// The CTP benchmarks: `$OUTRIDER_CTP_DIR`, else `benchmarks/ctp` at the
/// repository root, else `shared/` beside the checkout, else `/work/shared/benchmarks/ctp`.
pub fn ctp_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("OUTRIDER_CTP_DIR") {
        return PathBuf::from(d);
    }
    let in_repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../benchmarks/ctp");
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/benchmarks/ctp");
    if in_repo.is_dir() {
        in_repo
    } else if beside.is_dir() {
        beside
    } else {
        PathBuf::from("/work/shared/benchmarks/ctp")
    }
}

/// `examples/fig1/` of the repository.
#[allow(dead_code)]
pub fn fig1_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1")
}
