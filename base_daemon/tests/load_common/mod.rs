//! Paths the loader tests share: the CTP benchmark directory and the example.

use std::path::{Path, PathBuf};

/// The CTP benchmarks: `$OUTRIDER_CTP_DIR`, else `benchmarks/ctp` at the
/// repository root, else the shared checkout `/work/shared/benchmarks/ctp`.
pub fn ctp_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("OUTRIDER_CTP_DIR") {
        return PathBuf::from(d);
    }
    let in_repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../benchmarks/ctp");
    if in_repo.is_dir() {
        in_repo
    } else {
        PathBuf::from("/work/shared/benchmarks/ctp")
    }
}

/// `examples/fig1/` of the repository.
#[allow(dead_code)]
pub fn fig1_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1")
}
